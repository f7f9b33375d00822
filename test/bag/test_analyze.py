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
from pathlib import Path

from debc_ros.bag.analyze import analyze, main
from debc_ros.bag.synthetic import write_simulated_run, write_synthetic_run
from debc_ros.core.metrics import compute_metrics
from debc_ros.core.simulator import simulate
import numpy as np
import pytest

PNG = b'\x89PNG\r\n\x1a\n'


def test_analysis_of_a_full_run(full_run, tmp_path):
    path, _ = full_run
    result = analyze(path, tmp_path / 'out', samples=True)
    assert result.closed and result.out_dir == tmp_path / 'out'
    # The last state has no next effort: the input held after it is unknown.
    assert result.t.shape == (2999,) and result.t[0] == 0.0
    assert result.q.shape == result.q_d.shape == result.u.shape == (2999, 2)
    # Metrics of the signals write_synthetic_run defines, built here from their formulas at
    # t_k = k ms: the error is the lag, the input held over step k the effort of state k + 1.
    t = np.arange(2999) * 1e-3
    lag = 0.05 * np.exp(-t)
    u = np.column_stack([np.cos(t + 1e-3), 0.2 * np.sin(t + 1e-3)])
    expected = compute_metrics(t, np.column_stack([lag, lag]), np.zeros((2999, 2)), u).as_dict()
    assert set(result.metrics) == set(expected)
    for key, value in expected.items():
        assert result.metrics[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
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
    assert data['metrics'] == result.metrics
    assert data['message_counts']['/joint_states'] == 3000
    assert data['figures'] == [p.name for p in result.figures]


@pytest.mark.parametrize('name', ['debc', 'smc'])
def test_analysis_of_a_simulated_run_gives_the_simulators_metrics(name, tmp_path):
    # A bag holding an offline simulation as the lockstep nodes publish it: its analysis must
    # give the simulator's metrics to the relative 2e-13 README.md states for ROS runs. The
    # bag holds one more step, whose state carries the last input of the 2 s run.
    run = simulate(name, 'disturbed', duration=2.0)
    longer = simulate(name, 'disturbed', duration=2.001)
    counts = write_simulated_run(tmp_path / 'bag', longer)
    assert counts['/joint_states'] == 2002
    result = analyze(tmp_path / 'bag', figures=False, samples=True)
    assert result.warnings == []
    np.testing.assert_array_equal(result.q, run.x[:, [0, 2]])
    np.testing.assert_array_equal(result.u, run.u)
    expected = run.metrics.as_dict()
    assert set(result.metrics) == set(expected)
    assert result.metrics['samples'] == expected['samples'] == 2001
    for key, value in expected.items():
        assert result.metrics[key] == pytest.approx(value, rel=2e-13, abs=0.0), key
    if name == 'debc':
        # The estimate against the true lumped disturbance, at every recorded instant.
        gap = longer.diagnostics[:, :2] - longer.w
        rms = np.sqrt(np.mean(gap ** 2, axis=0))
        assert result.disturbance == pytest.approx({'phi': rms[0], 'ell': rms[1]}, rel=1e-12)
    else:
        assert result.disturbance is None


def test_reference_is_interpolated_at_state_stamps(tmp_path):
    path = tmp_path / 'sparse'
    write_synthetic_run(path, 1.0, rate=1000.0, topics=('/joint_states', '/reference'))
    result = analyze(path, figures=False, samples=True)
    assert result.out_dir == tmp_path / 'sparse_analysis'
    np.testing.assert_allclose(result.q_d[:, 0], np.pi + 0.3 * np.sin(result.t), atol=1e-9)
    assert result.disturbance is None and result.segments == []


def test_cli_prints_a_summary(full_run, tmp_path, capsys):
    assert main([str(full_run[0]), '-o', str(tmp_path / 'cli'), '--no-figures']) == 0
    out = capsys.readouterr().out
    assert 'RMS error' in out and 'controller segments' in out
    assert (tmp_path / 'cli' / 'metrics.json').exists()
    assert not (tmp_path / 'cli' / 'inputs.png').exists()


def test_cli_options_reach_the_analysis(full_run, tmp_path, capsys):
    # --transient and --end change what is measured; the summary says what was found.
    assert main([str(full_run[0]), '-o', str(tmp_path / 'a'), '--no-figures', '--transient',
                 '0.5', '--end', '1.5']) == 0
    out = capsys.readouterr().out
    data = json.loads((tmp_path / 'a' / 'metrics.json').read_text())
    expected = analyze(full_run[0], tmp_path / 'b', transient=0.5, end=1.5, figures=False)
    assert data['metrics'] == expected.metrics
    assert data['metrics']['transient'] == 0.5 and data['metrics']['samples'] == 1501
    assert data['figures'] == [] and not (tmp_path / 'a' / 'inputs.png').exists()
    assert out == expected.summary().replace(str(tmp_path / 'b'), str(tmp_path / 'a')) + '\n'


def test_cli_error_is_one_line_on_stderr_and_exit_2(tmp_path, capsys):
    assert main([str(tmp_path / 'nowhere')]) == 2
    captured = capsys.readouterr()
    assert captured.out == ''
    assert captured.err.startswith('error: ') and captured.err.count('\n') == 1
    assert str(tmp_path / 'nowhere') in captured.err


def test_cli_usage_names_the_program(capsys):
    with pytest.raises(SystemExit):
        main(['--help'])
    out = capsys.readouterr().out
    assert out.startswith('usage: analyze [-h]')
    assert 'Analyse a recorded run: tracking metrics, metrics.json and the figures' in out


def test_summary_lines(full_run, tmp_path):
    result = analyze(full_run[0], tmp_path / 's', figures=False, samples=True)
    m = result.metrics
    lines = result.summary().splitlines()
    assert lines[0] == f'{result.bag}: 2999 samples over {m["duration"]:.3f} s'
    assert lines[1] == (f'  RMS error      phi {m["rms_error_phi"]:.3e} rad   '
                        f'ell {m["rms_error_ell"]:.3e} m')
    assert lines[2] == (f'  RMS error t>1s phi {m["rms_error_steady_phi"]:.3e} rad   '
                        f'ell {m["rms_error_steady_ell"]:.3e} m')
    assert lines[3].startswith(f'  max error      phi {m["max_error_phi"]:.3e} rad')
    assert lines[4] == (f'  RMS input      u1 {m["rms_input_phi"]:.3f} A   '
                        f'u2 {m["rms_input_ell"]:.3f} A')
    gap = result.disturbance
    assert lines[5] == f'  RMS w_hat - w  phi {gap["phi"]:.3e}   ell {gap["ell"]:.3e}'
    assert lines[6] == '  2 controller segments (labels changed)'
    assert lines[7] == f'  wrote {tmp_path / "s"}'
    assert len(lines) == 8
    result.closed, result.out_dir, result.segments = False, None, result.segments[:1]
    result.warnings = ['w1', 'w2']
    lines = result.summary().splitlines()
    assert lines[0].endswith(' s (bag not closed)')
    assert lines[-2:] == ['  warning: w1', '  warning: w2'] and len(lines) == 8


def test_figures_show_the_documented_series(full_run, tmp_path, monkeypatch):
    # docs/bags.md: joint vs desired, tracking errors, inputs, estimate against the true
    # disturbance; controller switches as dotted lines.
    from matplotlib.figure import Figure
    drawn = {}
    save = Figure.savefig

    labels = {}

    def record(fig, path, **kwargs):
        drawn[Path(path).name] = [[(np.asarray(line.get_xdata(), float),
                                    np.asarray(line.get_ydata(), float), line.get_linestyle())
                                   for line in ax.get_lines()] for ax in fig.axes]
        labels[Path(path).name] = ([ax.get_ylabel() for ax in fig.axes],
                                   all(ax.get_shared_x_axes().joined(fig.axes[0], ax)
                                       for ax in fig.axes[1:]))
        return save(fig, path, **kwargs)

    monkeypatch.setattr(Figure, 'savefig', record)
    result = analyze(full_run[0], tmp_path / 'f', samples=True)
    assert sorted(drawn) == sorted(p.name for p in result.figures)
    t, q, q_d, u = result.t, result.q, result.q_d, result.u

    def series(name, axis):
        return [(x, y) for x, y, style in drawn[name][axis] if style != ':']

    for i, joint in enumerate(('phi', 'ell')):
        (x0, y0), (x1, y1) = series(f'joint_{joint}.png', 0)
        np.testing.assert_array_equal(x0, t)
        np.testing.assert_array_equal(y0, q_d[:, i])
        np.testing.assert_array_equal(x1, t)
        np.testing.assert_array_equal(y1, q[:, i])
        (xe, ye), = series('tracking_error.png', i)
        np.testing.assert_array_equal(xe, t)
        np.testing.assert_array_equal(ye, q[:, i] - q_d[:, i])
        (xu, yu), = series('inputs.png', i)
        np.testing.assert_array_equal(xu, t)
        np.testing.assert_array_equal(yu, u[:, i])
        truth, estimate = series('disturbance.png', i)
        assert len(truth[0]) == 3000 and len(estimate[0]) == 3000
    assert labels == {
        'joint_phi.png': (['phi (rad)'], True), 'joint_ell.png': (['ell (m)'], True),
        'tracking_error.png': (['e_phi (rad)', 'e_ell (m)'], True),
        'inputs.png': (['u1 (A)', 'u2 (A)'], True),
        'disturbance.png': (['w_phi (rad/s^2)', 'w_ell (m/s^2)'], True)}
    for name, axes in drawn.items():
        for ax in axes:
            switches = [x for x, y, style in ax if style == ':']
            assert len(switches) == 1, name
            np.testing.assert_array_equal(switches[0], result.segments[1]['start'])


def test_disturbance_estimate_against_truth_and_segments(full_run, tmp_path):
    # The synthetic estimate is 0.95 w until the switch at 2 s, so its RMS gap is 0.05 RMS(w)
    # over the first 2 s; after the switch the diagnostics carry no estimate.
    result = analyze(full_run[0], tmp_path / 'd', figures=False, samples=True)
    t = np.arange(2000) * 1e-3
    w = np.column_stack([0.2 * np.sin(2 * t), 0.1 * np.cos(3 * t)])
    rms = 0.05 * np.sqrt(np.mean(w ** 2, axis=0))
    assert result.disturbance == pytest.approx({'phi': rms[0], 'ell': rms[1]}, rel=1e-6)
    first, second = result.segments
    assert (first['start'], first['messages']) == (0.0, 2000)
    assert first['stop'] == pytest.approx(1.999, abs=1e-9)
    assert second['messages'] == 1000 and second['stop'] == pytest.approx(2.999, abs=1e-9)
    # The jump in u at the switch: the new law's first input less the old one's last.
    k = int(np.searchsorted(result.t, second['start'] - 1e-9))
    assert second['u_jump'] == [float(v) for v in result.u[k] - result.u[k - 1]]
    assert 'u_jump' not in first


@pytest.mark.parametrize('topic', ['/controller/diagnostics', '/plant_simulator/disturbance'])
def test_estimate_or_truth_alone_is_drawn_but_not_compared(topic, tmp_path):
    path = tmp_path / 'one'
    write_synthetic_run(path, 0.5, topics=('/joint_states', '/reference', topic))
    result = analyze(path, tmp_path / 'out', samples=True)
    assert result.disturbance is None
    assert 'disturbance.png' in [p.name for p in result.figures]
    json_out = json.loads((tmp_path / 'out' / 'metrics.json').read_text())
    assert json_out['disturbance_rms_error'] is None


def test_metrics_json_holds_the_analysis(full_run, tmp_path):
    result = analyze(full_run[0], tmp_path / 'j', figures=False, samples=True)
    data = json.loads((tmp_path / 'j' / 'metrics.json').read_text())
    assert data == {
        'bag': str(full_run[0]), 'namespace': '/', 'closed': True, 'truncated': False,
        'metrics': result.metrics,
        'disturbance_rms_error': result.disturbance, 'segments': result.segments,
        'message_counts': dict(full_run[1]), 'figures': [],
        'warnings': []}
    text = (tmp_path / 'j' / 'metrics.json').read_text()
    assert text == json.dumps(data, indent=1) + '\n'


def test_an_unwritable_output_is_one_bag_error(full_run, tmp_path):
    from debc_ros.bag import BagError
    blocked = tmp_path / 'file'
    blocked.write_text('')
    with pytest.raises(BagError) as info:
        analyze(full_run[0], blocked / 'out', figures=False, samples=True)
    assert str(info.value) == f'cannot write analysis to {blocked / "out"}: Not a directory'
