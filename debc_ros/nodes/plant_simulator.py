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
``/plant_simulator``: the simulated telescopic arm on ROS topics.

The node only wires topics, timers, the reset service and /diagnostics to a
:class:`debc_ros.nodes.plant_loop.PlantLoop`, which holds the arm, its limits, the timing and
the watchdog. Timing, the same in words as :func:`debc_ros.core.simulator.simulate`:

* ``lockstep``: the plant publishes x_k on ``/joint_states`` (and ``/clock`` = t_k every
  ``clock_every`` steps: each message costs about 0.1 ms of CPU, so a 1 kHz clock would slow the
  loop; use_sim_time nodes see time advance in those increments) and waits. The next valid
  command is the one the controller computed from x_k; the plant integrates one RK4
  step over [t_k, t_k+1) with it held (zero-order hold) and publishes x_k+1. This is
  ``simulate(delay_steps=0)`` and it does not depend on load. Until the first command arrives
  x_0 and t_0 = 0 are re-sent every 50 ms (wall clock), so nodes that are still discovering each
  other miss nothing.
* ``realtime``: a wall-clock timer ticks at ``rate`` on a grid of the system clock. At each tick
  the plant integrates the last period with the input latched for it, publishes the state
  stamped with the tick's grid time, then latches the newest valid command: a digital to analog
  converter with a zero-order hold, so a command computed from x_k is applied over
  [t_k+1, t_k+2), ``simulate(delay_steps=1)``. A command not there at the tick may still come
  until ``latch_phase`` of a period later (docs/nodes.md). A late tick integrates the missed
  steps, each with the input it would have had: the watchdog sees the plant's own stalls.

Watchdog: after the first command, if no valid command arrives for ``command_timeout`` s (wall
clock), the plant applies its ``timeout_action`` (zero current, with the holding brake by
default), reports ``state`` 2 on ``~/status`` and WARN on ``/diagnostics`` and logs a warning;
in lockstep it then advances at real-time pace so that the fault is visible. The next valid
command ends the fault. NaN, infinite or wrong-length commands are never applied: they are
counted on ``~/status`` and logged at most once per second. If the model fails (a non-finite
state) the plant stops integrating, reports ``state`` 3 and ERROR and stays up; ``~/reset``
restores x_0 from any state (docs/nodes.md).
"""

from __future__ import annotations

from dataclasses import fields
import math
import time

from debc_ros.contract import (CLOCK, COMMANDS, DISTURBANCE, DISTURBANCE_LABELS, JOINT_NAMES,
                               JOINT_STATES, PLANT_STATUS, PLANT_STATUS_LABELS, PlantState,
                               RECORDER_STATUS, relative, ROBOT_DESCRIPTION, TIME)
from debc_ros.core.description import arm_urdf
from debc_ros.core.disturbance import (AxisDisturbance, CASES, Disturbance, disturbance_case,
                                       disturbance_from_lists)
from debc_ros.core.model import (ArmParameters, DEFAULT_EFFORT_LIMITS, DEFAULT_ELL_LIMITS,
                                 PlantLimits, PlantStateError, TRUE_PARAMETERS)
from debc_ros.core.params import ParameterError, ParamSpec
from debc_ros.core.run import Run
from debc_ros.nodes.conversions import (command_from_cdr, CommandLengthError,
                                        CommandValueError, DEPTH, fill_stamped, joint_state_cdr,
                                        LATCHED, ns_to_time, stamped_array_msg, stamped_from_msg,
                                        Window)
from debc_ros.nodes.diagnostics import DiagnosticsPublisher
from debc_ros.nodes.plant_loop import PlantLoop, SAFE_INPUT, TIMEOUT_ACTIONS, Update
from debc_ros.nodes.runtime import aligned_start_ns, run, SetupNode, wall_clock
from debc_ros.nodes.schema import describe, LOOP_PARAMETERS, NodeParameters, usage
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.duration import Duration
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR

__all__ = ['PLANT_PARAMETERS', 'PlantSimulator', 'SAFE_INPUT', 'declared_parameters', 'main']

# Lockstep: x_0 is re-sent at this period (s, wall clock) until the first command arrives.
RESEND_PERIOD = 0.05
# Realtime: ticks come this fraction of a period (1/20: 50 us at 1 kHz) after the grid instant.
TICK_PHASE_DIVISOR = 20

PLANT_PARAMETERS = (
    ParamSpec('rate', 1000.0, 'integration and publishing rate (Hz); one RK4 step per period',
              1.0, 10000.0, read_only=True),
    ParamSpec('case', 'disturbed', "external disturbance: the paper's cases or the "
              'disturbance.* parameters', read_only=True,
              choices=(*CASES, 'custom')),
    ParamSpec('x0', [math.pi, 0.0, 1.0, 0.0],
              'initial state [phi, phi_dot, ell, ell_dot] (rad, rad/s, m, m/s), at rest',
              read_only=True),
    ParamSpec('command_timeout', 0.1,
              'wall-clock time (s) without a valid command before the timeout action',
              1.0e-3, 3600.0),
    ParamSpec('timeout_action', 'brake', 'on a command timeout: brake (zero current and the '
              "drives' holding brake, BRAKE_DAMPING) or zero (zero current only)",
              choices=TIMEOUT_ACTIONS),
    ParamSpec('ell_limits', list(DEFAULT_ELL_LIMITS), 'end stops of the telescopic axis [min, '
              'max] (m), inelastic; empty: none (the paper model)', 1.0e-6, 1.0e3,
              read_only=True),
    ParamSpec('effort_limits', list(DEFAULT_EFFORT_LIMITS), 'current limits [u1_max, u2_max] '
              '(A); the applied input saturates; empty: none (the paper model)', 1.0e-9, 1.0e9,
              read_only=True),
    ParamSpec('latch_phase', 0.9, 'realtime: the share of a period after each grid instant '
              'that the plant waits for the command answering the previous state; it applies it '
              'from the grid instant (simulate(delay_steps=1)), after the deadline it holds the '
              'previous command (counted as held_commands); 0: latch at the tick', 0.0, 0.9,
              read_only=True),
    ParamSpec('wait_for_first_command', True,
              'realtime: hold x0 (time frozen) until the first valid command arrives',
              read_only=True),
    ParamSpec('status_rate', 10.0, 'publishing rate (Hz, wall clock) of ~/status; it is also '
              'published at every change of state', 0.1, 1000.0, read_only=True),
    ParamSpec('publish_disturbance', True, 'publish ~/disturbance, the true lumped disturbance '
              'of every step, in windows', read_only=True),
    ParamSpec('window', 20, 'samples per ~/disturbance message (windowed layout, '
              'docs/interfaces.md)', 1, 10000, read_only=True),
    ParamSpec('clock_every', 10, 'lockstep: publish /clock every this many steps (and with x_0)',
              1, 100000, read_only=True),
    ParamSpec('wait_for_subscribers', 0,
              'publish nothing until /joint_states has this many subscribers, so that a '
              'recorder started first misses no state', 0, 1000, read_only=True),
    ParamSpec('wait_for_status_subscribers', 0,
              'and until ~/status has this many: the trajectory generator and the controller '
              "take the plant's time origin from it, and one that hears the start late lacks "
              'references for that long', 0, 1000, read_only=True),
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
    table = {s.name: s for s in LOOP_PARAMETERS + PLANT_PARAMETERS}
    table.update({'arm.' + s.name: s for s in ARM_PARAMETERS})
    for axis in JOINT_NAMES:
        table.update({f'disturbance.{axis}.{s.name}': s for s in AXIS_DISTURBANCE_PARAMETERS})
    return table


HELP = usage(
    'plant_simulator',
    'Simulated telescopic arm: publishes /joint_states, /plant_simulator/disturbance, '
    '/plant_simulator/status, /robot_description (its URDF, latched; and /clock in '
    'lockstep); subscribes /controller/commands. '
    'Safe input on command timeout: u = [0, 0] A.',
    [('parameters', describe(LOOP_PARAMETERS + PLANT_PARAMETERS)),
     ('true arm (read-only)', describe(ARM_PARAMETERS, 'arm.')),
     ('custom disturbance per axis (case:=custom)',
      describe(AXIS_DISTURBANCE_PARAMETERS, 'disturbance.phi.')
      + describe(AXIS_DISTURBANCE_PARAMETERS, 'disturbance.ell.'))])


class PlantSimulator(SetupNode):
    """Wires a PlantLoop (all timing and the watchdog) to topics, timers and acknowledgements."""

    def __init__(self, **node_options) -> None:
        super().__init__('plant_simulator', **node_options)

    def _setup(self) -> None:
        self.params = NodeParameters(self)
        p = self.params.declare(LOOP_PARAMETERS + PLANT_PARAMETERS)
        arm = self.params.declare(ARM_PARAMETERS, 'arm.')
        axes = {axis: self.params.declare(AXIS_DISTURBANCE_PARAMETERS, f'disturbance.{axis}.')
                for axis in JOINT_NAMES}
        self.params.install()

        self.lockstep = p['mode'] == 'lockstep'
        period_ns = round(1e9 / p['rate'])
        try:
            disturbance = (Disturbance(*(self._axis(axes[a]) for a in JOINT_NAMES))
                           if p['case'] == 'custom' else disturbance_case(p['case']))
            if len(p['x0']) != 4:
                msg = f'x0 must have 4 elements [phi, phi_dot, ell, ell_dot], got {p["x0"]}'
                raise ParameterError(msg)
            plant_run = Run(case=disturbance, plant=ArmParameters(**arm), x0=tuple(p['x0']),
                            rate=p['rate'], mode=p['mode'],
                            limits=PlantLimits.from_lists(p['ell_limits'], p['effort_limits']),
                            namespace=self.get_namespace())
            self.loop = PlantLoop(plant_run, p['command_timeout'], p['wait_for_first_command'],
                                  p['end_time'],
                                  0 if self.lockstep else time.time_ns() // period_ns * period_ns,
                                  p['publish_disturbance'], p['timeout_action'],
                                  0 if self.lockstep else round(p['latch_phase'] * period_ns),
                                  p['recorder_lag'] if self.lockstep else 0)
            if self.loop.limits.ell is not None and not \
                    self.loop.limits.ell[0] <= p['x0'][2] <= self.loop.limits.ell[1]:
                msg = f'x0 ell={p["x0"][2]} m is outside ell_limits {p["ell_limits"]}'
                raise ParameterError(msg)
        except (ValueError, PlantStateError) as error:
            raise ParameterError(str(error)) from None
        self.params.add_listener(self._on_change)

        self._waiting_since = time.monotonic()
        self._pace_timer = None
        self._clock_every = p['clock_every']

        self._js_pub = self.create_publisher(JointState, relative(JOINT_STATES), DEPTH)
        self._window = Window((TIME, *DISTURBANCE_LABELS), p['window'])
        self._dist_pub = (self.create_publisher(Float64MultiArray, relative(DISTURBANCE), DEPTH)
                          if p['publish_disturbance'] else None)
        self._status_msg = stamped_array_msg(PLANT_STATUS_LABELS)
        self._status_pub = self.create_publisher(Float64MultiArray, relative(PLANT_STATUS), 10)
        # The arm this plant simulates, for RViz2, Foxglove and robot_state_publisher setups.
        self._description_pub = self.create_publisher(String, relative(ROBOT_DESCRIPTION),
                                                      LATCHED)
        self._description_pub.publish(String(data=arm_urdf(self.loop.params, self.loop.limits)))
        self._clock_pub = (self.create_publisher(Clock, relative(CLOCK), 10) if self.lockstep
                           else None)
        self._clock_msg = Clock()
        # Every command is taken and checked (realtime applies the newest), so that bad ones
        # are all counted. Both per-sample topics travel as wire bytes (conversions: a few us
        # instead of tens).
        self.create_subscription(Float64MultiArray, relative(COMMANDS), self._on_command, DEPTH,
                                 raw=True)
        self.wall = wall_clock()
        self.create_timer(1.0 / p['status_rate'], self._publish_status, clock=self.wall)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self._diagnostics = DiagnosticsPublisher(self, 'arm', 'debc_ros/plant_simulator',
                                                 self._diagnostic_status)
        if self.lockstep and p['recorder_lag'] > 0:
            self.create_subscription(Float64MultiArray, relative(RECORDER_STATUS),
                                     self._on_recorder, 10)
        if self.lockstep:
            self.create_timer(min(RESEND_PERIOD, p['command_timeout'] / 4.0), self._housekeeping,
                              clock=self.wall)
        else:
            # rcl timers keep the phase of their creation: tick just after the grid instants
            # (a timer firing a few us early would otherwise see the previous instant and
            # publish a period late), so a state goes out at its stamp.
            aligned_start_ns(period_ns, period_ns // TICK_PHASE_DIVISOR)
            self.create_timer(1.0 / p['rate'], self._on_tick, clock=self.wall)
        self.get_logger().info(
            f'{p["mode"]} at {p["rate"]:g} Hz, case {p["case"]}, x0 {p["x0"]}; on a '
            f'command timeout ({p["command_timeout"]:g} s): {p["timeout_action"]}; limits: ell '
            f'{p["ell_limits"] or "none"} m, effort {p["effort_limits"] or "none"} A')

    @staticmethod
    def _axis(values: dict) -> AxisDisturbance:
        return disturbance_from_lists(values['amplitudes'], values['frequencies'],
                                      values['phases'], values['constant'], values['step'],
                                      values['step_time'])

    def _on_change(self, changes: dict) -> None:
        if 'command_timeout' in changes:
            self.loop.command_timeout = changes['command_timeout']
        if 'timeout_action' in changes:
            self.loop.timeout_action = changes['timeout_action']
            self._publish_status()

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        """~/reset: x_0 and plant time 0 from any state; the next command starts the arm."""
        self._stop_pacing()
        self._publish_window()
        self._emit(self.loop.reset(time.monotonic()))
        self._waiting_since = time.monotonic()
        response.success = True
        response.message = (f'reset to x0 {list(self.loop.x0)} at plant time 0 '
                            f'(reset {self.loop.counts["resets"]}); waiting for a command')
        return response

    # Commands.

    def _on_command(self, data: bytes) -> None:
        try:
            u = command_from_cdr(data)
        except CommandLengthError as error:
            self._refuse('rejected_length', error)
            return
        except CommandValueError as error:
            self._refuse('rejected_nonfinite', error)
            return
        loop = self.loop
        running = loop.state not in (PlantState.STOPPED, PlantState.FINISHED)
        out = loop.on_command(u, time.monotonic(), None if self.lockstep else time.time_ns())
        self._emit(out)
        if self.lockstep and running and out.accepted:
            # Applied once the recorder has room: see _advance_pending.
            self._stop_pacing()
            loop.queue(u)
            self._advance_pending()

    def _refuse(self, kind: str, error: Exception) -> None:
        self.loop.reject(kind)
        self.get_logger().warning(f'command refused: {error}', throttle_duration_sec=1.0)

    def _advance_pending(self) -> None:
        """Lockstep: apply the queued command unless the recorder is too far behind."""
        if self.loop.queued is None:
            return
        u = self.loop.next_step()
        if u is None:
            self._waiting_since = time.monotonic()
            return
        self._advance(u)

    def _on_recorder(self, msg: Float64MultiArray) -> None:
        # The recorder labels its counts with the resolved names, namespace included.
        values = stamped_from_msg(msg).as_dict()
        if self._js_pub.topic_name in values:
            self.loop.recorder_wrote(int(values[self._js_pub.topic_name]))
            self._advance_pending()

    # Publishing.

    def _emit(self, out: Update) -> None:
        """Publish the states, disturbance rows and state changes of one loop call."""
        for step in out.states:
            self._js_pub.publish(joint_state_cdr(step.stamp_ns, step.x, step.effort))
            if self._clock_pub is not None and \
                    (step.stamp_ns // self.loop.period_ns) % self._clock_every == 0:
                self._clock_msg.clock = ns_to_time(step.stamp_ns)
                self._clock_pub.publish(self._clock_msg)
        if self._dist_pub is not None:
            for row in out.disturbance:
                if self._window.add(row):
                    self._publish_window()
        for state, text in out.events:
            log = self.get_logger()
            if state == PlantState.STOPPED:
                log.error(text)
                self._stop_pacing()
            elif state == PlantState.COMMAND_TIMEOUT:
                log.warning(text)
            else:
                log.info(text)
        if out.events:
            self._publish_window()
            for status in out.passed:
                self._publish_status(status)
                self._diagnostics.publish(self._diagnostic_status(status))
            self._publish_status()
            self._diagnostics.publish()

    def _publish_window(self) -> None:
        if self._dist_pub is not None and len(self._window):
            msg = self._window.take()
            if self._dist_pub.get_subscription_count():
                self._dist_pub.publish(msg)

    def _advance(self, u: tuple[float, float]) -> None:
        """Lockstep: one step with u, publish the new state, wait for its command."""
        loop = self.loop
        if loop.finished():
            self._finish()
            return
        self._emit(loop.advance(u))
        self._waiting_since = time.monotonic()
        every = self.params['ack_every']
        if every and loop.k % every == 0:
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
        if self.loop.state == PlantState.FINISHED:
            return
        self._stop_pacing()
        self._publish_window()
        self._wait_for_acks(FINISH_ACK_TIMEOUT)
        self._emit(self.loop.finish())

    def _subscribers_ready(self) -> bool:
        p = self.params
        return (self._js_pub.get_subscription_count() >= p['wait_for_subscribers'] and
                self._status_pub.get_subscription_count() >= p['wait_for_status_subscribers'])

    def _on_tick(self) -> None:
        """Realtime: integrate every period that ended since the last tick, then latch."""
        loop = self.loop
        ready = loop.state != PlantState.WAITING or self._subscribers_ready()
        self._emit(loop.tick(self.wall.now().nanoseconds, time.monotonic(), ready))

    def _housekeeping(self) -> None:
        """Lockstep: re-send x_0 until the first command; trip the watchdog when one is late."""
        loop = self.loop
        if loop.state == PlantState.WAITING:
            if self._subscribers_ready():
                self._emit(Update(states=[loop.current()]))
        elif loop.state == PlantState.RUNNING and loop.queued is None and \
                time.monotonic() - self._waiting_since > loop.command_timeout:
            out = Update()
            loop.trip(out)
            self._emit(out)
            self._pace_timer = self.create_timer(loop.dt, self._pace, clock=self.wall)

    def _pace(self) -> None:
        """Lockstep during a command timeout: advance at real-time pace with the safe input."""
        if self.loop.state == PlantState.COMMAND_TIMEOUT:
            self._advance(SAFE_INPUT)

    def _stop_pacing(self) -> None:
        if self._pace_timer is not None:
            self.destroy_timer(self._pace_timer)
            self._pace_timer = None

    def _diagnostic_status(self, status: tuple[float, ...] | None = None
                           ) -> tuple[bytes, str, dict]:
        """(level, message, values) of /diagnostics for a status (default: now)."""
        values = dict(zip(PLANT_STATUS_LABELS, status or self.loop.status()))
        state = PlantState(int(values['state']))
        values['state'] = state.name.lower()
        values['timeout_action'] = self.loop.timeout_action
        if state == PlantState.STOPPED:
            return ERROR, 'model fault: call ~/reset', values
        if state == PlantState.COMMAND_TIMEOUT:
            return WARN, 'command timeout: ' + ('braking' if values['braking'] else
                                                'zero current'), values
        text = state.description
        if values['contact']:
            text += ', at the ' + ('lower' if values['contact'] < 0 else 'upper') + ' end stop'
        return OK, text, values

    def _publish_status(self, status: tuple[float, ...] | None = None) -> None:
        self._status_pub.publish(fill_stamped(self._status_msg, self.loop.stamp_ns / 1e9,
                                              status or self.loop.status()))
        if hasattr(self, '_diagnostics'):
            self._diagnostics.changed()

    def destroy_node(self) -> None:
        """Send the last, partial disturbance window before the publishers go."""
        if getattr(self, '_dist_pub', None) is not None:
            self._publish_window()
            self._dist_pub.wait_for_all_acked(Duration(seconds=1.0))
        super().destroy_node()

    @property
    def state_name(self) -> str:
        return self.loop.state.description


def main(args=None) -> int:
    """Run /plant_simulator until SIGINT or SIGTERM."""
    return run(PlantSimulator, HELP, args)


if __name__ == '__main__':
    raise SystemExit(main())
