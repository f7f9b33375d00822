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
Track the paper's reference with one controller: plant, trajectory generator and controller.

    ros2 launch debc_ros tracking.launch.py controller_type:=smc case:=nominal mode:=lockstep \
        bag:=runs/smc_nominal

``mode`` goes to every node. In lockstep the plant publishes /clock and the other nodes (and
the recorder) use simulated time. ``bag`` names an output bag directory; when it is given the
``recorder`` executable records the run topics (and /clock in lockstep). ``namespace:=/a`` puts
every node and topic of the loop under /a (its simulated clock on /a/clock), so that several
loops share one graph.

    ros2 launch debc_ros tracking.launch.py laws:=debc,smc mode:=lockstep bag:=runs/side

``laws`` starts one loop per listed law, side by side, each in the namespace named after it
(under ``namespace``), and one recorder of all of them into one bag (wall-clock bag time: the
loops' simulated clocks differ); ``analyze --compare BAG`` reports them against each other.
Realtime loops side by side need a core each (docs/benchmarks.md).
"""

import os

from ament_index_python.packages import get_package_share_directory
from debc_ros.contract import lockstep_plant_settings
from debc_ros.core.controllers import REGISTRY
from debc_ros.core.disturbance import CASES as DISTURBANCE_CASES
from debc_ros.nodes.schema import MODE
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = 'debc_ros'
CONTROLLERS = list(REGISTRY)
CASES = list(DISTURBANCE_CASES)
MODES = list(MODE.choices)


def _nodes(context):
    """Build the node actions once the arguments are known."""
    controller_type = LaunchConfiguration('controller_type').perform(context)
    case = LaunchConfiguration('case').perform(context)
    mode = LaunchConfiguration('mode').perform(context)
    bag = LaunchConfiguration('bag').perform(context)
    namespace = '/' + LaunchConfiguration('namespace').perform(context).strip('/')
    laws = [law.strip() for law in LaunchConfiguration('laws').perform(context).split(',')
            if law.strip()]
    unknown = sorted(set(laws) - set(CONTROLLERS))
    if unknown or len(set(laws)) != len(laws):
        msg = f'laws:={",".join(laws)}: each of {", ".join(CONTROLLERS)} at most once'
        raise ValueError(msg)
    if not laws:
        return _loop(namespace, controller_type, case, mode, bag, own_recorder=True)
    loops = [f'{namespace.rstrip("/")}/{law}' for law in laws]
    actions = [action for law, ns in zip(laws, loops)
               for action in _loop(ns, law, case, mode, bag, own_recorder=False)]
    if bag:
        actions.append(Node(package=PACKAGE, executable='recorder', name='recorder',
                            namespace=namespace, output='screen',
                            arguments=['-o', bag, '--namespace', *loops]))
    return actions


def _loop(namespace, controller_type, case, mode, bag, own_recorder):
    """Plant, generator and controller in one namespace, and its recorder of bag if own."""
    lockstep = mode == 'lockstep'
    # The plant publishes its clock in the loop's namespace; rclpy's time source reads /clock.
    clock = [('/clock', f'{namespace.rstrip("/")}/clock')] if namespace != '/' else []
    config = os.path.join(get_package_share_directory(PACKAGE), 'config')
    simulated = {'use_sim_time': lockstep}
    # Realtime: the generator and the controller take plant time from the plant's status, so
    # the plant starts once both hear it.
    plant = {'mode': mode, 'wait_for_status_subscribers': 2}
    if lockstep:
        # With a recorder the plant starts once controller and recorder listen, and never
        # outruns the recorder.
        plant = lockstep_plant_settings(2 if bag else 0, recorded=bool(bag))
    actions = [
        Node(package=PACKAGE, executable='plant_simulator', name='plant_simulator',
             namespace=namespace, output='screen',
             parameters=[os.path.join(config, f'plant_{case}.yaml'), plant]),
        Node(package=PACKAGE, executable='trajectory_generator', name='trajectory_generator',
             namespace=namespace, output='screen', remappings=clock,
             parameters=[os.path.join(config, 'trajectory.yaml'), {'mode': mode}, simulated]),
        Node(package=PACKAGE, executable='controller', name='controller', namespace=namespace,
             output='screen', remappings=clock,
             parameters=[os.path.join(config, 'controller.yaml'),
                         {'mode': mode, 'controller_type': controller_type}, simulated]),
    ]
    if bag and own_recorder:
        arguments = ['-o', bag] + (['--clock'] if lockstep else [])
        actions.append(Node(package=PACKAGE, executable='recorder', name='recorder',
                            namespace=namespace, output='screen', arguments=arguments,
                            parameters=[simulated], remappings=clock))
    return actions


def generate_launch_description():
    """Declare the arguments; the nodes follow from them."""
    return LaunchDescription([
        DeclareLaunchArgument('controller_type', default_value='debc', choices=CONTROLLERS,
                              description='tracking law at start (switchable at runtime)'),
        DeclareLaunchArgument('case', default_value='disturbed', choices=CASES,
                              description='external disturbance: config/plant_<case>.yaml'),
        DeclareLaunchArgument('mode', default_value='realtime', choices=MODES,
                              description='realtime: wall-clock timers; lockstep: deterministic, '
                                          'faster than real time, simulated time'),
        DeclareLaunchArgument('bag', default_value='',
                              description='output bag directory; empty: no recording'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of every node and topic of the loop'),
        DeclareLaunchArgument('laws', default_value='',
                              description='comma-separated laws: one loop per law side by '
                                          'side, in namespace <namespace>/<law>, one bag'),
        OpaqueFunction(function=_nodes),
    ])
