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
What a ROS tool that joins a running loop costs it: `ros2 node list` and `ros2 topic echo`.

The three nodes at their defaults (realtime, 1 kHz); then ``--joins`` times a plain rclpy
process (Fast DDS's defaults, as ROS command-line tools have) joins for 1 s, one every 2 s:
``bare`` a node with no endpoints of ours that exits without shutting rclpy down, ``closed``
the same node destroyed and rclpy shut down before it exits (as ros2cli's tools do), ``echo``
a bare one that also subscribes ``/joint_states``, ``cpu`` the same interpreter start and 1 s
of CPU without joining (the CPU's share of the effect). A separate subscriber in this process
takes every state: the plant's stalls are gaps in the states' stamps (the plant skips the
ticks it missed); trips, held commands and missed steps come from ``~/status``. The baseline is
the same loop over an equal window just before, without joins. ``--range`` is the discovery
range of every process; ``--joiner-profile`` gives the joiners the profile a node of this
package loads. Prints JSON with each CPU's steal share.
"""

import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

from bench_nodes import Process
from common import claim_domain, steal_seconds

_NODE = ('import rclpy, time\n'
         'rclpy.init(); node = rclpy.create_node("joiner"); end = time.monotonic() + 1.0\n')
_SPIN = 'while time.monotonic() < end: rclpy.spin_once(node, timeout_sec=0.05)\n'
_ECHO = ('from sensor_msgs.msg import JointState\n'
         'node.create_subscription(JointState, "/joint_states", lambda m: None, 10)\n')
JOINERS = {
    'bare': _NODE + _SPIN,
    'closed': _NODE + _SPIN + 'node.destroy_node(); rclpy.shutdown()\n',
    'cpu': ('import rclpy, time\nend = time.monotonic() + 1.0\n'
            'while time.monotonic() < end: pass\n'),
    'echo': _NODE + _ECHO + _SPIN,
}
COUNTERS = ('watchdog_trips', 'held_commands', 'missed_steps', 'late_ticks', 'steps')


class Observer:
    """Every state's stamp and the newest plant status, from a node of this process."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.experimental import EventsExecutor
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from debc_ros import contract
        from debc_ros.nodes.conversions import header_stamp_ns, stamped_from_msg
        rclpy.init()
        self.node = rclpy.create_node('bench_join')
        self.stamps: list[int] = []
        self.status: dict = {}
        self.node.create_subscription(
            JointState, contract.JOINT_STATES,
            lambda data: self.stamps.append(header_stamp_ns(data)), 1000, raw=True)
        self.node.create_subscription(
            Float64MultiArray, contract.PLANT_STATUS,
            lambda msg: self.status.update(stamped_from_msg(msg).as_dict()), 10)
        self.executor = EventsExecutor()
        self.executor.add_node(self.node)

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)

    def window(self, during) -> dict:
        """Counters and the longest stamp gap while during(self) runs (it spins this node)."""
        before, first = dict(self.status), len(self.stamps)
        steal0 = steal_seconds()
        start = time.monotonic()
        during(self)
        elapsed = time.monotonic() - start
        steal1 = steal_seconds()
        stamps = self.stamps[first:]
        gaps = [(b - a) / 1e6 for a, b in zip(stamps, stamps[1:])]
        result = {name: int(self.status.get(name, 0) - before.get(name, 0)) for name in COUNTERS}
        result.update({'seconds': round(elapsed, 2), 'states_seen': len(stamps),
                       'longest_stamp_gap_ms': round(max(gaps, default=0.0), 1),
                       'stamp_gaps_over_50_ms': sum(g > 50.0 for g in gaps),
                       'steal_share': {str(c): round((steal1[c] - steal0[c]) / elapsed, 4)
                                       for c in steal0}})
        return result


def one_run(directory: Path, joiner: str, joins: int, joiner_env: dict) -> dict:
    nodes = [Process.node(module, directory) for module in
             ('plant_simulator', 'trajectory_generator', 'controller')]
    observer = Observer()
    try:
        deadline = time.monotonic() + 30.0
        while observer.status.get('steps', 0) < 3000:
            if time.monotonic() > deadline:
                return {'error': 'the loop did not run within 30 s'}
            observer.spin(0.1)

        def join(obs: Observer) -> None:
            for _ in range(joins):
                process = subprocess.Popen([sys.executable, '-c', JOINERS[joiner]],
                                           env=joiner_env, stdout=subprocess.DEVNULL,
                                           stderr=subprocess.DEVNULL)
                obs.spin(2.0)
                process.wait()
        baseline = observer.window(lambda obs: obs.spin(2.0 * joins))
        joined = observer.window(join)
    finally:
        codes = [p.stop() for p in nodes]
        observer.executor.shutdown()
        observer.node.destroy_node()
        import rclpy
        rclpy.shutdown()
    return {'baseline': baseline, 'joined': joined, 'exit_codes': codes}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--joiner', choices=sorted(JOINERS), default='bare')
    parser.add_argument('--joins', type=int, default=8)
    parser.add_argument('--range', choices=('localhost', 'default'), default='localhost',
                        help='discovery range of every process (ROS_AUTOMATIC_DISCOVERY_RANGE)')
    parser.add_argument('--joiner-profile', action='store_true',
                        help='joiners load the Fast DDS profile a node of this package would')
    args = parser.parse_args(argv)
    domain, _lock = claim_domain()
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    if args.range == 'localhost':
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    else:
        os.environ.pop('ROS_AUTOMATIC_DISCOVERY_RANGE', None)
    for name in ('FASTRTPS_DEFAULT_PROFILES_FILE', 'DEBC_ROS_FASTDDS_PROFILE'):
        os.environ.pop(name, None)     # each node chooses its own; joiners keep the defaults
    joiner_env = dict(os.environ)
    if args.joiner_profile:
        from debc_ros.nodes.runtime import default_dds_profile
        default_dds_profile(joiner_env)
        joiner_env.pop('DEBC_ROS_FASTDDS_PROFILE', None)   # as a user would export it
    with tempfile.TemporaryDirectory(prefix='bench_join_') as tmp:
        result = one_run(Path(tmp), args.joiner, args.joins, joiner_env)
    print(json.dumps({'benchmark': 'join', 'domain': domain, 'range': args.range,
                      'joiner': args.joiner, 'joins': args.joins,
                      'joiner_profile': joiner_env.get('FASTRTPS_DEFAULT_PROFILES_FILE'),
                      **result}, indent=1))
    return 0 if result.get('exit_codes') == [0, 0, 0] else 1


if __name__ == '__main__':
    sys.exit(main())
