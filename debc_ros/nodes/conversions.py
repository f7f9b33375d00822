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
Messages <-> core values, following docs/interfaces.md to the letter.

Time travels two ways: as integer nanoseconds in ``builtin_interfaces/Time`` (header stamps,
``/clock``) and as float seconds in ``data[0]`` of the stamped Float64MultiArray layout. Nodes key
samples by integer nanoseconds so that a state and the reference for the same instant meet
exactly; :func:`seconds_to_ns` rounds, which recovers the nanosecond grid for any plausible run.
"""

from __future__ import annotations

import math
import struct
from typing import Sequence

from builtin_interfaces.msg import Time
from debc_ros.contract import (JOINT_NAMES, LayoutError, parse_labels, parse_window,
                               REFERENCE_LABELS, sample_time, TIME, window_dims)
from debc_ros.core.reference import ReferenceSample
import numpy as np
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

__all__ = ['CommandLengthError', 'CommandValueError', 'DEPTH', 'JOINT_NAMES', 'JOINT_STATE_SIZE',
           'LATCHED',
           'command_cdr', 'command_from_cdr', 'joint_state_cdr', 'state_from_cdr',
           'REFERENCE_DIMS', 'StampedArray', 'Window', 'command_from_msg', 'command_msg',
           'fill_stamped', 'header_stamp_ns', 'joint_state_msg', 'ns_to_seconds', 'ns_to_time',
           'reference_from_msg', 'reference_msg', 'reference_rows', 'reference_window_msg',
           'sample_time', 'seconds_to_ns', 'stamped_array_msg', 'stamped_from_msg',
           'state_from_joint_state', 'time_to_ns', 'window_from_msg', 'window_msg']

# /reference: dim = [("derivative", 3, 6), ("joint", 2, 2)], payload data[1:7].
REFERENCE_DIMS = (('derivative', 3, 6), ('joint', 2, 2))

_NS = 1_000_000_000

# Keep-last depth of every run topic, on both ends (reliable, volatile). A reliable writer drops
# samples a reader has not acknowledged once its history is full, and the trajectory generator
# sends look-ahead windows in bursts; 1000 samples is one second at 1 kHz.
DEPTH = 1000

# contract.LATCHED_TOPICS (the controller's status, the robot description): the last message
# kept for subscribers that join later, like a latched ROS 1 topic.
LATCHED = QoSProfile(depth=1, reliability=QoSReliabilityPolicy.RELIABLE,
                     durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)


class CommandLengthError(ValueError):
    """A command did not carry exactly [u1, u2]."""


class CommandValueError(ValueError):
    """A command carried NaN or an infinity."""


def time_to_ns(stamp: Time) -> int:
    """Integer nanoseconds of a ``builtin_interfaces/Time``."""
    return stamp.sec * _NS + stamp.nanosec


def ns_to_time(ns: int) -> Time:
    """``builtin_interfaces/Time`` of integer nanoseconds (ns >= 0)."""
    sec, nanosec = divmod(int(ns), _NS)
    return Time(sec=sec, nanosec=nanosec)


def ns_to_seconds(ns: int) -> float:
    """Float seconds; exact for every multiple of 1 ms below about 10^6 s."""
    return ns / _NS


def seconds_to_ns(t: float) -> int:
    """Nearest integer nanoseconds of float seconds."""
    return round(t * _NS)


def joint_state_msg(stamp_ns: int, x: Sequence[float], u: Sequence[float],
                    msg: JointState | None = None) -> JointState:
    """
    ``/joint_states`` for state x = [phi, phi_dot, ell, ell_dot] and applied input u (A).

    Passing the previous msg reuses it (the names are set once), which matters at 1 kHz.
    """
    if msg is None:
        msg = JointState()
    if not msg.name:
        msg.name = list(JOINT_NAMES)
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.position = [x[0], x[2]]
    msg.velocity = [x[1], x[3]]
    msg.effort = [u[0], u[1]]
    return msg


def state_from_joint_state(msg: JointState, joints: Sequence[str] = JOINT_NAMES
                           ) -> tuple[int, tuple[float, float, float, float]]:
    """
    (stamp ns, x) from ``/joint_states``; joints are found by name, in any order.

    ``joints`` names the phi and the ell joint in the message; other joints are ignored.
    Raises ValueError for missing joints or non-finite values, which a controller must never use.
    """
    names = list(msg.name)
    if names == list(joints):
        i, j = 0, 1
    else:
        try:
            i, j = names.index(joints[0]), names.index(joints[1])
        except ValueError:
            msg_text = f'joint state names {names} lack {joints[0]} or {joints[1]}'
            raise ValueError(msg_text) from None
    if len(msg.position) <= max(i, j) or len(msg.velocity) <= max(i, j):
        msg_text = (f'joint state has {len(msg.position)} positions and {len(msg.velocity)} '
                    f'velocities for names {names}')
        raise ValueError(msg_text)
    x = (msg.position[i], msg.velocity[i], msg.position[j], msg.velocity[j])
    if not all(math.isfinite(v) for v in x):
        msg_text = f'joint state is not finite: {x}'
        raise ValueError(msg_text)
    return time_to_ns(msg.header.stamp), x


def command_msg(u1: float, u2: float, msg: Float64MultiArray | None = None) -> Float64MultiArray:
    """``/controller/commands``: data = [u1, u2] (A), empty layout."""
    if msg is None:
        msg = Float64MultiArray()
    msg.data = [u1, u2]
    return msg


def command_from_msg(msg: Float64MultiArray) -> tuple[float, float]:
    """(u1, u2) of a command; raises CommandLengthError or CommandValueError."""
    data = msg.data
    if len(data) != 2:
        text = f'command must carry [u1, u2], got {len(data)} value(s)'
        raise CommandLengthError(text)
    u1, u2 = data[0], data[1]
    if not (math.isfinite(u1) and math.isfinite(u2)):
        text = f'command is not finite: [{u1}, {u2}]'
        raise CommandValueError(text)
    return u1, u2


def _layout(dims: Sequence[tuple[str, int, int]]) -> MultiArrayLayout:
    return MultiArrayLayout(
        dim=[MultiArrayDimension(label=label, size=size, stride=stride)
             for label, size, stride in dims],
        data_offset=1)


def stamped_array_msg(labels: Sequence[str]) -> Float64MultiArray:
    """
    Make an empty stamped, labelled array: one dimension whose label lists the element names.

    Fill it with :func:`fill_stamped`; the layout is built once per topic.
    """
    n = len(labels)
    msg = Float64MultiArray()
    msg.layout = _layout([(','.join(labels), n, n)])
    return msg


def fill_stamped(msg: Float64MultiArray, stamp_s: float,
                 values: Sequence[float]) -> Float64MultiArray:
    """Set data = [stamp, *values] of a message from :func:`stamped_array_msg`."""
    msg.data = [stamp_s, *values]
    return msg


class StampedArray(tuple):
    """(stamp s, labels, values) of a stamped Float64MultiArray."""

    __slots__ = ()

    def __new__(cls, stamp: float, labels: tuple[str, ...], values: tuple[float, ...]):
        return super().__new__(cls, (stamp, labels, values))

    @property
    def stamp(self) -> float:
        return self[0]

    @property
    def labels(self) -> tuple[str, ...]:
        return self[1]

    @property
    def values(self) -> tuple[float, ...]:
        return self[2]

    def as_dict(self) -> dict[str, float]:
        """Values by label: readers must use the labels, never positions."""
        return dict(zip(self.labels, self.values))


def stamped_from_msg(msg: Float64MultiArray) -> StampedArray:
    """Read a one-dimension stamped array (status topics)."""
    if msg.layout.data_offset != 1 or len(msg.layout.dim) != 1:
        text = (f'not a stamped one-dimension array: data_offset={msg.layout.data_offset}, '
                f'{len(msg.layout.dim)} dimension(s)')
        raise ValueError(text)
    dim = msg.layout.dim[0]
    labels = parse_labels(dim.label)
    data = msg.data
    if len(labels) != dim.size or len(data) != 1 + dim.size:
        text = f'stamped array has {len(data) - 1} values for {len(labels)} label(s)'
        raise ValueError(text)
    return StampedArray(data[0], labels, tuple(data[1:]))


def reference_msg(stamp_s: float, sample: ReferenceSample,
                  msg: Float64MultiArray | None = None) -> Float64MultiArray:
    """Build ``/reference``: data = [stamp, *q_d, *q_d_dot, *q_d_ddot] (joint order phi, ell)."""
    if msg is None:
        msg = Float64MultiArray()
        msg.layout = _layout(REFERENCE_DIMS)
    msg.data = [stamp_s, *sample.flat()]
    return msg


def reference_from_msg(msg: Float64MultiArray) -> tuple[float, ReferenceSample]:
    """(stamp s, sample) of a ``/reference`` message; raises ValueError for another layout."""
    dims = tuple((d.label, d.size, d.stride) for d in msg.layout.dim)
    data = msg.data
    if dims != REFERENCE_DIMS or msg.layout.data_offset != 1 or len(data) != 7:
        text = (f'reference layout must be {REFERENCE_DIMS} with data_offset 1 and 7 values, '
                f'got {dims}, data_offset {msg.layout.data_offset}, {len(data)} values')
        raise ValueError(text)
    values = tuple(data)
    if not all(math.isfinite(v) for v in values):
        text = f'reference is not finite: {values}'
        raise ValueError(text)
    return values[0], ReferenceSample.from_flat(values[1:])


class Window:
    """
    Rows of one windowed topic, collected until ``size`` are there (contract module docstring).

    :meth:`add` returns True when the window is full; :meth:`take` builds the message and
    starts a new window. Columns change only between windows (a controller switch flushes).
    """

    def __init__(self, columns: Sequence[str], size: int) -> None:
        self.columns = tuple(columns)
        self.size = size
        self.rows: list[Sequence[float]] = []
        self._msg = Float64MultiArray()

    def __len__(self) -> int:
        return len(self.rows)

    def add(self, row: Sequence[float]) -> bool:
        self.rows.append(row)
        return len(self.rows) >= self.size

    def take(self) -> Float64MultiArray:
        msg = window_msg(self.columns, self.rows, self._msg)
        self.rows = []
        return msg


def window_msg(columns: Sequence[str], rows: Sequence[Sequence[float]],
               msg: Float64MultiArray | None = None) -> Float64MultiArray:
    """Build a windowed array of rows (t first), layout :func:`debc_ros.contract.window_dims`."""
    if msg is None:
        msg = Float64MultiArray()
    msg.layout = _dims_layout(window_dims(columns, len(rows)), 0)
    flat: list[float] = []
    for row in rows:
        flat.extend(row)
    msg.data = flat
    return msg


def _dims_layout(dims: Sequence[tuple[str, int, int]], offset: int) -> MultiArrayLayout:
    layout = _layout(dims)
    layout.data_offset = offset
    return layout


def window_from_msg(msg: Float64MultiArray) -> tuple[tuple[str, ...], np.ndarray]:
    """(columns, rows (n, m)) of a windowed array; ValueError (LayoutError) otherwise."""
    dims = [(d.label, d.size, d.stride) for d in msg.layout.dim]
    return parse_window(dims, msg.layout.data_offset, msg.data)


_REFERENCE_COLUMNS = (TIME, *REFERENCE_LABELS)


def reference_window_msg(rows: Sequence[tuple[float, ReferenceSample]],
                         msg: Float64MultiArray | None = None) -> Float64MultiArray:
    """Build ``/reference``: one window of samples (t, ref(t)), t in plant time (s)."""
    return window_msg(_REFERENCE_COLUMNS, [(t, *sample.flat()) for t, sample in rows], msg)


def reference_rows(msg: Float64MultiArray) -> list[tuple[float, ReferenceSample]]:
    """
    Give the (t, sample) rows of a ``/reference`` window, or of one stamped sample (older).

    Raises ValueError for another layout or non-finite values.
    """
    if msg.layout.data_offset == 1:
        return [reference_from_msg(msg)]
    columns, rows = window_from_msg(msg)
    if columns != _REFERENCE_COLUMNS:
        text = f'reference window columns must be {_REFERENCE_COLUMNS}, got {columns}'
        raise LayoutError(text)
    if not np.isfinite(rows).all():
        text = 'reference window is not finite'
        raise LayoutError(text)
    return [(row[0], ReferenceSample.from_flat(tuple(row[1:]))) for row in rows.tolist()]


# Wire (CDR, little endian) forms of the two per-sample messages. Building and reading the bytes
# directly costs a few microseconds; rclpy's message conversion costs tens, twice a sample.

_CDR_LE = b'\x00\x01\x00\x00'
# sensor_msgs/JointState with frame_id '' and name [phi, ell]: stamp at byte 4, position at 44,
# velocity at 68 (doubles align to 8 counted after the 4-byte encapsulation header).
_JS_PREFIX = struct.Struct('<4siI')
_JS_FIXED = (b'\x01\x00\x00\x00\x00\x00\x00\x00'            # frame_id '' and padding
             b'\x02\x00\x00\x00\x04\x00\x00\x00phi\x00\x04\x00\x00\x00ell\x00')
_JS_ARRAYS = struct.Struct('<IddI4xddI4xdd')
JOINT_STATE_SIZE = _JS_PREFIX.size + len(_JS_FIXED) + _JS_ARRAYS.size
_JS_STAMP = struct.Struct('<iI')
_JS_VALUES = struct.Struct('<ddI4xdd')
_JS_VALUES_AT = _JS_PREFIX.size + len(_JS_FIXED) + 4
# std_msgs/Float64MultiArray with an empty layout and two doubles.
_COMMAND = struct.Struct('<4sIII4xdd')
_U32 = struct.Struct('<I')


def joint_state_cdr(stamp_ns: int, x: Sequence[float], u: Sequence[float]) -> bytes:
    """Build the wire bytes :func:`joint_state_msg` would publish, without rclpy."""
    sec, nanosec = divmod(stamp_ns, _NS)
    return (_JS_PREFIX.pack(_CDR_LE, sec, nanosec) + _JS_FIXED
            + _JS_ARRAYS.pack(2, x[0], x[2], 2, x[1], x[3], 2, u[0], u[1]))


def command_cdr(u1: float, u2: float) -> bytes:
    """Build the wire bytes of ``/controller/commands`` data = [u1, u2], empty layout."""
    return _COMMAND.pack(_CDR_LE, 0, 0, 2, u1, u2)


def state_from_cdr(data: bytes, joints: Sequence[str] = JOINT_NAMES
                   ) -> tuple[int, tuple[float, float, float, float]]:
    """
    (stamp ns, x) of a ``/joint_states`` message in wire form; same checks as the message form.

    Our plant's layout (names [phi, ell], empty frame_id) is read in place; anything else is
    deserialized and read by name.
    """
    if len(data) == JOINT_STATE_SIZE and data[:4] == _CDR_LE and \
            data[12:12 + len(_JS_FIXED)] == _JS_FIXED and tuple(joints) == JOINT_NAMES:
        sec, nanosec = _JS_STAMP.unpack_from(data, 4)
        phi, ell, _, phi_dot, ell_dot = _JS_VALUES.unpack_from(data, _JS_VALUES_AT)
        x = (phi, phi_dot, ell, ell_dot)
        if not all(math.isfinite(v) for v in x):
            msg_text = f'joint state is not finite: {x}'
            raise ValueError(msg_text)
        return sec * _NS + nanosec, x
    from rclpy.serialization import deserialize_message
    return state_from_joint_state(deserialize_message(data, JointState), joints)


def header_stamp_ns(data: bytes) -> int:
    """Stamp (ns) of a message in wire form that begins with a std_msgs/Header; ValueError."""
    if len(data) < 12 or data[0] != 0 or data[1] not in (0, 1):
        msg_text = f'not a CDR message with a header: {bytes(data[:12])!r}'
        raise ValueError(msg_text)
    sec, nanosec = struct.unpack_from('<iI' if data[1] else '>iI', data, 4)
    return sec * _NS + nanosec


def command_from_cdr(data: bytes) -> tuple[float, float]:
    """(u1, u2) of a command in wire form; CommandLengthError or CommandValueError as the msg."""
    if len(data) == _COMMAND.size and data[:4] == _CDR_LE and data[4:16] == _EMPTY_TWO:
        u1, u2 = _COMMAND.unpack(data)[4:]
        if not (math.isfinite(u1) and math.isfinite(u2)):
            text = f'command is not finite: [{u1}, {u2}]'
            raise CommandValueError(text)
        return u1, u2
    from rclpy.serialization import deserialize_message
    return command_from_msg(deserialize_message(data, Float64MultiArray))


_EMPTY_TWO = _U32.pack(0) + _U32.pack(0) + _U32.pack(2)
