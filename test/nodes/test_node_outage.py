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
A plant that survives: controller outages, resets and fuzzed commands, from separate processes.

The user's view: SIGKILL of the controller, ``ros2 service call /plant_simulator/reset``
(a Trigger client here), ``ros2 topic pub /controller/commands`` (a plain publisher) and
``/diagnostics`` as rqt_robot_monitor reads it.
"""

import math
import random
import signal
import time

from debc_ros import contract
from debc_ros.core.model import DEFAULT_EFFORT_LIMITS, DEFAULT_ELL_LIMITS
from debc_ros.core.reference import SinusoidReference
from debc_ros.core.simulator import simulate
from debc_ros.nodes.conversions import stamped_from_msg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import node_harness as harness
import numpy as np
import pytest
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
from test_node_switching import call

nodes, probe, wait_until = harness.nodes, harness.probe, harness.wait_until

pytestmark = pytest.mark.ros

PLANT = 'plant_simulator'


def status_of(topic) -> dict:
    last = topic.last()
    return {} if last is None else stamped_from_msg(last).as_dict()


def reset(probe):
    client = probe.node.create_client(Trigger, '/plant_simulator/reset')
    assert client.wait_for_service(timeout_sec=harness.DISCOVERY_TIMEOUT), 'no reset service'
    return call(probe, lambda: client.call_async(Trigger.Request()), 'reset')


def plant_parameter(probe, name: str):
    client = AsyncParameterClient(probe.node, PLANT)
    assert client.wait_for_services(timeout_sec=harness.DISCOVERY_TIMEOUT)
    values = call(probe, lambda: client.get_parameters([name]), f'get {name}').values
    return parameter_value_to_python(values[0])


def plant_statuses(diagnostics) -> list:
    return [s for m in diagnostics.messages() for s in m.status
            if s.name.startswith(f'{PLANT}: ')]


def tracking_error(states, status, since_ns: int, until_ns: int
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(stamps (ns, system time), |e_phi| (rad)) of the states stamped in [since_ns, until_ns)."""
    origin = status_of(status)['origin']
    ref = SinusoidReference()
    stamps, errors = [], []
    for msg in states.messages():
        stamp = harness.stamp_ns(msg)
        if since_ns <= stamp < until_ns:
            stamps.append(stamp)
            errors.append(abs(msg.position[0] - ref(stamp / 1e9 - origin).q[0]))
    return np.array(stamps), np.array(errors)


def newest_stamp_ns(states) -> int:
    last = states.last()
    return -1 if last is None else harness.stamp_ns(last)


def test_controller_outage_brakes_keeps_publishing_and_recovers(nodes, probe):
    states = probe.subscribe(contract.JOINT_STATES, JointState)
    status = probe.subscribe(contract.PLANT_STATUS, Float64MultiArray)
    diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
    nodes(PLANT)
    nodes('trajectory_generator')
    controller = nodes('controller')
    wait_until(lambda: status_of(status).get('state') == harness.RUNNING
               and status_of(status).get('steps', 0) > 1500, 30.0, 'the realtime loop')
    assert plant_parameter(probe, 'ell_limits') == list(DEFAULT_ELL_LIMITS)

    controller.send(signal.SIGKILL)
    controller.wait()
    killed, killed_ns = time.monotonic(), time.time_ns()
    wait_until(lambda: status_of(status).get('state') == harness.COMMAND_TIMEOUT, 5.0,
               'the command timeout')
    assert status_of(status)['braking'] == 1.0
    wait_until(lambda: time.monotonic() > killed + 4.0, 10.0, '4 s of outage', poll=0.05)
    # States by their stamps (the plant's grid of the system clock), so that a subscriber that
    # lags behind does not take states from before the trip for outage states.
    since = killed_ns + 500_000_000
    outage = [m for m in states.messages() if harness.stamp_ns(m) > since]
    span = (harness.stamp_ns(outage[-1]) - since) / 1e9
    # Measured outside the plant: it keeps publishing, finite and inside its own end stops.
    assert len(outage) / span >= 900.0, f'{len(outage) / span:.0f} states/s during the outage'
    lo, hi = DEFAULT_ELL_LIMITS
    for msg in outage:
        assert all(math.isfinite(v) for v in (*msg.position, *msg.velocity, *msg.effort))
        assert lo <= msg.position[1] <= hi
        assert tuple(msg.effort) == (0.0, 0.0)
    warned = [s for s in plant_statuses(diagnostics) if s.level == DiagnosticStatus.WARN]
    assert warned and 'braking' in warned[-1].message

    restarted = time.monotonic()
    nodes('controller')
    wait_until(lambda: status_of(status).get('state') == harness.RUNNING, 20.0,
               'commands again')
    # The probe saw the plant running at this system time or later; the window is by the
    # states' stamps, so that a subscriber that lags behind cannot shift it.
    running_ns = time.time_ns()
    to_start = time.monotonic() - restarted
    wait_until(lambda: newest_stamp_ns(states) >= running_ns + 5_000_000_000, 15.0,
               'states of 5 s of tracking', poll=0.05)
    stamps, trace = tracking_error(states, status, running_ns - 500_000_000,
                                   running_ns + 5_000_000_000)
    error = trace[stamps >= running_ns + 4_000_000_000]
    # Back inside debc's steady bound (docs/reproduction.md: RMS 0.0023 rad at 1 kHz) with a
    # realtime allowance, within 5 s of the restart.
    assert error.size > 800 and float(np.sqrt(np.mean(error ** 2))) < 0.02, \
        (f'RMS e_phi {np.sqrt(np.mean(error ** 2)):.4f} rad over {error.size} states, '
         f'{to_start:.1f} s to start; |e_phi| every 0.25 s from 0.5 s before: '
         f'{np.round(trace[::250], 3).tolist()}; plant status {status_of(status)}')
    # The outage's trip, and at most one short one more while the restarted controller joins
    # (a participant joining the loop can stall it on two cores, docs/nodes.md "Fast DDS").
    assert status_of(status)['watchdog_trips'] in (1.0, 2.0), status_of(status)
    assert plant_statuses(diagnostics)[-1].level == DiagnosticStatus.OK


def test_fuzzed_commands_are_counted_and_never_integrated(nodes, probe):
    status = probe.subscribe(contract.PLANT_STATUS, Float64MultiArray)
    states = probe.subscribe(contract.JOINT_STATES, JointState)
    nodes(PLANT, wait_for_first_command=False)
    publisher = probe.publisher(contract.COMMANDS, Float64MultiArray, depth=5000)
    wait_until(lambda: publisher.get_subscription_count() >= 1, harness.DISCOVERY_TIMEOUT,
               'the plant subscribed to the test publisher')
    rng = random.Random(3)
    specials = [math.nan, math.inf, -math.inf]
    sent = {'rejected_length': 0, 'rejected_nonfinite': 0, 'commands': 0}
    for k in range(3000):
        n = rng.choice((0, 1, 2, 2, 2, 3, 7))
        values = [rng.choice((rng.uniform(-1e3, 1e3), 1e308, -1e308, *specials))
                  for _ in range(n)]
        if n != 2:
            sent['rejected_length'] += 1
        elif not all(math.isfinite(v) for v in values):
            sent['rejected_nonfinite'] += 1
        else:
            sent['commands'] += 1
        msg = Float64MultiArray()
        msg.data = values
        publisher.publish(msg)
        time.sleep(0.001)   # a 1 kHz publisher, as a controller
    wait_until(lambda: all(status_of(status).get(k) == v for k, v in sent.items()), 20.0,
               f'the plant to count {sent}, not {status_of(status)}')
    # Every applied input was finite and within the current limits (1e308 saturates).
    u1_max, u2_max = DEFAULT_EFFORT_LIMITS
    for msg in states.messages():
        assert all(math.isfinite(v) for v in (*msg.position, *msg.velocity))
        assert abs(msg.effort[0]) <= u1_max and abs(msg.effort[1]) <= u2_max
    # No model fault: once the fuzzing stops, the watchdog takes over.
    assert status_of(status)['state'] in (harness.RUNNING, harness.COMMAND_TIMEOUT)


@pytest.mark.parametrize('before', ['running', 'timeout', 'fault'])
def test_reset_from_any_state_gives_the_fresh_start_stream(nodes, probe, before):
    """Lockstep: after ~/reset the states are simulate's from x_0 again, to the last bit."""
    unlimited = {'ell_limits': [], 'effort_limits': []}
    run = harness.LockstepRun(nodes, probe, 'debc', plant_params=unlimited)
    status = run.status
    run.wait_for_time(0.3)
    if before == 'timeout':
        run.controller.send(signal.SIGKILL)
        run.controller.wait()
        wait_until(lambda: status_of(status).get('state') == harness.COMMAND_TIMEOUT, 10.0,
                   'the command timeout')
    elif before == 'fault':
        bad = probe.publisher(contract.COMMANDS, Float64MultiArray)
        wait_until(lambda: bad.get_subscription_count() >= 1, harness.DISCOVERY_TIMEOUT,
                   'the plant subscribed to the test publisher')
        run.controller.send(signal.SIGKILL)
        run.controller.wait()
        msg = Float64MultiArray()
        msg.data = [1e308, -1e308]
        bad.publish(msg)
        wait_until(lambda: status_of(status).get('state') == harness.STOPPED, 10.0,
                   'the model fault')
    count = len(run.states)
    answer = reset(probe)
    assert answer.success and 'x0' in answer.message
    if before != 'running':
        run.controller = nodes('controller', mode='lockstep', rate=harness.RATE,
                               controller_type='debc', **contract.PAPER_CONTROLLER)
    # A reset whose response was lost is sent again (call): at least one reset.
    wait_until(lambda: len(run.states) > count and status_of(status).get('resets', 0) >= 1.0,
               10.0, 'the reset')
    wait_until(lambda: harness.stamp_ns(run.states.last()) >= 500 * harness.PERIOD_NS
               and len(run.states) > count + 500, harness.RUN_TIMEOUT, '0.5 s after the reset')
    after = run.states.messages(count)
    stamps = [harness.stamp_ns(m) for m in after]
    first = stamps.index(0)
    unique, seen = [], set()
    for stamp, msg in zip(stamps[first:], after[first:]):
        if stamp not in seen:
            seen.add(stamp)
            unique.append(msg)
    x = np.array([(m.position[0], m.velocity[0], m.position[1], m.velocity[1])
                  for m in unique[:501]])
    sim = simulate('debc', 'disturbed', duration=0.5, rate=harness.RATE, delay_steps=0)
    np.testing.assert_array_equal(x, sim.x)


def test_diagnostics_of_both_nodes_follow_the_standard(nodes, probe):
    """rqt_robot_monitor's view: one status per node, named after it, with its counters."""
    diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
    status = probe.subscribe(contract.PLANT_STATUS, Float64MultiArray)
    nodes(PLANT)
    nodes('trajectory_generator')
    nodes('controller', controller_type='smc')
    wait_until(lambda: status_of(status).get('steps', 0) > 2000, 30.0, 'the loop running')
    wait_until(lambda: {s.name for m in diagnostics.messages() for s in m.status}
               >= {f'{PLANT}: arm', 'controller: law'}, 10.0, 'both statuses')
    by_name = {}
    for m in diagnostics.messages():
        for s in m.status:
            by_name[s.name] = s
    plant, controller = by_name[f'{PLANT}: arm'], by_name['controller: law']
    assert plant.level == DiagnosticStatus.OK and plant.message == 'running'
    values = {k.key: k.value for k in plant.values}
    assert set(contract.PLANT_STATUS_LABELS) <= set(values) and values['state'] == 'running'
    assert plant.hardware_id == 'debc_ros/plant_simulator'
    # smc's preset at 1 kHz with one sample of delay fails the sampled-data check (docs).
    values = {k.key: k.value for k in controller.values}
    assert values['controller_type'] == 'smc' and values['sampled_check'] == 'unstable'
    assert controller.level == DiagnosticStatus.WARN and 'unstable' in controller.message
