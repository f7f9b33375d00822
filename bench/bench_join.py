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
What ROS tools that join a running loop cost it, per kind of tool, transport and range.

For each discovery range (``--ranges``) and each transport of the nodes (``--transports``:
``udp``, the package's profile, UDPv4 only; ``shm``, the profile before it: Fast DDS's shared
memory with a 30 ms health check beside UDPv4, and under LOCALHOST rmw's own transports) the
four executables run at their defaults (plant, generator, controller, recorder), and a
subscriber of this process that was there first takes every state and the plant's status.
Over a baseline window without joins the nodes' CPU is read from /proc. Then, for each kind of
joiner, ``--joins`` times one after another, a process of tools/ros_tool.py at Fast DDS's
defaults (what ros2cli does): a ``/joint_states`` subscriber that closes or is SIGKILLed, ``ros2
param get`` and ``set`` (the controller's law, smc and debc in turn), a node list, a service call,
and as a control the same interpreter start with 1 s of CPU and no ROS. Per window: the longest
gap between states arriving at the subscriber, gaps over 5 ms, stamp gaps (a stalled plant
integrates what it missed, so stamps stay contiguous unless periods are dropped), and the
plant's watchdog trips, missed steps, held commands and late ticks, and from the controller's
telemetry the longest time between two of its law steps and the commands it withheld (too late
for their period). Prints JSON.
"""

import argparse
import json
import os
from pathlib import Path
import sys
import tempfile
import time

from bench_nodes import node, ROOT
from common import claim_domain, cpu_seconds, steal_seconds
from debc_ros.nodes.launcher import Process

ROS_TOOL = str(ROOT / 'tools' / 'ros_tool.py')
JOINERS = {
    'subscriber': ['topic', 'echo', '/joint_states', '1.0'],
    'subscriber_killed': ['topic', 'echo', '/joint_states', '1.0', '--kill'],
    'param_get': ['param', 'get', '/controller', 'controller_type'],
    'param_set': ['param', 'set', '/controller', 'controller_type', '{law}'],
    'node_list': ['node', 'list'],
    'service_call': ['service', 'call', '/plant_simulator/list_parameters',
                     'rcl_interfaces/srv/ListParameters'],
    'cpu': None,
}
_CPU = 'import rclpy, time\nend = time.monotonic() + 1.0\nwhile time.monotonic() < end: pass\n'
NODES = ('plant_simulator', 'trajectory_generator', 'controller', 'recorder')
COUNTERS = ('watchdog_trips', 'held_commands', 'missed_steps', 'late_ticks', 'steps')
GAP_MS = 5.0
PERIOD_NS = 1_000_000

# The nodes' profile before the UDP-only one: shared memory (30 ms health check) and UDPv4, or
# under LOCALHOST only the discovery settings, rmw adding its shared memory and UDP.
_SHM_TRANSPORTS = """  <transport_descriptors>
    <transport_descriptor><transport_id>shm</transport_id><type>SHM</type>
      <healthy_check_timeout_ms>30</healthy_check_timeout_ms></transport_descriptor>
    <transport_descriptor><transport_id>udp</transport_id><type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
"""
_SHM_PARTICIPANT = """  <participant profile_name="shm" is_default_profile="true"><rtps>
{transports}    <builtin><discovery_config>
      <leaseAnnouncement><sec>1</sec><nanosec>0</nanosec></leaseAnnouncement>
      <initialAnnouncements><count>10</count>
        <period><sec>0</sec><nanosec>100000000</nanosec></period></initialAnnouncements>
    </discovery_config></builtin>
  </rtps></participant>
  <data_writer profile_name="w" is_default_profile="true"><times>
    <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
  </times></data_writer>
"""
_USE_SHM = """    <userTransports><transport_id>shm</transport_id><transport_id>udp</transport_id>
    </userTransports><useBuiltinTransports>false</useBuiltinTransports>
"""


def shm_profile(directory: Path, localhost: bool) -> Path:
    body = _SHM_PARTICIPANT.format(transports='' if localhost else _USE_SHM)
    path = directory / f'shm-{"localhost" if localhost else "default"}.xml'
    path.write_text('<?xml version="1.0" encoding="UTF-8"?>\n<profiles xmlns="http://www.'
                    'eprosima.com/XMLSchemas/fastRTPS_Profiles">\n'
                    + ('' if localhost else _SHM_TRANSPORTS) + body + '</profiles>\n')
    return path


class Observer:
    """Arrival time and stamp of every state, and the newest plant status, in this process."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.experimental import EventsExecutor
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from debc_ros import contract
        from debc_ros.nodes.conversions import header_stamp_ns, stamped_from_msg, window_from_msg
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('bench_join', context=self.context)
        self.arrivals: list[tuple[float, int]] = []
        self.status: dict = {}
        self.node.create_subscription(
            JointState, contract.JOINT_STATES,
            lambda data: self.arrivals.append((time.monotonic(), header_stamp_ns(data))), 1000,
            raw=True)
        self.node.create_subscription(
            Float64MultiArray, contract.PLANT_STATUS,
            lambda msg: self.status.update(stamped_from_msg(msg).as_dict()), 10)
        # The controller's own record: the time between its law steps and what it withheld.
        self.periods: list[float] = []
        self.withheld = 0.0

        def on_telemetry(msg) -> None:
            columns, rows = window_from_msg(msg)
            self.periods.extend(rows[:, columns.index('period')].tolist())
            self.withheld = float(rows[-1, columns.index('withheld')])
        self.node.create_subscription(Float64MultiArray, contract.TELEMETRY, on_telemetry, 100)
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def window(self, during) -> dict:
        """Counters and gaps while during(self) runs (it spins this node)."""
        before, first = dict(self.status), len(self.arrivals)
        periods, withheld = len(self.periods), self.withheld
        steal0, start = steal_seconds(), time.monotonic()
        extra = during(self) or {}
        elapsed = time.monotonic() - start
        steal1 = steal_seconds()
        seen = self.arrivals[first:]
        gaps = [(b[0] - a[0]) * 1e3 for a, b in zip(seen, seen[1:])]
        result = {name: int(self.status.get(name, 0) - before.get(name, 0)) for name in COUNTERS}
        result.update({'seconds': round(elapsed, 1), 'states_seen': len(seen),
                       'longest_arrival_gap_ms': round(max(gaps, default=0.0), 1),
                       f'arrival_gaps_over_{GAP_MS:g}_ms': sum(g > GAP_MS for g in gaps),
                       'stamp_gaps': sum(b[1] - a[1] != PERIOD_NS
                                         for a, b in zip(seen, seen[1:])),
                       'longest_controller_period_ms': round(
                           max(self.periods[periods:], default=0.0) * 1e3, 1),
                       'withheld_commands': int(self.withheld - withheld),
                       'steal_share': round(sum(steal1[c] - steal0[c] for c in steal0)
                                            / elapsed / len(steal0), 4),
                       **extra})
        return result

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def joins(kind: str, count: int, env: dict, log_dir: Path):
    """Run count joiners of kind one after another, spinning the observer meanwhile."""
    def during(observer: Observer) -> dict:
        failures = []
        for i in range(count):
            if JOINERS[kind] is None:
                command = [sys.executable, '-c', _CPU]
            else:
                command = [sys.executable, ROS_TOOL,
                           *(a.format(law=('smc', 'debc')[i % 2]) for a in JOINERS[kind])]
            # env is the whole environment: what it lacks is unset.
            changes = {**dict.fromkeys(os.environ), **env}
            process = Process(command, log_dir / f'{kind}-{i}.log', env=changes, cwd=ROOT)
            deadline = time.monotonic() + 30.0
            while process.alive() and time.monotonic() < deadline:
                observer.spin(0.05)
            process.kill()
            out = process.log_text().strip().splitlines()
            killed = kind == 'subscriber_killed' and process.returncode == -9
            if process.returncode != 0 and not killed:
                failures.append(f'{process.returncode}: {out[-1] if out else ""}')
            observer.spin(0.5)
        return {'joins': count, 'tool_failures': failures}
    return during


def one_loop(directory: Path, localhost: bool, transport: str, count: int, kinds: list[str],
             baseline_s: float) -> dict:
    env = dict(os.environ)
    for name in ('FASTRTPS_DEFAULT_PROFILES_FILE', 'DEBC_ROS_FASTDDS_PROFILE',
                 'DEBC_ROS_DISCOVERY_RANGE', 'ROS_LOCALHOST_ONLY'):
        env.pop(name, None)
    if localhost:
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    else:
        env.pop('ROS_AUTOMATIC_DISCOVERY_RANGE', None)
    tools_env = dict(env)     # ROS tools at Fast DDS's defaults
    nodes_env = dict(env)
    if transport == 'shm':
        nodes_env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(shm_profile(directory, localhost))
    saved = dict(os.environ)
    os.environ.clear()
    os.environ.update(nodes_env)
    try:
        bag = directory / f'bag-{"localhost" if localhost else "default"}-{transport}'
        nodes = {m: node(m, directory, args=('-o', str(bag)) if m == 'recorder' else ())
                 for m in NODES}
    finally:
        os.environ.clear()
        os.environ.update(tools_env)
    observer = Observer()
    try:
        deadline = time.monotonic() + 60.0
        while observer.status.get('steps', 0) < 3000:
            if time.monotonic() > deadline:
                return {'error': 'the loop did not run within 60 s'}
            observer.spin(0.1)
        cpu_before = {m: cpu_seconds(p.pid) for m, p in nodes.items()}
        started = time.monotonic()
        baseline = observer.window(lambda obs: obs.spin(baseline_s))
        elapsed = time.monotonic() - started
        cpu = {m: round((cpu_seconds(p.pid) - cpu_before[m]) / elapsed, 3)
               for m, p in nodes.items()}
        cpu['total'] = round(sum(cpu.values()), 3)
        joined = {kind: observer.window(joins(kind, count, tools_env, directory))
                  for kind in kinds}
    finally:
        codes = {m: p.stop() for m, p in nodes.items()}
        observer.close()
        os.environ.clear()
        os.environ.update(saved)
    return {'cpu_cores': cpu, 'baseline': baseline, 'joined': joined, 'exit_codes': codes}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--joins', type=int, default=20, help='joins of each kind')
    parser.add_argument('--joiners', default=','.join(JOINERS),
                        help=f'comma-separated kinds, of {", ".join(JOINERS)}')
    parser.add_argument('--ranges', default='localhost,default',
                        help='discovery ranges of every process: localhost, default')
    parser.add_argument('--transports', default='udp,shm',
                        help="the nodes' transports: udp (the package's), shm (before)")
    parser.add_argument('--baseline', type=float, default=10.0,
                        help='s without joins, over which CPU is measured')
    args = parser.parse_args(argv)
    kinds = args.joiners.split(',')
    unknown = set(kinds) - set(JOINERS)
    if unknown:
        parser.error(f'unknown joiners: {", ".join(sorted(unknown))}')
    domain, _lock = claim_domain()
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    loops = []
    with tempfile.TemporaryDirectory(prefix='bench_join_') as tmp:
        for scope in args.ranges.split(','):
            for transport in args.transports.split(','):
                result = one_loop(Path(tmp), scope == 'localhost', transport, args.joins, kinds,
                                  args.baseline)
                loops.append({'range': scope, 'transport': transport, **result})
                print(json.dumps(loops[-1]), file=sys.stderr, flush=True)
    print(json.dumps({'benchmark': 'join', 'domain': domain, 'joins': args.joins,
                      'loops': loops}, indent=1))
    return 0 if all(set(loop.get('exit_codes', {1: 1}).values()) == {0} for loop in loops) \
        else 1


if __name__ == '__main__':
    sys.exit(main())
