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

Each message is the sample ref(t_k) for one instant t_k = k / rate of the sample grid, stamped
with t_k in ``data[0]`` (docs/interfaces.md), so the controller pairs every state with the
reference for the state's own time. Samples are published ahead of time:

* ``lockstep``: driven by ``/clock`` (simulated time; the plant publishes it every
  ``clock_every`` steps). On a tick t it publishes every grid sample up to t + ``lookahead`` not
  sent yet, so the sample for each state is there before the state; a repeated tick (the plant
  re-sending x_0 while nodes discover each other) re-sends the window. Waking once per /clock
  tick instead of once per step is what keeps lockstep fast: every message costs about 0.1 ms
  of CPU here. The reference time is the simulated time.
* ``realtime``: a wall-clock timer at ``rate`` on the system-clock grid shared with the plant
  publishes, at grid time t, the sample stamped t + 1/rate with value ref(t + 1/rate - t_start),
  t_start being the first tick.

The grid is the plant's only if ``rate`` equals the plant's rate (the launch file passes one
value to both). Trajectory parameters may change at runtime; samples already sent keep their
values, and a change that would take ell_d to 0 m or below is refused.
"""

from __future__ import annotations

from debc_ros.core.params import ParameterError, ParamSpec
from debc_ros.core.reference import JointSinusoid, SinusoidReference
from debc_ros.nodes.conversions import DEPTH, reference_msg, sample_time, time_to_ns
from debc_ros.nodes.runtime import aligned_start_ns, run, SetupNode, wall_clock
from debc_ros.nodes.schema import COMMON_PARAMETERS, describe, NodeParameters, usage
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray

__all__ = ['GENERATOR_PARAMETERS', 'JOINT_PARAMETERS', 'TrajectoryGenerator',
           'declared_parameters', 'main']

GENERATOR_PARAMETERS = (
    ParamSpec('rate', 1000.0, 'sample rate (Hz) of the reference grid; set it to the plant rate',
              1.0, 10000.0, read_only=True),
    ParamSpec('lookahead', 0.05, 'lockstep: publish samples up to this far (s) past the latest '
              "/clock; keep it above the plant's /clock period", 0.0, 10.0, read_only=True),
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
    table = {s.name: s for s in COMMON_PARAMETERS + GENERATOR_PARAMETERS}
    for joint, specs in JOINT_PARAMETERS.items():
        table.update({f'{joint}.{s.name}': s for s in specs})
    return table


HELP = usage(
    'trajectory_generator',
    'Publishes the stamped reference samples [t, q_d, q_d_dot, q_d_ddot] on /reference; '
    'q_d = offset + amplitude sin(2 pi frequency t + phase) per joint.',
    [('parameters', describe(COMMON_PARAMETERS + GENERATOR_PARAMETERS)),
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
        p = self.params.declare(COMMON_PARAMETERS + GENERATOR_PARAMETERS)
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
        self._pub = self.create_publisher(Float64MultiArray, '/reference', DEPTH)
        self._last_tick = None
        self._sent_until = -1
        if p['mode'] == 'lockstep':
            self.create_subscription(Clock, '/clock', self._on_clock, DEPTH)
        else:
            self._origin_ns = None
            aligned_start_ns(self.period_ns)
            self.wall = wall_clock()
            self.create_timer(self.period_ns / 1e9, self._on_tick, clock=self.wall)
        self.get_logger().info(f'{p["mode"]} at {p["rate"]:g} Hz: {self.reference}')

    def _on_change(self, changes: dict) -> None:
        if any(name.startswith(('phi.', 'ell.')) for name in changes):
            self.reference = reference_from_values(self.params.merged({}))
            self.get_logger().info(f'reference changed: {self.reference}')

    def _publish(self, stamp_ns: int, t_ns: int) -> None:
        """Publish ref(t) stamped stamp_ns; t_ns is the reference time in ns."""
        t = sample_time(t_ns, self.period_ns, self.period)
        self._msg = reference_msg(stamp_ns / 1e9, self.reference(t), self._msg)
        self._pub.publish(self._msg)

    def _on_clock(self, msg: Clock) -> None:
        t_ns = time_to_ns(msg.clock)
        if t_ns == self._last_tick:
            first = t_ns
        else:
            first = max(t_ns, self._sent_until + 1)
        self._last_tick = t_ns
        period = self.period_ns
        for k in range(-(-first // period), (t_ns + self.lookahead_ns) // period + 1):
            stamp = k * period
            self._publish(stamp, stamp)
            self._sent_until = max(self._sent_until, stamp)

    def _on_tick(self) -> None:
        stamp = self.wall.now().nanoseconds // self.period_ns * self.period_ns
        if self._origin_ns is None:
            self._origin_ns = stamp
        if stamp == self._last_tick:
            return
        self._last_tick = stamp
        ahead = stamp + self.period_ns
        self._publish(ahead, ahead - self._origin_ns)


def main(args=None) -> int:
    """Run /trajectory_generator until SIGINT or SIGTERM."""
    return run(TrajectoryGenerator, HELP, args)


if __name__ == '__main__':
    raise SystemExit(main())
