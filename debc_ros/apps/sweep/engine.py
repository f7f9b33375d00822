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

"""Running a sweep: chunks of one controller's samples as Dask tasks, their rows gathered."""

from __future__ import annotations

from dataclasses import dataclass
import json
import os
from pathlib import Path
import time
from typing import Any, Callable

from debc_ros.apps.cli import dask_client, hold_sigint, Progress, shut_down
from debc_ros.core.batch import METRIC_NAMES, simulate_batch
import numpy as np

from .report import summarize, write_report
from .spec import draw_samples, INTEGER_FIELDS, SETTING_COLUMNS, SweepSpec

__all__ = ['run_chunk', 'run_sweep', 'SweepResult']


def run_chunk(spec: SweepSpec, controller: int, start: int, stop: int) -> dict[str, Any]:
    """Run samples start..stop-1 of one controller: the columns of their rows and timings."""
    wall, cpu = time.perf_counter(), time.process_time()
    ctl = spec.controllers[controller]
    values = draw_samples(spec, start, stop)
    result = simulate_batch(spec.run(ctl, values))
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


def run_sweep(spec: SweepSpec, output: Path | str, scheduler: str | None = None,
              workers: int | None = None, progress: bool = True,
              on_result: Callable[[int, int], None] | None = None) -> SweepResult:
    """Run every chunk on the engine, then write results.parquet, summary.json, report.md."""
    from distributed import as_completed
    output = Path(output)
    chunks = spec.chunks()
    total = spec.samples * len(spec.controllers)
    wall0 = time.perf_counter()
    client, cluster = dask_client(scheduler, workers)
    startup = time.perf_counter() - wall0
    try:
        output.mkdir(parents=True, exist_ok=True)
    except OSError:
        shut_down(client, cluster, [])
        raise
    bar = Progress(total, label='sweep') if progress else None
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
        shut_down(client, cluster, futures)
        raise
    # A second Ctrl-C must not lose what finished: shut down and write with SIGINT ignored.
    restore = hold_sigint()
    try:
        if bar:
            bar.close()
        shut_down(client, cluster, futures if interrupted else [])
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
        summary = summarize(spec, frame, partial, total, timing, scheduler)
        (output / 'summary.json').write_text(json.dumps(summary, indent=1) + '\n')
        write_report(spec, frame, summary, output)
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
