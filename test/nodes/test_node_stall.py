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
The realtime plant under its own stall, and its runtime parameters set from another process.

A plant stopped with SIGSTOP is a plant whose process could not run (a blocked publication, a
starved CPU): when it runs again it integrates the periods it missed, with the held command
until that command is command_timeout old and with the timeout action from then on. The plant's
runtime parameters are set the way ``ros2 param set`` sets them, from a process of their own
(tools/ros_tool.py), and must act on the next timeout.
"""

import signal
import time

from debc_ros.nodes.conversions import stamped_from_msg
from debc_ros.nodes.plant_simulator import SAFE_INPUT
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import node_harness as harness
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

nodes, probe, wait_until = harness.nodes, harness.probe, harness.wait_until

pytestmark = pytest.mark.ros
ros_tool = harness.ros_tool

COMMAND_TIMEOUT = 0.1


def statuses(topic) -> list[dict]:
    return [stamped_from_msg(m).as_dict() for m in topic.messages()]


def status_of(topic) -> dict:
    last = topic.last()
    return {} if last is None else stamped_from_msg(last).as_dict()


def start_loop(nodes, probe, **plant_params):
    status = probe.subscribe('/plant_simulator/status', Float64MultiArray)
    plant = nodes('plant_simulator', **plant_params)
    nodes('trajectory_generator')
    controller = nodes('controller', controller_type='debc')
    wait_until(lambda: status_of(status).get('state') == harness.RUNNING
               and status_of(status).get('steps', 0) > 500, 60.0, 'the realtime loop running')
    return plant, controller, status


def test_a_stopped_plant_brakes_from_the_period_its_command_aged(nodes, probe):
    states = probe.subscribe('/joint_states', JointState)
    plant, controller, status = start_loop(nodes, probe, command_timeout=COMMAND_TIMEOUT)
    trips_before = status_of(status)['watchdog_trips']
    first = len(states)
    plant.send(signal.SIGSTOP)
    stopped = time.monotonic()
    time.sleep(0.3)   # the stall itself
    plant.send(signal.SIGCONT)
    stalled = time.monotonic() - stopped
    wait_until(lambda: status_of(status).get('watchdog_trips', 0) > trips_before
               and status_of(status).get('state') == harness.RUNNING, 30.0,
               'the trip of the stall and the commands back')
    count = len(states)
    wait_until(lambda: len(states) > count + 200, 10.0, 'states after the recovery')
    after = statuses(status)[-1]
    assert after['missed_steps'] == 0, f'stopped {stalled:.3f} s: periods were dropped'

    msgs = states.messages(first)
    stamps = [harness.stamp_ns(m) for m in msgs]
    efforts = [tuple(m.effort) for m in msgs]
    assert all(b - a == harness.PERIOD_NS for a, b in zip(stamps, stamps[1:])), \
        'every missed period is integrated and published'
    # The stall's brake: the first run of the safe input. Before it, the last command held.
    zero = efforts.index(SAFE_INPUT)
    held = zero
    while efforts[held - 1] == efforts[zero - 1]:
        held -= 1
    held_periods = zero - held
    braked = next((i for i in range(zero, len(efforts)) if efforts[i] != SAFE_INPUT),
                  len(efforts)) - zero
    print(f'stopped {stalled:.3f} s: command held {held_periods} periods, then the safe input '
          f'for {braked} periods')
    # The command that was held arrived at most a period before the first period it was
    # applied over, or within that period's latch window (0.9 of it): it is 0.1 s old at the
    # start of period held + 99 to held + 101 (one more either side for the float boundary).
    assert 98 <= held_periods <= 102, (held_periods, efforts[held - 2:held + 3])
    # The safe input until the controller answers the caught-up states again.
    assert braked >= (stalled - COMMAND_TIMEOUT) * harness.RATE - 5, braked
    # The stall is one trip. On a loaded two-core machine the controller's catch-up through
    # the stall's backlog may leave one more short gap in the commands right after it (a
    # fresh-clone CI run, 2026-12-24: a second trip 89 ms after the first cleared, 16 ms long,
    # in 1 of 7 runs); never more than that one.
    assert after['watchdog_trips'] - trips_before in (1, 2), after
    during = [s for s in statuses(status) if s['state'] == harness.COMMAND_TIMEOUT]
    assert during and all(s['braking'] == 1.0 for s in during)
    assert f'no valid command for {COMMAND_TIMEOUT:g} s: zero current and the holding brake' \
        in plant.log()


def test_runtime_parameters_of_the_plant_act_when_set_from_another_process(nodes, probe):
    diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
    plant, controller, status = start_loop(nodes, probe)

    done = ros_tool('param', 'set', '/plant_simulator', 'timeout_action', 'zero')
    assert (done.returncode, done.stdout.strip()) == (0, 'Set parameter successful'), done
    done = ros_tool('param', 'set', '/plant_simulator', 'command_timeout', '0.25')
    assert (done.returncode, done.stdout.strip()) == (0, 'Set parameter successful'), done
    done = ros_tool('param', 'get', '/plant_simulator', 'timeout_action')
    assert (done.returncode, done.stdout.strip()) == (0, 'zero'), done
    # Refused with a reason, and nothing changes.
    for name, value, reason in [('timeout_action', 'explode', 'timeout_action'),
                                ('command_timeout', '-1.0', 'command_timeout'),
                                ('rate', '500.0', 'read-only')]:
        done = ros_tool('param', 'set', '/plant_simulator', name, value)
        assert done.returncode == 1 and 'Setting parameter failed' in done.stdout \
            and reason in done.stdout, done
    assert status_of(status)['state'] == harness.RUNNING

    trips = status_of(status)['watchdog_trips']
    # Only the statuses from here on: a ROS tool joining above may have tripped the watchdog
    # once already, while the action was still brake (docs/measurements.md, "Fast DDS").
    since_kill = len(status)
    killed = time.time()
    controller.send(signal.SIGKILL)
    controller.wait()
    wait_until(lambda: status_of(status).get('state') == harness.COMMAND_TIMEOUT, 30.0,
               'the command timeout on ~/status')
    line = 'no valid command for 0.25 s: zero current (u = [0, 0] A)'
    wait_until(lambda: [t for t in plant.logged_at(line) if t >= killed], 10.0,
               f'"{line}" in the plant log')
    count = len(status)
    wait_until(lambda: len(status) > count + 5, 10.0, 'status during the timeout')
    during = [s for s in statuses(status)[since_kill:] if s['state'] == harness.COMMAND_TIMEOUT]
    assert all(s['braking'] == 0.0 for s in during), 'zero current: no holding brake'
    assert status_of(status)['watchdog_trips'] == trips + 1

    def zero_current_reported():
        warned = [s for m in diagnostics.messages() for s in m.status
                  if s.name == 'plant_simulator: arm' and s.level == DiagnosticStatus.WARN]
        return warned and warned[-1]
    warned = wait_until(zero_current_reported, 10.0, 'the timeout on /diagnostics')
    assert warned.message == 'command timeout: zero current'
    values = {kv.key: kv.value for kv in warned.values}
    assert values['timeout_action'] == 'zero' and values['braking'] == '0'


# What ros2cli does to a running graph, in the order a user might: each joins as a new
# participant at Fast DDS's defaults (shared memory and UDP) and leaves.
JOINS = [('param', 'set', '/controller', 'controller_type', 'smc'),
         ('topic', 'echo', '/joint_states', '0.5'),
         # The graph after discovery: the joiner learns the three nodes' names over the
         # discovery of their endpoints, which may take longer than ros2cli's 0.5 s spin.
         ('node', 'list', '--wait-for', '3'),
         ('param', 'get', '/controller', 'controller_type'),
         ('service', 'call', '/plant_simulator/list_parameters',
          'rcl_interfaces/srv/ListParameters'),
         ('topic', 'echo', '/joint_states', '0.5', '--kill'),
         ('param', 'set', '/controller', 'controller_type', 'debc')]


def test_ros_tools_joining_a_realtime_loop_do_not_stall_it(nodes, probe):
    # A joiner's shared-memory port used to stall the node that first sent to it for 333 ms
    # (eProsima/Fast-DDS#6535): bench_join.py saw the subscriber's states stop for 334-345 ms
    # and the watchdog trip 7-29 times in 140 joins. The nodes talk UDP only, so they never
    # open such a port: they map no Fast DDS shared memory, and no gap in the states comes near
    # a third of a second (over UDP the longest in 840 bench joins was 158 ms). Trips are
    # reported, not asserted: 1-2 joins in 140 still trip it on these 2 cores (docs/nodes.md).
    states = probe.subscribe('/joint_states', JointState)
    plant, controller, status = start_loop(nodes, probe, command_timeout=COMMAND_TIMEOUT)
    generator = next(p for p in nodes.started if p.module == 'trajectory_generator')
    before, first = status_of(status), len(states)
    outputs = []
    for round_ in range(2):
        for args in JOINS:
            done = ros_tool(*args)
            killed = '--kill' in args and done.returncode == -signal.SIGKILL
            assert done.returncode == 0 or killed, (args, done.stdout, done.stderr)
            outputs.append((args, done.stdout.strip().splitlines()[-1:]))
    assert [out for args, out in outputs if args[:2] == ('param', 'get')] == [['smc']] * 2
    assert all(out for args, out in outputs if args[0] == 'node'), outputs
    count = len(status)
    wait_until(lambda: len(status) > count + 3, 10.0, 'the status after the joins')
    after = status_of(status)
    changed = {name: after[name] - before[name]
               for name in ('watchdog_trips', 'missed_steps', 'steps')}
    arrivals = states.received[first:]
    longest = max(b - a for a, b in zip(arrivals, arrivals[1:]))
    print(f'{len(outputs)} joins: {changed}, longest gap between states {longest * 1e3:.1f} ms')
    assert after['state'] == harness.RUNNING and changed['missed_steps'] == 0, changed
    assert longest < 0.25, f'the states stopped for {longest:.3f} s: {changed}'
    for process in (plant, controller, generator):
        assert process.fastdds_shm_segments() == [], (process.module, process.log())
