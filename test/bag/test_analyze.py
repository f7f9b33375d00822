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

"""Analysis of a run: aligned samples, metrics.json, figures, and the CLI."""

import json

from debc_ros.bag.analyze import analyze, main
from debc_ros.bag.synthetic import write_synthetic_run
from debc_ros.core.metrics import compute_metrics
import numpy as np

PNG = b'\x89PNG\r\n\x1a\n'


def test_analysis_of_a_full_run(full_run, tmp_path):
    path, _ = full_run
    result = analyze(path, tmp_path / 'out')
    assert result.closed and result.out_dir == tmp_path / 'out'
    # The last state has no next effort: the input held after it is unknown.
    assert result.t.shape == (2999,) and result.t[0] == 0.0
    assert result.q.shape == result.q_d.shape == result.u.shape == (2999, 2)
    expected = compute_metrics(result.t, result.q, result.q_d, result.u).as_dict()
    assert result.metrics == expected
    # The synthetic state lags the reference by 0.05 exp(-t) on both joints.
    lag = 0.05 * np.exp(-result.t)
    np.testing.assert_allclose(result.q - result.q_d, np.column_stack([lag, lag]), atol=1e-9)
    # u[k] is the input held over [t_k, t_k+1): the effort of the next state message.
    np.testing.assert_allclose(result.u[:, 0], np.cos(result.t + 1e-3), atol=1e-9)
    assert set(result.disturbance) == {'phi', 'ell'}
    assert result.disturbance['phi'] < 0.02
    assert [s['labels'] for s in result.segments] == [
        ['w_hat_phi', 'w_hat_ell', 'e_phi', 'e_ell'], ['s_phi', 's_ell']]
    assert abs(result.segments[1]['start'] - 2.0) < 1e-6
    names = sorted(p.name for p in result.figures)
    assert names == ['disturbance.png', 'inputs.png', 'joint_ell.png', 'joint_phi.png',
                     'tracking_error.png']
    for figure in result.figures:
        assert figure.read_bytes()[:8] == PNG
    data = json.loads((tmp_path / 'out' / 'metrics.json').read_text())
    assert data['closed'] is True
    assert data['metrics']['rms_error_steady_phi'] == expected['rms_error_steady_phi']
    assert data['message_counts']['/joint_states'] == 3000
    assert data['figures'] == [p.name for p in result.figures]


def test_reference_is_interpolated_at_state_stamps(tmp_path):
    path = tmp_path / 'sparse'
    write_synthetic_run(path, 1.0, rate=1000.0, topics=('/joint_states', '/reference'))
    result = analyze(path, figures=False)
    assert result.out_dir == tmp_path / 'sparse_analysis'
    np.testing.assert_allclose(result.q_d[:, 0], np.pi + 0.3 * np.sin(result.t), atol=1e-9)
    assert result.disturbance is None and result.segments == []


def test_cli_prints_a_summary(full_run, tmp_path, capsys):
    assert main([str(full_run[0]), '-o', str(tmp_path / 'cli'), '--no-figures']) == 0
    out = capsys.readouterr().out
    assert 'RMS error' in out and 'controller segments' in out
    assert (tmp_path / 'cli' / 'metrics.json').exists()
    assert not (tmp_path / 'cli' / 'inputs.png').exists()
