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

"""
The plant's command watchdog and input checks, and clean exits of every node, in real time.

A controller that dies leaves the plant with its last command; within command_timeout the
plant must switch to the safe input u = [0, 0] A, say so on ~/status and in its log, keep
publishing, and recover when valid commands return. Commands with NaN, infinities or the wrong
length are counted and never applied.
"""

import math
import signal
import sys
import time

from debc_ros.nodes import launcher
from debc_ros.nodes.conversions import stamped_from_msg
from debc_ros.nodes.plant_simulator import SAFE_INPUT
import node_harness as harness
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray


nodes, probe, wait_until = harness.nodes, harness.probe, harness.wait_until

pytestmark = pytest.mark.ros

COMMAND_TIMEOUT = 0.1
# Allowance for the plant's scheduling on a loaded machine, on top of command_timeout.
DETECTION_SLACK = 0.4
# Allowance for delivery to the probe, a Python subscriber in the test process that takes the
# plant's 1 kHz states too: on a loaded machine it has lagged about 0.9 s behind the plant.
DELIVERY_SLACK = 2.0


def status_of(topic) -> dict:
    last = topic.last()
    return {} if last is None else stamped_from_msg(last).as_dict()


def command(*values: float) -> Float64MultiArray:
    msg = Float64MultiArray()
    msg.data = list(values)
    return msg


def test_watchdog_applies_safe_input_and_bad_commands_are_ignored(nodes, probe):
    states = probe.subscribe('/joint_states', JointState)
    status = probe.subscribe('/plant_simulator/status', Float64MultiArray)
    plant = nodes('plant_simulator', command_timeout=COMMAND_TIMEOUT)
    generator = nodes('trajectory_generator')
    controller = nodes('controller', controller_type='debc')
    wait_until(lambda: status_of(status).get('state') == harness.RUNNING
               and status_of(status).get('steps', 0) > 200, 30.0, 'the realtime loop running')

    # NaN, infinite and wrong-length commands: counted, logged, never applied.
    publisher = probe.publisher('/controller/commands', Float64MultiArray)
    probe.wait_for_subscriber('/controller/commands', count=1)
    wait_until(lambda: publisher.get_subscription_count() >= 1, harness.DISCOVERY_TIMEOUT,
               'the plant subscribed to the test publisher')
    bad = [command(math.nan, 0.0), command(0.0, math.inf), command(-math.inf, math.nan),
           command(1.0), command(1.0, 2.0, 3.0), command()]
    for msg in bad:
        publisher.publish(msg)
    wait_until(lambda: status_of(status).get('rejected_nonfinite') == 3
               and status_of(status).get('rejected_length') == 3, 10.0, 'the rejections counted')
    assert status_of(status)['state'] == harness.RUNNING
    assert 'command refused' in plant.log()

    # The controller dies: the safe input within command_timeout, reported, still publishing.
    # The plant's log line times the trip on the wall clock; the probe times the report's arrival.
    trip = 'no valid command for'
    killed_wall, killed_at = time.time(), time.monotonic()
    controller.send(signal.SIGKILL)
    controller.wait()
    wait_until(lambda: status_of(status).get('state') == harness.COMMAND_TIMEOUT,
               COMMAND_TIMEOUT + 5.0, 'the command timeout on ~/status')
    tripped = wait_until(lambda: [t for t in plant.logged_at(trip) if t >= killed_wall], 5.0,
                         'the trip in the plant log')[0] - killed_wall
    first_safe = next(i for i in range(len(status.received))
                      if status.received[i] >= killed_at
                      and stamped_from_msg(status.messages(i)[0]).as_dict()['state']
                      == harness.COMMAND_TIMEOUT)
    reported = status.received[first_safe] - killed_at
    print(f'tripped {tripped:.3f} s, reported {reported:.3f} s after the kill')
    assert tripped <= COMMAND_TIMEOUT + DETECTION_SLACK, f'tripped {tripped:.3f} s after kill'
    assert reported <= tripped + DELIVERY_SLACK, f'reported {reported:.3f} s after kill'
    count = len(states)
    wait_until(lambda: len(states) > count + 100, 5.0, 'states after the fault')
    recent = states.messages(len(states) - 50)
    assert all(tuple(m.effort) == SAFE_INPUT for m in recent), 'the safe input is u = [0, 0]'
    assert f'no valid command for {COMMAND_TIMEOUT:g} s: zero current and the holding brake' \
        in plant.log()
    # At least this trip; a starved realtime loop may also have tripped before the kill.
    assert status_of(status)['watchdog_trips'] >= 1

    # Valid commands again: the fault clears and they are applied.
    def recovered():
        publisher.publish(command(0.5, -0.5))
        last = states.last()
        return status_of(status).get('state') == harness.RUNNING and last is not None \
            and tuple(last.effort) == (0.5, -0.5)
    wait_until(recovered, 10.0, 'recovery with valid commands', poll=0.005)
    assert 'watchdog fault is cleared' in plant.log()

    efforts = [tuple(m.effort) for m in states.messages()]
    assert all(math.isfinite(v) for e in efforts for v in e)
    assert all(len(e) == 2 for e in efforts)
    for process in (generator, plant):
        process.send(signal.SIGTERM)
    assert generator.wait() == 0 and plant.wait() == 0


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
@pytest.mark.parametrize('mode', ['realtime', 'lockstep'])
def test_every_node_exits_cleanly_on_signal_while_running(nodes, probe, mode, signum):
    status = probe.subscribe('/plant_simulator/status', Float64MultiArray)
    started = [nodes(module, mode=mode)
               for module in ('plant_simulator', 'trajectory_generator', 'controller')]
    wait_until(lambda: status_of(status).get('state') == harness.RUNNING
               and status_of(status).get('steps', 0) > 100, 30.0, 'the loop running')
    for process in started:
        process.send(signum)
    for process in started:
        assert process.wait() == 0, f'{process.module} exit status\n{process.log()}'
        assert 'Traceback' not in process.log(), process.log()


def test_help_prints_parameters_and_exits_0(tmp_path):
    expected = {'plant_simulator': ['command_timeout', 'arm.mass', 'disturbance.phi.amplitudes',
                                    'u = [0, 0] A'],
                'trajectory_generator': ['phi.amplitude', 'ell.offset', 'lookahead'],
                'controller': ['controller_type', 'debc.gamma', 'smc.lambda1', 'adaptive.k1',
                               'computed_torque.k4', 'debc.preset']}
    runs = {module: launcher.Process([sys.executable, '-m', f'debc_ros.nodes.{module}', flag],
                                     tmp_path / f'{module}-help.log', cwd=harness.ROOT)
            for module, flag in zip(expected, ('--help', '-h', '--help'))}
    for module, run in runs.items():
        assert run.wait(60) == 0
        out = run.log_text()
        assert out.startswith(f'usage: {module}')
        for word in expected[module]:
            assert word in out, f'{module} --help lacks {word}'


def test_lockstep_controller_answers_x0_only_once_its_command_is_heard(nodes, probe):
    """
    A first command nobody hears would stall lockstep: x_0 is re-sent with the same stamp.

    Here the states come before anything subscribes to the commands; once a subscriber
    matches, a re-sent x_0 must still be answered.
    """
    from debc_ros.nodes.conversions import joint_state_cdr
    from rosgraph_msgs.msg import Clock
    states = probe.publisher('/joint_states', JointState)
    clock = probe.publisher('/clock', Clock)
    reference = probe.subscribe('/reference', Float64MultiArray)
    nodes('trajectory_generator', mode='lockstep')
    nodes('controller', mode='lockstep')
    probe.wait_for_subscriber('/joint_states')
    probe.wait_for_subscriber('/clock')
    x0 = (math.pi, 0.0, 1.0, 0.0)

    def resend() -> None:
        clock.publish(Clock())
        states.publish(joint_state_cdr(0, x0, SAFE_INPUT))
        time.sleep(0.05)   # the plant's re-send period

    wait_until(lambda: resend() or len(reference) > 0, 30.0, 'the reference of t = 0')
    for _ in range(20):     # a controller with its reference has had x_0 many times
        resend()
    commands = probe.subscribe('/controller/commands', Float64MultiArray)
    probe.wait_matched(commands)
    wait_until(lambda: resend() or len(commands) > 0, 10.0, 'the answer to a re-sent x_0')
    assert len(commands) == 1
