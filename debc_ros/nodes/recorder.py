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
Record a run's topics into a rosbag2 MCAP bag, as ``ros2 bag record`` would.

Messages are taken as wire bytes (``raw=True``) and written with the node clock's time, so with
``use_sim_time`` a lockstep run is recorded in simulated time. SIGINT and SIGTERM only set a
flag: the recorder then takes what its subscriptions already hold, closes the bag and writes
metadata.yaml. A chunk is flushed every ``flush_period`` s, so even SIGKILL loses at most that.

Subscriptions are reliable, volatile, keep-last ``qos_depth`` (1000 by default: one second of
a 1 kHz topic buffered while the recorder is busy, e.g. compressing a chunk). A publisher that
offers only best effort is detected through the incompatible-QoS event and the subscription is
recreated as best effort. The contract's latched topics are subscribed transient local: their
one message may have been sent before the recorder joined.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from datetime import datetime
import importlib
import sys
import time
from typing import Any

from debc_ros.bag.errors import BagError
from debc_ros.bag.writer import COMPRESSIONS, DEFAULT_CHUNK_SIZE, Writer
from debc_ros.contract import (CLOCK, in_namespace, LATCHED_TOPICS, normalize_namespace,
                               RECORDER_STATUS, relative, RUN_TOPICS)
from debc_ros.contract import TYPES as CONTRACT_TYPES
from debc_ros.core.params import ParameterError, ParamSpec
from debc_ros.nodes.runtime import run, SetupNode, SPIN_TIMEOUT, split_ros_args
from debc_ros.nodes.schema import BESIDE_LOOP, EXECUTOR, NodeParameters
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import QoSSubscriptionMatchedInfo, SubscriptionEventCallbacks
from rclpy.parameter import Parameter
from rclpy.qos import (
    QoSDurabilityPolicy,
    QoSHistoryPolicy,
    QoSPolicyKind,
    QoSProfile,
    QoSReliabilityPolicy,
)
from rclpy.task import Future
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability
from rosbags.interfaces import QosTime
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

__all__ = ['RECORDER_PARAMETERS', 'Recorder', 'main', 'message_class', 'qos_from_profile']

_NS = 1_000_000_000


def message_class(msgtype: str) -> type:
    """Import a message class from ``pkg/msg/Name``."""
    try:
        package, kind, name = msgtype.split('/')
        return getattr(importlib.import_module(f'{package}.{kind}'), name)
    except (ValueError, ImportError, AttributeError):
        msg = f'message type {msgtype} is not available in this environment'
        raise BagError(msg) from None


def _qos_time(duration: Any) -> QosTime:
    sec, nsec = divmod(int(duration.nanoseconds), _NS)
    return QosTime(sec, nsec)


def qos_from_profile(profile: QoSProfile) -> Qos:
    """Convert an rclpy profile (as discovery reports it) to rosbags' form for metadata."""
    return Qos(
        QosHistory(int(profile.history)),
        int(profile.depth),
        QosReliability(int(profile.reliability)),
        QosDurability(int(profile.durability)),
        _qos_time(profile.deadline),
        _qos_time(profile.lifespan),
        QosLiveliness(int(profile.liveliness)),
        _qos_time(profile.liveliness_lease_duration),
        bool(profile.avoid_ros_namespace_conventions),
    )


# s of steady time between two ~/status messages.
STATUS_PERIOD = 0.05


@dataclass
class _Topic:
    """Per-topic recording state."""

    name: str
    msgtype: str
    reliability: QoSReliabilityPolicy = QoSReliabilityPolicy.RELIABLE
    subscription: Any = None
    connection: Any = None
    count: int = 0
    matched: int = 0
    publishers: dict[str, Qos] = field(default_factory=dict)
    logged: set[str] = field(default_factory=set)
    downgrade: bool = False
    latched: bool = False


RECORDER_PARAMETERS = (
    ParamSpec('output', '', 'bag directory to create (must not exist); empty: '
              'runs/run_<date>_<time>', read_only=True),
    ParamSpec('topics', list(RUN_TOPICS), 'topics to record', read_only=True, of=str),
    ParamSpec('namespaces', [], "record the contract's topics of each of these namespaces (loops "
              "side by side, one bag); empty: the recorder's own namespace", read_only=True,
              of=str),
    ParamSpec('compression', 'none', 'MCAP compression', read_only=True, choices=COMPRESSIONS),
    ParamSpec('chunk_size', DEFAULT_CHUNK_SIZE, 'MCAP chunk bound (bytes)', 1024, 1 << 30,
              read_only=True),
    ParamSpec('max_bag_size', 0, 'split the bag into files of about this many bytes (ended at '
              'the first chunk past it, rosbag2 naming <bag>_<n>.mcap); 0: one file', 0,
              1 << 50, read_only=True),
    ParamSpec('max_bag_duration', 0.0, 'split the bag into files of this many seconds of '
              'receive time; 0: no limit', 0.0, 1.0e9, read_only=True),
    ParamSpec('flush_period', 1.0, 'close a chunk at least this often (s): what SIGKILL can '
              'lose at most', 0.01, 3600.0, read_only=True),
    ParamSpec('qos_depth', 1000, 'keep-last depth of each subscription', 1, 1000000,
              read_only=True),
    ParamSpec('wait_for', 0, 'publishers to expect; ~/status reports matched ones, and a '
              'warning comes if they are not matched in time', 0, 10000, read_only=True),
    ParamSpec('wait_timeout', 10.0, 'time to wait for wait_for publishers (s)', 0.0, 3600.0,
              read_only=True),
    ParamSpec('discovery_period', 0.5, 'graph poll period for topics of unknown type (s)',
              0.01, 60.0, read_only=True),
    ParamSpec('duration', 0.0, 'stop after this long (s, wall clock); 0: until SIGINT/SIGTERM',
              0.0, 1.0e9, read_only=True),
)


class Recorder(SetupNode):
    """Subscribes to the run's topics and writes every message to one bag."""

    EXPECTED_ERRORS = (BagError,)

    def __init__(self, **node_options: Any) -> None:
        super().__init__('recorder', **node_options)

    def _setup(self) -> None:
        self.params = NodeParameters(self)
        p = self.params.declare((EXECUTOR, BESIDE_LOOP, *RECORDER_PARAMETERS))
        self.params.install()
        output = p['output'] or f'runs/run_{datetime.now().strftime("%Y%m%d_%H%M%S")}'
        # Contract topics resolve in the recorder's namespace, as the nodes' do (-r __ns:=/a
        # records the loop of /a); other names are taken as given, relative ones resolved too.
        loops = [normalize_namespace(ns) for ns in p['namespaces']]
        if len(set(loops)) != len(loops):
            raise ParameterError(f'namespaces must differ, got {p["namespaces"]}')
        wanted = [(in_namespace(name, ns) if loops and name in CONTRACT_TYPES else
                   self.resolve_topic_name(relative(name) if name in CONTRACT_TYPES else name),
                   CONTRACT_TYPES.get(name), name in LATCHED_TOPICS)
                  for ns in (loops or [None]) for name in p['topics']]
        wanted = list({name: (name, *rest) for name, *rest in wanted}.values())
        self._topics_wanted = [name for name, _, _ in wanted]
        self._depth = p['qos_depth']
        self._wait_for = p['wait_for']
        self._wait_deadline = time.monotonic() + p['wait_timeout']
        self._writer = Writer(output, compression=p['compression'], chunk_size=p['chunk_size'],
                              max_file_size=p['max_bag_size'],
                              max_file_duration=p['max_bag_duration'])
        self._writer.open()
        self.output = self._writer.path
        self._now = self.get_clock().now
        self._zero_time_warned = False
        self.received = 0
        self._ready_logged = self._wait_for <= 0
        self._topics: dict[str, _Topic] = {}
        for name, msgtype, latched in wanted:
            if msgtype is not None:
                self._subscribe(_Topic(name, msgtype, latched=latched))
        # Housekeeping runs on the steady clock: simulated time may stand still or not exist yet.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(p['flush_period'], self._on_flush, clock=steady)
        self.create_timer(p['discovery_period'], self._on_discover, clock=steady)
        # ~/status: messages written so far, in total and per topic, and the publishers
        # matched, so that whoever starts or stops a run can wait for the recorder.
        # In every namespace recorded: a lockstep plant there paces itself by it.
        self._status_pubs = [self.create_publisher(Float64MultiArray, name, 10) for name in
                             ([in_namespace(RECORDER_STATUS, ns) for ns in loops]
                              or [relative(RECORDER_STATUS)])]
        self.create_timer(STATUS_PERIOD, self._publish_status, clock=steady)
        self.get_logger().info(
            f'recording to {self.output}: {", ".join(self._topics_wanted)}'
            + (f' (waiting for {self._wait_for} publishers)' if self._wait_for > 0 else ''))

    def main_loop(self, executor: Any, stop: Any) -> None:
        """Record until stopped or for ``duration`` s."""
        duration = self.params['duration']
        end = time.monotonic() + duration if duration > 0 else float('inf')
        never = Future()
        while not stop and rclpy.ok() and time.monotonic() < end:
            executor.spin_until_future_complete(never, timeout_sec=min(
                SPIN_TIMEOUT, max(0.0, end - time.monotonic())))

    def finish(self, executor: Any, stopped: bool) -> None:
        """Take what the subscriptions still hold, then close the bag."""
        if rclpy.ok():
            self.drain(executor)
        self.close_bag()

    def _publish_status(self) -> None:
        names = ['received', 'matched', *self._topics]
        values = [float(self.received), float(self.matched_publishers()),
                  *(float(t.count) for t in self._topics.values())]
        msg = Float64MultiArray()
        msg.layout.dim = [MultiArrayDimension(label=','.join(names), size=len(values),
                                              stride=len(values))]
        msg.layout.data_offset = 1
        msg.data = [self._now().nanoseconds / 1e9, *values]
        for publisher in self._status_pubs:
            publisher.publish(msg)

    def _subscribe(self, topic: _Topic) -> None:
        """Create (or recreate) the raw subscription of one topic."""
        if topic.subscription is not None:
            self.destroy_subscription(topic.subscription)
        qos = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=self._depth,
                         reliability=topic.reliability,
                         durability=QoSDurabilityPolicy.TRANSIENT_LOCAL if topic.latched else
                         QoSDurabilityPolicy.VOLATILE)
        events = SubscriptionEventCallbacks(
            matched=lambda info, t=topic: self._on_matched(t, info),
            incompatible_qos=lambda info, t=topic: self._on_incompatible(t, info))
        topic.subscription = self.create_subscription(
            message_class(topic.msgtype), topic.name, self._callback(topic), qos,
            event_callbacks=events, raw=True)
        self._topics[topic.name] = topic

    def _callback(self, topic: _Topic) -> Any:
        writer = self._writer
        now = self._now

        def on_message(data: bytes) -> None:
            stamp = now().nanoseconds
            if topic.connection is None:
                self._add_connection(topic)
            if stamp == 0 and not self._zero_time_warned:
                self._zero_time_warned = True
                self.get_logger().warning('node clock reads 0 (use_sim_time without /clock)')
            writer.write(topic.connection, stamp, data)
            topic.count += 1
            self.received += 1

        return on_message

    def _add_connection(self, topic: _Topic) -> None:
        """Add the topic to the bag at its first message, with its publishers' offers."""
        type_hash = self._refresh_publishers(topic)
        topic.connection = self._writer.add_topic(
            topic.name, topic.msgtype, offered_qos_profiles=list(topic.publishers.values()),
            type_hash=type_hash)

    def _refresh_publishers(self, topic: _Topic) -> str | None:
        """Collect offered QoS of the topic's publishers and log new ones; return a type hash."""
        type_hash = None
        for info in self.get_publishers_info_by_topic(topic.name):
            if info.topic_type.replace('/msg/', '/') != topic.msgtype.replace('/msg/', '/'):
                continue
            text = str(info.topic_type_hash)
            if text.startswith('RIHS01_'):
                type_hash = text
            gid = bytes(info.endpoint_gid).hex()
            if gid not in topic.publishers:
                topic.publishers[gid] = qos_from_profile(info.qos_profile)
            # Discovery may report the endpoint before its node's name; log once it is known.
            if gid not in topic.logged and not info.node_name.startswith('_NODE_NAME_UNKNOWN'):
                topic.logged.add(gid)
                qos = topic.publishers[gid]
                node = f'{info.node_namespace.rstrip("/")}/{info.node_name}'
                self.get_logger().info(
                    f'publisher {node} on {topic.name}: {qos.reliability.name.lower()}, '
                    f'{qos.durability.name.lower()}')
        if topic.connection is not None:
            self._writer.add_offered_qos(topic.connection, list(topic.publishers.values()))
        return type_hash

    def _on_matched(self, topic: _Topic, info: QoSSubscriptionMatchedInfo) -> None:
        topic.matched = info.current_count
        if topic.connection is None and info.current_count > 0:
            # Adding the topic now keeps the graph query out of the first message's latency.
            self._add_connection(topic)
        if not self._ready_logged and self.matched_publishers() >= self._wait_for:
            self._ready_logged = True
            self.get_logger().info(f'all {self._wait_for} expected publishers matched')

    def _on_incompatible(self, topic: _Topic, info: Any) -> None:
        if (info.last_policy_kind == QoSPolicyKind.RELIABILITY
                and topic.reliability == QoSReliabilityPolicy.RELIABLE):
            topic.downgrade = True

    def matched_publishers(self) -> int:
        """Return the number of publishers currently matched over all topics."""
        return sum(topic.matched for topic in self._topics.values())

    def _on_flush(self) -> None:
        self._writer.flush()
        for topic in list(self._topics.values()):
            if topic.downgrade:
                topic.downgrade = False
                topic.reliability = QoSReliabilityPolicy.BEST_EFFORT
                self.get_logger().warning(
                    f'{topic.name}: a publisher offers only best effort; subscribing best effort')
                self._subscribe(topic)
            if topic.matched or topic.connection is not None:
                self._refresh_publishers(topic)
        if not self._ready_logged and time.monotonic() > self._wait_deadline:
            self._ready_logged = True
            # Worded so that it never contains the success line's "expected publishers matched".
            self.get_logger().warning(
                f'timed out: matched {self.matched_publishers()} of {self._wait_for} '
                'publishers expected; recording anyway')

    def _on_discover(self) -> None:
        """Subscribe to requested topics of types outside the contract once they appear."""
        missing = [t for t in self._topics_wanted if t not in self._topics]
        if not missing:
            return
        found = dict(self.get_topic_names_and_types())
        for name in missing:
            types = found.get(name)
            if types:
                try:
                    self._subscribe(_Topic(name, types[0]))
                except BagError as exc:
                    self.get_logger().error(f'{name}: {exc}')
                    self._topics_wanted.remove(name)

    def drain(self, executor: Any, limit: float = 2.0) -> None:
        """Run callbacks until the subscriptions are empty (or ``limit`` s): nothing is lost."""
        deadline = time.monotonic() + limit
        idle = 0
        while idle < 2 and time.monotonic() < deadline:
            before = self.received
            executor.spin_once(timeout_sec=0.02)
            idle = idle + 1 if self.received == before else 0

    def close_bag(self) -> None:
        """Flush and close the bag: the MCAP summary and metadata.yaml are written."""
        if self._writer.storage is None:
            return
        for topic in self._topics.values():
            if topic.connection is not None:
                self._refresh_publishers(topic)
        self._writer.close()
        counts = ', '.join(f'{t.name} {t.count}' for t in self._topics.values() if t.count)
        self.get_logger().info(f'closed {self.output}: {self.received} messages ({counts})')


def _cli(argv: list[str]) -> list[Parameter]:
    """Turn the recorder's own options into parameter overrides (the schema validates them)."""
    parser = argparse.ArgumentParser(prog='recorder', description=__doc__.strip().splitlines()[0])
    parser.add_argument('-o', '--output', help='bag directory to create')
    parser.add_argument('--topics', nargs='+', help=f'topics (default: {" ".join(RUN_TOPICS)})')
    parser.add_argument('--namespace', metavar='NS', nargs='+',
                        help='record the loop of namespace NS: the same as --ros-args -r '
                        '__ns:=NS (default: the root); several: the loops of all of them, in '
                        'one bag (the namespaces parameter)')
    parser.add_argument('--clock', action='store_true', help='also record /clock')
    parser.add_argument('--compression', help=f'one of {", ".join(COMPRESSIONS)}')
    parser.add_argument('--chunk-size', type=int, help='MCAP chunk bound, bytes')
    parser.add_argument('--max-bag-size', type=int, metavar='BYTES',
                        help='split into files of about this size (rosbag2 naming)')
    parser.add_argument('--max-bag-duration', type=float, metavar='S',
                        help='split into files of this many seconds')
    parser.add_argument('--flush-period', type=float, help='flush a chunk at least every S s')
    parser.add_argument('--qos-depth', type=int, help='subscription keep-last depth')
    parser.add_argument('--wait-for', type=int, help='number of publishers to expect')
    parser.add_argument('--wait-timeout', type=float, help='seconds to wait for them')
    parser.add_argument('--duration', type=float,
                        help='stop after S s (default: until SIGINT/SIGTERM)')
    parser.add_argument('--executor', help='rclpy executor: events (default) or single')
    options = parser.parse_args(argv)
    topics = options.topics
    if options.clock:
        topics = [*(topics or RUN_TOPICS), CLOCK]
    values = {'output': options.output, 'topics': topics, 'compression': options.compression,
              'chunk_size': options.chunk_size, 'flush_period': options.flush_period,
              'max_bag_size': options.max_bag_size,
              'max_bag_duration': options.max_bag_duration,
              'qos_depth': options.qos_depth, 'wait_for': options.wait_for,
              'wait_timeout': options.wait_timeout, 'duration': options.duration,
              'executor': options.executor,
              'namespaces': options.namespace if options.namespace and
              len(options.namespace) > 1 else None}
    return [Parameter(name, value=value) for name, value in values.items() if value is not None]


def _namespace_as_remap(argv: list[str]) -> list[str]:
    """Turn ``--namespace NS`` into an ``__ns`` remapping (rcl reads several --ros-args)."""
    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument('--namespace', nargs='+')
    own, ros_args = split_ros_args(['', *argv])
    options, rest = parser.parse_known_args(own)
    if options.namespace is None:
        return argv
    if len(options.namespace) > 1:
        return [*rest, '--namespace', *options.namespace, *ros_args[1:]]
    namespace = options.namespace[0].strip('/')
    return [*rest, *ros_args[1:], '--ros-args', '-r', f'__ns:=/{namespace}']


def main(args: list[str] | None = None) -> int:
    """Record until SIGINT/SIGTERM (or ``--duration``); exit 2 with one line on errors."""
    return run(Recorder, '', _namespace_as_remap(sys.argv[1:] if args is None else list(args)),
               cli=_cli)


if __name__ == '__main__':
    sys.exit(main())
