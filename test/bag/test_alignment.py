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

"""How analyze aligns states with the reference: what it leaves out, and when it gives up."""

from debc_ros.bag import BagError, Writer
from debc_ros.bag.analyze import analyze
from debc_ros.bag.synthetic import _Serializer, DEFAULT_QOS
from debc_ros.contract import TYPES as CONTRACT_TYPES
import numpy as np
import pytest


def write_bag(path, state_times, ref_times, *, bad=(), ref_dims=None, ref_type=None,
              end_value=None):
    """States q = (t, 2 t), u = (1, -1) at state_times; q_d = (0, 0) at ref_times."""
    ser = _Serializer()
    dims = ref_dims or [('derivative', 3, 6), ('joint', 2, 2)]
    with Writer(path) as writer:
        js = writer.add_topic('/joint_states', CONTRACT_TYPES['/joint_states'],
                              offered_qos_profiles=[DEFAULT_QOS])
        ref = writer.add_topic('/reference', ref_type or CONTRACT_TYPES['/reference'],
                               offered_qos_profiles=[DEFAULT_QOS])
        for i, t in enumerate(state_times):
            q = np.array([np.nan, 0.0]) if i in bad else np.array([t, 2 * t])
            writer.write(js, int(round(t * 1e9)), ser.joint_state(t, q, np.zeros(2),
                                                                  np.array([1.0, -1.0])))
        for t in ref_times:
            if ref_type:
                data = ser.joint_state(t, np.zeros(2), np.zeros(2), np.zeros(2))
            else:
                data = ser.array(dims, np.concatenate(([t], np.zeros(6))), 1)
            writer.write(ref, int(round(t * 1e9)), data)
    return path


MS = np.arange(11) * 1e-3


def test_states_outside_the_reference_range_are_left_out(tmp_path):
    path = write_bag(tmp_path / 'b', np.arange(15) * 1e-3, MS + 0.002)
    result = analyze(path, figures=False, samples=True)
    assert result.warnings == ['4 state samples outside the reference time range were left out']
    assert result.t[0] == 0.0 and len(result.t) == 10   # 11 inside, the last has no next input
    np.testing.assert_allclose(result.q[:, 0], MS[:10] + 0.002, atol=1e-12)
    np.testing.assert_array_equal(result.u, np.tile([1.0, -1.0], (10, 1)))


def test_non_finite_states_are_left_out(tmp_path):
    path = write_bag(tmp_path / 'b', MS, MS, bad=(3, 7))
    result = analyze(path, figures=False, samples=True)
    assert result.warnings == ['2 state samples with non-finite values were left out']
    assert len(result.t) == 8


def test_states_are_sorted_and_repeated_stamps_dropped(tmp_path):
    times = [0.0, 0.003, 0.001, 0.002, 0.002, 0.004]
    path = write_bag(tmp_path / 'b', times, MS)
    result = analyze(path, figures=False, samples=True)
    np.testing.assert_allclose(result.t, [0.0, 0.001, 0.002, 0.003], atol=1e-12)
    np.testing.assert_allclose(result.q[:, 1], 2 * result.t, atol=1e-12)


def test_the_reference_is_interpolated_between_its_samples(tmp_path):
    path = write_bag(tmp_path / 'b', MS, [0.0, 0.01])
    assert analyze(path, figures=False, samples=True).q_d.shape == (10, 2)


def test_end_keeps_samples_up_to_it(tmp_path):
    path = write_bag(tmp_path / 'b', MS, MS)
    result = analyze(path, figures=False, samples=True, end=0.004)
    assert len(result.t) == 5 and result.metrics['samples'] == 5
    with pytest.raises(BagError, match=r'fewer than 2 state samples before t = 0\.0005 s'):
        analyze(path, figures=False, samples=True, end=0.0005)


@pytest.mark.parametrize('states,refs,kwargs,message', [
    (MS, [0.0], {}, 'fewer than 2 usable /reference samples'),
    (MS, MS + 1.0, {}, '/joint_states and /reference stamps do not overlap'),
    (MS[:2], MS, {}, 'fewer than 3 usable /joint_states samples'),
    (MS, MS, {'bad': range(9)}, 'fewer than 3 usable /joint_states samples'),
    (MS, MS, {'ref_dims': [('x,y,z,a,b,c', 6, 6)]},
     '/reference does not carry the contract layout (elements x, y, z, a, b, c)'),
    (MS, MS, {'ref_type': 'sensor_msgs/msg/JointState'},
     '/reference is not a Float64MultiArray topic'),
])
def test_what_cannot_be_aligned_is_one_bag_error(tmp_path, states, refs, kwargs, message):
    path = write_bag(tmp_path / 'b', states, refs, **kwargs)
    with pytest.raises(BagError) as error:
        analyze(path, figures=False, samples=True)
    assert str(error.value) == f'{path}: {message}'


def test_out_dir_defaults_next_to_the_bag(tmp_path):
    path = write_bag(tmp_path / 'run7', MS, MS)
    assert analyze(path, figures=False, samples=True).out_dir == tmp_path / 'run7_analysis'
    mcap = next(path.glob('*.mcap'))
    assert analyze(mcap, figures=False).out_dir == path / (mcap.name.split('.')[0] + '_analysis')


def write_run(path, states, refs, *, names=('phi', 'ell'), estimates=(), truths=(),
              receive_delay=0.0):
    """
    Write a bag from explicit rows.

    states: (stamp, q, u); refs: stamps with q_d = 0; estimates, truths: (stamp, w) for
    w_hat_* and w_*. Messages are logged receive_delay s after their stamp.
    """
    ser = _Serializer()
    types = ser.store.types
    with Writer(path) as writer:
        def topic(name):
            return writer.add_topic(name, CONTRACT_TYPES[name], offered_qos_profiles=[DEFAULT_QOS])

        js, ref = topic('/joint_states'), topic('/reference')
        diag, dist = topic('/controller/diagnostics'), topic('/plant_simulator/disturbance')
        rows = []
        for t, q, u in states:
            msg = types['sensor_msgs/msg/JointState'](
                header=types['std_msgs/msg/Header'](stamp=ser._stamp(t), frame_id=''),
                name=list(names), position=np.asarray(q, float), velocity=np.zeros(2),
                effort=np.asarray(u, float))
            rows.append((t, js, bytes(ser.store.serialize_cdr(msg, CONTRACT_TYPES[
                '/joint_states']))))
        for t in refs:
            rows.append((t, ref, ser.array([('derivative', 3, 6), ('joint', 2, 2)],
                                           np.concatenate(([t], np.zeros(6))), 1)))
        for t, w in estimates:
            rows.append((t, diag, ser.array([('w_hat_phi,w_hat_ell', 2, 2)],
                                            np.concatenate(([t], w)), 1)))
        for t, w in truths:
            rows.append((t, dist, ser.array([('w_phi,w_ell', 2, 2)],
                                            np.concatenate(([t], w)), 1)))
        for i, (t, connection, data) in enumerate(rows):
            writer.write(connection, int(round((t + receive_delay) * 1e9)) + i, data)
    return path


STATES = [(t, (t, 2 * t), (1.0, -1.0)) for t in MS]


def test_states_are_placed_at_their_header_stamps_not_at_receive_time(tmp_path):
    path = write_run(tmp_path / 'b', STATES, MS, receive_delay=0.5)
    result = analyze(path, figures=False, samples=True)
    np.testing.assert_allclose(result.q[:, 0], result.t, atol=1e-12)
    assert result.warnings == [] and len(result.t) == 10


def test_a_repeated_stamp_keeps_the_first_message_received(tmp_path):
    # 80 states whose stamps run backwards in pairs: the second of each pair is ignored.
    stamps = np.repeat(np.arange(40)[::-1], 2) * 1e-3
    states = [(t, (1.0 if i % 2 == 0 else 2.0, 0.0), (0.0, 0.0)) for i, t in enumerate(stamps)]
    result = analyze(write_run(tmp_path / 'b', states, np.arange(40) * 1e-3), figures=False,
                     samples=True)
    assert len(result.t) == 39 and np.all(result.q[:, 0] == 1.0)


def test_a_non_finite_input_leaves_out_only_its_sample(tmp_path):
    states = [(t, (t, 0.0), (np.nan if i == 4 else 1.0, 0.0)) for i, t in enumerate(MS)]
    result = analyze(write_run(tmp_path / 'b', states, MS), figures=False, samples=True)
    assert result.warnings == ['1 state samples with non-finite values were left out']
    assert len(result.t) == 9


def test_three_states_are_enough(tmp_path):
    result = analyze(write_run(tmp_path / 'b', STATES[:3], MS), figures=False, samples=True)
    assert result.metrics['samples'] == 2


def test_joint_names_must_include_phi_and_ell(tmp_path):
    path = write_run(tmp_path / 'b', STATES, MS, names=('a', 'b'))
    with pytest.raises(BagError) as error:
        analyze(path, figures=False, samples=True)
    assert str(error.value) == f"{path}: /joint_states names ['a', 'b'] lack phi or ell"


W = np.array([1.0, 2.0])


@pytest.mark.parametrize('estimates,truths,rms', [
    # two estimates, two truths inside their span: compared
    ([(0.002, W), (0.004, W)], [(0.002, W + 0.5), (0.004, W + 0.5)], 0.5),
    # only one truth inside the estimate span: nothing to compare
    ([(0.002, W), (0.004, W)], [(0.001, W), (0.004, W + 0.5)], None),
    # one estimate: no span
    ([(0.002, W)], [(0.002, W), (0.004, W)], None),
    # estimates without a finite value: no span
    ([(0.002, W * np.nan), (0.004, W * np.nan)], [(0.002, W), (0.004, W)], None),
])
def test_the_estimate_is_compared_only_over_its_span(tmp_path, estimates, truths, rms):
    path = write_run(tmp_path / 'b', STATES, MS, estimates=estimates, truths=truths)
    result = analyze(path, figures=False, samples=True)
    if rms is None:
        assert result.disturbance is None
    else:
        assert result.disturbance == pytest.approx({'phi': rms, 'ell': rms}, rel=1e-12)


def test_result_fields_and_output_directory(tmp_path):
    path = write_bag(tmp_path / 'b', MS, MS)
    out = tmp_path / 'a' / 'b' / 'c'
    result = analyze(path, out, figures=False, samples=True, end=0.001)
    assert result.metrics['samples'] == 2
    assert result.bag == path and result.closed is True and result.truncated is False
    assert result.out_dir == out and (out / 'metrics.json').is_file()
    again = analyze(path, out, figures=False, samples=True)
    assert again.out_dir == out and again.metrics['samples'] == 10


def test_end_includes_a_sample_on_its_tolerance(tmp_path):
    # end keeps t <= end + 1e-9: a sample exactly on that bound is kept.
    path = write_bag(tmp_path / 'b', MS, MS)
    t = analyze(path, figures=False, samples=True).t
    end = t[4] - 1e-9
    assert end + 1e-9 == t[4]
    assert analyze(path, figures=False, samples=True, end=end).metrics['samples'] == 5


def test_a_state_later_than_the_horizon_is_left_out_and_said(tmp_path):
    # 8 s of states in order (several chunks), then one stamped 0.5005 s, recorded after states
    # 7.5 s newer: a stream cannot sort it in (the whole run would); every other one is kept.
    times = np.arange(8000) * 1e-3
    states = [(t, (t, 0.0), (1.0, 0.0)) for t in times] + [(0.5005, (9.0, 0.0), (1.0, 0.0))]
    result = analyze(write_run(tmp_path / 'b', states, times), figures=False, samples=True)
    assert result.warnings == ['1 state or reference samples more than 1 s out of stamp order '
                               'were left out']
    assert len(result.t) == 7999 and not np.any(result.q[:, 0] == 9.0)


def test_a_state_out_of_order_within_the_horizon_is_sorted_in(tmp_path):
    times = np.arange(3000) * 1e-3
    states = [(t, (t, 0.0), (1.0, 0.0)) for t in times if t != 1.0]
    states.insert(1499, (1.0, (1.0, 0.0), (1.0, 0.0)))   # recorded 0.5 s late
    result = analyze(write_run(tmp_path / 'b', states, times), figures=False, samples=True)
    assert result.warnings == [] and len(result.t) == 2999
    np.testing.assert_array_equal(result.q[:, 0], times[:-1])
