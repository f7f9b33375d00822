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
Play a bag's messages with their recorded timing, as ``ros2 bag play`` would.

The recorded CDR bytes are published unchanged (rclpy publishes ``bytes`` as serialized data).
Publishers offer what the recorded publishers offered when they all agree (as rosbag2 does),
otherwise reliable and volatile; depth is large so that 1 kHz playback is not overwritten
before it is acknowledged. Playback starts once every topic has matched a subscription (or the
wait timed out) and ends by waiting until everything sent is acknowledged.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from debc_ros.bag.errors import BagError
from debc_ros.bag.reader import open_bag
from debc_ros.bag.writer import qos_from_dict
from debc_ros.contract import CLOCK
from debc_ros.core.params import ParamSpec
from debc_ros.nodes.recorder import message_class
from debc_ros.nodes.runtime import run, SetupNode, StopFlag
from debc_ros.nodes.schema import AFFINITY, EXECUTOR, NodeParameters
from rclpy.duration import Duration
from rclpy.parameter import Parameter
from rclpy.qos import (
    QoSDurabilityPolicy,
    QoSHistoryPolicy,
    QoSProfile,
    QoSReliabilityPolicy,
)
from rosgraph_msgs.msg import Clock

__all__ = ['PLAYER_PARAMETERS', 'Player', 'main', 'playback_qos']

_NS = 1_000_000_000
#: Sleeps shorter than this are skipped; a message is then sent up to this much early, s.
_MIN_SLEEP = 0.0002


def playback_qos(offered: tuple[dict[str, Any], ...], depth: int) -> QoSProfile:
    """Offer what every recorded publisher offered, if they agree; reliable volatile if not."""
    reliability = QoSReliabilityPolicy.RELIABLE
    durability = QoSDurabilityPolicy.VOLATILE
    profiles = [qos_from_dict(item) for item in offered]
    if profiles:
        kinds = {(p.reliability.value, p.durability.value) for p in profiles}
        if len(kinds) == 1:
            rel, dur = kinds.pop()
            if rel in (1, 2):
                reliability = QoSReliabilityPolicy(rel)
            if dur in (1, 2):
                durability = QoSDurabilityPolicy(dur)
    return QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=reliability, durability=durability)


PLAYER_PARAMETERS = (
    ParamSpec('bag', '', 'bag directory, metadata.yaml or .mcap file', read_only=True),
    ParamSpec('rate', 1.0, 'playback speed factor', 1.0e-6, 1.0e6, read_only=True),
    ParamSpec('loop', False, 'play again and again', read_only=True),
    ParamSpec('topics', [], 'play only these topics; empty: all', read_only=True, of=str),
    ParamSpec('remap', [], 'publish topic OLD as NEW, items OLD:=NEW', read_only=True, of=str),
    ParamSpec('start_offset', 0.0, 'skip the first S s of the bag', 0.0, 1.0e9,
              read_only=True),
    ParamSpec('clock', 0.0, "publish /clock from bag time at this rate (Hz), and not the bag's "
              'own /clock; 0: off', 0.0, 1.0e6, read_only=True),
    ParamSpec('wait_for', 1, 'subscriptions each topic needs before playing (0: do not wait)',
              0, 10000, read_only=True),
    ParamSpec('wait_timeout', 10.0, 'give up waiting after this long (s) and play anyway', 0.0,
              3600.0, read_only=True),
    ParamSpec('qos_depth', 1000, 'publisher keep-last depth', 1, 1000000, read_only=True),
)


class Player(SetupNode):
    """Publishes one bag's topics; the timing loop is :meth:`play`."""

    EXPECTED_ERRORS = (BagError,)

    def __init__(self, **node_options: Any) -> None:
        super().__init__('replay', **node_options)

    def _setup(self) -> None:
        self.params = NodeParameters(self)
        self.options = self.params.declare((EXECUTOR, AFFINITY, *PLAYER_PARAMETERS))
        self.params.install()
        options = self.options
        remap = _remaps(options['remap'])
        bag = self.bag = open_bag(options['bag'], whole=True)
        topics = options['topics'] or None
        chosen = [t for t in bag.topics if topics is None or t in topics]
        if topics is not None:
            unknown = sorted(set(topics) - set(bag.topics))
            if unknown:
                msg = f'{bag.path}: no topic {", ".join(unknown)} in bag'
                raise BagError(msg)
        if options['clock'] > 0:
            chosen = [t for t in chosen if t != CLOCK]
        self.topics = [t for t in chosen if bag.topics[t].message_count > 0]
        self.publishers_by_topic: dict[str, Any] = {}
        for name in list(self.topics):
            info = bag.topics[name]
            try:
                kind = message_class(info.msgtype)
            except BagError as exc:
                if topics is not None:
                    raise
                # As ros2 bag play does: a type this environment lacks is skipped, not fatal.
                self.get_logger().warning(f'{name} skipped: {exc}')
                self.topics.remove(name)
                continue
            self.publishers_by_topic[name] = self.create_publisher(
                kind, remap.get(name, name),
                playback_qos(info.offered_qos_profiles, options['qos_depth']))
        if not self.topics:
            msg = f'{bag.path}: nothing to play'
            raise BagError(msg)
        self.clock_publisher = (self.create_publisher(Clock, CLOCK, 10)
                                if options['clock'] > 0 else None)
        self.sent = dict.fromkeys(self.topics, 0)
        self.get_logger().info(f'opened {bag.path}: {", ".join(self.topics)}')

    def main_loop(self, executor: Any, stop: StopFlag) -> None:
        """Wait for subscribers, play, and wait until everything sent is acknowledged."""
        self.wait_for_subscribers(stop)
        self.get_logger().info('playing')
        started = time.monotonic()
        self.play(stop)
        total = sum(self.sent.values())
        self.get_logger().info(f'sent {total} messages in {time.monotonic() - started:.3f} s')
        if not self.wait_acked(1.0 if stop else 5.0):
            self.get_logger().warning('not every message was acknowledged')
        self.get_logger().info(f'played {total} messages')

    def wait_for_subscribers(self, stop: StopFlag) -> bool:
        """Block until each publisher has ``wait_for`` subscriptions; False on timeout."""
        if self.options['wait_for'] <= 0:
            return True
        deadline = time.monotonic() + self.options['wait_timeout']
        while not stop:
            lacking = [t for t, p in self.publishers_by_topic.items()
                       if p.get_subscription_count() < self.options['wait_for']]
            if not lacking:
                return True
            if time.monotonic() > deadline:
                self.get_logger().warning(
                    f'no subscriber matched for {", ".join(lacking)}; playing anyway')
                return False
            time.sleep(0.01)
        return False

    def _publish_clock(self, bag_ns: int) -> None:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(bag_ns, _NS)
        self.clock_publisher.publish(msg)

    def play(self, stop: StopFlag) -> None:
        """Publish with recorded spacing divided by ``rate``; repeat with ``loop``."""
        publishers = self.publishers_by_topic
        rate = self.options['rate']
        clock_period = int(_NS / self.options['clock']) if self.options['clock'] > 0 else 0
        begin = self.bag.first_time()
        first = begin + int(self.options['start_offset'] * _NS)
        while not stop:
            start_wall = time.monotonic()
            next_clock = first
            for message in self.bag.messages(self.topics):
                if stop:
                    break
                if message.log_time < first:
                    continue
                due = start_wall + (message.log_time - first) / _NS / rate
                while clock_period and next_clock <= message.log_time and not stop:
                    self._sleep_until(start_wall + (next_clock - first) / _NS / rate, stop)
                    self._publish_clock(next_clock)
                    next_clock += clock_period
                if not self._sleep_until(due, stop):
                    break
                publishers[message.topic].publish(message.data)
                self.sent[message.topic] += 1
            if not self.options['loop']:
                break

    @staticmethod
    def _sleep_until(when: float, stop: StopFlag) -> bool:
        """Sleep in short slices so that a signal is noticed; False if stopped meanwhile."""
        while not stop:
            delay = when - time.monotonic()
            if delay <= _MIN_SLEEP:
                return True
            time.sleep(min(delay, 0.1))
        return False

    def wait_acked(self, timeout: float = 5.0) -> bool:
        """Wait (at most ``timeout`` s in all) until subscriptions acknowledged what was sent."""
        deadline = time.monotonic() + timeout
        ok = True
        for pub in self.publishers_by_topic.values():
            left = max(0.0, deadline - time.monotonic())
            ok = pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))) and ok
        return ok


def _cli(argv: list[str]) -> list[Parameter]:
    """Turn the player's own options into parameter overrides (the schema validates them)."""
    parser = argparse.ArgumentParser(prog='replay', description=__doc__.strip().splitlines()[0])
    parser.add_argument('bag', help='bag directory, metadata.yaml or .mcap file')
    parser.add_argument('-r', '--rate', type=float, help='playback speed factor')
    parser.add_argument('-l', '--loop', action='store_true', help='play again and again')
    parser.add_argument('--topics', nargs='+', help='play only these topics')
    parser.add_argument('--remap', action='append', metavar='OLD:=NEW',
                        help='publish topic OLD as NEW (repeatable)')
    parser.add_argument('--start-offset', type=float, help='skip the first S s of the bag')
    parser.add_argument('--clock', type=float, nargs='?', const=40.0, metavar='HZ',
                        help='publish /clock from bag time (default 40 Hz); '
                        "the bag's own /clock is then not played")
    parser.add_argument('--wait-for', type=int,
                        help='subscriptions each topic needs before playing (0: do not wait)')
    parser.add_argument('--wait-timeout', type=float,
                        help='give up waiting after S s and play anyway')
    parser.add_argument('--qos-depth', type=int, help='publisher keep-last depth')
    options = parser.parse_args(argv)
    values = {'bag': options.bag, 'rate': options.rate, 'loop': options.loop or None,
              'topics': options.topics, 'remap': options.remap,
              'start_offset': options.start_offset, 'clock': options.clock,
              'wait_for': options.wait_for, 'wait_timeout': options.wait_timeout,
              'qos_depth': options.qos_depth}
    return [Parameter(name, value=value) for name, value in values.items() if value is not None]


def _remaps(items: list[str]) -> dict[str, str]:
    remap = {}
    for item in items:
        old, sep, new = item.partition(':=')
        if not sep or not old or not new:
            msg = f'--remap wants OLD:=NEW, got {item!r}'
            raise BagError(msg)
        remap[old] = new
    return remap


def main(args: list[str] | None = None) -> int:
    """Play a bag; exit 2 with one line on errors."""
    return run(Player, '', args, cli=_cli)


if __name__ == '__main__':
    sys.exit(main())
