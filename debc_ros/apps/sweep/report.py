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

"""What a sweep found: summary.json, report.md with figures, and the replay through the nodes."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

from debc_ros.apps.cli import Progress
from debc_ros.core.batch import COEFFICIENTS, simulate_batch
from debc_ros.core.markdown import table
import numpy as np

from .spec import DRAWN, INTEGER_FIELDS, STEADY_ERRORS, SweepSpec, TABLE_METRICS

__all__ = ['success_mask', 'summarize', 'verify_ros', 'write_report']


def success_mask(spec: SweepSpec, frame) -> np.ndarray:
    """Mark the runs that did not fail and meet every bound of spec.success."""
    ok = np.array(frame['failure'] == '', dtype=bool)
    for name, bound in spec.success.items():
        ok = ok & np.array(frame[name] <= bound, dtype=bool)
    return ok


def _stats(values: np.ndarray) -> dict[str, float | None]:
    values = values[np.isfinite(values)]
    if not len(values):
        return {'median': None, 'p2.5': None, 'p97.5': None}
    lo, med, hi = np.percentile(values, [2.5, 50.0, 97.5])
    return {'median': float(med), 'p2.5': float(lo), 'p97.5': float(hi)}


def summarize(spec: SweepSpec, frame, partial: bool, total: int, timing: dict,
              scheduler: str | None) -> dict:
    ok = success_mask(spec, frame)
    per = {}
    for ctl in spec.controllers:
        rows = (frame['controller'] == ctl.name).to_numpy() & \
               (frame['preset'] == ctl.preset).to_numpy()
        sub = frame[rows]
        alive = (sub['failure'] == '').to_numpy()
        per[f'{ctl.name}[{ctl.preset}]'] = {
            'runs': int(rows.sum()), 'failed': int((~alive).sum()),
            'success_rate': float(ok[rows].mean()) if rows.any() else None,
            'metrics': {m: _stats(sub[m].to_numpy()[alive]) for m in TABLE_METRICS}}
    spec_dict = asdict(spec)
    spec_dict['case'] = spec.case_name if spec.case_name != 'custom' else asdict(spec.case)
    return {'partial': partial, 'rows': int(len(frame)), 'runs_total': total,
            'engine': scheduler or 'embedded LocalCluster', 'timing': timing,
            'varied': list(spec.varied), 'success': dict(spec.success), 'controllers': per,
            'spec': spec_dict}


def _cdf_figure(spec: SweepSpec, frame, labels: list[str], masks: list, output: Path
                ) -> tuple[str, str]:
    """Draw the distribution of the steady RMS error per law."""
    from matplotlib.figure import Figure  # Agg canvas; slow to import, so imported here
    fig = Figure(figsize=(9, 3.6))
    axes = fig.subplots(1, 2)
    for ax, metric, unit in zip(axes, STEADY_ERRORS, ('rad', 'm')):
        for label, rows in zip(labels, masks):
            values = frame[metric].to_numpy()[rows]
            values = np.where(frame['failure'].to_numpy()[rows] == '', values, np.inf)
            if not len(values):
                continue
            finite = np.sort(values[np.isfinite(values)])
            if len(finite):
                ax.step(finite, np.arange(1, len(finite) + 1) / len(values), where='post',
                        label=label)
        ax.set_xscale('log')
        ax.set_xlabel(f'{metric} ({unit})')
        ax.set_ylabel('fraction of runs')
        ax.set_ylim(0.0, 1.02)
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc='best', fontsize='small')
    fig.tight_layout()
    fig.savefig(output / 'cdf_rms_error_steady.png', dpi=110)
    return ('Distribution of the steady RMS tracking error (failed runs never reach the curve: '
            'its end is the share that did not fail)', 'cdf_rms_error_steady.png')


def _success_figure(spec: SweepSpec, frame, labels: list[str], masks: list, ok,
                    output: Path) -> tuple[str, str] | None:
    """Draw the success rate against each drawn setting."""
    from matplotlib.figure import Figure  # Agg canvas; slow to import, so imported here
    varied = list(spec.varied)
    if not varied:
        return None
    fig = Figure(figsize=(3.2 * len(varied), 3.2))
    axes = np.atleast_1d(fig.subplots(1, len(varied)))
    for ax, name in zip(axes, varied):
        values = frame[name].to_numpy(dtype=float)
        draw = spec.draws[name]
        edges = (np.unique(values) if draw.values or name in INTEGER_FIELDS
                 else np.linspace(draw.low, draw.high, 11))
        for label, rows in zip(labels, masks):
            if name in INTEGER_FIELDS or draw.values:
                centers = edges
                rate = [ok[rows & (values == e)].mean() if (rows & (values == e)).any()
                        else np.nan for e in edges]
            else:
                centers = 0.5 * (edges[1:] + edges[:-1])
                bins = np.clip(np.digitize(values, edges) - 1, 0, len(edges) - 2)
                rate = [ok[rows & (bins == b)].mean() if (rows & (bins == b)).any()
                        else np.nan for b in range(len(centers))]
            ax.plot(centers, rate, 'o-', markersize=3, label=label)
        ax.set_xlabel(name)
        ax.set_ylim(-0.02, 1.02)
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel('success rate')
    axes[0].legend(loc='best', fontsize='small')
    fig.tight_layout()
    fig.savefig(output / 'success_rate.png', dpi=110)
    return 'Success rate against each drawn setting (10 bins)', 'success_rate.png'


def _map_figure(spec: SweepSpec, frame, labels: list[str], masks: list, output: Path
                ) -> tuple[str, str] | None:
    """Draw the median steady RMS error over alpha_m x k_m, per law."""
    from matplotlib.figure import Figure  # Agg canvas; slow to import, so imported here
    if not (spec.draws['alpha_m'].varies and spec.draws['k_m'].varies):
        return None
    from matplotlib.colors import LogNorm
    n = len(labels)
    fig = Figure(figsize=(3.1 * n + 1.2, 3.2), layout='constrained')
    axes = np.atleast_1d(fig.subplots(1, n, sharey=True))
    a_edges = np.linspace(spec.draws['alpha_m'].low, spec.draws['alpha_m'].high, 9)
    k_edges = np.linspace(spec.draws['k_m'].low, spec.draws['k_m'].high, 9)
    a = np.clip(np.digitize(frame['alpha_m'].to_numpy(), a_edges) - 1, 0, 7)
    k = np.clip(np.digitize(frame['k_m'].to_numpy(), k_edges) - 1, 0, 7)
    alive = np.array(frame['failure'] == '', dtype=bool)
    error = frame['rms_error_steady_phi'].to_numpy()
    grids = []
    for rows in masks:
        grid = np.full((8, 8), np.nan)
        for i in range(8):
            for j in range(8):
                cell = rows & (a == i) & (k == j) & alive
                if cell.any():
                    grid[j, i] = np.median(error[cell])
        grids.append(grid)
    finite = np.concatenate([g[np.isfinite(g) & (g > 0)] for g in grids] + [np.ones(1)])
    norm = LogNorm(vmin=finite.min(), vmax=max(finite.max(), finite.min() * 10))
    image = None
    for ax, label, grid in zip(axes, labels, grids):
        image = ax.imshow(grid, origin='lower', aspect='auto', norm=norm, cmap='viridis',
                          extent=(a_edges[0], a_edges[-1], k_edges[0], k_edges[-1]))
        ax.set_title(label, fontsize='small')
        ax.set_xlabel('alpha_m (N m/A)')
    axes[0].set_ylabel('k_m (N/A)')
    fig.colorbar(image, ax=list(axes), label='median rms_error_steady_phi (rad)')
    fig.savefig(output / 'map_alpha_m_k_m.png', dpi=110)
    return ('Median steady RMS error of phi over alpha_m x k_m (8 x 8 cells; blank: every run '
            'of the cell failed)', 'map_alpha_m_k_m.png')


def write_report(spec: SweepSpec, frame, summary: dict, output: Path) -> Path:
    """Write report.md and its figures next to results.parquet."""
    labels = [f'{c.name}[{c.preset}]' for c in spec.controllers]
    masks = [((frame['controller'] == c.name) & (frame['preset'] == c.preset)).to_numpy()
             for c in spec.controllers]
    ok = success_mask(spec, frame)

    found = [_cdf_figure(spec, frame, labels, masks, output),
             _success_figure(spec, frame, labels, masks, ok, output),
             _map_figure(spec, frame, labels, masks, output)]
    figures = [f for f in found if f is not None]

    t = summary['timing']
    lines = ['# debc_ros robustness sweep', '']
    if summary['partial']:
        lines += [f'**Partial**: {summary["rows"]} of {summary["runs_total"]} runs finished '
                  'before the sweep was stopped.', '']
    lines += [f'- case: {spec.case_name}; duration {spec.duration:g} s; steady state after '
              f'{spec.transient:g} s; {spec.samples} samples per controller, seed {spec.seed}',
              '- drawn: ' + (', '.join(f'{n} in [{spec.draws[n].low:g}, {spec.draws[n].high:g}]'
                                       for n in spec.varied) or 'nothing'),
              '- fixed: ' + ', '.join(f'{n} = {spec.draws[n].low:g}' for n in DRAWN
                                      if not spec.draws[n].varies),
              '- success: no failure and ' + ' and '.join(f'{k} <= {v:g}'
                                                          for k, v in spec.success.items()),
              f'- engine: {summary["engine"]}, {t["workers"]} workers; {t["wall_s"]:.1f} s '
              f'wall ({t["startup_s"]:.1f} s start-up), {t["run_steps"] / 1e6:.1f} M run-steps',
              '']
    rows = []
    for label, s in summary['controllers'].items():
        cells = []
        for m in TABLE_METRICS:
            st = s['metrics'][m]
            cells.append('-' if st['median'] is None else
                         f'{st["median"]:.4g} [{st["p2.5"]:.4g}, {st["p97.5"]:.4g}]')
        rate = '-' if s['success_rate'] is None else f'{s["success_rate"]:.1%}'
        rows.append([label, s['runs'], s['failed'], rate, *cells])
    lines += table(('controller', 'runs', 'failed', 'success',
                    *(f'{m} median [95 %]' for m in TABLE_METRICS)), rows)
    lines += ['', 'Medians and 2.5-97.5 % intervals over the runs that did not fail. Every row '
              'of results.parquet re-runs with debc_ros.core.simulator.simulate and the '
              "row's settings (docs/sweep.md).", '']
    for caption, name in figures:
        lines += [f'![{caption}]({name})', '']
    verify = summary.get('verify_ros')
    if verify:
        lines += ['## ROS lockstep replay', '', verify['note'], '']
        lines += table(('controller', 'sample', 'ROS vs batch, max relative difference',
                        'status'),
                       ([v['controller'], v['sample'],
                         '-' if v['max_relative_difference'] is None else
                         f'{v["max_relative_difference"]:.2e}', v['status']]
                        for v in verify['points']))
        lines.append('')
    path = output / 'report.md'
    path.write_text('\n'.join(lines))
    return path


def verify_ros(spec: SweepSpec, output: Path, points: int, seed: int | None = None) -> dict:
    """
    Replay random points of the sweep through the ROS nodes in lockstep and compare.

    Lockstep carries one RK4 step per sample and no command delay, so each point is compared
    with the batch run of its plant, disturbance level and rate at delay_steps = 0 and
    substeps = 1 (what the nodes do), computed here; the row's own numbers stay in the table.
    """
    import pandas as pd

    from debc_ros.apps.experiment import Monitor, run_case
    frame = pd.read_parquet(output / 'results.parquet')
    rng = np.random.default_rng([spec.seed if seed is None else seed, 1])
    chosen = rng.choice(len(frame), size=min(points, len(frame)), replace=False)
    results = []
    monitor = Monitor()
    try:
        for n, row_index in enumerate(sorted(chosen)):
            row = frame.iloc[int(row_index)]
            ctl = next(c for c in spec.controllers
                       if c.name == row['controller'] and c.preset == row['preset'])
            point = spec.run(ctl, {**{c: float(row[c]) for c in COEFFICIENTS},
                                   'disturbance_scale': float(row['disturbance_scale']),
                                   'rate': float(row['rate']), 'delay_steps': 0,
                                   'substeps': 1}).replace(mode='lockstep')
            batch = simulate_batch(point)   # its offline twin
            label = f'[{n + 1}/{len(chosen)}] {ctl.name} sample {int(row["sample"])}'
            run = run_case(point, output / 'ros' / f'{ctl.name}_{row["sample"]}', monitor,
                           Progress(), label)
            entry = {'controller': ctl.name, 'preset': ctl.preset,
                     'sample': int(row['sample']), 'row_failure': row['failure'],
                     'batch_failure': batch.failure[0] or '', 'note': run.note}
            if run.metrics is None or batch.failure[0] is not None:
                both = run.metrics is None and batch.failure[0] is not None
                entry.update(max_relative_difference=None,
                             status='both stopped' if both else 'disagree: one run failed')
            else:
                diffs = [abs(run.metrics[m] - batch.metrics[m][0])
                         / max(abs(batch.metrics[m][0]), 1e-12) for m in TABLE_METRICS]
                entry.update(max_relative_difference=float(max(diffs)),
                             ros={m: run.metrics[m] for m in TABLE_METRICS},
                             batch={m: float(batch.metrics[m][0]) for m in TABLE_METRICS},
                             status='agree' if max(diffs) < 1e-6 else 'differ')
            results.append(entry)
    finally:
        monitor.close()
    return {'points': results,
            'note': 'Each point ran as real processes (recorder, trajectory generator, '
                    'controller, plant) in lockstep; the batch side is the same point at '
                    'delay_steps = 0 and substeps = 1, the timing of lockstep. Differences '
                    'are over the steady metrics of the report table.'}
