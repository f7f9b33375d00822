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
``/controller``: the registered tracking laws of the core behind one runtime switch.

The sample rules (which state is answered with which reference, when a command is withheld,
resent or stale) are those of :mod:`debc_ros.nodes.controller_loop`, a plain class; this node
converts messages, publishes what the loop returns and reports it. The law runs when the state
arrives (the reference is sent ahead), so the command is out a law evaluation after the state,
not at a timer tick: lockstep is exactly ``simulate(delay_steps=0)``, realtime (the plant
latches the command at its next tick) ``simulate(delay_steps=1)``.

No command is published before both a state and a reference have arrived. ``controller_type``
switches the law at the next sample, bumpless for laws whose internal state can absorb it
(debc). Gains of the active law change at the next sample with ``set_gains``; a change is
refused, with the reason, if the law cannot be built with it. At the first sample, at every
switch and after every gain change the core's sampled-data check runs for the configured rate
and delay (0 in lockstep, 1 in realtime) and warns if the loop is unstable. Diagnostics and loop
statistics of every sample travel in windows on ``/controller/telemetry``; a 1 s wall-clock
timer only notices that states stopped coming.
"""

from __future__ import annotations

import math
import threading
import time

from debc_ros.contract import (COMMANDS, CONTROLLER_STATUS, CONTROLLER_STATUS_LABELS,
                               JOINT_NAMES, JOINT_STATES, LOOP_STATS_LABELS, MARKERS,
                               ORIGIN_SOURCES, PLANT_STATUS, PlantStatus, REFERENCE, relative,
                               sample_time, TELEMETRY, TIME, TRACKING, TRACKING_LABELS)
from debc_ros.core.controllers import Controller, DEFAULT_LAW, make_controller, REGISTRY
from debc_ros.core.description import BASE_FRAME
from debc_ros.core.model import DEFAULT_EFFORT_LIMITS, PlantLimits
from debc_ros.core.params import ParameterError, ParamSpec
from debc_ros.core.reference import ReferenceSample
from debc_ros.nodes.controller_loop import ControllerLoop, LOST_AFTER, NonFinite, RESEND, Sample
from debc_ros.nodes.conversions import (command_cdr, DEPTH, fill_stamped, LATCHED, reference_rows,
                                        seconds_to_ns, stamped_array_msg, stamped_from_msg,
                                        state_from_cdr, Window)
from debc_ros.nodes.diagnostics import DiagnosticsPublisher
from debc_ros.nodes.display import ArmMarkers
from debc_ros.nodes.runtime import run, SetupNode, wall_clock
from debc_ros.nodes.schema import (describe, LOOP_PARAMETERS, NodeParameters, parameter_file,
                                   usage)
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.duration import Duration
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from visualization_msgs.msg import MarkerArray

try:
    from debc_ros.core.sampled import check_loop
except ImportError:
    check_loop = None

OK, WARN = DiagnosticStatus.OK, DiagnosticStatus.WARN

__all__ = ['CONTROLLER_PARAMETERS', 'ControllerNode',
           'config_text', 'declared_parameters', 'gain_defaults', 'main']

CONTROLLER_PARAMETERS = (
    ParamSpec('controller_type', DEFAULT_LAW, 'active tracking law; switchable at runtime',
              choices=tuple(REGISTRY)),
    ParamSpec('rate', 1000.0, 'sample rate (Hz) of the control law', 1.0, 10000.0,
              read_only=True),
    ParamSpec('effort_limits', list(DEFAULT_EFFORT_LIMITS), "the plant's current limits "
              '[u1_max, u2_max] (A), which every law is told (anti-windup); empty: none, as '
              "the paper's model; set it to the plant's effort_limits", 1.0e-9, 1.0e9),
    ParamSpec('telemetry_window', 20, 'samples per /controller/telemetry message (windowed '
              'layout, docs/interfaces.md)', 1, 10000, read_only=True),
    ParamSpec('joints', list(JOINT_NAMES), 'names of the phi and the ell joint in the '
              "JointState messages, in that order (the message's order does not matter, other "
              'joints are ignored); commands are [u_phi, u_ell]', read_only=True, of=str),
    ParamSpec('display_rate', 30.0, 'Hz of plant time at which ~/markers (the arm and its '
              'reference) and ~/tracking (e, u) are published, for RViz2 and Foxglove; 0: '
              'neither', 0.0, 1000.0, read_only=True),
    ParamSpec('frame_id', BASE_FRAME, 'frame of the markers (no transforms are broadcast: '
              'the markers carry the pose)', read_only=True),
)

# A period longer than this many nominal periods counts as an overrun.
OVERRUN_FACTOR = 1.5
# Realtime: no state for this long (s, wall clock) is reported.
SILENT_AFTER = 1.0
# /diagnostics warns when more than this share of the samples of the last report period
# overran (a period over OVERRUN_FACTOR nominal periods).
OVERRUN_WARN_SHARE = 0.01
# Lockstep: warn when a state has waited this long (s, wall clock) for its reference.
STARVED_AFTER = 1.0
# Realtime: states queued for answering after a stall (the plant catches up as many periods).
REALTIME_STATE_DEPTH = 100


def preset_spec(name: str) -> ParamSpec:
    """``<name>.preset``: the preset the gain parameters start from."""
    cls = REGISTRY[name]
    return ParamSpec('preset', cls.default_preset,
                     f'preset of {name} whose values the gains not set explicitly take',
                     read_only=True, choices=tuple(cls.PRESETS))


def gain_defaults(name: str, preset: str) -> dict:
    """Gain values of a preset: the spec defaults overlaid with the preset's entries."""
    cls = REGISTRY[name]
    return {**{s.name: s.default for s in cls.PARAMETERS}, **cls.PRESETS[preset]}


def declared_parameters() -> dict[str, ParamSpec]:
    """Every parameter /controller declares, by full name (gains under the law's name)."""
    table = {s.name: s for s in LOOP_PARAMETERS + CONTROLLER_PARAMETERS}
    for name, cls in REGISTRY.items():
        table[f'{name}.preset'] = preset_spec(name)
        table.update({f'{name}.{s.name}': s for s in cls.PARAMETERS})
    return table


def _help() -> str:
    sections = [('parameters', describe(LOOP_PARAMETERS + CONTROLLER_PARAMETERS))]
    for name, cls in REGISTRY.items():
        preset = cls.default_preset
        sections.append((f'{name} (diagnostics: {", ".join(cls.diagnostic_labels)})',
                         describe((preset_spec(name),), f'{name}.')
                         + describe(cls.PARAMETERS, f'{name}.', gain_defaults(name, preset),
                                    cls.runtime_read_only)))
    return usage('controller', 'Tracking controller: subscribes /joint_states and /reference, '
                 'publishes /controller/commands, /controller/telemetry (diagnostics and '
                 'loop statistics), /controller/status, and for viewers /controller/markers '
                 'and /controller/tracking.', sections)


HELP = _help()


def config_text() -> str:
    """Parameter file of the defaults: each law's default preset with its gains written out."""
    entries = [(s.name, s, s.default) for s in CONTROLLER_PARAMETERS]
    for name, cls in REGISTRY.items():
        preset = cls.default_preset
        entries.append((f'{name}.preset', preset_spec(name), preset))
        values = gain_defaults(name, preset)
        entries += [(f'{name}.{s.name}', s, values[s.name]) for s in cls.PARAMETERS]
    header = ("/controller: every law's gains, as its preset sets them (generated by\n"
              '`controller --print-config`; test_node_config.py checks it against the schema).\n'
              'A gain given here overrides the preset. mode comes from the launch file.')
    return parameter_file('controller', header, entries)


class ControllerNode(SetupNode):
    """Pairs states with references, runs the active law and reports its timing."""

    def __init__(self, **node_options) -> None:
        super().__init__('controller', **node_options)

    def _setup(self) -> None:
        self.params = NodeParameters(self)
        p = self.params.declare(LOOP_PARAMETERS + CONTROLLER_PARAMETERS)
        for name, cls in REGISTRY.items():
            preset = self.params.declare((preset_spec(name),), f'{name}.')['preset']
            self.params.declare(cls.PARAMETERS, f'{name}.', gain_defaults(name, preset),
                                cls.runtime_read_only)
        self.lockstep = p['mode'] == 'lockstep'
        self.delay_steps = 0 if self.lockstep else 1
        self.period_ns = round(1e9 / p['rate'])
        self.period = 1.0 / p['rate']
        self.joints = tuple(p['joints'])
        if len(self.joints) != 2 or self.joints[0] == self.joints[1]:
            raise ParameterError(f'joints must name two different joints (phi, ell), got '
                                 f'{list(self.joints)}')
        for name in REGISTRY:
            self._build(name)
        self.params.add_check(self._check)
        self.params.add_listener(self._on_change)
        self.params.install()

        # The sample rules; times are time.perf_counter() s and system time ns.
        self.loop = ControllerLoop(p['rate'], self.lockstep,
                                   lambda: self._build(self.params['controller_type']))
        self._check_due = True
        self._sent: bytes | None = None   # lockstep: the last command's bytes
        self._last_tick = None

        self._cmd_pub = self.create_publisher(Float64MultiArray, relative(COMMANDS), DEPTH)
        # The origin of plant time as this controller uses it, kept for nodes that join late:
        # the trajectory generator of a robot without the plant's status follows it.
        self._status_pub = self.create_publisher(Float64MultiArray, relative(CONTROLLER_STATUS),
                                                 LATCHED)
        self._status_msg = stamped_array_msg(CONTROLLER_STATUS_LABELS)
        self._telemetry_pub = self.create_publisher(Float64MultiArray, relative(TELEMETRY),
                                                    DEPTH)
        # Display: on the sample grid, every display_every-th instant of plant time.
        self._display_every_ns = (self.period_ns * max(1, round(p['rate'] / p['display_rate']))
                                  if p['display_rate'] > 0.0 else 0)
        if self._display_every_ns:
            self._markers = ArmMarkers(p['frame_id'])
            self._markers_pub = self.create_publisher(MarkerArray, relative(MARKERS), DEPTH)
            self._tracking_msg = stamped_array_msg(TRACKING_LABELS)
            self._tracking_pub = self.create_publisher(Float64MultiArray, relative(TRACKING),
                                                       DEPTH)
        self._telemetry = None
        # Every state is answered, in order, as the offline law sees every sample (realtime:
        # a backlog of up to REALTIME_STATE_DEPTH states after a stall; older ones are lost).
        self.create_subscription(JointState, relative(JOINT_STATES), self._on_state,
                                 DEPTH if self.lockstep else REALTIME_STATE_DEPTH, raw=True)
        self.create_subscription(Float64MultiArray, relative(REFERENCE), self._on_reference, DEPTH)
        self.wall = wall_clock()
        self._check = None             # the last sampled-data check result
        self._reported = (0, 0)        # (samples, overruns) at the last diagnostics report
        self._diagnostics = DiagnosticsPublisher(self, 'law', 'debc_ros/controller',
                                                 self._diagnostic_status)
        self.create_subscription(Float64MultiArray, relative(PLANT_STATUS), self._on_status,
                                 10)
        if self.lockstep:
            self.create_timer(STARVED_AFTER, self._check_starved, clock=self.wall)
        else:
            self.create_timer(SILENT_AFTER, self._check_silent, clock=self.wall)
        self._publish_status()
        self.get_logger().info(f'{p["mode"]} at {p["rate"]:g} Hz, {p["controller_type"]}, '
                               f'delay {self.delay_steps} sample(s)')

    # Parameters.

    def _limits(self, changes: dict | None = None) -> PlantLimits:
        effort = self.params.merged(changes or {})['effort_limits']
        return PlantLimits.from_lists([], effort)

    def _build(self, name: str, changes: dict | None = None) -> Controller:
        gains = self.params.namespace_values(f'{name}.', changes)
        preset = gains.pop('preset')
        return make_controller(name, self.period, preset, limits=self._limits(changes),
                               **gains)

    def _check(self, changes: dict) -> None:
        if 'effort_limits' in changes:
            self._limits(changes)
        for name in REGISTRY:
            if any(key.startswith(f'{name}.') for key in changes):
                self._build(name, changes)

    def _on_change(self, changes: dict) -> None:
        if 'effort_limits' in changes and self.law is not None:
            self.law.set_limits(self._limits())
            self._check_due = True
            self.get_logger().info(f'effort limits: {changes["effort_limits"] or "none"} A')
        active = self.params['controller_type']
        if 'controller_type' in changes and (self.law is None or self.law.name != active):
            self.loop.switch_due = True
            self.get_logger().info(f'switching to {active} at the next sample')
        elif self.law is not None:
            prefix = f'{self.law.name}.'
            gains = {k[len(prefix):]: v for k, v in changes.items() if k.startswith(prefix)}
            if gains:
                self.law.set_gains(**gains)
                self._check_due = True
                self.get_logger().info(f'{self.law.name} gains changed: {gains}')

    @property
    def law(self) -> Controller | None:
        return self.loop.law

    # Inputs.

    def _on_status(self, msg: Float64MultiArray) -> None:
        """Follow the plant: a reset restarts the law at plant time 0; realtime: its origin."""
        try:
            status = PlantStatus.from_labelled(stamped_from_msg(msg).as_dict())
        except ValueError:
            return
        before = self.loop.origin()[0]
        if self.loop.on_status(status, time.perf_counter()):
            self._sent = None
            self.get_logger().info('the plant was reset: the law restarts at plant time 0')
        if not self.lockstep and self.loop.origin()[0] != before:
            self._publish_status()

    def _publish_status(self) -> None:
        """~/status: the origin of plant time in use (the plant's, or the first state's)."""
        origin, source = self.loop.origin()
        value = math.nan if origin is None else origin / 1e9
        self._status_pub.publish(fill_stamped(
            self._status_msg, self.get_clock().now().nanoseconds / 1e9,
            (value, float(ORIGIN_SOURCES.index(source)))))

    def _on_state(self, data: bytes) -> None:
        try:
            stamp, x = state_from_cdr(data, self.joints)
        except ValueError as error:
            self.get_logger().warning(f'state ignored: {error}', throttle_duration_sec=1.0)
            return
        if self.lockstep and self.loop.last_stamp < 0 and \
                not self._cmd_pub.get_subscription_count():
            # The plant re-sends x_0 until the first command; a command sent before its
            # subscription matched would be lost and x_0 (same stamp) never answered again.
            return
        self._answer(self.loop.on_state(stamp, x, time.perf_counter(), time.time_ns()))

    def _on_reference(self, msg: Float64MultiArray) -> None:
        try:
            rows = reference_rows(msg)
        except ValueError as error:
            self.get_logger().warning(f'reference ignored: {error}', throttle_duration_sec=1.0)
            return
        self._answer(self.loop.on_reference(((seconds_to_ns(t), sample) for t, sample in rows),
                                            time.time_ns()))

    # Samples.

    def _answer(self, result: Sample | NonFinite | str | None) -> None:
        if result is None:
            return
        if result == RESEND:
            self.get_logger().warning(
                f'the plant still waits at t={self.loop.last_stamp / 1e9:.6f} s {LOST_AFTER:g} '
                's after its command was sent: sending it again', throttle_duration_sec=1.0)
            self._cmd_pub.publish(self._sent)
            return
        if result.started is not None:
            self._started(result.started)
        if isinstance(result, NonFinite):
            self.get_logger().error(f'{result.law} returned a non-finite input '
                                    f'[{result.u[0]}, {result.u[1]}]: not published',
                                    throttle_duration_sec=1.0)
            return
        self._sample(result)

    def _check_starved(self) -> None:
        """Lockstep: a state that waits long for its reference means mismatched sample grids."""
        state = self.loop.waiting()
        if state is None:
            return
        waited = time.perf_counter() - state.received
        if waited > STARVED_AFTER:
            refs = self.loop.references
            newest = refs[-1][0] / 1e9 if refs else None
            self.get_logger().warning(
                f'state at t={state.t_ns / 1e9:.6f} s has waited {waited:.1f} s for the '
                f'reference with its stamp (newest reference: {newest}); the trajectory '
                "generator's rate must equal the plant's", throttle_duration_sec=5.0)

    def _check_silent(self) -> None:
        """Realtime: say so when states stopped coming (the timer never computes)."""
        state = self.loop.state
        if state is not None and time.perf_counter() - state.received > SILENT_AFTER:
            self.get_logger().warning('no new state for over 1 s', throttle_duration_sec=10.0)
        elif self.loop.waiting() is not None:
            self._check_starved()

    def _sample(self, sample: Sample) -> None:
        """Publish the command, then record diagnostics and statistics (s, wall)."""
        start = time.perf_counter()
        state, t, ref, (u1, u2) = sample.state, sample.t, sample.ref, sample.u
        command = command_cdr(u1, u2)
        self._cmd_pub.publish(command)
        done = time.perf_counter()
        if self.lockstep:
            latency = done - state.received
            self._sent = command   # lockstep publishes every command
            self.loop.published(done)
        else:
            latency = (time.time_ns() - state.stamp) / 1e9
        if sample.sets_origin:
            self._publish_status()
        period = 0.0 if self._last_tick is None else start - self._last_tick
        self._last_tick = start
        c = self.loop.counts
        if not self.lockstep and period > OVERRUN_FACTOR * self.period:
            c['overruns'] += 1
        if self._telemetry.add((t, *self.law.diagnostics, period, done - start, latency,
                                state.arrival, float(c['overruns']), float(c['stale_states']),
                                float(c['skipped']), (sample.ref_ns - state.t_ns) / 1e9,
                                float(c['withheld']))):
            self._publish_telemetry()
        if self._display_every_ns and state.t_ns % self._display_every_ns == 0:
            self._publish_display(state.stamp, state.x, ref, u1, u2)
        if self._check_due:
            self._check_due = False
            self._sampled_check(state.x, ref)

    def _publish_display(self, stamp: int, x, ref: ReferenceSample, u1: float,
                         u2: float) -> None:
        """After the command: what a viewer draws and plots, stamped like the state."""
        (phi_d, ell_d) = ref.q
        if self._markers_pub.get_subscription_count():
            self._markers_pub.publish(self._markers.update(stamp, x[0], x[2], phi_d, ell_d))
        if self._tracking_pub.get_subscription_count():
            self._tracking_pub.publish(fill_stamped(self._tracking_msg, stamp / 1e9,
                                                    (x[0] - phi_d, x[2] - ell_d, u1, u2)))

    def _publish_telemetry(self) -> None:
        if self._telemetry is not None and len(self._telemetry):
            msg = self._telemetry.take()
            if self._telemetry_pub.get_subscription_count():
                self._telemetry_pub.publish(msg)

    def destroy_node(self) -> None:
        """Send the last, partial telemetry window before the publisher goes."""
        if getattr(self, '_telemetry', None) is not None:
            self._publish_telemetry()
            self._telemetry_pub.wait_for_all_acked(Duration(seconds=1.0))
        super().destroy_node()

    def _diagnostic_status(self) -> tuple[bytes, str, dict]:
        """(level, message, values) of /diagnostics: WARN on an unstable check or overruns."""
        c = self.loop.counts
        done = self.loop.samples
        samples, overruns = done - self._reported[0], c['overruns'] - self._reported[1]
        self._reported = (done, c['overruns'])
        values = {'controller_type': self.params['controller_type'], 'samples': done, **c}
        if self._check is not None:
            values['sampled_check'] = 'stable' if self._check.stable else 'unstable'
            values['spectral_radius'] = f'{self._check.spectral_radius:.4f}'
            values['effort_limits'] = str(self.params['effort_limits'] or 'none')
            fits = getattr(self._check, 'input_fits', None)
            if fits is not None:
                values['input_fits_limits'] = str(fits)
        if self.law is None:
            return OK, 'waiting for a state and its reference', values
        if self._check is not None and not self._check.stable:
            return WARN, f'sampled-data check: {self.law.name} unstable', values
        if samples and overruns / samples > OVERRUN_WARN_SHARE:
            return WARN, f'{overruns} of {samples} periods overran', values
        return OK, f'{self.law.name} running', values

    def _started(self, previous: str) -> None:
        """Open a telemetry window for the law the loop started, check it, and say so."""
        self._publish_telemetry()   # a window carries one law's columns
        self._telemetry = Window((TIME, *self.law.diagnostic_labels, *LOOP_STATS_LABELS),
                                 self.params['telemetry_window'])
        self._check_due = True
        t = sample_time(self.loop.state.t_ns, self.period_ns, self.period)
        if not previous:
            self.get_logger().info(f'first sample at t={t:.6f} s: {self.law.name} started')
        else:
            self.get_logger().info(f'switched from {previous} to {self.law.name} at '
                                   f't={t:.6f} s, bumpless from u={self.loop.last_u}')

    def _sampled_check(self, x, ref: ReferenceSample) -> None:
        """Run the check in a thread of its own: it takes tens of ms, far over a period."""
        if check_loop is None:
            self.get_logger().warning('sampled-data check unavailable (debc_ros.core.sampled)',
                                      once=True)
            return
        threading.Thread(target=self._run_check, args=(self.law.name, x, ref),
                         daemon=True).start()

    def _run_check(self, name: str, x, ref: ReferenceSample) -> None:
        law = self._build(name)   # the active law's settings, not its running state
        result = check_loop(law, x, ref, self.period, self.delay_steps)
        self._check = result
        self._diagnostics.changed()
        if result.stable:
            self.get_logger().info(f'sampled-data check: {law.name} stable at '
                                   f'{1.0 / self.period:g} Hz, delay {self.delay_steps} '
                                   f'(spectral radius {result.spectral_radius:.4f})')
        else:
            self.get_logger().warning(f'sampled-data check: {law.name} UNSTABLE at '
                                      f'{1.0 / self.period:g} Hz, delay {self.delay_steps}: '
                                      f'{result.message}')


def main(args=None) -> int:
    """Run /controller until SIGINT or SIGTERM."""
    return run(ControllerNode, HELP, args, config_text)


if __name__ == '__main__':
    raise SystemExit(main())
