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

"""The tuner: one problem for every law, a result simulate reproduces, the committed presets."""

import json
import math
import os
from pathlib import Path
import subprocess
import sys

from debc_ros.core import tuning
from debc_ros.core.batch import COEFFICIENTS
from debc_ros.core.controllers import DEFAULT_PRESET, REGISTRY
from debc_ros.core.controllers.fair import fair_result
from debc_ros.core.disturbance import disturbance_case
from debc_ros.core.model import rk4_step, TRUE_PARAMETERS
from debc_ros.core.reference import SinusoidReference
from debc_ros.core.sampled import feedforward_input
from debc_ros.core.simulator import simulate
from debc_ros.sweep import draw_samples, parse_spec
from debc_ros.tune import main
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
LAWS = ('debc', 'smc', 'adaptive')
TINY = ['--population', '5', '--generations', '1', '--train', '1', '--test', '2',
        '--workers', '1', '--no-progress']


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
    run = subprocess.run([sys.executable, '-m', 'debc_ros.tune', '--output', str(out), *TINY],
                         capture_output=True, text=True, timeout=300, env=_env(), cwd=ROOT)
    assert run.returncode == 0, run.stdout + run.stderr
    return json.loads((out / 'tuned.json').read_text())


def test_tiny_tune_is_reproduced_by_simulate(tiny):
    assert tiny['partial'] is False and set(tiny['controllers']) == set(LAWS)
    s = tiny['settings']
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
        space = tuning.SPACES[law]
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
    run = subprocess.run([sys.executable, '-m', 'debc_ros.tune', '--output', str(tmp_path),
                          '--controllers', 'pid'], capture_output=True, text=True, timeout=60,
                         env=_env(), cwd=ROOT)
    assert run.returncode == 2 and run.stderr.startswith('error: --controllers')
    assert run.stderr.count('\n') == 1


@pytest.mark.parametrize('law', LAWS)
def test_committed_fair_preset_is_robust_and_reproduces_its_numbers(law):
    entry = fair_result()['controllers'][law]
    cls = REGISTRY[law]
    assert cls.PRESETS['fair'] == entry['gains']
    assert set(entry['gains']) == {p.name for p in cls.PARAMETERS}
    assert entry['robust_stable'] is True
    assert tuning.robust_radius(law, entry['gains']) < 1.0
    r = simulate(law, 'disturbed', duration=5.0, rate=1000.0, delay_steps=1, preset='fair')
    assert dict(r.metrics.as_dict(), failure=r.failure) == entry['true_plant']


def test_committed_result_is_a_complete_default_run():
    result = fair_result()
    assert result['partial'] is False and set(result['controllers']) == set(LAWS)
    s = result['settings']
    assert s['command'] == 'tune --output DIR'
    assert (s['population'], s['generations'], s['train_plants'], s['test_plants']) == (
        30, 40, 16, 200)
    assert all(e['feasible'] for e in result['controllers'].values())


@pytest.mark.parametrize('law', LAWS)
def test_search_space_holds_the_default_preset(law):
    space = tuning.SPACES[law]
    preset = {**{p.name: p.default for p in REGISTRY[law].PARAMETERS},
              **REGISTRY[law].PRESETS[DEFAULT_PRESET[law]]}
    assert space.gains(space.preset_point) == preset
    for knob in space.knobs:
        assert knob.low <= space.preset_point[knob.name] <= knob.high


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


def test_ideal_input_makes_the_true_arm_follow_the_reference():
    # Open loop, from the reference's own state: the arm follows it to the integration error.
    ref, d = SinusoidReference(), disturbance_case('disturbed')
    rate, steps = 1000.0, 200
    u1, u2 = feedforward_input(TRUE_PARAMETERS, ref, np.arange(steps) / rate, d)
    r0 = ref(0.0)
    x = (r0.q[0], r0.q_dot[0], r0.q[1], r0.q_dot[1])
    for k in range(steps):
        x = rk4_step(TRUE_PARAMETERS, x, float(u1[k]), float(u2[k]), k / rate, 1 / rate, d)
    end = ref(steps / rate)
    assert abs(x[0] - end.q[0]) < 5e-3 and abs(x[2] - end.q[1]) < 2e-3
    # Without cancelling the disturbance it would not.
    u1, u2 = feedforward_input(TRUE_PARAMETERS, ref, np.arange(steps) / rate)
    x = (r0.q[0], r0.q_dot[0], r0.q[1], r0.q_dot[1])
    for k in range(steps):
        x = rk4_step(TRUE_PARAMETERS, x, float(u1[k]), float(u2[k]), k / rate, 1 / rate, d)
    assert abs(x[0] - end.q[0]) > 0.05 and abs(x[2] - end.q[1]) > 0.2


def test_constraints_rank_every_feasible_candidate_first():
    space = tuning.SPACES['adaptive']
    gains = space.gains(space.preset_point)
    plants = tuning.draw_plants(3, 1)
    ideal = tuning.ideal_variation()
    free = tuning.evaluate(tuning.TuningProblem(plants, ideal), 'adaptive', [gains])
    assert free.cost[0] == free.objective[0] < 2.0
    # The ratio is the true arm's steady input variation over the ideal input's.
    true = _true_plant('adaptive', gains)
    assert free.variation_ratio[0].tolist() == [true['chattering_steady_phi'] / ideal[0],
                                                true['chattering_steady_ell'] / ideal[1]]
    assert free.peak_input[0].tolist() == [true['max_input_steady_phi'],
                                           true['max_input_steady_ell']]
    # More variation than 1.5x a (here pretended) smoother ideal input: infeasible.
    smooth = tuning.evaluate(tuning.TuningProblem(plants, (ideal[0] / 2, ideal[1])),
                             'adaptive', [gains])
    over = free.variation_ratio[0][0] * 2 / 1.5 - 1.0
    assert smooth.cost[0] == pytest.approx(tuning.INFEASIBLE + over, rel=1e-12)
    # A steady peak above stated effort limits: infeasible too.
    limited = tuning.evaluate(tuning.TuningProblem(plants, ideal, (100.0, 1000.0)),
                              'adaptive', [gains])
    assert limited.cost[0] == pytest.approx(
        tuning.INFEASIBLE + true['max_input_steady_phi'] / 100.0 - 1.0, rel=1e-12)
    # Not robustly stable: not simulated, ranked behind every simulated candidate.
    debc = tuning.SPACES['debc']
    unstable = tuning.evaluate(tuning.TuningProblem(plants, ideal), 'debc',
                               [debc.gains(debc.preset_point)])
    radius = tuning.robust_radius('debc', debc.gains(debc.preset_point))
    assert radius > 1.0 and unstable.cost[0] == tuning.UNSTABLE + radius - 1.0
    assert math.isnan(unstable.objective[0])
