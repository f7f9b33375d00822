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

"""
The numbers README.md and docs/reproduction.md print are those a fresh run computes.

docs/reproduction.md says how to regenerate them: `python -m debc_ros.core.reproduction --json
docs/reproduction.json`, whose output is the page from "## Table" on. A change to a law, the
plant or the metrics that moves a printed number fails here until the pages are regenerated.
"""

import difflib
import json
from pathlib import Path
import re

from debc_ros.core import comparison
from debc_ros.core.controllers.fair import tuned_result
from debc_ros.core.reproduction import markdown, run
from debc_ros.core.simulator import simulate
import pytest

ROOT = Path(__file__).resolve().parents[2]
NUMBER = re.compile(r'(-?\d+\.\d+(?:e[+-]?\d+)?)')


@pytest.fixture(scope='module')
def report():
    """Run the reproduction afresh and return it as JSON would store it."""
    return json.loads(json.dumps(run()))


def _same_line(doc: str, fresh: str) -> bool:
    """
    Equal lines, where full-precision numbers may differ in their last digits.

    Rounded table values must be identical. Only the diverged states a failure message prints
    in full precision (more than 12 significant digits) are compared to a relative 1e-9: they
    amplify a last-bit difference of a linear algebra library, not a change of the code.
    """
    if doc == fresh:
        return True
    a, b = NUMBER.split(doc), NUMBER.split(fresh)
    if len(a) != len(b):
        return False
    for i, (x, y) in enumerate(zip(a, b)):
        if i % 2 == 0 or len(x.replace('-', '').replace('.', '')) <= 12:
            if x != y:
                return False
        elif abs(float(x) - float(y)) > 1e-9 * abs(float(y)):
            return False
    return True


def _assert_same_text(doc: str, fresh: str, what: str) -> None:
    doc_lines, fresh_lines = doc.splitlines(), fresh.splitlines()
    if len(doc_lines) == len(fresh_lines) and all(
            _same_line(a, b) for a, b in zip(doc_lines, fresh_lines)):
        return
    diff = '\n'.join(difflib.unified_diff(doc_lines, fresh_lines, what, 'fresh run', lineterm=''))
    pytest.fail(f'{what} is stale; regenerate it (docs/reproduction.md says how):\n{diff}')


def _numbers_close(doc, fresh, path='report'):
    """Compare two JSON values; floats to a relative 1e-9 (see _same_line), the rest exactly."""
    if isinstance(fresh, dict):
        assert isinstance(doc, dict) and doc.keys() == fresh.keys(), path
        for key in fresh:
            _numbers_close(doc[key], fresh[key], f'{path}.{key}')
    elif isinstance(fresh, list):
        assert isinstance(doc, list) and len(doc) == len(fresh), path
        for i, (a, b) in enumerate(zip(doc, fresh)):
            _numbers_close(a, b, f'{path}[{i}]')
    elif isinstance(fresh, float):
        assert isinstance(doc, float) and doc == pytest.approx(fresh, rel=1e-9, abs=0.0), path
    elif isinstance(fresh, str):
        assert _same_line(doc, fresh), path
    else:
        assert doc == fresh, path


def test_reproduction_page_is_fresh(report):
    text = (ROOT / 'docs' / 'reproduction.md').read_text(encoding='utf-8')
    head, marker, table = text.partition('## Table\n\n')
    assert marker, 'docs/reproduction.md has no "## Table" section'
    _assert_same_text(table, markdown(report), 'docs/reproduction.md')


def test_reproduction_json_is_fresh(report):
    stored = json.loads((ROOT / 'docs' / 'reproduction.json').read_text(encoding='utf-8'))
    _numbers_close(stored, report)


def _err(value):
    return f'{value:.4f}' if value >= 1e-3 else f'{value:.5f}'


def _row(label, m):
    return (f"| {label} | {_err(m['rms_error_steady_phi'])} | {_err(m['rms_error_steady_ell'])} | "
            f"{m['rms_input_steady_phi']:.1f} | {m['rms_input_steady_ell']:.1f} | "
            f"{m['chattering_steady_phi']:.0f}, {m['chattering_steady_ell']:.0f} |")


def _table_rows(text, after, before):
    section = text.split(after, 1)[1].split(before, 1)[0]
    return [line for line in section.splitlines()
            if line.startswith('| ') and not line.startswith(('| controller', '| claim'))
            and not line.startswith('| (')]


def _failure_time(failure):
    return float(re.search(r'at t=(\d+\.\d+) s', failure)[1])


def test_readme_reproduction_table_is_fresh(report):
    # README.md: disturbed case, 1 kHz with one sample of command delay.
    rows = {r['controller']: r for r in report['table']
            if r['condition'] == '1000 Hz, delay 1' and r['case'] == 'disturbed'}
    ct = rows['computed_torque']
    assert ct['metrics'] is None
    expected = [_row('debc (tuned)', rows['debc']['metrics']),
                _row("debc (paper's printed gains)", rows['debc[paper]']['metrics']),
                _row('adaptive', rows['adaptive']['metrics']),
                _row('smc', rows['smc']['metrics']),
                f"| computed_torque | diverges at {_failure_time(ct['failure']):.2f} s | | | | |"]
    readme = (ROOT / 'README.md').read_text(encoding='utf-8')
    assert _table_rows(readme, 'Reproduction of section 5', '## The main job') == expected


def _held(report, claim):
    return {cond for cond, verdicts in report['verdicts'].items()
            for v in verdicts if v['claim'] == claim and v['holds']}


def test_readme_verdicts_are_fresh(report):
    # What the verdict table of README.md says, as sets of the conditions where a claim holds.
    conditions = set(report['verdicts'])
    assert _held(report, 'a') == {c for c in conditions if c.startswith(('1000 Hz', '500 Hz'))}
    assert _held(report, 'b') == {'500 Hz, delay 1'}
    assert _held(report, 'c1') == conditions
    assert _held(report, 'c2') == set()
    # "holds only where SMC chatters": wherever it holds, SMC's input varies > 2x DEBC's.
    chatter = set()
    for c in conditions:
        rows = {r['controller']: r['metrics'] for r in report['table']
                if r['condition'] == c and r['case'] == 'disturbed'}
        if any(rows['smc'][f'chattering_steady_{j}'] > 2 * rows['debc'][f'chattering_steady_{j}']
               for j in ('phi', 'ell')):
            chatter.add(c)
    assert _held(report, 'c3') and _held(report, 'c3') <= chatter
    # "not with the printed gains": the paper preset's error is not below SMC's anywhere.
    for c in conditions:
        rows = {r['controller']: r['metrics'] for r in report['table']
                if r['condition'] == c and r['case'] == 'disturbed'}
        paper, smc = rows['debc[paper]'], rows['smc']
        assert not all(paper[f'rms_error_steady_{j}'] < smc[f'rms_error_steady_{j}']
                       for j in ('phi', 'ell')), c


def test_readme_demo_table_is_the_offline_lockstep_run():
    # README.md's `make demo` rows are ROS lockstep runs of 10 s at 1 kHz, which equal the
    # offline simulator without delay; computed torque diverges after 0.45 s in both.
    expected = []
    for preset in (None, 'fair'):
        for name in ('debc', 'adaptive', 'smc'):
            r = simulate(name, 'disturbed', duration=10.0, rate=1000.0, delay_steps=0,
                         preset=preset)
            assert r.failure is None and r.metrics.samples == 10001
            expected.append(_row(f'{name} ({preset})' if preset else name, r.metrics.as_dict()))
    readme = (ROOT / 'README.md').read_text(encoding='utf-8')
    assert _table_rows(readme, 'The disturbed-case rows:', 'With the default presets') == \
        expected
    ct = simulate('computed_torque', 'disturbed', duration=10.0, rate=1000.0, delay_steps=0)
    assert f'{_failure_time(ct.failure):.2f}' == '0.45'
    assert 'recorded all 10 001 steps' in readme and 'after 0.45 s' in readme


@pytest.fixture(scope='module')
def fair_report():
    """Run the fair comparison afresh and return it as JSON would store it."""
    return json.loads(json.dumps(comparison.run()))


def test_fair_comparison_page_is_fresh():
    # The page is the stored JSON's markdown; the next test holds that JSON to a fresh run.
    stored = json.loads((ROOT / 'docs' / 'fair-comparison.json').read_text(encoding='utf-8'))
    text = (ROOT / 'docs' / 'fair-comparison.md').read_text(encoding='utf-8')
    head, marker, table = text.partition('## Table\n\n')
    assert marker, 'docs/fair-comparison.md has no "## Table" section'
    _assert_same_text(table, comparison.markdown(stored), 'docs/fair-comparison.md')


def test_fair_comparison_json_is_fresh(fair_report):
    stored = json.loads((ROOT / 'docs' / 'fair-comparison.json').read_text(encoding='utf-8'))
    _numbers_close(stored, fair_report)


def test_fair_comparison_today_is_the_reproduction(report, fair_report):
    # The "today" verdicts on the paper's arm are docs/reproduction.md's at the same conditions.
    for cond, verdicts in report['verdicts'].items():
        if f'today, {cond}' in fair_report['verdicts']:
            assert fair_report['verdicts'][f'today, {cond}'] == verdicts, cond
    # The fair presets' held-out numbers at each rate are the test set of the tune at that rate.
    checked = set()
    for row in fair_report['held_out']:
        if row['preset'] == 'fair' and row['case'] == 'disturbed':
            preset = fair_report['tuned_presets'][row['condition']]
            held = tuned_result(preset)['controllers'][row['controller']]['test_set']
            assert {k: row[k] for k in ('failures', 'success_rate', 'median', 'p95',
                                        'metrics')} == \
                {k: held[k] for k in ('failures', 'success_rate', 'median', 'p95', 'metrics')}
            checked.add(preset)
    assert checked == {'fair', 'fair_500hz'}


def test_fair_comparison_command_prints_the_page_and_writes_the_json(monkeypatch, capsys,
                                                                     tmp_path):
    # The stored report stands in for a fresh run (the tests above hold them equal).
    fair_report = json.loads((ROOT / 'docs' / 'fair-comparison.json').read_text('utf-8'))
    monkeypatch.setattr(comparison, 'run', lambda: fair_report)
    out = tmp_path / 'fair.json'
    assert comparison.main(['--json', str(out)]) == 0
    assert capsys.readouterr().out == comparison.markdown(fair_report)
    assert out.read_text() == json.dumps(fair_report, indent=1) + '\n'
    assert comparison.main([]) == 0
    assert capsys.readouterr().out == comparison.markdown(fair_report)


def test_fair_comparison_command_help(capsys):
    with pytest.raises(SystemExit) as stop:
        comparison.main(['--help'])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith('usage: comparison [-h] [--json JSON]\n')
    assert "\nJudge section 5's claims with the fair presets.\n" in out


def test_the_pareto_fronts_of_the_docs_are_their_points():
    # docs/fair-fronts.json: each point's margin is its gains' check, its level is kept, and
    # the front is the non-dominated feasible points; the page shows the figures drawn from it.
    import copy

    from debc_ros.apps.tune import MARGIN, mark_front
    from debc_ros.core import tuning
    fronts = json.loads((ROOT / 'docs' / 'fair-fronts.json').read_text(encoding='utf-8'))
    assert fronts['partial'] is False and fronts['settings']['rate'] == 1000.0
    for kind, laws in fronts['fronts'].items():
        assert set(laws) == {'debc', 'adaptive', 'smc'}
        for law, points in laws.items():
            assert [p['level'] for p in points] == fronts['levels'][kind]
            for p in points:
                radius = max(tuning.robust_radius(law, p['gains'], 1000.0, d) for d in (1, 2))
                assert p['margin'] == pytest.approx(1.0 - radius, rel=1e-9, abs=1e-12)
                if p['feasible'] and kind == 'margin':
                    assert p['margin'] >= p['level'] and p['variation'] <= 1.5
                if p['feasible'] and kind == 'variation':
                    assert p['variation'] <= p['level'] and p['margin'] >= MARGIN
            again = copy.deepcopy(points)
            mark_front(again, kind)
            assert [p['on_front'] for p in again] == [p['on_front'] for p in points]
    page = (ROOT / 'docs' / 'fair-comparison.md').read_text(encoding='utf-8')
    for kind in fronts['fronts']:
        assert f'(images/front_{kind}.png)' in page
        assert (ROOT / 'docs' / 'images' / f'front_{kind}.png').stat().st_size > 10_000
