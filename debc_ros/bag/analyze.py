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
Analyse a recorded run: tracking metrics, metrics.json and the figures of the paper's kind.

Samples are the plant's states (``/joint_states``, at their header stamps). The reference is
interpolated at those stamps from its own stamps (``data[0]``), and the input is the state's
``effort`` field: the input applied during the step that ended at that state, so q, q_d and u
of one row belong to the same instant. Time is measured from the first analysed state.

When the controller publishes a disturbance estimate (diagnostics elements ``w_hat_*``) and the
plant its true lumped disturbance (``/plant_simulator/disturbance``, ``w_phi,w_ell``), the two
are compared at the true disturbance's stamps.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
import gc
import json
from pathlib import Path
import sys
from typing import Any

from debc_ros import contract
from debc_ros.contract import CONTROLLER_STATUS, DIAGNOSTICS_OLD, PLANT_STATUS, TELEMETRY
from debc_ros.core.disturbance import CASES
from debc_ros.core.metrics import MetricsAccumulator, RunningSum
import numpy as np

from .animation import SPAN, write_arm_gif
from .errors import BagError
from .reader import (ArraySeries, Bag, JOINT_STATE, JointStateSeries, law_internals, MULTI_ARRAY,
                     open_bag)
from .report import RMS_WINDOW, Traces
from .streaming import Envelope, HORIZON, OnReference, Reorder, TrailingRms

__all__ = ['AnalysisResult', 'analyze', 'compare', 'Display', 'main']

JOINTS = ('phi', 'ell')
UNITS = {'phi': 'rad', 'ell': 'm'}
DISTURBANCE = '/plant_simulator/disturbance'
LOST = 'lost'


Columns = list[tuple[np.ndarray, np.ndarray]]


@dataclass
class Display:
    """A run's series at display resolution: per joint (t, values), t from the first state (s)."""

    q: Columns
    q_d: Columns
    #: q - q_d, and its RMS over the trailing report.RMS_WINDOW s.
    error: Columns
    error_rms: Columns
    inputs: Columns
    #: The controller's disturbance estimate and the plant's true disturbance, when recorded.
    estimate: Columns | None = None
    truth: Columns | None = None

    def traces(self) -> Traces:
        """Give the series the report's overlays draw."""
        return Traces(self.error, self.error_rms, self.inputs)


@dataclass
class AnalysisResult:
    """What :func:`analyze` found and wrote."""

    bag: Path
    out_dir: Path | None
    closed: bool
    truncated: bool
    #: TrackingMetrics.as_dict() of debc_ros.core.metrics.
    metrics: dict[str, Any]
    display: Display
    #: RMS of w_hat - w per joint, when both are in the bag.
    disturbance: dict[str, float] | None = None
    #: Controller label sets of /controller/diagnostics in order, with their start times (s).
    segments: list[dict[str, Any]] = field(default_factory=list)
    figures: list[Path] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    #: The run's namespace, '' for the root.
    namespace: str = ''
    #: Every analysed sample (analyze(samples=True)): t (N,) s from the first state, and
    #: q, q_d, u (N, 2) of the same rows.
    t: np.ndarray | None = field(default=None, repr=False)
    q: np.ndarray | None = field(default=None, repr=False)
    q_d: np.ndarray | None = field(default=None, repr=False)
    u: np.ndarray | None = field(default=None, repr=False)

    def summary(self) -> str:
        """Return a few lines for a terminal."""
        m = self.metrics
        lines = [
            f'{self.bag}{f" {self.namespace}" if self.namespace else ""}: '
            f'{m["samples"]} samples over {m["duration"]:.3f} s'
            + ('' if self.closed else ' (bag not closed)'),
            f'  RMS error      phi {m["rms_error_phi"]:.3e} rad   ell {m["rms_error_ell"]:.3e} m',
            f'  RMS error t>{m["transient"]:g}s phi {m["rms_error_steady_phi"]:.3e} rad   '
            f'ell {m["rms_error_steady_ell"]:.3e} m',
            f'  max error      phi {m["max_error_phi"]:.3e} rad   ell {m["max_error_ell"]:.3e} m',
            f'  RMS input      u1 {m["rms_input_phi"]:.3f} A   u2 {m["rms_input_ell"]:.3f} A',
        ]
        if self.disturbance:
            gap = self.disturbance
            lines.append(f'  RMS w_hat - w  phi {gap["phi"]:.3e}   ell {gap["ell"]:.3e}')
        if len(self.segments) > 1:
            lines.append(f'  {len(self.segments)} controller segments (labels changed)')
        if self.out_dir is not None:
            lines.append(f'  wrote {self.out_dir}')
        lines.extend(f'  warning: {w}' for w in self.warnings)
        return '\n'.join(lines)


def _default_out_dir(bag: Path) -> Path:
    if bag.is_dir():
        return bag.with_name(bag.name + '_analysis')
    stem = bag.name.split('.')[0]
    return bag.with_name(stem + '_analysis')


def _stamps(series: Any) -> np.ndarray:
    """Message stamps, falling back to receive time where a message carries none."""
    stamp = np.asarray(series.stamp, dtype=float)
    return np.where(np.isfinite(stamp), stamp, series.t)


class _Origins:
    """
    Plant time of states: stamp less the origin of the newest status received before each.

    The plant's status gives the origin, else the controller's (a robot without a plant
    status), else states keep their stamps (bags of the older layout). States wait until the
    source is known, at most PENDING_STATES of them.
    """

    PENDING_STATES = 60_000

    def __init__(self, sources: list[str]) -> None:
        self.sources = sources
        # Per source: receive times (s) at which the origin changed, and the origins.
        self.changes: dict[str, tuple[list[float], list[float]]] = {s: ([], []) for s in sources}
        self.chosen: str | None = None if sources else ''
        self.pending: list[tuple[np.ndarray, ...]] = []
        self.late_choice = False

    def status(self, topic: str, series: ArraySeries) -> None:
        if 'origin' not in series.names:
            return
        times, origins = self.changes[topic]
        origin = series.column('origin')
        for t, value in zip(series.t[np.isfinite(origin)], origin[np.isfinite(origin)]):
            if not origins or value != origins[-1]:
                times.append(float(t))
                origins.append(float(value))
        if not origins:
            return
        if self.chosen is None and topic == self.sources[0]:
            self.chosen = topic
        elif self.chosen is not None and topic != self.chosen and (
                not self.chosen or self.sources.index(topic) < self.sources.index(self.chosen)):
            self.late_choice = True   # the whole bag would have given this source

    def states(self, stamps: np.ndarray, t: np.ndarray, *rest: np.ndarray
               ) -> list[tuple[np.ndarray, ...]]:
        """Return (plant time, *rest) of the states whose origin is now known."""
        self.pending.append((stamps, t, *rest))
        if self.chosen is None and sum(p[0].size for p in self.pending) > self.PENDING_STATES:
            self.choose()
        if self.chosen is None:
            return []
        out = [(self._plant_time(p[0], p[1]), *p[2:]) for p in self.pending]
        self.pending = []
        return out

    def choose(self) -> None:
        """Take the first source with an origin so far (the end of the bag, or too long)."""
        if self.chosen is None:
            self.chosen = next((s for s in self.sources if self.changes[s][1]), '')

    def _plant_time(self, stamps: np.ndarray, t: np.ndarray) -> np.ndarray:
        if not self.chosen:
            return stamps
        times, origins = self.changes[self.chosen]
        i = np.searchsorted(np.asarray(times), t, side='right') - 1
        return stamps - np.asarray(origins)[np.clip(i, 0, None)]


def _columns(series: ArraySeries, names: tuple[str, ...]) -> np.ndarray:
    """Give (n, len(names)) values, NaN where the messages lack an element."""
    return np.column_stack([series.column(n) if n in series.names else np.full(len(series), np.nan)
                            for n in names])


class _RunStream:
    """
    One run's analysis while its bag is read chunk by chunk, in memory bounded by the chunk.

    The states and reference are sorted by stamp (streaming.Reorder), the reference is
    interpolated at the states' plant times inside its range (streaming.OnReference), states
    with non-finite values are left out, and each state is paired with the next state's effort
    (the input held over the step that starts at it). The metrics are accumulated exactly
    (core.metrics.MetricsAccumulator), the series kept at display resolution.
    """

    RING = 8192   # recent samples kept to find the input's jump at a controller switch

    def __init__(self, bag: Bag, namespace: str, transient: float, end: float | None,
                 keep_samples: bool) -> None:
        self.path, self.ns, self.end = bag.path, namespace, end
        present = {name for name, info in bag.topics.items() if info.message_count}
        telemetry = namespace + TELEMETRY
        self.diag_topic = telemetry if telemetry in present and \
            bag.topics[telemetry].msgtype == MULTI_ARRAY else namespace + DIAGNOSTICS_OLD
        self.status_topics = [namespace + t for t in (PLANT_STATUS, CONTROLLER_STATUS)
                              if namespace + t in present and
                              bag.topics[namespace + t].msgtype == MULTI_ARRAY]
        self.topics = [namespace + t for t in ('/joint_states', '/reference', DISTURBANCE)] + \
            [self.diag_topic] + self.status_topics
        self.origins = _Origins(self.status_topics)
        self.states = Reorder(4)
        self.reference = Reorder(2)
        self.aligned = OnReference(4, 2)
        self.has_joints = self.has_layout = False
        self.joint_names: tuple[str, ...] = ()   # of a state message that lacks phi or ell
        self.ref_names: tuple[str, ...] = ()
        self.non_finite = self.usable = self.emitted = 0
        self.previous: tuple[float, np.ndarray, np.ndarray] | None = None
        self.t0: float | None = None
        self.metrics = MetricsAccumulator(transient)
        # q (2), q_d (2), e (2), u (2) and the trailing RMS of e (2).
        self.display = Envelope(10)
        self.rms = TrailingRms(2, RMS_WINDOW)
        self.first_seconds: list[np.ndarray] = []   # t, q, q_d for the animation
        self.samples: list[np.ndarray] | None = [] if keep_samples else None
        self.ring = np.zeros((0, 3))
        self.ring_start = 0
        # Controller segments: [labels, first stamp, last stamp, rows] of each.
        self.segments: list[list[Any]] = []
        # Per switch: the jump (A), None if the run starts or ends at it, LOST if its samples
        # went by before the switch was read.
        self.jumps: dict[int, list[float] | None | str] = {}
        # Disturbance estimate (w_hat) and truth (w), each sorted, kept for the figure, and
        # the truth paired with the interpolated estimate for the RMS of their gap.
        self.estimate, self.truth = Reorder(2), Reorder(2)
        self.estimate_shown, self.truth_shown = Envelope(2), Envelope(2)
        self.has_estimate = self.has_truth = False
        self.gap = OnReference(2, 2)
        self.gap_squares = [RunningSum(1), RunningSum(1)]
        self.gap_count = [0, 0]
        self.gap_inside = 0

    def add(self, pieces: dict[str, Any]) -> None:
        """Take one chunk's pieces: statuses first, so that its states find their origin."""
        ns = self.ns
        for topic in self.status_topics:
            if isinstance(pieces.get(topic), ArraySeries):
                self.origins.status(topic, pieces[topic])
        ref = pieces.get(ns + '/reference')
        if isinstance(ref, ArraySeries):   # its type was checked when the bag was opened
            self._reference(ref)
        js = pieces.get(ns + '/joint_states')
        if isinstance(js, JointStateSeries):
            self._states(js)
        diag = pieces.get(self.diag_topic)
        if isinstance(diag, ArraySeries):
            self._diagnostics(law_internals(diag) if self.diag_topic.endswith(TELEMETRY)
                              else diag)
        truth = pieces.get(ns + DISTURBANCE)
        if isinstance(truth, ArraySeries):
            self.has_truth |= all(n in truth.names for n in ('w_phi', 'w_ell'))
            self._truth(*self.truth.add(_stamps(truth), _columns(truth, ('w_phi', 'w_ell'))))
        self._resolve_jumps()

    def _reference(self, ref: ArraySeries) -> None:
        self.ref_names = ref.names
        need = ('phi_d', 'ell_d')
        if all(name in ref.names for name in need):
            self.has_layout = True
        self.aligned.reference(*self.reference.add(_stamps(ref), _columns(ref, need)))

    def _states(self, js: JointStateSeries) -> None:
        if not all(name in js.names for name in JOINTS):
            self.joint_names = js.names
            pos = eff = np.full((len(js), 2), np.nan)
        else:
            self.has_joints = True
            cols = [js.names.index(name) for name in JOINTS]
            pos, eff = js.position[:, cols], js.effort[:, cols]
        for ts, q, u in self.origins.states(_stamps(js), js.t, pos, eff):
            self._sorted_states(*self.states.add(ts, np.column_stack((q, u))))

    def _sorted_states(self, ts: np.ndarray, qu: np.ndarray, final: bool = False) -> None:
        ts, qu, q_d = self.aligned.samples(ts, qu, final)
        finite = np.all(np.isfinite(qu), axis=1)
        self.non_finite += int((~finite).sum())
        ts, qu, q_d = ts[finite], qu[finite], q_d[finite]
        self.usable += ts.size
        if ts.size == 0:
            return
        # Each state with the next one's effort.
        if self.previous is not None:
            ts = np.concatenate(([self.previous[0]], ts))
            q = np.concatenate((self.previous[1][None], qu[:, :2]))
            q_d = np.concatenate((self.previous[2][None], q_d))
            u = qu[:, 2:]
        else:
            q, u = qu[:, :2], qu[1:, 2:]
        self.previous = (ts[-1], q[-1], q_d[-1])
        self._emit(ts[:-1], q[:-1], q_d[:-1], u)

    def _emit(self, ts: np.ndarray, q: np.ndarray, q_d: np.ndarray, u: np.ndarray) -> None:
        if ts.size == 0:
            return
        if self.t0 is None:
            self.t0 = float(ts[0])
        t = ts - self.t0
        if self.end is not None:
            keep = t <= self.end + 1e-9
            t, q, q_d, u = t[keep], q[keep], q_d[keep], u[keep]
            if t.size == 0:
                return
        self.emitted += t.size
        e = q - q_d
        try:
            self.metrics.add(t, q, q_d, u)
        except ValueError as exc:
            msg = f'{self.path}: {exc}'
            raise BagError(msg) from None
        self.display.add(t, np.column_stack((q, q_d, e, u, self.rms.add(t, e))))
        if t[0] <= SPAN + 1.0:
            self.first_seconds.append(np.column_stack((t, q, q_d)))
        if self.samples is not None:
            self.samples.append(np.column_stack((t, q, q_d, u)))
        self.ring = np.concatenate((self.ring, np.column_stack((t, u))))
        self._resolve_jumps()
        if self.ring.shape[0] > self.RING:
            cut = self.ring.shape[0] - self.RING
            self.ring, self.ring_start = self.ring[cut:], self.ring_start + cut

    def _diagnostics(self, diag: ArraySeries) -> None:
        stamps = _stamps(diag)
        labels = [diag.labels[i] for i in diag.label_index]
        for k, names in enumerate(labels):
            if self.segments and self.segments[-1][0] == names:
                self.segments[-1][2] = stamps[k]
                self.segments[-1][3] += 1
            else:
                self.segments.append([names, stamps[k], stamps[k], 1])
        # Rows without an estimate (another law) stay, as gaps in the figure.
        self.has_estimate |= all(n in diag.names for n in ('w_hat_phi', 'w_hat_ell'))
        self._estimate(*self.estimate.add(stamps, _columns(diag, ('w_hat_phi', 'w_hat_ell'))))

    def _estimate(self, t: np.ndarray, w_hat: np.ndarray) -> None:
        self.estimate_shown.add(t, w_hat)
        self.gap.reference(t, w_hat)

    def _truth(self, t: np.ndarray, w: np.ndarray, final: bool = False) -> None:
        self.truth_shown.add(t, w)
        tt, w, w_hat = self.gap.samples(t, w, final)
        self.gap_inside += tt.size
        gap = w_hat - w
        for j in range(2):
            ok = np.isfinite(gap[:, j])
            self.gap_squares[j].add(gap[ok, j] ** 2)
            self.gap_count[j] += int(ok.sum())

    def _resolve_jumps(self) -> None:
        """Find the jump in u at each switch: the new law's first input less the old one's last."""
        if self.t0 is None or self.ring.shape[0] == 0:
            return
        for number, segment in enumerate(self.segments[1:], start=1):
            if number in self.jumps:
                continue
            at = float(segment[1] - self.t0) - 1e-9
            if self.ring[-1, 0] < at:
                continue
            k = int(np.searchsorted(self.ring[:, 0], at))
            if k > 0:
                self.jumps[number] = [float(v) for v in self.ring[k, 1:] - self.ring[k - 1, 1:]]
            else:
                self.jumps[number] = LOST if self.ring_start > 0 else None

    def finish(self) -> None:
        """End the bag: release everything held and check what was found."""
        self.origins.choose()
        for ts, q, u in self.origins.states(np.zeros(0), np.zeros(0), np.zeros((0, 2)),
                                            np.zeros((0, 2))):
            self._sorted_states(*self.states.add(ts, np.column_stack((q, u))))
        self.aligned.reference(*self.reference.flush())
        self._sorted_states(*self.states.flush(), final=True)
        self._estimate(*self.estimate.flush())
        self._truth(*self.truth.flush(), final=True)
        self._resolve_jumps()
        if not self.has_joints:
            msg = f'{self.path}: /joint_states names {list(self.joint_names)} lack phi or ell'
            raise BagError(msg)
        if not self.has_layout:
            msg = (f'{self.path}: /reference does not carry the contract layout '
                   f'(elements {", ".join(self.ref_names)})')
            raise BagError(msg)
        inside = self.usable + self.non_finite
        if self.aligned.references < 2:
            msg = f'{self.path}: fewer than 2 usable /reference samples'
            raise BagError(msg)
        if inside < 2:
            msg = f'{self.path}: /joint_states and /reference stamps do not overlap'
            raise BagError(msg)
        if self.usable < 3:
            msg = f'{self.path}: fewer than 3 usable /joint_states samples'
            raise BagError(msg)
        if self.end is not None and self.emitted < 2:
            msg = f'{self.path}: fewer than 2 state samples before t = {self.end:g} s'
            raise BagError(msg)

    def warnings(self) -> list[str]:
        found = []
        if self.aligned.outside:
            found.append(f'{self.aligned.outside} state samples outside the reference time '
                         'range were left out')
        if self.non_finite:
            found.append(f'{self.non_finite} state samples with non-finite values were left out')
        late = self.states.late + self.reference.late
        if late:
            found.append(f'{late} state or reference samples more than {HORIZON:g} s out of '
                         'stamp order were left out')
        if self.origins.late_choice:
            found.append('the plant status came after the first states; their plant time '
                         'was taken from the controller status')
        if LOST in self.jumps.values():
            found.append('the input jump at a controller switch could not be placed')
        return found

    def segment_list(self) -> list[dict[str, Any]]:
        out = []
        for number, (names, first, last, rows) in enumerate(self.segments):
            segment = {'start': float(first - self.t0), 'stop': float(last - self.t0),
                       'messages': rows, 'labels': list(names)}
            if isinstance(self.jumps.get(number), list):
                segment['u_jump'] = self.jumps[number]
            out.append(segment)
        return out

    def disturbance_rms(self) -> dict[str, float] | None:
        if not (self.has_estimate and self.has_truth) or self.gap.references < 2 or \
                self.gap_inside < 2:
            return None
        return {j: float(np.sqrt(self.gap_squares[i].result()[0] / self.gap_count[i]))
                if self.gap_count[i] else float('nan') for i, j in enumerate(JOINTS)}

    def shown(self) -> Display:
        """Give the series at display resolution, time from the first analysed state."""
        def shift(columns: list[tuple[np.ndarray, np.ndarray]]) -> list[tuple[np.ndarray, ...]]:
            return [(t - self.t0, v) for t, v in columns]

        columns = self.display.columns()
        return Display(
            q=columns[0:2], q_d=columns[2:4], error=columns[4:6], inputs=columns[6:8],
            error_rms=columns[8:10],
            estimate=shift(self.estimate_shown.columns()) if self.has_estimate else None,
            truth=shift(self.truth_shown.columns()) if self.has_truth else None)


def _figures(result: AnalysisResult, out_dir: Path) -> list[Path]:
    """Joint vs desired, tracking errors, inputs and disturbance estimate, as PNG files."""
    from matplotlib.figure import Figure  # Agg canvas; imported here as it is slow to load

    shown = result.display
    switches = [s['start'] for s in result.segments[1:]]
    paths: list[Path] = []

    def save(fig: Any, name: str) -> None:
        for ax in fig.axes:
            for x in switches:
                ax.axvline(x, color='0.6', linestyle=':', linewidth=1)
            ax.grid(True, alpha=0.3)
        fig.axes[-1].set_xlabel('t (s)')
        fig.tight_layout()
        path = out_dir / name
        fig.savefig(path, dpi=110)
        # A figure's artists refer to each other: free its rendering now, not at the next
        # garbage collection, so that the memory of an analysis stays flat.
        fig.clear()
        gc.collect()
        paths.append(path)

    for i, joint in enumerate(JOINTS):
        fig = Figure(figsize=(7, 3.2))
        ax = fig.subplots()
        ax.plot(*shown.q_d[i], 'k--', linewidth=1, label=f'{joint}_d')
        ax.plot(*shown.q[i], 'C0', linewidth=1, label=joint)
        ax.set_ylabel(f'{joint} ({UNITS[joint]})')
        ax.legend(loc='best')
        save(fig, f'joint_{joint}.png')

    fig = Figure(figsize=(7, 4.5))
    axes = fig.subplots(2, 1, sharex=True)
    for i, joint in enumerate(JOINTS):
        axes[i].plot(*shown.error[i], 'C3', linewidth=1)
        axes[i].set_ylabel(f'e_{joint} ({UNITS[joint]})')
    save(fig, 'tracking_error.png')

    fig = Figure(figsize=(7, 4.5))
    axes = fig.subplots(2, 1, sharex=True)
    for i, name in enumerate(('u1', 'u2')):
        axes[i].plot(*shown.inputs[i], 'C2', linewidth=1)
        axes[i].set_ylabel(f'{name} (A)')
    save(fig, 'inputs.png')

    if shown.estimate is not None or shown.truth is not None:
        fig = Figure(figsize=(7, 4.5))
        axes = fig.subplots(2, 1, sharex=True)
        units = ('rad/s^2', 'm/s^2')
        for i, joint in enumerate(JOINTS):
            if shown.truth is not None:
                axes[i].plot(*shown.truth[i], 'k', linewidth=1, label=f'w_{joint}')
            if shown.estimate is not None:
                axes[i].plot(*shown.estimate[i], 'C1--', linewidth=1, label=f'w_hat_{joint}')
            axes[i].set_ylabel(f'w_{joint} ({units[i]})')
            axes[i].legend(loc='best')
        save(fig, 'disturbance.png')
    return paths


def _required(bag: Bag, namespace: str) -> None:
    for topic in ('/joint_states', '/reference'):
        info = bag.topics.get(namespace + topic)
        if info is None or info.message_count == 0:
            have = ', '.join(sorted(bag.topics)) or 'none'
            msg = (f'{bag.path}: no messages on required topic {namespace}{topic} '
                   f'(topics: {have})')
            raise BagError(msg)
    if bag.topics[namespace + '/reference'].msgtype != MULTI_ARRAY:
        msg = f'{bag.path}: /reference is not a Float64MultiArray topic'
        raise BagError(msg)
    if bag.topics[namespace + '/joint_states'].msgtype != JOINT_STATE:
        msg = f'{bag.path}: /joint_states is not a JointState topic'
        raise BagError(msg)


def analyze(path: Path | str | Bag, out_dir: Path | str | None = None, *, transient: float = 1.0,
            figures: bool = True, end: float | None = None,
            namespace: str | None = None, animation: bool = False,
            samples: bool = False) -> AnalysisResult:
    """
    Analyse one run's bag and write ``metrics.json`` (and PNG figures) into ``out_dir``.

    The bag is read file by file and chunk by chunk, in memory that does not grow with the
    run; the metrics equal those of the whole run at once exactly (core.metrics sums in sample
    order, piece after piece). ``out_dir`` defaults to ``<bag>_analysis`` next to the bag.
    ``end`` (s after the first state) drops later samples, e.g. what a run recorded while it
    was being stopped.
    Raises BagError. ``namespace`` picks one run of a bag that holds several (loops in
    namespaces; their analyses default to ``<bag>_analysis/<namespace>``). ``animation`` adds
    ``arm.gif``, the arm and its reference over the first seconds (debc_ros.bag.animation).
    ``samples`` keeps every analysed sample in the result's t, q, q_d and u (memory grows
    with the run).
    """
    bag = path if isinstance(path, Bag) else open_bag(path)
    if bag.message_count == 0:
        msg = f'{bag.path}: bag has no messages'
        raise BagError(msg)
    ns = bag.run_namespace(namespace)
    _required(bag, ns)
    run = _RunStream(bag, ns, transient, end, samples)
    for pieces in bag.stream(run.topics):
        run.add(pieces)
    run.finish()
    metrics = run.metrics.result().as_dict()
    warnings = list(bag.warnings)
    if not bag.closed:
        warnings.append('bag was not closed (recorder stopped without finishing it)')
    result = AnalysisResult(
        bag=bag.path, out_dir=None, closed=bag.closed, truncated=bag.truncated,
        metrics=metrics, display=run.shown(), disturbance=run.disturbance_rms(),
        segments=run.segment_list(), warnings=warnings + run.warnings(), namespace=ns)
    if run.samples is not None:
        table = np.concatenate(run.samples)
        result.t, result.q, result.q_d, result.u = (table[:, 0], table[:, 1:3], table[:, 3:5],
                                                    table[:, 5:7])
    target = Path(out_dir) if out_dir is not None else _default_out_dir(bag.path)
    if out_dir is None and ns:
        target = target / ns.strip('/').replace('/', '_')
    try:
        target.mkdir(parents=True, exist_ok=True)
        if figures:
            result.figures = _figures(result, target)
        if animation:
            first = np.concatenate(run.first_seconds)
            result.figures.append(write_arm_gif(target / 'arm.gif', first[:, 0], first[:, 1:3],
                                                first[:, 3:5]))
        payload = {
            'bag': str(bag.path),
            'namespace': ns or '/',
            'closed': bag.closed,
            'truncated': bag.truncated,
            'metrics': metrics,
            'disturbance_rms_error': result.disturbance,
            'segments': result.segments,
            'message_counts': {name: info.message_count for name, info in bag.topics.items()},
            'figures': [p.name for p in result.figures],
            'warnings': result.warnings,
        }
        (target / 'metrics.json').write_text(json.dumps(payload, indent=1) + '\n', 'utf-8')
    except OSError as exc:
        msg = f'cannot write analysis to {target}: {exc.strerror or exc}'
        raise BagError(msg) from None
    result.out_dir = target
    return result


def compare(path: Path | str, out_dir: Path | str | None = None, *, case: str = 'disturbed',
            transient: float = 1.0) -> Path:
    """
    Analyse every loop of one bag (one per namespace) and write report.md comparing them.

    ``case`` is the disturbance the loops ran (a bag does not say); the report judges the
    paper's claims only where every law a claim names ran. Each loop's analysis goes to
    ``out_dir/<namespace>`` (default ``<bag>_analysis``); returns the report's path.
    """
    from .report import law_of, RunSummary, write_report
    bag = open_bag(path)
    found = contract.namespaces(list(bag.topics))
    if len(found) < 2:
        msg = (f'{bag.path}: holds the run of {found[0] or "/" if found else "no loop"} only; '
               'compare needs loops in namespaces (recorder --namespace a b)')
        raise BagError(msg)
    target = Path(out_dir) if out_dir is not None else _default_out_dir(bag.path)
    results = [analyze(bag, target / ns.strip('/').replace('/', '_'), transient=transient,
                       namespace=ns, animation=case == 'disturbed') for ns in found]
    laws = [law_of(r.segments[0]['labels']) if r.segments else r.namespace for r in results]
    runs = [RunSummary(controller=law, case=case, bag=r.bag, metrics=r.metrics,
                       figures=list(r.figures), segments=r.segments,
                       note=f'namespace {r.namespace}',
                       # The same law twice: listed, not judged.
                       variant=r.namespace if laws.count(law) > 1 else '',
                       traces=r.display.traces())
            for law, r in zip(laws, results)]
    return write_report(target, runs, f'Loops side by side in {bag.path.name}',
                        {'bag': str(bag.path), 'namespaces': ', '.join(found), 'case': case,
                         'transient': f'{transient:g} s'})


def main(argv: list[str] | None = None) -> int:
    """Command line: ``analyze BAG [-o DIR]``; prints a summary, exit 2 on errors."""
    parser = argparse.ArgumentParser(prog='analyze', description=__doc__.strip().splitlines()[0])
    parser.add_argument('bag', help='bag directory, metadata.yaml or .mcap file')
    parser.add_argument('-o', '--out-dir', help='output directory (default: <bag>_analysis)')
    parser.add_argument('--transient', type=float, default=1.0,
                        help='seconds excluded from the steady metrics (default 1)')
    parser.add_argument('--no-figures', action='store_true', help='write metrics.json only')
    parser.add_argument('--end', type=float,
                        help='ignore samples later than this many seconds after the first')
    parser.add_argument('--animation', action='store_true',
                        help='also write arm.gif: the arm and its reference moving')
    parser.add_argument('--namespace', metavar='NS',
                        help='the run of namespace NS, for a bag that holds several')
    parser.add_argument('--compare', action='store_true',
                        help='analyse every namespace of the bag and write report.md comparing '
                        'the loops')
    parser.add_argument('--case', default='disturbed', choices=list(CASES),
                        help='with --compare: the disturbance case the loops ran')
    options = parser.parse_args(argv)
    try:
        if options.compare:
            report = compare(options.bag, options.out_dir, case=options.case,
                             transient=options.transient)
            print(f'report: {report}')
            return 0
        result = analyze(options.bag, options.out_dir, transient=options.transient,
                         figures=not options.no_figures, end=options.end,
                         namespace=options.namespace, animation=options.animation)
    except BagError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    print(result.summary())
    return 0


if __name__ == '__main__':
    sys.exit(main())
