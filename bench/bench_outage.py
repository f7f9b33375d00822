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
A plant that survives, measured from outside: controller kill/restart cycles and fuzzed commands.

Realtime, defaults (limits, brake), debc. ``--cycles`` times: the controller is SIGKILLed at a
random instant and started again after a random pause; this process, a separate 1 kHz
``/joint_states`` subscriber, checks that the plant keeps publishing (the lowest rate over any
0.5 s window), that every state is finite and inside the end stops, and measures how long the
new controller takes to command (discovery) and then to re-acquire tracking (|e| within
(0.03 rad, 0.04 m) for 0.5 s, ten times debc's steady RMS error). Then, with the controller
stopped, ``--fuzz`` commands of random length and content (NaN, infinities, +-1e308, ordinary
values) are published and the plant's counters compared with what was sent. Prints JSON.
"""

import argparse
import json
import math
import os
from pathlib import Path
import random
import signal
import tempfile
import time

from bench_nodes import _spin_loop, node
from common import claim_domain

BOUND = (0.03, 0.04)
HOLD = 0.5


class Watcher:
    """States and plant status, from a node of this process."""

    def __init__(self, limits: tuple[float, float]) -> None:
        import rclpy
        from rclpy.node import Node
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray

        from debc_ros.core.reference import SinusoidReference
        from debc_ros.nodes.conversions import stamped_from_msg
        from debc_ros.nodes.runtime import make_executor
        rclpy.init()
        self.node = Node('bench_outage')
        self.executor = make_executor('events')
        self.executor.add_node(self.node)
        self.limits = limits
        self.reference = SinusoidReference()
        self.status: dict = {}
        self.arrivals: list[float] = []
        self.bad_states = 0
        self.inside_since: float | None = None
        self.node.create_subscription(JointState, '/joint_states', self._on_state, 1000)
        self.node.create_subscription(
            Float64MultiArray, '/plant_simulator/status',
            lambda m: self.status.update(stamped_from_msg(m).as_dict()), 100)
        self.commands = self.node.create_publisher(Float64MultiArray, '/controller/commands',
                                                   1000)

    def _on_state(self, msg) -> None:
        now = time.monotonic()
        self.arrivals.append(now)
        values = (*msg.position, *msg.velocity, *msg.effort)
        if not all(math.isfinite(v) for v in values) or \
                not self.limits[0] <= msg.position[1] <= self.limits[1]:
            self.bad_states += 1
        origin = self.status.get('origin', math.nan)
        if self.status.get('state') != 1.0 or not math.isfinite(origin):
            self.inside_since = None
            return
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9 - origin
        q_d = self.reference(t).q
        inside = abs(msg.position[0] - q_d[0]) <= BOUND[0] and \
            abs(msg.position[1] - q_d[1]) <= BOUND[1]
        if not inside:
            self.inside_since = None
        elif self.inside_since is None:
            self.inside_since = now

    def tracking(self) -> bool:
        return self.inside_since is not None and time.monotonic() - self.inside_since >= HOLD

    def spin_until(self, predicate, timeout: float) -> bool:
        end = time.monotonic() + timeout
        _spin_loop(self.executor, lambda: predicate() or time.monotonic() > end)
        return bool(predicate())

    def lowest_rate(self, start: float, window: float = 0.5) -> float:
        """Lowest states per second over consecutive windows since start (monotonic s)."""
        stamps = [a for a in self.arrivals if a >= start]
        if len(stamps) < 2:
            return 0.0
        rates, edge, count = [], stamps[0], 0
        for a in stamps:
            if a - edge >= window:
                rates.append(count / window)
                edge, count = a, 0
            count += 1
        return min(rates) if rates else 0.0


def fuzz(watcher: Watcher, count: int, seed: int) -> dict:
    from std_msgs.msg import Float64MultiArray
    rng = random.Random(seed)
    specials = (math.nan, math.inf, -math.inf)
    before = {k: watcher.status.get(k, 0.0) for k in
              ('commands', 'rejected_length', 'rejected_nonfinite')}
    sent = dict.fromkeys(before, 0)
    msg = Float64MultiArray()
    for k in range(count):
        n = rng.choice((0, 1, 2, 2, 2, 3, 9))
        values = [rng.choice((rng.uniform(-1e3, 1e3), 1e308, -1e308, *specials))
                  for _ in range(n)]
        key = ('rejected_length' if n != 2 else 'commands'
               if all(math.isfinite(v) for v in values) else 'rejected_nonfinite')
        sent[key] += 1
        msg.data = values
        watcher.commands.publish(msg)
        if k % 200 == 199:
            watcher.spin_until(lambda: False, 0.05)   # about 4000 commands/s
    counted = watcher.spin_until(
        lambda: all(watcher.status.get(k, 0.0) - before[k] == v for k, v in sent.items()),
        30.0)
    return {'sent': sent, 'counted_by_the_plant':
            {k: watcher.status.get(k, 0.0) - before[k] for k in sent}, 'all_counted': counted}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--cycles', type=int, default=10)
    parser.add_argument('--fuzz', type=int, default=100_000)
    parser.add_argument('--seed', type=int, default=1)
    args = parser.parse_args(argv)
    domain, _lock = claim_domain()
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    from debc_ros.core.model import DEFAULT_ELL_LIMITS
    rng = random.Random(args.seed)
    watcher = Watcher(DEFAULT_ELL_LIMITS)
    cycles = []
    with tempfile.TemporaryDirectory(prefix='bench_outage_') as tmp:
        log_dir = Path(tmp)
        plant = node('plant_simulator', log_dir)
        generator = node('trajectory_generator', log_dir)
        controller = node('controller', log_dir)
        try:
            if not watcher.spin_until(watcher.tracking, 60.0):
                raise RuntimeError('the loop never tracked')
            start = time.monotonic()
            for i in range(args.cycles):
                watcher.spin_until(lambda: False, rng.uniform(0.5, 2.0))
                controller.stop(signal.SIGKILL)
                watcher.spin_until(lambda: False, rng.uniform(0.5, 2.0))
                braked = watcher.status.get('braking') == 1.0
                restarted = time.monotonic()
                controller = node('controller', log_dir, args=())
                resumed = watcher.spin_until(lambda: watcher.status.get('state') == 1.0, 30.0)
                t_resume = time.monotonic()
                tracked = watcher.spin_until(watcher.tracking, 10.0)
                t_track = time.monotonic() - HOLD
                cycles.append({'braked_during_outage': braked,
                               'to_first_command_s': round(t_resume - restarted, 3)
                               if resumed else None,
                               'to_tracking_after_first_command_s':
                               round(t_track - t_resume, 3) if tracked else None})
            outage_part = {'lowest_states_per_s': watcher.lowest_rate(start),
                           'states_not_finite_or_outside_end_stops': watcher.bad_states}
            controller.stop(signal.SIGKILL)
            watcher.spin_until(lambda: watcher.status.get('state') == 2.0, 5.0)
            fuzzed = fuzz(watcher, args.fuzz, args.seed)
            fuzzed['states_not_finite_or_outside_end_stops'] = watcher.bad_states
            fuzzed['plant_state_after'] = watcher.status.get('state')
        finally:
            for p in (controller, generator, plant):
                p.stop()
    tracked = [c['to_tracking_after_first_command_s'] for c in cycles]
    print(json.dumps({
        'cycles': cycles, **outage_part,
        'every_cycle_tracked_within_1_s_of_its_first_command':
            all(v is not None and v <= 1.0 for v in tracked),
        'fuzz': fuzzed}, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
