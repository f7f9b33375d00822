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

"""The tune command: a small run that simulate reproduces, its options and exit status."""

import json
import os
from pathlib import Path
import subprocess
import sys

from debc_ros.apps.sweep import draw_samples, parse_spec
from debc_ros.apps.tune import main, mark_front, TuneSettings
from debc_ros.core import tuning
from debc_ros.core.batch import COEFFICIENTS
from debc_ros.core.controllers import REGISTRY
from debc_ros.core.simulator import simulate
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
LAWS = ('debc', 'smc', 'adaptive')
# At the edge (no margin, one sample of delay): a budget this small finds a feasible candidate of
# every law only there.
TINY = ['--population', '5', '--generations', '1', '--train', '1', '--test', '2',
        '--workers', '1', '--no-progress', '--margin', '0', '--extra-delay', '0']


def _env():
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(filter(None, [str(ROOT), env.get('PYTHONPATH')]))
    return env


def _true_plant(law, gains):
    r = simulate(law, 'disturbed', duration=5.0, rate=1000.0, delay_steps=1, gains=gains)
    return dict(r.metrics.as_dict(), failure=r.failure)


@pytest.fixture(scope='module')
def tiny(tmp_path_factory):
    """Tune every law with the smallest budget, on a one-worker embedded cluster."""
    out = tmp_path_factory.mktemp('tune')
    run = subprocess.run([sys.executable, '-m', 'debc_ros.apps.tune', '--output', str(out), *TINY],
                         capture_output=True, text=True, timeout=300, env=_env(), cwd=ROOT)
    assert run.returncode == 0, run.stdout + run.stderr
    return json.loads((out / 'tuned.json').read_text())


def test_tiny_tune_is_reproduced_by_simulate(tiny):
    assert tiny['partial'] is False and set(tiny['controllers']) == set(LAWS)
    s = tiny['settings']
    assert (s['rate'], s['margin'], s['extra_delay'], s['checked_delays']) == (1000.0, 0.0, 0, [1])
    assert s['command'].endswith('--margin 0 --extra-delay 0')
    assert (s['population'], s['generations'], s['train_plants'], s['test_plants']) == \
        (5, 1, 1, 2)
    assert s['evaluations_per_law'] == 10 and s['test_seed'] != s['train_seed']
    assert tiny['timing']['workers'] == 1
    for law, entry in tiny['controllers'].items():
        names = {p.name for p in REGISTRY[law].PARAMETERS}
        assert set(entry['gains']) == names, law
        assert entry['evaluations'] == 10
        # The reported true-arm numbers are simulate's with the tuned gains, to the last bit.
        assert _true_plant(law, entry['gains']) == entry['true_plant'], law
        assert entry['robust_stable'] is True and entry['feasible'] is True
        assert tuning.robust_radius(law, entry['gains']) < 1.0
        problem = tuning.TuningProblem(tuning.draw_plants(s['train_seed'], 1),
                                       tuning.ideal_variation())
        again = tuning.evaluate(problem, law, [entry['gains']])
        assert again.cost[0] == again.objective[0] == entry['objective'], law
        held = entry['test_set']
        assert held['plants'] == 2 and held['seed'] == s['test_seed']
        assert 0.0 <= held['success_rate'] <= 1.0 and held['median'] <= held['p95']


def test_tuned_gains_come_from_the_documented_search_space(tiny):
    for law, entry in tiny['controllers'].items():
        space = tuning.space(law)
        ranges = tiny['settings']['ranges'][law]
        assert list(ranges) == [k.name for k in space.knobs]
        for knob in space.knobs:
            assert knob.low <= entry['knobs'][knob.name] <= knob.high
        assert space.gains(entry['knobs']) == entry['gains']


@pytest.mark.parametrize('argv,message', [
    (['--population', '4'], '--population: must be >= 5'),
    (['--generations', '0'], '--generations: must be >= 1'),
    (['--controllers', 'debc,pid'], '--controllers: must be distinct names'),
    (['--effort-limits', '400', '-1'], '--effort-limits: must be two finite values > 0'),
    (['--workers', '0'], '--workers: must be >= 1'),
    (['--train', 'many'], "argument --train: invalid int value: 'many'"),
    (['--margin', '1'], '--margin: must be in [0, 1), got 1'),
    (['--rate', '0'], '--rate: must be in [1, 10000] Hz, got 0'),
    (['--extra-delay', '-1'], '--extra-delay: must be >= 0, got -1'),
    (['--front-margins', '0,1.2'], '--front-margins: each must be in [0, 1)'),
    (['--front-variations', 'x'], 'want numbers separated by commas'),
])
def test_bad_option_is_one_line_and_exit_2(argv, message, tmp_path, capsys):
    try:
        code = main(['--output', str(tmp_path / 'out'), *argv])
    except SystemExit as stop:
        code = stop.code
    err = capsys.readouterr().err
    assert code == 2 and err.count('\n') == 1 and message in err, err
    assert not (tmp_path / 'out').exists()


def test_bad_option_exit_status_from_the_command(tmp_path):
    run = subprocess.run([sys.executable, '-m', 'debc_ros.apps.tune', '--output', str(tmp_path),
                          '--controllers', 'pid'], capture_output=True, text=True, timeout=60,
                         env=_env(), cwd=ROOT)
    assert run.returncode == 2 and run.stderr.startswith('error: --controllers')
    assert run.stderr.count('\n') == 1


def test_training_and_held_out_arms_are_the_sweeps_draws():
    bounds = tuning.DEFAULT_BOUNDS
    spec = parse_spec({'controllers': ['debc'], 'samples': 7, 'seed': 5,
                       'plant': {c: list(getattr(bounds, c)) for c in COEFFICIENTS}})
    drawn = draw_samples(spec, 0, 7)
    mine = tuning.draw_plants(5, 7)
    for c in COEFFICIENTS:
        np.testing.assert_array_equal(mine[c], drawn[c])
        assert np.all((mine[c] >= getattr(bounds, c)[0]) & (mine[c] <= getattr(bounds, c)[1]))
    assert not np.array_equal(tuning.draw_plants(6, 7)['alpha_m'], mine['alpha_m'])


def test_settings_name_their_command_rate_and_margin():
    settings = TuneSettings(rate=500.0, margin=0.01, seed=12345678)
    assert settings.command == 'tune --output DIR --seed 12345678 --rate 500 --margin 0.01'
    problem = settings.problem()
    assert (problem.rate, problem.margin, problem.extra_delay, problem.delays) == \
        (500.0, 0.01, 1, (1, 2))
    assert problem.ideal_variation == tuning.ideal_variation(500.0)
    assert TuneSettings().command == 'tune --output DIR'


def test_front_points_dominated_or_infeasible_are_off_the_front():
    points = [{'objective': 1.0, 'margin': 0.01, 'variation': 1.2, 'feasible': True},
              {'objective': 2.0, 'margin': 0.005, 'variation': 1.1, 'feasible': True},
              {'objective': 0.5, 'margin': 0.002, 'variation': 1.4, 'feasible': True},
              {'objective': 0.1, 'margin': 0.05, 'variation': 1.0, 'feasible': False},
              {'objective': 1.0, 'margin': 0.01, 'variation': 1.3, 'feasible': True},
              {'objective': 1.5, 'margin': 0.01, 'variation': 1.25, 'feasible': True}]
    mark_front(points, 'margin')
    # The second has less margin and more error than the first; the fourth is infeasible; the
    # last has the first's margin and more error. Equal points do not dominate each other.
    assert [p['on_front'] for p in points] == [True, False, True, False, True, False]
    mark_front(points, 'variation')
    assert [p['on_front'] for p in points] == [True, True, True, False, False, False]


def test_a_tiny_front_writes_points_json_and_figures(tmp_path):
    out = tmp_path / 'front'
    run = subprocess.run([sys.executable, '-m', 'debc_ros.apps.tune', '--output', str(out),
                          '--front', '--controllers', 'debc,adaptive', '--front-margins',
                          '0,0.004', '--front-variations', '1.5', *TINY[:-4]],
                         capture_output=True, text=True, timeout=300, env=_env(), cwd=ROOT)
    assert run.returncode == 0, run.stdout + run.stderr
    front = json.loads((out / 'front.json').read_text())
    assert front['levels'] == {'margin': [0.0, 0.004], 'variation': [1.5]}
    assert set(front['fronts']) == {'margin', 'variation'}
    for kind, laws in front['fronts'].items():
        assert set(laws) == {'debc', 'adaptive'}
        for law, points in laws.items():
            assert [p['level'] for p in points] == front['levels'][kind]
            for p in points:
                radius = max(tuning.robust_radius(law, p['gains'], 1000.0, d) for d in (1, 2))
                assert p['margin'] == pytest.approx(1.0 - radius, rel=1e-9, abs=1e-12)
                if kind == 'margin' and p['feasible']:
                    assert p['margin'] >= p['level']
        assert (out / f'front_{kind}.png').stat().st_size > 10_000
    assert 'front of debc' in run.stdout
