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
What a ROS command-line tool does to a running graph, in plain rclpy at Fast DDS's defaults.

ros2cli is not on PyPI, so the tests and benchmarks that join a live run use this instead. Each
command joins the graph as ros2cli's does (a new participant, a node named ``_ros2cli_<pid>``,
destroyed and rclpy shut down before the exit) and prints what ros2cli prints::

    ros_tool.py param set NODE NAME VALUE     # VALUE parsed as YAML, as ros2 param set does
    ros_tool.py param get NODE NAME
    ros_tool.py node list                     # the graph after discovery (--spin-time s,
                                              # --wait-for N nodes)
    ros_tool.py service call SERVICE TYPE     # TYPE: std_srvs/srv/Trigger, ...
    ros_tool.py topic echo TOPIC SECONDS      # JointState, SECONDS from the first message
    ros_tool.py topic echo TOPIC SECONDS --kill   # the same, then SIGKILL instead of a close

Exit status 0 on success, 1 when the node or service was not found or refused the request.
It never sets a Fast DDS profile: a user's tools run with the defaults.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time

import rclpy
from rclpy.node import Node

WAIT = 10.0


def _param_set(node: Node, args) -> int:
    import yaml
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    client = AsyncParameterClient(node, args.node)
    if not client.wait_for_services(timeout_sec=WAIT):
        print('Node not found')
        return 1
    future = client.set_parameters([Parameter(args.name, value=yaml.safe_load(args.value))])
    rclpy.spin_until_future_complete(node, future, timeout_sec=WAIT)
    if not future.done():
        print('Setting parameter failed: no response')
        return 1
    result = future.result().results[0]
    print('Set parameter successful' if result.successful
          else f'Setting parameter failed: {result.reason}')
    return 0 if result.successful else 1


def _param_get(node: Node, args) -> int:
    from rclpy.parameter import parameter_value_to_python
    from rclpy.parameter_client import AsyncParameterClient
    client = AsyncParameterClient(node, args.node)
    if not client.wait_for_services(timeout_sec=WAIT):
        print('Node not found')
        return 1
    future = client.get_parameters([args.name])
    rclpy.spin_until_future_complete(node, future, timeout_sec=WAIT)
    if not future.done() or not future.result().values:
        print('Parameter not set')
        return 1
    print(parameter_value_to_python(future.result().values[0]))
    return 0


def _node_list(node: Node, args) -> int:
    end = time.monotonic() + args.spin_time
    deadline = end + WAIT

    def others() -> int:
        return sum(name != node.get_name() for name, _ in node.get_node_names_and_namespaces())

    # At least spin_time, as ros2cli; with --wait-for, until that many nodes are seen.
    while time.monotonic() < end or (others() < args.wait_for and time.monotonic() < deadline):
        rclpy.spin_once(node, timeout_sec=0.05)
    for name, namespace in sorted(node.get_node_names_and_namespaces()):
        if name != node.get_name():
            print(namespace.rstrip('/') + '/' + name)
    return 0


def _service_call(node: Node, args) -> int:
    import importlib
    package, kind, name = args.type.split('/')
    srv = getattr(importlib.import_module(f'{package}.{kind}'), name)
    client = node.create_client(srv, args.service)
    if not client.wait_for_service(timeout_sec=WAIT):
        print(f'service {args.service} not available')
        return 1
    future = client.call_async(srv.Request())
    rclpy.spin_until_future_complete(node, future, timeout_sec=WAIT)
    if not future.done():
        print('no response')
        return 1
    print(future.result())
    return 0 if getattr(future.result(), 'success', True) else 1


def _topic_echo(node: Node, args) -> int:
    """Wait for the first message, as ros2 topic echo does, then take messages for seconds."""
    from sensor_msgs.msg import JointState
    received = []
    node.create_subscription(JointState, args.topic, received.append, 10)
    end = time.monotonic() + WAIT
    while time.monotonic() < end and not received:
        rclpy.spin_once(node, timeout_sec=0.05)
    end = time.monotonic() + args.seconds
    while received and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    print(f'{len(received)} messages')
    if args.kill:
        os.kill(os.getpid(), signal.SIGKILL)
    return 0 if received else 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    commands = parser.add_subparsers(dest='group', required=True)
    param = commands.add_parser('param').add_subparsers(dest='verb', required=True)
    p = param.add_parser('set')
    p.add_argument('node')
    p.add_argument('name')
    p.add_argument('value')
    p.set_defaults(run=_param_set)
    p = param.add_parser('get')
    p.add_argument('node')
    p.add_argument('name')
    p.set_defaults(run=_param_get)
    p = commands.add_parser('node').add_subparsers(dest='verb', required=True).add_parser('list')
    p.add_argument('--spin-time', type=float, default=0.5)
    p.add_argument('--wait-for', type=int, default=0,
                   help='spin on until this many other nodes are seen (at most WAIT s more)')
    p.set_defaults(run=_node_list)
    p = commands.add_parser('service').add_subparsers(dest='verb', required=True)
    p = p.add_parser('call')
    p.add_argument('service')
    p.add_argument('type', help='for example std_srvs/srv/Trigger')
    p.set_defaults(run=_service_call)
    p = commands.add_parser('topic').add_subparsers(dest='verb', required=True).add_parser('echo')
    p.add_argument('topic')
    p.add_argument('seconds', type=float)
    p.add_argument('--kill', action='store_true')
    p.set_defaults(run=_topic_echo)
    args = parser.parse_args(argv)
    rclpy.init()
    node = rclpy.create_node(f'_ros2cli_{os.getpid()}')
    try:
        return args.run(node, args)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
