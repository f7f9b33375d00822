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

"""sqlite3 bags scanned into the shape of an MCAP scan."""

from bag_messages import ARRAY, array, CLOCK, clock, STORE
from debc_ros.bag import BagError, open_bag
from debc_ros.bag._sqlite_scan import scan_sqlite
from debc_ros.bag.synthetic import DEFAULT_QOS
from mcap.records import Channel, Schema
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
import yaml

QOS_KEYS = ['history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
            'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions']


def test_a_sqlite3_bag_scans_like_an_mcap_file(tmp_path):
    path = tmp_path / 'db'
    messages = [(30, array([1.0, 2.0])), (10, clock(1)), (20, array([3.0, 4.0, 5.0]))]
    with Writer(path, version=8, storage_plugin=StoragePlugin.SQLITE3) as writer:
        conns = [writer.add_connection('/a', ARRAY, typestore=STORE,
                                       offered_qos_profiles=[DEFAULT_QOS, DEFAULT_QOS]),
                 writer.add_connection('/clock', CLOCK, typestore=STORE)]
        for (t, data), conn in zip(messages, (conns[0], conns[1], conns[0])):
            writer.write(conn, t, data)
    (result,) = scan_sqlite(path)
    assert result.path == path and result.complete and not result.truncated
    assert result.schemas == {1: Schema(1, b'', 'ros2msg', ARRAY),
                              2: Schema(2, b'', 'ros2msg', CLOCK)}
    assert set(result.channels) == {1, 2}
    a, c = result.channels[1], result.channels[2]
    assert (a.id, a.topic, a.message_encoding, a.schema_id) == (1, '/a', 'cdr', 1)
    assert c == Channel(2, '/clock', 'cdr', {'offered_qos_profiles': ''}, 2)
    profiles = a.metadata['offered_qos_profiles']
    assert [list(p) for p in yaml.safe_load(profiles)] == [QOS_KEYS, QOS_KEYS]
    assert list(a.metadata) == ['offered_qos_profiles']
    # Messages in time order, their bytes back to back in one buffer.
    assert result.log_time.tolist() == [10, 20, 30] and result.log_time.dtype == 'int64'
    assert result.publish_time.tolist() == [10, 20, 30]
    assert result.channel_id.tolist() == [2, 1, 1] and result.channel_id.dtype == 'uint16'
    assert [result.buffer[s:e] for s, e in zip(result.start, result.end)] == [
        messages[1][1], messages[2][1], messages[0][1]]
    assert result.start.tolist()[0] == 0 and result.end.tolist()[-1] == len(result.buffer)
    bag = open_bag(path)
    assert bag.topics['/a'].msgtype == ARRAY and bag.topics['/a'].message_count == 2


def test_an_empty_sqlite3_bag_and_a_broken_one(tmp_path):
    path = tmp_path / 'db'
    with Writer(path, version=8, storage_plugin=StoragePlugin.SQLITE3) as writer:
        writer.add_connection('/a', ARRAY, typestore=STORE)
    (result,) = scan_sqlite(path)
    assert result.buffer == b'' and result.start.size == result.end.size == 0
    assert result.channel_id.dtype == 'uint16' and result.log_time.size == 0
    (path / 'db.db3').write_bytes(b'not a database')
    with pytest.raises(BagError, match=f'^{path}: unreadable sqlite3 bag \\(.+\\)$'):
        scan_sqlite(path)
