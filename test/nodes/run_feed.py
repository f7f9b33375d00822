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
Publish contract messages at a fixed rate, for recorder tests; prints one JSON line when done.

Each round publishes one message per topic whose stamp is ``k * period`` (k = 0, 1, ...), so a
reader can check order and completeness. Publishing starts only when every publisher has matched
a subscription, and the script waits until every message is acknowledged before it reports.
"""

import argparse
import json
import sys
import time

import rclpy
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

LABELS = {
    '/controller/diagnostics': 'w_hat_phi,w_hat_ell',
    '/controller/loop_stats': 'period_ms,compute_ms',
    '/plant_simulator/disturbance': 'w_phi,w_ell',
}


def _message(topic: str, k: int, t: float):
    if topic == '/joint_states':
        msg = JointState()
        msg.header.stamp.sec = int(t)
        msg.header.stamp.nanosec = int(round((t - int(t)) * 1e9))
        msg.name = ['phi', 'ell']
        msg.position = [3.0 + 1e-3 * k, 0.5]
        msg.velocity = [0.1, 0.0]
        msg.effort = [1.0, -1.0]
        return msg
    msg = Float64MultiArray()
    if topic == '/reference':
        msg.layout.dim = [MultiArrayDimension(label='derivative', size=3, stride=6),
                          MultiArrayDimension(label='joint', size=2, stride=2)]
        msg.layout.data_offset = 1
        msg.data = [t, 3.0, 0.5, 0.0, 0.0, 0.0, 0.0]
    elif topic in LABELS:
        msg.layout.dim = [MultiArrayDimension(label=LABELS[topic], size=2, stride=2)]
        msg.layout.data_offset = 1
        msg.data = [t, 0.1 * k, -0.1 * k]
    else:
        msg.data = [1.0, -1.0]
    return msg


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument('--topics', nargs='+', required=True)
    parser.add_argument('--rate', type=float, default=1000.0)
    parser.add_argument('--count', type=int, default=1000)
    parser.add_argument('--best-effort', action='store_true')
    parser.add_argument('--match-timeout', type=float, default=20.0)
    options = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node('run_feed')
    reliability = (QoSReliabilityPolicy.BEST_EFFORT if options.best_effort
                   else QoSReliabilityPolicy.RELIABLE)
    qos = QoSProfile(depth=1000, reliability=reliability)
    pubs = {t: node.create_publisher(JointState if t == '/joint_states' else Float64MultiArray,
                                     t, qos) for t in options.topics}
    deadline = time.monotonic() + options.match_timeout
    while any(p.get_subscription_count() < 1 for p in pubs.values()):
        if time.monotonic() > deadline:
            print(json.dumps({'error': 'no subscriber matched'}), flush=True)
            return 1
        time.sleep(0.01)
    print(json.dumps({'matched': True}), flush=True)
    period = 1.0 / options.rate
    start = time.monotonic()
    sent = dict.fromkeys(pubs, 0)
    for k in range(options.count):
        target = start + k * period
        delay = target - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        t = k * period
        for topic, pub in pubs.items():
            pub.publish(_message(topic, k, t))
            sent[topic] += 1
    acked = all(p.wait_for_all_acked(Duration(seconds=10)) for p in pubs.values()) \
        if not options.best_effort else True
    print(json.dumps({'sent': sent, 'acked': acked,
                      'elapsed': time.monotonic() - start}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
