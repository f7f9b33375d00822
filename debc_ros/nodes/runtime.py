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
The ``main`` of every executable: Jazzy's idiom, ``--help``, the executor, clean exits.

SIGINT and SIGTERM only set a flag that the spin loop checks between callbacks, so the callback
in progress completes (rclpy's own handlers raise KeyboardInterrupt inside it, and the
EventsExecutor then logs a fatal error); the node's ``finish`` then runs (the recorder closes its
bag there), the node is destroyed and the process exits with status 0. KeyboardInterrupt and
ExternalShutdownException are still a normal exit. A node that cannot start (an invalid
parameter, or one of its ``EXPECTED_ERRORS`` such as an unreadable bag) exits with status 2 and
one line on stderr.

Before rclpy.init, Fast DDS is pointed at this package's profile (fastdds.xml: UDPv4 only, so
that a ROS tool joining the graph can never stall a node in a shared-memory health check, and
faster discovery of a node that starts late) unless the user gave one; under localhost-only
discovery with rmw's localhost discovery written into it (default_dds_profile).

Tools with a command line of their own (recorder, replay) pass ``cli``: it turns their
arguments into parameter overrides, so every value still goes through the node's schema.
"""

from __future__ import annotations

import gc
import hashlib
import json
import os
from pathlib import Path
import signal
import struct
import sys
import tempfile
import time
from typing import Any, Callable, Sequence

from debc_ros.core.params import ParameterError
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

__all__ = ['SetupNode', 'CPU_DMA_LATENCY', 'EXIT_BAD_PARAMETER', 'FASTDDS_PROFILE', 'StopFlag',
           'aligned_start_ns', 'dds_profile_text', 'default_dds_profile', 'hold_wakeup_latency',
           'make_executor', 'run', 'set_cpu_affinity', 'set_realtime_priority', 'spin',
           'split_ros_args', 'wall_clock', 'wants_help']

EXIT_BAD_PARAMETER = 2
# aligned_start_ns spins this last stretch (ns) instead of sleeping.
_SPIN_NS = 300_000
# Upper bound (s) of one EventsExecutor wait, so that shutdown is noticed.
SPIN_TIMEOUT = 0.1
# Fast DDS over UDPv4 only, with faster discovery (the file says why).
FASTDDS_PROFILE = Path(__file__).with_name('fastdds.xml')
_FASTDDS_NS = 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'
# Where Fast DDS 2.14 (Jazzy) looks for a profile; a user's choice is never overridden.
_PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
_PROFILE_IN_CWD = 'DEFAULT_FASTRTPS_PROFILES.xml'
# Names the profile default_dds_profile chose: inherited by a child process (the experiment's
# nodes), it is this package's choice, not the user's, and the child makes its own; and, when it
# changed the discovery range rcl reads, the values it replaced (JSON), which the child restores.
_OWN_PROFILE_VARIABLE = 'DEBC_ROS_FASTDDS_PROFILE'
_OWN_RANGE_VARIABLE = 'DEBC_ROS_DISCOVERY_RANGE'
_RANGE_VARIABLES = ('ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_LOCALHOST_ONLY')
# rmw_fastrtps's LOCALHOST discovery reaches this many participants at each initial peer.
_LOCALHOST_PEER_RANGE = 32
# The kernel's PM QoS interface for the CPUs' wake-up latency: a request holds while the file
# stays open, for every CPU (Documentation/power/pm_qos_interface.rst).
CPU_DMA_LATENCY = Path('/dev/cpu_dma_latency')


class SetupNode(Node):
    """
    A node built by ``_setup``, destroyed again if that raises.

    A node left half-built would keep its name and services in the graph. :func:`run` drives
    it with :meth:`main_loop` and ends with :meth:`finish`; both may be overridden.
    """

    #: Exceptions that mean "cannot run" (exit 2 with their message), besides ParameterError.
    EXPECTED_ERRORS: tuple[type[BaseException], ...] = ()

    def __init__(self, node_name: str, **node_options) -> None:
        super().__init__(node_name, **node_options)
        try:
            self._setup()
        except BaseException:
            self.destroy_node()
            raise

    def _setup(self) -> None:
        raise NotImplementedError

    def main_loop(self, executor: Executor, stop: 'StopFlag') -> None:
        """Run callbacks until stopped."""
        spin(executor, stop)

    def finish(self, executor: Executor, stopped: bool) -> None:
        """Last work before the node is destroyed; stopped tells a signal ended the run."""


def wants_help(argv: Sequence[str], flags: Sequence[str] = ('--help', '-h')) -> bool:
    """Tell whether one of flags comes before any --ros-args section."""
    for arg in argv:
        if arg == '--ros-args':
            return False
        if arg in flags:
            return True
    return False


def make_executor(kind: str) -> Executor:
    """
    'events' (rclpy.experimental.EventsExecutor) or 'single' (SingleThreadedExecutor).

    Spin the result with :func:`spin`, not ``executor.spin()``: see there.
    """
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    if kind == 'single':
        return SingleThreadedExecutor()
    msg = f'unknown executor {kind!r}; known: events, single'
    raise ValueError(msg)


class StopFlag:
    """Set by SIGINT or SIGTERM; the spin loop ends at the next check."""

    def __init__(self) -> None:
        self.raised = False

    def __call__(self, signum: int, frame) -> None:
        self.raised = True

    def __bool__(self) -> bool:
        return self.raised

    def install(self) -> None:
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, self)


def spin(executor: Executor, stop: StopFlag) -> None:
    """
    Run callbacks until stop is raised or the context shuts down.

    rclpy 7.1's EventsExecutor.spin() runs no callback at all, busy-loops and ignores shutdown.
    Its ``spin_until_future_complete`` with a finite timeout works and stays in C++ between
    callbacks (a few percent faster than looping ``spin_once``); the future never completes, so
    each call returns after SPIN_TIMEOUT and the flag is checked. Each call keeps about 32 bytes
    in rclpy 7.1 (RSS +1 MB per 30,000 calls, with a new future or the same one; ``spin_once``
    keeps nothing): about 1 MB an hour per process at this timeout.
    """
    if isinstance(executor, SingleThreadedExecutor):
        while not stop.raised and rclpy.ok():
            executor.spin_once(timeout_sec=SPIN_TIMEOUT)
        return
    never = Future()
    while not stop.raised and rclpy.ok():
        executor.spin_until_future_complete(never, timeout_sec=SPIN_TIMEOUT)


def set_realtime_priority(priority: int) -> str | None:
    """
    Put every thread of this process under SCHED_FIFO at priority; return an error or None.

    Threads that exist (the DDS threads, the executor's) are changed one by one through
    /proc/self/task; threads started later inherit the policy of the thread that starts them.
    """
    param = os.sched_param(priority)
    try:
        for tid in os.listdir('/proc/self/task'):
            os.sched_setscheduler(int(tid), os.SCHED_FIFO, param)
    except (OSError, AttributeError) as error:
        return f'{type(error).__name__}: {error}'
    return None


def hold_wakeup_latency(microseconds: int, device: Path = CPU_DMA_LATENCY
                        ) -> tuple[int | None, str | None]:
    """
    Ask that every CPU wakes from idle within microseconds; return (descriptor, error).

    The request lasts while the descriptor is open, and ends with the process however it
    ends. 0 keeps idle CPUs in the polling state: on a virtual machine whose halted CPUs are
    woken through the host, a one-byte pipe round trip between two CPUs took 8 us instead of
    56-67 (docs/nodes.md).
    """
    try:
        fd = os.open(device, os.O_WRONLY)
    except OSError as error:
        return None, f'{type(error).__name__}: {error}'
    try:
        os.write(fd, struct.pack('=i', microseconds))
    except OSError as error:
        os.close(fd)
        return None, f'{type(error).__name__}: {error}'
    return fd, None


def set_cpu_affinity(cpus: Sequence[float]) -> str | None:
    """
    Restrict every thread of this process to cpus; return an error or None.

    cpus index the CPUs the process may use now, in order; -1 is the last of them.
    """
    allowed = sorted(os.sched_getaffinity(0))
    try:
        wanted = {allowed[int(c)] for c in cpus}
    except IndexError:
        return f'IndexError: {list(cpus)} outside the {len(allowed)} usable CPU(s) {allowed}'
    try:
        for tid in os.listdir('/proc/self/task'):
            os.sched_setaffinity(int(tid), wanted)
    except (OSError, ValueError) as error:
        return f'{type(error).__name__}: {error}'
    return None


def wall_clock() -> Clock:
    """
    Give the system clock, whatever use_sim_time says.

    Realtime ticks and stamps, and every housekeeping timer, run on it: a node that uses
    simulated time for its own clock must still tick when /clock is slow or absent.
    """
    return Clock(clock_type=ClockType.SYSTEM_TIME)


def aligned_start_ns(period_ns: int, phase_ns: int = 0) -> int:
    """
    Return at ``phase_ns`` past a multiple of ``period_ns`` of the system clock, or soon after.

    rcl timers keep the phase of their creation time, so a node that creates its timer right
    after this call ticks on the grid of the system clock at that phase. A sleep on a loaded
    machine can wake hundreds of us late, so the last stretch is spun, and an instant missed by
    more than a twentieth of the period is given up for the next one. Returns the instant, in ns.
    """
    while True:
        now = time.time_ns()
        target = (now - phase_ns) // period_ns * period_ns + period_ns + phase_ns
        if target - now > _SPIN_NS:
            time.sleep((target - now - _SPIN_NS) / 1e9)
        while (now := time.time_ns()) < target:
            pass
        if now - target <= period_ns // 20:
            return target


def dds_profile_text(static_peers: Sequence[str] = ()) -> str:
    """
    Give FASTDDS_PROFILE with rmw's localhost-only discovery written out, for LOCALHOST.

    Under ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST rmw_fastrtps (Jazzy) adds a shared-memory
    transport of its own whatever the profile says. A node run at SYSTEM_DEFAULT with this text
    discovers exactly as rmw's LOCALHOST does (no multicast, one unicast metatraffic locator,
    127.0.0.1 and static_peers as initial peers, 32 participants per peer), over UDP alone.
    """
    import xml.etree.ElementTree as ET
    ET.register_namespace('', _FASTDDS_NS)
    ns = {'p': _FASTDDS_NS}

    def element(parent, tag: str, text: str | None = None):
        child = ET.SubElement(parent, f'{{{_FASTDDS_NS}}}{tag}')
        child.text = text
        return child

    root = ET.parse(FASTDDS_PROFILE).getroot()
    root.insert(0, ET.Comment(f' {FASTDDS_PROFILE.name} as debc_ros loads it under LOCALHOST '
                              '(runtime.dds_profile_text) '))
    (udp,) = [d for d in root.iterfind('p:transport_descriptors/p:transport_descriptor', ns)
              if d.findtext('p:type', namespaces=ns) == 'UDPv4']
    element(udp, 'maxInitialPeersRange', str(_LOCALHOST_PEER_RANGE))
    builtin = root.find('p:participant/p:rtps/p:builtin', ns)
    peers = element(builtin, 'initialPeersList')
    for address in ('127.0.0.1', *static_peers):
        element(element(element(peers, 'locator'), 'udpv4'), 'address', address)
    element(element(element(builtin, 'metatrafficUnicastLocatorList'), 'locator'), 'udpv4')
    return ET.tostring(root, encoding='unicode', xml_declaration=True)


def default_dds_profile(environ: dict | None = None) -> str | None:
    """
    Point Fast DDS at this package's profile unless one is already given; return the path set.

    Called before rclpy.init, when Fast DDS reads its profiles and rcl the discovery range.
    Nothing changes under another RMW, with either profile variable set (to anything), or with a
    DEFAULT_FASTRTPS_PROFILES.xml in the working directory, which Fast DDS would load by itself.
    FASTDDS_PROFILE itself, except under localhost-only discovery: there dds_profile_text,
    written once per content to a file in the temporary directory, and the range this process
    hands rmw becomes SYSTEM_DEFAULT (the profile keeps discovery on localhost). A choice made
    in a parent process is undone first, its range restored, and this process makes its own.
    """
    environ = os.environ if environ is None else environ
    if not (environ.get('RMW_IMPLEMENTATION') or 'rmw_fastrtps_cpp').startswith('rmw_fastrtps'):
        return None
    inherited = environ.get(_OWN_PROFILE_VARIABLE)
    if inherited is not None and environ.get('FASTRTPS_DEFAULT_PROFILES_FILE') == inherited:
        for name, value in json.loads(environ.get(_OWN_RANGE_VARIABLE) or '{}').items():
            if value is None:
                environ.pop(name, None)
            else:
                environ[name] = value
        for name in ('FASTRTPS_DEFAULT_PROFILES_FILE', _OWN_PROFILE_VARIABLE,
                     _OWN_RANGE_VARIABLE):
            environ.pop(name, None)
    if any(name in environ for name in _PROFILE_VARIABLES) or Path(_PROFILE_IN_CWD).exists():
        return None
    localhost = environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '').upper() == 'LOCALHOST' or \
        environ.get('ROS_LOCALHOST_ONLY') == '1'
    path = FASTDDS_PROFILE
    if localhost:
        peers = [p.strip() for p in environ.get('ROS_STATIC_PEERS', '').split(';') if p.strip()]
        text = dds_profile_text(peers)
        digest = hashlib.sha256(text.encode()).hexdigest()[:16]
        path = Path(tempfile.gettempdir()) / f'debc_ros-{os.getuid()}' / f'fastdds-{digest}.xml'
        try:
            if not path.exists():
                path.parent.mkdir(parents=True, exist_ok=True)
                # Written whole, then renamed: a node starting at the same time reads all or none.
                part = path.with_name(f'{path.name}.{os.getpid()}')
                part.write_text(text)
                os.replace(part, path)
        except OSError:
            return None     # no writable temporary directory: Fast DDS's own defaults
        environ[_OWN_RANGE_VARIABLE] = json.dumps({name: environ.get(name)
                                                   for name in _RANGE_VARIABLES})
        environ.pop('ROS_LOCALHOST_ONLY', None)
        environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SYSTEM_DEFAULT'
    environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = environ[_OWN_PROFILE_VARIABLE] = str(path)
    return environ['FASTRTPS_DEFAULT_PROFILES_FILE']


def split_ros_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """
    Split ``argv`` into this program's arguments and the ``--ros-args`` part (with argv[0]).

    Unlike rclpy's remove_ros_args this keeps ``OLD:=NEW`` values of our own options, which rcl
    would otherwise take for (deprecated) remapping rules.
    """
    own: list[str] = []
    ros: list[str] = argv[:1]
    in_ros = False
    for token in argv[1:]:
        if token == '--ros-args':
            in_ros = True
            ros.append(token)
        elif in_ros and token == '--':
            in_ros = False
            ros.append(token)
        elif in_ros:
            ros.append(token)
        else:
            own.append(token)
    return own, ros


def _parameter(node: Node, name: str, default: Any) -> Any:
    return node.get_parameter(name).value if node.has_parameter(name) else default


def _apply_scheduling(node: SetupNode) -> int | None:
    """
    Apply the node's wakeup latency, priority and CPU affinity; say what was applied.

    Give the held /dev/cpu_dma_latency request (to close at exit), if any.
    """
    latency_request = None
    realtime = _parameter(node, 'mode', '') == 'realtime'
    latency = _parameter(node, 'cpu_wakeup_latency', -1)
    if latency >= 0 and realtime:
        latency_request, error = hold_wakeup_latency(latency)
        if error:
            node.get_logger().warning(f'cpu_wakeup_latency {latency} not applied ({error}); '
                                      'the kernel chooses how deep idle CPUs sleep')
        else:
            node.get_logger().info(f'every CPU wakes within {latency} us while this node '
                                   f'runs ({CPU_DMA_LATENCY})')
    priority = _parameter(node, 'realtime_priority', 0)
    if priority and realtime:
        error = set_realtime_priority(priority)
        if error:
            node.get_logger().warning(f'realtime_priority {priority} not applied ({error}); '
                                      'running at normal priority')
        else:
            node.get_logger().info(f'every thread runs SCHED_FIFO at priority {priority}')
    cpus = _parameter(node, 'cpu_affinity', [])
    if cpus:
        error = set_cpu_affinity(cpus)
        node.get_logger().info(f'cpu_affinity {cpus} not applied: {error}' if error else
                               f'every thread runs on CPU(s) '
                               f'{sorted(os.sched_getaffinity(0))}')
    return latency_request


def run(node_class: Callable[..., SetupNode], help_text: str,
        args: Sequence[str] | None = None, config: Callable[[], str] | None = None,
        cli: Callable[[list[str]], list[Parameter]] | None = None) -> int:
    """
    Build the node and run it until shutdown; return the process exit status.

    ``--help`` prints help_text; ``--print-config`` prints config(), a parameter file of the
    defaults. Neither starts ROS. With ``cli`` the program's own arguments (before
    ``--ros-args``) become parameter overrides; it handles ``--help`` itself.
    """
    argv = sys.argv if args is None else ['', *args]
    overrides: list[Parameter] = []
    if cli is not None:
        own, ros_args = split_ros_args(list(argv))
        overrides = cli(own)
    else:
        own, ros_args = argv[1:], list(argv)
        if wants_help(own):
            print(help_text)
            return 0
        if config is not None and wants_help(own, ('--print-config',)):
            print(config(), end='')
            return 0
        ros_args = None if args is None else list(args)
    expected = getattr(node_class, 'EXPECTED_ERRORS', ())
    default_dds_profile()
    rclpy.init(args=ros_args, signal_handler_options=SignalHandlerOptions.NO)
    stop = StopFlag()
    stop.install()
    node = executor = None
    latency_request = None
    code = 0
    try:
        node = node_class(parameter_overrides=overrides) if overrides else node_class()
        executor = make_executor(_parameter(node, 'executor', 'events'))
        executor.add_node(node)
        # Everything built so far (numpy, scipy, rclpy, the node) lives as long as the process:
        # keep the collector from walking it again, which costs tens of ms at a 1 kHz rate.
        gc.collect()
        gc.freeze()
        latency_request = _apply_scheduling(node)
        node.main_loop(executor, stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ParameterError as error:
        print(f'invalid parameter: {error}', file=sys.stderr)
        code = EXIT_BAD_PARAMETER
    except expected as error:
        print(f'error: {error}', file=sys.stderr)
        code = EXIT_BAD_PARAMETER
    finally:
        # A second signal during the last work must not cut it short.
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, signal.SIG_IGN)
        if node is not None:
            try:
                node.finish(executor, bool(stop))
            except expected as error:
                print(f'error: {error}', file=sys.stderr)
                code = EXIT_BAD_PARAMETER
            node.destroy_node()
        rclpy.try_shutdown()
        if latency_request is not None:
            os.close(latency_request)
    return code
