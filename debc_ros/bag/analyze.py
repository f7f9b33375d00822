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
import json
from pathlib import Path
import sys
from typing import Any

from debc_ros import contract
from debc_ros.core.disturbance import CASES
from debc_ros.core.metrics import compute_metrics
import numpy as np

from .animation import write_arm_gif
from .errors import BagError
from .reader import ArraySeries, Bag, open_bag, read_run, RunData

__all__ = ['AnalysisResult', 'analyze', 'compare', 'main']

JOINTS = ('phi', 'ell')
UNITS = {'phi': 'rad', 'ell': 'm'}


@dataclass
class AnalysisResult:
    """What :func:`analyze` found and wrote; arrays share the time base ``t`` (s)."""

    bag: Path
    out_dir: Path | None
    closed: bool
    truncated: bool
    t: np.ndarray
    q: np.ndarray
    q_d: np.ndarray
    u: np.ndarray
    #: TrackingMetrics.as_dict() of debc_ros.core.metrics.
    metrics: dict[str, Any]
    #: RMS of w_hat - w per joint, when both are in the bag.
    disturbance: dict[str, float] | None = None
    #: Controller label sets of /controller/diagnostics in order, with their start times (s).
    segments: list[dict[str, Any]] = field(default_factory=list)
    figures: list[Path] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    #: The run's namespace, '' for the root.
    namespace: str = ''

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


def _monotonic(x: np.ndarray, *arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    """Sort by x and drop repeated x, which np.interp needs."""
    order = np.argsort(x, kind='stable')
    x = x[order]
    keep = np.concatenate(([True], np.diff(x) > 0))
    return (x[keep], *(a[order][keep] for a in arrays))


def _interp(x: np.ndarray, xp: np.ndarray, fp: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(x, xp, fp[:, j]) for j in range(fp.shape[1])])


def _stamps(series: Any) -> np.ndarray:
    """Message stamps, falling back to receive time where a message carries none."""
    stamp = np.asarray(series.stamp, dtype=float)
    return np.where(np.isfinite(stamp), stamp, series.t)


def _align(run: RunData) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """Return absolute stamps, q, q_d, u at the state samples that have a reference."""
    warnings: list[str] = []
    js = run.get('/joint_states')
    ref = run.get('/reference')
    if not isinstance(ref, ArraySeries):
        msg = f'{run.path}: /reference is not a Float64MultiArray topic'
        raise BagError(msg)
    try:
        cols = [js.names.index(name) for name in JOINTS]
    except ValueError:
        msg = f'{run.path}: /joint_states names {list(js.names)} lack phi or ell'
        raise BagError(msg) from None
    need = ('phi_d', 'ell_d')
    if not all(name in ref.names for name in need):
        msg = (f'{run.path}: /reference does not carry the contract layout '
               f'(elements {", ".join(ref.names)})')
        raise BagError(msg)
    ts, q, u = _monotonic(run.plant_time(_stamps(js), js.t), js.position[:, cols],
                          js.effort[:, cols])
    tr, qr = _monotonic(_stamps(ref), np.column_stack([ref.column(n) for n in need]))
    ok = np.all(np.isfinite(qr), axis=1)
    tr, qr = tr[ok], qr[ok]
    if tr.size < 2:
        msg = f'{run.path}: fewer than 2 usable /reference samples'
        raise BagError(msg)
    inside = (ts >= tr[0]) & (ts <= tr[-1])
    if inside.sum() < 2:
        msg = f'{run.path}: /joint_states and /reference stamps do not overlap'
        raise BagError(msg)
    if not inside.all():
        warnings.append(f'{int((~inside).sum())} state samples outside the reference time '
                        'range were left out')
    ts, q, u = ts[inside], q[inside], u[inside]
    finite = np.all(np.isfinite(q), axis=1) & np.all(np.isfinite(u), axis=1)
    if not finite.all():
        warnings.append(f'{int((~finite).sum())} state samples with non-finite values '
                        'were left out')
        ts, q, u = ts[finite], q[finite], u[finite]
    if ts.size < 3:
        msg = f'{run.path}: fewer than 3 usable /joint_states samples'
        raise BagError(msg)
    # A state's effort is the input applied during the step that ended there; the metrics, like
    # the offline simulator, pair x_k with the input held over [t_k, t_k+1): the next effort.
    ts, q, u = ts[:-1], q[:-1], u[1:]
    return ts, q, _interp(ts, tr, qr), u, warnings


def _disturbance(run: RunData, t0: float) -> tuple[dict[str, Any] | None, dict[str, float] | None]:
    """Estimate and truth, each as (t, values (N, 2)) relative to t0, plus RMS of the gap."""
    diag, true = run.diagnostics, run.disturbance
    estimate = truth = None
    names_hat = ('w_hat_phi', 'w_hat_ell')
    if diag is not None and all(n in diag.names for n in names_hat):
        t, w_hat = _monotonic(_stamps(diag), np.column_stack([diag.column(n) for n in names_hat]))
        estimate = (t - t0, w_hat)
    if true is not None and all(n in true.names for n in ('w_phi', 'w_ell')):
        columns = np.column_stack([true.column(n) for n in ('w_phi', 'w_ell')])
        t, w = _monotonic(_stamps(true), columns)
        truth = (t - t0, w)
    if estimate is None and truth is None:
        return None, None
    rms = None
    if estimate is not None and truth is not None:
        te, we = estimate
        ok = np.all(np.isfinite(we), axis=1)
        tt, wt = truth
        inside = (tt >= te[ok][0]) & (tt <= te[ok][-1]) if ok.sum() >= 2 else tt < tt[0]
        if inside.sum() >= 2:
            gap = _interp(tt[inside], te[ok], we[ok]) - wt[inside]
            rms = {j: float(np.sqrt(np.nanmean(gap[:, i] ** 2))) for i, j in enumerate(JOINTS)}
    return {'estimate': estimate, 'truth': truth}, rms


def _segments(run: RunData, t0: float) -> list[dict[str, Any]]:
    diag = run.diagnostics
    if diag is None:
        return []
    stamps = _stamps(diag)
    return [{'start': float(stamps[a] - t0), 'stop': float(stamps[b - 1] - t0),
             'messages': b - a, 'labels': list(names)}
            for a, b, names in diag.segments()]


def _figures(result: AnalysisResult, dist: dict[str, Any] | None, out_dir: Path) -> list[Path]:
    """Joint vs desired, tracking errors, inputs and disturbance estimate, as PNG files."""
    from matplotlib.figure import Figure  # Agg canvas; imported here as it is slow to load

    t, q, q_d, u = result.t, result.q, result.q_d, result.u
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
        paths.append(path)

    for i, joint in enumerate(JOINTS):
        fig = Figure(figsize=(7, 3.2))
        ax = fig.subplots()
        ax.plot(t, q_d[:, i], 'k--', linewidth=1, label=f'{joint}_d')
        ax.plot(t, q[:, i], 'C0', linewidth=1, label=joint)
        ax.set_ylabel(f'{joint} ({UNITS[joint]})')
        ax.legend(loc='best')
        save(fig, f'joint_{joint}.png')

    fig = Figure(figsize=(7, 4.5))
    axes = fig.subplots(2, 1, sharex=True)
    for i, joint in enumerate(JOINTS):
        axes[i].plot(t, q[:, i] - q_d[:, i], 'C3', linewidth=1)
        axes[i].set_ylabel(f'e_{joint} ({UNITS[joint]})')
    save(fig, 'tracking_error.png')

    fig = Figure(figsize=(7, 4.5))
    axes = fig.subplots(2, 1, sharex=True)
    for i, name in enumerate(('u1', 'u2')):
        axes[i].plot(t, u[:, i], 'C2', linewidth=1)
        axes[i].set_ylabel(f'{name} (A)')
    save(fig, 'inputs.png')

    if dist is not None:
        fig = Figure(figsize=(7, 4.5))
        axes = fig.subplots(2, 1, sharex=True)
        units = ('rad/s^2', 'm/s^2')
        for i, joint in enumerate(JOINTS):
            if dist['truth'] is not None:
                tt, w = dist['truth']
                axes[i].plot(tt, w[:, i], 'k', linewidth=1, label=f'w_{joint}')
            if dist['estimate'] is not None:
                te, w_hat = dist['estimate']
                axes[i].plot(te, w_hat[:, i], 'C1--', linewidth=1, label=f'w_hat_{joint}')
            axes[i].set_ylabel(f'w_{joint} ({units[i]})')
            axes[i].legend(loc='best')
        save(fig, 'disturbance.png')
    return paths


def analyze(path: Path | str | Bag, out_dir: Path | str | None = None, *, transient: float = 1.0,
            figures: bool = True, end: float | None = None,
            namespace: str | None = None, animation: bool = False) -> AnalysisResult:
    """
    Analyse one run's bag and write ``metrics.json`` (and PNG figures) into ``out_dir``.

    ``out_dir`` defaults to ``<bag>_analysis`` next to the bag. ``end`` (s after the first
    state) drops later samples, e.g. what a run recorded while it was being stopped. Raises
    BagError. ``namespace`` picks one run of a bag that holds several (loops in namespaces;
    their analyses default to ``<bag>_analysis/<namespace>``). ``animation`` adds ``arm.gif``,
    the arm and its reference over the first seconds (debc_ros.bag.animation).
    """
    run = read_run(path, required=('/joint_states', '/reference'), namespace=namespace)
    ts, q, q_d, u, warnings = _align(run)
    t0 = float(ts[0])
    t = ts - t0
    if end is not None:
        keep = t <= end + 1e-9
        if keep.sum() < 2:
            msg = f'{run.path}: fewer than 2 state samples before t = {end:g} s'
            raise BagError(msg)
        t, ts, q, q_d, u = t[keep], ts[keep], q[keep], q_d[keep], u[keep]
    try:
        metrics = compute_metrics(t, q, q_d, u, transient=transient).as_dict()
    except ValueError as exc:
        msg = f'{run.path}: {exc}'
        raise BagError(msg) from None
    dist, rms = _disturbance(run, t0)
    segments = _segments(run, t0)
    for segment in segments[1:]:
        # The jump in u at a controller switch: the first input of the new law less the last
        # of the old one (A).
        k = int(np.searchsorted(t, segment['start'] - 1e-9))
        if 0 < k < len(u):
            segment['u_jump'] = [float(v) for v in u[k] - u[k - 1]]
    result = AnalysisResult(
        bag=run.path, out_dir=None, closed=run.closed, truncated=run.truncated, t=t, q=q,
        q_d=q_d, u=u, metrics=metrics, disturbance=rms, segments=segments,
        warnings=run.warnings + warnings, namespace=run.namespace)
    target = Path(out_dir) if out_dir is not None else _default_out_dir(run.path)
    if out_dir is None and run.namespace:
        target = target / run.namespace.strip('/').replace('/', '_')
    try:
        target.mkdir(parents=True, exist_ok=True)
        if figures:
            result.figures = _figures(result, dist, target)
        if animation:
            result.figures.append(write_arm_gif(target / 'arm.gif', t, q, q_d))
        payload = {
            'bag': str(run.path),
            'namespace': run.namespace or '/',
            'closed': run.closed,
            'truncated': run.truncated,
            'metrics': metrics,
            'disturbance_rms_error': rms,
            'segments': result.segments,
            'message_counts': {name: info.message_count for name, info in run.topics.items()},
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
                       traces=(r.t, r.q - r.q_d, r.u))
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
