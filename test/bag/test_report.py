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

from debc_ros.bag.report import RunSummary, Traces, write_report
import numpy as np
import pytest


def metrics(err, peak, rms_u, var_u):
    """Metrics of one run as analyze returns them, with (phi, ell) pairs."""
    out = {}
    for key, pair in (('rms_error_steady', err), ('max_error_steady', peak),
                      ('rms_input_steady', rms_u), ('chattering_steady', var_u)):
        out[key + '_phi'], out[key + '_ell'] = pair
    return out


# ROS metrics under which (a), (b), (c1) and (c3) hold and (c2) does not; the offline repeats
# differ, and judged alone they would give the opposite verdict on (a), (b) and (c3).
ROS = {
    ('debc', 'nominal'): metrics((0.0035, 0.0039), (0.0062, 0.0056), (156.8, 156.5), (886, 1053)),
    ('debc', 'disturbed'): metrics((0.0023, 0.004), (0.0051, 0.0076), (114.8, 161.2),
                                   (644.4, 1028.6)),
    ('adaptive', 'nominal'): metrics((0.0186, 0.008), (0.0382, 0.0813), (157.4, 158.6),
                                     (873, 1052)),
    ('adaptive', 'disturbed'): metrics((0.2147, 0.2326), (0.4359, 0.4476), (104.4, 153.2),
                                       (702, 1110)),
    ('smc', 'nominal'): metrics((0.0151, 0.0081), (0.0205, 0.0141), (160.0, 207.5),
                                (1487, 35707)),
    ('smc', 'disturbed'): metrics((0.0114, 0.0092), (0.0206, 0.0146), (116.3, 215.1),
                                  (1307, 37337)),
}
OFFLINE = {
    ('debc', 'nominal'): metrics((0.0036, 0.004), (0.0063, 0.0057), (156.9, 156.6), (887, 1054)),
    ('debc', 'disturbed'): metrics((0.0024, 0.0041), (0.0052, 0.0077), (114.9, 161.3),
                                   (645, 1029)),
    ('adaptive', 'nominal'): metrics((0.09, 0.09), (0.1, 0.1), (157.5, 158.7), (874, 1053)),
    ('adaptive', 'disturbed'): metrics((0.2148, 0.2327), (0.436, 0.4477), (104.5, 153.3),
                                       (600, 900)),
    ('smc', 'nominal'): metrics((0.0152, 0.0057), (0.0205, 0.0078), (159.4, 160.1), (898, 1066)),
    ('smc', 'disturbed'): metrics((0.0115, 0.0073), (0.0205, 0.0127), (115.8, 162.8),
                                  (644, 1031)),
}
VERDICTS = {'a': 'holds', 'b': 'holds', 'c1': 'holds', 'c2': 'does not hold', 'c3': 'holds'}


@pytest.fixture()
def report(tmp_path: Path):
    runs = []
    for (name, case), m in ROS.items():
        fig = tmp_path / f'{name}_{case}' / 'tracking.png'
        fig.parent.mkdir()
        fig.write_bytes(b'png')
        runs.append(RunSummary(name, case, fig.parent / 'bag', m, [fig],
                               offline=OFFLINE[(name, case)]))
    runs.append(RunSummary('computed_torque', 'disturbed', tmp_path / 'ct', None,
                           note='plant fault: diverged'))
    path = write_report(tmp_path, runs, 'Comparison', {'mode': 'lockstep'})
    return tmp_path, path.read_text()


def test_table_shows_ros_and_offline_rows(report):
    _, text = report
    rows = [line for line in text.splitlines() if line.startswith('| debc | disturbed |')]
    assert rows == [
        '| debc | disturbed | ROS | 0.0023 | 0.0040 | 0.0051 | 0.0076 | 114.8 | 161.2 | 644 '
        '| 1029 |',
        '| debc | disturbed | offline | 0.0024 | 0.0041 | 0.0052 | 0.0077 | 114.9 | 161.3 | 645 '
        '| 1029 |']
    assert '| smc | nominal | ROS | 0.0151 | 0.0081 | 0.0205 | 0.0141 | 160.0 | 207.5 | 1487 ' \
        '| 35707 |' in text
    assert ('| computed_torque | disturbed | ROS | failed: plant fault: diverged |'
            + '  |' * 7 + '\n') in text
    assert '| computed_torque | disturbed | offline |' not in text
    assert '![debc disturbed tracking](debc_disturbed/tracking.png)' in text
    assert 'Bag: `ct` (plant fault: diverged)' in text


def test_verdicts_follow_the_ros_metrics(report):
    out_dir, text = report
    for claim, verdict in VERDICTS.items():
        lines = [line for line in text.splitlines() if line.startswith(f'| ({claim}) ')]
        assert len(lines) == 1 and lines[0].split(' | ')[1] == verdict, (claim, lines)
    assert '| (b) SMC tracks adequately under the disturbance but its control chatters | ' \
        'holds | steady RMS error 0.0114 rad / 0.0092 m (within the boundary layers); input ' \
        'variation 1307 / 37337 A/s, 36.30x that of DEBC (chatter means > 2x) |' in text
    data = json.loads((out_dir / 'metrics.json').read_text())
    assert {v['claim']: 'holds' if v['holds'] else 'does not hold'
            for v in data['verdicts']} == VERDICTS
    assert data['settings'] == {'mode': 'lockstep'}
    assert [(r['controller'], r['case']) for r in data['runs']] == [
        *ROS, ('computed_torque', 'disturbed')]
    assert data['runs'][1]['bag'] == 'debc_disturbed/bag'
    assert data['runs'][1]['metrics'] == ROS[('debc', 'disturbed')]
    assert data['runs'][1]['offline'] == OFFLINE[('debc', 'disturbed')]
    assert data['runs'][-1]['metrics'] is None and data['runs'][-1]['note'] == \
        'plant fault: diverged'


def test_summary_csv_has_every_source_row(report):
    out_dir, _ = report
    with open(out_dir / 'summary.csv') as f:
        rows = list(csv.DictReader(f))
    assert [(r['controller'], r['case'], r['source']) for r in rows] == [
        (name, case, source) for name, case in ROS for source in ('ros', 'offline')]
    for row in rows:
        source = ROS if row['source'] == 'ros' else OFFLINE
        expected = source[(row['controller'], row['case'])]
        assert row['variant'] == row['preset'] == ''
        assert {k: float(v) for k, v in row.items()
                if k not in ('controller', 'case', 'source', 'preset', 'variant')} == expected


def test_report_layout(report):
    out_dir, text = report
    lines = text.splitlines()
    assert lines[:3] == ['# Comparison', '', '- mode: lockstep']
    assert lines[4].startswith('Steady state after the first second;')
    assert lines[6] == ('| controller | case | source | RMS e_phi (rad) | RMS e_ell (m) | '
                        'max e_phi (rad) | max e_ell (m) | RMS u1 (A) | RMS u2 (A) | '
                        'var u1 (A/s) | var u2 (A/s) |')
    assert lines[7] == '|---|---|---|' + '---|' * 8
    headings = [line for line in lines if line.startswith('#')]
    assert headings == ['# Comparison', '## Claims of section 5', '## Runs',
                        *[f'### {name}, {case}' for name, case in ROS],
                        '### computed_torque, disturbed']
    assert '| claim | verdict | why |' in lines
    i = lines.index('### debc, nominal')
    assert lines[i:i + 5] == ['### debc, nominal', '', 'Bag: `debc_nominal/bag`', '',
                              '![debc nominal tracking](debc_nominal/tracking.png)']
    data = json.loads((out_dir / 'metrics.json').read_text())
    assert all(r['settings'] == {} for r in data['runs'])
    assert data['runs'][0]['note'] == ''


def test_report_returns_its_path_and_writes_run_settings(tmp_path):
    run = RunSummary('smc', 'nominal', tmp_path / 'smc' / 'bag', ROS[('smc', 'nominal')],
                     settings={'rate': 500.0}, note='realtime')
    path = write_report(tmp_path, [run], 'One run', {})
    assert path == tmp_path / 'report.md'
    text = path.read_text()
    assert text.startswith('# One run\n\n\nSteady state')
    assert 'Bag: `smc/bag` (realtime)' in text
    data = json.loads((tmp_path / 'metrics.json').read_text())
    assert data['runs'][0]['settings'] == {'rate': 500.0} and data['runs'][0]['offline'] is None
    with open(tmp_path / 'summary.csv') as f:
        rows = list(csv.reader(f))
    assert rows[0][:3] == ['controller', 'case', 'source'] and len(rows) == 2
    assert rows[1][:3] == ['smc', 'nominal', 'ros']


def test_a_failed_offline_repetition_shows_its_failure(tmp_path):
    """An offline run that diverged gets a failure row, never metrics of its partial run."""
    run = RunSummary('computed_torque', 'disturbed', tmp_path / 'bag', None,
                     note='the plant stopped on a model fault',
                     offline_note='plant state diverged at t=0.448000 s')
    text = write_report(tmp_path, [run], 'x', {}).read_text()
    assert '| computed_torque | disturbed | offline | failed: plant state diverged at ' \
        't=0.448000 s |' in text
    assert '| computed_torque | disturbed | ROS | failed: the plant stopped on a model fault |' \
        in text
    payload = json.loads((tmp_path / 'metrics.json').read_text())
    assert payload['runs'][0]['offline_note'] == 'plant state diverged at t=0.448000 s'


def test_report_text_in_full(tmp_path):
    from debc_ros.core.reproduction import CLAIMS, judge
    ros, offline = ROS[('smc', 'disturbed')], OFFLINE[('smc', 'disturbed')]
    fig = tmp_path / 'smc' / 'inputs.png'
    runs = [RunSummary('smc', 'disturbed', tmp_path / 'smc' / 'bag', ros, [fig], offline=offline),
            RunSummary('adaptive', 'nominal', tmp_path / 'ad' / 'bag', None, note='timeout')]
    text = write_report(tmp_path, runs, 'T', {'mode': 'realtime', 'rate': 500.0}).read_text()
    verdicts = judge({('smc', 'disturbed'): ros, ('adaptive', 'nominal'): None})
    expected = [
        '# T', '', '- mode: realtime', '- rate: 500.0', '',
        'Steady state after the first second; "var" is the input\'s total variation per second. '
        '"offline" repeats the run in the offline simulator with the same gains, rate and delay '
        'semantics.', '',
        '| controller | case | source | RMS e_phi (rad) | RMS e_ell (m) | max e_phi (rad) | '
        'max e_ell (m) | RMS u1 (A) | RMS u2 (A) | var u1 (A/s) | var u2 (A/s) |',
        '|---|---|---|---|---|---|---|---|---|---|---|',
        '| smc | disturbed | ROS | 0.0114 | 0.0092 | 0.0206 | 0.0146 | 116.3 | 215.1 | 1307 | '
        '37337 |',
        '| smc | disturbed | offline | 0.0115 | 0.0073 | 0.0205 | 0.0127 | 115.8 | 162.8 | 644 | '
        '1031 |',
        '| adaptive | nominal | ROS | failed: timeout |' + '  |' * 7,
        '', '## Claims of section 5', '', '| claim | verdict | why |', '|---|---|---|',
        *[f'| ({v.claim}) {CLAIMS[v.claim]} | {v.text} | {v.reason} |' for v in verdicts],
        '', 'docs/reproduction.md repeats these verdicts at lower sample rates with the offline '
        'simulator.', '', '## Runs', '',
        '### smc, disturbed', '', 'Bag: `smc/bag`', '', '![smc disturbed inputs](smc/inputs.png)',
        '', '### adaptive, nominal', '', 'Bag: `ad/bag` (timeout)', '', '']
    assert text.split('\n') == expected
    data = (tmp_path / 'metrics.json').read_text()
    assert data == json.dumps(json.loads(data), indent=1)


def test_variant_runs_are_listed_with_their_scenario_and_not_judged(tmp_path):
    """Runs at current limits are shown apart from the default laws and judged by nothing."""
    plain = RunSummary('debc', 'disturbed', tmp_path / 'a' / 'bag', ROS[('debc', 'disturbed')])
    limited = RunSummary('debc', 'disturbed', tmp_path / 'b' / 'bag',
                         {**ROS[('debc', 'disturbed')], 'rms_error_steady_phi': 9.0},
                         variant='400 / 500 A, anti-windup off',
                         scenario={'time_saturated': [0.106, 0.002], 'recovery_time': None})
    write_report(tmp_path, [plain, limited], 'Saturation', {})
    text = (tmp_path / 'report.md').read_text()
    assert '| debc (400 / 500 A, anti-windup off) | disturbed | ROS | 9.0000 |' in text
    assert '### debc (400 / 500 A, anti-windup off), disturbed' in text
    assert '- time at the current limit: 0.106 / 0.002 s (u1 / u2)' in text
    assert '- tracking never settled inside the steady band' in text
    data = json.loads((tmp_path / 'metrics.json').read_text())
    assert [r['variant'] for r in data['runs']] == ['', '400 / 500 A, anti-windup off']
    assert data['runs'][1]['scenario'] == {'time_saturated': [0.106, 0.002],
                                           'recovery_time': None}
    # The verdicts see the plain run only: with the limited run's 9 rad they would differ.
    alone = tmp_path / 'alone'
    alone.mkdir()
    write_report(alone, [plain], 'Saturation', {})
    assert json.loads((alone / 'metrics.json').read_text())['verdicts'] == data['verdicts']
    with open(tmp_path / 'summary.csv') as f:
        rows = list(csv.DictReader(f))
    assert [r['variant'] for r in rows] == ['', '400 / 500 A, anti-windup off']


def _traces(seed: int, n: int = 200):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    return Traces.from_arrays(t, rng.normal(size=(n, 2)), rng.normal(size=(n, 2)))


def test_overlay_figures_draw_every_run_that_did_not_fail(tmp_path):
    runs = [RunSummary(name, case, tmp_path / f'{name}_{case}' / 'bag', m,
                       traces=_traces(i))
            for i, ((name, case), m) in enumerate(ROS.items())]
    runs.append(RunSummary('computed_torque', 'disturbed', tmp_path / 'ct' / 'bag', None,
                           note='the plant stopped', traces=_traces(9)))
    write_report(tmp_path, runs, 'Comparison', {})
    text = (tmp_path / 'report.md').read_text()
    for stem in ('tracking_error_nominal', 'tracking_error_rms_nominal', 'input_nominal',
                 'tracking_error_disturbed', 'tracking_error_rms_disturbed', 'input_disturbed'):
        assert f'![{stem}]({stem}.png)' in text
        assert (tmp_path / f'{stem}.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert 'Not drawn in the disturbed case (the run failed): computed_torque.' in text
    assert 'Not drawn in the nominal case' not in text
    from debc_ros.bag.report import overlay_figures
    figures = overlay_figures(tmp_path, runs)
    assert [(case, omitted, path.name) for case, omitted, path in figures] == [
        ('nominal', [], 'tracking_error_nominal.png'),
        ('nominal', [], 'tracking_error_rms_nominal.png'), ('nominal', [], 'input_nominal.png'),
        ('disturbed', ['computed_torque'], 'tracking_error_disturbed.png'),
        ('disturbed', ['computed_torque'], 'tracking_error_rms_disturbed.png'),
        ('disturbed', ['computed_torque'], 'input_disturbed.png')]
    assert text.count('Not drawn in the disturbed case') == 1
    # A single run per case has nothing to be overlaid with.
    assert overlay_figures(tmp_path, runs[:1]) == []


def test_a_preset_set_is_judged_again_with_the_defaults_of_the_other_laws(tmp_path):
    """The fair runs replace their law's default run in a second set of verdicts."""
    runs = [RunSummary(name, case, tmp_path / f'{name}_{case}' / 'bag', m)
            for (name, case), m in ROS.items()]
    # A fair smc that tracks better than debc: (c1) no longer holds in the fair set.
    fair = metrics((0.001, 0.002), (0.002, 0.003), (115.0, 160.0), (650.0, 1030.0))
    runs.append(RunSummary('smc', 'disturbed', tmp_path / 'f' / 'bag', fair, preset='fair'))
    write_report(tmp_path, runs, 'Comparison', {})
    data = json.loads((tmp_path / 'metrics.json').read_text())
    default = {v['claim']: v['holds'] for v in data['verdicts']}
    fair_set = {v['claim']: v['holds'] for v in data['preset_verdicts']['fair']}
    assert default['c1'] is True and fair_set['c1'] is False
    assert default['a'] == fair_set['a']
    text = (tmp_path / 'report.md').read_text()
    assert 'With the fair presets (a law without one keeps its default):' in text
    assert '| smc (fair preset) | disturbed | ROS | 0.0010 | 0.0020 |' in text
    # Markdown renders a table only after a blank line.
    lines = text.splitlines()
    starts = [i for i, line in enumerate(lines)
              if line.startswith('|') and not lines[i - 1].startswith('|')]
    assert len(starts) >= 3 and all(lines[i - 1] == '' for i in starts)
    assert set(data['runs'][0]) == {'controller', 'case', 'bag', 'metrics', 'offline',
                                    'offline_note', 'note', 'settings', 'segments', 'preset',
                                    'variant', 'scenario'}
    assert [r['segments'] for r in data['runs']] == [list(r.segments) for r in runs]
    tiny = metrics((2.868e-4, 0.0), (6e-4, 4e-4), (114.3, 162.5), (640.4, 1000.0))
    write_report(tmp_path, [RunSummary('debc', 'disturbed', tmp_path / 'g' / 'bag', tiny)],
                 'Tiny', {})
    assert '| debc | disturbed | ROS | 2.87e-04 | 0.0000 | 6.00e-04 | 4.00e-04 | 114.3 |' in \
        (tmp_path / 'report.md').read_text()
    assert [r['preset'] for r in data['runs']][-1] == 'fair'


def test_a_switch_segment_is_named_by_its_diagnostic_labels():
    from debc_ros.bag.report import law_of
    from debc_ros.core.controllers import REGISTRY
    for name, cls in REGISTRY.items():
        assert law_of(list(cls.diagnostic_labels)) == name
    assert law_of(['a', 'b']) == 'a, b'
    assert law_of([]) == ''


def test_preset_verdicts_overlays_and_switches_in_full(tmp_path):
    from debc_ros.core.controllers import REGISTRY
    from debc_ros.core.reproduction import judge
    runs = [RunSummary(name, case, tmp_path / f'{name}_{case}' / 'bag', m, traces=_traces(i))
            for i, ((name, case), m) in enumerate(ROS.items())]
    runs[1].segments = [
        {'start': 0.0, 'labels': list(REGISTRY['debc'].diagnostic_labels)},
        {'start': 2.0, 'labels': list(REGISTRY['smc'].diagnostic_labels), 'u_jump': [1.5, -2.25]},
        {'start': 2.5, 'labels': ['a', 'b']}]
    fair = metrics((0.001, 0.002), (0.002, 0.003), (115.0, 160.0), (650.0, 1030.0))
    runs.append(RunSummary('smc', 'disturbed', tmp_path / 'f' / 'bag', fair, preset='fair'))
    lines = write_report(tmp_path, runs, 'Comparison', {}).read_text().split('\n')
    mixed = {**ROS, ('smc', 'disturbed'): fair}
    start = lines.index('With the fair presets (a law without one keeps its default):')
    expected = ['', '| claim | verdict | why |', '|---|---|---|',
                *[f'| ({v.claim}) | {v.text} | {v.reason} |' for v in judge(mixed)], '']
    assert lines[start + 1:start + 1 + len(expected)] == expected
    assert {'holds', 'does not hold'} <= {line.split(' | ')[1] for line in expected[3:-1]}
    overlaid = lines.index('## Every controller overlaid')
    assert lines[overlaid + 1:overlaid + 3] == ['', '![tracking_error_nominal]'
                                                    '(tracking_error_nominal.png)']
    section = lines.index('### debc, disturbed')
    assert lines[section + 3:section + 7] == [
        '', '- switch at t = 2.000 s to smc: jump in u = [1.5, -2.25] A',
        '- switch at t = 2.500 s to a, b', '']


def test_windowed_rms_is_the_rms_of_the_trailing_window():
    from debc_ros.bag.report import windowed_rms
    t = np.arange(0, 1000) * 1e-3
    e = np.column_stack((np.full(1000, 3e-4), np.where(np.arange(1000) % 2, 0.4, -0.4)))
    rms = windowed_rms(t, e, window=0.1)
    # Constant magnitudes keep their value from the first sample on, far apart as they are.
    np.testing.assert_allclose(rms, np.column_stack((np.full(1000, 3e-4), np.full(1000, 0.4))),
                               rtol=1e-12)
    # A step: the window holds 100 samples (0.1 s at 1 kHz); 50 of them after the step.
    step = np.where(np.arange(1000) >= 500, 1.0, 0.0)[:, None]
    rms = windowed_rms(t, step, window=0.1)[:, 0]
    assert rms[499] == 0.0 and rms[500] == pytest.approx(np.sqrt(1 / 100), rel=1e-12)
    assert rms[549] == pytest.approx(np.sqrt(50 / 100), rel=1e-12)
    assert rms[599] == pytest.approx(1.0, rel=1e-12) and rms[2] == 0.0
