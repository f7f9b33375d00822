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

"""The synthetic run the bag tests and benchmarks rely on: every field as its formulas say."""

from debc_ros.bag import read_run
from debc_ros.bag.synthetic import DEFAULT_QOS, write_synthetic_run
import numpy as np
from rosbags.highlevel import AnyReader


def test_every_topic_carries_the_documented_signals(full_run):
    path, counts = full_run
    # The per-sample layout of bags recorded before windows (test/bag/conftest.py).
    assert counts == dict.fromkeys(('/joint_states', '/reference', '/controller/commands',
                                    '/controller/diagnostics', '/controller/loop_stats',
                                    '/plant_simulator/disturbance', '/clock'), 3000)
    run = read_run(path)
    t = np.arange(3000) * 1e-3
    stamp = 100.0 + t
    q_d = np.column_stack([np.pi + 0.3 * np.sin(t), 0.5 + 0.1 * np.sin(0.5 * t)])
    dq_d = np.column_stack([0.3 * np.cos(t), 0.05 * np.cos(0.5 * t)])
    ddq_d = np.column_stack([-0.3 * np.sin(t), -0.025 * np.sin(0.5 * t)])
    lag = 0.05 * np.exp(-t)
    u = np.column_stack([np.cos(t), 0.2 * np.sin(t)])
    w = np.column_stack([0.2 * np.sin(2 * t), 0.1 * np.cos(3 * t)])

    js = run.get('/joint_states')
    np.testing.assert_allclose(js.stamp, stamp, rtol=0, atol=1e-9)
    np.testing.assert_allclose(js.t, stamp, rtol=0, atol=1e-9)
    assert js.names == ('phi', 'ell')
    np.testing.assert_allclose(js.position, q_d + lag[:, None], atol=1e-12)
    np.testing.assert_allclose(js.velocity, dq_d, atol=1e-12)
    np.testing.assert_allclose(js.effort, u, atol=1e-12)

    ref = run.get('/reference')
    np.testing.assert_allclose(ref.stamp, stamp, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ref.values, np.column_stack([q_d, dq_d, ddq_d]), atol=1e-12)

    np.testing.assert_allclose(run.get('/controller/commands').values, u, atol=1e-12)
    diag = run.get('/controller/diagnostics')
    before = t < 2.0
    np.testing.assert_allclose(diag.column('w_hat_phi')[before], 0.95 * w[before, 0],
                               atol=1e-12)
    np.testing.assert_allclose(diag.column('w_hat_ell')[before], 0.95 * w[before, 1],
                               atol=1e-12)
    np.testing.assert_allclose(diag.column('e_phi')[before], lag[before], atol=1e-12)
    np.testing.assert_allclose(diag.column('s_phi')[~before], lag[~before], atol=1e-12)
    np.testing.assert_allclose(diag.column('s_ell')[~before], lag[~before], atol=1e-12)
    stats = run.get('/controller/loop_stats')
    np.testing.assert_array_equal(stats.column('period_ms'), np.ones(3000))
    np.testing.assert_array_equal(stats.column('compute_ms'), np.full(3000, 0.05))
    dist = run.get('/plant_simulator/disturbance')
    np.testing.assert_allclose(dist.values, w, atol=1e-12)
    np.testing.assert_allclose(run.get('/clock').stamp, stamp, rtol=0, atol=1e-9)


def test_defaults_and_the_wire_messages(tmp_path):
    # Five seconds at 1 kHz from bag time 100 s on the five default topics, with the stamps,
    # frame ids and QoS a Fast DDS publisher of the nodes gives.
    counts = write_synthetic_run(tmp_path / 'd')
    assert counts == dict.fromkeys(('/joint_states', '/reference', '/controller/commands',
                                    '/controller/diagnostics',
                                    '/plant_simulator/disturbance'), 5000)
    with AnyReader([tmp_path / 'd']) as reader:
        assert reader.start_time == 100_000_000_000
        assert reader.end_time == 104_999_000_000 + 1
        js = [c for c in reader.connections if c.topic == '/joint_states'][0]
        assert all(c.ext.offered_qos_profiles == [DEFAULT_QOS] for c in reader.connections)
        for i, (connection, timestamp, raw) in enumerate(reader.messages([js])):
            msg = reader.deserialize(raw, connection.msgtype)
            assert timestamp == 100_000_000_000 + i * 1_000_000
            assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (
                100 + i // 1000, (i % 1000) * 1_000_000)
            assert msg.header.frame_id == ''
            assert msg.position.dtype == msg.velocity.dtype == msg.effort.dtype == np.float64
            if i == 1500:
                break


def test_stamps_carry_a_fraction_that_rounds_to_a_whole_second():
    from debc_ros.bag.synthetic import _Serializer
    stamp = _Serializer()._stamp
    for t, expected in ((1.5, (1, 500_000_000)), (1.9999999999, (2, 0)),
                        (0.0000000004, (0, 0)), (1797335336.25, (1797335336, 250_000_000))):
        s = stamp(t)
        assert (s.sec, s.nanosec) == expected, t


def test_the_windowed_layout_keeps_every_row_and_the_wire_details(tmp_path):
    # 7 rows a message: the 3000 samples leave a partial window, flushed at the run's end.
    from debc_ros import contract
    counts = write_synthetic_run(tmp_path / 'w', 3.0, topics=contract.RUN_TOPICS, window=7)
    assert counts[contract.REFERENCE] == counts[contract.TELEMETRY] == 3000 // 7 + 1
    assert counts[contract.PLANT_STATUS] == 30
    run = read_run(tmp_path / 'w')
    t = np.arange(3000) * 1e-3
    np.testing.assert_array_equal(run.reference.stamp, t)
    np.testing.assert_array_equal(run.disturbance.stamp, t)
    status = run.status
    np.testing.assert_array_equal(status.column('state'), np.ones(30))
    np.testing.assert_array_equal(status.column('origin'), np.full(30, 100.0))
    np.testing.assert_allclose(status.column('time'), t[::100], rtol=0, atol=1e-12)
    np.testing.assert_allclose(status.stamp, 100.0 + t[::100], rtol=0, atol=1e-9)
    with AnyReader([tmp_path / 'w']) as reader:
        assert all(c.ext.offered_qos_profiles == [DEFAULT_QOS] for c in reader.connections)
        last = {}
        for connection, timestamp, raw in reader.messages():
            last[connection.topic] = (timestamp, raw, connection.msgtype)
        timestamp, raw, msgtype = last[contract.REFERENCE]
        assert timestamp == 103_000_000_000   # the partial window goes out at the end
        assert len(reader.deserialize(raw, msgtype).data) == (3000 % 7) * 7
        timestamp, raw, msgtype = last[contract.COMMANDS]
        command = reader.deserialize(raw, msgtype)
        assert command.layout.dim == [] and command.layout.data_offset == 0
        assert len(command.data) == 2


def test_a_simulated_run_has_the_per_sample_reference_layout(tmp_path):
    from debc_ros.bag.synthetic import write_simulated_run
    from debc_ros.core.simulator import simulate
    write_simulated_run(tmp_path / 's', simulate('debc', 'disturbed', duration=0.01))
    with AnyReader([tmp_path / 's']) as reader:
        ref = [c for c in reader.connections if c.topic == '/reference'][0]
        _, _, raw = next(iter(reader.messages([ref])))
        layout = reader.deserialize(raw, ref.msgtype).layout
    assert [(d.label, d.size, d.stride) for d in layout.dim] == [('derivative', 3, 6),
                                                                 ('joint', 2, 2)]
    assert layout.data_offset == 1    # the sample's stamp comes first
