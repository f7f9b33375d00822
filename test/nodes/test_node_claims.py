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

"""What docs/nodes.md says of the controller, checked on real processes."""

import math
import os
import signal
import struct
import time

from debc_ros import contract
from debc_ros.core.controllers import make_controller
from debc_ros.core.model import UNLIMITED
from debc_ros.core.reference import SinusoidReference
from debc_ros.nodes import runtime
from debc_ros.nodes.conversions import reference_window_msg, stamped_from_msg, window_from_msg
import node_harness as harness
import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from test_node_switching import client_for, set_parameter

nodes, probe, wait_until = harness.nodes, harness.probe, harness.wait_until

pytestmark = pytest.mark.ros


def status_of(topic) -> dict:
    last = topic.last()
    return {} if last is None else stamped_from_msg(last).as_dict()


def test_a_gain_change_takes_effect_at_the_next_sample(nodes, probe):
    """Check with smc, which keeps no state: every command after the change is the new law's."""
    run = harness.LockstepRun(nodes, probe, 'smc')
    client = client_for(probe)
    run.wait_for_time(0.5)
    asked = len(run.commands)
    assert set_parameter(probe, client, 'smc.lambda1', 30.0).successful
    run.wait_for_time(1.0)
    run.stop(signal.SIGINT)
    states = run.samples(1.0)
    u = np.array(run.command_values(len(states)))
    ref = SinusoidReference()
    old, new = (make_controller('smc', 1.0 / harness.RATE, None, limits=UNLIMITED,
                                **({'lambda1': value} if value else {}))
                for value in (None, 30.0))
    agree_old, agree_new = [], []
    for k, (stamp, msg, _) in enumerate(states):
        t = k * (1.0 / harness.RATE)
        x = (msg.position[0], msg.velocity[0], msg.position[1], msg.velocity[1])
        agree_old.append(tuple(old.update(t, x, ref(t))) == tuple(u[k]))
        agree_new.append(tuple(new.update(t, x, ref(t))) == tuple(u[k]))
    k_c = agree_new.index(True)
    assert k_c >= asked - 1, 'the gain changed before the request'
    assert all(agree_old[:k_c]) and all(agree_new[k_c:]), 'one change, for good'
    assert not any(agree_old[k_c:])


def test_loop_statistics_of_a_realtime_run(nodes, probe, tmp_path):
    telemetry = probe.subscribe(contract.TELEMETRY, Float64MultiArray)
    status = probe.subscribe(contract.PLANT_STATUS, Float64MultiArray)
    loop = [nodes('plant_simulator'), nodes('controller')]
    beside = [nodes('trajectory_generator'), nodes('recorder', '-o', str(tmp_path / 'bag'))]
    probe.wait_matched(telemetry)
    wait_until(lambda: len(telemetry) >= 150, 60.0, '3 s of telemetry')
    # Placement at the defaults (docs/nodes.md): every thread of the plant and the controller
    # on the last usable CPU, of the generator and the recorder on the one before it.
    usable = sorted(os.sched_getaffinity(0))
    for process in loop:
        assert process.thread_cpus() == {frozenset(usable[-1:])}, process.module
    for process in beside:
        assert process.thread_cpus() == {frozenset(usable[-2:-1] or usable)}, process.module
    rows = []
    for msg in telemetry.messages(50):
        columns, block = window_from_msg(msg)
        rows.append(block)
    table = np.vstack(rows)
    col = {name: table[:, i] for i, name in enumerate(columns)}
    assert columns[:3] == ('t', 'w_hat_phi', 'w_hat_ell')
    assert columns[3:] == contract.LOOP_STATS_LABELS
    # Plant time advances by whole periods (a state replaced by a newer one before the
    # controller took it leaves a gap: realtime answers the newest state only).
    steps = np.diff(col['t']) * harness.RATE
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    assert np.all(np.round(steps) >= 1)
    # period: wall time between answered samples, their plant-time spacing on average.
    assert np.mean(col['period'][1:]) == pytest.approx(np.mean(steps) / harness.RATE, rel=0.05)
    # The command goes out after the state arrived and the law ran.
    assert np.all(col['latency'] >= col['arrival']) and np.all(col['arrival'] > 0.0)
    assert np.all(col['latency'] >= col['exec_time'])
    assert np.median(col['exec_time']) < np.median(col['period'])
    assert np.all(col['ref_offset'] == 0.0)
    for counter in ('overruns', 'stale_states', 'skipped'):
        assert np.all(np.diff(col[counter]) >= 0.0), counter
    assert status_of(status)['state'] == harness.RUNNING


def strictest_wakeup_latency() -> int | None:
    """Return the request in force (us), as the kernel reports it; None if it may not be read."""
    try:
        return struct.unpack('=i', runtime.CPU_DMA_LATENCY.read_bytes()[:4])[0]
    except OSError:
        return None


def test_cpu_wakeup_latency_holds_the_request_while_the_node_runs(nodes, probe):
    """Read from outside: the kernel's strictest request, before, during and after the run."""
    before = strictest_wakeup_latency()
    status = probe.subscribe(contract.PLANT_STATUS, Float64MultiArray)
    plant = nodes('plant_simulator', cpu_wakeup_latency=7)
    # The request is made (and said) before the node spins, so before its first status.
    wait_until(lambda: len(status) > 0, harness.DISCOVERY_TIMEOUT, "the plant's status")
    if before is None:
        # Not root: the node says so and runs at the kernel's choice.
        assert 'cpu_wakeup_latency 7 not applied (PermissionError' in plant.log()
    else:
        assert 'every CPU wakes within 7 us while this node runs' in plant.log()
        assert strictest_wakeup_latency() == min(before, 7)
    assert plant.stop(signal.SIGINT) == 0
    assert strictest_wakeup_latency() == before


def test_the_controller_never_publishes_a_non_finite_command(nodes, probe):
    """A finite but absurd state (1e308 rad/s) makes the law overflow: nothing is published."""
    from diagnostic_msgs.msg import DiagnosticArray
    commands = probe.subscribe(contract.COMMANDS, Float64MultiArray)
    diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)

    def nonfinite() -> int:
        """Give the controller's count of non-finite inputs, from its newest /diagnostics."""
        counts = [int(v.value) for msg in diagnostics.messages() for s in msg.status
                  for v in s.values if v.key == 'nonfinite']
        return counts[-1] if counts else 0

    # computed torque keeps no state, so the next sane state gets a sane command again.
    controller = nodes('controller', controller_type='computed_torque')
    states = probe.publisher(contract.JOINT_STATES, JointState)
    references = probe.publisher(contract.REFERENCE, Float64MultiArray)
    wait_until(lambda: states.get_subscription_count() >= 1
               and references.get_subscription_count() >= 1, harness.DISCOVERY_TIMEOUT,
               'the controller subscribed')
    probe.wait_matched(commands)
    ref = SinusoidReference()
    references.publish(reference_window_msg([(k / 1000, ref(k / 1000)) for k in range(50)]))
    stamp = time.time_ns() // 1_000_000 * 1_000_000
    for k, phi_dot in enumerate((0.0, 1e308, 0.0)):
        msg = JointState(name=['phi', 'ell'], position=[math.pi, 1.0], velocity=[phi_dot, 0.0],
                         effort=[0.0, 0.0])
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp + k * 1_000_000,
                                                                1_000_000_000)
        states.publish(msg)
        wait_until(lambda: nonfinite() > 0 or len(commands) > k - (k > 1), 10.0,
                   f'the controller to handle state {k}')
    wait_until(lambda: len(commands) >= 2, 10.0, 'the command for the last state')
    values = [tuple(m.data) for m in commands.messages()]
    assert len(values) == 2 and all(math.isfinite(v) for u in values for v in u)
    assert nonfinite() == 1
    assert 'returned a non-finite input' in controller.log()
