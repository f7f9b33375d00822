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

"""The reader on bags of a few hand-made messages: locating, topics, decoding, names, times."""

from pathlib import Path

from bag_messages import ARRAY, array, CLOCK, clock, JOINT_STATE, joint_state
from debc_ros.bag import BagError, open_bag, read_run, Writer
import numpy as np
import pytest
import yaml

HASH = 'RIHS01_' + '1' * 64


def write(path: Path, topics: dict, **kwargs) -> Path:
    """Write {topic: (type, [(receive ns, cdr bytes), ...])}; messages in the order given."""
    with Writer(path, **kwargs) as writer:
        conns = {name: writer.add_topic(name, msgtype) for name, (msgtype, _) in topics.items()}
        rows = sorted(((t, name, data) for name, (_, msgs) in topics.items()
                       for t, data in msgs), key=lambda row: row[0])
        for t, name, data in rows:
            writer.write(conns[name], t, data)
    return path


def metadata(path: Path) -> dict:
    return yaml.safe_load((path / 'metadata.yaml').read_text())


def set_metadata(path: Path, doc) -> None:
    (path / 'metadata.yaml').write_text(yaml.safe_dump(doc))


def states(n=3, start=0):
    return [(10**9 + k, joint_state(sec=k, nanosec=500, position=(k, -k), velocity=(1.0, 2.0)))
            for k in range(start, start + n)]


def test_a_bag_opens_by_directory_metadata_file_or_lone_mcap(tmp_path):
    path = write(tmp_path / 'b', {'/joint_states': (JOINT_STATE, states())})
    for where in (path, path / 'metadata.yaml', str(path)):
        bag = open_bag(where)
        assert bag.path == path and bag.files == [path / 'b.mcap'] and bag.closed
        assert bag.metadata == metadata(path)['rosbag2_bagfile_information']
    lone = open_bag(path / 'b.mcap')
    assert lone.path == path / 'b.mcap' and lone.files == [path / 'b.mcap']
    assert lone.metadata is None and not lone.closed and not lone.truncated
    (path / 'metadata.yaml').unlink()
    (path / 'a.mcap').write_bytes((path / 'b.mcap').read_bytes())
    bag = open_bag(path)
    assert bag.files == [path / 'a.mcap', path / 'b.mcap'] and not bag.closed
    assert bag.topics['/joint_states'].message_count == 6


@pytest.mark.parametrize('edit, message', [
    (lambda info: info.update(storage_identifier='sqlite4'),
     "storage 'sqlite4' is not supported, only mcap and sqlite3"),
    (lambda info: info.pop('storage_identifier'),
     'storage None is not supported, only mcap and sqlite3'),
    (lambda info: info.update(relative_file_paths=[]), 'lists no storage files'),
    (lambda info: info.update(relative_file_paths='b.mcap'), 'lists no storage files'),
    (lambda info: info.pop('relative_file_paths'), 'lists no storage files'),
    (lambda info: info.update(relative_file_paths=['x.mcap', 'b.mcap', 'y.mcap']),
     'storage file missing: x.mcap, y.mcap'),
])
def test_what_metadata_yaml_must_say(tmp_path, edit, message):
    path = write(tmp_path / 'b', {'/joint_states': (JOINT_STATE, states())})
    doc = metadata(path)
    edit(doc['rosbag2_bagfile_information'])
    set_metadata(path, doc)
    where = path / 'metadata.yaml' if 'storage files' in message else path
    with pytest.raises(BagError, match=f'^{where}: {message}$'):
        open_bag(path)


@pytest.mark.parametrize('content, message', [
    (b'rosbag2_bagfile_information: [unclosed\n', r'unreadable metadata \(while parsing '),
    (b'\xff\xfe', r"unreadable metadata \('utf-8' codec can't decode"),
    (b'- a list\n', r'not rosbag2 metadata \(no rosbag2_bagfile_information\)$'),
    (b'rosbag2_bagfile_information: 3\n', r'not rosbag2 metadata'),
])
def test_unreadable_metadata(tmp_path, content, message):
    path = write(tmp_path / 'b', {'/joint_states': (JOINT_STATE, states())})
    (path / 'metadata.yaml').write_bytes(content)
    with pytest.raises(BagError, match=f'^{path / "metadata.yaml"}: {message}'):
        open_bag(path)
    (path / 'metadata.yaml').unlink()
    (path / 'metadata.yaml').mkdir()
    (path / 'b.mcap').rename(path / 'b.txt')
    with pytest.raises(BagError, match=f'^{path}: not a bag '):
        open_bag(path)


def test_missing_paths(tmp_path):
    with pytest.raises(BagError, match=f'^{tmp_path / "no"}: no such file or directory$'):
        open_bag(tmp_path / 'no')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagError, match=f'^{tmp_path / "empty"}: not a bag \\(no metadata.yaml '
                                       'and no .mcap file\\)$'):
        open_bag(tmp_path / 'empty')


def test_topics_come_from_the_files_and_metadata(tmp_path):
    path = write(tmp_path / 'b', {'/joint_states': (JOINT_STATE, states(4)),
                                  '/clock': (CLOCK, [(5, clock(1))]),
                                  '/quiet': (ARRAY, [])})
    bag = open_bag(path)
    assert list(bag.topics) == ['/clock', '/joint_states', '/quiet']
    js = bag.topics['/joint_states']
    assert (js.name, js.msgtype, js.message_count) == ('/joint_states', JOINT_STATE, 4)
    assert js.type_description_hash.startswith('RIHS01_') and js.offered_qos_profiles == ()
    assert bag.topics['/quiet'].message_count == 0 and bag.message_count == 5
    assert not bag.warnings
    # Metadata wins for QoS and hash; a topic listed only there has no messages; a count that
    # disagrees is a warning.
    doc = metadata(path)
    topics = doc['rosbag2_bagfile_information']['topics_with_message_count']
    (entry,) = [e for e in topics if e['topic_metadata']['name'] == '/joint_states']
    entry['topic_metadata'].update(offered_qos_profiles='- depth: 3\n',
                                   type_description_hash=HASH)
    entry['message_count'] = 7
    topics.append({'topic_metadata': {'name': '/listed', 'type': 'x_msgs/msg/Y'},
                   'message_count': 0})
    topics.append({'topic_metadata': {'type': 'nameless'}})
    topics.append('not a mapping')
    set_metadata(path, doc)
    bag = open_bag(path)
    assert list(bag.topics) == ['/clock', '/joint_states', '/listed', '/quiet']
    js = bag.topics['/joint_states']
    assert js.offered_qos_profiles == ({'depth': 3},) and js.type_description_hash == HASH
    assert bag.topics['/listed'].msgtype == 'x_msgs/msg/Y'
    assert bag.topics['/listed'].message_count == 0
    assert bag.warnings == ['/joint_states: metadata.yaml lists 7 messages, read 4']
    assert bag.decode('/listed') is None and bag.decode('/quiet') is None
    assert bag.decode('/nowhere') is None


@pytest.mark.parametrize('profiles, expected', [
    ('', ()), ('  ', ()), ('[unclosed', ()), ('3', ()), (None, ()),
    ([{'depth': 1}, 'junk', {'depth': 2}], ({'depth': 1}, {'depth': 2})),
    ('- depth: 1\n- 2\n', ({'depth': 1},)),
])
def test_offered_qos_profiles_are_read_leniently(tmp_path, profiles, expected):
    path = write(tmp_path / 'b', {'/joint_states': (JOINT_STATE, states())})
    doc = metadata(path)
    doc['rosbag2_bagfile_information']['topics_with_message_count'][0]['topic_metadata'][
        'offered_qos_profiles'] = profiles
    set_metadata(path, doc)
    assert open_bag(path).topics['/joint_states'].offered_qos_profiles == expected


def test_messages_and_first_times(tmp_path):
    path = write(tmp_path / 'b', {'/joint_states': (JOINT_STATE, states(3)),
                                  '/clock': (CLOCK, [(10**9 + 1, clock(7)), (5, clock(8))])})
    bag = open_bag(path)
    assert bag.first_time() == 5 and bag.first_time(['/joint_states']) == 10**9
    with pytest.raises(BagError, match=f'^{path}: bag has no messages$'):
        bag.first_time(['/nowhere'])
    messages = list(bag.messages())
    assert [(m.topic, m.log_time) for m in messages] == [
        ('/clock', 5), ('/joint_states', 10**9), ('/joint_states', 10**9 + 1),
        ('/clock', 10**9 + 1), ('/joint_states', 10**9 + 2)]
    assert messages[0].data == clock(8) and messages[1].data == states(1)[0][1]
    assert [m.log_time for m in bag.messages(['/clock'])] == [5, 10**9 + 1]
    assert list(bag.messages([])) == []


def test_joint_states_decode_with_their_names(tmp_path):
    msgs = [(1, joint_state(sec=1, nanosec=250_000_000, names=('phi', 'ell'),
                            position=(1.0, 2.0), velocity=(3.0,), effort=())),
            (2, joint_state(sec=2, nanosec=0, names=('ell', 'phi', 'extra'),
                            position=(5.0, 4.0, 6.0),
                            velocity=(8.0, 7.0, 9.0), effort=(1.0, 1.0, 1.0, 1.0)))]
    run = read_run(write(tmp_path / 'b', {'/joint_states': (JOINT_STATE, msgs)}))
    js = run.joint_states
    assert js.topic == '/joint_states' and len(js) == 2 and js.names == ('phi', 'ell', 'extra')
    np.testing.assert_allclose(js.t, [1e-9, 2e-9], rtol=1e-15, atol=0)
    np.testing.assert_array_equal(js.stamp, [1.25, 2.0])
    np.testing.assert_array_equal(js.position, [[1.0, 2.0, np.nan], [4.0, 5.0, 6.0]])
    np.testing.assert_array_equal(js.velocity, [[3.0, np.nan, np.nan], [7.0, 8.0, 9.0]])
    np.testing.assert_array_equal(js.effort, [[np.nan] * 3, [1.0, 1.0, 1.0]])
    assert run.closed and not run.truncated and run.warnings == []
    assert run.files == (tmp_path / 'b' / 'b.mcap',) and run.path == tmp_path / 'b'
    assert run.reference is None and run.clock is None and run.status is None


def test_stamped_arrays_are_named_from_their_layout(tmp_path):
    topics = {
        '/controller/commands': (ARRAY, [(1, array([1.0, 2.0], dims=(), offset=0))]),
        '/other': (ARRAY, [(1, array([1.0, 2.0], dims=(), offset=0)),
                           (2, array([1.0, 2.0, 3.0], dims=(), offset=0))]),
        '/old_reference': (ARRAY, [(1, array([0.5, *range(6)],
                                             dims=(('derivative', 3, 6), ('joint', 2, 2))))]),
        '/labels': (ARRAY, [(1, array([9.0, 1.0, 2.0], dims=(('a, b', 2, 2),))),
                            (2, array([9.0, 1.0, 2.0], dims=(('a,a', 2, 2),))),
                            (3, array([9.0, 1.0, 2.0], dims=(('', 2, 2),))),
                            (4, array([9.0, 1.0, 2.0], dims=(('a,b,c', 2, 2),))),
                            (5, array([9.0, 1.0, 2.0], dims=(('a,', 2, 2),))),
                            (6, array([9.0, 1.0, 2.0], dims=(('a', 1, 1), ('b', 1, 1))))]),
    }
    run = read_run(write(tmp_path / 'b', topics), required=())
    commands = run.commands
    assert commands.names == ('u1', 'u2') and np.isnan(commands.stamp).all()
    np.testing.assert_array_equal(commands.values, [[1.0, 2.0]])
    other = run.series['/other']
    assert other.labels == (('data0', 'data1'), ('data0', 'data1', 'data2'))
    np.testing.assert_array_equal(other.values, [[1.0, 2.0, np.nan], [1.0, 2.0, 3.0]])
    ref = run.series['/old_reference']
    assert ref.names == ('phi_d', 'ell_d', 'phi_d_dot', 'ell_d_dot', 'phi_d_ddot', 'ell_d_ddot')
    np.testing.assert_array_equal(ref.stamp, [0.5])
    np.testing.assert_array_equal(ref.values, [np.arange(6.0)])
    labels = run.series['/labels']
    # Names split from the one label when they are as many as the values, non-empty and
    # distinct; else the label (or 'data') numbered; more than one dimension: 'data' numbered.
    assert labels.labels == (('a', 'b'), ('a,a0', 'a,a1'), ('data0', 'data1'),
                             ('a,b,c0', 'a,b,c1'), ('a,0', 'a,1'))
    assert labels.label_index.tolist() == [0, 1, 2, 3, 4, 2]
    np.testing.assert_array_equal(labels.stamp, [9.0] * 6)
    assert labels.segments() == [(0, 1, ('a', 'b')), (1, 2, ('a,a0', 'a,a1')),
                                 (2, 3, ('data0', 'data1')), (3, 4, ('a,b,c0', 'a,b,c1')),
                                 (4, 5, ('a,0', 'a,1')), (5, 6, ('data0', 'data1'))]
    np.testing.assert_array_equal(labels.column('a'), [1.0] + [np.nan] * 5)
    with pytest.raises(BagError, match=r"^/labels has no element 'z' \(has a, b, a,a0, "):
        labels.column('z')


def window(rows, columns=('t', 'x')) -> bytes:
    flat = [v for row in rows for v in row]
    return array(flat, dims=(('sample', len(rows), len(rows) * len(columns)),
                             (','.join(columns), len(columns), len(columns))), offset=0)


def test_windows_give_a_row_per_sample_in_message_order(tmp_path):
    topics = {'/reference': (ARRAY, [
        (10, window([(0.0, 1.0), (0.001, 2.0)])),
        (20, array([0.002, 3.0], dims=(('x', 1, 1),))),
        (30, window([(0.003, 4.0, 7.0)], ('t', 'x', 'y'))),
        (40, window([(0.004, 5.0), (0.005, 6.0)]))])}
    ref = read_run(write(tmp_path / 'b', topics), required=('/reference',)).reference
    assert ref.names == ('x', 'y') and ref.labels == (('x',), ('x', 'y'))
    np.testing.assert_allclose(ref.t, np.array([10, 10, 20, 30, 40, 40]) * 1e-9, rtol=1e-15,
                               atol=0)
    np.testing.assert_array_equal(ref.stamp, [0.0, 0.001, 0.002, 0.003, 0.004, 0.005])
    np.testing.assert_array_equal(ref.values, [[1.0, np.nan], [2.0, np.nan], [3.0, np.nan],
                                               [4.0, 7.0], [5.0, np.nan], [6.0, np.nan]])
    assert ref.label_index.tolist() == [0, 0, 0, 1, 0, 0]
    assert ref.segments() == [(0, 3, ('x',)), (3, 4, ('x', 'y')), (4, 6, ('x',))]


def test_telemetry_splits_into_diagnostics_and_loop_stats(tmp_path):
    columns = ('t', 'e_phi', 'period', 'overruns', 'w_hat')
    rows = [(0.0, 1.0, 2.0, 3.0, 4.0)]
    topics = {'/controller/telemetry': (ARRAY, [(1, window(rows, columns))])}
    run = read_run(write(tmp_path / 'b', topics), required=())
    diagnostics, stats = run.diagnostics, run.loop_stats
    assert diagnostics.topic == '/controller/diagnostics'
    assert diagnostics.names == ('e_phi', 'w_hat') and diagnostics.labels == (('e_phi', 'w_hat'),)
    np.testing.assert_array_equal(diagnostics.values, [[1.0, 4.0]])
    assert stats.topic == '/controller/loop_stats' and stats.names == ('period', 'overruns')
    np.testing.assert_array_equal(stats.values, [[2.0, 3.0]])
    assert stats.labels == (('period', 'overruns'),)
    np.testing.assert_allclose(stats.t, [1e-9], rtol=1e-15, atol=0)
    np.testing.assert_array_equal(stats.stamp, [0.0])
    assert stats.label_index.tolist() == [0]
    # Bags of the older layout carry the two topics themselves.
    old = {'/controller/diagnostics': (ARRAY, [(1, array([0.0, 1.0], dims=(('e', 1, 1),)))]),
           '/controller/loop_stats': (ARRAY, [(1, array([0.0, 2.0], dims=(('period', 1, 1),)))])}
    run = read_run(write(tmp_path / 'old', old), required=())
    assert run.diagnostics.names == ('e',) and run.loop_stats.names == ('period',)
    assert run.diagnostics.topic == '/controller/diagnostics'


def status(origin, stamp=0.0) -> bytes:
    return array([stamp, 1.0, origin], dims=(('state,origin', 2, 2),))


def test_plant_time_takes_the_origin_of_the_newest_status(tmp_path):
    topics = {'/plant_simulator/status': (ARRAY, [(10, status(np.nan)), (20, status(100.0)),
                                                  (40, status(200.0))])}
    run = read_run(write(tmp_path / 'b', topics), required=('/plant_simulator/status',))
    stamps = np.array([100.5, 100.5, 100.5, 200.25, 200.5])
    t = np.array([5, 20, 39, 40, 99]) * 1e-9
    # Before the first finite origin the earliest one applies.
    np.testing.assert_array_equal(run.plant_time(stamps, t), [0.5, 0.5, 0.5, 0.25, 0.5])
    waiting = {'/plant_simulator/status': (ARRAY, [(10, status(np.nan))])}
    run = read_run(write(tmp_path / 'w', waiting), required=())
    assert run.plant_time(stamps, t) is stamps
    older = {'/plant_simulator/status': (ARRAY, [(10, array([0.0, 1.0],
                                                            dims=(('state', 1, 1),)))])}
    run = read_run(write(tmp_path / 'o', older), required=())
    assert run.plant_time(stamps, t) is stamps
    run = read_run(write(tmp_path / 'n', {'/joint_states': (JOINT_STATE, states())}))
    assert run.plant_time(stamps, t) is stamps


def test_clocks_and_the_other_typed_series(tmp_path):
    topics = {'/clock': (CLOCK, [(3, clock(4, 500_000_000)), (5, clock(6))]),
              '/plant_simulator/disturbance': (ARRAY, [(1, window([(0.0, 1.0)], ('t', 'w')))]),
              '/joint_states': (ARRAY, [(1, array([0.0, 1.0], dims=(('x', 1, 1),)))])}
    run = read_run(write(tmp_path / 'b', topics), required=('/clock',))
    assert run.clock.topic == '/clock' and len(run.clock) == 2
    np.testing.assert_array_equal(run.clock.stamp, [4.5, 6.0])
    np.testing.assert_allclose(run.clock.t, [3e-9, 5e-9], rtol=1e-15, atol=0)
    assert run.disturbance.names == ('w',) and len(run.disturbance) == 1
    # A series of another type than its property promises is not returned by it.
    assert run.joint_states is None and run.get('/joint_states').names == ('x',)
    with pytest.raises(BagError, match=f'^{tmp_path / "b"}: no messages on required topic '
                                       '/commands \\(topics: /clock, /joint_states, '
                                       '/plant_simulator/disturbance\\)$'):
        run.get('/commands')


def test_read_run_requires_messages(tmp_path):
    path = write(tmp_path / 'b', {'/quiet': (ARRAY, [])})
    with pytest.raises(BagError, match=f'^{path}: bag has no messages$'):
        read_run(path, required=())
    path = write(tmp_path / 'c', {'/clock': (CLOCK, [(1, clock(1))])})
    with pytest.raises(BagError, match='no messages on required topic /joint_states '
                                       r'\(topics: /clock\)$'):
        read_run(path)
    path = write(tmp_path / 'd', {})
    with pytest.raises(BagError, match='bag has no messages'):
        read_run(path)


def test_an_unclosed_split_bag_reads_its_files_in_order(tmp_path):
    first = write(tmp_path / 'a', {'/joint_states': (JOINT_STATE, states(2))})
    second = write(tmp_path / 'b', {'/joint_states': (JOINT_STATE, states(3, start=2)),
                                    '/clock': (CLOCK, [(1, clock(1))])})
    third = write(tmp_path / 'c', {'/joint_states': (JOINT_STATE, states(1, start=5))})
    split = tmp_path / 'split'
    split.mkdir()
    for k, part in enumerate((first, second, third)):
        (part / f'{part.name}.mcap').rename(split / f'split_{k}.mcap')
    run = read_run(split)
    assert not run.closed
    assert run.files == tuple(split / f'split_{k}.mcap' for k in range(3))
    assert run.warnings == ['bag was not closed (recorder stopped without finishing it)']
    js = run.joint_states
    np.testing.assert_array_equal(js.position[:, 0], np.arange(6.0))
    np.testing.assert_allclose(js.stamp, np.arange(6) + 500e-9, rtol=1e-15, atol=0)
    assert run.topics['/joint_states'].message_count == 6


def test_recording_order_is_kept_for_equal_times_and_out_of_order_files(tmp_path):
    path = tmp_path / 'b'
    times = [(k * 7) % 3 for k in range(30)]
    with Writer(path) as writer:
        conn = writer.add_topic('/a', ARRAY)
        for k, t in enumerate(times):
            writer.write(conn, t, array([float(k), float(t)]))
    bag = open_bag(path)
    # messages(): receive-time order, equal times in the order recorded.
    order = sorted(range(30), key=lambda k: (times[k], k))
    expected = [array([float(k), float(times[k])]) for k in order]
    assert [m.data for m in bag.messages()] == expected
    # Decoded series: the order recorded, whatever the receive times.
    series = read_run(path, required=()).series['/a']
    np.testing.assert_array_equal(series.stamp, np.arange(30.0))
    np.testing.assert_allclose(series.t, np.array(times) * 1e-9, rtol=1e-15, atol=0)


def test_a_corrupt_message_names_its_topic(tmp_path):
    path = write(tmp_path / 'b', {'/joint_states': (JOINT_STATE, states(2)),
                                  '/bad': (ARRAY, [(5, b'\x00\x01\x00\x00\x01')])})
    with pytest.raises(BagError, match='^corrupt message on /bad: message ends at byte 5, '
                                       'needs 8$'):
        read_run(path)


def test_a_channel_without_schema_has_no_type(tmp_path):
    from mcap.writer import CompressionType, Writer as McapWriter
    path = tmp_path / 'schemaless.mcap'
    with path.open('wb') as f:
        writer = McapWriter(f, compression=CompressionType.NONE)
        writer.start()
        cid = writer.register_channel('/raw', 'cdr', 0)
        writer.add_message(cid, log_time=1, publish_time=1, data=b'x')
        writer.finish()
    bag = open_bag(path)
    assert bag.topics['/raw'].msgtype == '' and bag.topics['/raw'].message_count == 1
    assert bag.decode('/raw') is None


def test_more_layouts_and_one_sample_messages(tmp_path):
    topics = {'/ref': (ARRAY, [(1, array([0.0, 1.0, 2.0, 3.0],
                                         dims=(('derivative', 2, 4), ('joint', 2, 2)),
                                         offset=0))]),
              '/stamp_only': (ARRAY, [(1, array([5.0], dims=(('', 0, 0),)))])}
    run = read_run(write(tmp_path / 'b', topics), required=())
    assert run.series['/ref'].names == ('data0', 'data1', 'data2', 'data3')
    one = run.series['/stamp_only']
    np.testing.assert_array_equal(one.stamp, [5.0])
    assert one.names == () and one.values.shape == (1, 0)
    assert one.segments() == [(0, 1, ())]


def test_an_empty_run_names_no_topics(tmp_path):
    from debc_ros.bag import RunData
    run = RunData(tmp_path, (), True, False, {})
    with pytest.raises(BagError, match=r'^.*: no messages on required topic /a \(topics: '
                                       r'none\)$'):
        run.get('/a')


def test_read_run_passes_on_the_bags_warnings(tmp_path):
    path = write(tmp_path / 'b', {'/joint_states': (JOINT_STATE, states(2))})
    doc = metadata(path)
    doc['rosbag2_bagfile_information']['topics_with_message_count'][0]['message_count'] = 3
    set_metadata(path, doc)
    assert read_run(path).warnings == ['/joint_states: metadata.yaml lists 3 messages, read 2']


def test_a_lone_mcap_takes_qos_and_hash_from_its_channels(tmp_path):
    from debc_ros.bag.synthetic import DEFAULT_QOS
    from debc_ros.bag.writer import qos_to_dict
    path = tmp_path / 'b'
    with Writer(path) as writer:
        conn = writer.add_topic('/a', ARRAY, offered_qos_profiles=[DEFAULT_QOS],
                                type_hash=HASH)
        writer.write(conn, 1, array([0.0, 1.0]))
    info = open_bag(path / 'b.mcap').topics['/a']
    assert info.offered_qos_profiles == (qos_to_dict(DEFAULT_QOS),)
    assert info.type_description_hash == HASH and info.msgtype == ARRAY


def test_messages_on_undeclared_channels_are_skipped_with_a_warning(tmp_path):
    from mcap.writer import CompressionType, Writer as McapWriter
    path = tmp_path / 'stray.mcap'
    with path.open('wb') as f:
        writer = McapWriter(f, compression=CompressionType.NONE)
        writer.start()
        schema = writer.register_schema(ARRAY, 'ros2msg', b'')
        cid = writer.register_channel('/a', 'cdr', schema)
        writer.add_message(cid, log_time=1, publish_time=1, data=array([0.0, 1.0]))
        for stray in (7, 9, 7):
            writer.add_message(stray, log_time=2, publish_time=2, data=b'x')
        writer.finish()
    bag = open_bag(path)
    assert bag.warnings == ['stray.mcap: messages on undeclared channels [7, 9] skipped']
    assert list(bag.topics) == ['/a'] and bag.message_count == 1
    info = bag.topics['/a']
    assert info.type_description_hash == '' and info.offered_qos_profiles == ()
    assert [m.topic for m in bag.messages()] == ['/a']


def test_metadata_entries_without_topic_metadata_are_ignored(tmp_path):
    path = write(tmp_path / 'b', {'/joint_states': (JOINT_STATE, states())})
    doc = metadata(path)
    doc['rosbag2_bagfile_information']['topics_with_message_count'].append({'message_count': 2})
    set_metadata(path, doc)
    assert list(open_bag(path).topics) == ['/joint_states']


def test_metadata_fills_in_what_it_lacks_from_the_files(tmp_path):
    from debc_ros.bag.synthetic import DEFAULT_QOS
    from debc_ros.bag.writer import qos_to_dict
    path = tmp_path / 'b'
    with Writer(path) as writer:
        conn = writer.add_topic('/a', ARRAY, offered_qos_profiles=[DEFAULT_QOS],
                                type_hash=HASH)
        writer.write(conn, 1, array([0.0, 1.0]))
    doc = metadata(path)
    topics = doc['rosbag2_bagfile_information']['topics_with_message_count']
    topics[0]['topic_metadata'].update(offered_qos_profiles='', type_description_hash='')
    del topics[0]['message_count']
    topics[:0] = [{'topic_metadata': {'type': 'nameless'}}]
    topics.append({'topic_metadata': {'name': '/untyped'}})
    set_metadata(path, doc)
    bag = open_bag(path)
    a, untyped = bag.topics['/a'], bag.topics['/untyped']
    assert a.offered_qos_profiles == (qos_to_dict(DEFAULT_QOS),)
    assert a.type_description_hash == HASH
    assert bag.warnings == ['/a: metadata.yaml lists 0 messages, read 1']
    assert (untyped.msgtype, untyped.message_count, untyped.offered_qos_profiles,
            untyped.type_description_hash) == ('', 0, (), '')


def test_a_directory_of_compressed_files_without_metadata(tmp_path):
    import zstandard
    path = write(tmp_path / 'b', {'/joint_states': (JOINT_STATE, states(2))})
    data = (path / 'b.mcap').read_bytes()
    (path / 'b.mcap').unlink()
    (path / 'metadata.yaml').unlink()
    (path / 'b.mcap.zstd').write_bytes(zstandard.ZstdCompressor().compress(data))
    bag = open_bag(path)
    assert bag.files == [path / 'b.mcap.zstd'] and bag.message_count == 2
