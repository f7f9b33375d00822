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
A robot that is not the package's plant: plain rclpy, Fast DDS at its defaults.

It publishes ``sensor_msgs/JointState`` on /joint_states at ``--rate`` Hz, stamped with ROS
time, with its joints in its own order and one joint the controller does not know
(``--names``), and applies the latest ``std_msgs/Float64MultiArray`` effort [u_phi, u_ell]
from ``--commands`` (zero-order hold). Nothing else: no status topic, no clock. State k is
stamped k periods after its first tick, plus ``--jitter`` us of uniform noise (a robot's
timestamping). It holds x_0 until the first command, as a robot on its brakes (``held``
states), then integrates the paper's disturbed true arm one period per state (``states``). On
SIGINT it prints one JSON line.
"""

import argparse
import json
import math
import random
import signal
import sys
import time

from debc_ros.core.disturbance import disturbance_case
from debc_ros.core.model import rk4_step, TRUE_PARAMETERS
from debc_ros.core.simulator import REST_AT_START
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument('--rate', type=float, default=1000.0)
    parser.add_argument('--names', default='wrist,ell,phi')
    parser.add_argument('--commands', default='/controller/commands')
    parser.add_argument('--jitter', type=float, default=0.0, help='us, uniform +-')
    options = parser.parse_args()
    names = options.names.split(',')
    at = {'phi': names.index('phi'), 'ell': names.index('ell')}
    period_ns = round(1e9 / options.rate)
    dt = period_ns / 1e9
    disturbance = disturbance_case('disturbed')
    rng = random.Random(1)

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    node = rclpy.create_node('standin_robot')
    publisher = node.create_publisher(JointState, '/joint_states', 100)
    robot = {'x': REST_AT_START, 'u': (0.0, 0.0), 'k': 0, 'base_ns': None, 'start_k': None,
             'commands': 0, 'states': 0, 'held': 0, 'rejected': 0, 'fault': None}

    def on_command(msg: Float64MultiArray) -> None:
        if len(msg.data) != 2 or not all(math.isfinite(v) for v in msg.data):
            robot['rejected'] += 1
            return
        robot['u'] = (msg.data[0], msg.data[1])
        robot['commands'] += 1

    # Keep-last 1, as a robot driver takes its newest command: a queue would apply old ones.
    node.create_subscription(Float64MultiArray, options.commands, on_command, 1)
    clock = node.get_clock()

    def publish(stamp_ns: int) -> None:
        x, u = robot['x'], robot['u']
        msg = JointState(name=names)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        position, velocity, effort = [0.0] * len(names), [0.0] * len(names), [0.0] * len(names)
        for joint, (q, dq, i) in {'phi': (x[0], x[1], at['phi']),
                                  'ell': (x[2], x[3], at['ell'])}.items():
            position[i], velocity[i], effort[i] = q, dq, u[0 if joint == 'phi' else 1]
        msg.position, msg.velocity, msg.effort = position, velocity, effort
        publisher.publish(msg)

    def on_tick() -> None:
        # States on one grid of ROS time from the first tick on, at x_0 on its brakes until the
        # first command, then one integration step per state; a late tick catches up.
        now = clock.now().nanoseconds
        if robot['base_ns'] is None:
            robot['base_ns'] = now
        due = (now - robot['base_ns']) // period_ns
        while robot['k'] < due and robot['fault'] is None:
            k = robot['k'] = robot['k'] + 1
            if robot['start_k'] is None and robot['commands']:
                robot['start_k'] = k - 1
            if robot['start_k'] is None:
                robot['held'] += 1
            else:
                t = (k - 1 - robot['start_k']) * dt
                try:
                    robot['x'] = rk4_step(TRUE_PARAMETERS, robot['x'], *robot['u'], t, dt,
                                          disturbance)
                except ValueError as error:
                    robot['fault'] = str(error)
                    break
                robot['states'] += 1
            jitter = round(rng.uniform(-options.jitter, options.jitter) * 1e3)
            publish(robot['base_ns'] + k * period_ns + jitter)

    node.create_timer(dt, on_tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    while not stop:
        executor.spin_once(timeout_sec=0.05)
    print(json.dumps({'states': robot['states'], 'held': robot['held'],
                      'commands': robot['commands'],
                      'rejected': robot['rejected'], 'fault': robot['fault'],
                      'start_k': robot['start_k']}),
          flush=True)
    node.destroy_node()
    rclpy.shutdown()
    time.sleep(0.1)
    return 0


if __name__ == '__main__':
    sys.exit(main())
