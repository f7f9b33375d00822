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
Harness of the node tests: real node processes, and a probe node in the test process.

Test modules import the fixtures they use (``from node_harness import nodes, probe``).

Node processes run ``python -m debc_ros.nodes.<module>`` in their own session, inherit the
session's ROS_DOMAIN_ID (test/conftest.py) and are signalled as a group. Every wait is for a
condition (a matched endpoint, a message, an exit) with a bounded timeout, never a plain sleep.
"""

from __future__ import annotations

import os
from pathlib import Path
import signal
import subprocess
import sys
import threading
import time
from typing import Any, Callable

from debc_ros import contract
from debc_ros.nodes import launcher
import pytest
import rclpy
from rclpy.context import Context
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rclpy.task import Future

ROOT = Path(__file__).resolve().parents[2]

# Bounds of the waits; generous for a loaded 2-core CI machine.
DISCOVERY_TIMEOUT = 20.0
EXIT_TIMEOUT = 10.0


def wait_until(predicate: Callable[[], Any], timeout: float, what: str,
               poll: float = 0.005) -> Any:
    """Poll predicate until it returns a truthy value; fail the test after timeout s."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            pytest.fail(f'timed out after {timeout:g} s waiting for {what}')
        time.sleep(poll)


def _cpu_list(text: str) -> list[int]:
    """Expand a kernel CPU list such as '0-2,5'."""
    cpus = []
    for part in text.split(','):
        low, _, high = part.partition('-')
        cpus.extend(range(int(low), int(high or low) + 1))
    return cpus


def ros_tool(*args: str) -> subprocess.CompletedProcess:
    """Run tools/ros_tool.py (ros2cli's behaviour) in a process of its own."""
    return subprocess.run([sys.executable, str(ROOT / 'tools' / 'ros_tool.py'), *args],
                          capture_output=True, text=True, timeout=60.0, cwd=ROOT)


class NodeProcess(launcher.Process):
    """A node process of a test (launcher.Process): a failed exit fails the test."""

    def __init__(self, module: str, params: dict[str, Any], log_dir: Path,
                 args: tuple[str, ...] = (), ros_args: tuple[str, ...] = (),
                 env_changes: dict[str, str | None] | None = None) -> None:
        self.module = module
        command = launcher.node_command(module, params, args=args,
                                        ros_args=('--log-level', 'info', *ros_args))
        env = {'PYTHONPATH': os.pathsep.join(filter(None, [str(ROOT),
                                                           os.environ.get('PYTHONPATH')])),
               'PYTHONUNBUFFERED': '1', **(env_changes or {})}
        super().__init__(command, log_dir / f'{module}-{time.monotonic_ns()}.log', name=module,
                         env=env, cwd=ROOT, stop_timeout=EXIT_TIMEOUT)

    def wait(self, timeout: float | None = EXIT_TIMEOUT) -> int:
        try:
            return super().wait(timeout)
        except TimeoutError:
            self.kill()
            pytest.fail(f'{self.module} did not exit within {timeout:g} s; log:\n{self.log()}')

    def log(self) -> str:
        return self.log_text()

    def logged_at(self, text: str) -> list[float]:
        """Give the times (s since the epoch, the node's clock) of its log lines holding text."""
        return [float(line.split('] [', 2)[1]) for line in self.log().splitlines()
                if text in line and line.startswith('[') and line.count('] [') >= 2]

    def thread_cpus(self) -> set[frozenset[int]]:
        """Give the CPU sets the threads of the process may run on, from /proc (as taskset)."""
        found = set()
        for task in Path(f'/proc/{self.pid}/task').iterdir():
            for line in (task / 'status').read_text().splitlines():
                if line.startswith('Cpus_allowed_list:'):
                    found.add(frozenset(_cpu_list(line.split(':', 1)[1].strip())))
        return found

    def fastdds_shm_segments(self) -> list[str]:
        """Give the Fast DDS shared-memory segments (/dev/shm/fastrtps_*) the process maps."""
        found = set()
        for line in Path(f'/proc/{self.pid}/maps').read_text().splitlines():
            path = line.split()[-1]
            if path.startswith('/dev/shm/fastrtps_'):
                found.add(path)
        return sorted(found)

    def close(self) -> None:
        self.kill()


@pytest.fixture
def nodes(tmp_path):
    """
    Give a factory that starts a node process: ``start(module, *args, **params)``.

    All are killed at teardown, and their logs printed, which pytest shows for failed tests.
    """
    started: list[NodeProcess] = []

    def start(module: str, *args: str, ros_args: tuple[str, ...] = (),
              env_changes: dict[str, str | None] | None = None, **params: Any) -> NodeProcess:
        process = NodeProcess(module, params, tmp_path, args, ros_args, env_changes)
        started.append(process)
        return process

    start.started = started
    yield start
    for process in started:
        process.close()
        print(f'----- {process.module} log -----\n{process.log_text()}')


class Topic:
    """Messages of one probe subscription: raw CDR bytes as received, decoded on demand."""

    def __init__(self, msg_type: type) -> None:
        self.msg_type = msg_type
        self.raw: list[bytes] = []
        self.received: list[float] = []  # time.monotonic() of each message
        self.matched = 0  # publishers matched at the DDS level (subscription matched event)

    def on_matched(self, info) -> None:
        self.matched = info.current_count

    def __call__(self, data: bytes) -> None:
        self.received.append(time.monotonic())
        self.raw.append(data)

    def __len__(self) -> int:
        return len(self.raw)

    def messages(self, start: int = 0) -> list:
        return [deserialize_message(b, self.msg_type) for b in self.raw[start:]]

    def last(self):
        return deserialize_message(self.raw[-1], self.msg_type) if self.raw else None


class Probe:
    """A node of the test process, spun by an EventsExecutor in a thread of its own context."""

    def __init__(self) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = Node(f'probe_{os.getpid()}', context=self.context)
        self.executor = EventsExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        never = Future()
        while not self._stop.is_set() and self.context.ok():
            self.executor.spin_until_future_complete(never, timeout_sec=0.05)

    def subscribe(self, topic: str, msg_type: type, qos: Any = 10000) -> Topic:
        """Keep every message of a topic; qos: a depth or a QoSProfile."""
        sink = Topic(msg_type)
        self.node.create_subscription(
            msg_type, topic, sink, qos, raw=True,
            event_callbacks=SubscriptionEventCallbacks(matched=sink.on_matched))
        return sink

    def wait_matched(self, sink: Topic, count: int = 1,
                     timeout: float = DISCOVERY_TIMEOUT) -> None:
        """Wait until a subscription is matched with count publishers (DDS, not the graph)."""
        wait_until(lambda: sink.matched >= count, timeout,
                   f'{count} matched publisher(s) of {sink.msg_type.__name__}')

    def publisher(self, topic: str, msg_type: type, depth: int = 100):
        return self.node.create_publisher(msg_type, topic, depth)

    def wait_for_publisher(self, topic: str, count: int = 1,
                           timeout: float = DISCOVERY_TIMEOUT) -> None:
        wait_until(lambda: self.node.count_publishers(topic) >= count, timeout,
                   f'{count} publisher(s) of {topic}')

    def wait_for_subscriber(self, topic: str, count: int = 1,
                            timeout: float = DISCOVERY_TIMEOUT) -> None:
        wait_until(lambda: self.node.count_subscribers(topic) >= count, timeout,
                   f'{count} subscriber(s) of {topic}')

    def spin(self, seconds: float) -> None:
        """Let the probe's own thread spin for a while (launcher.Launch waits so)."""
        time.sleep(seconds)

    def wait_future(self, future: Future, timeout: float, what: str) -> Any:
        wait_until(future.done, timeout, what)
        return future.result()

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.node.destroy_node()
        self.executor.shutdown(timeout_sec=1.0)
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def probe():
    """Give each test a fresh probe node, so that no subscription outlives its test."""
    p = Probe()
    yield p
    p.close()


RATE = 1000.0
PERIOD_NS = 1_000_000
PlantState = contract.PlantState
WAITING, RUNNING = PlantState.WAITING, PlantState.RUNNING
COMMAND_TIMEOUT, STOPPED = PlantState.COMMAND_TIMEOUT, PlantState.STOPPED
# Wall-clock bound of one lockstep run; lockstep runs faster than real time.
RUN_TIMEOUT = 120.0


def stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


class LockstepRun:
    """
    Plant, generator and controller in lockstep, observed by the probe from x_0 on.

    Started by launcher.Launch: the controller, and once the probe's subscriptions matched its
    publishers (the graph alone shows a publisher before DDS has matched it), the plant, which
    publishes x_0 only when the controller, the probe and whatever else the probe's graph shows
    (another probe, a recorder of the test) subscribe to its states, and re-sends it until the
    first command. The generator comes last, once the probe has x_0: only then can the
    controller answer it. A reader matches a writer only after the writer has matched it, so
    without that wait the plant could run on while the probe's reader is still unmatched, and no
    recorder paces it here: the states it sent meanwhile would leave the writer's history
    unseen.
    """

    def __init__(self, nodes, probe, controller_type: str, case: str = 'disturbed',
                 plant_params: dict | None = None, namespace: str = '',
                 matched: tuple = (), **controller_params: Any) -> None:
        from rosgraph_msgs.msg import Clock  # noqa: F401 (type support loaded before the run)
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray
        self.probe = probe
        self.phases = [('start', time.monotonic())]

        def topic(name: str) -> str:
            return contract.in_namespace(name, namespace)

        self.states = probe.subscribe(topic(contract.JOINT_STATES), JointState)
        self.commands = probe.subscribe(topic(contract.COMMANDS), Float64MultiArray)
        self.telemetry = probe.subscribe(topic(contract.TELEMETRY), Float64MultiArray)
        self.status = probe.subscribe(topic(contract.PLANT_STATUS), Float64MultiArray)
        # The paper's model unless told otherwise: simulate's default.
        plant = {**contract.PAPER_PLANT, **(plant_params or {})}
        paper = contract.PAPER_CONTROLLER if plant == contract.PAPER_PLANT else {}
        sinks = (self.commands, self.telemetry, *matched)  # matched before t = 0
        self.launch = launcher.Launch(
            probe, mode='lockstep', namespace=namespace,
            start=lambda node, ns: nodes(node.module, *node.args,
                                         ros_args=launcher.namespace_args(ns), **node.params),
            count_graph=True)
        # A generous watchdog (lockstep_plant_settings, from the launch): on a loaded machine a
        # late command must not count as a dead controller, or the run would stop being
        # deterministic.
        self.launch.start(
            [launcher.Node('controller', {'rate': RATE, 'controller_type': controller_type,
                                          **paper, **controller_params}),
             launcher.Node('plant_simulator', {'case': case, 'rate': RATE, **plant})],
            ready=[(lambda: all(sink.matched >= 1 for sink in sinks),
                    "the probe's subscriptions matched to the controller")])
        self.phases.append(('controller matched, plant started', time.monotonic()))
        self.launch.wait_for(lambda: len(self.states) > 0, DISCOVERY_TIMEOUT,
                             'x_0 from the plant at the probe')
        self.phases.append(('x_0 received', time.monotonic()))
        self.launch.add(launcher.Node('trajectory_generator', {'mode': 'lockstep', 'rate': RATE}))
        self.generator, self.controller, self.plant = (
            self.launch[name] for name in ('trajectory_generator', 'controller',
                                           'plant_simulator'))
        self.processes = (self.controller, self.generator, self.plant)

    def stopped(self) -> bool:
        """Tell whether the plant reported a stop, after its model failed."""
        last = self.status.last()
        return last is not None and last.data[1] == STOPPED

    def time(self) -> float:
        """Give the plant time of the newest state received, in s."""
        last = self.states.last()
        return -1.0 if last is None else stamp_ns(last) / 1e9

    def wait_for_time(self, t: float) -> None:
        wait_until(lambda: self.stopped() or self.time() >= t - 1e-9, RUN_TIMEOUT,
                   f't = {t} s in /joint_states', poll=0.02)
        self.phases.append((f't = {t} s', time.monotonic()))
        start = self.phases[0][1]
        print('lockstep run:', ', '.join(f'{name} at {at - start:.2f} s'
                                         for name, at in self.phases[1:]))

    def stop(self, signum: int = signal.SIGINT) -> None:
        """Signal all three; each must exit with status 0."""
        for process in self.processes:
            process.send(signum)
        for process in self.processes:
            assert process.wait() == 0, f'{process.module} exit status on signal {signum}'

    def samples(self, duration: float) -> list[tuple[int, Any, bytes]]:
        """(stamp ns, message, raw bytes) of states t_0 .. t_N, each once, checked complete."""
        n = round(duration * RATE)
        seen, unique = set(), []
        for raw, msg in zip(self.states.raw, self.states.messages()):
            stamp = stamp_ns(msg)
            if stamp not in seen:
                seen.add(stamp)
                unique.append((stamp, msg, raw))
        unique = unique[:n + 1]
        stamps = [s for s, _, _ in unique]
        assert stamps == [k * PERIOD_NS for k in range(len(unique))], \
            'states are not t_k = k / rate, each once'
        return unique

    def command_values(self, count: int) -> list[tuple[float, float]]:
        """Give the first count commands; in lockstep command k was computed from state k."""
        u = [tuple(m.data) for m in self.commands.messages()[:count]]
        assert len(u) == count, f'{len(u)} commands for {count} states'
        return u
