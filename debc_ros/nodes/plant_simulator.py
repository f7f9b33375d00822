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
``/plant_simulator``: the simulated telescopic arm (core ArmPlant) on ROS topics.

Timing, the same in words as :func:`debc_ros.core.simulator.simulate`:

* ``lockstep``: the plant publishes x_k on ``/joint_states`` (and ``/clock`` = t_k every
  ``clock_every`` steps: each message costs about 0.1 ms of CPU, so a 1 kHz clock would slow the
  loop; use_sim_time nodes see time advance in those increments) and waits. The next valid
  command is the one the controller computed from x_k; the plant integrates one RK4
  step over [t_k, t_k+1) with it held (zero-order hold) and publishes x_k+1. This is
  ``simulate(delay_steps=0)`` and it does not depend on load. Until the first command arrives
  x_0 and t_0 = 0 are re-sent every 50 ms (wall clock), so nodes that are still discovering each
  other miss nothing.
* ``realtime``: a wall-clock timer ticks at ``rate`` on a grid of the system clock. At each tick
  the plant integrates the last period with the input it latched at the previous tick, publishes
  the state stamped with the tick's grid time, then latches the newest valid command: a digital
  to analog converter with a zero-order hold, so a command computed from x_k is applied over
  [t_k+1, t_k+2), ``simulate(delay_steps=1)``. A late tick integrates the missed steps.

Watchdog: after the first command, if no valid command arrives for ``command_timeout`` s (wall
clock), the plant applies the safe input u = [0, 0] A (zero current: no actuator torque or
force), reports ``state`` 2 on ``~/status`` and logs a warning; in lockstep it then advances at
real-time pace so that the fault is visible. The next valid command ends the fault. NaN,
infinite or wrong-length commands are never applied: they are counted on ``~/status`` and
logged at most once per second. If the model fails (PlantStateError: ell <= 0 or a non-finite
state) the plant stops integrating for good, logs the error, reports ``state`` 3 and stays up.
"""

from __future__ import annotations

from dataclasses import fields
import math
import time

from debc_ros.core.disturbance import (AxisDisturbance, Disturbance, disturbance_case,
                                       disturbance_from_lists)
from debc_ros.core.model import (ArmParameters, ArmPlant, lumped_disturbance, PlantStateError,
                                 TRUE_PARAMETERS)
from debc_ros.core.params import ParameterError, ParamSpec
from debc_ros.nodes.conversions import (command_from_msg, CommandLengthError,
                                        CommandValueError, DEPTH, fill_stamped, joint_state_msg,
                                        ns_to_time, stamped_array_msg)
from debc_ros.nodes.runtime import aligned_start_ns, run, SetupNode, wall_clock
from debc_ros.nodes.schema import COMMON_PARAMETERS, describe, NodeParameters, usage
from rclpy.duration import Duration
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

__all__ = ['PLANT_PARAMETERS', 'PlantSimulator', 'SAFE_INPUT', 'STATUS_LABELS',
           'declared_parameters', 'main']

# Zero current: the actuators exert no torque or force; the arm is left to gravity and springs.
SAFE_INPUT = (0.0, 0.0)

WAITING, RUNNING, COMMAND_TIMEOUT, STOPPED, FINISHED = 0, 1, 2, 3, 4
STATE_NAMES = {WAITING: 'waiting for the first command', RUNNING: 'running',
               COMMAND_TIMEOUT: 'command timeout, safe input applied',
               STOPPED: 'stopped after a plant state error',
               FINISHED: 'finished at end_time, every state acknowledged'}
STATUS_LABELS = ('state', 'commands', 'rejected_nonfinite', 'rejected_length', 'watchdog_trips',
                 'steps', 'late_ticks', 'missed_steps', 'held_commands')
DISTURBANCE_LABELS = ('w_phi', 'w_ell')

# Realtime: at most this many missed periods are integrated at one late tick; the rest are
# dropped (counted as missed_steps) so that a stalled process does not burst for seconds.
MAX_CATCHUP = 100
# Lockstep: x_0 is re-sent at this period (s, wall clock) until the first command arrives.
RESEND_PERIOD = 0.05

PLANT_PARAMETERS = (
    ParamSpec('rate', 1000.0, 'integration and publishing rate (Hz); one RK4 step per period',
              1.0, 10000.0, read_only=True),
    ParamSpec('case', 'disturbed', "external disturbance: the paper's cases or the "
              'disturbance.* parameters', read_only=True,
              choices=('nominal', 'disturbed', 'custom')),
    ParamSpec('x0', [math.pi, 0.0, 1.0, 0.0],
              'initial state [phi, phi_dot, ell, ell_dot] (rad, rad/s, m, m/s), at rest',
              read_only=True),
    ParamSpec('command_timeout', 0.1,
              'wall-clock time (s) without a valid command before the safe input u = [0, 0] A',
              1.0e-3, 3600.0),
    ParamSpec('wait_for_first_command', True,
              'realtime: hold x0 (time frozen) until the first valid command arrives',
              read_only=True),
    ParamSpec('status_rate', 10.0, 'publishing rate (Hz, wall clock) of ~/status; it is also '
              'published at every change of state', 0.1, 1000.0, read_only=True),
    ParamSpec('publish_disturbance', True, 'publish ~/disturbance at every step',
              read_only=True),
    ParamSpec('clock_every', 10, 'lockstep: publish /clock every this many steps (and with x_0)',
              1, 100000, read_only=True),
    ParamSpec('wait_for_subscribers', 0,
              'publish nothing until /joint_states has this many subscribers, so that a '
              'recorder started first misses no state', 0, 1000, read_only=True),
    ParamSpec('ack_every', 0,
              'lockstep: every this many steps, wait until every subscriber has acknowledged '
              'the states sent, so a slow subscriber (a recorder) loses nothing; 0: never',
              0, 100000, read_only=True),
    ParamSpec('recorder_lag', 0,
              'lockstep: never run more than this many states ahead of what /recorder/status '
              'says the recorder wrote, so that it can drop nothing; 0: do not wait',
              0, 1000000, read_only=True),
    ParamSpec('end_time', 0.0,
              'lockstep: stop advancing at this plant time (s), wait for every acknowledgement '
              'and report state 4 (finished); 0: run until stopped', 0.0, 1.0e9, read_only=True),
)

# Lockstep: the longest wait (s) for subscribers to acknowledge states, during and at the end.
ACK_TIMEOUT = 5.0
FINISH_ACK_TIMEOUT = 30.0


def _arm_specs() -> tuple[ParamSpec, ...]:
    positive = {'mass', 'alpha_m', 'k_m'}
    units = {'mass': 'kg', 'alpha_m': 'N m/A', 'alpha_s': 'N m/rad', 'alpha_f': 'N m s/rad',
             'k_m': 'N/A', 'k_s': 'N/m', 'k_f': 'N s/m', 'gravity': 'm/s^2'}
    return tuple(ParamSpec(f.name, float(getattr(TRUE_PARAMETERS, f.name)),
                           f'true arm coefficient {f.name} ({units.get(f.name, "")}) of '
                           f'(28)-(29)', 1.0e-12 if f.name in positive else 0.0, 1.0e6,
                           read_only=True)
                 for f in fields(ArmParameters))


ARM_PARAMETERS = _arm_specs()

AXIS_DISTURBANCE_PARAMETERS = (
    ParamSpec('amplitudes', [], 'sinusoid amplitudes (rad/s^2 for phi, m/s^2 for ell)',
              read_only=True),
    ParamSpec('frequencies', [], 'sinusoid frequencies (Hz), one per amplitude', 0.0, None,
              read_only=True),
    ParamSpec('phases', [], 'sinusoid phases (rad); empty: all 0', read_only=True),
    ParamSpec('constant', 0.0, 'constant part', read_only=True),
    ParamSpec('step', 0.0, 'step height, from step_time on', read_only=True),
    ParamSpec('step_time', 0.0, 'step time (s of plant time)', 0.0, None, read_only=True),
)


def declared_parameters() -> dict[str, ParamSpec]:
    """Every parameter /plant_simulator declares, by full name, for docs and config checks."""
    table = {s.name: s for s in COMMON_PARAMETERS + PLANT_PARAMETERS}
    table.update({'arm.' + s.name: s for s in ARM_PARAMETERS})
    for axis in ('phi', 'ell'):
        table.update({f'disturbance.{axis}.{s.name}': s for s in AXIS_DISTURBANCE_PARAMETERS})
    return table


HELP = usage(
    'plant_simulator',
    'Simulated telescopic arm: publishes /joint_states, /plant_simulator/disturbance, '
    '/plant_simulator/status (and /clock in lockstep); subscribes /controller/commands. '
    'Safe input on command timeout: u = [0, 0] A.',
    [('parameters', describe(COMMON_PARAMETERS + PLANT_PARAMETERS)),
     ('true arm (read-only)', describe(ARM_PARAMETERS, 'arm.')),
     ('custom disturbance per axis (case:=custom)',
      describe(AXIS_DISTURBANCE_PARAMETERS, 'disturbance.phi.')
      + describe(AXIS_DISTURBANCE_PARAMETERS, 'disturbance.ell.'))])


class PlantSimulator(SetupNode):
    """The arm, its disturbance and the command watchdog; all physics lives in ArmPlant."""

    def __init__(self, **node_options) -> None:
        super().__init__('plant_simulator', **node_options)

    def _setup(self) -> None:
        self.params = NodeParameters(self)
        p = self.params.declare(COMMON_PARAMETERS + PLANT_PARAMETERS)
        arm = self.params.declare(ARM_PARAMETERS, 'arm.')
        axes = {axis: self.params.declare(AXIS_DISTURBANCE_PARAMETERS, f'disturbance.{axis}.')
                for axis in ('phi', 'ell')}
        self.params.install()

        self.lockstep = p['mode'] == 'lockstep'
        self.period_ns = round(1e9 / p['rate'])
        self.dt = 1.0 / p['rate']
        try:
            params = ArmParameters(**arm)
            disturbance = (Disturbance(*(self._axis(axes[a]) for a in ('phi', 'ell')))
                           if p['case'] == 'custom' else disturbance_case(p['case']))
            if len(p['x0']) != 4:
                msg = f'x0 must have 4 elements [phi, phi_dot, ell, ell_dot], got {p["x0"]}'
                raise ParameterError(msg)
            self.plant = ArmPlant(params, disturbance, tuple(p['x0']), 0.0)
        except (ValueError, PlantStateError) as error:
            raise ParameterError(str(error)) from None

        self._state = WAITING
        self._counts = dict.fromkeys(STATUS_LABELS[1:], 0)
        self._applied = SAFE_INPUT     # input of the step that ended at the current state
        self._latched = SAFE_INPUT     # realtime: input for the step now running
        self._latest = None            # newest valid command
        self._fresh = False            # realtime: a command arrived since the last latch
        self._last_command = 0.0       # time.monotonic() of the newest valid command
        self._stamp_ns = 0             # stamp of the current state
        self._k = 0                    # steps integrated: plant time is k / rate, as simulate's
        self._waiting_since = time.monotonic()
        self._pace_timer = None
        self._clock_every = p['clock_every']

        self._js = JointState()
        self._js_pub = self.create_publisher(JointState, '/joint_states', DEPTH)
        self._dist_msg = stamped_array_msg(DISTURBANCE_LABELS)
        self._dist_pub = (self.create_publisher(Float64MultiArray, '~/disturbance', DEPTH)
                          if p['publish_disturbance'] else None)
        self._status_msg = stamped_array_msg(STATUS_LABELS)
        self._status_pub = self.create_publisher(Float64MultiArray, '~/status', 10)
        self._clock_pub = self.create_publisher(Clock, '/clock', 10) if self.lockstep else None
        self._clock_msg = Clock()
        # Realtime only ever applies the newest command; lockstep must see every one.
        self.create_subscription(Float64MultiArray, '/controller/commands', self._on_command,
                                 DEPTH if self.lockstep else 10)
        self.wall = wall_clock()
        self.create_timer(1.0 / p['status_rate'], self._publish_status, clock=self.wall)
        self._pending = None           # lockstep: a command waiting for the recorder
        self._recorded = 0             # /joint_states messages the recorder reports written
        if self.lockstep and p['recorder_lag'] > 0:
            self.create_subscription(Float64MultiArray, '/recorder/status', self._on_recorder, 10)

        if self.lockstep:
            self.create_timer(min(RESEND_PERIOD, p['command_timeout'] / 4.0), self._housekeeping,
                              clock=self.wall)
        else:
            self._grid_ns = aligned_start_ns(self.period_ns) - self.period_ns
            self._stamp_ns = self._grid_ns
            self.create_timer(self.dt, self._on_tick, clock=self.wall)
        self.get_logger().info(
            f'{p["mode"]} at {p["rate"]:g} Hz, case {p["case"]}, x0 {p["x0"]}; safe input on '
            f'command timeout ({p["command_timeout"]:g} s): u = [0, 0] A')

    @staticmethod
    def _axis(values: dict) -> AxisDisturbance:
        return disturbance_from_lists(values['amplitudes'], values['frequencies'],
                                      values['phases'], values['constant'], values['step'],
                                      values['step_time'])

    # Commands and the watchdog.

    def _on_command(self, msg: Float64MultiArray) -> None:
        try:
            u = command_from_msg(msg)
        except CommandLengthError as error:
            self._counts['rejected_length'] += 1
            self.get_logger().warning(f'command refused: {error}', throttle_duration_sec=1.0)
            return
        except CommandValueError as error:
            self._counts['rejected_nonfinite'] += 1
            self.get_logger().warning(f'command refused: {error}', throttle_duration_sec=1.0)
            return
        self._counts['commands'] += 1
        self._latest = u
        self._fresh = True
        self._last_command = time.monotonic()
        if self._state in (STOPPED, FINISHED):
            return
        if self._state != RUNNING:
            self._set_state(RUNNING)
        if self.lockstep:
            self._stop_pacing()
            self._pending = u
            self._advance_pending()

    def _recorder_ready(self) -> bool:
        lag = self.params['recorder_lag']
        return lag <= 0 or self._counts['steps'] - self._recorded < lag

    def _advance_pending(self) -> None:
        """Lockstep: apply the pending command unless the recorder is too far behind."""
        if self._pending is None:
            return
        if not self._recorder_ready():
            self._waiting_since = time.monotonic()
            return
        u, self._pending = self._pending, None
        self._advance(u)

    def _on_recorder(self, msg: Float64MultiArray) -> None:
        names = msg.layout.dim[0].label.split(',') if msg.layout.dim else []
        if '/joint_states' in names:
            self._recorded = int(msg.data[msg.layout.data_offset + names.index('/joint_states')])
            self._advance_pending()

    def _set_state(self, state: int) -> None:
        previous, self._state = self._state, state
        log = self.get_logger()
        if state == COMMAND_TIMEOUT:
            self._counts['watchdog_trips'] += 1
            log.warning(f'no valid command for {self.params["command_timeout"]:g} s: applying '
                        'the safe input u = [0, 0] A')
        elif state == RUNNING and previous == COMMAND_TIMEOUT:
            log.info('valid commands are back: the watchdog fault is cleared')
        elif state == RUNNING:
            log.info('first valid command: running')
        self._publish_status()

    def _timed_out(self) -> bool:
        return (self._latest is not None
                and time.monotonic() - self._last_command > self.params['command_timeout'])

    def _next_input(self) -> tuple[float, float]:
        """Realtime: the input to latch now, tripping the watchdog when commands stopped."""
        if self._state == RUNNING and self._timed_out():
            self._set_state(COMMAND_TIMEOUT)
        if self._state == RUNNING:
            if not self._fresh:
                self._counts['held_commands'] += 1
            self._fresh = False
            return self._latest
        return SAFE_INPUT

    # Stepping and publishing.

    def _integrate(self, u: tuple[float, float]) -> bool:
        plant = self.plant
        plant.t = self._k * self.dt
        try:
            plant.step(u[0], u[1], self.dt)
        except PlantStateError as error:
            self.get_logger().error(f'plant stopped: {error}')
            self._stop_pacing()
            self._set_state(STOPPED)
            return False
        self._k += 1
        plant.t = self._k * self.dt
        self._applied = u
        self._counts['steps'] += 1
        return True

    def _publish_state(self) -> None:
        self._js_pub.publish(joint_state_msg(self._stamp_ns, self.plant.x, self._applied,
                                             self._js))
        if self._clock_pub is not None and self._k % self._clock_every == 0:
            self._clock_msg.clock = ns_to_time(self._stamp_ns)
            self._clock_pub.publish(self._clock_msg)

    def _publish_disturbance(self, x, u: tuple[float, float], t: float, stamp_ns: int) -> None:
        """Publish w = q_ddot - u at state x and plant time t, u being held from t on."""
        if self._dist_pub is not None and self._dist_pub.get_subscription_count():
            plant = self.plant
            w = lumped_disturbance(plant.params, x, u[0], u[1], *plant.disturbance(t))
            self._dist_pub.publish(fill_stamped(self._dist_msg, stamp_ns / 1e9, w))

    def _advance(self, u: tuple[float, float]) -> None:
        """Lockstep: one step with u, publish the new state, wait for its command."""
        end = self.params['end_time']
        if end > 0.0 and self._k * self.dt >= end - 0.5 * self.dt:
            self._finish()
            return
        x, t, stamp = self.plant.x, self.plant.t, self._stamp_ns
        if self._integrate(u):
            self._stamp_ns += self.period_ns
            self._publish_state()
            self._waiting_since = time.monotonic()
            self._publish_disturbance(x, u, t, stamp)
            every = self.params['ack_every']
            if every and self._k % every == 0:
                self._wait_for_acks()

    def _wait_for_acks(self, seconds: float = 0.0) -> bool:
        """Block until the states sent so far are acknowledged (reliable subscribers only)."""
        seconds = seconds or ACK_TIMEOUT
        timeout = Duration(seconds=seconds)
        acked = self._js_pub.wait_for_all_acked(timeout)
        if self._dist_pub is not None:
            acked = self._dist_pub.wait_for_all_acked(timeout) and acked
        if not acked:
            self.get_logger().warning(f'states not acknowledged within {seconds:g} s',
                                      throttle_duration_sec=1.0)
        return acked

    def _finish(self) -> None:
        """Lockstep at end_time: no more steps; report once every state is acknowledged."""
        if self._state == FINISHED:
            return
        self._stop_pacing()
        self._wait_for_acks(FINISH_ACK_TIMEOUT)
        self._set_state(FINISHED)
        self.get_logger().info(f'finished at t={self._k * self.dt:.6f} s after '
                               f'{self._counts["steps"]} steps')

    def _subscribers_ready(self) -> bool:
        return self._js_pub.get_subscription_count() >= self.params['wait_for_subscribers']

    def _on_tick(self) -> None:
        """Realtime: integrate every period that ended since the last tick, then latch."""
        grid = self.wall.now().nanoseconds // self.period_ns * self.period_ns
        due = (grid - self._grid_ns) // self.period_ns
        if due <= 0 or self._state == STOPPED:
            return
        self._grid_ns = grid
        if due > 1:
            self._counts['late_ticks'] += 1
        if due > MAX_CATCHUP:
            self._counts['missed_steps'] += due - MAX_CATCHUP
            self._stamp_ns += (due - MAX_CATCHUP) * self.period_ns
            due = MAX_CATCHUP
        hold = self.params['wait_for_first_command']
        if self._state == WAITING and not self._subscribers_ready():
            return
        for _ in range(due):
            if not (hold and self._state == WAITING) and not self._integrate(self._latched):
                return
            self._stamp_ns += self.period_ns
            self._publish_state()
            self._latched = self._next_input()
            self._publish_disturbance(self.plant.x, self._latched, self.plant.t, self._stamp_ns)

    def _housekeeping(self) -> None:
        """Lockstep: re-send x_0 until the first command; trip the watchdog when one is late."""
        if self._state == WAITING:
            if self._subscribers_ready():
                self._publish_state()
        elif self._state == RUNNING and self._pending is None and \
                time.monotonic() - self._waiting_since > self.params['command_timeout']:
            self._set_state(COMMAND_TIMEOUT)
            self._pace_timer = self.create_timer(self.dt, self._pace, clock=self.wall)

    def _pace(self) -> None:
        """Lockstep during a command timeout: advance at real-time pace with the safe input."""
        if self._state == COMMAND_TIMEOUT:
            self._advance(SAFE_INPUT)

    def _stop_pacing(self) -> None:
        if self._pace_timer is not None:
            self.destroy_timer(self._pace_timer)
            self._pace_timer = None

    def _publish_status(self) -> None:
        values = (float(self._state), *(float(self._counts[k]) for k in STATUS_LABELS[1:]))
        self._status_pub.publish(fill_stamped(self._status_msg, self._stamp_ns / 1e9, values))

    @property
    def state_name(self) -> str:
        return STATE_NAMES[self._state]


def main(args=None) -> int:
    """Run /plant_simulator until SIGINT or SIGTERM."""
    return run(PlantSimulator, HELP, args)


if __name__ == '__main__':
    raise SystemExit(main())
