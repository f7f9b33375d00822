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
What drawing the arm costs the live loop: display_rate 30 Hz (the default) against 0.

The realtime loop of bench_live.py (plant_simulator, trajectory_generator, controller,
recorder at their defaults; a separate watcher counts /joint_states): the recorder subscribes
/controller/markers and /controller/tracking, so at the default the controller builds and sends
both at 30 Hz, as it does for RViz2 or Foxglove. The baseline, alternated with it in the same
run: ``controller display_rate:=0.0``. CPU of every process from /proc, held commands, late
ticks and withheld commands from the bag, steady RMS e_phi against the model. Prints one JSON
object with the ratios display / baseline of the medians.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import statistics
import sys
import sysconfig
import tempfile

from bench_live import one_run
from common import claim_domain

SETUPS = {'display_30_hz': [], 'no_display': ['controller:display_rate:=0.0']}
KEYS = ('held_command_share', 'late_tick_share', 'withheld_command_share', 'rms_ratio')


def summary(runs: list[dict]) -> dict:
    cpu = {name: statistics.median(r['cpu_cores'][name] for r in runs)
           for name in runs[0]['cpu_cores']}
    return {'cpu_cores_median': {k: round(v, 3) for k, v in cpu.items()},
            **{f'{k}_median': statistics.median(r[k] for r in runs) for k in KEYS},
            'watchdog_trips': [r['watchdog_trips'] for r in runs]}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--runs', type=int, default=2, help='runs of each setup, alternated')
    parser.add_argument('--settle', type=float, default=5.0)
    parser.add_argument('--window', type=float, default=15.0)
    args = parser.parse_args(argv)
    scripts = Path(sysconfig.get_path('scripts')).resolve()
    domain, _lock = claim_domain()
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    os.environ.pop('ROS_AUTOMATIC_DISCOVERY_RANGE', None)
    runs: dict[str, list[dict]] = {name: [] for name in SETUPS}
    with tempfile.TemporaryDirectory(prefix='bench_display_') as tmp:
        for k in range(args.runs):
            for name, params in SETUPS.items():
                directory = Path(tmp, f'{name}{k}')
                directory.mkdir()
                options = argparse.Namespace(settle=args.settle, window=args.window,
                                             watcher_delay=0.0, watcher_profile=False,
                                             param=params)
                runs[name].append(one_run(directory, scripts, options))
    result = {name: summary(r) for name, r in runs.items()}
    shown, base = result['display_30_hz'], result['no_display']

    def ratio(a: float, b: float) -> float | None:
        return round(a / b, 3) if b else None

    print(json.dumps({
        'cores': len(os.sched_getaffinity(0)), 'settle_s': args.settle, 'window_s': args.window,
        'runs_per_setup': args.runs, 'setups': result,
        'ratios_display_over_baseline': {
            'controller_cpu': ratio(shown['cpu_cores_median']['controller'],
                                    base['cpu_cores_median']['controller']),
            'total_cpu': ratio(shown['cpu_cores_median']['total'],
                               base['cpu_cores_median']['total']),
            **{k: ratio(shown[f'{k}_median'], base[f'{k}_median']) for k in KEYS}},
        'runs': runs}, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
