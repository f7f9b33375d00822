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

"""The recorder as a process: no loss at 1 kHz, complete bags on SIGINT/SIGTERM, SIGKILL."""

import signal

import bag_processes as procs
from debc_ros.bag import open_bag, read_run
from debc_ros.bag.analyze import analyze
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rosbags.highlevel import AnyReader
import yaml

pytestmark = pytest.mark.ros


feed, recorder, wait_until = procs.feed, procs.recorder, procs.wait_until

RUN = ['/joint_states', '/reference', '/controller/commands', '/controller/diagnostics',
       '/controller/loop_stats', '/plant_simulator/disturbance']


@pytest.fixture(autouse=True)
def _reap_processes():
    """Kill nodes a failing test left behind."""
    yield
    procs.reap()


# Keys and order of rosbag2 Jazzy's metadata.yaml (rosbag2_storage/yaml.hpp, version 9).
METADATA_KEYS = ['version', 'storage_identifier', 'duration', 'starting_time', 'message_count',
                 'topics_with_message_count', 'compression_format', 'compression_mode',
                 'relative_file_paths', 'files', 'custom_data', 'ros_distro']


def _metadata(path):
    return yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']


def _check_complete(bag, sent):
    """Check a closed bag as rosbag2 Jazzy, rosbags and mcap-ros2-support see it."""
    info = _metadata(bag)
    assert list(info) == METADATA_KEYS
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == [f'{bag.name}.mcap']
    counts = {e['topic_metadata']['name']: e['message_count']
              for e in info['topics_with_message_count']}
    assert counts == sent
    assert info['message_count'] == sum(sent.values()) == info['files'][0]['message_count']
    for entry in info['topics_with_message_count']:
        meta = entry['topic_metadata']
        assert meta['serialization_format'] == 'cdr'
        assert meta['type_description_hash'].startswith('RIHS01_')
        (qos,) = meta['offered_qos_profiles']
        assert qos['reliability'] == 'reliable' and qos['durability'] == 'volatile'
    with AnyReader([bag]) as reader:
        seen = {}
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            seen[conn.topic] = seen.get(conn.topic, 0) + 1
    assert seen == sent
    with open(bag / f'{bag.name}.mcap', 'rb') as f:
        decoded = sum(1 for _ in make_reader(f, decoder_factories=[DecoderFactory()])
                      .iter_decoded_messages())
    assert decoded == sum(sent.values())
    return info


def test_sigint_after_1khz_run_keeps_every_message(tmp_path):
    bag = tmp_path / 'run'
    rec = recorder(bag, '--wait-for', '6', '--topics', *RUN)
    report = feed(RUN, 3000)
    assert report['acked']
    assert rec.stop(signal.SIGINT) == 0, rec.output()
    log = rec.output()
    assert 'publisher /run_feed on /joint_states: reliable, volatile' in log
    assert 'all 6 expected publishers matched' in log

    _check_complete(bag, report['sent'])
    run = read_run(bag)
    assert run.closed and not run.truncated
    js = run.joint_states
    np.testing.assert_allclose(js.stamp, np.arange(3000) / 1000, atol=1e-9)
    assert np.all(np.diff(js.t) >= 0)
    assert run.diagnostics.names == ('w_hat_phi', 'w_hat_ell')


def test_sigterm_closes_a_compressed_bag(tmp_path):
    bag = tmp_path / 'term'
    rec = recorder(bag, '--topics', '/joint_states', '/reference', '--compression', 'chunk')
    report = feed(['/joint_states', '/reference'], 500)
    assert rec.stop(signal.SIGTERM) == 0, rec.output()
    info = _check_complete(bag, report['sent'])
    assert info['compression_mode'] == '' and info['compression_format'] == ''
    with open(bag / 'term.mcap', 'rb') as f:
        summary = make_reader(f).get_summary()
    assert {c.compression for c in summary.chunk_indexes} == {'zstd'}
    assert summary.statistics.message_count == 1000
    run = read_run(bag, required=('/joint_states', '/reference'))
    assert {t: i.message_count for t, i in run.topics.items()} == report['sent']


def test_sigkill_leaves_a_readable_unclosed_bag(tmp_path):
    bag = tmp_path / 'killed'
    rec = recorder(bag, '--topics', '/joint_states', '/reference', '--flush-period', '0.2')
    feed(['/joint_states', '/reference'], 2000)

    def flushed() -> bool:
        try:
            return len(read_run(bag / 'killed.mcap').joint_states) == 2000
        except Exception:  # noqa: B902 - the file may not hold a chunk yet
            return False

    wait_until(flushed, 15.0, 'the recorder to flush every message')
    rec.stop(signal.SIGKILL)
    assert not (bag / 'metadata.yaml').exists()
    assert (bag / 'killed.mcap').read_bytes()[-8:] != b'\x89MCAP0\r\n'
    run = read_run(bag)
    assert not run.closed
    assert run.topics['/joint_states'].message_count == 2000
    result = analyze(bag, tmp_path / 'analysis', figures=False)
    # Every state but the last pairs with the input held after it.
    assert result.closed is False and result.metrics['samples'] == 1999
    assert any('not closed' in w for w in result.warnings)


def test_best_effort_publisher_is_still_recorded(tmp_path):
    bag = tmp_path / 'best_effort'
    rec = recorder(bag, '--topics', '/controller/commands', '--flush-period', '0.2')
    report = feed(['/controller/commands'], 300, 1000.0, '--best-effort')
    assert report['sent']['/controller/commands'] == 300
    assert rec.stop(signal.SIGINT) == 0
    assert 'subscribing best effort' in rec.output()
    count = open_bag(bag).topics['/controller/commands'].message_count
    assert count >= 150
    qos = _metadata(bag)['topics_with_message_count'][0]['topic_metadata']
    assert qos['offered_qos_profiles'][0]['reliability'] == 'best_effort'


def test_existing_output_is_an_error_not_a_traceback(tmp_path):
    bag = tmp_path / 'exists'
    bag.mkdir()
    rec = recorder(bag)
    assert rec.wait(30) == 2
    out = rec.output()
    assert 'Traceback' not in out
    assert f'error: {bag} exists already, not overwriting' in out


def test_the_same_namespace_twice_is_refused_before_a_bag_exists(tmp_path):
    bag = tmp_path / 'twice'
    rec = recorder(bag, '--namespace', 'a', '/a')
    assert rec.wait(30) == 2
    out = rec.output()
    assert 'Traceback' not in out
    assert "namespaces must differ, got ['a', '/a']" in out
    assert not bag.exists()


def test_a_split_bag_killed_keeps_every_finished_file_and_the_open_one_readable(tmp_path):
    bag = tmp_path / 'split'
    rec = recorder(bag, '--topics', '/joint_states', '/reference', '--flush-period', '0.2',
                   '--max-bag-size', '100000', '--chunk-size', '20000')
    feed(['/joint_states', '/reference'], 2000)

    def flushed() -> bool:
        try:
            return len(read_run(bag).joint_states) == 2000
        except Exception:  # noqa: B902 - a file may not hold a chunk yet
            return False

    wait_until(flushed, 15.0, 'the recorder to flush every message')
    rec.stop(signal.SIGKILL)
    assert not (bag / 'metadata.yaml').exists()
    files = sorted(bag.glob('split_*.mcap'), key=lambda p: int(p.stem.split('_')[1]))
    assert [p.name for p in files] == [f'split_{k}.mcap' for k in range(len(files))]
    assert len(files) >= 3, [p.name for p in files]
    # Every file but the open one is finished: summary, footer, magic; the mcap library reads
    # each alone.
    for path in files[:-1]:
        assert path.read_bytes()[-8:] == b'\x89MCAP0\r\n', path.name
        with path.open('rb') as f:
            assert make_reader(f, validate_crcs=True).get_summary().statistics.message_count
    assert files[-1].read_bytes()[-8:] != b'\x89MCAP0\r\n'
    run = read_run(bag)
    assert not run.closed
    assert run.topics['/joint_states'].message_count == 2000
    assert run.topics['/reference'].message_count == 2000
