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
The plant's threads while a ROS tool joining the loop stalls it: stacks taken during the stall.

The four executables run in realtime at their defaults; ROS tools (tools/ros_tool.py at Fast
DDS's defaults) join one after another. A subscriber of this process takes every state; a thread
watching it, the moment no state has come for ``--gap`` ms, reads the kernel's view of every
thread of the plant (``/proc/<pid>/task/*``: state, wait channel, syscall) and then has
``py-spy dump --native`` take every thread's Python and C++ stack, while the plant is still
stalled. py-spy must be on PATH (``pip install py-spy``; it is no dependency of the package).
Prints JSON; the dumps are written to ``--output``.
"""

import argparse
import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile
import threading
import time

from bench_join import JOINERS, NODES, ROS_TOOL
from bench_nodes import node, ROOT
from common import claim_domain
from debc_ros.nodes.launcher import Process


def thread_states(pid: int) -> list[dict]:
    """Give each thread's name, scheduler state, kernel wait channel and current syscall."""
    threads = []
    for task in sorted(Path(f'/proc/{pid}/task').iterdir(), key=lambda p: int(p.name)):
        try:
            stat = (task / 'stat').read_text()
            comm = (task / 'comm').read_text().strip()
            wchan = (task / 'wchan').read_text().strip()
            syscall = (task / 'syscall').read_text().split()[0]
        except OSError:
            continue
        state = stat.rsplit(')', 1)[1].split()[0]
        threads.append({'tid': int(task.name), 'name': comm, 'state': state, 'wchan': wchan,
                        'syscall': syscall})
    return threads


class Watcher:
    """Arrival of every state in this process; a thread that dumps the plant when they stop."""

    def __init__(self, plant_pid: int, gap_s: float, output: Path, max_dumps: int) -> None:
        import rclpy
        from rclpy.experimental import EventsExecutor
        from sensor_msgs.msg import JointState

        from debc_ros import contract
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('bench_stall_stacks', context=self.context)
        self.last = 0.0
        self.count = 0
        self.node.create_subscription(JointState, contract.JOINT_STATES, self._on_state, 1000,
                                      raw=True)
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.plant_pid, self.gap_s, self.output = plant_pid, gap_s, output
        self.max_dumps = max_dumps
        self.dumps: list[dict] = []
        self.gaps_ms: list[float] = []
        self._stop = threading.Event()
        self.armed = True       # False from the stop on: the end of the states is no stall
        self._spinner = threading.Thread(target=self._spin, daemon=True)
        self._trigger = threading.Thread(target=self._watch, daemon=True)
        self._spinner.start()
        self._trigger.start()

    def _on_state(self, data: bytes) -> None:
        now = time.monotonic()
        if self.count and now - self.last > 0.005:
            self.gaps_ms.append(round((now - self.last) * 1e3, 1))
        self.last = now
        self.count += 1

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.01)

    def _watch(self) -> None:
        armed = True
        while not self._stop.is_set():
            time.sleep(0.002)
            if self.count < 1000:
                continue
            silent = time.monotonic() - self.last
            if silent < self.gap_s:
                armed = True
            elif armed and self.armed and len(self.dumps) < self.max_dumps:
                armed = False
                self.dumps.append(self._dump(silent))

    def _dump(self, silent: float) -> dict:
        """Take the plant's thread states, then its stacks; say how long each took."""
        seen_at = self.count
        start = time.monotonic()
        threads = thread_states(self.plant_pid)
        kernel_s = time.monotonic() - start
        index = len(self.dumps)
        path = self.output / f'plant-stall-{index}.txt'
        result = subprocess.run(['py-spy', 'dump', '--native', '--pid', str(self.plant_pid)],
                                capture_output=True, text=True, timeout=30)
        stacks_s = time.monotonic() - start
        path.write_text(result.stdout + result.stderr)
        return {'silent_ms_at_trigger': round(silent * 1e3, 1),
                'kernel_view_ms': round(kernel_s * 1e3, 2),
                'stacks_taken_after_ms': round(stacks_s * 1e3, 1),
                'still_stalled_after_stacks': self.count == seen_at,
                'threads': threads, 'stacks': str(path), 'py_spy_exit': result.returncode}

    def close(self) -> None:
        self._stop.set()
        self._trigger.join(timeout=5.0)
        self._spinner.join(timeout=5.0)
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=300.0, help='s of joins')
    parser.add_argument('--gap', type=float, default=40.0,
                        help='ms without a state that counts as a stall (default 40)')
    tools = ', '.join(k for k in JOINERS if JOINERS[k])
    parser.add_argument('--joiners', default='subscriber_killed,param_get,node_list',
                        help=f'kinds joining in turn, of {tools}')
    parser.add_argument('--localhost', action='store_true',
                        help='ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (default: the default '
                             'range)')
    parser.add_argument('--max-dumps', type=int, default=3)
    parser.add_argument('--output', type=Path, default=None, help='where the dumps go')
    args = parser.parse_args(argv)
    if shutil.which('py-spy') is None:
        print('error: py-spy is not on PATH (pip install py-spy)', file=sys.stderr)
        return 2
    kinds = [k for k in args.joiners.split(',') if k]
    if not kinds or any(JOINERS.get(k) is None for k in kinds):
        parser.error(f'--joiners: want kinds among {tools}')
    claim_domain()
    if args.localhost:
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    else:
        os.environ.pop('ROS_AUTOMATIC_DISCOVERY_RANGE', None)
    directory = Path(tempfile.mkdtemp(prefix='debc_stall_'))
    output = args.output or directory
    output.mkdir(parents=True, exist_ok=True)
    nodes = {m: node(m, directory, args=('-o', str(directory / 'bag')) if m == 'recorder'
                     else ()) for m in NODES}
    watcher = Watcher(nodes['plant_simulator'].pid, args.gap / 1e3, output, args.max_dumps)
    joins, failures = 0, []
    try:
        deadline = time.monotonic() + 60.0
        while watcher.count < 3000:
            if time.monotonic() > deadline:
                print(json.dumps({'error': 'the loop did not run within 60 s'}))
                return 1
            time.sleep(0.1)
        end = time.monotonic() + args.duration
        while time.monotonic() < end and len(watcher.dumps) < args.max_dumps:
            kind = kinds[joins % len(kinds)]
            command = [sys.executable, ROS_TOOL,
                       *(a.format(law=('smc', 'debc')[joins % 2]) for a in JOINERS[kind])]
            process = Process(command, directory / f'join-{joins}.log', cwd=ROOT)
            try:
                code = process.wait(30.0)
            except TimeoutError:
                code = process.kill()
            killed = kind == 'subscriber_killed' and code == -9
            if code != 0 and not killed:
                failures.append(f'{kind}: {code}')
            joins += 1
            time.sleep(0.5)
    finally:
        watcher.armed = False
        codes = {m: p.stop() for m, p in nodes.items()}
        watcher.close()
    print(json.dumps({'range': 'localhost' if args.localhost else 'default', 'joins': joins,
                      'tool_failures': failures, 'arrival_gaps_over_5_ms': watcher.gaps_ms,
                      'stalls_caught': watcher.dumps, 'exit_codes': codes,
                      'logs': str(directory)}, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
