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
``experiment``: run the arm, trajectory, controller and recorder as processes, then analyse.

Like a launch file without ``ros2 launch``: every node is its own process in its own session
(so a signal reaches its whole group), started in an order that loses nothing: the recorder
first, then the trajectory generator and the controller, and the plant last, which does not
publish before the controller and the recorder are subscribed to its state. A monitor node in
this process follows the plant's state stamps for the progress display and stops the run at the
requested simulated (lockstep) or wall-clock (realtime) duration, or when the plant reports a
fault. Nodes are stopped with SIGINT (the recorder last, so it flushes and closes the bag), and
the bag is analysed with debc_ros.bag.analyze, next to the same run in the offline simulator.

``--compare`` runs every controller on the nominal and the disturbed case into
``runs/<timestamp>/`` and writes report.md, metrics.json and summary.csv; ``--saturation``
runs every law at stated current limits, with and without its anti-windup, the same way.
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass
import datetime
import math
from pathlib import Path
import sys
import time
from typing import Sequence

from debc_ros import contract
from debc_ros.apps.cli import fail, interrupted, Progress
from debc_ros.bag.analyze import analyze
from debc_ros.bag.errors import BagError
from debc_ros.bag.report import RunSummary, write_report
from debc_ros.core.controllers import REGISTRY
from debc_ros.core.disturbance import CASES
from debc_ros.core.metrics import reacquisition_time
from debc_ros.core.model import DEFAULT_EFFORT_LIMITS, PlantLimits, UNLIMITED
from debc_ros.core.run import Run
from debc_ros.core.saturation import has_anti_windup, settled_from, time_at_limit
from debc_ros.core.simulator import simulate
from debc_ros.nodes.launcher import Launch, LaunchError, Node, STARTUP_TIMEOUT

__all__ = ['ExperimentError', 'Saturation', 'main', 'run_case', 'run_compare',
           'run_saturation']

COMPARE_ORDER = tuple(REGISTRY)
# Preset sets the comparison runs after the default one, for every law that has them.
COMPARE_PRESETS = ('fair',)
STOPPED, FINISHED = contract.PlantState.STOPPED, contract.PlantState.FINISHED
# Tracking counts as re-acquired after an outage once |e| stays within this (rad, m) for 0.5 s:
# ten times debc's steady RMS error (docs/reproduction.md), well above realtime jitter.
REACQUIRED_BOUND = (0.03, 0.04)
RECORDER_CATCH_UP = 120.0  # s of wall clock the recorder may take to write what it was sent
DEFAULT_SATURATION = '{:g}:{:g}'.format(*DEFAULT_EFFORT_LIMITS)


# A run could not be carried out; the message names the node and its log.
ExperimentError = LaunchError


class Monitor:
    """An rclpy node in this process: plant state stamps, plant and recorder status."""

    def __init__(self, namespace: str = '') -> None:
        """Follow the runs of one namespace ('' the root; every run given it must be there)."""
        import rclpy
        from rclpy.experimental import EventsExecutor
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from debc_ros.nodes.conversions import header_stamp_ns
        from debc_ros.nodes.runtime import default_dds_profile

        self._rclpy = rclpy
        self._stamp_ns = header_stamp_ns
        self.namespace = contract.normalize_namespace(namespace)
        self.context = rclpy.Context()
        default_dds_profile()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('_experiment_monitor', context=self.context)
        # Every state passes through here (1 kHz, or several times that in lockstep), on the
        # loop's two cores: the stamp is read from the wire bytes, dispatched from C++.
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.latest_stamp = -1.0
        self.origin = float('nan')
        self.plant_state = None
        self.node.create_subscription(JointState, self.topic(contract.JOINT_STATES),
                                      self._on_state, 100, raw=True)
        self.node.create_subscription(Float64MultiArray, self.topic(contract.PLANT_STATUS),
                                      self._on_status, 10)
        self.recorded = -1
        self._parameters = None
        self._parameters_answered = False
        self.recorded_changed = time.monotonic()
        self.node.create_subscription(Float64MultiArray, self.topic(contract.RECORDER_STATUS),
                                      self._on_recorder, 10)

    def topic(self, name: str) -> str:
        return contract.in_namespace(name, self.namespace)

    def _on_state(self, data: bytes) -> None:
        try:
            self.latest_stamp = self._stamp_ns(data) * 1e-9
        except ValueError:
            pass

    @staticmethod
    def _values(msg) -> dict[str, float]:
        dims = [(d.label, d.size, d.stride) for d in msg.layout.dim]
        try:
            return contract.labelled_values(dims, msg.layout.data_offset, msg.data)
        except contract.LayoutError:
            return {}

    def _on_status(self, msg) -> None:
        values = self._values(msg)
        if 'state' in values:
            self.plant_state = contract.PlantState(int(values['state']))
            self.origin = values.get('origin', self.origin)

    @property
    def plant_time(self) -> float:
        """Plant time (s) of the newest state: its stamp less the plant's origin."""
        if self.latest_stamp < 0 or self.origin != self.origin:
            return -1.0
        return self.latest_stamp - self.origin

    def _on_recorder(self, msg) -> None:
        values = self._values(msg)
        if 'received' in values:
            # The plant's status keeps coming at its own rate: idle means no new run data.
            value = int(values['received'] - values.get(self.topic(contract.PLANT_STATUS), 0))
            if value != self.recorded:
                self.recorded, self.recorded_changed = value, time.monotonic()

    def recorder_idle(self, seconds: float) -> bool:
        return self.recorded >= 0 and time.monotonic() - self.recorded_changed > seconds

    def reset(self) -> None:
        self.latest_stamp, self.plant_state = -1.0, None
        self.origin = float('nan')
        self.recorded, self.recorded_changed = -1, time.monotonic()
        self._parameters_answered = False

    def spin(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return
            self.executor.spin_once(timeout_sec=min(remaining, 0.05))

    def controller_parameters(self, timeout: float = 10.0):
        """
        Give a client of /controller's parameter services whose answers are known to arrive.

        A service's response to a client its writer has not matched yet is lost; one answered
        request proves the path, so a switch made later lands within a few samples.
        """
        from rclpy.parameter_client import AsyncParameterClient
        if self._parameters is None:
            self._parameters = AsyncParameterClient(self.node, f'{self.namespace}/controller')
        client = self._parameters
        if not self._parameters_answered:   # by this run's controller
            if not client.wait_for_services(timeout_sec=timeout):
                msg = f'no {self.namespace}/controller parameter services'
                raise ExperimentError(msg)
            self._call(lambda: client.get_parameters(['controller_type']), timeout,
                       'reading controller_type')
            self._parameters_answered = True
        return client

    def _call(self, request, timeout: float, what: str):
        """Send request() until answered (resent each second: Fast DDS may lose a response)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            future = request()
            end = time.monotonic() + 1.0
            while not future.done() and time.monotonic() < end:
                self.executor.spin_once(timeout_sec=0.01)
            if future.done():
                return future.result()
        msg = f'no answer to {what}'
        raise ExperimentError(msg)

    def set_controller_parameter(self, name: str, value, timeout: float = 10.0) -> bool:
        """Set a /controller parameter through its services, as ``ros2 param set`` does."""
        from rclpy.parameter import Parameter
        client = self.controller_parameters(timeout)
        # Idempotent, so resending is safe.
        result = self._call(lambda: client.set_parameters([Parameter(name, value=value)]),
                            timeout, f'setting {name}')
        return result.results[0].successful

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)


def _offline(run: Run) -> tuple[dict | None, str]:
    """Repeat the run as its offline twin: (metrics, '') or (None, its failure)."""
    result = simulate(run)
    if result.failure is not None:
        return None, result.failure
    return (result.metrics.as_dict() if result.metrics is not None else None), ''


def _nodes(run: Run, out_dir: Path, recorder_params: dict | None) -> list[Node]:
    """
    Give the four nodes of a run; the launcher adds mode and readiness (launcher.Launch).

    The run's settings go to the nodes in one parameter file kept in the run's folder
    (parameters.yaml, Run.write_parameters). The plant is the clock: it never runs on simulated
    time itself. In lockstep it stops one step after the duration (the last state's input is
    the next state's effort) and reports finished once the recorder has acknowledged every
    state.
    """
    lockstep = run.mode == 'lockstep'
    settings = run.write_parameters(out_dir / 'parameters.yaml')
    plant = {'end_time': run.duration + 1.0 / run.rate} if lockstep else {}
    return [Node('recorder', {'use_sim_time': lockstep, **(recorder_params or {})},
                 ('-o', str(out_dir / 'bag'), *(('--clock',) if lockstep else ()))),
            Node('trajectory_generator', params_file=settings),
            Node('controller', params_file=settings),
            Node('plant_simulator', plant, params_file=settings)]


@dataclass
class _Course:
    """What happened while a run ran: a note, the outage's instants, its wall time (s)."""

    note: str = ''
    killed_at: float | None = None
    restarted_at: float | None = None
    wall: float = 0.0


def _drive(launch: Launch, monitor: Monitor, progress: Progress, label: str, lockstep: bool,
           duration: float, switches: Sequence[tuple[float, str]],
           outage: tuple[float, float] | None, restart: Node) -> _Course:
    """Follow the running loop to its end: progress, the law switches and the outage."""
    course = _Course()
    started = time.monotonic()
    pending = sorted(switches)
    limit = STARTUP_TIMEOUT + (duration * 5.0 if lockstep else duration * 2.0)
    while monitor.plant_state != FINISHED and (lockstep or monitor.plant_time < duration):
        monitor.spin(0.1)
        if monitor.plant_state == STOPPED:
            course.note = 'the plant stopped on a model fault (see plant_simulator.log)'
            break
        launch.check()
        if time.monotonic() - started > limit:
            msg = f'{label}: no progress past t = {monitor.plant_time:.3f} s in {limit:g} s'
            raise ExperimentError(msg)
        t = monitor.plant_time
        if t >= 0:
            progress.run(label, t, duration, time.monotonic() - started)
        if outage and course.killed_at is None and t >= outage[0]:
            launch.kill('controller')
            course.killed_at = t
            progress.line(f'{label}: controller killed at t = {t:.3f} s')
        if outage and course.killed_at is not None and course.restarted_at is None and \
                t >= outage[1]:
            launch.add(restart)
            course.restarted_at = t
            progress.line(f'{label}: controller restarted at t = {t:.3f} s')
        while pending and monitor.plant_time >= pending[0][0]:
            at, name = pending.pop(0)
            if not monitor.set_controller_parameter('controller_type', name):
                msg = f'the controller refused controller_type {name} at t = {at:g} s'
                raise ExperimentError(msg)
            progress.line(f'{label}: switched to {name} at t = {monitor.plant_time:.3f} s')
    course.wall = time.monotonic() - started
    return course


def _analysis(bag: Path, out_dir: Path, case: str, duration: float, course: _Course,
              saturation: Saturation | None, outage: tuple[float, float] | None) -> dict:
    """Analyse the run's bag: metrics, figures, segments, scenario figures, traces, note."""
    note, scenario, traces = course.note, {}, None
    try:
        # The report shows the arm moving in the disturbed case, the paper's figures' case.
        # Every sample is kept only for what needs them: the outage's re-acquisition and the
        # saturation figures; otherwise the analysis streams in bounded memory.
        result = analyze(bag, out_dir / 'analysis', end=duration,
                         animation=case == 'disturbed',
                         samples=saturation is not None or bool(outage))
        metrics, figures, segments = result.metrics, list(result.figures), result.segments
        traces = result.display.traces()
        if saturation is not None and len(result.t) > 1:
            scenario = saturation.figures(result.t, result.q - result.q_d, result.u)
        if outage and course.restarted_at is not None:
            resumed = _resumed(bag, course.restarted_at)
            back = None if resumed is None else reacquisition_time(
                result.t, result.q, result.q_d, resumed, REACQUIRED_BOUND)
            outage_note = (f'outage: controller killed at t = {course.killed_at:.3f} s, braked, '
                           f'restarted at t = {course.restarted_at:.3f} s, '
                           + ('no command since' if resumed is None else
                              f'commanding again at t = {resumed:.3f} s (discovery), tracking '
                              + (f're-acquired at t = {back:.3f} s, {back - resumed:.2f} s '
                                 'later' if back is not None else 'not re-acquired')))
            note = (note + '; ' if note else '') + outage_note
        if not result.closed:
            note = (note + '; ' if note else '') + 'the bag was not closed'
    except BagError as error:
        metrics, figures, segments = None, [], []
        note = (note + '; ' if note else '') + f'analysis failed: {error}'
    if note.startswith('the plant stopped'):
        metrics = None
    return {'metrics': metrics, 'figures': figures, 'segments': segments, 'note': note,
            'scenario': scenario, 'traces': traces}


def run_case(run: Run, out_dir: Path, monitor: Monitor, progress: Progress, label: str = '',
             switches: Sequence[tuple[float, str]] = (),
             outage: tuple[float, float] | None = None,
             saturation: Saturation | None = None,
             recorder_params: dict | None = None) -> RunSummary:
    """
    Run one live run (mode lockstep or realtime) into ``out_dir`` and analyse its bag.

    switches: (plant time s, controller) pairs: the law is switched through the parameter
    service once the plant has passed that time (lockstep runs faster than real time, so the
    switch lands a few samples later; the report gives the instant from the bag). outage
    (T1, T2): SIGKILL the controller at plant time T1 and start it again at T2 (realtime); the
    summary gives the time at which tracking was re-acquired. saturation: the plant's and the
    law's current limits and the law's anti-windup switch (Saturation.apply); the default
    arm's end stops stay. recorder_params add the recorder's (``max_bag_size``,
    ``max_bag_duration``: a long run in split files). The offline twin (Run.twin) is attached
    unless switches or an outage make the run one the offline simulator does not repeat.
    """
    if not run.live:
        msg = f'run_case runs the nodes: give mode lockstep or realtime, got {run.mode!r}'
        raise ValueError(msg)
    if contract.normalize_namespace(run.namespace) != monitor.namespace:
        msg = (f'the run is in namespace {run.namespace!r}, the monitor follows '
               f'{monitor.namespace!r}: give Monitor(run.namespace)')
        raise ValueError(msg)
    if saturation is not None:
        run = saturation.apply(run)
    out_dir.mkdir(parents=True, exist_ok=True)
    bag = out_dir / 'bag'
    lockstep = run.mode == 'lockstep'
    label = label or f'{run.law}/{run.case_name()} ({run.mode})'
    nodes = _nodes(run, out_dir, recorder_params)
    # Messages of a previous run may still be queued: take them before counting this run's.
    monitor.spin(0.5)
    monitor.reset()
    wall0 = time.monotonic()
    # Recorder first, then generator and controller, the plant last, once all that follow
    # its state and status (this monitor too) listen: launcher.Launch.
    launch = Launch(monitor, out_dir, run.mode, run.namespace)
    try:
        ready = [(lambda: monitor.controller_parameters(STARTUP_TIMEOUT),
                  'the controller parameter services')] if switches else []
        launch.start(nodes, ready)
        course = _drive(launch, monitor, progress, label, lockstep, run.duration, switches,
                        outage, dataclasses.replace(nodes[2], log_name='controller_restarted'))
        if not lockstep:
            # The generator follows the wall clock and would publish for ever: with the plant
            # it stops, so that the recorder can fall idle. Its last rows, up to lookahead
            # past the last state, went out well before.
            launch.stop(['plant_simulator', 'trajectory_generator'])
        # Publishers must stay up until the recorder has taken everything they sent.
        launch.wait_for(lambda: monitor.recorder_idle(1.0), RECORDER_CATCH_UP,
                        'the recorder to catch up', [launch['recorder']])
    finally:
        launch.stop()
    found = _analysis(bag, out_dir, run.case_name(), run.duration, course, saturation, outage)
    wall = course.wall
    progress.line(f'{label}: done in {time.monotonic() - wall0:.1f} s'
                  + (f' ({monitor.plant_time / wall:.2f}x real time)'
                     if wall > 0 and monitor.plant_time > 0 else '')
                  + (f' - {found["note"]}' if found['note'] else ''))
    offline, offline_note = (None, '') if switches or outage else _offline(run)
    return RunSummary(run.law, run.case_name(), bag, found['metrics'], found['figures'],
                      offline=offline, note=found['note'], settings=run.settings(),
                      segments=found['segments'], offline_note=offline_note,
                      variant=saturation.variant(run.law) if saturation else '',
                      preset=run.preset or '', scenario=found['scenario'],
                      traces=found['traces'])


def run_compare(root: Path, mode: str = 'lockstep', duration: float = 10.0,
                rate: float = 1000.0, controllers: Sequence[str] = COMPARE_ORDER,
                cases: Sequence[str] = ('nominal', 'disturbed'),
                presets: Sequence[str] = COMPARE_PRESETS) -> Path:
    """
    Every controller on every case, then again with each of presets it has; report.md's path.

    The default presets are judged against section 5's claims, and each further preset set
    again (with the default of a law that lacks it).
    """
    stamp = datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    out = root / stamp
    out.mkdir(parents=True, exist_ok=False)
    progress = Progress()
    monitor = Monitor()
    runs = []
    plan = [(n, None) for n in controllers] + [
        (n, preset) for preset in presets for n in controllers if preset in REGISTRY[n].PRESETS]
    plan = [(n, preset, c) for n, preset in plan for c in cases]
    try:
        for i, (name, preset, case) in enumerate(plan, 1):
            tag = f'{name}_{preset}' if preset else name
            label = f'[{i}/{len(plan)}] {tag}/{case} ({mode})'
            run = Run(name, case, preset=preset, rate=rate, duration=duration, mode=mode)
            runs.append(run_case(run, out / f'{tag}_{case}', monitor, progress, label))
    finally:
        monitor.close()
    return write_report(out, runs, 'debc_ros comparison experiment',
                        {'mode': mode, 'duration': f'{duration:g} s', 'rate': f'{rate:g} Hz',
                         'plant': 'true parameters of section 5, M = 1 kg',
                         'started': stamp})


@dataclass(frozen=True)
class Saturation:
    """
    The saturation scenario of one run: drives limited to ``effort`` (A, u1 / u2), the law told.

    anti_windup: the law's switch (None for a law without one). The arm keeps its default end
    stops (PlantLimits), in the nodes and in the offline twin alike.
    """

    effort: tuple[float, float]
    anti_windup: bool | None = None

    @property
    def limits(self) -> PlantLimits:
        return PlantLimits(effort=self.effort)

    def apply(self, run: Run) -> Run:
        """Give the run at these limits, its law told and its anti-windup switched."""
        gains = {} if self.anti_windup is None else {'anti_windup': self.anti_windup}
        return run.replace(limits=self.limits, gains={**run.gains, **gains})

    def variant(self, controller: str) -> str:
        limits = f'{self.effort[0]:g} / {self.effort[1]:g} A'
        if self.anti_windup is None:
            return limits
        return f'{limits}, anti-windup {"on" if self.anti_windup else "off"}'

    def figures(self, t, error, u) -> dict:
        """Time at the limit per input (s) and the time tracking settled for good (s)."""
        return {'time_saturated': time_at_limit(u, self.effort, float(t[1] - t[0])),
                'recovery_time': settled_from(t, error)}


def run_saturation(root: Path, effort: tuple[float, float], mode: str = 'lockstep',
                   duration: float = 5.0, rate: float = 1000.0,
                   controllers: Sequence[str] = COMPARE_ORDER, case: str = 'disturbed') -> Path:
    """Every law at these current limits, with and without its anti-windup; report.md path."""
    stamp = datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    out = root / stamp
    out.mkdir(parents=True, exist_ok=False)
    progress, monitor = Progress(), Monitor()
    plan = [(name, Saturation(effort, aw)) for name in controllers
            for aw in ((True, False) if has_anti_windup(name) else (None,))]
    runs = []
    try:
        for i, (name, scenario) in enumerate(plan, 1):
            tag = 'aw_off' if scenario.anti_windup is False else 'aw_on'
            run = Run(name, case, rate=rate, duration=duration, mode=mode)
            runs.append(run_case(run, out / f'{name}_{tag}', monitor, progress,
                                 f'[{i}/{len(plan)}] {name} ({scenario.variant(name)})',
                                 saturation=scenario))
    finally:
        monitor.close()
    return write_report(out, runs, 'debc_ros saturation scenario',
                        {'mode': mode, 'duration': f'{duration:g} s', 'rate': f'{rate:g} Hz',
                         'case': case, 'effort limits': f'{effort[0]:g} / {effort[1]:g} A',
                         'end stops': '{:g} / {:g} m'.format(*PlantLimits().ell),
                         'started': stamp})


def _effort(text: str) -> tuple[float, float]:
    """Parse U1:U2 (A, both > 0); ValueError naming the argument."""
    first, sep, second = text.partition(':')
    try:
        u1, u2 = float(first), float(second)
    except ValueError:
        u1 = u2 = float('nan')
    if not sep or not (0.0 < u1 < math.inf and 0.0 < u2 < math.inf):
        msg = f'--saturation {text!r}: want U1:U2 with both limits > 0 (A)'
        raise ValueError(msg)
    return u1, u2


def _controllers(text: str) -> tuple[str, ...]:
    """Parse NAME[,NAME...] of registered laws, in the registry's order; ValueError if not."""
    names = [n.strip() for n in text.split(',') if n.strip()]
    unknown = [n for n in names if n not in REGISTRY]
    if unknown or not names:
        msg = (f'--controllers {text!r}: want names among {", ".join(REGISTRY)}'
               + (f' (unknown: {", ".join(unknown)})' if unknown else ''))
        raise ValueError(msg)
    return tuple(n for n in COMPARE_ORDER if n in names)


def _switches(text: str) -> list[tuple[float, str]]:
    """Parse T:NAME[,T:NAME...]; ValueError naming the bad item."""
    out = []
    for item in filter(None, (part.strip() for part in text.split(','))):
        at, sep, name = item.partition(':')
        try:
            t = float(at)
        except ValueError:
            t = float('nan')
        if not sep or not t >= 0.0 or name not in REGISTRY:
            msg = (f'--switch item {item!r}: want T:NAME with T >= 0 s and NAME one of '
                   f'{", ".join(REGISTRY)}')
            raise ValueError(msg)
        out.append((t, name))
    return out


def _resumed(bag: Path, after: float) -> float | None:
    """Plant time (s) at which the plant's status turned to running again after a time."""
    from debc_ros.bag import read_run
    status = read_run(bag).status
    if status is None:
        return None
    running = (status.column('state') == contract.PlantState.RUNNING) & \
        (status.column('time') >= after)
    return float(status.column('time')[running][0]) if running.any() else None


def _outage(text: str) -> tuple[float, float] | None:
    """Parse T1:T2 (0 <= T1 < T2, s); ValueError naming the argument."""
    if not text:
        return None
    first, sep, second = text.partition(':')
    try:
        t1, t2 = float(first), float(second)
    except ValueError:
        t1 = t2 = float('nan')
    if not sep or not 0.0 <= t1 < t2:
        msg = f'--outage {text!r}: want T1:T2 with 0 <= T1 < T2 (s of plant time)'
        raise ValueError(msg)
    return t1, t2


def _single(run: Run, root: Path, switches: Sequence[tuple[float, str]],
            outage: tuple[float, float] | None, recorder_params: dict) -> int:
    """Run one experiment run with its report; the exit status (1: the run failed)."""
    stamp = datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    out = root / stamp / f'{run.law}_{run.case_name()}'
    monitor = Monitor()
    try:
        summary = run_case(run, out, monitor, Progress(), switches=switches, outage=outage,
                           recorder_params=recorder_params)
    finally:
        monitor.close()
    report = write_report(out.parent, [summary], 'debc_ros experiment',
                          {'mode': run.mode, 'duration': f'{run.duration:g} s',
                           'rate': f'{run.rate:g} Hz', 'started': stamp})
    print(f'report: {report}')
    return 0 if summary.metrics is not None else 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='experiment',
        description='Run plant, trajectory, controller and recorder as processes; analyse.')
    parser.add_argument('--compare', action='store_true',
                        help='every controller on the nominal and disturbed case, with report')
    parser.add_argument('--controller', default='debc', choices=sorted(REGISTRY),
                        help='controller of a single run (default: debc)')
    parser.add_argument('--controllers', default=','.join(COMPARE_ORDER), metavar='NAME[,NAME...]',
                        help='controllers of --compare and --saturation (default: all, '
                        '%(default)s)')
    parser.add_argument('--case', default='disturbed', choices=sorted(CASES),
                        help='disturbance case of a single run (default: disturbed)')
    parser.add_argument('--preset', default=None, metavar='NAME',
                        help="preset of a single run's law (default: its default preset; "
                             'fair, fair_500hz: the tuned ones, docs/tuning.md)')
    parser.add_argument('--realtime', action='store_true',
                        help='wall-clock timers instead of the deterministic lockstep mode')
    parser.add_argument('--duration', type=float, default=10.0, help='seconds per run')
    parser.add_argument('--rate', type=float, default=1000.0, help='plant/controller rate, Hz')
    parser.add_argument('--output', type=Path, default=Path('runs'),
                        help='directory for runs (default: runs/)')
    parser.add_argument('--switch', default='', metavar='T:NAME[,T:NAME...]',
                        help='switch the controller type at these plant times (s) through the '
                        'parameter service, in one recorded run')
    parser.add_argument('--outage', default='', metavar='T1:T2',
                        help='realtime: SIGKILL the controller at plant time T1 (s) and start '
                        'it again at T2; the report gives the time to re-acquire tracking')
    parser.add_argument('--saturation', nargs='?', const=DEFAULT_SATURATION, default=None,
                        metavar='U1:U2',
                        help='every law at these current limits (A; default %(const)s, the '
                        "plant's defaults), with and without its anti-windup, with report")
    parser.add_argument('--plant-limits', action='store_true',
                        help="keep the plant's end stops and current limits (default: the "
                        "paper's unlimited model, as the offline simulator)")
    parser.add_argument('--max-bag-size', type=int, default=0, metavar='BYTES',
                        help='split the bag of a single run into files of this size (0: one '
                        'file), as recorder --max-bag-size')
    parser.add_argument('--max-bag-duration', type=float, default=0.0, metavar='S',
                        help='split the bag of a single run every S s of receive time')
    args = parser.parse_args(argv)
    try:
        switches = _switches(args.switch)
        outage = _outage(args.outage)
        effort = None if args.saturation is None else _effort(args.saturation)
        controllers = _controllers(args.controllers)
    except ValueError as error:
        parser.error(str(error))
    presets = REGISTRY[args.controller].PRESETS
    if args.preset is not None and args.preset not in presets:
        parser.error(f'--preset {args.preset!r}: {args.controller} has ' + ', '.join(presets))
    if outage and not args.realtime:
        parser.error('--outage needs --realtime (lockstep waits for its controller)')
    if not args.duration > 0 or not args.rate > 0:
        parser.error('--duration and --rate must be > 0')
    if args.max_bag_size < 0 or args.max_bag_duration < 0:
        parser.error('--max-bag-size and --max-bag-duration must be >= 0')
    mode = 'realtime' if args.realtime else 'lockstep'
    try:
        if args.compare:
            report = run_compare(args.output, mode, args.duration, args.rate, controllers)
            print(f'report: {report}')
            return 0
        if effort is not None:
            report = run_saturation(args.output, effort, mode, args.duration, args.rate,
                                    controllers)
            print(f'report: {report}')
            return 0
        run = Run(args.controller, args.case, preset=args.preset, rate=args.rate,
                  duration=args.duration, mode=mode,
                  limits=PlantLimits() if args.plant_limits else UNLIMITED)
        return _single(run, args.output, switches, outage,
                       {'max_bag_size': args.max_bag_size,
                        'max_bag_duration': args.max_bag_duration})
    except (ExperimentError, OSError) as error:
        return fail(error)
    except KeyboardInterrupt:
        return interrupted('error: interrupted')


if __name__ == '__main__':
    sys.exit(main())
