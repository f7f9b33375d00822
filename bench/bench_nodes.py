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
Node timing at 1 kHz: the realtime loop, and lockstep speed against a plain ping-pong.

For each rclpy executor (``--executors``, default EventsExecutor):

* ping-pong: two processes, JointState -> Float64MultiArray and back, as fast as they go: the
  cost of one round trip through rclpy and Fast DDS, which bounds a lockstep step.
* lockstep without and with the recorder: plant, trajectory generator and controller (debc,
  disturbed case); plant steps per wall-clock second from the plant's ~/status, the share of
  the ping-pong rate, and the real-time factor at 1 kHz.
* realtime (``--realtime-duration`` s) at each ``--priorities`` value: the three nodes, the
  recorder, and this process as one more 1 kHz ``/joint_states`` subscriber. From outside: CPU
  per process and in total (from /proc), states received per second here; from the plant's
  ~/status: held commands, late ticks, watchdog trips; from the bag's telemetry: the share of
  control periods over 1.5 times nominal and the latency from a state's stamp to its command
  (p50, p99, max); and the steady RMS e_phi of ``analyze`` against
  ``simulate('debc', 'disturbed', delay_steps=1)`` over the same plant time.

Prints one JSON object. Runs on a private ROS_DOMAIN_ID, localhost only.
"""

import argparse
import importlib.util
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time

from common import claim_domain, cpu_seconds
from debc_ros.nodes.launcher import Process

ROOT = Path(__file__).resolve().parents[1]
RATE = 1000.0
NODES = ('plant_simulator', 'trajectory_generator', 'controller')


def percentile(values, q: float) -> float:
    ordered = sorted(values)
    if not ordered:
        return float('nan')
    index = min(len(ordered) - 1, max(0, round(q / 100.0 * (len(ordered) - 1))))
    return ordered[index]


# What every process of the benchmarks gets in its environment.
ENV = {'PYTHONPATH': str(ROOT), 'PYTHONUNBUFFERED': '1'}


def python(args: list[str], log: Path) -> Process:
    """Start ``python ARGS`` in its own session (launcher.Process), output to a log file."""
    return Process([sys.executable, *args], log, env=ENV, cwd=ROOT, stop_timeout=20.0)


def command(argv: list[str], log: Path) -> Process:
    """Start an executable (a console script) as python() does."""
    return Process(argv, log, env=ENV, cwd=ROOT, stop_timeout=20.0)


def node(module: str, log_dir: Path, *params: str, args=()) -> Process:
    """Start a node with ``-p`` items NAME:=VALUE, logging at warn, log ``<module>.log``."""
    ros = []
    for p in params:
        ros += ['-p', p]
    return python(['-m', f'debc_ros.nodes.{module}', *args, '--ros-args', '--log-level',
                   'warn', *ros], log_dir / f'{module}.log')


# Ping-pong: this file run with --role ping or --role pong.

def _spin_loop(executor, done) -> None:
    from rclpy.task import Future
    never = Future()
    while not done():
        if type(executor).__name__ == 'SingleThreadedExecutor':
            executor.spin_once(timeout_sec=0.1)
        else:
            executor.spin_until_future_complete(never, timeout_sec=0.1)


def ping_pong(role: str, executor_name: str, count: int, deadline: float,
              pinned: bool) -> None:
    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from debc_ros.nodes.runtime import make_executor, set_cpu_affinity
    rclpy.init()
    node = Node(f'bench_{role}')
    executor = make_executor(executor_name)
    executor.add_node(node)
    if pinned:
        set_cpu_affinity([-1])   # as the plant and the controller do by default
    end = time.monotonic() + deadline
    if role == 'pong':
        publisher = node.create_publisher(Float64MultiArray, '/bench/pong', 10)
        reply = Float64MultiArray()

        def on_ping(msg):
            reply.data = [msg.position[0], msg.position[1]]
            publisher.publish(reply)
        node.create_subscription(JointState, '/bench/ping', on_ping, 10)
        _spin_loop(executor, lambda: time.monotonic() > end)
        return
    publisher = node.create_publisher(JointState, '/bench/ping', 10)
    state = JointState(name=['phi', 'ell'], position=[0.0, 1.0], velocity=[0.0, 0.0],
                       effort=[0.0, 0.0])
    marks = {'n': 0}

    def send():
        state.header.stamp.nanosec = marks['n'] % 1_000_000_000
        publisher.publish(state)

    def on_pong(msg):
        marks['n'] += 1
        if marks['n'] == 1000:
            marks['start'] = time.perf_counter()
        if marks['n'] < count + 1000:
            send()
        else:
            marks['stop'] = time.perf_counter()
    node.create_subscription(Float64MultiArray, '/bench/pong', on_pong, 10)
    _spin_loop(executor, lambda: publisher.get_subscription_count() > 0
               and node.count_publishers('/bench/pong') > 0 or time.monotonic() > end)
    # Endpoints are in the graph; give DDS matching a moment before the first message.
    settle = time.monotonic() + 1.0
    _spin_loop(executor, lambda: time.monotonic() > settle)
    send()
    _spin_loop(executor, lambda: 'stop' in marks or time.monotonic() > end)
    rate = count / (marks['stop'] - marks['start']) if 'stop' in marks else 0.0
    print(json.dumps({'round_trips_per_s': rate}), flush=True)


def run_ping_pong(executor: str, log_dir: Path, pinned: bool, count: int = 10000) -> float:
    pin = ['--pinned'] if pinned else []
    pong = python([__file__, '--role', 'pong', '--executor', executor, *pin],
                  log_dir / f'pong_{executor}.log')
    out = subprocess.run([sys.executable, __file__, '--role', 'ping', '--executor', executor,
                          '--count', str(count), *pin], cwd=ROOT, capture_output=True, text=True,
                         timeout=180, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    pong.stop(signal.SIGKILL)
    return json.loads(out.stdout.strip().splitlines()[-1])['round_trips_per_s']


# The node runs, observed from this process.

class Observer:
    """A node of this process that follows the plant's ~/status (10 Hz)."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.node import Node
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from debc_ros.nodes.conversions import stamped_from_msg
        from debc_ros.nodes.runtime import make_executor
        rclpy.init()
        self.node = Node('bench_observer')
        self.executor = make_executor('events')
        self.executor.add_node(self.node)
        self.status = []
        self.node.create_subscription(
            Float64MultiArray, '/plant_simulator/status',
            lambda m: self.status.append((time.monotonic(), stamped_from_msg(m).as_dict())),
            100)
        self.states = 0
        self.node.create_subscription(JointState, '/joint_states', self._on_state, 1000)

    def _on_state(self, msg) -> None:
        self.states += 1

    def spin_until(self, predicate, timeout: float, what: str, logs=()) -> None:
        end = time.monotonic() + timeout
        _spin_loop(self.executor, lambda: predicate() or time.monotonic() > end)
        if not predicate():
            tails = '\n'.join(f'--- {log.name}\n' + '\n'.join(
                log.read_text(errors='replace').splitlines()[-15:]) for log in logs)
            raise RuntimeError(f'timed out waiting for {what}\n{tails}')

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        _spin_loop(self.executor, lambda: time.monotonic() > end)

    def steps(self) -> tuple[float, float]:
        t, status = self.status[-1]
        return t, status['steps']

    def running(self) -> bool:
        return bool(self.status) and self.status[-1][1]['state'] == 1.0

    def close(self) -> None:
        import rclpy
        self.node.destroy_node()
        rclpy.try_shutdown()


def run_lockstep(observer: Observer, executor: str, log_dir: Path, window: float,
                 with_recorder: bool) -> dict:
    recorder = None
    from debc_ros.contract import JOINT_STATES, lockstep_plant_settings, subscribers
    started = (*NODES, 'recorder') if with_recorder else NODES
    # The run's own subscribers of the states (contract) and the observer.
    listeners = len(subscribers(JOINT_STATES, started, 'lockstep')) + 1
    settings = lockstep_plant_settings(listeners if with_recorder else 0,
                                       recorded=with_recorder)
    params = [f'executor:={executor}', *(f'{k}:={v}' for k, v in settings.items())]
    if with_recorder:
        recorder = python(['-m', 'debc_ros.nodes.recorder', '-o',
                           str(log_dir / f'lockstep_{executor}'), '--clock', '--executor',
                           executor, '--ros-args', '-p', 'use_sim_time:=true'],
                          log_dir / f'recorder_lockstep_{executor}.log')
    procs = [node(m, log_dir, *params) for m in NODES]
    try:
        observer.status.clear()
        observer.spin_until(lambda: observer.running() and observer.steps()[1] > 1000, 60.0,
                            'the lockstep loop', [p.log_path for p in procs])
        observer.status.clear()
        observer.spin_until(lambda: bool(observer.status), 5.0, 'a status of this plant')
        t0, s0 = observer.steps()
        observer.spin_for(window)
        t1, s1 = observer.steps()
    finally:
        codes = [p.stop() for p in procs]
        if recorder is not None:
            codes.append(recorder.stop())
    steps_per_s = (s1 - s0) / (t1 - t0)
    return {'recorder': with_recorder, 'steps_per_s': round(steps_per_s, 1),
            'real_time_factor': round(steps_per_s / RATE, 3), 'exit_codes': codes}


def run_realtime(observer: Observer, executor: str, log_dir: Path, duration: float,
                 with_recorder: bool, priority: int, extra: list[str],
                 affinity: dict[str, str]) -> dict:
    from debc_ros.bag import read_run
    bag = log_dir / f'realtime_{executor}_{priority}'
    recorder = None
    if with_recorder:
        recorder = python(['-m', 'debc_ros.nodes.recorder', '-o', str(bag), '--executor',
                           executor, '--ros-args',
                           *(a for item in affinity.get('recorder', []) for a in ('-p', item))],
                          log_dir / f'recorder_{executor}.log')
    procs = [node(m, log_dir, f'executor:={executor}', f'realtime_priority:={priority}',
                  *extra, *affinity.get(m, []))
             for m in NODES]
    cpu = {}
    try:
        observer.status.clear()
        observer.spin_until(lambda: observer.running() and observer.steps()[1] > 2000, 60.0,
                            'the realtime loop', [p.log_path for p in procs])
        everyone = procs + ([recorder] if recorder else [])
        observer.status.clear()
        observer.spin_until(lambda: bool(observer.status), 5.0, 'a status of this plant')
        first = observer.status[-1][1]
        c0 = {p.name: cpu_seconds(p.pid) for p in everyone}
        n0, w0 = observer.states, time.monotonic()
        observer.spin_for(duration)
        n1, w1 = observer.states, time.monotonic()
        cpu = {p.name: round((cpu_seconds(p.pid) - c0[p.name]) / (w1 - w0), 3)
               for p in everyone}
        cpu['total'] = round(sum(cpu.values()), 3)
        status = observer.status[-1][1]
    finally:
        if recorder is not None:
            recorder.stop()
        codes = [p.stop() for p in procs]
    steps = max(1.0, status['steps'] - first['steps'])
    result = {'duration_s': duration, 'recorder': with_recorder, 'realtime_priority': priority,
              'cpu_cores': cpu,
              'plant_late_tick_share': (status['late_ticks'] - first['late_ticks']) / steps,
              'plant_missed_steps': status['missed_steps'] - first['missed_steps'],
              'plant_held_command_share': (status['held_commands'] - first['held_commands'])
              / steps,
              'plant_watchdog_trips': status['watchdog_trips'] - first['watchdog_trips'],
              'plant_state_at_end': status['state'],
              'exit_codes': codes}
    result['outside_subscriber_states_per_s'] = round((n1 - n0) / (w1 - w0), 1)
    if with_recorder:
        result.update(tracking_against_model(bag, status['time']))
        stats = read_run(bag, required=('/controller/telemetry',)).loop_stats
        keep = stats.t >= stats.t[0] + (stats.t[-1] - stats.t[0] - duration)
        period = stats.column('period')[keep]
        latency = stats.column('latency')[keep]
        stale = stats.column('stale_states')[keep]
        withheld = stats.column('withheld')[keep]
        result.update({
            'samples': int(keep.sum()),
            'periods_over_1.5x_share': float((period > 1.5 / RATE).mean()),
            'latency_ms': {'p50': round(percentile(latency, 50) * 1e3, 3),
                           'p99': round(percentile(latency, 99) * 1e3, 3),
                           'max': round(float(latency.max()) * 1e3, 3)},
            'stale_state_share': float((stale[-1] - stale[0]) / max(1, keep.sum())),
            'withheld_command_share': float((withheld[-1] - withheld[0]) / max(1, keep.sum())),
        })
    return result


def tracking_against_model(bag: Path, plant_time: float) -> dict:
    """Steady RMS e_phi of the bag next to the offline model of the same law and plant time."""
    from debc_ros.bag.analyze import analyze
    from debc_ros.core.simulator import simulate
    ros = analyze(bag, bag.with_name(bag.name + '_analysis'), figures=False).metrics
    duration = round(ros['duration'], 3)
    model = simulate('debc', 'disturbed', duration=duration, rate=RATE, delay_steps=1)
    ours, theirs = ros['rms_error_steady_phi'], model.metrics.rms_error_steady[0]
    return {'analyzed_duration_s': duration, 'rms_error_steady_phi': ours,
            'model_rms_error_steady_phi': theirs,
            'realtime_over_offline_rms_error_steady_phi': round(ours / theirs, 3)}


def guarded(run, *args) -> dict:
    """Run one measurement; a loop that never runs is a result too, not a crash."""
    try:
        return run(*args)
    except RuntimeError as error:
        first, _, rest = str(error).partition('\n')
        return {'failed': first, 'logs': rest.splitlines()[-12:],
                'realtime_priority': args[-2] if run is run_realtime else None}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--executors', default='events')
    parser.add_argument('--realtime-duration', type=float, default=30.0)
    parser.add_argument('--lockstep-window', type=float, default=10.0)
    parser.add_argument('--priorities', default='0,50',
                        help='realtime_priority values of the realtime runs (0: normal)')
    parser.add_argument('--node-param', action='append', default=[],
                        help='extra NAME:=VALUE for every node of the realtime runs')
    parser.add_argument('--affinity', action='append', default=[], metavar='NODE=CPU[,CPU]',
                        help='cpu_affinity of one node (plant_simulator, controller, '
                        'trajectory_generator, recorder) in the realtime runs')
    parser.add_argument('--param', action='append', default=[], metavar='NODE:NAME:=VALUE',
                        help='a parameter of one node in the realtime runs, e.g. '
                        'plant_simulator:latch_phase:=0.0')
    parser.add_argument('--parts', default='ping_pong,lockstep,realtime',
                        help='comma-separated subset of ping_pong, lockstep, realtime')
    parser.add_argument('--role', choices=('ping', 'pong'), help=argparse.SUPPRESS)
    parser.add_argument('--executor', default='events', help=argparse.SUPPRESS)
    parser.add_argument('--count', type=int, default=10000, help=argparse.SUPPRESS)
    parser.add_argument('--pinned', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.role:
        ping_pong(args.role, args.executor, args.count, deadline=120.0, pinned=args.pinned)
        return 0

    parts = set(args.parts.split(','))
    unknown = parts - {'ping_pong', 'lockstep', 'realtime'}
    if unknown:
        parser.error(f'unknown --parts {", ".join(sorted(unknown))}')
    affinity: dict[str, list[str]] = {}
    for item in args.affinity:
        name, _, cpus = item.partition('=')
        affinity.setdefault(name, []).append(f'cpu_affinity:=[{cpus}]')
    for item in args.param:
        name, _, value = item.partition(':')
        affinity.setdefault(name, []).append(value)
    domain, _lock = claim_domain()
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    with_recorder = importlib.util.find_spec('debc_ros.nodes.recorder') is not None
    results = {'rate_hz': RATE, 'cores': os.cpu_count(), 'node_parameters': affinity or None,
               'executors': {}}
    observer = Observer()
    try:
        with tempfile.TemporaryDirectory(prefix='bench_nodes_') as tmp:
            for executor in args.executors.split(','):
                log_dir = Path(tmp)
                out = results['executors'][executor] = {}
                pp = None
                if 'ping_pong' in parts:
                    free = run_ping_pong(executor, log_dir, pinned=False)
                    # The baseline for lockstep: both ends on one CPU, as plant and controller.
                    pp = run_ping_pong(executor, log_dir, pinned=True)
                    out['ping_pong_round_trips_per_s'] = round(pp, 1)
                    out['ping_pong_unpinned_round_trips_per_s'] = round(free, 1)
                if 'lockstep' in parts:
                    out['lockstep'] = [guarded(run_lockstep, observer, executor, log_dir,
                                               args.lockstep_window, recorded)
                                       for recorded in (False, True)]
                    for run in out['lockstep']:
                        if pp and 'steps_per_s' in run:
                            run['share_of_ping_pong'] = round(run['steps_per_s'] / pp, 3)
                if 'realtime' in parts:
                    out['realtime'] = [guarded(run_realtime, observer, executor, log_dir,
                                               args.realtime_duration, with_recorder,
                                               int(priority), args.node_param, affinity)
                                       for priority in args.priorities.split(',')]
    finally:
        observer.close()
    print(json.dumps(results, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
