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

"""The run's topics and their types, docs/interfaces.md; shared by recorder, replay and tests."""

__all__ = ['CONTRACT_TYPES', 'RUN_TOPICS']

#: Topic -> message type of every topic in the contract.
CONTRACT_TYPES = {
    '/joint_states': 'sensor_msgs/msg/JointState',
    '/reference': 'std_msgs/msg/Float64MultiArray',
    '/controller/commands': 'std_msgs/msg/Float64MultiArray',
    '/controller/diagnostics': 'std_msgs/msg/Float64MultiArray',
    '/controller/loop_stats': 'std_msgs/msg/Float64MultiArray',
    '/plant_simulator/disturbance': 'std_msgs/msg/Float64MultiArray',
    '/clock': 'rosgraph_msgs/msg/Clock',
}

#: What a run records by default; /clock only exists in lockstep mode and is asked for.
RUN_TOPICS = (
    '/joint_states',
    '/reference',
    '/controller/commands',
    '/controller/diagnostics',
    '/controller/loop_stats',
    '/plant_simulator/disturbance',
)
