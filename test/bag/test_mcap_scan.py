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

"""The sequential MCAP scan on small hand-made files: layouts, damage, compression, indexes."""

from pathlib import Path
import struct
import zlib

from debc_ros.bag import BagError
from debc_ros.bag._mcap_scan import MAGIC, scan
from mcap.writer import CompressionType, IndexType, Writer
import pytest
import zstandard

SCHEMA = b'float64 x'


def write(path: Path, n=6, channels=2, **kwargs) -> bytes:
    """Write n messages alternating over the channels: payload k repeated k + 1 times."""
    with path.open('wb') as f:
        writer = Writer(f, **{'compression': CompressionType.NONE, **kwargs})
        writer.start(profile='ros2', library='test')
        schema = writer.register_schema('pkg/msg/X', 'ros2msg', SCHEMA)
        ids = [writer.register_channel(f'/c{c}', 'cdr', schema, {'k': str(c)})
               for c in range(channels)]
        for k in range(n):
            writer.add_message(ids[k % channels], log_time=100 + k, publish_time=50 + k,
                               data=bytes([k]) * (k + 1), sequence=k)
        writer.add_metadata('rosbag2', {'serialized_metadata': 'x: 1'})
        writer.finish()
    return path.read_bytes()


def payloads(result) -> list[bytes]:
    return [bytes(result.buffer[a:b]) for a, b in zip(result.start, result.end)]


def check(result, n=6, channels=2):
    """Every message in file order with its channel, times and payload."""
    assert payloads(result) == [bytes([k]) * (k + 1) for k in range(n)]
    assert result.channel_id.tolist() == [1 + k % channels for k in range(n)]
    assert result.log_time.tolist() == [100 + k for k in range(n)]
    assert result.publish_time.tolist() == [50 + k for k in range(n)]
    assert [str(a.dtype) for a in (result.channel_id, result.log_time, result.publish_time,
                                   result.start, result.end)] == ['uint16'] + ['int64'] * 4
    assert {cid: c.topic for cid, c in result.channels.items()} == {
        1 + c: f'/c{c}' for c in range(channels)}
    assert result.channels[1].metadata == {'k': '0'}
    assert [(s.id, s.name, s.data) for s in result.schemas.values()] == [
        (1, 'pkg/msg/X', SCHEMA)]


@pytest.mark.parametrize('kwargs', [
    {}, {'compression': CompressionType.ZSTD}, {'compression': CompressionType.LZ4},
    {'chunk_size': 40}, {'index_types': IndexType.NONE}, {'index_types': IndexType.NONE,
                                                          'chunk_size': 40},
    {'use_chunking': False}, {'enable_crcs': False}])
def test_every_layout_gives_every_message(tmp_path, kwargs):
    write(tmp_path / 'a.mcap', **kwargs)
    for strict in (True, False):
        result = scan(tmp_path / 'a.mcap', strict=strict)
        check(result)
        assert result.complete and not result.truncated and result.path == tmp_path / 'a.mcap'
        assert result.metadata == {'rosbag2': {'serialized_metadata': 'x: 1'}}


def test_a_compressed_file_and_an_empty_one(tmp_path):
    data = write(tmp_path / 'a.mcap')
    (tmp_path / 'a.mcap.zstd').write_bytes(zstandard.ZstdCompressor().compress(data))
    check(scan(tmp_path / 'a.mcap.zstd', strict=True))
    write(tmp_path / 'none.mcap', n=0)
    result = scan(tmp_path / 'none.mcap', strict=True)
    assert result.complete and result.buffer == b'' and result.channel_id.size == 0
    assert result.log_time.dtype == 'int64' and result.channel_id.dtype == 'uint16'


def test_a_file_cut_anywhere_gives_the_messages_before_the_cut(tmp_path):
    data = write(tmp_path / 'full.mcap', use_chunking=False)
    ends = [data.index(bytes([k]) * (k + 1), 40) + k + 1 for k in range(6)]
    for cut in (ends[2], ends[2] + 1, ends[2] + 9, ends[3] - 1):
        path = tmp_path / f'cut{cut}.mcap'
        path.write_bytes(data[:cut])
        result = scan(path, strict=False)
        assert not result.complete and result.truncated == (cut != ends[2])
        check(result, n=3 if cut < ends[3] else 4)
        with pytest.raises(BagError, match=f'^{path}: corrupt MCAP at byte {ends[2]}: file is '
                                           r'truncated \(no footer\)$'
                           if cut == ends[2] else 'file is truncated'):
            scan(path, strict=True)
    # Cut exactly after the record header of the footer: 9 bytes of it, no body.
    footer = data.rindex(b'\x02', 0, len(data) - 8 - 20)
    path = tmp_path / 'footer.mcap'
    path.write_bytes(data[:footer + 9])
    assert scan(path, strict=False).truncated


def test_a_footer_without_the_closing_magic_is_truncated(tmp_path):
    data = write(tmp_path / 'full.mcap')
    path = tmp_path / 'open.mcap'
    path.write_bytes(data[:-8])
    result = scan(path, strict=False)
    assert not result.complete and result.truncated
    check(result)
    with pytest.raises(BagError, match='file is truncated'):
        scan(path, strict=True)
    # A file that ends with the magic was closed: its missing footer is corruption.
    path.write_bytes(data[:-29] + MAGIC)
    with pytest.raises(BagError, match='file is truncated'):
        scan(path, strict=False)


@pytest.mark.parametrize('content, message', [
    (b'', 'empty file'), (b'\x89MCAP', r'not an MCAP file \(bad magic\)'),
    (b'\x89MCAP1\r\n' + bytes(20), r'not an MCAP file \(bad magic\)'),
])
def test_not_mcap(tmp_path, content, message):
    path = tmp_path / 'x.mcap'
    path.write_bytes(content)
    with pytest.raises(BagError, match=f'^{path}: {message}$'):
        scan(path, strict=False)


def test_unreadable_files(tmp_path):
    with pytest.raises(BagError, match=f'^{tmp_path / "no.mcap"}: no such file$'):
        scan(tmp_path / 'no.mcap', strict=False)
    (tmp_path / 'dir.mcap').mkdir()
    with pytest.raises(BagError, match=f'^{tmp_path / "dir.mcap"}: cannot read '
                                       r'\(Is a directory\)$'):
        scan(tmp_path / 'dir.mcap', strict=False)
    (tmp_path / 'bad.mcap.zstd').write_bytes(b'not zstd at all')
    with pytest.raises(BagError, match=f'^{tmp_path / "bad.mcap.zstd"}: cannot decompress '):
        scan(tmp_path / 'bad.mcap.zstd', strict=False)


def record(opcode: int, body: bytes) -> bytes:
    return struct.pack('<BQ', opcode, len(body)) + body


def message(cid: int, log: int, data: bytes) -> bytes:
    return record(0x05, struct.pack('<HIQQ', cid, 0, log, log) + data)


def chunk(records: bytes, compression: str = '', crc: int | None = None,
          size: int | None = None, payload: bytes | None = None) -> bytes:
    payload = records if payload is None else payload
    name = compression.encode()
    return record(0x06, struct.pack('<QQQI', 0, 0, len(records) if size is None else size,
                                    zlib.crc32(records) if crc is None else crc)
                  + struct.pack('<I', len(name)) + name + struct.pack('<Q', len(payload))
                  + payload)


def index(cid: int, offsets: list[int]) -> bytes:
    entries = b''.join(struct.pack('<QQ', k, off) for k, off in enumerate(offsets))
    return record(0x07, struct.pack('<HI', cid, len(entries)) + entries)


def mcap(path: Path, *records: bytes) -> Path:
    """Write an unfinished file: magic, header, then the records (no footer)."""
    header = record(0x01, struct.pack('<I', 4) + b'ros2' + struct.pack('<I', 0))
    path.write_bytes(MAGIC + header + b''.join(records))
    return path


def test_an_index_is_trusted_only_where_it_points_at_whole_message_records(tmp_path):
    # A schema record long enough to pass for a message, indexed as one: no message.
    schema = record(0x03, struct.pack('<HI', 1, 30) + b'p' * 30 + struct.pack('<I', 0)
                    + struct.pack('<I', 0))
    path = mcap(tmp_path / 'a.mcap', chunk(schema) + index(1, [0]))
    result = scan(path, strict=False)
    assert result.channel_id.size == 0 and result.schemas[1].name == 'p' * 30
    # A short message record, or one running past the chunk, indexed: the walk finds it.
    good = message(1, 7, b'ab')
    for bad, text in ((record(0x05, bytes(21)), 'short message record'),
                      (message(1, 8, b'cd')[:-1], 'record runs past the chunk end')):
        path = mcap(tmp_path / 'b.mcap', chunk(good + bad) + index(1, [0, len(good)]))
        with pytest.raises(BagError, match=f'^{path}: corrupt MCAP at byte {len(good)}: '
                                           f'{text}$'):
            scan(path, strict=False)
    # An empty record just fits at the end of a chunk.
    path = mcap(tmp_path / 'c.mcap', chunk(good + record(0x81, b'')) + index(1, [0]))
    assert payloads(scan(path, strict=False)) == [b'ab']


def test_receive_times_of_this_century_are_exact(tmp_path):
    stamp = 1_765_000_000_123_456_789
    with (tmp_path / 'a.mcap').open('wb') as f:
        writer = Writer(f, compression=CompressionType.NONE)
        writer.start()
        cid = writer.register_channel('/a', 'cdr', 0)
        for k in range(3):
            writer.add_message(cid, log_time=stamp + k, publish_time=stamp - k, data=b'x')
        writer.finish()
    result = scan(tmp_path / 'a.mcap', strict=True)
    assert result.log_time.tolist() == [stamp, stamp + 1, stamp + 2]
    assert result.publish_time.tolist() == [stamp, stamp - 1, stamp - 2]


def test_hand_made_records_and_indexes(tmp_path):
    m0, m1, m2 = message(1, 7, b'ab'), message(2, 8, b'c'), message(1, 9, b'')
    records = m0 + m1 + m2
    offsets = [0, len(m0), len(m0) + len(m1)]
    custom = record(0x81, b'anything')
    for tail in (index(1, [offsets[0], offsets[2]]) + index(2, [offsets[1]]),
                 index(1, [offsets[0], offsets[2]]),      # incomplete: channel 2 unindexed
                 index(2, [offsets[1]]) + custom + index(1, [offsets[0], offsets[2]]),
                 index(1, [offsets[0] + 1]),               # points off a record
                 index(1, [len(records) - 20]),            # runs past the chunk
                 record(0x07, struct.pack('<HI', 1, 15) + bytes(15)),  # ragged entries
                 record(0x07, b'\x01\x00'),                # shorter than an index
                 index(1, []),                             # no entries
                 index(1, [offsets[0], offsets[0]]) + index(2, [offsets[1]]),  # repeated
                 index(1, [offsets[0], offsets[2], offsets[2]]) + index(2, [offsets[1]]),
                 b''):
        path = mcap(tmp_path / 'hand.mcap', chunk(records) + tail, custom, message(3, 10, b'xyz'))
        result = scan(path, strict=False)
        assert payloads(result) == [b'ab', b'c', b'', b'xyz'], tail
        assert result.channel_id.tolist() == [1, 2, 1, 3]
        assert result.log_time.tolist() == [7, 8, 9, 10] == result.publish_time.tolist()
        assert not result.truncated and not result.complete


@pytest.mark.parametrize('records, message', [
    (lambda: record(0x30, b''), 'invalid record opcode 0x30'),
    (lambda: record(0x05, bytes(21)), 'short message record'),
    (lambda: record(0x06, bytes(31)), 'short chunk record'),
    (lambda: record(0x06, struct.pack('<QQQI', 0, 0, 0, 0) + struct.pack('<I', 50) + bytes(8)),
     'bad chunk header'),
    (lambda: record(0x06, struct.pack('<QQQI', 0, 0, 2, 0) + struct.pack('<I', 0)
                    + struct.pack('<Q', 3) + b'ab'), 'chunk records run past the record end'),
    (lambda: chunk(b'ab', size=3), 'chunk size does not match its header'),
    (lambda: chunk(b'ab', crc=1), 'chunk CRC mismatch'),
    (lambda: chunk(b'ab', compression='zstd'),
     r'cannot decompress zstd chunk \(.+\)'),
    (lambda: chunk(b'ab', compression='lz4'), r'cannot decompress lz4 chunk \(.+\)'),
    (lambda: record(0x04, b'\x01'), r'bad Channel record \(.+\)'),
    (lambda: record(0x0C, b'\x01'), r'bad Metadata record \(.+\)'),
])
def test_damaged_records_are_named_with_their_offset(tmp_path, records, message):
    path = mcap(tmp_path / 'bad.mcap', record(0x81, b''), records())
    at = len(MAGIC) + 9 + 12 + 9
    with pytest.raises(BagError, match=f'^{path}: corrupt MCAP at byte {at}: {message}$'):
        scan(path, strict=False)


@pytest.mark.parametrize('records, text', [
    (bytes(5), 'record header runs past the chunk end'),
    (record(0x05, bytes(30))[:-1], 'record runs past the chunk end'),
    (record(0x05, bytes(21)), 'short message record'),
    (record(0x03, b'\x01'), r'bad Schema record \(.+\)'),
    (record(0x04, b'\x01'), r'bad Channel record \(.+\)'),
])
def test_damage_inside_a_chunk_is_named_with_its_offset_there(tmp_path, records, text):
    # Offsets inside a chunk count from the start of its records: the damage follows a
    # 33-byte message record.
    path = mcap(tmp_path / 'bad.mcap', chunk(message(1, 1, b'ok') + records))
    with pytest.raises(BagError, match=f'^{path}: corrupt MCAP at byte 33: {text}$'):
        scan(path, strict=False)


def test_an_unknown_chunk_compression(tmp_path):
    path = mcap(tmp_path / 'bz.mcap', chunk(b'ab', compression='bz2'))
    with pytest.raises(BagError, match=f"^{path}: unsupported chunk compression 'bz2'$"):
        scan(path, strict=False)


def test_definitions_inside_chunks(tmp_path):
    data = write(tmp_path / 'a.mcap', repeat_schemas=False, repeat_channels=False)
    assert data.count(b'pkg/msg/X') == 1 and data.count(b'/c1') == 1   # in the chunk only
    check(scan(tmp_path / 'a.mcap', strict=True))


def test_chunk_headers_at_their_limits(tmp_path):
    head = struct.pack('<QQQI', 0, 0, 0, 0)
    cases = ((record(0x06, head + struct.pack('<I', 0)), 'bad chunk header'),
             (record(0x06, head + struct.pack('<I', 0) + bytes(7)), 'bad chunk header'),
             (record(0x06, head + struct.pack('<I', 1) + b'z' + bytes(7)), 'bad chunk header'))
    for records, text in cases:
        path = mcap(tmp_path / 'a.mcap', records)
        with pytest.raises(BagError, match=f'^{path}: corrupt MCAP at byte 29: {text}$'):
            scan(path, strict=False)
    # The smallest chunk: no compression name, no records.
    path = mcap(tmp_path / 'b.mcap', record(0x06, head + struct.pack('<I', 0) + bytes(8)),
                message(1, 5, b'a'))
    assert payloads(scan(path, strict=False)) == [b'a']
    # A name that is not ASCII is reported with replacement characters ('é' is 2 bytes).
    path = mcap(tmp_path / 'c.mcap', chunk(b'ab', compression='é'))
    with pytest.raises(BagError, match=f'^{path}: unsupported chunk compression '
                                       "'\ufffd\ufffd'$"):
        scan(path, strict=False)


def test_a_zstd_chunk_without_its_size_in_the_frame(tmp_path):
    records = message(1, 5, b'abc') + message(1, 6, b'd')
    payload = zstandard.ZstdCompressor(write_content_size=False).compress(records)
    path = mcap(tmp_path / 'a.mcap', chunk(records, compression='zstd', payload=payload))
    assert payloads(scan(path, strict=False)) == [b'abc', b'd']


def test_the_smallest_files_and_what_follows_the_footer(tmp_path):
    path = tmp_path / 'a.mcap'
    path.write_bytes(MAGIC)
    result = scan(path, strict=False)
    assert not result.complete and not result.truncated and result.channel_id.size == 0
    path.write_bytes(MAGIC + MAGIC)
    with pytest.raises(BagError, match='file is truncated'):
        scan(path, strict=False)
    data = write(tmp_path / 'full.mcap', n=2)
    path.write_bytes(data + b'\0')
    assert scan(path, strict=True).complete
    path.write_bytes(data[:-8] + bytes(8))
    result = scan(path, strict=False)
    assert not result.complete and result.truncated


def test_custom_records_empty_messages_and_damaged_schemas(tmp_path):
    path = mcap(tmp_path / 'a.mcap', record(0x80, b'x'), message(1, 5, b''),
                message(1, 6, b'z'))
    assert payloads(scan(path, strict=False)) == [b'', b'z']
    path = mcap(tmp_path / 'b.mcap', record(0x03, b'\x01'))
    with pytest.raises(BagError, match=f'^{path}: corrupt MCAP at byte 29: bad Schema record'):
        scan(path, strict=False)
    # A short message record between indexed messages: the walk finds it.
    good, short = message(1, 7, b'ab'), record(0x05, bytes(21))
    path = mcap(tmp_path / 'c.mcap', chunk(good + short + good)
                + index(1, [0, len(good), len(good) + len(short)]))
    with pytest.raises(BagError, match=f'at byte {len(good)}: short message record$'):
        scan(path, strict=False)
