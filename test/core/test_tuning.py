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

"""The tuning problem: knobs, costs and constraints, each against an independent computation."""

import dataclasses
import math

from debc_ros.apps.tune import MARGIN
from debc_ros.core import tuning
from debc_ros.core.batch import COEFFICIENTS
from debc_ros.core.controllers import make_controller, REGISTRY
from debc_ros.core.controllers.debc import correction_gain, lyapunov_p
from debc_ros.core.controllers.fair import (edge_result, fair_result, tuned_preset_for,
                                            TUNED_PRESETS, tuned_result)
from debc_ros.core.controllers.search import double_pole
from debc_ros.core.disturbance import disturbance_case
from debc_ros.core.model import rk4_step, TRUE_PARAMETERS
from debc_ros.core.reference import SinusoidReference
from debc_ros.core.sampled import check_loop, feedforward_input
from debc_ros.core.simulator import REST_AT_START, simulate
import numpy as np
import pytest

LAWS = ('debc', 'smc', 'adaptive')


def _true_plant(law, gains):
    r = simulate(law, 'disturbed', duration=5.0, rate=1000.0, delay_steps=1, gains=gains)
    return dict(r.metrics.as_dict(), failure=r.failure)


def _arm(plants, i):
    return dataclasses.replace(TRUE_PARAMETERS, **{c: float(plants[c][i]) for c in COEFFICIENTS})


def _cost(law, gains, plant):
    """One run's share of the objective, from simulate and the formula of docs/tuning.md."""
    r = simulate(law, 'disturbed', duration=5.0, rate=1000.0, delay_steps=1, gains=gains,
                 plant=plant)
    if r.failure is not None:
        return tuning.FAILURE_COST
    m = r.metrics
    return m.rms_error_steady[0] / (math.pi / 2) + m.rms_error_steady[1] / 0.2


@pytest.mark.parametrize('preset', TUNED_PRESETS)
@pytest.mark.parametrize('law', LAWS)
def test_committed_tuned_preset_keeps_its_margin_and_reproduces_its_numbers(law, preset):
    result = tuned_result(preset)
    settings, entry = result['settings'], result['controllers'][law]
    rate, margin = settings['rate'], settings['margin']
    cls = REGISTRY[law]
    assert cls.PRESETS[preset] == entry['gains']
    assert set(entry['gains']) == {p.name for p in cls.PARAMETERS}
    assert entry['robust_stable'] is True and margin > 0.0 and settings['extra_delay'] == 1
    problem = tuning.TuningProblem(tuning.draw_plants(0, 1), (1.0, 1.0), rate=rate,
                                   margin=margin, extra_delay=1)
    # The radius is an eigenvalue computation: LAPACK may differ in the last bits run to run.
    radius = problem.radius(law, entry['gains'])
    assert radius == pytest.approx(entry['constraints']['robust_spectral_radius'], rel=1e-12)
    assert entry['constraints']['robust_spectral_radius'] <= 1.0 - margin
    assert entry['robust_radius_by_delay'] == pytest.approx({
        str(d): tuning.robust_radius(law, entry['gains'], rate, d) for d in (1, 2)}, rel=1e-12)
    r = simulate(law, 'disturbed', duration=5.0, rate=rate, delay_steps=1, preset=preset)
    assert dict(r.metrics.as_dict(), failure=r.failure) == entry['true_plant']
    # A realtime loop that holds a command has one more sample of delay: still no failure.
    held = simulate(law, 'disturbed', duration=5.0, rate=rate, delay_steps=2, preset=preset)
    assert held.failure is None


@pytest.mark.parametrize(('preset', 'command', 'rate'), [
    ('fair', 'tune --output DIR', 1000.0), ('fair_500hz', 'tune --output DIR --rate 500', 500.0)])
def test_committed_results_are_complete_default_runs_at_their_rate(preset, command, rate):
    result = tuned_result(preset)
    assert result['partial'] is False and set(result['controllers']) == set(LAWS)
    s = result['settings']
    assert s['command'] == command and s['rate'] == rate and tuned_preset_for(rate) == preset
    assert (s['population'], s['generations'], s['train_plants'], s['test_plants']) == (
        30, 40, 16, 200)
    assert s['margin'] == MARGIN and s['checked_delays'] == [1, 2]
    assert all(e['feasible'] for e in result['controllers'].values())


def test_the_edge_result_is_the_first_tune_without_a_margin():
    edge = edge_result()
    assert edge['settings']['command'] == 'tune --output DIR --margin 0 --extra-delay 0'
    assert edge['settings']['rate'] == 1000.0 and edge['settings']['margin'] == 0.0
    for law, entry in edge['controllers'].items():
        radius = tuning.robust_radius(law, entry['gains'])
        assert radius == pytest.approx(entry['constraints']['robust_spectral_radius'], rel=1e-12)
        assert radius < 1.0, law
        # At the edge: one more sample of delay and no arm of the box is certain.
        assert tuning.robust_radius(law, entry['gains'], delay_steps=2) > 1.0, law
    assert 'fair_edge' not in REGISTRY['debc'].PRESETS


def test_a_margin_must_hold_at_every_checked_delay():
    gains = edge_result()['controllers']['adaptive']['gains']
    plants, ideal = tuning.draw_plants(3, 1), tuning.ideal_variation()
    one = tuning.robust_radius('adaptive', gains)
    two = tuning.robust_radius('adaptive', gains, delay_steps=2)
    assert one < 0.99 < 1.0 < two
    cases = [(0.0, 0, one, True), (0.01, 0, one, True), (0.02, 0, one, False),
             (0.01, 1, two, False), (0.0, 1, two, False)]
    for margin, extra, radius, robust in cases:
        problem = tuning.TuningProblem(plants, ideal, margin=margin, extra_delay=extra)
        assert problem.delays == tuple(range(1, 2 + extra))
        ev = tuning.evaluate(problem, 'adaptive', [gains])
        assert ev.radius[0] == radius, (margin, extra)
        if robust:
            assert ev.cost[0] == ev.objective[0] < tuning.INFEASIBLE
        else:
            assert math.isnan(ev.objective[0])
            assert ev.cost[0] == tuning.UNSTABLE + radius - min(1.0, 1.0 - margin)
    slow = tuning.TuningProblem(plants, ideal, rate=500.0, extra_delay=1)
    assert slow.radius('adaptive', gains) == max(
        tuning.robust_radius('adaptive', gains, 500.0, d) for d in (1, 2))


@pytest.mark.parametrize('law', LAWS)
def test_search_space_holds_the_default_preset(law):
    space = tuning.space(law)
    preset = {**{p.name: p.default for p in REGISTRY[law].PARAMETERS},
              **REGISTRY[law].PRESETS[REGISTRY[law].default_preset]}
    assert space.gains(space.preset_point) == preset
    for knob in space.knobs:
        assert knob.low <= space.preset_point[knob.name] <= knob.high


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
    space = tuning.space('adaptive')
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
    debc = tuning.space('debc')
    unstable = tuning.evaluate(tuning.TuningProblem(plants, ideal), 'debc',
                               [debc.gains(debc.preset_point)])
    radius = tuning.robust_radius('debc', debc.gains(debc.preset_point))
    assert radius > 1.0 and unstable.cost[0] == tuning.UNSTABLE + radius - 1.0
    assert math.isnan(unstable.objective[0])


def test_a_log_knob_searches_decades_and_a_linear_knob_the_value():
    knob = tuning.Knob('w', 4.0, 400.0, 'rad/s')
    assert knob.bounds == (math.log10(4.0), math.log10(400.0))
    assert knob.value(2.0) == 100.0 and knob.coordinate(100.0) == 2.0
    assert knob.value(knob.coordinate(24.0)) == pytest.approx(24.0, rel=1e-15)
    linear = tuning.Knob('x', -1.0, 3.0, 'm', log=False)
    assert linear.bounds == (-1.0, 3.0)
    assert linear.value(2.5) == 2.5 and linear.coordinate(-0.5) == -0.5
    assert isinstance(linear.value(2), float) and isinstance(linear.coordinate(2), float)


@pytest.mark.parametrize('law', LAWS)
def test_search_space_maps_coordinates_to_knobs_and_back(law):
    space = tuning.space(law)
    assert space.bounds == [k.bounds for k in space.knobs]
    coords = space.coordinates(space.preset_point)
    assert coords == [math.log10(space.preset_point[k.name]) for k in space.knobs]
    values = space.values([b[0] for b in space.bounds])
    assert list(values) == [k.name for k in space.knobs]
    for knob in space.knobs:
        assert values[knob.name] == pytest.approx(knob.low, rel=1e-14)


def test_double_pole_gains_put_both_poles_at_minus_w():
    gains = double_pole(3.0, 5.0)
    assert gains == {'k1': 6.0, 'k2': 9.0, 'k3': 10.0, 'k4': 25.0}
    for k_rate, k_pos, w in ((gains['k1'], gains['k2'], 3.0), (gains['k3'], gains['k4'], 5.0)):
        np.testing.assert_allclose(np.roots([1.0, k_rate, k_pos]), [-w, -w], rtol=1e-7)


@pytest.mark.parametrize('w_phi,w_ell,lam', [(24.0, 24.0, 400.0), (10.0, 30.0, 50.0)])
def test_debc_knobs_give_k_o_on_the_rate_error_with_bandwidth_lambda(w_phi, w_ell, lam):
    # The claims of the comment in debc._knob_gains, checked with the law's own design functions.
    g = tuning.space('debc').to_gains({'w_phi': w_phi, 'w_ell': w_ell, 'lambda': lam})
    assert set(g) == {'k1', 'k2', 'k3', 'k4', 'q11', 'q22', 'gamma'}
    assert (g['q11'], g['q22'], g['gamma']) == (w_phi ** 2, 3.0, 2.0 * lam * w_phi ** 2)
    bandwidths = []
    for k_rate, k_pos, w in ((g['k1'], g['k2'], w_phi), (g['k3'], g['k4'], w_ell)):
        p = lyapunov_p(k_rate, k_pos, np.diag([g['q11'], g['q22']]))
        k_o = correction_gain(k_rate, k_pos, p, g['gamma'])
        # Q is phi's: K_o acts on the rate error alone where the joint's pole is w_phi.
        assert (abs(k_o[0, 0]) < 1e-9 * abs(k_o[0, 1])) == (w == w_phi)
        bandwidths.append(k_o[0, 1])
    assert bandwidths[0] == pytest.approx(lam, rel=1e-12)
    assert bandwidths[1] == pytest.approx(lam * (w_phi / w_ell) ** 4, rel=1e-12)
    ctl = make_controller('debc', 1e-3, **tuning.space('debc').gains(
        {'w_phi': w_phi, 'w_ell': w_ell, 'lambda': lam}))
    assert [j['bandwidth'] for j in ctl.design] == pytest.approx(bandwidths, rel=1e-12)


@pytest.mark.parametrize('law', ['debc', 'smc'])
def test_robust_radius_is_the_worst_check_over_the_operating_points(law):
    gains = fair_result()['controllers'][law]['gains']
    ctl = make_controller(law, 1e-3, **gains)
    ref = SinusoidReference()
    points = [(REST_AT_START, ref(0.0))] + [
        ((r.q[0], r.q_dot[0], r.q[1], r.q_dot[1]), r) for r in (ref(0.1 * k) for k in range(10))]
    radii = [check_loop(ctl, x, r, 1e-3, 1).robust_spectral_radius for x, r in points]
    assert tuning.robust_radius(law, gains) == max(radii)
    # SMC's loop depends on the state: the points do not all give one radius.
    assert (len(set(radii)) > 1) == (law == 'smc')
    slower = tuning.robust_radius(law, gains, rate=500.0)
    assert slower == max(check_loop(make_controller(law, 2e-3, **gains), x, r, 2e-3, 1)
                         .robust_spectral_radius for x, r in points)
    assert tuning.robust_radius(law, gains, delay_steps=0) == max(
        check_loop(ctl, x, r, 1e-3, 0).robust_spectral_radius for x, r in points)


def test_ideal_variation_is_the_steady_total_variation_per_second():
    ref, d = SinusoidReference(), disturbance_case('disturbed')
    for rate, duration, transient in ((1000.0, 5.0, 1.0), (500.0, 3.0, 0.5)):
        t = np.arange(int(round(duration * rate)) + 1) / rate
        u = np.stack(feedforward_input(TRUE_PARAMETERS, ref, t, d), axis=1)
        steady = u[t >= transient]
        expected = np.abs(np.diff(steady, axis=0)).sum(axis=0) / (duration - transient)
        got = tuning.ideal_variation(rate, duration, transient)
        np.testing.assert_allclose(got, expected, rtol=1e-12)
    assert tuning.ideal_variation() == tuning.ideal_variation(1000.0, 5.0, 1.0)


def test_draw_plants_is_uniform_in_the_bounds_with_one_generator_per_sample():
    bounds = tuning.DEFAULT_BOUNDS
    drawn = tuning.draw_plants(11, 3)
    for s in range(3):
        u = np.random.default_rng([11, s]).random(len(COEFFICIENTS))
        for i, c in enumerate(COEFFICIENTS):
            lo, hi = getattr(bounds, c)
            assert drawn[c][s] == lo + (hi - lo) * u[i]
    assert all(drawn[c].shape == (3,) for c in COEFFICIENTS)


def test_run_costs_weigh_each_joint_by_its_amplitude_and_fail_at_ten():
    metrics = {'rms_error_steady_phi': np.array([0.1, 0.2, np.nan]),
               'rms_error_steady_ell': np.array([0.02, 0.0, 0.01])}
    cost = tuning.run_costs(metrics, np.array([False, True, False]))
    assert cost.tolist() == [0.1 / (math.pi / 2) + 0.02 / 0.2, 10.0, 10.0]


def test_stack_gains_repeat_differing_floats_and_refuse_other_differences():
    a = {'k1': 1.0, 'k2': 2.0, 'anti_windup': True, 'p': []}
    b = {'k1': 1.0, 'k2': 3.0, 'anti_windup': True, 'p': []}
    stacked = tuning.stack_gains([a, b], 2)
    assert stacked['k1'] == 1.0 and stacked['anti_windup'] is True and stacked['p'] == []
    assert stacked['k2'].tolist() == [2.0, 2.0, 3.0, 3.0]
    with pytest.raises(ValueError, match='gain anti_windup must be the same in every gain set'):
        tuning.stack_gains([a, {**b, 'anti_windup': False}], 2)


def _evaluation(offset, n, failure):
    return tuning.Evaluation(np.arange(n) + offset, np.arange(n) + offset + 0.5,
                             np.arange(n) + offset + 0.25,
                             np.arange(2 * n).reshape(n, 2) + offset + 0.125,
                             np.arange(2 * n).reshape(n, 2) + offset + 0.0625, [failure] * n)


def test_evaluations_concatenate_field_by_field_and_report_rows():
    both = tuning.Evaluation.concatenate([_evaluation(0.0, 2, None), _evaluation(10.0, 1, 'x')])
    assert both.cost.tolist() == [0.0, 1.0, 10.0]
    assert both.objective.tolist() == [0.5, 1.5, 10.5]
    assert both.radius.tolist() == [0.25, 1.25, 10.25]
    assert both.variation_ratio.tolist() == [[0.125, 1.125], [2.125, 3.125], [10.125, 11.125]]
    assert both.peak_input.tolist() == [[0.0625, 1.0625], [2.0625, 3.0625], [10.0625, 11.0625]]
    assert both.true_failure == [None, None, 'x']
    row = both.row(2)
    assert row == {'cost': 10.0, 'objective': 10.5, 'robust_spectral_radius': 10.25,
                   'variation_ratio': [10.125, 11.125], 'peak_input_steady': [10.0625, 11.0625],
                   'true_plant_failure': 'x'}
    assert all(type(v) is float for v in (row['cost'], row['objective'],
                                          row['robust_spectral_radius'],
                                          *row['variation_ratio'], *row['peak_input_steady']))


def test_evaluate_costs_candidates_in_order_as_simulate_does_run_by_run():
    plants = tuning.draw_plants(3, 2)
    ideal = tuning.ideal_variation()
    problem = tuning.TuningProblem(plants, ideal)
    assert problem.plants == 2
    space = tuning.space('adaptive')
    a = space.gains(space.preset_point)
    # Robustly stable at the start estimates, yet it diverges on the true arm at 0.63 s.
    b = space.gains({**space.preset_point, 'w_phi': 12.0, 'observer_gain': 30.0})
    ev = tuning.evaluate(problem, 'adaptive', [a, b])
    for i, gains in enumerate((a, b)):
        costs = [_cost('adaptive', gains, _arm(plants, j)) for j in range(2)]
        assert ev.objective[i] == (costs[0] + costs[1]) / 2
        assert ev.radius[i] == tuning.robust_radius('adaptive', gains) < 1.0
    true = _true_plant('adaptive', a)
    assert ev.cost[0] == ev.objective[0]
    assert ev.variation_ratio[0].tolist() == [true['chattering_steady_phi'] / ideal[0],
                                              true['chattering_steady_ell'] / ideal[1]]
    assert ev.peak_input[0].tolist() == [true['max_input_steady_phi'],
                                         true['max_input_steady_ell']]
    failed = _true_plant('adaptive', b)['failure']
    assert failed.startswith('plant state diverged at t=0.63')
    assert ev.true_failure == [None, failed]
    assert ev.cost[1] == tuning.INFEASIBLE + tuning.FAILURE_COST
    # A candidate that is not robustly stable keeps its place and is not simulated.
    debc = tuning.space('debc')
    fair = fair_result()['controllers']['debc']['gains']
    mixed = tuning.evaluate(problem, 'debc', [debc.gains(debc.preset_point), fair])
    assert math.isnan(mixed.objective[0]) and np.isnan(mixed.variation_ratio[0]).all()
    assert np.isnan(mixed.peak_input[0]).all()
    assert mixed.cost[0] == tuning.UNSTABLE + mixed.radius[0] - 1.0
    assert mixed.cost[1] == mixed.objective[1] == (_cost('debc', fair, _arm(plants, 0))
                                                   + _cost('debc', fair, _arm(plants, 1))) / 2
    assert mixed.true_failure == [None, None]


def test_test_set_summary_counts_failures_in_the_cost_not_in_the_metrics():
    names = tuning.SUMMARY_METRICS
    metrics = {n: np.array([1.0, 2.0, 3.0, 100.0]) for n in names}
    metrics['rms_error_steady_phi'] = np.array([0.01, 0.02, 0.5, 0.0])
    metrics['rms_error_steady_ell'] = np.array([0.001, 0.002, 0.001, 0.0])
    failed = np.array([False, False, False, True])
    s = tuning.summarize_test_set(metrics, failed)
    cost = tuning.run_costs(metrics, failed)
    assert (s['plants'], s['failures']) == (4, 1)
    assert s['median'] == float(np.median(cost)) and s['p95'] == float(np.percentile(cost, 95))
    assert s['interval95'] == [float(v) for v in np.percentile(cost, [2.5, 97.5])]
    assert s['metrics']['rms_input_steady_phi']['median'] == 2.0
    assert s['metrics']['rms_input_steady_phi']['p97.5'] == float(
        np.percentile([1.0, 2.0, 3.0], 97.5))
    tracks = s['success']['rms_error_steady_phi']
    assert s['success_rate'] == sum(e <= tracks for e in (0.01, 0.02, 0.5)) / 4
    strict = tuning.summarize_test_set(metrics, failed, {'rms_error_steady_phi': 0.015})
    assert strict['success_rate'] == 0.25 and strict['success'] == {'rms_error_steady_phi': 0.015}
    # A run exactly at a bound meets it.
    at_bound = tuning.summarize_test_set(metrics, failed, {'rms_error_steady_phi': 0.02})
    assert at_bound['success_rate'] == 0.5
    inputs = [1.0, 2.0, 3.0]
    assert s['metrics']['rms_input_steady_phi'] == {
        'median': 2.0, 'p2.5': float(np.percentile(inputs, 2.5)),
        'p95': float(np.percentile(inputs, 95.0)), 'p97.5': float(np.percentile(inputs, 97.5))}
    empty = tuning.summarize_test_set({n: np.array([np.nan]) for n in names}, np.array([True]))
    none = {'median': None, 'p2.5': None, 'p95': None, 'p97.5': None}
    assert empty['metrics']['rms_input_steady_ell'] == none
