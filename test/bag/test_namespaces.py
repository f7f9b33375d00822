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

"""Runs recorded under namespaces: the reader and analyze find them, and never mix two."""

from pathlib import Path

from debc_ros import contract
from debc_ros.bag.analyze import analyze, compare, main
from debc_ros.bag.errors import BagError
from debc_ros.bag.reader import read_run
from debc_ros.bag.synthetic import write_synthetic_run
from debc_ros.bag.writer import Writer
import numpy as np
import pytest
from rosbags.rosbag2 import Reader


def namespaced_copy(target: Path, runs: dict[str, Path]) -> Path:
    """Write one bag holding each source bag's topics under its namespace ('' keeps them)."""
    writer = Writer(target)
    writer.open()
    for namespace, source in runs.items():
        with Reader(source) as reader:
            out = {c.id: writer.add_topic(namespace + c.topic, c.msgtype)
                   for c in reader.connections}
            for connection, stamp, data in reader.messages():
                writer.write(out[connection.id], stamp, data)
    writer.close()
    return target


@pytest.fixture(scope='module')
def sources(tmp_path_factory):
    base = tmp_path_factory.mktemp('ns')
    a, b = base / 'a', base / 'b'
    # Different lengths and switch instants, so that a mix-up of the two shows in every metric.
    write_synthetic_run(a, 2.0, topics=contract.RUN_TOPICS, window=10)
    write_synthetic_run(b, 3.0, topics=contract.RUN_TOPICS, window=10, switch_at=2.0)
    return a, b


def test_two_loops_in_one_bag_are_told_apart(sources, tmp_path):
    a, b = sources
    bag = namespaced_copy(tmp_path / 'two', {'/a': a, '/b': b})
    with pytest.raises(BagError, match=r'namespaces /a, /b; choose one'):
        read_run(bag)
    for namespace, source in (('/a', a), ('b', b)):
        run, alone = read_run(bag, namespace=namespace), read_run(source)
        assert run.namespace == '/' + namespace.strip('/')
        for topic in ('/reference', '/controller/commands', '/controller/telemetry'):
            assert np.array_equal(run.get(topic).values, alone.get(topic).values, equal_nan=True)
        assert np.array_equal(run.joint_states.position, alone.joint_states.position)
        assert np.array_equal(run.joint_states.stamp, alone.joint_states.stamp)
        ours = analyze(bag, namespace=namespace, figures=False)
        assert ours.metrics == analyze(source, tmp_path / 'alone', figures=False).metrics
        assert ours.out_dir == tmp_path / 'two_analysis' / namespace.strip('/')


def test_a_lone_namespaced_run_is_found_without_being_named(sources, tmp_path):
    bag = namespaced_copy(tmp_path / 'one', {'/robot/arm': sources[1]})
    run = read_run(bag)
    assert run.namespace == '/robot/arm'
    assert len(run.joint_states) == len(read_run(sources[1]).joint_states)
    with pytest.raises(BagError, match=r'no run in namespace /c \(runs: /robot/arm\)'):
        read_run(bag, namespace='/c')


def test_a_root_run_reads_as_before(sources):
    run = read_run(sources[0], namespace='/')
    assert run.namespace == ''
    with pytest.raises(BagError, match='no run in namespace /a'):
        read_run(sources[0], namespace='a')


def test_the_command_line_names_the_namespaces(sources, tmp_path, capsys):
    bag = namespaced_copy(tmp_path / 'two', {'': sources[0], '/b': sources[1]})
    assert main([str(bag), '--no-figures']) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'namespaces /, /b; choose one' in err
    assert main([str(bag), '--no-figures', '--namespace', '/b']) == 0
    samples = analyze(sources[1], tmp_path / 'alone', figures=False).metrics['samples']
    assert capsys.readouterr().out.startswith(f'{bag} /b: {samples} samples')


def test_namespaces_are_those_holding_joint_states():
    assert contract.namespaces(['/joint_states', '/a/joint_states', '/a/reference',
                                '/b/reference', '/c/my_joint_states']) == ['', '/a']
    assert contract.in_namespace(contract.COMMANDS, 'a/') == '/a/controller/commands'
    assert contract.in_namespace(contract.COMMANDS, '/') == contract.COMMANDS
    assert contract.relative(contract.PLANT_STATUS) == 'plant_simulator/status'


def test_compare_needs_loops_in_namespaces(sources, tmp_path):
    bag = namespaced_copy(tmp_path / 'one', {'/robot/arm': sources[0]})
    with pytest.raises(BagError, match=r'holds the run of /robot/arm only; compare needs loops '
                                       r'in namespaces'):
        compare(bag)
    assert main([str(bag), '--compare']) == 2
