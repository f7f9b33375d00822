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

"""CDR bytes of the contract's message types, serialized with rosbags, for the bag tests."""

import numpy as np
from rosbags.typesys import get_typestore, Stores

STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types
JOINT_STATE = 'sensor_msgs/msg/JointState'
ARRAY = 'std_msgs/msg/Float64MultiArray'
CLOCK = 'rosgraph_msgs/msg/Clock'


def joint_state(sec=1, nanosec=2, frame='', names=('phi', 'ell'), position=(0.5, -1.0),
                velocity=(), effort=(), little_endian=True) -> bytes:
    """Serialize a sensor_msgs/JointState."""
    msg = T[JOINT_STATE](
        header=T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](
            sec=sec, nanosec=nanosec), frame_id=frame),
        name=list(names), position=np.array(position, float),
        velocity=np.array(velocity, float), effort=np.array(effort, float))
    return bytes(STORE.serialize_cdr(msg, JOINT_STATE, little_endian=little_endian))


def array(data, dims=(('t,x', 2, 2),), offset=1, little_endian=True) -> bytes:
    """Serialize a std_msgs/Float64MultiArray."""
    msg = T[ARRAY](layout=T['std_msgs/msg/MultiArrayLayout'](
        dim=[T['std_msgs/msg/MultiArrayDimension'](label=a, size=b, stride=c)
             for a, b, c in dims], data_offset=offset), data=np.array(data, float))
    return bytes(STORE.serialize_cdr(msg, ARRAY, little_endian=little_endian))


def clock(sec: int, nanosec: int = 0) -> bytes:
    """Serialize a rosgraph_msgs/Clock."""
    return bytes(STORE.serialize_cdr(T[CLOCK](clock=T['builtin_interfaces/msg/Time'](
        sec=sec, nanosec=nanosec)), CLOCK))
