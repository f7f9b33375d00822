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

"""The bag writer on bags of a few messages: metadata, MCAP records, chunks, QoS, misuse."""

import os
import stat

from debc_ros.bag import BagError, Writer
from debc_ros.bag.synthetic import DEFAULT_QOS
from debc_ros.bag.writer import qos_from_dict, qos_to_dict, StoragePlugin
from mcap.reader import make_reader
import pytest
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.typesys import get_typestore, Stores
import yaml

ARRAY = 'std_msgs/msg/Float64MultiArray'
STORE = get_typestore(Stores.ROS2_JAZZY)
ARRAY_HASH = 'RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f'
KEEP_LAST = Qos(QosHistory.KEEP_LAST, 10, QosReliability.BEST_EFFORT,
                QosDurability.TRANSIENT_LOCAL, QosTime(1, 2), QosTime(3, 4),
                QosLiveliness.MANUAL_BY_TOPIC, QosTime(5, 6), True)
KEEP_LAST_DICT = {'history': 'keep_last', 'depth': 10, 'reliability': 'best_effort',
                  'durability': 'transient_local', 'deadline': {'sec': 1, 'nsec': 2},
                  'lifespan': {'sec': 3, 'nsec': 4}, 'liveliness': 'manual_by_topic',
                  'liveliness_lease_duration': {'sec': 5, 'nsec': 6},
                  'avoid_ros_namespace_conventions': True}


# A definition in rosbag2's IDL form (a separator line, then the file name and the IDL text).
IDL = ('=' * 80 + '\nIDL: my_msgs/msg/Thing\n'
       'module my_msgs { module msg { struct Thing { double x; }; }; };\n')


def _metadata(path):
    return yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']


def _mcap(path):
    with open(path, 'rb') as f:
        reader = make_reader(f)
        return (reader.get_header(), reader.get_summary(),
                {m.name: m.metadata for m in reader.iter_metadata()},
                [m for _, _, m in reader.iter_messages(log_time_order=False)])


def test_qos_profiles_in_metadata_form_and_back():
    assert qos_to_dict(KEEP_LAST) == KEEP_LAST_DICT
    assert list(qos_to_dict(KEEP_LAST)) == list(KEEP_LAST_DICT)
    assert qos_from_dict(KEEP_LAST_DICT) == KEEP_LAST
    assert qos_from_dict(qos_to_dict(DEFAULT_QOS)) == DEFAULT_QOS
    # Bag version 8 stores rmw numbers; values a policy does not know read as UNKNOWN.
    numbers = {**KEEP_LAST_DICT, 'history': 1, 'reliability': 2, 'durability': 1,
               'liveliness': 3, 'depth': '10', 'avoid_ros_namespace_conventions': 1,
               'deadline': {'sec': '1', 'nsec': 2.0}}
    assert qos_from_dict(numbers) == KEEP_LAST
    unknown = qos_from_dict({**KEEP_LAST_DICT, 'history': 'someday', 'reliability': 99,
                             'durability': None, 'liveliness': 'UNKNOWN'})
    assert (unknown.history, unknown.reliability, unknown.durability, unknown.liveliness) == (
        QosHistory.UNKNOWN, QosReliability.UNKNOWN, QosDurability.UNKNOWN,
        QosLiveliness.UNKNOWN)


@pytest.mark.parametrize('change', [{'depth': None}, {'deadline': {'sec': 1}},
                                    {'lifespan': 'never'}, {'depth': 'ten'}])
def test_a_malformed_qos_profile_is_one_bag_error(change):
    data = {**KEEP_LAST_DICT, **change}
    with pytest.raises(BagError, match=r"^malformed QoS profile \{'history': 'keep_last', .*: "):
        qos_from_dict(data)
    data = dict(KEEP_LAST_DICT)
    del data['liveliness']
    with pytest.raises(BagError, match=r"^malformed QoS profile .*: 'liveliness'$"):
        qos_from_dict(data)


def test_a_small_bag_in_full(tmp_path, monkeypatch):
    monkeypatch.delenv('ROS_DISTRO', raising=False)
    path = tmp_path / 'small'
    with Writer(path) as writer:
        first = writer.add_topic('/a', ARRAY, offered_qos_profiles=[KEEP_LAST])
        second = writer.add_topic('/b', ARRAY)
        writer.add_offered_qos(second, [DEFAULT_QOS, DEFAULT_QOS])
        writer.add_offered_qos(second, [DEFAULT_QOS, KEEP_LAST])
        for stamp, conn in ((500, first), (200, second), (900, first)):
            writer.write(conn, stamp, b'\0\1\0\0' + bytes(12))
        writer.write(second, 700, memoryview(b'\0\1\0\0' + bytes(12)), publish_time=650)
    info = _metadata(path)
    entry = {'path': 'small.mcap', 'starting_time': {'nanoseconds_since_epoch': 200},
             'duration': {'nanoseconds': 700}, 'message_count': 4}

    def topic(name, profiles, count):
        return {'topic_metadata': {'name': name, 'type': ARRAY, 'serialization_format': 'cdr',
                                   'offered_qos_profiles': profiles,
                                   'type_description_hash': ARRAY_HASH},
                'message_count': count}

    assert info == {
        'version': 9, 'storage_identifier': 'mcap', 'duration': {'nanoseconds': 700},
        'starting_time': {'nanoseconds_since_epoch': 200}, 'message_count': 4,
        'topics_with_message_count': [topic('/a', [KEEP_LAST_DICT], 2),
                                      topic('/b', [qos_to_dict(DEFAULT_QOS), KEEP_LAST_DICT],
                                            2)],
        'compression_format': '', 'compression_mode': '', 'relative_file_paths': ['small.mcap'],
        'files': [entry], 'custom_data': None, 'ros_distro': 'jazzy'}
    header, summary, metadata, messages = _mcap(path / 'small.mcap')
    assert header.profile == 'ros2' and header.library.startswith('debc_ros rosbags-')
    assert yaml.safe_load(metadata['rosbag2']['serialized_metadata']) == info
    assert [(s.name, s.encoding) for s in summary.schemas.values()] == [(ARRAY, 'ros2msg')]
    assert summary.schemas[1].data.decode() == STORE.generate_msgdef(ARRAY, ros_version=2)[0]
    channels = {c.topic: c for c in summary.channels.values()}
    assert yaml.safe_load(channels['/a'].metadata['offered_qos_profiles']) == [KEEP_LAST_DICT]
    # Offers seen after the topic was added reach metadata.yaml only.
    assert channels['/b'].metadata == {'offered_qos_profiles': '[]',
                                       'topic_type_hash': ARRAY_HASH}
    assert {c.message_encoding for c in channels.values()} == {'cdr'}
    assert [(m.log_time, m.publish_time) for m in messages] == [(500, 500), (200, 200),
                                                                (900, 900), (700, 650)]
    assert [m.channel_id for m in messages] == [channels[t].id for t in ('/a', '/b', '/a', '/b')]
    assert {m.data for m in messages} == {b'\0\1\0\0' + bytes(12)}
    assert [c.compression for c in summary.chunk_indexes] == ['']


def test_an_empty_bag_starts_at_0_and_the_distro_comes_from_the_environment(
        tmp_path, monkeypatch):
    monkeypatch.setenv('ROS_DISTRO', 'rolling')
    with Writer(tmp_path / 'empty') as writer:
        writer.add_topic('/a', ARRAY)
        writer.set_custom_data('key', 'value')
    info = _metadata(tmp_path / 'empty')
    assert info['starting_time'] == {'nanoseconds_since_epoch': 0}
    assert info['duration'] == {'nanoseconds': 0} and info['message_count'] == 0
    assert info['custom_data'] == {'key': 'value'} and info['ros_distro'] == 'rolling'
    assert info['topics_with_message_count'][0]['message_count'] == 0


def test_chunks_close_at_the_chunk_size(tmp_path):
    data = b'\0\1\0\0' + bytes(65)     # 69 bytes: 100 with the record overhead
    with Writer(tmp_path / 'chunks', chunk_size=301) as writer:
        conn = writer.add_topic('/a', ARRAY)
        for k in range(10):
            writer.write(conn, k, data)
            if k == 5:
                writer.flush()
    _, summary, _, messages = _mcap(tmp_path / 'chunks' / 'chunks.mcap')
    # The message that reaches the chunk size closes its chunk (4 here); an explicit flush
    # closes one early; each flush starts the count anew.
    assert [(c.message_start_time, c.message_end_time) for c in summary.chunk_indexes] == [
        (0, 3), (4, 5), (6, 9)]
    assert len(messages) == 10


def test_chunk_compression_and_a_definition_given_as_idl(tmp_path):
    with Writer(tmp_path / 'zstd', compression='chunk') as writer:
        conn = writer.add_topic('/a', 'my_msgs/msg/Thing', type_hash='RIHS01_' + '0' * 64,
                                msgdef=IDL)
        writer.write(conn, 1, b'\0\1\0\0' + bytes(8))
    info = _metadata(tmp_path / 'zstd')
    assert info['compression_mode'] == '' and info['compression_format'] == ''
    _, summary, _, messages = _mcap(tmp_path / 'zstd' / 'zstd.mcap')
    assert [c.compression for c in summary.chunk_indexes] == ['zstd'] and len(messages) == 1
    assert [s.encoding for s in summary.schemas.values()] == ['ros2idl']
    assert info['topics_with_message_count'][0]['topic_metadata']['type_description_hash'] == \
        'RIHS01_' + '0' * 64


def test_file_compression_leaves_only_the_compressed_file(tmp_path):
    path = tmp_path / 'file'
    with Writer(path, compression='file') as writer:
        writer.write(writer.add_topic('/a', ARRAY), 5, b'\0\1\0\0' + bytes(12))
    assert sorted(p.name for p in path.iterdir()) == ['file.mcap.zstd', 'metadata.yaml']
    info = _metadata(path)
    assert (info['compression_format'], info['compression_mode']) == ('zstd', 'FILE')
    assert info['relative_file_paths'] == ['file.mcap.zstd']
    assert info['files'][0]['path'] == 'file.mcap.zstd'


def test_misuse_is_one_bag_error(tmp_path):
    for kwargs, message in (
            ({'compression': 'message'}, "compression 'message' is not one of none, chunk, file"),
            ({'version': 8}, 'bag version 8 is not supported; rosbag2 Jazzy writes version 9'),
            ({'chunk_size': 0}, 'chunk size must be positive, got 0'),
            ({'storage_plugin': StoragePlugin.SQLITE3},
             'storage plugin sqlite3 is not supported; use mcap')):
        with pytest.raises(BagError, match=f'^{message}$'):
            Writer(tmp_path / 'x', **kwargs)
    assert Writer(tmp_path / 'x', chunk_size=1).chunk_size == 1
    late = Writer(tmp_path / 'late')
    (tmp_path / 'late').mkdir()
    with pytest.raises(BagError, match=f'^{tmp_path / "late"} exists already, not '
                                       'overwriting$'):
        late.open()
    blocker = tmp_path / 'file'
    blocker.write_text('')
    with pytest.raises(BagError, match=f'^cannot create bag {blocker / "bag"}: Not a '
                                       'directory$'):
        Writer(blocker / 'bag').open()
    writer = Writer(tmp_path / 'unopened')
    with pytest.raises(BagError, match=f'^bag {tmp_path / "unopened"} is not open$'):
        writer.write(None, 1, b'')
    writer.flush()      # no-ops on a bag that is not open
    writer.close()
    with Writer(tmp_path / 'w') as writer:
        for msgtype in ('nope_msgs/msg/Nope', 'nope'):
            with pytest.raises(BagError, match=f'^unknown message type {msgtype}; pass its '
                                               'definition$'):
                writer.add_topic('/x', msgtype)
        with pytest.raises(BagError, match='^unknown message type nope_msgs/msg/Nope; pass '
                                           'its RIHS01 hash$'):
            writer.add_topic('/x', 'nope_msgs/msg/Nope', msgdef='float64 x')
        conn = writer.add_topic('/x', ARRAY)
        with pytest.raises(BagError, match='^Connection can only be added once'):
            writer.add_topic('/x', ARRAY)
    with Writer(tmp_path / 'v') as other:
        foreign = other.add_topic('/y', ARRAY)
        other.add_topic('/z', ARRAY)
        with Writer(tmp_path / 'u') as writer:
            writer.add_topic('/y', ARRAY)
            for stranger in (foreign, conn):
                with pytest.raises(BagError, match=f'^topic {stranger.topic} was not added to '
                                                   f'bag {tmp_path / "u"}$'):
                    writer.write(stranger, 1, b'\0\1\0\0')


def test_metadata_yaml_text_is_block_style_in_rosbag2_order_without_wrapping(
        tmp_path, monkeypatch):
    monkeypatch.delenv('ROS_DISTRO', raising=False)
    note = 'a long note ' * 20
    with Writer(tmp_path / 'text') as writer:
        conn = writer.add_topic('/a', ARRAY)
        writer.write(conn, 7, b'\0\1\0\0' + bytes(12))
        writer.set_custom_data('note', note)
    # One message: the bag starts at its time and lasts 0 ns.
    assert (tmp_path / 'text' / 'metadata.yaml').read_text() == f"""\
rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 0
  starting_time:
    nanoseconds_since_epoch: 7
  message_count: 1
  topics_with_message_count:
  - topic_metadata:
      name: /a
      type: {ARRAY}
      serialization_format: cdr
      offered_qos_profiles: []
      type_description_hash: {ARRAY_HASH}
    message_count: 1
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - text.mcap
  files:
  - path: text.mcap
    starting_time:
      nanoseconds_since_epoch: 7
    duration:
      nanoseconds: 0
    message_count: 1
  custom_data:
    note: '{note}'
  ros_distro: jazzy
"""


def test_the_typestore_is_built_once(monkeypatch):
    from debc_ros.bag import writer
    monkeypatch.setattr(writer, '_TYPESTORE', None)
    store = writer._typestore()
    assert store is writer._typestore()
    assert store.hash_rihs01(ARRAY) == ARRAY_HASH
    # Jazzy definitions are ROS 2's: a header stamp is a builtin_interfaces/Time.
    assert 'builtin_interfaces/Time stamp' in store.generate_msgdef(
        'sensor_msgs/msg/JointState', ros_version=2)[0]


def test_schemas_are_ros2_definitions_and_chunks_carry_crcs(tmp_path):
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader
    import zlib
    with Writer(tmp_path / 'js') as writer:
        conn = writer.add_topic('/j', 'sensor_msgs/msg/JointState')
        writer.write(conn, 1, b'\0\1\0\0' + bytes(40))
    _, summary, _, _ = _mcap(tmp_path / 'js' / 'js.mcap')
    (schema,) = summary.schemas.values()
    assert 'MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp' in schema.data.decode()
    with open(tmp_path / 'js' / 'js.mcap', 'rb') as f:
        chunks = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]
    assert chunks and all(c.uncompressed_crc == zlib.crc32(c.data) != 0 for c in chunks)


def test_closing_twice_and_flushing_a_closed_bag_do_nothing(tmp_path):
    writer = Writer(tmp_path / 'twice')
    writer.open()
    writer.add_topic('/a', ARRAY)
    writer.close()
    before = (tmp_path / 'twice' / 'metadata.yaml').read_text()
    writer.close()
    writer.flush()
    assert (tmp_path / 'twice' / 'metadata.yaml').read_text() == before


def test_a_bag_directory_is_created_with_its_parents_as_rosbag2_does(tmp_path):
    old = os.umask(0)
    try:
        with Writer(tmp_path / 'a' / 'b' / 'bag') as writer:
            writer.add_topic('/a', ARRAY)
    finally:
        os.umask(old)
    assert (tmp_path / 'a' / 'b' / 'bag' / 'metadata.yaml').is_file()
    assert stat.S_IMODE((tmp_path / 'a' / 'b' / 'bag').stat().st_mode) == 0o755


def test_a_chunk_closes_on_reaching_the_chunk_size_and_only_then(tmp_path):
    data = b'\0\1\0\0' + bytes(65)     # 100 bytes with the record overhead
    for chunk_size, chunks in ((300, [(0, 2), (3, 5)]), (4 * 2**20, [(0, 5)])):
        path = tmp_path / f'c{chunk_size}'
        payload = data if chunk_size == 300 else b'\0\1\0\0' + bytes(2**20 - 4)
        with Writer(path, chunk_size=chunk_size) as writer:
            conn = writer.add_topic('/a', ARRAY)
            for k in range(6 if chunk_size == 300 else 3):
                writer.write(conn, k, payload)
        _, summary, _, _ = _mcap(path / f'{path.name}.mcap')
        spans = [(c.message_start_time, c.message_end_time) for c in summary.chunk_indexes]
        assert spans == (chunks if chunk_size == 300 else [(0, 2)])
