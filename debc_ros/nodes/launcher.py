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
The one process launcher of ``experiment``, the tests and the benchmarks.

:class:`Process` runs one command in its own session (a signal reaches its whole process group,
as from a terminal; ``ros2 run`` would not forward it), stdin from /dev/null, stdout and stderr
into a log file (never a pipe that could fill), and reaps it with ``os.wait4``, which gives the
finished process's peak RSS and CPU times. :func:`start_node` starts
``python -m debc_ros.nodes.<module> --ros-args -p name:=value ...``.

:class:`Launch` starts a run's nodes in the order that loses nothing: the recorder, then the
trajectory generator and the controller, and the plant last, which publishes nothing until the
subscribers the contract names (``contract.SUBSCRIBED_BY``) and the observer (an rclpy node of
the launching process) listen. Between the steps it waits on the graph, the recorder's status
(its matched publishers) and conditions of the caller, never on log text or a fixed sleep; a
process that exits or a wait that times out raises :class:`LaunchError` naming the process and
its log.

The process part needs no ROS; rclpy is imported only by what waits on topics.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
import os
from pathlib import Path
import select
import signal
import subprocess
import sys
import time
from typing import Any, Callable, Iterable, Protocol, Sequence

from debc_ros import contract
from debc_ros.core.params import ros_value

__all__ = ['Launch', 'LaunchError', 'namespace_args', 'Node', 'node_command', 'Process',
           'ros_value', 'start_node', 'START_ORDER', 'STARTUP_TIMEOUT', 'STOP_TIMEOUT']

STOP_TIMEOUT = 10.0      # s of wall clock a process gets to exit after its stop signal
STARTUP_TIMEOUT = 30.0   # s of wall clock for discovery and start-up, per wait
# The order that loses nothing; the steps of a launch (the plant alone, last).
START_ORDER = ('recorder', 'trajectory_generator', 'controller', 'plant_simulator')
_STEPS = (('recorder',), ('trajectory_generator', 'controller'), ('plant_simulator',))


class LaunchError(RuntimeError):
    """A process exited or a start-up wait timed out; the message names the process and log."""


def _environment(changes: dict[str, str | None] | None) -> dict[str, str] | None:
    """Give a child's environment: this one with changes (None unsets); None: inherit."""
    if changes is None:
        return None
    env = dict(os.environ)
    for name, value in changes.items():
        if value is None:
            env.pop(name, None)
        else:
            env[name] = str(value)
    return env


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


class Process:
    """
    One command in its own session and process group, its output in a log file.

    env: changes to this process's environment (a value of None unsets the variable).
    default_sigint: start the child with SIGINT at its default action even if this process
    ignores it (a shell's background job does, and Python then leaves it ignored).
    As a context manager, the group is killed on exit.
    """

    def __init__(self, argv: Sequence[str], log: Path | str, *, name: str | None = None,
                 env: dict[str, str | None] | None = None, cwd: Path | str | None = None,
                 stop_timeout: float = STOP_TIMEOUT, default_sigint: bool = False) -> None:
        self.argv = [str(a) for a in argv]
        self.log_path = Path(log)
        self.name = name or self.log_path.stem
        self.stop_timeout = stop_timeout
        self.returncode: int | None = None
        self.usage = None           # resource.struct_rusage of the finished process (wait4)
        self.forced = False         # stop() had to SIGKILL the group
        self.started = time.time()
        with open(self.log_path, 'w') as handle:
            self._popen = subprocess.Popen(
                self.argv, stdin=subprocess.DEVNULL, stdout=handle, stderr=subprocess.STDOUT,
                cwd=cwd, env=_environment(env), start_new_session=True,
                preexec_fn=_default_sigint if default_sigint else None)
        self.pid = self._popen.pid
        try:
            self._pidfd = os.pidfd_open(self.pid)
        except (AttributeError, OSError):
            self._pidfd = None

    def __repr__(self) -> str:
        return f'Process({self.name!r}, pid {self.pid}, returncode {self.returncode})'

    def __enter__(self) -> Process:
        return self

    def __exit__(self, *exc) -> None:
        self.kill()

    def _reap(self, options: int) -> bool:
        """Reap the child if it exited (wait4); tell whether it has."""
        if self.returncode is not None:
            return True
        try:
            pid, status, usage = os.wait4(self.pid, options)
        except ChildProcessError:   # reaped by someone else: no status known
            pid, status, usage = self.pid, 255 << 8, None
        if pid == 0:
            return False
        self.returncode = os.waitstatus_to_exitcode(status)
        self.usage = usage
        self._popen.returncode = self.returncode
        if self._pidfd is not None:
            os.close(self._pidfd)
            self._pidfd = None
        return True

    def alive(self) -> bool:
        """Tell whether the process runs (an exited one is reaped here)."""
        return not self._reap(os.WNOHANG)

    def send(self, signum: int) -> None:
        """Signal the whole process group, unless the process was reaped already."""
        if self.returncode is None:
            try:
                os.killpg(self.pid, signum)
            except ProcessLookupError:
                pass

    def wait(self, timeout: float | None = None) -> int:
        """Wait for the exit and give its code (-N: killed by signal N); TimeoutError if not."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while not self._reap(os.WNOHANG):
            left = 0.1 if deadline is None else min(0.1, deadline - time.monotonic())
            if left <= 0:
                msg = f'{self.name} still running after {timeout:g} s; see {self.log_path}'
                raise TimeoutError(msg)
            if self._pidfd is not None:
                select.select([self._pidfd], [], [], left)   # readable once it exited
            else:
                time.sleep(min(left, 0.01))
        return self.returncode

    def stop(self, signum: int = signal.SIGINT, timeout: float | None = None) -> int:
        """Signal the group and wait; SIGKILL the group if it did not exit (``forced``)."""
        if self.returncode is None:
            self.send(signum)
            try:
                self.wait(self.stop_timeout if timeout is None else timeout)
            except TimeoutError:
                self.forced = True
                self.kill()
        return self.returncode

    def kill(self) -> int:
        """SIGKILL the group and reap the process; give its exit code."""
        self.send(signal.SIGKILL)
        return self.wait()

    def log_text(self) -> str:
        try:
            return self.log_path.read_text(errors='replace')
        except OSError:
            return ''

    @property
    def peak_rss_mb(self) -> float:
        """Peak resident memory of the finished process (MB, wait4's ru_maxrss); NaN before."""
        return math.nan if self.usage is None else self.usage.ru_maxrss / 1e3

    @property
    def cpu_seconds(self) -> float:
        """User plus system CPU time of the finished process (s, from wait4); NaN before."""
        return math.nan if self.usage is None else self.usage.ru_utime + self.usage.ru_stime


def namespace_args(namespace: str) -> tuple[str, ...]:
    """Give the ROS arguments that start a node in a namespace ('' or '/': the root)."""
    ns = contract.normalize_namespace(namespace)
    return ('-r', f'__ns:={ns}') if ns else ()


def node_command(module: str, params: dict[str, Any] | None = None, namespace: str = '',
                 args: Sequence[str] = (), ros_args: Sequence[str] = (),
                 params_file: Path | str | None = None) -> list[str]:
    """``python -m debc_ros.nodes.<module> ARGS --ros-args ...``; module may be dotted."""
    target = module if '.' in module else f'debc_ros.nodes.{module}'
    command = [sys.executable, '-m', target, *args, '--ros-args', *namespace_args(namespace),
               *ros_args]
    if params_file is not None:
        command += ['--params-file', str(params_file)]
    for name, value in (params or {}).items():
        command += ['-p', f'{name}:={ros_value(value)}']
    return command


def start_node(module: str, params: dict[str, Any] | None, log_dir: Path | str,
               namespace: str = '', args: Sequence[str] = (), ros_args: Sequence[str] = (),
               env: dict[str, str | None] | None = None, log_name: str | None = None,
               params_file: Path | str | None = None, cwd: Path | str | None = None,
               name: str | None = None, stop_timeout: float = STOP_TIMEOUT) -> Process:
    """Start a node executable as a :class:`Process`, its log ``log_dir/<log_name>.log``."""
    short = module.rsplit('.', 1)[-1]
    log = Path(log_dir) / f'{log_name or short}.log'
    return Process(node_command(module, params, namespace, args, ros_args, params_file), log,
                   name=name or short, env=env, cwd=cwd, stop_timeout=stop_timeout)


@dataclass(frozen=True)
class Node:
    """
    One node of a launch: its module under debc_ros.nodes, parameters, arguments, log.

    params_file: a ``ros__parameters`` file (a Run's, core.run.Run.write_parameters); params
    add to it.
    """

    module: str
    params: dict[str, Any] = field(default_factory=dict)
    args: tuple[str, ...] = ()
    log_name: str | None = None
    params_file: Path | None = None


class Observer(Protocol):
    """The launching process's rclpy node, and how to let its callbacks run for a while."""

    node: Any

    def spin(self, seconds: float) -> None:
        """Run callbacks for seconds (or, when a thread spins the node, just let time pass)."""


class Launch:
    """
    A run's nodes started in the order that loses nothing, each step ready before the next.

    observer: an rclpy node of this process that follows the run (the experiment's monitor,
    a test's probe); its own subscriptions count as listeners the plant waits for. count_graph:
    the plant also waits for every other subscriber the observer's graph shows when it starts
    (processes that listen besides the launch, as in tests; only for a fresh observer, which
    sees no endpoints of killed processes, whose matching would never come). start:
    how a node is started (default :func:`start_node` with log_dir, env and cwd), given the
    Node and the namespace. The plant is given the contract's readiness parameters
    (``wait_for_subscribers``, in realtime ``wait_for_status_subscribers``, in lockstep
    :func:`contract.lockstep_plant_settings`); the caller's own values of these win. The
    recorder is told how many publishers to expect (``--wait-for``). Every launched node but the
    recorder gets the launch's ``mode``.
    """

    def __init__(self, observer: Observer, log_dir: Path | str | None = None,
                 mode: str = 'lockstep', namespace: str = '',
                 env: dict[str, str | None] | None = None, cwd: Path | str | None = None,
                 timeout: float = STARTUP_TIMEOUT,
                 start: Callable[[Node, str], Process] | None = None,
                 count_graph: bool = False) -> None:
        self.observer = observer
        self.count_graph = count_graph
        self.mode = mode
        self.namespace = contract.normalize_namespace(namespace)
        self.timeout = timeout
        self.processes: list[Process] = []
        self.modules: list[str] = []     # of every node started, in order
        self._log_dir, self._env, self._cwd = log_dir, env, cwd
        self._start = start or self._start_node
        self._recorder_matched = -1
        self._recorder_sub = None

    def _start_node(self, node: Node, namespace: str) -> Process:
        return start_node(node.module, node.params, self._log_dir, namespace, node.args,
                          env=self._env, log_name=node.log_name, cwd=self._cwd,
                          params_file=node.params_file)

    def topic(self, name: str) -> str:
        return contract.in_namespace(name, self.namespace)

    def __getitem__(self, name: str) -> Process:
        for process in self.processes:
            if process.name == name:
                return process
        raise KeyError(name)

    def __enter__(self) -> Launch:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    # Starting.

    def start(self, nodes: Iterable[Node],
              ready: Sequence[tuple[Callable[[], Any], str]] = ()) -> None:
        """
        Start nodes step by step (START_ORDER) and wait until each step is ready.

        ready: (condition, what) pairs of the caller, waited for before the plant starts.
        """
        chosen = {node.module: node for node in nodes}
        unknown = set(chosen) - set(START_ORDER)
        if unknown:
            msg = f'cannot launch {sorted(unknown)}: a run consists of {", ".join(START_ORDER)}'
            raise ValueError(msg)
        planned = tuple(m for m in START_ORDER if m in chosen)
        for step in _STEPS:
            step_nodes = [chosen[m] for m in step if m in chosen]
            if not step_nodes:
                continue
            if step == ('plant_simulator',):
                for condition, what in ready:
                    self.wait_for(condition, self.timeout, what)
            for node in step_nodes:
                self.add(self._configured(node, planned))
            self.wait_subscribed(step_nodes)
            if 'trajectory_generator' in step and 'recorder' in self.modules:
                expected = contract.publishers(contract.RUN_TOPICS, self.modules)
                self.wait_for(lambda: self._recorder_matched >= expected, self.timeout,
                              f'the recorder to match {expected} publishers')
        self._drop_recorder_status()

    def _configured(self, node: Node, planned: Sequence[str]) -> Node:
        """Give the node with the launch's mode and the contract's readiness settings."""
        params = dict(node.params)
        args = node.args
        if node.module != 'recorder':
            params = {'mode': self.mode, **params}
        if node.module == 'recorder':
            # What must be matched before the plant starts: the publishers started before it.
            early = [m for m in planned if m != 'plant_simulator']
            args = (*args, '--wait-for', str(contract.publishers(contract.RUN_TOPICS, early)))
            self._watch_recorder()
        elif node.module == 'plant_simulator':
            states = self.listeners(contract.JOINT_STATES, planned)
            if self.mode == 'lockstep':
                ready = contract.lockstep_plant_settings(states, 'recorder' in planned)
            else:
                ready = {'wait_for_subscribers': states,
                         'wait_for_status_subscribers': self.listeners(contract.PLANT_STATUS,
                                                                       planned)}
            params = {**ready, **params}
        return Node(node.module, params, args, node.log_name, node.params_file)

    def listeners(self, topic: str, nodes: Sequence[str]) -> int:
        """Subscriptions of a topic that a plant of these nodes waits for: theirs + observer's."""
        count = (len(contract.subscribers(topic, nodes, self.mode))
                 + self.observer_subscriptions(topic))
        if self.count_graph:
            count = max(count, self.observer.node.count_subscribers(self.topic(topic)))
        return count

    def observer_subscriptions(self, topic: str) -> int:
        name = self.topic(topic)
        return sum(1 for s in self.observer.node.subscriptions
                   if s.topic_name == name and s is not self._recorder_sub)

    def add(self, node: Node) -> Process:
        """Start one node now (a restart too), as the launch starts them."""
        process = self._start(node, self.namespace)
        self.processes.append(process)
        self.modules.append(node.module)
        return process

    def wait_subscribed(self, nodes: Sequence[Node]) -> None:
        """Wait until the graph shows every subscription the contract gives these nodes."""
        modules = [n.module for n in nodes]
        started = [m for m in START_ORDER if m in self.modules]
        graph = self.observer.node
        for topic in contract.SUBSCRIBED_BY:
            if not contract.subscribers(topic, modules, self.mode):
                continue
            expected = (len(contract.subscribers(topic, started, self.mode))
                        + self.observer_subscriptions(topic)
                        + (self._recorder_sub is not None and topic == contract.RECORDER_STATUS))
            name = self.topic(topic)
            self.wait_for(lambda: graph.count_subscribers(name) >= expected, self.timeout,
                          f'{expected} subscriber(s) of {name} ({", ".join(modules)} started)')

    def _watch_recorder(self) -> None:
        from std_msgs.msg import Float64MultiArray

        def on_status(msg) -> None:
            dims = [(d.label, d.size, d.stride) for d in msg.layout.dim]
            try:
                values = contract.labelled_values(dims, msg.layout.data_offset, msg.data)
            except contract.LayoutError:
                return
            self._recorder_matched = int(values.get('matched', -1))

        if self._recorder_sub is None:
            self._recorder_sub = self.observer.node.create_subscription(
                Float64MultiArray, self.topic(contract.RECORDER_STATUS), on_status, 10)

    def _drop_recorder_status(self) -> None:
        if self._recorder_sub is not None:
            self.observer.node.destroy_subscription(self._recorder_sub)
            self._recorder_sub = None

    # Watching.

    def check(self, processes: Iterable[Process] | None = None, what: str = '') -> None:
        """Raise LaunchError if one of the processes (default: all) exited."""
        for p in self.processes if processes is None else processes:
            if not p.alive():
                during = f' while waiting for {what}' if what else ''
                msg = f'{p.name} exited with status {p.returncode}{during}; see {p.log_path}'
                raise LaunchError(msg)

    def wait_for(self, condition: Callable[[], Any], timeout: float, what: str,
                 processes: Iterable[Process] | None = None) -> None:
        """Spin the observer until condition holds; LaunchError on an exit or the timeout."""
        watched = list(self.processes if processes is None else processes)
        deadline = time.monotonic() + timeout
        while not condition():
            self.check(watched, what)
            if time.monotonic() > deadline:
                logs = ', '.join(f'{p.name}: {p.log_path}' for p in watched[-2:])
                msg = (f'timed out after {timeout:g} s waiting for {what}'
                       + (f' (logs of the last started: {logs})' if logs else ''))
                raise LaunchError(msg)
            self.observer.spin(0.02)

    # Stopping.

    def kill(self, name: str) -> Process:
        """SIGKILL one node (an outage) and forget it; give its process."""
        process = self[name]
        process.kill()
        index = self.processes.index(process)
        del self.processes[index], self.modules[index]
        return process

    def stop(self, names: Sequence[str] | None = None, timeout: float | None = None) -> None:
        """
        SIGINT the nodes (default all) in reverse start order, the recorder last.

        Each gets timeout s (default its stop_timeout) to exit, then its group is SIGKILLed.
        """
        chosen = [p for p in self.processes if names is None or p.name in names]
        for p in reversed(chosen):
            if p.name != 'recorder':
                p.stop(timeout=timeout)
        for p in chosen:
            if p.name == 'recorder':
                p.stop(timeout=timeout)
        self._drop_recorder_status()
