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
``/trajectory_generator``: the desired trajectory (core SinusoidReference) on ``/reference``.

The reference is a function of plant time (0 at the plant's first state, docs/interfaces.md), so
that a realtime run is the same experiment as the offline simulator's: the reference, the plant's
disturbance and the controller's law all start at the same instant. Samples travel as windows
of rows ``(t, ref(t))`` on the plant's sample grid t = k / rate, sent ahead of time:

* ``lockstep``: driven by ``/clock`` (simulated time = plant time; the plant publishes it every
  ``clock_every`` steps). On a tick t it publishes one window with every grid sample up to
  t + ``lookahead`` not sent yet, so the sample for each state is there before the state; a
  repeated tick (the plant re-sending x_0 while nodes discover each other) re-sends the window.
* ``realtime``: a timer every ``window`` samples publishes the rows up to plant time +
  ``lookahead``, plant time being the node's clock (the system clock, or simulated time with
  ``use_sim_time``) minus the ``origin`` of plant time: the plant's, from
  ``/plant_simulator/status`` (0 while the plant waits for its first command), or, for a robot
  without that status, the controller's from ``/controller/status`` (the stamp of the first
  state it answered). While no origin is known the first window is sent again and again, so
  that the first state finds its reference at t = 0. When the origin changes (a plant
  restarted or reset, a controller restarted), the generator starts again from the new plant
  time; when the controller that set it is gone, it waits at t = 0 again.

The grid is the plant's only if ``rate`` equals the plant's rate (the launch file passes one
value to both). Trajectory parameters may change at runtime; samples already sent keep their
values (at most ``lookahead`` s), and a change that would take ell_d to 0 m or below is refused.
"""

from __future__ import annotations

import math

from debc_ros.contract import (CLOCK, CONTROLLER_STATUS, PLANT_STATUS, PlantStatus, REFERENCE,
                               relative)
from debc_ros.core.params import ParameterError, ParamSpec
from debc_ros.core.reference import JointSinusoid, SinusoidReference
from debc_ros.nodes.conversions import (DEPTH, LATCHED, reference_window_msg, sample_time,
                                        seconds_to_ns, stamped_from_msg, time_to_ns)
from debc_ros.nodes.runtime import run, SetupNode
from debc_ros.nodes.schema import BESIDE_LOOP_PARAMETERS, describe, NodeParameters, usage
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray

__all__ = ['GENERATOR_PARAMETERS', 'JOINT_PARAMETERS', 'TrajectoryGenerator',
           'declared_parameters', 'main']

GENERATOR_PARAMETERS = (
    ParamSpec('rate', 1000.0, 'sample rate (Hz) of the reference grid; set it to the plant rate',
              1.0, 10000.0, read_only=True),
    ParamSpec('lookahead', 0.05, 'publish samples up to this far (s) past the latest /clock '
              "(lockstep) or the plant time (realtime); keep it above the plant's /clock "
              'period and the realtime window', 0.0, 10.0, read_only=True),
    ParamSpec('window', 20, 'realtime: samples per /reference message; the timer runs at '
              'rate / window', 1, 10000, read_only=True),
)

_PAPER = SinusoidReference()


def _joint_specs(joint: JointSinusoid, unit: str) -> tuple[ParamSpec, ...]:
    return (
        ParamSpec('amplitude', joint.amplitude, f'sinusoid amplitude ({unit})'),
        ParamSpec('frequency', joint.frequency, 'sinusoid frequency (Hz)', 0.0, 1.0e3),
        ParamSpec('offset', joint.offset, f'offset ({unit})'),
        ParamSpec('phase', joint.phase, 'phase (rad)'),
    )


# The paper's phi_d = pi/2 sin(2 pi t) + pi and ell_d = 0.2 sin(2 pi t) + 1.
JOINT_PARAMETERS = {'phi': _joint_specs(_PAPER.phi, 'rad'), 'ell': _joint_specs(_PAPER.ell, 'm')}


def declared_parameters() -> dict[str, ParamSpec]:
    """Every parameter /trajectory_generator declares, by full name."""
    table = {s.name: s for s in BESIDE_LOOP_PARAMETERS + GENERATOR_PARAMETERS}
    for joint, specs in JOINT_PARAMETERS.items():
        table.update({f'{joint}.{s.name}': s for s in specs})
    return table


HELP = usage(
    'trajectory_generator',
    'Publishes windows of reference samples [t, q_d, q_d_dot, q_d_ddot] on /reference; '
    'q_d = offset + amplitude sin(2 pi frequency t + phase) per joint.',
    [('parameters', describe(BESIDE_LOOP_PARAMETERS + GENERATOR_PARAMETERS)),
     ('trajectory (changeable at runtime)',
      describe(JOINT_PARAMETERS['phi'], 'phi.') + describe(JOINT_PARAMETERS['ell'], 'ell.'))])


def reference_from_values(values: dict) -> SinusoidReference:
    """Build the SinusoidReference of values keyed 'phi.amplitude', ...; ValueError if bad."""
    joints = [JointSinusoid(values[f'{j}.amplitude'], values[f'{j}.frequency'],
                            values[f'{j}.offset'], values[f'{j}.phase']) for j in ('phi', 'ell')]
    return SinusoidReference(*joints)


class TrajectoryGenerator(SetupNode):
    """Samples the reference at the plant's instants and publishes them stamped."""

    def __init__(self, **node_options) -> None:
        super().__init__('trajectory_generator', **node_options)

    def _setup(self) -> None:
        self.params = NodeParameters(self)
        p = self.params.declare(BESIDE_LOOP_PARAMETERS + GENERATOR_PARAMETERS)
        for joint, specs in JOINT_PARAMETERS.items():
            self.params.declare(specs, f'{joint}.')
        try:
            self.reference = reference_from_values(self.params.merged({}))
        except ValueError as error:
            raise ParameterError(str(error)) from None
        self.params.add_check(lambda changes: reference_from_values(self.params.merged(changes)))
        self.params.add_listener(self._on_change)
        self.params.install()

        self.period_ns = round(1e9 / p['rate'])
        self.period = 1.0 / p['rate']
        self.lookahead_ns = round(p['lookahead'] * 1e9)
        self._msg = None
        self._pub = self.create_publisher(Float64MultiArray, relative(REFERENCE), DEPTH)
        self._last_tick = None
        self._next_k = 0               # first grid sample not sent yet
        if p['mode'] == 'lockstep':
            self.create_subscription(Clock, relative(CLOCK), self._on_clock, DEPTH)
        else:
            self._origin_ns = None     # stamp (ns) of plant time 0; None while it is not known
            self._plant_heard = False  # the plant's status, once heard, decides the origin
            self._from_controller = False
            self.create_subscription(Float64MultiArray, relative(PLANT_STATUS), self._on_status,
                                     10)
            self._controller_status = self.create_subscription(
                Float64MultiArray, relative(CONTROLLER_STATUS), self._on_controller_status,
                LATCHED)
            self.clock = self.get_clock()
            self.create_timer(p['window'] * self.period, self._on_tick)
        self.get_logger().info(f'{p["mode"]} at {p["rate"]:g} Hz: {self.reference}')

    def _on_change(self, changes: dict) -> None:
        if any(name.startswith(('phi.', 'ell.')) for name in changes):
            self.reference = reference_from_values(self.params.merged({}))
            self.get_logger().info(f'reference changed: {self.reference}')

    def _publish(self, first: int, last: int) -> None:
        """Publish grid samples first..last (inclusive) as one window."""
        if last < first:
            return
        rows = []
        for k in range(first, last + 1):
            t = sample_time(k * self.period_ns, self.period_ns, self.period)
            rows.append((t, self.reference(t)))
        self._msg = reference_window_msg(rows, self._msg)
        self._pub.publish(self._msg)
        self._next_k = max(self._next_k, last + 1)

    def _on_clock(self, msg: Clock) -> None:
        t_ns = time_to_ns(msg.clock)
        period = self.period_ns
        first = -(-t_ns // period)
        if self._last_tick is not None and t_ns < self._last_tick:
            self._next_k = first    # the plant was reset: its time starts again
        if t_ns != self._last_tick:
            first = max(first, self._next_k)
        self._last_tick = t_ns
        self._publish(first, (t_ns + self.lookahead_ns) // period)

    def _on_status(self, msg: Float64MultiArray) -> None:
        try:
            status = PlantStatus.from_labelled(stamped_from_msg(msg).as_dict())
        except ValueError:
            return
        self._plant_heard = True
        self._from_controller = False
        self._follow(None if status.waiting or not math.isfinite(status.origin) else
                     round(status.origin * 1e9 / self.period_ns) * self.period_ns)

    def _on_controller_status(self, msg: Float64MultiArray) -> None:
        """Follow the controller's origin when no plant status says otherwise (any robot)."""
        if self._plant_heard:
            return
        try:
            origin = stamped_from_msg(msg).as_dict().get('origin', math.nan)
        except ValueError:
            return
        if math.isfinite(origin):
            if not self._from_controller:
                self.get_logger().info(f'plant time 0 at stamp {origin:.6f} s, from '
                                       f'{self._controller_status.topic_name}')
            self._from_controller = True
            self._follow(seconds_to_ns(origin))

    def _follow(self, origin_ns: int | None) -> None:
        if origin_ns != self._origin_ns:
            # A waiting plant is at t = 0; a running one (started, joined late, restarted or
            # reset) is at its present: continue from there, never resend its past.
            if origin_ns is None:
                self._next_k = 0
            else:
                present = max(0, (self.clock.now().nanoseconds - origin_ns) // self.period_ns)
                self._next_k = max(self._next_k if self._origin_ns is None else 0, present)
            self._origin_ns = origin_ns
            self._on_tick()

    def _on_tick(self) -> None:
        last = self.lookahead_ns // self.period_ns
        if self._from_controller and not self._controller_status.get_publisher_count():
            # The controller that set the origin is gone: its successor starts at t = 0.
            self.get_logger().info('the controller left: waiting at plant time 0 again')
            self._from_controller = False
            self._origin_ns, self._next_k = None, 0
        if self._origin_ns is None:
            # The plant waits at t = 0: re-send the first window for subscribers that are
            # still matching, as lockstep's plant re-sends x_0.
            self._publish(0, last)
            return
        now_ns = max(0, self.clock.now().nanoseconds - self._origin_ns)
        self._publish(self._next_k, last + now_ns // self.period_ns)


def main(args=None) -> int:
    """Run /trajectory_generator until SIGINT or SIGTERM."""
    return run(TrajectoryGenerator, HELP, args)


if __name__ == '__main__':
    raise SystemExit(main())
