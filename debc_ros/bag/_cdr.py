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
Vectorised decoding of the CDR layouts this package records.

Messages of one topic nearly always share a layout (same string lengths, same sequence sizes),
so one message is walked in Python to find where each number sits, every message whose
structural bytes (lengths, counts, strings) match it is decoded at once with numpy, and the
rest is handled the same way, layout by layout.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import struct
from typing import Any, Callable

import numpy as np

from .errors import BagError

#: Layouts tried per group of equally long messages before decoding one by one.
_MAX_LAYOUTS = 32


class CdrError(ValueError):
    """A message does not decode as the expected type."""


@dataclass
class Layout:
    """Where the numbers of one message sit, and which bytes must match to share the layout."""

    structural: list[int] = field(default_factory=list)
    #: name -> (byte offset, count, kind) with kind 'f8', 'i4' or 'u4'.
    numeric: dict[str, tuple[int, int, str]] = field(default_factory=dict)
    #: Decoded non-numeric content (names, labels, sizes).
    info: dict[str, Any] = field(default_factory=dict)
    big_endian: bool = False


class _Cursor:
    """Walks one CDR (XCDR1) buffer; alignment counts from the end of the 4-byte header."""

    def __init__(self, buf: bytes) -> None:
        if len(buf) < 4:
            msg = 'shorter than the CDR encapsulation header'
            raise CdrError(msg)
        kind = buf[1]
        if buf[0] != 0 or kind not in (0, 1):
            msg = f'unsupported CDR encapsulation 0x{buf[0]:02x}{kind:02x}'
            raise CdrError(msg)
        self.buf = buf
        self.pos = 4
        self.layout = Layout(structural=[0, 1], big_endian=kind == 0)
        self._u32 = struct.Struct('>I' if kind == 0 else '<I').unpack_from

    def _align(self, size: int) -> None:
        self.pos += -(self.pos - 4) % size

    def _need(self, size: int) -> None:
        if self.pos + size > len(self.buf):
            msg = f'message ends at byte {len(self.buf)}, needs {self.pos + size}'
            raise CdrError(msg)

    def count(self) -> int:
        """Read a uint32 that shapes the message (length, count, size): structural."""
        self._align(4)
        self._need(4)
        (value,) = self._u32(self.buf, self.pos)
        self.layout.structural.extend(range(self.pos, self.pos + 4))
        self.pos += 4
        return value

    def string(self) -> str:
        size = self.count()
        self._need(size)
        raw = self.buf[self.pos:self.pos + size]
        self.layout.structural.extend(range(self.pos, self.pos + size))
        self.pos += size
        return raw.rstrip(b'\0').decode('utf-8', 'replace')

    def number(self, name: str, kind: str, count: int = 1) -> None:
        size = 8 if kind == 'f8' else 4
        if count:
            self._align(size)
            self._need(size * count)
        self.layout.numeric[name] = (self.pos, count, kind)
        self.pos += size * count

    def doubles(self, name: str) -> int:
        count = self.count()
        self.number(name, 'f8', count)
        return count

    def finish(self) -> Layout:
        if self.pos > len(self.buf):
            msg = 'message is shorter than its content'
            raise CdrError(msg)
        return self.layout


def joint_state_layout(buf: bytes) -> Layout:
    """sensor_msgs/msg/JointState: header, name[], position[], velocity[], effort[]."""
    cur = _Cursor(buf)
    cur.number('sec', 'i4')
    cur.number('nanosec', 'u4')
    cur.layout.info['frame_id'] = cur.string()
    cur.layout.info['names'] = tuple(cur.string() for _ in range(cur.count()))
    for name in ('position', 'velocity', 'effort'):
        cur.doubles(name)
    return cur.finish()


def multiarray_layout(buf: bytes) -> Layout:
    """std_msgs/msg/Float64MultiArray: layout.dim[] (label, size, stride), data_offset, data[]."""
    cur = _Cursor(buf)
    dims = []
    for _ in range(cur.count()):
        label = cur.string()
        size = cur.count()
        stride = cur.count()
        dims.append((label, size, stride))
    cur.layout.info['dims'] = tuple(dims)
    cur.layout.info['data_offset'] = cur.count()
    cur.doubles('data')
    return cur.finish()


def clock_layout(buf: bytes) -> Layout:
    """rosgraph_msgs/msg/Clock: builtin_interfaces/Time clock."""
    cur = _Cursor(buf)
    cur.number('sec', 'i4')
    cur.number('nanosec', 'u4')
    return cur.finish()


LAYOUTS: dict[str, Callable[[bytes], Layout]] = {
    'sensor_msgs/msg/JointState': joint_state_layout,
    'std_msgs/msg/Float64MultiArray': multiarray_layout,
    'rosgraph_msgs/msg/Clock': clock_layout,
}


@dataclass
class Decoded:
    """One group of messages sharing a layout: their row numbers and numeric columns."""

    rows: np.ndarray
    layout: Layout
    values: dict[str, np.ndarray]


def _extract(block: np.ndarray, layout: Layout) -> dict[str, np.ndarray]:
    order = '>' if layout.big_endian else '<'
    out = {}
    for name, (offset, count, kind) in layout.numeric.items():
        size = 8 if kind == 'f8' else 4
        cols = np.ascontiguousarray(block[:, offset:offset + size * count])
        out[name] = cols.view(order + kind).reshape(block.shape[0], count)
    return out


def decode_messages(msgtype: str, buffer: bytes, start: np.ndarray, end: np.ndarray,
                    topic: str) -> list[Decoded]:
    """Decode messages ``buffer[start[i]:end[i]]`` of one topic; groups come in any order."""
    parse = LAYOUTS[msgtype]
    lengths = end - start
    groups: list[Decoded] = []
    for length in np.unique(lengths):
        rows = np.flatnonzero(lengths == length)
        # Joining slices is several times faster than a fancy-indexed gather here.
        spans = zip(start[rows].tolist(), end[rows].tolist())
        joined = b''.join([buffer[a:b] for a, b in spans])
        block = np.frombuffer(joined, dtype=np.uint8).reshape(rows.size, int(length))
        pending = np.arange(rows.size)
        for _ in range(_MAX_LAYOUTS):
            if pending.size == 0:
                break
            layout = _layout(parse, block[pending[0]].tobytes(), topic)
            cols = np.asarray(layout.structural)
            keys = block[pending][:, cols]
            same = np.all(keys == keys[0], axis=1)
            members = pending[same]
            groups.append(Decoded(rows[members], layout, _extract(block[members], layout)))
            pending = pending[~same]
        for one in pending:
            layout = _layout(parse, block[one].tobytes(), topic)
            groups.append(Decoded(rows[[one]], layout, _extract(block[[one]], layout)))
    return groups


def _layout(parse: Callable[[bytes], Layout], buf: bytes, topic: str) -> Layout:
    try:
        return parse(buf)
    except CdrError as exc:
        msg = f'corrupt message on {topic}: {exc}'
        raise BagError(msg) from None
