# Copyright 2026 The debc_ros Authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""References have consistent derivatives; metrics are right on signals with known answers."""

import math

from debc_ros.core.disturbance import AxisDisturbance, Disturbance, disturbance_case, \
    disturbance_from_lists, Sinusoid
from debc_ros.core.metrics import compute_metrics, reacquisition_time
from debc_ros.core.reference import JointSinusoid, ReferenceSample, SinusoidReference
import numpy as np
import pytest


def test_paper_reference_values_and_derivatives():
    ref = SinusoidReference()
    s = ref(0.125)
    assert s.q[0] == pytest.approx(math.pi / 2 * math.sin(2 * math.pi * 0.125) + math.pi)
    assert s.q[1] == pytest.approx(0.2 * math.sin(2 * math.pi * 0.125) + 1.0)
    h = 1e-5
    for t in (0.0, 0.3, 1.7):
        a, b = ref(t - h), ref(t + h)
        mid = ref(t)
        for j in range(2):
            assert mid.q_dot[j] == pytest.approx((b.q[j] - a.q[j]) / (2 * h), rel=1e-6)
            assert mid.q_ddot[j] == pytest.approx((b.q_dot[j] - a.q_dot[j]) / (2 * h),
                                                  rel=1e-6, abs=1e-6)


def test_reference_flat_round_trip():
    s = SinusoidReference()(0.4)
    assert ReferenceSample.from_flat(s.flat()) == s


def test_reference_refuses_negative_length():
    with pytest.raises(ValueError, match='length'):
        SinusoidReference(ell=JointSinusoid(1.5, 1.0, 1.0))


def test_paper_disturbance():
    d = disturbance_case('disturbed')
    t = 0.37
    expected = 20 * math.sin(math.pi * t) + 25 * math.sin(2 * math.pi * t)
    assert d(t) == pytest.approx((expected, expected))
    assert d.bound == (45.0, 45.0)
    assert disturbance_case('nominal')(t) == (0.0, 0.0)
    with pytest.raises(ValueError, match='unknown disturbance case'):
        disturbance_case('windy')


def test_custom_disturbance_with_step():
    axis = disturbance_from_lists([1.0], [2.0], [], constant=0.5, step=2.0, step_time=1.0)
    assert axis(0.0) == pytest.approx(0.5)
    assert axis(1.0) == pytest.approx(2.5 + math.sin(4 * math.pi))
    with pytest.raises(ValueError, match='differ in length'):
        disturbance_from_lists([1.0, 2.0], [1.0], [])


def test_metrics_on_known_signals():
    t = np.linspace(0.0, 4.0, 40001)
    q_d = np.zeros((len(t), 2))
    q = np.column_stack([0.1 * np.sin(2 * np.pi * t), np.where(t < 1.0, 1.0, 0.02)])
    u = np.column_stack([3.0 * np.sin(2 * np.pi * 5 * t), np.full(len(t), 2.0)])
    m = compute_metrics(t, q, q_d, u, transient=1.0)
    assert m.rms_error[0] == pytest.approx(0.1 / math.sqrt(2), rel=1e-3)
    assert m.max_error[1] == pytest.approx(1.0)
    assert m.max_error_steady[1] == pytest.approx(0.02)
    assert m.rms_input[0] == pytest.approx(3.0 / math.sqrt(2), rel=1e-3)
    # Total variation of A sin(2 pi f t) is 4 A f per second.
    assert m.chattering[0] == pytest.approx(4 * 3.0 * 5, rel=1e-3)
    assert m.chattering[1] == 0.0
    assert set(m.as_dict()) >= {'rms_error_phi', 'rms_error_ell', 'chattering_steady_phi'}


def test_the_steady_window_begins_at_the_sample_at_t_transient_exactly():
    # Samples at 0, 0.25, ... 2 s: the one at t0 + transient = 1.0 s is the window's first.
    t = np.arange(9) * 0.25
    err = np.array([8.0, 8.0, 8.0, 8.0, 3.0, 0.0, 0.0, 0.0, 0.0])
    u = np.column_stack([np.array([9.0, 9.0, 9.0, 5.0, 1.0, 1.0, 1.0, 1.0, 1.0]), np.zeros(9)])
    q = np.column_stack([err, np.zeros(9)])
    m = compute_metrics(t, q, np.zeros((9, 2)), u, transient=1.0)
    assert m.rms_error_steady[0] == math.sqrt(9.0 / 5.0)
    assert m.max_error_steady[0] == 3.0
    assert m.max_input_steady[0] == 1.0
    assert m.rms_input_steady[0] == 1.0
    # Variation inside the window only: from 1.0 s on the input is constant.
    assert m.chattering_steady[0] == 0.0
    # The same with the time base shifted: the window starts at t[0] + transient.
    shifted = compute_metrics(t + 10.0, q, np.zeros((9, 2)), u, transient=1.0)
    assert shifted.rms_error_steady == m.rms_error_steady


def test_metrics_refuse_non_finite():
    t = np.arange(3.0)
    bad = np.array([[0.0, 0.0], [np.nan, 0.0], [0.0, 0.0]])
    with pytest.raises(ValueError, match='non-finite'):
        compute_metrics(t, bad, np.zeros((3, 2)), np.zeros((3, 2)))


def test_metrics_of_each_joint_and_the_time_base():
    # Per-joint maxima, the duration from the first to the last sample, a start at t0 != 0.
    t = np.linspace(0.0, 2.0, 2001)
    q_d = np.zeros((len(t), 2))
    q = np.column_stack([np.where(t < 0.5, 0.3, 0.01), np.where(t < 0.5, 0.2, 0.04)])
    u = np.column_stack([np.where(t < 0.5, 5.0, 1.0), np.where(t < 0.5, -7.0, 3.0)])
    m = compute_metrics(t, q, q_d, u, transient=1.0)
    assert m.duration == 2.0 and m.samples == 2001 and m.transient == 1.0
    assert m.max_error == (0.3, 0.2) and m.max_error_steady == (0.01, 0.04)
    assert m.max_input == (5.0, 7.0) and m.max_input_steady == (1.0, 3.0)
    assert m.rms_input_steady == pytest.approx((1.0, 3.0))
    assert m.chattering == pytest.approx((4.0 / 2.0, 10.0 / 2.0))
    assert m.chattering_steady == (0.0, 0.0)
    shifted = compute_metrics(t + 100.0, q, q_d, u, transient=1.0)
    assert shifted.duration == pytest.approx(2.0, rel=1e-12)
    for key, value in m.as_dict().items():
        assert shifted.as_dict()[key] == pytest.approx(value, rel=1e-9), key


def test_chattering_is_per_second_over_short_and_empty_spans():
    # Total variation over half a second is twice as much per second; a series whose samples
    # share one instant has no duration to divide by and reports the variation itself.
    t = np.array([0.0, 0.25, 0.5])
    q = np.zeros((3, 2))
    u = np.array([[0.0, 0.0], [1.0, 2.0], [0.0, 0.0]])
    m = compute_metrics(t, q, q, u, transient=10.0)
    assert m.chattering == (4.0, 8.0) and m.chattering_steady == (4.0, 8.0)
    same = compute_metrics(np.zeros(3), q, q, u, transient=0.0)
    assert same.chattering == (2.0, 4.0) and same.chattering_steady == (2.0, 4.0)


def test_metrics_need_two_finite_samples():
    two = compute_metrics([0.0, 1.0], [[1.0, 2.0], [1.0, 2.0]], [[0.0, 0.0], [0.0, 0.0]],
                          [[0.0, 0.0], [1.0, 1.0]])
    assert two.samples == 2 and two.rms_error == (1.0, 2.0)
    with pytest.raises(ValueError) as error:
        compute_metrics([0.0], [[0.0, 0.0]], [[0.0, 0.0]], [[0.0, 0.0]])
    assert str(error.value) == 'need at least 2 samples for metrics, got 1'
    with pytest.raises(ValueError) as error:
        compute_metrics([0.0, 1.0], [[0.0, math.nan], [0.0, 0.0]], np.zeros((2, 2)),
                        np.zeros((2, 2)))
    assert str(error.value) == 'metrics input contains non-finite values'


def test_integer_samples_are_computed_as_floats():
    # 4e9 A squared overflows 64-bit integers; the metrics convert to float first.
    t = np.arange(3)
    big = np.full((3, 2), 4_000_000_000, dtype=np.int64)
    m = compute_metrics(t, big, np.zeros((3, 2), dtype=np.int64), big, transient=0.0)
    assert m.rms_input == (4e9, 4e9) and m.rms_error == (4e9, 4e9)


def test_joint_sinusoid_with_phase_and_its_limits():
    j = JointSinusoid(2.0, 0.5, 1.0, phase=0.3)
    w = math.pi
    q, q_dot, q_ddot = j.sample(0.4)
    assert q == pytest.approx(1.0 + 2.0 * math.sin(w * 0.4 + 0.3), rel=1e-15)
    assert q_dot == pytest.approx(2.0 * w * math.cos(w * 0.4 + 0.3), rel=1e-15)
    assert q_ddot == pytest.approx(-2.0 * w * w * math.sin(w * 0.4 + 0.3), rel=1e-15)
    assert JointSinusoid(1.0, 0.0, 3.0).sample(7.0) == (3.0, 0.0, -0.0)
    with pytest.raises(ValueError, match=r'reference frequency must be >= 0 Hz, got -1\.0'):
        JointSinusoid(1.0, -1.0, 0.0)
    for bad in ({'amplitude': math.nan}, {'frequency': math.inf}, {'offset': math.inf},
                {'phase': math.nan}):
        with pytest.raises(ValueError, match='reference parameters must be finite'):
            JointSinusoid(**{'amplitude': 1.0, 'frequency': 1.0, 'offset': 0.0, **bad})


def test_length_reference_must_stay_positive():
    SinusoidReference(ell=JointSinusoid(0.5, 1.0, 0.5 + 1e-12))
    for amplitude in (0.5, -0.5):
        with pytest.raises(ValueError) as error:
            SinusoidReference(ell=JointSinusoid(amplitude, 1.0, 0.5))
        assert str(error.value) == 'the length reference must stay > 0 m'
    s = SinusoidReference(phi=JointSinusoid(1.0, 2.0, 0.5), ell=JointSinusoid(0.1, 3.0, 2.0))(0.1)
    expected = (0.5 + math.sin(0.4 * math.pi), 2.0 + 0.1 * math.sin(0.6 * math.pi))
    assert s.q == pytest.approx(expected, rel=1e-15)
    assert s.flat() == (*s.q, *s.q_dot, *s.q_ddot)
    assert s.q_ddot[1] == pytest.approx(-0.1 * (6 * math.pi) ** 2 * math.sin(0.6 * math.pi))


def test_disturbance_axis_terms_and_bound():
    axis = AxisDisturbance((Sinusoid(2.0, 0.5, 0.25), Sinusoid(-1.0, 2.0)), constant=0.5,
                           step=-3.0, step_time=1.0)
    for t in (0.0, 0.999, 1.0, 2.5):
        expected = (0.5 + (-3.0 if t >= 1.0 else 0.0) + 2.0 * math.sin(math.pi * t + 0.25)
                    - math.sin(4.0 * math.pi * t))
        assert axis(t) == pytest.approx(expected, rel=1e-15, abs=1e-15)
    assert AxisDisturbance(step=2.0, step_time=0.0)(0.0) == 2.0
    both = Disturbance(phi=axis, ell=AxisDisturbance(constant=-4.0))
    assert both(1.5) == (axis(1.5), -4.0)
    assert both.bound == (0.5 + 3.0 + 2.0 + 1.0, 4.0)
    assert Disturbance().bound == (0.0, 0.0) and Disturbance()(3.0) == (0.0, 0.0)


def test_disturbance_from_lists():
    axis = disturbance_from_lists([1.0, 2.0], [0.5, 1.0], [0.1, 0.2], constant=0.3, step=4.0,
                                  step_time=2.0)
    assert axis == AxisDisturbance((Sinusoid(1.0, 0.5, 0.1), Sinusoid(2.0, 1.0, 0.2)), 0.3, 4.0,
                                   2.0)
    assert disturbance_from_lists([1.0], [2.0], []).sinusoids == (Sinusoid(1.0, 2.0, 0.0),)
    assert disturbance_from_lists([], [], []) == AxisDisturbance()
    with pytest.raises(ValueError) as error:
        disturbance_from_lists([1.0], [1.0], [0.1, 0.2])
    assert str(error.value) == ('disturbance lists differ in length: 1 amplitudes, 1 '
                                'frequencies, 2 phases')
    for bad in ({'amplitudes': [math.nan], 'frequencies': [1.0], 'phases': []},
                {'amplitudes': [1.0], 'frequencies': [math.inf], 'phases': []},
                {'amplitudes': [1.0], 'frequencies': [1.0], 'phases': [math.nan]},
                {'amplitudes': [], 'frequencies': [], 'phases': [], 'constant': math.inf},
                {'amplitudes': [], 'frequencies': [], 'phases': [], 'step': math.nan},
                {'amplitudes': [], 'frequencies': [], 'phases': [], 'step_time': math.inf}):
        with pytest.raises(ValueError, match='^disturbance parameters must be finite$'):
            disturbance_from_lists(**bad)
    with pytest.raises(ValueError) as error:
        disturbance_case('windy')
    assert str(error.value) == "unknown disturbance case 'windy'; known: disturbed, nominal"


def test_reacquisition_is_the_first_instant_tracking_stays_in_the_band_for_hold():
    t = np.arange(0, 401) / 100.0            # 0 .. 4 s at 100 Hz
    e = np.zeros((t.size, 2))
    e[t < 2.0, 0] = 0.5                      # phi out of the band until 2 s
    e[(t >= 1.2) & (t < 1.45), 0] = 0.0      # a visit of 0.25 s
    e[(t >= 2.5) & (t < 2.8), 1] = -0.25     # ell out of its band for 0.3 s
    q_d = np.zeros_like(e)
    bound = (0.125, 0.0625)      # binary fractions: the edge test is exact
    assert reacquisition_time(t, e, q_d, 1.0, bound, hold=0.4) == 2.0
    assert reacquisition_time(t, e, q_d, 1.0, bound, hold=0.2) == 1.2
    assert reacquisition_time(t, e, q_d, 1.3, bound, hold=0.1) == 1.3
    # Leaving the band after 0.49 s restarts the count: re-entered at 2.8 s.
    assert reacquisition_time(t, e, q_d, 1.0, bound) == 2.8
    assert reacquisition_time(t, e, q_d, 3.0, bound) == 3.0
    # The band's edge is inside; q and q_d enter only through their difference.
    edge = np.where(e != 0.0, np.array(bound), 0.0)
    assert reacquisition_time(t, edge + 1.0, q_d + 1.0, 0.0, bound) == 0.0
    assert reacquisition_time(t, e, q_d, 1.0, (0.125, 0.3), hold=1.0) == 2.0
    assert reacquisition_time(t, e, q_d, 1.0, bound, hold=1.5) is None
    assert reacquisition_time(t, e, q_d, 3.8, bound, hold=0.2) == 3.8
    assert reacquisition_time(t, e, q_d, 3.85, bound, hold=0.2) is None
    assert type(reacquisition_time(t, e, q_d, 1.0, bound)) is float
    # Held for exactly hold s by the last sample (binary fractions: no rounding) counts.
    t8 = np.arange(9) * 0.125
    e8 = np.zeros((9, 2))
    e8[t8 < 0.5, 0] = 1.0
    assert reacquisition_time(t8, e8, np.zeros_like(e8), 0.0, bound, hold=0.5) == 0.5
    assert reacquisition_time(t8, e8, np.zeros_like(e8), 0.0, bound, hold=0.625) is None
