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
import json
from pathlib import Path
from typing import Sequence

from debc_ros.apps.cli import fail, interrupted

from .engine import run_chunk, run_sweep, SweepResult
from .report import summarize, verify_ros, write_report
from .spec import ControllerSpec, draw_samples, load_spec, parse_spec, SpecError, SweepSpec

__all__ = ['ControllerSpec', 'draw_samples', 'load_spec', 'main', 'parse_spec', 'run_chunk',
           'run_sweep', 'SpecError', 'summarize', 'SweepResult', 'SweepSpec', 'verify_ros',
           'write_report']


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
        return fail(error)
    try:
        result = run_sweep(spec, args.output, args.scheduler, args.workers,
                           progress=not args.no_progress)
    except (OSError, TimeoutError) as error:
        return fail(error)
    except KeyboardInterrupt:
        return interrupted('interrupted before any run finished; nothing written')
    if result.partial:
        return interrupted(f'interrupted: {result.rows} of {result.total} runs written to '
                           f'{result.output} (marked partial)')
    if args.verify_ros:
        from debc_ros.apps.experiment import ExperimentError
        try:
            verify = verify_ros(spec, args.output, args.verify_ros)
        except (ExperimentError, OSError) as error:
            return fail(f'ROS replay failed: {error}')
        summary_path = args.output / 'summary.json'
        summary = json.loads(summary_path.read_text())
        summary['verify_ros'] = verify
        summary_path.write_text(json.dumps(summary, indent=1) + '\n')
        import pandas as pd
        write_report(spec, pd.read_parquet(args.output / 'results.parquet'), summary, args.output)
        for v in verify['points']:
            diff = v['max_relative_difference']
            print(f'verify-ros: {v["controller"]} sample {v["sample"]}: {v["status"]}'
                  + (f' (max relative difference {diff:.2e})' if diff is not None else ''))
    print(f'report: {args.output / "report.md"}')
    return 0
