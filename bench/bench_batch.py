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
Batch simulator and sweep speed: run-steps/s per law, a 10,000-run sweep, one worker vs two.

Prints JSON. Baselines measured in the same run: the scalar ``simulate`` (steps/s per law,
disturbed case, 1 kHz, one sample of delay, best of 3) next to ``simulate_batch`` at N = 2000
in this process (one core; run-steps/s over wall and over CPU time, best of 3: on a shared
machine the CPU-time figures are the ones that compare across runs); then the same
10,000-run sweep (4 laws x 2,500 drawn plants x 5 s at 1 kHz) on the embedded LocalCluster with
one worker and with two. Dask's overhead is the share of the sweep's compute wall time the
workers were not running chunks; peak memory adds the client's and every worker's peak RSS.
"""

import json
import os
import sys
import tempfile
import time

from debc_ros.apps.sweep import parse_spec, run_sweep
from debc_ros.core.batch import COEFFICIENTS, simulate_batch
from debc_ros.core.controllers import REGISTRY
from debc_ros.core.simulator import simulate
import numpy as np

LAWS = tuple(REGISTRY)
N = 2000
BATCH_DURATION = 2.0
SCALAR_DURATION = 2.0
SWEEP = {
    'controllers': list(LAWS), 'case': 'disturbed', 'duration': 5.0, 'rate': 1000.0,
    'delay_steps': 1, 'samples': 2500, 'seed': 7,
    'plant': {name: [0.3, 1.2] for name in COEFFICIENTS}, 'disturbance_scale': [0.0, 1.5],
}


def scalar_rates(name: str) -> tuple[float, float]:
    best_wall = best_cpu = 0.0
    for _ in range(3):
        wall, cpu = time.perf_counter(), time.process_time()
        run = simulate(name, 'disturbed', duration=SCALAR_DURATION, rate=1000.0, delay_steps=1)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        best_wall, best_cpu = max(best_wall, (len(run.t) - 1) / wall), \
            max(best_cpu, (len(run.t) - 1) / cpu)
    return best_wall, best_cpu


def batch_rates(name: str, plants: dict) -> dict:
    best_wall = best_cpu = 0.0
    for _ in range(3):
        wall, cpu = time.perf_counter(), time.process_time()
        result = simulate_batch(name, plants, 'disturbed', duration=BATCH_DURATION,
                                rate=1000.0, delay_steps=1)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        steps = float(result.samples.sum())
        best_wall, best_cpu = max(best_wall, steps / wall), max(best_cpu, steps / cpu)
    return {'run_steps_per_s': best_wall, 'run_steps_per_cpu_s': best_cpu,
            'failed_runs': int(result.failed.sum()), 'run_steps': int(steps)}


def sweep_once(workers: int) -> dict:
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        result = run_sweep(parse_spec(SWEEP), out, workers=workers, progress=False)
        wall = time.perf_counter() - start
    t = result.timing
    peak = t['peak_rss_mb']['client'] + sum(t['peak_rss_mb']['workers'])
    return {'workers': workers, 'runs': result.rows, 'wall_s': wall,
            'startup_s': t['startup_s'], 'compute_wall_s': t['compute_wall_s'],
            'task_cpu_s': t['task_cpu_s'], 'run_steps': t['run_steps'],
            'dask_overhead_share': t['overhead_share'], 'peak_rss_mb_total': peak,
            'peak_rss_mb': t['peak_rss_mb']}


def main() -> None:
    rng = np.random.default_rng(1)
    plants = {name: rng.uniform(0.3, 1.2, N) for name in COEFFICIENTS}
    out = {'benchmark': 'batch_and_sweep', 'batch_size': N, 'rate_hz': 1000.0,
           'delay_steps': 1, 'case': 'disturbed', 'cpus': os.cpu_count(),
           'load_average_before': os.getloadavg(), 'controllers': {}}
    for name in LAWS:
        scalar, scalar_cpu = scalar_rates(name)
        batch = batch_rates(name, plants)
        out['controllers'][name] = {
            'scalar_simulate_steps_per_s': scalar, 'scalar_simulate_steps_per_cpu_s': scalar_cpu,
            **batch, 'ratio_to_scalar': batch['run_steps_per_s'] / scalar,
            'ratio_to_scalar_cpu': batch['run_steps_per_cpu_s'] / scalar_cpu}
    one, two = sweep_once(1), sweep_once(2)
    out['sweep'] = {'spec': SWEEP, 'one_worker': one, 'two_workers': two,
                    'speedup_two_over_one': one['compute_wall_s'] / two['compute_wall_s'],
                    'speedup_two_over_one_wall': one['wall_s'] / two['wall_s']}
    out['load_average_after'] = os.getloadavg()
    laws = out['controllers'].values()
    out['goals'] = {
        'batch_3M_run_steps_per_s_per_core': all(c['run_steps_per_s'] >= 3e6 for c in laws),
        'batch_50x_scalar': all(c['ratio_to_scalar'] >= 50.0 for c in laws),
        'sweep_10000_runs_under_12_s': two['wall_s'] < 12.0,
        'two_workers_1.8x_one': out['sweep']['speedup_two_over_one'] >= 1.8,
        'dask_overhead_under_10_percent': two['dask_overhead_share'] < 0.10,
        'peak_memory_under_2_GB': two['peak_rss_mb_total'] < 2048.0,
    }
    json.dump(out, sys.stdout, indent=1)
    sys.stdout.write('\n')


if __name__ == '__main__':
    main()
