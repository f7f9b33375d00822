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
The comparison report: a metrics table, the figures, and section 5's verdicts.

Pure Python (no ROS): it takes the analyses of the runs' bags and writes ``report.md``,
``metrics.json`` and ``summary.csv`` into the experiment directory. The verdicts come from
debc_ros.core.reproduction, so a ROS experiment and the offline reproduction are judged by the
same rules.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
import json
import os
from pathlib import Path
from typing import Any

from debc_ros.core.markdown import table
from debc_ros.core.reproduction import CLAIMS, judge
import numpy as np

__all__ = ['law_of', 'RunSummary', 'overlay_figures', 'Traces', 'windowed_rms', 'write_report']

TABLE_KEYS = ('rms_error_steady_phi', 'rms_error_steady_ell', 'max_error_steady_phi',
              'max_error_steady_ell', 'rms_input_steady_phi', 'rms_input_steady_ell',
              'chattering_steady_phi', 'chattering_steady_ell')
HEADINGS = ('RMS e_phi (rad)', 'RMS e_ell (m)', 'max e_phi (rad)', 'max e_ell (m)',
            'RMS u1 (A)', 'RMS u2 (A)', 'var u1 (A/s)', 'var u2 (A/s)')


@dataclass(frozen=True)
class Traces:
    """A run's series for the overlays: per joint (t (s), values), at display resolution."""

    #: q - q_d (rad, m).
    error: list[tuple[np.ndarray, np.ndarray]]
    #: The RMS of q - q_d over the trailing RMS_WINDOW s.
    error_rms: list[tuple[np.ndarray, np.ndarray]]
    #: u (A).
    inputs: list[tuple[np.ndarray, np.ndarray]]

    @classmethod
    def from_arrays(cls, t: np.ndarray, error: np.ndarray, inputs: np.ndarray) -> Traces:
        """Take every sample: t (N,), error and inputs (N, 2)."""
        rms = windowed_rms(t, error)
        return cls(*([(t, a[:, i]) for i in range(2)] for a in (error, rms, inputs)))


@dataclass
class RunSummary:
    """One run of the experiment, after analysis; ``metrics`` is None if the run failed."""

    controller: str
    case: str
    bag: Path
    metrics: dict[str, float] | None
    figures: list[Path] = field(default_factory=list)
    offline: dict[str, float] | None = None
    note: str = ''
    settings: dict[str, Any] = field(default_factory=dict)
    #: Controller segments of the run (analysis): start (s), labels and the jump in u (A).
    segments: list[dict[str, Any]] = field(default_factory=list)
    #: Why the offline repetition has no metrics (its failure), if it failed.
    offline_note: str = ''
    #: What sets the run apart from the default law on the case (e.g. its current limits);
    #: such runs are listed but not judged against the paper's claims.
    variant: str = ''
    #: Figures of the run's scenario (e.g. time at the current limit, s), by name.
    scenario: dict[str, Any] = field(default_factory=dict)
    #: The recorded run's series for the overlay figures.
    traces: Traces | None = field(default=None, repr=False)

    #: The law's preset if not its default ('').
    preset: str = ''

    @property
    def title(self) -> str:
        marks = ', '.join(filter(None, (f'{self.preset} preset' if self.preset else '',
                                        self.variant)))
        return self.controller + (f' ({marks})' if marks else '')


_SCENARIO = {
    'time_saturated': lambda v: f'time at the current limit: {v[0]:.3f} / {v[1]:.3f} s (u1 / u2)',
    'recovery_time': lambda v: ('tracking never settled inside the steady band' if v is None
                                else f'tracking inside the steady band from t = {v:.3f} s'),
}


OVERLAYS = (('tracking_error', 'tracking error', ('e_phi (rad)', 'e_ell (m)'), 'error'),
            ('tracking_error_rms', 'RMS tracking error over 0.1 s, log scale',
             ('e_phi (rad)', 'e_ell (m)'), 'error_rms'),
            ('input', 'input', ('u1 (A)', 'u2 (A)'), 'inputs'))
# Laws that track within 3e-4 rad and laws off by 0.4 rad share the first overlay; on a log
# scale of their RMS over short windows each can be read.
RMS_WINDOW = 0.1   # s


def windowed_rms(t: np.ndarray, values: np.ndarray, window: float = RMS_WINDOW) -> np.ndarray:
    """
    Return the RMS of each column over the trailing window (s) ending at every sample.

    The first samples, before a whole window has passed, take the RMS of what there is.
    """
    values = np.asarray(values, dtype=float)
    sums = np.concatenate((np.zeros((1, values.shape[1])), np.cumsum(values ** 2, axis=0)))
    end = np.arange(1, len(t) + 1)
    start = np.searchsorted(t, t - window + 1e-12, side='left')
    return np.sqrt(np.maximum(sums[end] - sums[start], 0.0) / (end - start)[:, None])


def overlay_figures(out_dir: Path, runs: list[RunSummary]) -> list[tuple[str, list[str], Path]]:
    """
    Per case, the tracking error and the input of every run on one figure, as in section 5.

    Runs without metrics (failed) or traces are left out; returns (case, omitted titles, path).
    """
    from matplotlib.figure import Figure  # Agg canvas; imported here as it is slow to load
    figures = []
    for case in dict.fromkeys(r.case for r in runs):
        members = [r for r in runs if r.case == case]
        shown = [r for r in members if r.metrics is not None and r.traces is not None]
        omitted = [r.title for r in members if r not in shown]
        if len(shown) < 2:
            continue
        for stem, what, labels, series in OVERLAYS:
            fig = Figure(figsize=(8, 5.5))
            axes = fig.subplots(2, 1, sharex=True)
            for j, r in enumerate(shown):
                style = '--' if r.variant or r.preset else '-'
                for i, (t, values) in enumerate(getattr(r.traces, series)):
                    axes[i].plot(t, values, style, color=f'C{j % 10}', linewidth=0.8,
                                 label=r.title)
            for ax, label in zip(axes, labels):
                ax.set_ylabel(label)
                ax.grid(True, alpha=0.3)
                if stem == 'tracking_error_rms':
                    ax.set_yscale('log')
            axes[0].set_title(f'{what}, {case} case')
            axes[0].legend(loc='upper right', fontsize='small', ncol=2)
            axes[-1].set_xlabel('t (s)')
            fig.tight_layout()
            path = out_dir / f'{stem}_{case}.png'
            fig.savefig(path, dpi=110)
            figures.append((case, omitted, path))
    return figures


def _fmt(key: str, value: float) -> str:
    if key.startswith(('rms_error', 'max_error')):
        # Four decimals hide the errors of a well-tuned law (a few 1e-4): digits from there.
        return f'{value:.4f}' if abs(value) >= 1e-3 or value == 0.0 else f'{value:.2e}'
    if key.startswith('rms_input'):
        return f'{value:.1f}'
    return f'{value:.0f}'


def law_of(labels: list[str]) -> str:
    """Name the registered law whose diagnostics carry these labels."""
    from debc_ros.core.controllers import REGISTRY
    for name, cls in REGISTRY.items():
        if list(cls.diagnostic_labels) == list(labels):
            return name
    return ', '.join(labels)


def _relative(path: Path, base: Path) -> str:
    return Path(os.path.relpath(path, base)).as_posix()


def write_report(out_dir: Path, runs: list[RunSummary], title: str,
                 settings: dict[str, Any]) -> Path:
    """Write report.md, metrics.json and summary.csv; return the report's path."""
    out_dir = Path(out_dir)
    results = {(r.controller, r.case): r.metrics for r in runs
               if not r.variant and not r.preset}
    verdicts = judge(results)
    lines = [f'# {title}', '']
    lines += [f'- {k}: {v}' for k, v in settings.items()]
    lines += ['', 'Steady state after the first second; "var" is the input\'s total variation '
              'per second. "offline" repeats the run in the offline simulator with the same '
              'gains, rate and delay semantics.', '']
    lines += _metrics_table(runs)
    lines += ['', '## Claims of section 5', '']
    lines += table(('claim', 'verdict', 'why'),
                   ([f'({v.claim}) {CLAIMS[v.claim]}', v.text, v.reason] for v in verdicts))
    preset_verdicts = {}
    for preset in dict.fromkeys(r.preset for r in runs if r.preset):
        mixed = {**results, **{(r.controller, r.case): r.metrics for r in runs
                               if r.preset == preset and not r.variant}}
        preset_verdicts[preset] = judge(mixed)
        lines += ['', f'With the {preset} presets (a law without one keeps its default):', '']
        lines += table(('claim', 'verdict', 'why'),
                       ([f'({v.claim})', v.text, v.reason] for v in preset_verdicts[preset]))
    lines += ['', 'docs/reproduction.md repeats these verdicts at lower sample rates with the '
              'offline simulator.', '']
    lines += _overlay_section(out_dir, runs)
    lines += _runs_section(out_dir, runs)
    report = out_dir / 'report.md'
    report.write_text('\n'.join(lines))
    _write_data(out_dir, runs, settings, verdicts, preset_verdicts)
    return report


def _metrics_table(runs: list[RunSummary]) -> list[str]:
    """Tabulate every run's metrics, ROS and offline."""
    rows = []
    for r in runs:
        for source, m in (('ROS', r.metrics), ('offline', r.offline)):
            if source == 'offline' and m is None and not r.offline_note:
                continue
            if m is None:
                why = r.note if source == 'ROS' else r.offline_note
                cells = [f'failed: {why}'] + [''] * (len(HEADINGS) - 1)
            else:
                cells = [_fmt(k, m[k]) for k in TABLE_KEYS]
            rows.append([r.title, r.case, source, *cells])
    return table(('controller', 'case', 'source', *HEADINGS), rows)


def _overlay_section(out_dir: Path, runs: list[RunSummary]) -> list[str]:
    overlays = overlay_figures(out_dir, runs)
    if not overlays:
        return []
    lines = ['## Every controller overlaid', '']
    for case, omitted, path in overlays:
        lines.append(f'![{path.stem}]({_relative(path, out_dir)})')
        if omitted and path.stem == f'{OVERLAYS[0][0]}_{case}':
            lines.append('')
            lines.append(f'Not drawn in the {case} case (the run failed): '
                         + ', '.join(omitted) + '.')
        lines.append('')
    return lines


def _runs_section(out_dir: Path, runs: list[RunSummary]) -> list[str]:
    lines = ['## Runs', '']
    for r in runs:
        lines += [f'### {r.title}, {r.case}', '', f'Bag: `{_relative(r.bag, out_dir)}`'
                  + (f' ({r.note})' if r.note else ''), '']
        lines += [f'- {_SCENARIO[key](value)}' for key, value in r.scenario.items()]
        if r.scenario:
            lines.append('')
        for s in r.segments[1:]:
            jump = s.get('u_jump')
            lines.append(f'- switch at t = {s["start"]:.3f} s to {law_of(s["labels"])}'
                         + (f': jump in u = [{jump[0]:.3g}, {jump[1]:.3g}] A' if jump else ''))
        if len(r.segments) > 1:
            lines.append('')
        for fig in r.figures:
            lines.append(f'![{r.controller} {r.case} {fig.stem}]({_relative(fig, out_dir)})')
        lines.append('')
    return lines


def _write_data(out_dir: Path, runs: list[RunSummary], settings: dict[str, Any], verdicts,
                preset_verdicts: dict) -> None:
    """Write metrics.json and summary.csv beside the report."""
    payload = {'settings': settings,
               'runs': [{'controller': r.controller, 'case': r.case,
                         'bag': _relative(r.bag, out_dir), 'metrics': r.metrics,
                         'offline': r.offline, 'offline_note': r.offline_note,
                         'note': r.note, 'settings': r.settings,
                         'segments': r.segments, 'preset': r.preset,
                         'variant': r.variant,
                         'scenario': r.scenario}
                        for r in runs],
               'verdicts': [v.__dict__ for v in verdicts],
               'preset_verdicts': {k: [v.__dict__ for v in vs]
                                   for k, vs in preset_verdicts.items()}}
    (out_dir / 'metrics.json').write_text(json.dumps(payload, indent=1))
    with open(out_dir / 'summary.csv', 'w', newline='') as f:
        writer = csv.writer(f)
        writer.writerow(['controller', 'case', 'source', *TABLE_KEYS, 'preset', 'variant'])
        for r in runs:
            for source, m in (('ros', r.metrics), ('offline', r.offline)):
                if m is not None:
                    writer.writerow([r.controller, r.case, source,
                                     *(m[k] for k in TABLE_KEYS), r.preset, r.variant])
