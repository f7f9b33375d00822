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
What `experiment` itself costs the loop it runs, measured from outside.

``--runs`` times ``experiment --realtime --duration D`` (debc, disturbed, the paper's model) in a
private domain under LOCALHOST. The experiment process follows the run from an rclpy node of
its own (every ``/joint_states`` message, for plant time): its CPU is sampled from /proc while
its plant process lives. From the bag: held commands and watchdog trips, and the steady RMS
e_phi against the offline simulator's for the same run (the baseline, from the same run's
metrics.json). Prints JSON, with each CPU's steal share over the run.
"""

import argparse
import json
import os
from pathlib import Path
import sys
import tempfile
import time

from common import claim_domain, cpu_seconds, steal_seconds
from debc_ros.nodes.launcher import Process

ROOT = Path(__file__).resolve().parents[1]


def children(pid: int) -> list[int]:
    found = []
    for task in Path(f'/proc/{pid}/task').iterdir():
        try:    # a thread may end meanwhile
            found += [int(c) for c in (task / 'children').read_text().split()]
        except OSError:
            continue
    return found


def plant_pid(pid: int) -> int | None:
    for child in children(pid):
        try:
            if b'debc_ros.nodes.plant_simulator' in Path(f'/proc/{child}/cmdline').read_bytes():
                return child
        except OSError:
            continue
    return None


def one_run(directory: Path, duration: float, controller: str) -> dict:
    out = directory / 'out'
    command = [sys.executable, '-m', 'debc_ros.apps.experiment', '--realtime', '--duration',
               str(duration), '--controller', controller, '--output', str(out)]
    steal0 = steal_seconds()
    experiment = Process(command, directory / 'experiment.log', cwd=ROOT)
    first = last = None
    while experiment.alive():
        try:
            alive = plant_pid(experiment.pid) is not None
            sample = (time.monotonic(), cpu_seconds(experiment.pid))
        except OSError:
            break
        if alive:
            first = first or sample
            last = sample
        time.sleep(0.1)
    code = experiment.wait()
    steal1 = steal_seconds()
    result = {'exit_code': code}
    if first is None or last is None or last[0] <= first[0]:
        return result
    wall = last[0] - first[0]
    result['monitor_cpu_cores'] = round((last[1] - first[1]) / wall, 3)
    result['steal_share'] = {str(c): round((steal1[c] - steal0[c]) / wall, 4) for c in steal0}
    (metrics,) = out.glob('*/metrics.json')
    (run,) = json.loads(metrics.read_text())['runs']
    from debc_ros.bag import read_run
    status = read_run(metrics.parent / run['bag']).status
    final = dict(zip(status.names, status.values[-1]))
    steady = run['metrics']['rms_error_steady_phi']
    offline = run['offline']['rms_error_steady_phi']
    result.update({'steps': int(final['steps']),
                   'held_command_share': round(final['held_commands'] / final['steps'], 5),
                   'watchdog_trips': int(final['watchdog_trips']),
                   'rms_error_steady_phi': steady, 'offline_rms_error_steady_phi': offline,
                   'rms_ratio': round(steady / offline, 3)})
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--runs', type=int, default=3)
    parser.add_argument('--duration', type=float, default=10.0)
    parser.add_argument('--controller', default='debc')
    args = parser.parse_args(argv)
    domain, _lock = claim_domain()
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    runs = []
    with tempfile.TemporaryDirectory(prefix='bench_experiment_') as tmp:
        for k in range(args.runs):
            directory = Path(tmp) / f'run{k}'
            directory.mkdir()
            runs.append(one_run(directory, args.duration, args.controller))
    print(json.dumps({'benchmark': 'experiment', 'domain': domain, 'duration': args.duration,
                      'controller': args.controller, 'runs': runs}, indent=1))
    return 0 if all(r['exit_code'] == 0 for r in runs) else 1


if __name__ == '__main__':
    sys.exit(main())
