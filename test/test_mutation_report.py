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

"""The mutation report's module split and its seeded sample (tools/mutation_report.py)."""

from collections import Counter
import importlib.util
from pathlib import Path

_SPEC = importlib.util.spec_from_file_location(
    'mutation_report', Path(__file__).resolve().parents[1] / 'tools' / 'mutation_report.py')
report = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(report)

NAMES = ([f'debc_ros.core.batch.x_run__mutmut_{i}' for i in range(1, 31)] +
         [f'debc_ros.core.model.xǁArmǁstep__mutmut_{i}' for i in range(1, 6)] +
         [f'debc_ros.bag.analyze.x_analyze__mutmut_{i}' for i in range(1, 13)])


def test_module_of_splits_functions_and_methods():
    assert report.module_of('debc_ros.core.batch.x_run__mutmut_3') == 'debc_ros.core.batch'
    assert report.module_of('debc_ros.core.model.xǁArmǁstep__mutmut_1') == 'debc_ros.core.model'


def test_sample_draws_n_of_each_module_the_same_for_one_seed():
    drawn = report.sample(NAMES, 10, seed=7)
    assert Counter(map(report.module_of, drawn)) == {
        'debc_ros.core.batch': 10, 'debc_ros.core.model': 5, 'debc_ros.bag.analyze': 10}
    assert set(drawn) <= set(NAMES) and len(set(drawn)) == len(drawn)
    assert drawn == report.sample(list(reversed(NAMES)), 10, seed=7)
    assert drawn != report.sample(NAMES, 10, seed=8)


def test_sample_without_generated_mutants_says_so(monkeypatch, capsys):
    monkeypatch.setattr(report, 'statuses', dict)
    assert report.main(['--sample', '5', 'debc_ros.core.ops']) == 2
    assert 'generates them first' in capsys.readouterr().err
    monkeypatch.setattr(report, 'statuses', lambda: dict.fromkeys(NAMES, 'killed'))
    assert report.main(['--sample', '2', 'debc_ros.core.model']) == 0
    drawn = capsys.readouterr().out.split()
    assert len(drawn) == 2 and {report.module_of(n) for n in drawn} == {'debc_ros.core.model'}
