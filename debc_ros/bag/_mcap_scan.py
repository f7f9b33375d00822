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
Sequential, non-seeking scan of MCAP files into flat message tables.

The scan never uses the summary section, so it reads files whose writer was killed: records
are taken in file order and a partial record at the end of an unfinished file is dropped. Chunk
contents are located through the message index records that follow each chunk (vectorised);
without a usable index the chunk is walked record by record.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from io import BytesIO
import mmap
from pathlib import Path
import struct
import zlib

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Metadata, Schema
import numpy as np
import zstandard

from .errors import BagError

MAGIC = b'\x89MCAP0\r\n'

_RECORD = struct.Struct('<BQ')
_MESSAGE = struct.Struct('<HIQQ')
_CHUNK = struct.Struct('<QQQI')
_U32 = struct.Struct('<I')
_U64 = struct.Struct('<Q')
_KNOWN_OPCODES = frozenset(int(op) for op in Opcode)


@dataclass
class ScanResult:
    """Everything a scan found: definitions, and one row per message (arrays of equal length)."""

    path: Path
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    #: Uncompressed bytes that the start/end offsets below point into.
    buffer: bytes = b''
    channel_id: np.ndarray = field(default_factory=lambda: np.zeros(0, np.uint16))
    log_time: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    publish_time: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    start: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    end: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    #: Footer and closing magic were reached.
    complete: bool = False
    #: The file ended inside a record (a writer stopped mid-write).
    truncated: bool = False


class _Blocks:
    """Collects message tables per chunk and concatenates them once at the end."""

    def __init__(self) -> None:
        self.buffers: list[bytes] = []
        self.tables: list[tuple[np.ndarray, ...]] = []
        self.size = 0

    def add(self, buffer: bytes, cid: np.ndarray, log: np.ndarray, pub: np.ndarray,
            start: np.ndarray, end: np.ndarray) -> None:
        base = self.size
        self.buffers.append(buffer)
        self.size += len(buffer)
        self.tables.append((cid, log, pub, start + base, end + base))

    def finish(self, result: ScanResult) -> None:
        result.buffer = self.buffers[0] if len(self.buffers) == 1 else b''.join(self.buffers)
        if self.tables:
            cid, log, pub, start, end = (np.concatenate(col) for col in zip(*self.tables))
            result.channel_id = cid.astype(np.uint16, copy=False)
            result.log_time = log.astype(np.int64, copy=False)
            result.publish_time = pub.astype(np.int64, copy=False)
            result.start = start.astype(np.int64, copy=False)
            result.end = end.astype(np.int64, copy=False)


def _corrupt(path: Path, offset: int, what: str) -> BagError:
    return BagError(f'{path}: corrupt MCAP at byte {offset}: {what}')


def _parse(record_type: type, body: bytes | memoryview, path: Path, offset: int):
    try:
        return record_type.read(ReadDataStream(BytesIO(bytes(body))))
    except (McapError, struct.error, UnicodeDecodeError, ValueError) as exc:
        raise _corrupt(path, offset, f'bad {record_type.__name__} record ({exc})') from None


def _walk(data: bytes, begin: int, stop: int, result: ScanResult, path: Path,
          rows: list[tuple[int, int, int, int, int]] | None) -> None:
    """Walk records in ``data[begin:stop]``: definitions go to ``result``, messages to rows."""
    pos = begin
    unpack_record = _RECORD.unpack_from
    unpack_message = _MESSAGE.unpack_from
    while pos < stop:
        if pos + 9 > stop:
            raise _corrupt(path, pos, 'record header runs past the chunk end')
        opcode, length = unpack_record(data, pos)
        body = pos + 9
        nxt = body + length
        if nxt > stop:
            raise _corrupt(path, pos, 'record runs past the chunk end')
        if opcode == 0x05:
            if rows is None:
                raise _corrupt(path, pos, 'message outside its index')
            if length < 22:
                raise _corrupt(path, pos, 'short message record')
            cid, _, log, pub = unpack_message(data, body)
            rows.append((cid, log, pub, body + 22, nxt))
        elif opcode == 0x03:
            schema = _parse(Schema, data[body:nxt], path, pos)
            result.schemas[schema.id] = schema
        elif opcode == 0x04:
            channel = _parse(Channel, data[body:nxt], path, pos)
            result.channels[channel.id] = channel
        pos = nxt


def _rows_to_arrays(rows: list[tuple[int, int, int, int, int]]) -> tuple[np.ndarray, ...]:
    table = np.array(rows, dtype=np.int64).reshape(-1, 5)
    return tuple(table[:, i] for i in range(5))


def _indexed_chunk(data: bytes, index: list[tuple[int, bytes]], result: ScanResult,
                   path: Path) -> tuple[np.ndarray, ...] | None:
    """Locate messages through the chunk's message indexes; None when the index does not fit."""
    parts = [np.frombuffer(entries, dtype='<u8').reshape(-1, 2) for _, entries in index]
    if not parts:
        return None
    offsets = np.concatenate([p[:, 1] for p in parts]).astype(np.int64)
    if offsets.size == 0:
        return None
    offsets.sort()
    size = len(data)
    if offsets[-1] + 31 > size or offsets[0] < 0:
        return None
    raw = np.frombuffer(data, dtype=np.uint8)
    head = raw[offsets[:, None] + np.arange(31)]
    if not np.all(head[:, 0] == 0x05):
        return None
    length = _column(head, 1, '<u8')
    end = offsets + 9 + length
    if np.any(length < 22) or np.any(end > size) or np.any(end[:-1] > offsets[1:]):
        return None
    # Anything between messages must be schema or channel records; a message found there means
    # the index was incomplete (for example cut off by a killed writer).
    gap_starts = np.concatenate(([0], end))
    gap_stops = np.concatenate((offsets, [size]))
    for begin, stop in zip(gap_starts[gap_starts < gap_stops], gap_stops[gap_starts < gap_stops]):
        try:
            _walk(data, int(begin), int(stop), result, path, None)
        except BagError:
            return None
    return (_column(head, 9, '<u2'), _column(head, 15, '<u8'), _column(head, 23, '<u8'),
            offsets + 31, end)


def _column(head: np.ndarray, offset: int, dtype: str) -> np.ndarray:
    """Read one little-endian field from every row of gathered record headers."""
    width = np.dtype(dtype).itemsize
    cols = np.ascontiguousarray(head[:, offset:offset + width])
    return cols.view(dtype).reshape(-1).astype(np.int64)


def _decompress(compression: str, payload: bytes | memoryview, size: int, path: Path,
                offset: int) -> bytes | memoryview:
    if compression == '':
        return payload
    try:
        if compression == 'zstd':
            return zstandard.ZstdDecompressor().decompress(payload, max_output_size=size)
        if compression == 'lz4':
            import lz4.frame
            return lz4.frame.decompress(bytes(payload))
    except Exception as exc:  # noqa: B902 - codecs raise their own error types
        raise _corrupt(path, offset, f'cannot decompress {compression} chunk ({exc})') from None
    msg = f'{path}: unsupported chunk compression {compression!r}'
    raise BagError(msg)


def _load(path: Path) -> bytes | mmap.mmap:
    try:
        if path.name.endswith('.zstd'):
            with path.open('rb') as handle:
                reader = zstandard.ZstdDecompressor().stream_reader(handle)
                return reader.read()
        with path.open('rb') as handle:
            if path.stat().st_size == 0:
                return b''
            return mmap.mmap(handle.fileno(), 0, access=mmap.ACCESS_READ)
    except FileNotFoundError:
        msg = f'{path}: no such file'
        raise BagError(msg) from None
    except zstandard.ZstdError as exc:
        msg = f'{path}: cannot decompress ({exc})'
        raise BagError(msg) from None
    except OSError as exc:
        msg = f'{path}: cannot read ({exc.strerror})'
        raise BagError(msg) from None


def scan(path: Path, *, strict: bool) -> ScanResult:
    """
    Scan one MCAP file (``.mcap`` or ``.mcap.zstd``) from start to end.

    With ``strict`` (the bag says it was closed) a missing footer is corruption; otherwise the
    file may end anywhere and everything before the last complete record is returned.
    """
    data = _load(path)
    result = ScanResult(path=path)
    size = len(data)
    if size == 0:
        msg = f'{path}: empty file'
        raise BagError(msg)
    if size < 8 or data[:8] != MAGIC:
        msg = f'{path}: not an MCAP file (bad magic)'
        raise BagError(msg)
    closed_file = size >= 16 and data[size - 8:] == MAGIC
    blocks = _Blocks()
    loose: list[tuple[int, int, int, int, int]] = []
    view = memoryview(data)
    unpack_record = _RECORD.unpack_from
    pos = 8
    try:
        while pos < size:
            if pos + 9 > size:
                result.truncated = True
                break
            opcode, length = unpack_record(data, pos)
            body = pos + 9
            nxt = body + length
            if nxt > size:
                result.truncated = True
                break
            if opcode not in _KNOWN_OPCODES and opcode < 0x80:
                raise _corrupt(path, pos, f'invalid record opcode 0x{opcode:02x}')
            if opcode == 0x06:
                nxt = _chunk(view, body, nxt, pos, result, blocks, path)
            elif opcode == 0x05:
                if length < 22:
                    raise _corrupt(path, pos, 'short message record')
                cid, _, log, pub = _MESSAGE.unpack_from(data, body)
                loose.append((cid, log, pub, body + 22, nxt))
            elif opcode == 0x03:
                schema = _parse(Schema, view[body:nxt], path, pos)
                result.schemas[schema.id] = schema
            elif opcode == 0x04:
                channel = _parse(Channel, view[body:nxt], path, pos)
                result.channels[channel.id] = channel
            elif opcode == 0x0C:
                record = _parse(Metadata, view[body:nxt], path, pos)
                result.metadata[record.name] = record.metadata
            elif opcode == 0x02:
                result.complete = nxt + 8 <= size and data[nxt:nxt + 8] == MAGIC
                if not result.complete:
                    result.truncated = True
                break
            pos = nxt
        if loose:
            # Unchunked messages point into the file itself.
            blocks.add(bytes(view[:pos]), *_rows_to_arrays(loose))
    finally:
        view.release()
    if (strict or closed_file) and not result.complete:
        raise _corrupt(path, pos, 'file is truncated (no footer)')
    blocks.finish(result)
    if isinstance(data, mmap.mmap):
        data.close()
    return result


def _chunk(view: memoryview, body: int, stop: int, offset: int, result: ScanResult,
           blocks: _Blocks, path: Path) -> int:
    """Decode one chunk plus the message index records right after it; return the next offset."""
    if stop - body < _CHUNK.size + 4:
        raise _corrupt(path, offset, 'short chunk record')
    _, _, uncompressed_size, crc = _CHUNK.unpack_from(view, body)
    pos = body + _CHUNK.size
    (name_len,) = _U32.unpack_from(view, pos)
    pos += 4
    if pos + name_len + 8 > stop:
        raise _corrupt(path, offset, 'bad chunk header')
    compression = bytes(view[pos:pos + name_len]).decode('ascii', 'replace')
    pos += name_len
    (records_len,) = _U64.unpack_from(view, pos)
    pos += 8
    if pos + records_len > stop:
        raise _corrupt(path, offset, 'chunk records run past the record end')
    records = _decompress(compression, view[pos:pos + records_len], uncompressed_size, path,
                          offset)
    if len(records) != uncompressed_size:
        raise _corrupt(path, offset, 'chunk size does not match its header')
    if crc and zlib.crc32(records) != crc:
        raise _corrupt(path, offset, 'chunk CRC mismatch')
    records = bytes(records)
    # Message indexes for this chunk follow it directly.
    index: list[tuple[int, bytes]] = []
    nxt = stop
    size = len(view)
    while nxt + 9 <= size:
        opcode, length = _RECORD.unpack_from(view, nxt)
        if opcode != 0x07 or nxt + 9 + length > size or length < 6:
            break
        channel_id = int.from_bytes(view[nxt + 9:nxt + 11], 'little')
        (entries_len,) = _U32.unpack_from(view, nxt + 11)
        if entries_len % 16 or 15 + entries_len > 9 + length:
            break
        index.append((channel_id, bytes(view[nxt + 15:nxt + 15 + entries_len])))
        nxt += 9 + length
    table = _indexed_chunk(records, index, result, path)
    if table is None:
        rows: list[tuple[int, int, int, int, int]] = []
        _walk(records, 0, len(records), result, path, rows)
        table = _rows_to_arrays(rows)
    blocks.add(records, *table)
    return nxt
