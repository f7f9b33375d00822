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

"""Split bags, the rosbag2 way: every file a complete MCAP, the bag whole to every reader."""

from pathlib import Path

from debc_ros import contract
from debc_ros.bag.analyze import analyze
from debc_ros.bag.errors import BagError
from debc_ros.bag.reader import read_run
from debc_ros.bag.synthetic import write_synthetic_run
from debc_ros.bag.writer import Writer
from mcap.reader import make_reader
import numpy as np
import pytest
from rosbags.highlevel import AnyReader
import yaml

DURATION = 6.0


def _metadata(bag: Path) -> dict:
    return yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']


def _alone(file: Path) -> list[tuple[str, int, bytes]]:
    """Read one file with the mcap library only, checking its summary and CRCs."""
    with file.open('rb') as stream:
        reader = make_reader(stream, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count > 0, file.name
        return [(channel.topic, message.log_time, message.data)
                for _, channel, message in reader.iter_messages(log_time_order=False)]


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp('split')
    kwargs = {'topics': contract.RUN_TOPICS, 'window': 10}
    write_synthetic_run(base / 'whole', DURATION, **kwargs)
    write_synthetic_run(base / 'by_size', DURATION, max_file_size=300_000, **kwargs)
    write_synthetic_run(base / 'by_time', DURATION, max_file_duration=2.5, **kwargs)
    return base


@pytest.mark.parametrize('name', ['by_size', 'by_time'])
def test_each_file_is_a_complete_mcap_and_together_they_are_the_bag(runs, name):
    whole, bag = runs / 'whole', runs / name
    info, one = _metadata(bag), _metadata(whole)
    names = info['relative_file_paths']
    assert len(names) >= 3 and names == [f'{name}_{k}.mcap' for k in range(len(names))]
    assert sorted(p.name for p in bag.glob('*.mcap')) == sorted(names)
    assert [f['path'] for f in info['files']] == names
    messages = []
    for entry in info['files']:
        part = _alone(bag / entry['path'])
        stamps = [t for _, t, _ in part]
        assert entry['message_count'] == len(part)
        assert entry['starting_time']['nanoseconds_since_epoch'] == min(stamps)
        assert entry['duration']['nanoseconds'] == max(stamps) - min(stamps)
        messages += part
    # Nothing lost, nothing doubled, the same bytes as the unsplit bag.
    (single,) = one['relative_file_paths']
    assert sorted(messages) == sorted(_alone(whole / single))
    assert info['message_count'] == one['message_count'] == len(messages)
    assert info['topics_with_message_count'] == one['topics_with_message_count']
    if name == 'by_time':
        for entry in info['files']:
            assert entry['duration']['nanoseconds'] < 2.5e9
    # rosbags reads the split bag as one, in time order.
    with AnyReader([bag]) as reader, AnyReader([whole]) as alone:
        assert [(c.topic, t, bytes(d)) for c, t, d in reader.messages()] == \
            [(c.topic, t, bytes(d)) for c, t, d in alone.messages()]


@pytest.mark.parametrize('name', ['by_size', 'by_time'])
def test_analysis_of_a_split_bag_equals_the_unsplit_one(runs, name, tmp_path):
    ours = analyze(runs / name, tmp_path / 'split', figures=False)
    theirs = analyze(runs / 'whole', tmp_path / 'whole', figures=False)
    assert ours.metrics == theirs.metrics
    assert np.array_equal(read_run(runs / name).joint_states.position,
                          read_run(runs / 'whole').joint_states.position)


def test_without_metadata_the_files_are_taken_in_their_number_order(runs, tmp_path):
    """A recorder killed before it wrote metadata.yaml: <bag>_10 comes after <bag>_9."""
    bag = runs / 'by_size'
    copy = tmp_path / 'killed'
    copy.mkdir()
    names = _metadata(bag)['relative_file_paths']
    for k, name in enumerate(names):
        # Renumbered so that a text sort would put _10 before _2.
        target = copy / f'killed_{k * 5}.mcap'
        target.write_bytes((bag / name).read_bytes())
    assert np.array_equal(read_run(copy).joint_states.stamp, read_run(bag).joint_states.stamp)


def test_split_options_are_checked(tmp_path):
    with pytest.raises(BagError, match='must be >= 0'):
        Writer(tmp_path / 'a', max_file_size=-1)
    with pytest.raises(BagError, match='file compression cannot be combined with splitting'):
        Writer(tmp_path / 'b', compression='file', max_file_duration=1.0)
