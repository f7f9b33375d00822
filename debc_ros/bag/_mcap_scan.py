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
are taken in file order and a partial record at the end of an unfinished file is dropped.
:func:`blocks` gives a file chunk by chunk (memory bounded by one chunk, whatever the file's
size); :func:`scan` collects one table of the whole file. Chunk
contents are located through the message index records that follow each chunk (vectorised);
without a usable index the chunk is walked record by record.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
import io
from io import BytesIO
import os
from pathlib import Path
import struct
from typing import BinaryIO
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


@dataclass
class Block:
    """The messages of one chunk, or of a run of unchunked ones: offsets point into buffer."""

    buffer: bytes
    channel_id: np.ndarray
    log_time: np.ndarray
    publish_time: np.ndarray
    start: np.ndarray
    end: np.ndarray


_LOOSE_BLOCK = 4 << 20   # bytes of unchunked messages given as one block


class _Loose:
    """Unchunked messages collected into blocks."""

    def __init__(self) -> None:
        self.buffer = bytearray()
        self.rows: list[tuple[int, int, int, int, int]] = []

    @property
    def size(self) -> int:
        return len(self.buffer)

    def add(self, body: bytes) -> None:
        cid, _, log, pub = _MESSAGE.unpack_from(body, 0)
        start = len(self.buffer)
        self.buffer += body[22:]
        self.rows.append((cid, log, pub, start, len(self.buffer)))

    def block(self) -> Block:
        block = Block(bytes(self.buffer), *_rows_to_arrays(self.rows))
        self.buffer, self.rows = bytearray(), []
        return block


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


def _load(path: Path) -> BinaryIO:
    """Open a file for sequential reading; ``.mcap.zstd`` is decompressed as it is read."""
    try:
        handle = path.open('rb')
        if path.name.endswith('.zstd'):
            return zstandard.ZstdDecompressor().stream_reader(handle, closefd=True)
        return handle
    except FileNotFoundError:
        msg = f'{path}: no such file'
        raise BagError(msg) from None
    except OSError as exc:
        msg = f'{path}: cannot read ({exc.strerror})'
        raise BagError(msg) from None


class _Stream:
    """Sequential reads that track the file offset and the last 8 bytes seen."""

    def __init__(self, handle: BinaryIO, path: Path) -> None:
        self.handle, self.path = handle, path
        self.pos = 0
        self.tail = b''
        try:
            self.size: int | None = os.fstat(handle.fileno()).st_size
        except (AttributeError, OSError, io.UnsupportedOperation):
            self.size = None   # a decompressing stream

    def read(self, n: int) -> bytes:
        """Return n bytes, or fewer at the end of the file (a record that runs past it)."""
        if self.size is not None and self.pos + n > self.size:
            n = self.size - self.pos
        parts = []
        while n > 0:
            try:
                data = self.handle.read(min(n, 1 << 26))
            except zstandard.ZstdError as exc:
                msg = f'{self.path}: cannot decompress ({exc})'
                raise BagError(msg) from None
            except OSError as exc:
                msg = f'{self.path}: cannot read ({exc.strerror})'
                raise BagError(msg) from None
            if not data:
                break
            parts.append(data)
            n -= len(data)
            self.pos += len(data)
        data = parts[0] if len(parts) == 1 else b''.join(parts)
        self.tail = (self.tail + data[-8:])[-8:]
        return data


def blocks(path: Path, result: ScanResult, *, strict: bool) -> Iterator[Block]:
    """
    Yield one MCAP file's messages chunk by chunk, in file order, reading it once from the start.

    Definitions (schemas, channels, metadata) go to ``result`` as they are read, before the
    messages that use them; ``complete`` and ``truncated`` are set when the generator ends. At
    most one chunk (or 4 MB of unchunked messages) is held at a time. With ``strict`` (the bag
    says it was closed) a missing footer is corruption; otherwise the file may end anywhere and
    everything before the last complete record is given.
    """
    with _load(path) as handle:
        stream = _Stream(handle, path)
        magic = stream.read(8)
        if not magic:
            msg = f'{path}: empty file'
            raise BagError(msg)
        if magic != MAGIC:
            msg = f'{path}: not an MCAP file (bad magic)'
            raise BagError(msg)
        loose = _Loose()
        header = stream.read(9)
        while header:
            offset = stream.pos - len(header)
            if len(header) < 9:
                result.truncated = True
                break
            opcode, length = _RECORD.unpack(header)
            if opcode not in _KNOWN_OPCODES and opcode < 0x80:
                raise _corrupt(path, offset, f'invalid record opcode 0x{opcode:02x}')
            body = stream.read(length)
            if len(body) < length:
                result.truncated = True
                break
            header = b''
            if opcode == 0x06:
                if loose.rows:
                    yield loose.block()
                block, header = _chunk(body, offset, stream, result, path)
                yield block
                continue
            if opcode == 0x05:
                if length < 22:
                    raise _corrupt(path, offset, 'short message record')
                loose.add(body)
                if loose.size >= _LOOSE_BLOCK:
                    yield loose.block()
            elif opcode == 0x03:
                schema = _parse(Schema, body, path, offset)
                result.schemas[schema.id] = schema
            elif opcode == 0x04:
                channel = _parse(Channel, body, path, offset)
                result.channels[channel.id] = channel
            elif opcode == 0x0C:
                record = _parse(Metadata, body, path, offset)
                result.metadata[record.name] = record.metadata
            elif opcode == 0x02:
                result.complete = stream.read(8) == MAGIC
                if not result.complete:
                    result.truncated = True
                break
            header = stream.read(9)
        if loose.rows:
            yield loose.block()
        if not result.complete:
            # Read to the end: a file that ends with the magic was closed by its writer.
            while stream.read(1 << 20):
                pass
            closed_file = stream.pos >= 16 and stream.tail == MAGIC
            if strict or closed_file:
                raise _corrupt(path, stream.pos, 'file is truncated (no footer)')


def scan(path: Path, *, strict: bool) -> ScanResult:
    """Scan one MCAP file (``.mcap`` or ``.mcap.zstd``) into one table of all its messages."""
    result = ScanResult(path=path)
    found = list(blocks(path, result, strict=strict))
    result.buffer = found[0].buffer if len(found) == 1 else b''.join(b.buffer for b in found)
    if found:
        base = np.cumsum([0] + [len(b.buffer) for b in found[:-1]])
        result.channel_id = np.concatenate([b.channel_id for b in found]).astype(np.uint16)
        result.log_time = np.concatenate([b.log_time for b in found])
        result.publish_time = np.concatenate([b.publish_time for b in found])
        result.start = np.concatenate([b.start + o for b, o in zip(found, base)])
        result.end = np.concatenate([b.end + o for b, o in zip(found, base)])
    return result


def _chunk(body: bytes, offset: int, stream: _Stream, result: ScanResult,
           path: Path) -> tuple[Block, bytes]:
    """
    Decode one chunk plus the message index records that follow it.

    Returns the chunk's messages and the header of the record after the indexes (b'' at the end
    of the file), which the caller reads on from.
    """
    if len(body) < _CHUNK.size + 4:
        raise _corrupt(path, offset, 'short chunk record')
    _, _, uncompressed_size, crc = _CHUNK.unpack_from(body, 0)
    pos = _CHUNK.size
    (name_len,) = _U32.unpack_from(body, pos)
    pos += 4
    if pos + name_len + 8 > len(body):
        raise _corrupt(path, offset, 'bad chunk header')
    compression = body[pos:pos + name_len].decode('ascii', 'replace')
    pos += name_len
    (records_len,) = _U64.unpack_from(body, pos)
    pos += 8
    if pos + records_len > len(body):
        raise _corrupt(path, offset, 'chunk records run past the record end')
    records = _decompress(compression, memoryview(body)[pos:pos + records_len],
                          uncompressed_size, path, offset)
    if len(records) != uncompressed_size:
        raise _corrupt(path, offset, 'chunk size does not match its header')
    if crc and zlib.crc32(records) != crc:
        raise _corrupt(path, offset, 'chunk CRC mismatch')
    records = bytes(records)
    # Message indexes for this chunk follow it directly.
    index: list[tuple[int, bytes]] = []
    damaged = False   # an index record that does not parse: the chunk is walked instead
    while True:
        header = stream.read(9)
        if len(header) < 9:
            break
        opcode, length = _RECORD.unpack(header)
        if opcode != 0x07 or length < 6:
            break
        entry = stream.read(length)
        if len(entry) < length:
            result.truncated = True   # the file ends inside an index record
            return _located(records, index, result, path), b''
        (entries_len,) = _U32.unpack_from(entry, 2)
        if entries_len % 16 or 6 + entries_len > length:
            damaged = True
        if not damaged:
            index.append((int.from_bytes(entry[:2], 'little'), entry[6:6 + entries_len]))
    return _located(records, [] if damaged else index, result, path), header


def _located(records: bytes, index: list[tuple[int, bytes]], result: ScanResult,
             path: Path) -> Block:
    table = _indexed_chunk(records, index, result, path)
    if table is None:
        rows: list[tuple[int, int, int, int, int]] = []
        _walk(records, 0, len(records), result, path, rows)
        table = _rows_to_arrays(rows)
    return Block(records, *table)
