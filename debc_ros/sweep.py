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
``sweep SPEC.yaml --output DIR``: Monte Carlo robustness of the laws, on a Dask cluster.

The spec (docs/sweep.md) draws plants, disturbance levels, rates and delays; every controller
runs on the same drawn points. A task is a chunk of consecutive samples of one controller, run
by debc_ros.core.batch on a worker. Draws depend on the seed, the sample index and the field
only (numpy's generator seeded with [seed, sample]), never on chunks, workers or the engine, so a
sweep gives the same rows on an embedded LocalCluster, on any cluster given by address, and with
any number of workers. Output: results.parquet (one row per run), summary.json and report.md
with figures. Ctrl-C keeps the finished chunks and marks the output partial.
"""

from __future__ import annotations

import argparse
from dataclasses import asdict, dataclass, field
import json
import math
import os
from pathlib import Path
import signal
import sys
import threading
import time
from typing import Any, Callable, Mapping, Sequence

from debc_ros.core.batch import COEFFICIENTS, METRIC_NAMES, simulate_batch
from debc_ros.core.controllers import REGISTRY
from debc_ros.core.disturbance import CASES, Disturbance, disturbance_from_lists
from debc_ros.core.model import TRUE_PARAMETERS
from debc_ros.core.reproduction import TRACKS_WELL
import numpy as np

__all__ = ['ControllerSpec', 'main', 'run_chunk', 'run_sweep', 'SpecError', 'SweepSpec',
           'SweepResult', 'load_spec', 'parse_spec', 'verify_ros']

#: Every field a sample may draw, in the order of its uniform numbers: adding or fixing a field
#: never changes the values drawn for the others.
DRAWN = COEFFICIENTS + ('disturbance_scale', 'rate', 'delay_steps', 'substeps')
INTEGER_FIELDS = ('delay_steps', 'substeps')
SETTING_COLUMNS = DRAWN
STEADY_ERRORS = ('rms_error_steady_phi', 'rms_error_steady_ell')
TABLE_METRICS = ('rms_error_steady_phi', 'rms_error_steady_ell', 'rms_input_steady_phi',
                 'rms_input_steady_ell', 'chattering_steady_phi', 'chattering_steady_ell')
KNOWN_FIELDS = ('controllers', 'case', 'duration', 'rate', 'delay_steps', 'substeps', 'samples',
                'seed', 'plant', 'disturbance_scale', 'transient', 'chunk_size', 'success')


class SpecError(ValueError):
    """The spec is refused; the message names the field and says why."""


@dataclass(frozen=True)
class ControllerSpec:
    """One law of the sweep: registered name, preset and gain overrides."""

    name: str
    preset: str
    gains: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Draw:
    """A field's values: fixed (low == high, no values), uniform in [low, high], or a choice."""

    low: float
    high: float
    values: tuple = ()

    @property
    def varies(self) -> bool:
        return bool(self.values) or self.low != self.high

    def value(self, u: np.ndarray, integer: bool) -> np.ndarray:
        """Map uniform numbers in [0, 1) to this field's values."""
        if self.values:
            index = np.minimum((u * len(self.values)).astype(int), len(self.values) - 1)
            return np.asarray(self.values)[index]
        if integer:
            span = int(self.high) - int(self.low) + 1
            return int(self.low) + np.minimum((u * span).astype(int), span - 1)
        return self.low + (self.high - self.low) * u


@dataclass(frozen=True)
class SweepSpec:
    """A validated spec; see docs/sweep.md for the fields and their defaults."""

    controllers: tuple[ControllerSpec, ...]
    case: Any
    case_name: str
    duration: float
    samples: int
    seed: int
    draws: Mapping[str, Draw]
    transient: float = 1.0
    chunk_size: int = 2500
    success: Mapping[str, float] = field(default_factory=dict)

    @property
    def varied(self) -> tuple[str, ...]:
        return tuple(name for name in DRAWN if self.draws[name].varies)

    def chunks(self) -> list[tuple[int, int, int]]:
        """Return (controller index, first sample, end sample) of every task, in row order."""
        return [(c, start, min(start + self.chunk_size, self.samples))
                for c in range(len(self.controllers))
                for start in range(0, self.samples, self.chunk_size)]


def _fail(field_name: str, why: str) -> SpecError:
    return SpecError(f'spec field {field_name}: {why}')


def _number(name: str, value: Any, minimum: float | None = None, integer: bool = False,
            strict: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(name, f'must be a number, got {value!r}')
    if integer and not float(value).is_integer():
        raise _fail(name, f'must be an integer, got {value!r}')
    if not math.isfinite(value):
        raise _fail(name, f'must be finite, got {value!r}')
    if minimum is not None and (value <= minimum if strict else value < minimum):
        raise _fail(name, f'must be {">" if strict else ">="} {minimum:g}, got {value!r}')
    return int(value) if integer else float(value)


def _draw(name: str, value: Any, minimum: float | None, integer: bool = False,
          strict: bool = False) -> Draw:
    """Parse a number, [low, high] (uniform; integers inclusive) or {values: [a, ...]}."""
    if isinstance(value, Mapping):
        if set(value) != {'values'} or not isinstance(value['values'], list) \
                or not value['values']:
            raise _fail(name, 'a choice is written {values: [a, b, ...]}')
        values = tuple(_number(f'{name}.values', v, minimum, integer, strict)
                       for v in value['values'])
        return Draw(min(values), max(values), values)
    if isinstance(value, (list, tuple)):
        if len(value) != 2:
            raise _fail(name, f'a range is [low, high], got {value!r}')
        low, high = (_number(name, v, minimum, integer, strict) for v in value)
        if high < low:
            raise _fail(name, f'range [{low:g}, {high:g}] has high < low')
        return Draw(low, high)
    v = _number(name, value, minimum, integer, strict)
    return Draw(v, v)


def _controllers(value: Any) -> tuple[ControllerSpec, ...]:
    if not isinstance(value, list) or not value:
        raise _fail('controllers', f'must be a non-empty list of names, got {value!r}')
    out = []
    for i, entry in enumerate(value):
        where = f'controllers[{i}]'
        if isinstance(entry, str):
            entry = {'name': entry}
        if not isinstance(entry, Mapping) or 'name' not in entry:
            raise _fail(where, 'must be a name or {name: ..., preset: ..., gains: {...}}')
        unknown = sorted(set(entry) - {'name', 'preset', 'gains'})
        if unknown:
            raise _fail(where, f'unknown key(s) {", ".join(unknown)}')
        name = entry['name']
        if name not in REGISTRY:
            raise _fail(where, f'unknown controller {name!r}; known: '
                               f'{", ".join(sorted(REGISTRY))}')
        preset = entry.get('preset') or REGISTRY[name].default_preset
        if preset not in REGISTRY[name].PRESETS:
            raise _fail(where, f'{name} has no preset {preset!r}; known: '
                               f'{", ".join(REGISTRY[name].PRESETS)}')
        gains = entry.get('gains') or {}
        if not isinstance(gains, Mapping):
            raise _fail(where, 'gains must be a mapping name: value')
        try:
            REGISTRY[name].from_preset(preset, 1e-3, **gains)
        except ValueError as error:
            raise _fail(where, str(error)) from None
        out.append(ControllerSpec(name, preset, dict(gains)))
    return tuple(out)


def _case(value: Any) -> tuple[Any, str]:
    if isinstance(value, str):
        if value not in CASES:
            raise _fail('case', f'unknown case {value!r}; known: {", ".join(sorted(CASES))} '
                                'or a custom disturbance {phi: {...}, ell: {...}}')
        return value, value
    if not isinstance(value, Mapping) or not set(value) <= {'phi', 'ell'}:
        raise _fail('case', 'must be nominal, disturbed, or {phi: {...}, ell: {...}}')
    axes = {}
    keys = {'amplitudes', 'frequencies', 'phases', 'constant', 'step', 'step_time'}
    for axis in ('phi', 'ell'):
        spec = value.get(axis) or {}
        unknown = sorted(set(spec) - keys)
        if unknown:
            raise _fail(f'case.{axis}', f'unknown key(s) {", ".join(unknown)}; known: '
                                        f'{", ".join(sorted(keys))}')
        try:
            axes[axis] = disturbance_from_lists(
                [float(v) for v in spec.get('amplitudes', [])],
                [float(v) for v in spec.get('frequencies', [])],
                [float(v) for v in spec.get('phases', [])],
                float(spec.get('constant', 0.0)), float(spec.get('step', 0.0)),
                float(spec.get('step_time', 0.0)))
        except (TypeError, ValueError) as error:
            raise _fail(f'case.{axis}', str(error)) from None
    return Disturbance(axes['phi'], axes['ell']), 'custom'


def parse_spec(data: Any) -> SweepSpec:
    """Validate a spec as loaded from YAML; raise SpecError naming the first bad field."""
    if not isinstance(data, Mapping):
        raise SpecError('spec: must be a mapping of fields (see docs/sweep.md)')
    unknown = sorted(set(data) - set(KNOWN_FIELDS))
    if unknown:
        raise _fail(unknown[0], f'unknown field; known: {", ".join(KNOWN_FIELDS)}')
    if 'controllers' not in data:
        raise _fail('controllers', 'is required')
    controllers = _controllers(data['controllers'])
    case, case_name = _case(data.get('case', 'disturbed'))
    plant = data.get('plant', {}) or {}
    if not isinstance(plant, Mapping):
        raise _fail('plant', 'must map coefficients to a number or [low, high]')
    for name in plant:
        if name not in COEFFICIENTS:
            raise _fail(f'plant.{name}', f'unknown coefficient; known: {", ".join(COEFFICIENTS)}'
                                         ' (mass and gravity are fixed)')
    draws = {}
    for name in COEFFICIENTS:
        positive = name in ('alpha_m', 'k_m')
        draws[name] = _draw(f'plant.{name}', plant.get(name, getattr(TRUE_PARAMETERS, name)),
                            0.0, strict=positive)
    draws['disturbance_scale'] = _draw('disturbance_scale', data.get('disturbance_scale', 1.0),
                                       None)
    draws['rate'] = _draw('rate', data.get('rate', 1000.0), 0.0, strict=True)
    draws['delay_steps'] = _draw('delay_steps', data.get('delay_steps', 0), 0, integer=True)
    draws['substeps'] = _draw('substeps', data.get('substeps', 1), 1, integer=True)
    duration = _number('duration', data.get('duration', 5.0), 0.0, strict=True)
    if 'samples' not in data:
        raise _fail('samples', 'is required (plants drawn per controller)')
    samples = _number('samples', data['samples'], 1, integer=True)
    seed = _number('seed', data.get('seed', 0), 0, integer=True)
    transient = _number('transient', data.get('transient', 1.0), 0.0)
    chunk_size = _number('chunk_size', data.get('chunk_size', 2500), 1, integer=True)
    success = data.get('success', {'rms_error_steady_phi': TRACKS_WELL[0],
                                   'rms_error_steady_ell': TRACKS_WELL[1]})
    if not isinstance(success, Mapping):
        raise _fail('success', 'must map metric names to upper bounds')
    for name, bound in success.items():
        if name not in METRIC_NAMES:
            raise _fail(f'success.{name}', 'unknown metric; see TrackingMetrics')
        _number(f'success.{name}', bound, 0.0)
    return SweepSpec(controllers, case, case_name, duration, samples, seed, draws, transient,
                     chunk_size, {k: float(v) for k, v in success.items()})


def load_spec(path: Path | str) -> SweepSpec:
    """Read and validate a YAML spec file."""
    import yaml
    try:
        text = Path(path).read_text()
    except OSError as error:
        raise SpecError(f'spec: cannot read {path}: {error.strerror}') from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        mark = getattr(error, 'problem_mark', None)
        where = f' (line {mark.line + 1})' if mark is not None else ''
        raise SpecError(f'spec: not valid YAML{where}: {getattr(error, "problem", error)}') \
            from None
    return parse_spec(data)


def draw_samples(spec: SweepSpec, start: int, stop: int) -> dict[str, np.ndarray]:
    """Values of every DRAWN field for samples start..stop-1: per sample, not per chunk."""
    u = np.array([np.random.default_rng([spec.seed, s]).random(len(DRAWN))
                  for s in range(start, stop)]).reshape(stop - start, len(DRAWN))
    return {name: spec.draws[name].value(u[:, i], name in INTEGER_FIELDS)
            for i, name in enumerate(DRAWN)}


def run_chunk(spec: SweepSpec, controller: int, start: int, stop: int) -> dict[str, Any]:
    """Run samples start..stop-1 of one controller: the columns of their rows and timings."""
    wall, cpu = time.perf_counter(), time.process_time()
    ctl = spec.controllers[controller]
    values = draw_samples(spec, start, stop)
    result = simulate_batch(ctl.name, {c: values[c] for c in COEFFICIENTS}, spec.case,
                            disturbance_scale=values['disturbance_scale'],
                            duration=spec.duration, rate=values['rate'],
                            delay_steps=values['delay_steps'], substeps=values['substeps'],
                            preset=ctl.preset, gains=dict(ctl.gains), transient=spec.transient)
    columns: dict[str, Any] = {
        'controller': [ctl.name] * (stop - start), 'preset': [ctl.preset] * (stop - start),
        'sample': np.arange(start, stop)}
    columns.update({name: values[name] for name in SETTING_COLUMNS})
    columns['failure'] = [f or '' for f in result.failure]
    columns['failure_time'] = result.failure_time
    columns.update({name: result.metrics[name] for name in METRIC_NAMES})
    return {'columns': columns, 'controller': controller, 'start': start,
            'wall_s': time.perf_counter() - wall, 'cpu_s': time.process_time() - cpu,
            'run_steps': int(result.samples.sum()), 'pid': os.getpid()}


@dataclass
class SweepResult:
    """Where a sweep wrote its output, how far it got, and what it cost."""

    output: Path
    rows: int
    total: int
    partial: bool
    timing: dict[str, float]


class Progress:
    """A bar rewritten in place on a terminal; a line per tenth otherwise."""

    def __init__(self, total: int, stream=sys.stderr, label: str = 'sweep',
                 unit: str = 'runs') -> None:
        self.total, self.stream, self.start = total, stream, time.monotonic()
        self.label, self.unit = label, unit
        self.tty = stream.isatty()
        self._tenth = -1
        self._width = 0

    def update(self, done: int, note: str = '') -> None:
        elapsed = time.monotonic() - self.start
        fraction = done / self.total if self.total else 1.0
        bar = '#' * int(30 * fraction)
        text = (f'{self.label} [{bar:<30}] {done}/{self.total} {self.unit}, {elapsed:.1f} s'
                + (f' {note}' if note else ''))
        if self.tty:
            self.stream.write('\r' + text.ljust(self._width))
            self._width = max(self._width, len(text))
        elif int(10 * fraction) != self._tenth:
            self._tenth = int(10 * fraction)
            self.stream.write(text + '\n')
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write('\n')
            self.stream.flush()


def _ignore_sigint_in_children(start: Callable[[], Any]) -> Any:
    """Start processes with SIGINT ignored, so Ctrl-C on the terminal stops only this one."""
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        return start()
    finally:
        signal.signal(signal.SIGINT, previous)


def _shut_down(client, cluster, cancel: list) -> None:
    try:
        if cancel:
            client.cancel(cancel)
        client.close()
        if cluster is not None:
            cluster.close()
    except Exception:  # noqa: B902 - a failing shutdown must not hide the results
        pass


def _hold_sigint() -> Callable[[], None]:
    """Ignore SIGINT until the returned function is called (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    return lambda: signal.signal(signal.SIGINT, previous)


def _client(scheduler: str | None, workers: int | None):
    import logging

    from distributed import Client, LocalCluster
    if scheduler:
        return Client(scheduler, timeout=30), None
    n = workers or os.cpu_count() or 1
    # Workers log errors of shutdown races (a heartbeat to a closed scheduler); a task's own
    # error comes back through its future.
    cluster = _ignore_sigint_in_children(lambda: LocalCluster(
        n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
        silence_logs=logging.CRITICAL))
    return Client(cluster), cluster


def run_sweep(spec: SweepSpec, output: Path | str, scheduler: str | None = None,
              workers: int | None = None, progress: bool = True,
              on_result: Callable[[int, int], None] | None = None) -> SweepResult:
    """Run every chunk on the engine, then write results.parquet, summary.json, report.md."""
    from distributed import as_completed
    output = Path(output)
    chunks = spec.chunks()
    total = spec.samples * len(spec.controllers)
    wall0 = time.perf_counter()
    client, cluster = _client(scheduler, workers)
    startup = time.perf_counter() - wall0
    try:
        output.mkdir(parents=True, exist_ok=True)
    except OSError:
        _shut_down(client, cluster, [])
        raise
    bar = Progress(total) if progress else None
    parts: list[dict] = []
    interrupted = False
    peaks: dict = {}
    futures: list = []
    n_workers = 0
    compute0 = time.perf_counter()
    try:
        n_workers = len(client.scheduler_info(n_workers=-1)['workers'])
        compute0 = time.perf_counter()
        futures = [client.submit(run_chunk, spec, c, a, b, pure=False) for c, a, b in chunks]
        done = 0
        try:
            # with_results: the results come through as_completed's own thread, so Ctrl-C
            # interrupts a plain wait here, never one of distributed's client round trips
            # (one cut short there logs a NameError traceback from distributed.utils.sync).
            for _, part in as_completed(futures, with_results=True):
                parts.append(part)
                done += len(part['columns']['sample'])
                if bar:
                    bar.update(done)
                if on_result:
                    on_result(done, total)
        except KeyboardInterrupt:
            interrupted = True
        compute_wall = time.perf_counter() - compute0
        if not interrupted:
            peaks = client.run(_peak_rss_mb)
    except KeyboardInterrupt:
        interrupted = True
        compute_wall = time.perf_counter() - compute0
    except BaseException:
        _shut_down(client, cluster, futures)
        raise
    # A second Ctrl-C must not lose what finished: shut down and write with SIGINT ignored.
    restore = _hold_sigint()
    try:
        if bar:
            bar.close()
        _shut_down(client, cluster, futures if interrupted else [])
        timing = {'wall_s': time.perf_counter() - wall0, 'startup_s': startup,
                  'compute_wall_s': compute_wall, 'workers': n_workers,
                  'task_wall_s': sum(p['wall_s'] for p in parts),
                  'task_cpu_s': sum(p['cpu_s'] for p in parts),
                  'run_steps': sum(p['run_steps'] for p in parts), 'tasks': len(parts),
                  'tasks_total': len(chunks),
                  'peak_rss_mb': {'client': _peak_rss_mb(), 'workers': sorted(peaks.values())}}
        busy = timing['task_wall_s'] / (n_workers * compute_wall) if compute_wall > 0 else 0.0
        timing['overhead_share'] = max(0.0, 1.0 - busy)
        frame = _frame(parts)
        rows = len(frame)
        frame.to_parquet(output / 'results.parquet', index=False)
        partial = interrupted or rows < total
        summary = _summary(spec, frame, partial, total, timing, scheduler)
        (output / 'summary.json').write_text(json.dumps(summary, indent=1) + '\n')
        _report(spec, frame, summary, output)
    finally:
        restore()
    return SweepResult(output, rows, total, partial, timing)


def _peak_rss_mb() -> float:
    """Peak resident memory (MiB) of this process, for the sweep's cost."""
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _frame(parts: list[dict]):
    import pandas as pd
    columns = ['controller', 'preset', 'sample', *SETTING_COLUMNS, 'failure', 'failure_time',
               *METRIC_NAMES]
    if not parts:
        return pd.DataFrame({c: [] for c in columns})
    parts = sorted(parts, key=lambda p: (p['controller'], p['start']))
    frame = pd.concat([pd.DataFrame(p['columns']) for p in parts], ignore_index=True)
    frame['sample'] = frame['sample'].astype('int64')
    for name in INTEGER_FIELDS:
        frame[name] = frame[name].astype('int64')
    frame['samples'] = frame['samples'].astype('float64')
    return frame[columns]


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


def _summary(spec: SweepSpec, frame, partial: bool, total: int, timing: dict,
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


def _report(spec: SweepSpec, frame, summary: dict, output: Path) -> Path:
    """Write report.md and its figures next to results.parquet."""
    from matplotlib.figure import Figure  # Agg canvas; slow to import, so imported here
    figures = []
    labels = [f'{c.name}[{c.preset}]' for c in spec.controllers]
    masks = [((frame['controller'] == c.name) & (frame['preset'] == c.preset)).to_numpy()
             for c in spec.controllers]
    ok = success_mask(spec, frame)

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
    figures.append(('Distribution of the steady RMS tracking error (failed runs never reach '
                    'the curve: its end is the share that did not fail)',
                    'cdf_rms_error_steady.png'))

    varied = list(spec.varied)
    if varied:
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
        figures.append(('Success rate against each drawn setting (10 bins)',
                        'success_rate.png'))

    if spec.draws['alpha_m'].varies and spec.draws['k_m'].varies:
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
        figures.append(('Median steady RMS error of phi over alpha_m x k_m (8 x 8 cells; '
                        'blank: every run of the cell failed)', 'map_alpha_m_k_m.png'))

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
              '', '| controller | runs | failed | success | '
              + ' | '.join(f'{m} median [95 %]' for m in TABLE_METRICS) + ' |',
              '|---|---|---|---|' + '---|' * len(TABLE_METRICS)]
    for label, s in summary['controllers'].items():
        cells = []
        for m in TABLE_METRICS:
            st = s['metrics'][m]
            cells.append('-' if st['median'] is None else
                         f'{st["median"]:.4g} [{st["p2.5"]:.4g}, {st["p97.5"]:.4g}]')
        rate = '-' if s['success_rate'] is None else f'{s["success_rate"]:.1%}'
        lines.append(f'| {label} | {s["runs"]} | {s["failed"]} | {rate} | '
                     + ' | '.join(cells) + ' |')
    lines += ['', 'Medians and 2.5-97.5 % intervals over the runs that did not fail. Every row '
              'of results.parquet re-runs with debc_ros.core.simulator.simulate and the '
              "row's settings (docs/sweep.md).", '']
    for caption, name in figures:
        lines += [f'![{caption}]({name})', '']
    verify = summary.get('verify_ros')
    if verify:
        lines += ['## ROS lockstep replay', '', verify['note'], '',
                  '| controller | sample | ROS vs batch, max relative difference | status |',
                  '|---|---|---|---|']
        for v in verify['points']:
            diff = '-' if v['max_relative_difference'] is None else \
                f'{v["max_relative_difference"]:.2e}'
            lines.append(f'| {v["controller"]} | {v["sample"]} | {diff} | {v["status"]} |')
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

    from debc_ros.experiment import Monitor, Progress as RunProgress, run_case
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
            batch = simulate_batch(ctl.name, {c: [row[c]] for c in COEFFICIENTS}, spec.case,
                                   disturbance_scale=[row['disturbance_scale']],
                                   duration=spec.duration, rate=float(row['rate']),
                                   preset=ctl.preset, gains=dict(ctl.gains),
                                   transient=spec.transient)
            plant = {f'arm.{c}': float(row[c]) for c in COEFFICIENTS}
            plant.update(_custom_disturbance(spec, float(row['disturbance_scale'])))
            controller = {f'{ctl.name}.preset': ctl.preset,
                          **{f'{ctl.name}.{k}': v for k, v in ctl.gains.items()}}
            label = f'[{n + 1}/{len(chosen)}] {ctl.name} sample {int(row["sample"])}'
            run = run_case(ctl.name, 'custom', output / 'ros' / f'{ctl.name}_{row["sample"]}',
                           monitor, RunProgress(), 'lockstep', spec.duration,
                           float(row['rate']), label, plant_params=plant,
                           controller_params=controller)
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


def _custom_disturbance(spec: SweepSpec, scale: float) -> dict[str, Any]:
    """plant_simulator parameters for scale times the sweep's disturbance shape."""
    shape = CASES[spec.case] if isinstance(spec.case, str) else spec.case
    params: dict[str, Any] = {}
    for axis_name in ('phi', 'ell'):
        axis = getattr(shape, axis_name)
        prefix = f'disturbance.{axis_name}.'
        params[prefix + 'amplitudes'] = [scale * s.amplitude for s in axis.sinusoids]
        params[prefix + 'frequencies'] = [s.frequency for s in axis.sinusoids]
        params[prefix + 'phases'] = [s.phase for s in axis.sinusoids]
        params[prefix + 'constant'] = scale * axis.constant
        params[prefix + 'step'] = scale * axis.step
        params[prefix + 'step_time'] = axis.step_time
    return params


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='sweep', description='Monte Carlo robustness sweep of the laws on a Dask cluster '
                                  '(spec fields: docs/sweep.md).')
    parser.add_argument('spec', type=Path, help='YAML spec file')
    parser.add_argument('--output', type=Path, required=True, help='output directory')
    parser.add_argument('--scheduler', help='address of a running Dask scheduler '
                                            '(tcp://host:8786); default: an embedded cluster')
    parser.add_argument('--workers', type=int, help='workers of the embedded cluster '
                                                    '(default: one per core)')
    parser.add_argument('--verify-ros', type=int, default=0, metavar='K',
                        help='replay K random points through the ROS nodes in lockstep')
    parser.add_argument('--no-progress', action='store_true', help='no progress bar')
    args = parser.parse_args(argv)
    if args.workers is not None and args.workers < 1:
        parser.error('--workers must be >= 1')
    if args.verify_ros < 0:
        parser.error('--verify-ros must be >= 0')
    try:
        spec = load_spec(args.spec)
    except SpecError as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    try:
        result = run_sweep(spec, args.output, args.scheduler, args.workers,
                           progress=not args.no_progress)
    except (OSError, TimeoutError) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print('interrupted before any run finished; nothing written', file=sys.stderr)
        return 130
    if result.partial:
        print(f'interrupted: {result.rows} of {result.total} runs written to '
              f'{result.output} (marked partial)', file=sys.stderr)
        return 130
    if args.verify_ros:
        from debc_ros.experiment import ExperimentError
        try:
            verify = verify_ros(spec, args.output, args.verify_ros)
        except (ExperimentError, OSError) as error:
            print(f'error: ROS replay failed: {error}', file=sys.stderr)
            return 2
        summary_path = args.output / 'summary.json'
        summary = json.loads(summary_path.read_text())
        summary['verify_ros'] = verify
        summary_path.write_text(json.dumps(summary, indent=1) + '\n')
        import pandas as pd
        _report(spec, pd.read_parquet(args.output / 'results.parquet'), summary, args.output)
        for v in verify['points']:
            diff = v['max_relative_difference']
            print(f'verify-ros: {v["controller"]} sample {v["sample"]}: {v["status"]}'
                  + (f' (max relative difference {diff:.2e})' if diff is not None else ''))
    print(f'report: {args.output / "report.md"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
