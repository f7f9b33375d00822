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

"""The comparison report from analysed runs: table, verdicts, files."""

import csv
import json
from pathlib import Path

from debc_ros.bag.report import RunSummary, write_report
from debc_ros.core.simulator import simulate


def test_report_from_simulated_metrics(tmp_path: Path):
    runs = []
    for name in ('debc', 'adaptive', 'smc'):
        for case in ('nominal', 'disturbed'):
            m = simulate(name, case, duration=2.0).metrics.as_dict()
            fig = tmp_path / f'{name}_{case}' / 'tracking.png'
            fig.parent.mkdir()
            fig.write_bytes(b'png')
            runs.append(RunSummary(name, case, fig.parent / 'bag', m, [fig], offline=m))
    runs.append(RunSummary('computed_torque', 'disturbed', tmp_path / 'ct', None,
                           note='plant fault: diverged'))
    report = write_report(tmp_path, runs, 'Comparison', {'mode': 'lockstep'})
    text = report.read_text()
    assert '| debc | disturbed | ROS |' in text
    assert 'failed: plant fault: diverged' in text
    assert '![debc disturbed tracking](debc_disturbed/tracking.png)' in text
    assert '(a) adaptive control tracks well' in text
    data = json.loads((tmp_path / 'metrics.json').read_text())
    assert {v['claim'] for v in data['verdicts']} == {'a', 'b', 'c1', 'c2', 'c3'}
    assert data['runs'][0]['bag'] == 'debc_nominal/bag'
    with open(tmp_path / 'summary.csv') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 12
    assert float(rows[0]['rms_error_steady_phi']) > 0
