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
A soak run: the realtime loop for --duration s with ROS tools joining and the law switched.

The four executables at their defaults (plant_simulator, trajectory_generator, controller,
recorder splitting its bag at --max-bag-size bytes); every --join-every s a ROS tool joins the
graph from its own process (tools/ros_tool.py, at Fast DDS's defaults, in turn: a
subscriber, ``param get``, ``node list``, a service call), and every --switch-every s
``param set /controller controller_type`` switches between debc and smc. Per minute: the
plant's held commands, late ticks, missed steps and watchdog trips (its status, read back
from the bag chunk by chunk), the CPU (cores) and RSS (MB) of every process from /proc. At the
end: the bag's files and size, and ``analyze`` of the whole bag (wall time and peak RSS of
its process) against ``analyze`` of the bag's first file alone, the baseline of this run.
Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import resource
import subprocess
import sys
import sysconfig
import tempfile
import time

from bench_nodes import command, ROOT
from common import claim_domain, cpu_seconds, peak_rss_run
import numpy as np

EXECUTABLES = ('plant_simulator', 'trajectory_generator', 'controller', 'recorder')
ROS_TOOL = str(ROOT / 'tools' / 'ros_tool.py')
JOINERS = (['topic', 'echo', '/joint_states', '1.0'],
           ['param', 'get', '/controller', 'controller_type'],
           ['node', 'list', '--wait-for', '4'],
           ['service', 'call', '/plant_simulator/list_parameters',
            'rcl_interfaces/srv/ListParameters'])
COUNTERS = ('steps', 'held_commands', 'late_ticks', 'missed_steps', 'watchdog_trips')
PAGE = os.sysconf('SC_PAGE_SIZE')


def rss_mb(pid: int) -> float:
    """Return the resident memory of a process (MB), from /proc."""
    pages = int(Path(f'/proc/{pid}/statm').read_text().split()[1])
    return round(pages * PAGE / 1e6, 1)


def tool(args: list[str]) -> dict:
    """Run one ROS tool to its end; return what it was and how it ended."""
    started = time.monotonic()
    done = subprocess.run([sys.executable, ROS_TOOL, *args], capture_output=True, text=True,
                          cwd=ROOT, timeout=60)
    return {'tool': ' '.join(args[:2]), 'exit': done.returncode,
            'seconds': round(time.monotonic() - started, 2)}


def plant_counters(bag: Path) -> list[tuple[float, dict[str, float]]]:
    """Read the plant's status, (receive time s, counters), chunk by chunk."""
    from debc_ros.bag import open_bag
    from debc_ros.contract import PLANT_STATUS
    rows = []
    for pieces in open_bag(bag).stream([PLANT_STATUS]):
        status = pieces[PLANT_STATUS]
        values = np.column_stack([status.column(name) for name in COUNTERS])
        rows += [(float(t), dict(zip(COUNTERS, v.tolist()))) for t, v in zip(status.t, values)]
    return rows


def per_minute(status: list[tuple[float, dict[str, float]]], samples: list[dict]) -> list[dict]:
    """Counters' increase and the processes' CPU and RSS, per minute from the plant's start."""
    times = np.array([t for t, _ in status])
    minutes = []
    for k in range(1, len(samples)):
        before, after = samples[k - 1], samples[k]
        i, j = (int(np.searchsorted(times, s['time'], side='right')) - 1
                for s in (before, after))
        row: dict = {'minute': k}
        if j >= 0:
            # Before the plant's first status every counter was 0.
            a, b = status[i][1] if i >= 0 else dict.fromkeys(COUNTERS, 0.0), status[j][1]
            steps = max(1.0, b['steps'] - a['steps'])
            row.update({'steps': int(steps),
                        'held_command_share': round((b['held_commands'] - a['held_commands'])
                                                    / steps, 5),
                        'late_tick_share': round((b['late_ticks'] - a['late_ticks']) / steps, 5),
                        'missed_steps': int(b['missed_steps'] - a['missed_steps']),
                        'watchdog_trips': int(b['watchdog_trips'] - a['watchdog_trips'])})
        elapsed = after['time'] - before['time']
        row['cpu_cores'] = {name: round((after['cpu'][name] - before['cpu'][name]) / elapsed, 3)
                            for name in EXECUTABLES}
        row['rss_mb'] = after['rss']
        row['events'] = after['events']
        minutes.append(row)
    return minutes


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=1800.0, help='s of the soak run')
    parser.add_argument('--join-every', type=float, default=60.0,
                        help='s between ROS tools joining')
    parser.add_argument('--switch-every', type=float, default=300.0,
                        help='s between controller switches')
    parser.add_argument('--max-bag-size', type=int, default=100_000_000,
                        help='bytes per bag file (recorder --max-bag-size)')
    parser.add_argument('--keep', type=Path, default=None,
                        help='keep the bag and the logs under this directory')
    args = parser.parse_args(argv)
    scripts = Path(sysconfig.get_path('scripts')).resolve()
    domain, _lock = claim_domain()
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    os.environ.pop('ROS_AUTOMATIC_DISCOVERY_RANGE', None)
    with tempfile.TemporaryDirectory(prefix='bench_soak_') as tmp:
        directory = args.keep or Path(tmp)
        directory.mkdir(parents=True, exist_ok=True)
        bag = directory / 'bag'
        arguments = {'recorder': ['-o', str(bag), '--max-bag-size', str(args.max_bag_size)]}
        nodes = {name: command([str(scripts / name), *arguments.get(name, [])],
                               directory / f'{name}.log') for name in EXECUTABLES}
        samples: list[dict] = []
        events: list[dict] = []
        laws = ['smc', 'debc']
        started = time.monotonic()
        next_join, next_switch, next_sample = args.join_every, args.switch_every, 0.0
        joins = switches = 0
        try:
            while True:
                now = time.monotonic() - started
                if now >= next_sample:
                    samples.append({'time': time.time(),
                                    'cpu': {n: cpu_seconds(p.pid) for n, p in nodes.items()},
                                    'rss': {n: rss_mb(p.pid) for n, p in nodes.items()},
                                    'events': events})
                    events = []
                    next_sample += 60.0
                if now >= args.duration:
                    break
                if now >= next_switch:
                    law = laws[switches % 2]
                    events.append({**tool(['param', 'set', '/controller', 'controller_type',
                                           law]), 'at_s': round(now, 1), 'law': law})
                    switches += 1
                    next_switch += args.switch_every
                elif now >= next_join:
                    events.append({**tool(JOINERS[joins % len(JOINERS)]), 'at_s': round(now, 1)})
                    joins += 1
                    next_join += args.join_every
                dead = [n for n, p in nodes.items() if not p.alive()]
                if dead:
                    raise RuntimeError(f'{", ".join(dead)} exited; see {directory}')
                time.sleep(0.5)
        finally:
            codes = {name: p.stop() for name, p in nodes.items()}
        files = sorted(bag.glob('*.mcap'))
        status = plant_counters(bag)
        whole = peak_rss_run([sys.executable, '-m', 'debc_ros.bag.analyze', str(bag),
                              '-o', str(directory / 'analysis')], ROOT)
        first = peak_rss_run([sys.executable, '-m', 'debc_ros.bag.analyze', str(files[0]),
                             '-o', str(directory / 'analysis_first_file')], ROOT)
        minutes = per_minute(status, samples)
        total = {name: status[-1][1][name] for name in COUNTERS}
        print(json.dumps({
            'duration_s': args.duration, 'join_every_s': args.join_every,
            'switch_every_s': args.switch_every, 'cores': len(os.sched_getaffinity(0)),
            'exit_codes': codes, 'joins': joins, 'switches': switches,
            'failed_tools': [e for s in samples for e in s['events'] if e['exit'] != 0],
            'plant_totals': total,
            'held_command_share': round(total['held_commands'] / max(1, total['steps']), 5),
            'worst_minute_held_command_share': max(
                (m.get('held_command_share', 0.0) for m in minutes), default=None),
            'rss_mb_first_last_minute': {n: [samples[1]['rss'][n], samples[-1]['rss'][n]]
                                         for n in EXECUTABLES} if len(samples) > 1 else None,
            'bag': {'files': len(files), 'bytes': sum(f.stat().st_size for f in files)},
            'analyze_whole_bag': whole, 'analyze_first_file': first,
            'analyze_ratio_whole_over_first': {
                'seconds': round(whole['seconds'] / first['seconds'], 2),
                'peak_rss': round(whole['peak_rss_mb'] / first['peak_rss_mb'], 3)},
            'bench_peak_rss_mb': round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3,
                                       1),
            'minutes': minutes}, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
