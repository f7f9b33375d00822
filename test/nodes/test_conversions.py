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

"""Messages <-> core values (debc_ros.nodes.conversions) without a node or rclpy.init."""

import math
import struct

from builtin_interfaces.msg import Time
from debc_ros.contract import LayoutError
from debc_ros.core.reference import ReferenceSample, SinusoidReference
from debc_ros.nodes import conversions as conv
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

SAMPLE = ReferenceSample((1.0, 2.0), (3.0, 4.0), (5.0, 6.0))


def dims(msg):
    return [(d.label, d.size, d.stride) for d in msg.layout.dim]


def test_times():
    assert conv.time_to_ns(Time(sec=3, nanosec=7)) == 3_000_000_007
    t = conv.ns_to_time(4_000_000_009)
    assert (t.sec, t.nanosec) == (4, 9)
    t = conv.ns_to_time(5.0e9)
    assert (t.sec, t.nanosec) == (5, 0) and isinstance(t.sec, int)
    assert conv.ns_to_seconds(1_500_000_000) == 1.5
    assert conv.seconds_to_ns(0.0015) == 1_500_000 and conv.seconds_to_ns(2e-9 * 0.6) == 1
    period = 1.0 / 1000.0
    # On the grid: k * period, as the simulator computes it (9 * 0.001 is not 9e6 / 1e9).
    for k in (0, 1, 7, 9, 999, 123456):
        assert conv.sample_time(k * 1_000_000, 1_000_000, period) == k * period
    assert 9 * period != 9_000_000 / 1e9
    assert conv.sample_time(1_500_001, 1_000_000, period) == 0.001500001
    assert conv.sample_time(9_000_001, 1_000_000, period) == 9_000_001 / 1e9
    assert conv.sample_time(999_999, 1_000_000, period) == 0.000999999


def test_joint_state_messages():
    msg = conv.joint_state_msg(1_500_000_000, (3.0, 0.1, 1.2, -0.2), (0.5, -0.5))
    assert list(msg.name) == ['phi', 'ell'] and msg.header.frame_id == ''
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1, 500_000_000)
    assert list(msg.position) == [3.0, 1.2] and list(msg.velocity) == [0.1, -0.2]
    assert list(msg.effort) == [0.5, -0.5]
    # The previous message is reused; names once set are kept.
    msg.name = ['kept', 'names']
    again = conv.joint_state_msg(2_000_000_001, (1.0, 2.0, 3.0, 4.0), (5.0, 6.0), msg)
    assert again is msg and list(msg.name) == ['kept', 'names']
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (2, 1)
    assert list(msg.position) == [1.0, 3.0] and list(msg.effort) == [5.0, 6.0]


def test_states_are_read_by_name_and_checked():
    msg = JointState(name=['phi', 'ell'], position=[3.0, 1.2], velocity=[0.1, -0.2])
    msg.header.stamp = Time(sec=1, nanosec=5)
    assert conv.state_from_joint_state(msg) == (1_000_000_005, (3.0, 0.1, 1.2, -0.2))
    msg.name = ['ell', 'phi']
    assert conv.state_from_joint_state(msg)[1] == (1.2, -0.2, 3.0, 0.1)
    msg.name, msg.position, msg.velocity = ['x', 'phi', 'ell'], [9.0, 3.0, 1.2], [9.0, 0.1, 0.2]
    assert conv.state_from_joint_state(msg)[1] == (3.0, 0.1, 1.2, 0.2)
    msg.velocity = [9.0, 0.1]
    with pytest.raises(ValueError, match=r'^joint state has 3 positions and 2 velocities for '
                                         r"names \['x', 'phi', 'ell'\]$"):
        conv.state_from_joint_state(msg)
    msg.velocity, msg.position = [9.0, 0.1, 0.2], [9.0, 3.0]
    with pytest.raises(ValueError, match='^joint state has 2 positions and 3 velocities'):
        conv.state_from_joint_state(msg)
    for names in (['phi'], ['ell', 'x'], []):
        msg.name = names
        with pytest.raises(ValueError, match=rf'^joint state names {names!r} lack phi or '
                                             'ell$'.replace('[', r'\[').replace(']', r'\]')):
            conv.state_from_joint_state(msg)
    for k in range(4):
        x = [3.0, 0.1, 1.2, -0.2]
        x[k] = math.inf if k % 2 else math.nan
        msg = JointState(name=['phi', 'ell'], position=[x[0], x[2]], velocity=[x[1], x[3]])
        with pytest.raises(ValueError, match=r'^joint state is not finite: \('):
            conv.state_from_joint_state(msg)


def test_commands():
    msg = conv.command_msg(1.0, -2.0)
    assert list(msg.data) == [1.0, -2.0] and not msg.layout.dim
    assert conv.command_msg(3.0, 4.0, msg) is msg and list(msg.data) == [3.0, 4.0]
    assert conv.command_from_msg(msg) == (3.0, 4.0)
    for data in ([1.0], [], [1.0, 2.0, 3.0]):
        with pytest.raises(conv.CommandLengthError,
                           match=rf'^command must carry \[u1, u2\], got {len(data)} value'):
            conv.command_from_msg(Float64MultiArray(data=data))
    for data in ([math.nan, 0.0], [0.0, -math.inf]):
        with pytest.raises(conv.CommandValueError, match=r'^command is not finite: \['):
            conv.command_from_msg(Float64MultiArray(data=data))
    with pytest.raises(conv.CommandValueError, match=r'^command is not finite: \[nan, 0.0\]$'):
        conv.command_from_msg(Float64MultiArray(data=[math.nan, 0.0]))


def test_stamped_arrays():
    msg = conv.stamped_array_msg(('a', 'b', 'c'))
    assert dims(msg) == [('a,b,c', 3, 3)] and msg.layout.data_offset == 1
    assert conv.fill_stamped(msg, 2.5, (1.0, 2.0, 3.0)) is msg
    assert list(msg.data) == [2.5, 1.0, 2.0, 3.0]
    read = conv.stamped_from_msg(msg)
    assert isinstance(read, tuple) and read == (2.5, ('a', 'b', 'c'), (1.0, 2.0, 3.0))
    assert read.stamp == 2.5 and read.labels == ('a', 'b', 'c')
    assert read.values == (1.0, 2.0, 3.0)
    assert read.as_dict() == {'a': 1.0, 'b': 2.0, 'c': 3.0}
    msg.data = [2.5, 1.0, 2.0]
    with pytest.raises(ValueError, match=r'^stamped array has 2 values for 3 label\(s\)$'):
        conv.stamped_from_msg(msg)
    msg.layout.dim[0].size = 2
    msg.data = [2.5, 1.0, 2.0]
    with pytest.raises(ValueError, match=r'^stamped array has 2 values for 3 label'):
        conv.stamped_from_msg(msg)
    msg.layout.data_offset = 0
    with pytest.raises(ValueError, match='^not a stamped one-dimension array: data_offset=0, '
                                         r'1 dimension\(s\)$'):
        conv.stamped_from_msg(msg)
    msg.layout.data_offset = 1
    msg.layout.dim.append(MultiArrayDimension(label='x', size=1, stride=1))
    with pytest.raises(ValueError, match='^not a stamped one-dimension array: data_offset=1, '
                                         r'2 dimension\(s\)$'):
        conv.stamped_from_msg(msg)


def test_stamped_references():
    msg = conv.reference_msg(0.25, SAMPLE)
    assert dims(msg) == [('derivative', 3, 6), ('joint', 2, 2)] and msg.layout.data_offset == 1
    assert list(msg.data) == [0.25, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    assert conv.reference_from_msg(msg) == (0.25, SAMPLE)
    assert conv.reference_rows(msg) == [(0.25, SAMPLE)]
    other = ReferenceSample((0.0, 0.0), (0.0, 0.0), (0.0, 7.0))
    assert conv.reference_msg(0.5, other, msg) is msg and conv.reference_from_msg(msg) == (
        0.5, other)
    msg.data = [0.5, 1.0, 2.0, 3.0, 4.0, 5.0]
    with pytest.raises(ValueError, match=r"^reference layout must be \(\('derivative', 3, 6\), "
                                         r"\('joint', 2, 2\)\) with data_offset 1 and 7 values, "
                                         r"got \(\('derivative', 3, 6\), \('joint', 2, 2\)\), "
                                         r'data_offset 1, 6 values$'):
        conv.reference_from_msg(msg)
    msg.data = [0.5, 1.0, 2.0, 3.0, 4.0, 5.0, math.nan]
    with pytest.raises(ValueError, match=r'^reference is not finite: \(0.5, '):
        conv.reference_from_msg(msg)
    msg.data = [math.inf, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    with pytest.raises(ValueError, match='^reference is not finite'):
        conv.reference_from_msg(msg)
    msg.data = list(range(7))
    msg.layout.data_offset = 2
    with pytest.raises(ValueError, match='data_offset 2, 7 values$'):
        conv.reference_from_msg(msg)
    msg.layout.data_offset = 1
    msg.layout.dim[1].stride = 1
    with pytest.raises(ValueError, match='reference layout must be'):
        conv.reference_from_msg(msg)


def test_windows():
    window = conv.Window(('t', 'x'), 3)
    assert len(window) == 0 and window.columns == ('t', 'x') and window.size == 3
    assert not window.add((0.0, 1.0)) and not window.add((0.1, 2.0)) and len(window) == 2
    assert window.add((0.2, 3.0))
    msg = window.take()
    assert len(window) == 0 and window.rows == []
    assert dims(msg) == [('sample', 3, 6), ('t,x', 2, 2)] and msg.layout.data_offset == 0
    assert list(msg.data) == [0.0, 1.0, 0.1, 2.0, 0.2, 3.0]
    columns, rows = conv.window_from_msg(msg)
    assert columns == ('t', 'x')
    np.testing.assert_array_equal(rows, [[0.0, 1.0], [0.1, 2.0], [0.2, 3.0]])
    window.add((0.3, 4.0))
    assert window.take() is msg and dims(msg) == [('sample', 1, 2), ('t,x', 2, 2)]
    assert conv.window_msg(('t',), [], msg) is msg and list(msg.data) == []
    fresh = conv.window_msg(('t', 'y'), [(1.0, 2.0)])
    assert dims(fresh) == [('sample', 1, 2), ('t,y', 2, 2)] and list(fresh.data) == [1.0, 2.0]
    fresh.layout.data_offset = 1
    with pytest.raises(LayoutError):
        conv.window_from_msg(fresh)


def test_reference_windows():
    rows = [(0.0, SAMPLE), (0.001, SinusoidReference()(0.001))]
    msg = conv.reference_window_msg(rows)
    assert dims(msg)[1] == ('t,phi_d,ell_d,phi_d_dot,ell_d_dot,phi_d_ddot,ell_d_ddot', 7, 7)
    assert conv.reference_rows(msg) == rows
    assert conv.reference_window_msg(rows[:1], msg) is msg and conv.reference_rows(msg) == [
        rows[0]]
    wrong = conv.window_msg(('t', 'x'), [(0.0, 1.0)])
    with pytest.raises(LayoutError, match=r"^reference window columns must be \('t', 'phi_d', "
                                          r".*, got \('t', 'x'\)$"):
        conv.reference_rows(wrong)
    msg = conv.reference_window_msg([(0.0, SAMPLE), (math.nan, SAMPLE)])
    with pytest.raises(LayoutError, match='^reference window is not finite$'):
        conv.reference_rows(msg)


def test_wire_bytes_are_the_messages_rclpy_would_publish():
    x, u, stamp = (3.1, 0.2, 1.05, -0.3), (12.5, -7.25), 1_234_567_890_123
    data = conv.joint_state_cdr(stamp, x, u)
    # Equal as messages (padding bytes are not part of the value).
    assert deserialize_message(data, JointState) == conv.joint_state_msg(stamp, x, u)
    assert len(data) == conv.JOINT_STATE_SIZE
    assert conv.state_from_cdr(data) == (stamp, x)
    assert deserialize_message(conv.command_cdr(*u), Float64MultiArray) == conv.command_msg(*u)
    assert conv.command_from_cdr(conv.command_cdr(*u)) == u
    for k in range(4):
        bad = list(x)
        bad[k] = math.nan if k % 2 else -math.inf
        with pytest.raises(ValueError, match=r'^joint state is not finite: \('):
            conv.state_from_cdr(conv.joint_state_cdr(stamp, bad, u))
    for bad in ((math.inf, 0.0), (0.0, math.nan)):
        with pytest.raises(conv.CommandValueError, match=r'^command is not finite: \['):
            conv.command_from_cdr(conv.command_cdr(*bad))


def test_other_wire_layouts_are_deserialized():
    x, stamp = (3.1, 0.2, 1.05, -0.3), 1_234_567_890_123
    other = JointState(name=['ell', 'phi'], position=[x[2], x[0]], velocity=[x[3], x[1]])
    other.header.stamp = conv.ns_to_time(stamp)
    assert conv.state_from_cdr(serialize_message(other)) == (stamp, x)
    # Our length with the names swapped, or another frame id: read by name.
    swapped = JointState(name=['ell', 'phi'], position=[x[0], x[2]], velocity=[x[1], x[3]],
                         effort=[0.0, 0.0])
    swapped.header.stamp = conv.ns_to_time(stamp)
    assert len(serialize_message(swapped)) == conv.JOINT_STATE_SIZE
    assert conv.state_from_cdr(serialize_message(swapped)) == (stamp, (x[2], x[3], x[0], x[1]))
    framed = conv.joint_state_msg(stamp, x, (0.0, 0.0))
    framed.header.frame_id = 'b'
    assert conv.state_from_cdr(serialize_message(framed)) == (stamp, x)
    long_command = Float64MultiArray(data=[1.0, 2.0, 3.0])
    with pytest.raises(conv.CommandLengthError):
        conv.command_from_cdr(serialize_message(long_command))
    labelled = Float64MultiArray(layout=MultiArrayLayout(dim=[MultiArrayDimension(
        label='', size=2, stride=2)]), data=[1.0, 2.0])
    assert conv.command_from_cdr(serialize_message(labelled)) == (1.0, 2.0)
    offset = conv.command_msg(1.0, 2.0)
    offset.layout.data_offset = 1
    assert conv.command_from_cdr(serialize_message(offset)) == (1.0, 2.0)
    # The same doubles behind another encapsulation header are not read in place.
    command = conv.command_cdr(5.0, 6.0)
    big = b'\x00\x00\x00\x00' + struct.pack('>III4xdd', 0, 0, 2, 5.0, 6.0)
    assert len(big) == len(command)
    assert conv.command_from_cdr(big) == (5.0, 6.0)


def test_the_header_stamp_is_read_from_any_stamped_message():
    stamp = 1_234_567_890_123
    framed = conv.joint_state_msg(stamp, (3.1, 0.2, 1.05, -0.3), (0.0, 0.0))
    framed.header.frame_id = 'base_link'
    for data in (conv.joint_state_cdr(stamp, (1.0, 0.0, 1.0, 0.0), (0.0, 0.0)),
                 serialize_message(framed), serialize_message(JointState(header=framed.header))):
        assert conv.header_stamp_ns(data) == stamp
    big = b'\x00\x00\x00\x00' + struct.pack('>iI', 1234, 567_890_123) + b'\x00' * 8
    assert conv.header_stamp_ns(big) == stamp
    for bad in (b'', b'\x00\x01\x00\x00\x01', b'\x00\x07\x00\x00' + bytes(12)):
        with pytest.raises(ValueError, match='^not a CDR message with a header'):
            conv.header_stamp_ns(bad)
