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

from debc_ros.core.disturbance import disturbance_case, disturbance_from_lists
from debc_ros.core.metrics import compute_metrics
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


def test_metrics_refuse_non_finite():
    t = np.arange(3.0)
    bad = np.array([[0.0, 0.0], [np.nan, 0.0], [0.0, 0.0]])
    with pytest.raises(ValueError, match='non-finite'):
        compute_metrics(t, bad, np.zeros((3, 2)), np.zeros((3, 2)))
