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
The live loop as a user starts it: the four executables at their defaults and one plain watcher.

Each of ``--runs`` runs starts ``plant_simulator``, ``trajectory_generator``, ``controller`` and
``recorder -o BAG`` as ``ros2 run`` would (the console scripts, or with ``--scripts`` the
executables of a colcon workspace, which are what ``ros2 run`` starts), plus one more
process: a plain rclpy 1 kHz ``/joint_states`` subscriber (SingleThreadedExecutor, Fast DDS
at its own defaults unless ``--watcher-profile``, unpinned), from the start or joining
``--watcher-delay`` s later. After ``--settle`` s it takes the
four processes' CPU from /proc over ``--window`` s, then stops everything with SIGINT. From the
bag, over the same last ``--window`` s: held commands, late ticks and missed steps of the
plant's status, commands the controller withheld, watchdog trips of the whole run; and
``analyze``'s steady RMS e_phi against ``simulate('debc', 'disturbed', duration=10,
delay_steps=1)``.

Baseline measured in the same run: the round trip of one byte through a pipe between two
processes on one CPU and on two, which tells a quiet machine from a slow one (cross-CPU
wakeups of these virtual CPUs range from about 40 to over 100 us): compare runs side by side.
And in each run each CPU's steal time over the window (/proc/stat: the hypervisor ran
something else on it), with the correlation, over 0.5 s bins, between the commands the plant
held and the steal time of the loop's CPU: a stolen millisecond stops the plant and the
controller alike.

Prints one JSON object, with the verdict of each criterion of the live-loop issue's done-when.
Runs on a private ROS_DOMAIN_ID with the default discovery range, as ``ros2 run`` does (the
nodes' Fast DDS profile does not apply under ``--localhost``, docs/nodes.md).
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import shutil
import sys
import sysconfig
import tempfile
import threading
import time

from bench_nodes import command
from common import claim_domain, cpu_seconds, steal_seconds
from debc_ros.nodes.launcher import Process
import numpy as np

EXECUTABLES = ('plant_simulator', 'trajectory_generator', 'controller', 'recorder')
WATCHER = """
import sys, time, rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node('outside_watcher')
count = [0]
node.create_subscription(JointState, '/joint_states',
                         lambda m: count.__setitem__(0, count[0] + 1), 10)
executor = SingleThreadedExecutor()
executor.add_node(node)
end = time.monotonic() + float(sys.argv[1])
while time.monotonic() < end:
    executor.spin_once(timeout_sec=0.1)
print(count[0], flush=True)
"""
STEAL_PERIOD = 0.1   # s between /proc/stat samples
STEAL_BIN = 0.5      # s per bin of the held-commands / steal correlation
GOALS = {'held_command_share': 0.005, 'cpu_cores_total': 0.9, 'watchdog_trips': 0,
         'rms_ratio_deviation': 0.25}


def pipe_round_trip_us(cpus: tuple[int, int], count: int = 20000) -> float:
    """Mean round trip of one byte between two processes pinned to cpus[0] and cpus[1]."""
    there, back = os.pipe(), os.pipe()
    child = os.fork()
    if child == 0:
        os.sched_setaffinity(0, {cpus[1]})
        for _ in range(count):
            os.read(there[0], 1)
            os.write(back[1], b'x')
        os._exit(0)
    previous = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {cpus[0]})
    start = time.perf_counter()
    for _ in range(count):
        os.write(there[1], b'x')
        os.read(back[0], 1)
    elapsed = time.perf_counter() - start
    os.waitpid(child, 0)
    os.sched_setaffinity(0, previous)
    for fd in (*there, *back):
        os.close(fd)
    return round(elapsed / count * 1e6, 1)


class StealSampler(threading.Thread):
    """Sample every CPU's steal time with the system time, until stopped."""

    def __init__(self) -> None:
        super().__init__(daemon=True)
        self.samples: list[tuple[float, dict[int, float]]] = []
        self._done = threading.Event()

    def run(self) -> None:
        while True:
            self.samples.append((time.time(), steal_seconds()))
            if self._done.wait(STEAL_PERIOD):
                return

    def stop(self) -> None:
        self._done.set()
        self.join()

    def steal(self, cpu: int, times: np.ndarray) -> np.ndarray:
        """Steal time (s) of one CPU accumulated up to each of times (system time, s)."""
        t = np.array([sample[0] for sample in self.samples])
        return np.interp(times, t, [sample[1][cpu] for sample in self.samples])


def steal_report(sampler: StealSampler, status, window: float) -> dict:
    """Each CPU's steal share over the window, and how held commands follow the loop's CPU's."""
    end = status.t[-1]
    start = end - window
    cpus = sorted(sampler.samples[0][1])
    share = {str(cpu): round(float(np.diff(sampler.steal(cpu, np.array([start, end])))[0])
                             / window, 5) for cpu in cpus}
    edges = np.arange(start, end + 1e-9, STEAL_BIN)
    held = np.interp(edges, status.t, status.column('held_commands'))
    stolen = sampler.steal(cpus[-1], edges)   # the plant and the controller: cpu_affinity -1
    correlation = None
    if np.ptp(np.diff(held)) > 0 and np.ptp(np.diff(stolen)) > 0:
        correlation = round(float(np.corrcoef(np.diff(held), np.diff(stolen))[0, 1]), 2)
    return {'steal_share': share, 'held_steal_correlation': correlation}


def counters(run, window: float) -> dict:
    """Plant and controller counters over the last window s of the run, from its bag."""
    status, stats = run.status, run.loop_stats
    times = status.t
    first = max(0, int((times >= times[-1] - window).argmax()) - 1)
    column = {name: status.column(name) for name in status.names}
    steps = max(1.0, float(column['steps'][-1] - column['steps'][first]))
    keep = stats.t >= stats.t[-1] - window
    withheld = stats.column('withheld')[keep]

    def share(name: str) -> float:
        return round(float(column[name][-1] - column[name][first]) / steps, 5)

    return {'steps': int(steps), 'held_command_share': share('held_commands'),
            'late_tick_share': share('late_ticks'),
            'missed_steps': int(column['missed_steps'][-1] - column['missed_steps'][first]),
            'withheld_command_share': round(float(withheld[-1] - withheld[0]) / steps, 5),
            'watchdog_trips': int(column['watchdog_trips'][-1])}


def tracking(bag: Path) -> dict:
    from debc_ros.bag.analyze import analyze
    from debc_ros.core.simulator import simulate
    ours = analyze(bag, bag.with_name(bag.name + '_analysis'),
                   figures=False).metrics['rms_error_steady_phi']
    model = simulate('debc', 'disturbed', duration=10, delay_steps=1).metrics.rms_error_steady[0]
    return {'rms_error_steady_phi': ours, 'model_rms_error_steady_phi': model,
            'rms_ratio': round(ours / model, 3)}


def one_run(directory: Path, scripts: Path, args: argparse.Namespace) -> dict:
    watcher_env = {'FASTRTPS_DEFAULT_PROFILES_FILE': None}
    if args.watcher_profile:
        from debc_ros.nodes.runtime import FASTDDS_PROFILE
        watcher_env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(FASTDDS_PROFILE)
    bag = directory / 'bag'
    arguments = {'recorder': ['-o', str(bag)]}
    for item in args.param:
        name, _, value = item.partition(':')
        own = arguments.setdefault(name, [])
        if '--ros-args' not in own:
            own.append('--ros-args')
        own += ['-p', value]
    # The executables themselves, run by the interpreter of their shebang.
    nodes = {name: command([str(scripts / name), *arguments.get(name, [])],
                           directory / f'{name}.log')
             for name in EXECUTABLES}
    # The watcher joins the running loop after --watcher-delay s (a ROS tool started mid-run).
    time.sleep(args.watcher_delay)
    watcher = Process([sys.executable, '-c', WATCHER,
                       str(args.settle - args.watcher_delay + args.window + 2.0)],
                      directory / 'watcher.log', env=watcher_env)
    sampler = StealSampler()
    sampler.start()
    try:
        time.sleep(args.settle - args.watcher_delay)
        before = {name: cpu_seconds(p.pid) for name, p in nodes.items()}
        start = time.monotonic()
        time.sleep(args.window)
        elapsed = time.monotonic() - start
        cpu = {name: round((cpu_seconds(p.pid) - before[name]) / elapsed, 3)
               for name, p in nodes.items()}
        cpu['total'] = round(sum(cpu.values()), 3)
        time.sleep(1.0)
    finally:
        codes = {name: p.stop() for name, p in nodes.items()}
        sampler.stop()
        watcher.wait(60)
        # Its count on stdout, the last line of its log.
        outside = (watcher.log_text().strip().splitlines() or [''])[-1]
    result = {'cpu_cores': cpu, 'exit_codes': codes,
              'watcher_states': int(outside) if outside.isdigit() else None}
    from debc_ros.bag import read_run
    run = read_run(bag, required=('/controller/telemetry',))
    result.update(counters(run, args.window))
    result.update(steal_report(sampler, run.status, args.window))
    result.update(tracking(bag))
    return result


def verdict(runs: list[dict]) -> dict:
    return {
        'held_commands_at_most_0.5%': all(r['held_command_share'] <= GOALS['held_command_share']
                                          for r in runs),
        'cpu_at_most_0.9_cores': all(r['cpu_cores']['total'] <= GOALS['cpu_cores_total']
                                     for r in runs),
        'no_watchdog_trip': all(r['watchdog_trips'] == GOALS['watchdog_trips'] for r in runs),
        'rms_within_25%_of_the_model': all(abs(r['rms_ratio'] - 1.0)
                                           <= GOALS['rms_ratio_deviation'] for r in runs),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--runs', type=int, default=3)
    parser.add_argument('--settle', type=float, default=5.0,
                        help='s from the start before CPU is taken')
    parser.add_argument('--window', type=float, default=15.0, help='s measured in each run')
    parser.add_argument('--watcher-profile', action='store_true',
                        help="give the watcher the nodes' Fast DDS profile (docs/nodes.md)")
    parser.add_argument('--watcher-delay', type=float, default=0.0,
                        help='s after the nodes start before the watcher joins (at most '
                        '--settle)')
    parser.add_argument('--localhost', action='store_true',
                        help='ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST instead of the default')
    parser.add_argument('--scripts', type=Path, default=None,
                        help='directory of the executables (default: the console scripts of '
                        'this interpreter); install/debc_ros/lib/debc_ros of a colcon workspace '
                        'runs what ros2 run runs')
    parser.add_argument('--param', action='append', default=[], metavar='NODE:NAME:=VALUE',
                        help='a parameter of one executable instead of its default, e.g. '
                        'plant_simulator:cpu_wakeup_latency:=0')
    parser.add_argument('--keep', type=Path, default=None,
                        help='keep the bags and logs of each run under this directory')
    args = parser.parse_args(argv)
    if not 0.0 <= args.watcher_delay <= args.settle:
        parser.error('--watcher-delay must be in [0, --settle]')
    scripts = (args.scripts or Path(sysconfig.get_path('scripts'))).resolve()
    unknown = {item.partition(':')[0] for item in args.param} - set(EXECUTABLES)
    if unknown:
        parser.error(f'--param for an unknown executable: {", ".join(sorted(unknown))}')
    missing = [name for name in EXECUTABLES if shutil.which(name, path=str(scripts)) is None]
    if missing:
        parser.error(f'executables not found in {scripts}: {", ".join(missing)}')
    domain, _lock = claim_domain()
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    if args.localhost:
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    else:
        os.environ.pop('ROS_AUTOMATIC_DISCOVERY_RANGE', None)
    usable = sorted(os.sched_getaffinity(0))
    machine = {'cores': len(usable),
               'pipe_round_trip_same_cpu_us': pipe_round_trip_us((usable[-1], usable[-1]))}
    if len(usable) > 1:
        machine['pipe_round_trip_cross_cpu_us'] = pipe_round_trip_us((usable[-1], usable[0]))
    runs = []
    with tempfile.TemporaryDirectory(prefix='bench_live_') as tmp:
        for k in range(args.runs):
            directory = Path(args.keep or tmp, f'run{k}')
            directory.mkdir(parents=True)
            runs.append(one_run(directory, scripts, args))
    print(json.dumps({'machine': machine, 'settle_s': args.settle,
                      'watcher_delay_s': args.watcher_delay, 'window_s': args.window,
                      'watcher_profile': args.watcher_profile, 'localhost': args.localhost,
                      'scripts': str(scripts), 'parameters': args.param,
                      'runs': runs, 'done_when': verdict(runs)}, indent=1))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
