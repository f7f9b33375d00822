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
Two realtime loops in one graph, in namespaces /a (debc) and /b (smc), against one loop alone.

Each loop is ``plant_simulator``, ``trajectory_generator``, ``controller`` and ``recorder
--namespace NS``, started as ``ros2 run ... --ros-args -r __ns:=NS`` starts them, at their
defaults. A separate plain rclpy process counts the states it receives on ``/joint_states``,
``/a/joint_states`` and ``/b/joint_states`` over the window; CPU of every process from /proc;
from each loop's bag its held commands, late ticks, watchdog trips and ``analyze``'s steady RMS
e_phi against ``simulate(law, 'disturbed', duration=10, delay_steps=1)``. The baseline, in the
same run: one loop alone in /a. Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import sys
import sysconfig
import tempfile
import time

from bench_live import counters, EXECUTABLES
from bench_nodes import command
from common import claim_domain, cpu_seconds
from debc_ros.nodes.launcher import Process

WATCHER = """
import json, sys, time, rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node('outside_watcher')
counts = {}
start, end = time.monotonic() + float(sys.argv[1]), time.monotonic() + float(sys.argv[2])
def counter(topic):
    counts[topic] = 0
    def on_state(data):
        if start <= time.monotonic() < end:
            counts[topic] += 1
    return on_state
for topic in ('/joint_states', '/a/joint_states', '/b/joint_states'):
    node.create_subscription(JointState, topic, counter(topic), 100, raw=True)
executor = SingleThreadedExecutor()
executor.add_node(node)
while time.monotonic() < end:
    executor.spin_once(timeout_sec=0.1)
print(json.dumps(counts), flush=True)
"""


def loop_of(namespace: str, law: str, scripts: Path, directory: Path) -> dict[str, Process]:
    ros = ['--ros-args', '-r', f'__ns:={namespace}']
    extra = {'controller': ['-p', f'controller_type:={law}']}
    processes = {}
    for name in EXECUTABLES:
        own = ['-o', str(directory / f'bag{namespace.replace("/", "_")}')] \
            if name == 'recorder' else []
        processes[name] = command([str(scripts / name), *own, *ros, *extra.get(name, [])],
                                  directory / f'{name}{namespace.replace("/", "_")}.log')
    return processes


def tracking(bag: Path, law: str) -> dict:
    from debc_ros.bag.analyze import analyze
    from debc_ros.core.simulator import simulate
    result = analyze(bag, bag.with_name(bag.name + '_analysis'), figures=False)
    ours = result.metrics['rms_error_steady_phi']
    model = simulate(law, 'disturbed', duration=10, delay_steps=1).metrics.rms_error_steady[0]
    return {'namespace': result.namespace, 'rms_error_steady_phi': ours,
            'rms_ratio': round(ours / model, 3)}


def one_setup(loops: dict[str, str], scripts: Path, directory: Path,
              args: argparse.Namespace) -> dict:
    started = {ns: loop_of(ns, law, scripts, directory) for ns, law in loops.items()}
    watcher = Process([sys.executable, '-c', WATCHER, str(args.settle),
                       str(args.settle + args.window)], directory / 'watcher.log')
    every = [p for loop in started.values() for p in loop.values()]
    try:
        time.sleep(args.settle)
        before = [cpu_seconds(p.pid) for p in every]
        start = time.monotonic()
        time.sleep(args.window)
        elapsed = time.monotonic() - start
        cpu = sum(cpu_seconds(p.pid) - b for p, b in zip(every, before)) / elapsed
        watcher.wait(60)
        outside = json.loads(next(line for line in reversed(watcher.log_text().splitlines())
                                  if line.startswith('{')))
    finally:
        codes = {f'{ns}/{name}': p.stop() for ns, loop in started.items()
                 for name, p in loop.items()}
    from debc_ros.bag import read_run
    result = {'cpu_cores': round(cpu, 3), 'exit_codes': codes,
              'outside_states_per_s': {t: round(n / args.window, 1) for t, n in outside.items()},
              'loops': {}}
    for ns, law in loops.items():
        bag = directory / f'bag{ns.replace("/", "_")}'
        run = read_run(bag, required=('/controller/telemetry',))
        result['loops'][ns] = {'law': law, 'bag_topics': sorted(run.topics),
                               **counters(run, args.window), **tracking(bag, law)}
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--runs', type=int, default=1)
    parser.add_argument('--settle', type=float, default=5.0)
    parser.add_argument('--window', type=float, default=15.0)
    parser.add_argument('--localhost', action='store_true',
                        help='ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST instead of the default')
    args = parser.parse_args(argv)
    scripts = Path(sysconfig.get_path('scripts')).resolve()
    domain, _lock = claim_domain()
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    if args.localhost:
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    else:
        os.environ.pop('ROS_AUTOMATIC_DISCOVERY_RANGE', None)
    runs = []
    with tempfile.TemporaryDirectory(prefix='bench_namespaces_') as tmp:
        for k in range(args.runs):
            for name, loops in (('one_loop', {'/a': 'debc'}),
                                ('two_loops', {'/a': 'debc', '/b': 'smc'})):
                directory = Path(tmp, f'{name}{k}')
                directory.mkdir()
                runs.append({'setup': name, **one_setup(loops, scripts, directory, args)})
    print(json.dumps({'cores': len(os.sched_getaffinity(0)), 'settle_s': args.settle,
                      'window_s': args.window, 'runs': runs}, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
