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

"""The batch simulator is simulate run by run: states, inputs, metrics and failures."""

import math

from debc_ros.core.batch import COEFFICIENTS, simulate_batch
from debc_ros.core.controllers import REGISTRY
from debc_ros.core.controllers.debc import Debc
from debc_ros.core.disturbance import AxisDisturbance, Disturbance, disturbance_case, \
    ScaledDisturbance, Sinusoid
from debc_ros.core.model import PlantLimits, TRUE_PARAMETERS
from debc_ros.core.simulator import simulate
import numpy as np
import pytest

NAMES = sorted(REGISTRY)
TOL = 1e-9


def _plants(n, seed=5):
    rng = np.random.default_rng(seed)
    plants = {c: rng.uniform(0.3, 1.2, n) for c in COEFFICIENTS}
    for c in COEFFICIENTS:  # run 0 is the paper's arm: computed torque fails on it at 0.45 s
        plants[c][0] = getattr(TRUE_PARAMETERS, c)
    return plants


def assert_same_run(batch, i, sim):
    """Run i of a batch against simulate: same failure, states and inputs, metrics to 1e-9."""
    assert (batch.failure[i] is None) == (sim.failure is None), (batch.failure[i], sim.failure)
    if sim.failure is not None:
        assert batch.failure[i] == sim.failure
        assert batch.failure_time[i] == sim.failure_time
    else:
        assert math.isnan(batch.failure_time[i])
    rec = batch.records[i]
    assert rec.x.shape == sim.x.shape and batch.samples[i] == len(sim.t)
    np.testing.assert_allclose(rec.t, sim.t, rtol=0, atol=1e-12)
    for ours, theirs in ((rec.x, sim.x), (rec.u, sim.u), (rec.diagnostics, sim.diagnostics)):
        # Relative to each signal's size over the run, so a zero crossing is no special case.
        size = np.maximum(1.0, np.abs(theirs).max(axis=0))
        assert np.all(np.abs(ours - theirs) <= TOL * size), np.abs(ours - theirs).max(axis=0)
    ours, theirs = batch.metrics_of(i).as_dict(), sim.metrics.as_dict()
    assert set(ours) == set(theirs)
    for key, value in theirs.items():
        assert math.isclose(ours[key], value, rel_tol=TOL, abs_tol=1e-12), \
            f'run {i} {key}: batch {ours[key]!r} vs simulate {value!r}'


@pytest.mark.parametrize('name', NAMES)
def test_every_run_equals_simulate(name):
    n = 5
    plants = _plants(n)
    scale = np.array([1.0, 0.0, 0.5, 1.5, 1.2])
    batch = simulate_batch(name, plants, 'disturbed', disturbance_scale=scale, duration=1.5,
                           rate=1000.0, delay_steps=1, record=True)
    assert batch.controller == name and batch.preset == REGISTRY[name].default_preset
    for i in range(n):
        sim = simulate(name, ScaledDisturbance(disturbance_case('disturbed'), float(scale[i])),
                       duration=1.5, rate=1000.0, delay_steps=1, plant=batch.plants.arm(i))
        assert_same_run(batch, i, sim)
    if name == 'computed_torque':
        # The paper's arm diverges, with its time; another run of the same batch goes on.
        assert batch.failure[0] is not None and 0.4 < batch.failure_time[0] < 0.5
        assert batch.failure[1] is None and batch.samples[1] == 1501


def test_per_run_rates_delays_substeps_and_cases():
    custom = Disturbance(phi=AxisDisturbance((Sinusoid(5.0, 2.0),), constant=1.0),
                         ell=AxisDisturbance(step=3.0, step_time=0.4))
    cases = ['nominal', 'disturbed', custom, 'disturbed', custom, 'nominal']
    rates = [1000.0, 500.0, 1000.0, 1000.0, 500.0, 1000.0]
    delays = [0, 1, 1, 0, 0, 2]
    substeps = [1, 1, 2, 1, 3, 1]
    scale = [1.0, 0.7, 1.3, 1.0, 0.5, 1.0]
    plants = _plants(6, seed=9)
    batch = simulate_batch('debc', plants, cases, disturbance_scale=scale, duration=1.2,
                           rate=rates, delay_steps=delays, substeps=substeps, record=True)
    for i in range(6):
        shape = disturbance_case(cases[i]) if isinstance(cases[i], str) else cases[i]
        sim = simulate('debc', ScaledDisturbance(shape, scale[i]), duration=1.2, rate=rates[i],
                       delay_steps=delays[i], substeps=substeps[i], plant=batch.plants.arm(i))
        assert_same_run(batch, i, sim)
    assert list(batch.settings['rate']) == rates and list(batch.settings['substeps']) == substeps


# Tight enough that every law saturates at start-up and some runs reach an end stop.
TIGHT = PlantLimits(ell=(0.9, 1.15), effort=(150.0, 200.0))


@pytest.mark.parametrize('name', NAMES)
@pytest.mark.parametrize('anti_windup', [True, False])
def test_limits_every_run_equals_simulate(name, anti_windup):
    if not anti_windup and name not in ('debc', 'adaptive'):
        pytest.skip('a static law has no anti-windup to switch off')
    n = 4
    plants = _plants(n, seed=11)
    gains = {} if name not in ('debc', 'adaptive') else {'anti_windup': anti_windup}
    substeps = [1, 2, 1, 1]
    batch = simulate_batch(name, plants, 'disturbed', duration=1.2, delay_steps=1,
                           substeps=substeps, gains=gains, limits=TIGHT, record=True)
    saturated = stopped = False
    for i in range(n):
        sim = simulate(name, 'disturbed', duration=1.2, delay_steps=1, substeps=substeps[i],
                       gains=gains, plant=batch.plants.arm(i), limits=TIGHT)
        assert_same_run(batch, i, sim)
        assert np.all(np.abs(sim.u) <= np.array(TIGHT.effort))
        assert np.all((sim.x[:, 2] >= 0.9) & (sim.x[:, 2] <= 1.15))
        saturated |= bool(np.any(np.abs(sim.u) == np.array(TIGHT.effort)))
        stopped |= bool(np.any((sim.x[:, 2] == 0.9) | (sim.x[:, 2] == 1.15)))
    assert saturated and stopped


class _Blowup(Debc):
    """DEBC whose input turns infinite once the arm is longer than 1.196 m, for the test."""

    name = 'blowup'

    def step(self, state, t, x, ref, ops=None):
        out = super().step(state, t, x, ref, ops) if ops else super().step(state, t, x, ref)
        maximum = ops.maximum if ops else max
        return out._replace(u1=maximum(out.u1, (x[2] - 1.196) * math.inf))


def test_non_finite_input_stops_only_that_run(monkeypatch):
    monkeypatch.setitem(REGISTRY, 'blowup', _Blowup)
    plants = _plants(4, seed=2)
    plants['k_m'] = np.array([0.35, 0.3, 1.2, 0.9])
    batch = simulate_batch('blowup', plants, 'disturbed', duration=1.5, delay_steps=1,
                           record=True)
    assert any(f is not None and 'non-finite input' in f for f in batch.failure)
    assert any(f is None for f in batch.failure)
    for i in range(4):
        sim = simulate('blowup', 'disturbed', duration=1.5, delay_steps=1,
                       plant=batch.plants.arm(i))
        assert_same_run(batch, i, sim)


def test_metrics_only_by_default_and_plants_are_checked():
    batch = simulate_batch('smc', {'alpha_m': [0.4, 0.8]}, 'nominal', duration=0.5)
    assert batch.records is None and len(batch) == 2
    assert batch.metrics['rms_error_steady_phi'].shape == (2,)
    assert list(batch.plants.alpha_m) == [0.4, 0.8]
    assert list(batch.plants.k_s) == [TRUE_PARAMETERS.k_s] * 2
    with pytest.raises(ValueError, match='alpha_m'):
        simulate_batch('smc', {'alpha_m': [0.4, -1.0]}, duration=0.1)
    with pytest.raises(ValueError, match='unknown plant field'):
        simulate_batch('smc', {'alpha_x': [0.4]}, duration=0.1)
    with pytest.raises(ValueError, match='unknown controller'):
        simulate_batch('pid', {'alpha_m': [0.4]}, duration=0.1)


# Per-run gains of every law, drawn around its preset; computed torque diverges on some runs.
PER_RUN_GAINS = {
    'debc': {'k1': (20.0, 60.0), 'k2': (200.0, 900.0), 'q22': (1.0, 5.0), 'gamma': (1e5, 5e5)},
    'smc': {'lambda1': (5.0, 30.0), 'phi_b': (0.01, 0.2), 'ell_b': (0.01, 0.1), 'eta': (0.5, 5.0)},
    'adaptive': {'k1': (10.0, 40.0), 'observer_gain': (5.0, 100.0), 'gamma_input': (0.01, 1.0)},
    'computed_torque': {'k1': (12.0, 20.0), 'k2': (50.0, 80.0)},
}


@pytest.mark.parametrize('name', NAMES)
@pytest.mark.parametrize('limits', [None, TIGHT])
def test_per_run_gains_every_run_equals_simulate_exactly(name, limits):
    n = 5
    rng = np.random.default_rng(21)
    gains = {k: rng.uniform(lo, hi, n) for k, (lo, hi) in PER_RUN_GAINS[name].items()}
    plants = _plants(n, seed=13)
    kw = {} if limits is None else {'limits': limits}
    batch = simulate_batch(name, plants, 'disturbed', duration=0.8, delay_steps=1, gains=gains,
                           record=True, **kw)
    for i in range(n):
        own = {k: float(v[i]) for k, v in gains.items()}
        sim = simulate(name, 'disturbed', duration=0.8, delay_steps=1, gains=own,
                       plant=batch.plants.arm(i), **kw)
        alone = simulate_batch(name, {c: [plants[c][i]] for c in COEFFICIENTS}, 'disturbed',
                               duration=0.8, delay_steps=1, gains=own, **kw)
        assert batch.failure[i] == sim.failure
        rec = batch.records[i]
        # Same operations in the same order: identical states and inputs, not merely close.
        np.testing.assert_array_equal(rec.x, sim.x)
        np.testing.assert_array_equal(rec.u, sim.u)
        np.testing.assert_array_equal(rec.diagnostics, sim.diagnostics)
        # Metrics are sums in stepping order: equal to the run alone; to simulate's up to order.
        assert batch.metrics_of(i) == alone.metrics_of(0)
        assert_same_run(batch, i, sim)
    if name == 'computed_torque' and limits is None:
        assert any(batch.failure) and not all(batch.failure)


def test_per_run_gains_are_checked_per_run():
    with pytest.raises(ValueError, match='one value per run'):
        simulate_batch('smc', size=3, duration=0.01, gains={'lambda1': np.ones(2)})
    with pytest.raises(ValueError, match=r'lambda1=-1\.0 is below its minimum'):
        simulate_batch('smc', size=2, duration=0.01, gains={'lambda1': np.array([1.0, -1.0])})


def test_a_list_of_arms_is_one_column_per_coefficient():
    from dataclasses import replace
    from debc_ros.core.batch import ArmBatch
    plants = [replace(TRUE_PARAMETERS, mass=2.0, alpha_s=a, k_m=k)
              for a, k in ((0.1, 0.8), (0.4, 1.1))]
    batch = ArmBatch.build(plants, None)
    assert (batch.mass, batch.gravity) == (2.0, TRUE_PARAMETERS.gravity)
    assert batch.alpha_s.tolist() == [0.1, 0.4] and batch.k_m.tolist() == [0.8, 1.1]
    assert [batch.arm(i) for i in range(2)] == plants
    # A mapping with one per-run column sets the number of runs; numbers are shared by all.
    batch = ArmBatch.build({'alpha_s': [0.1, 0.2, 0.3]}, None)
    assert batch.alpha_s.tolist() == [0.1, 0.2, 0.3]
    assert batch.k_m.tolist() == [TRUE_PARAMETERS.k_m] * 3


@pytest.mark.parametrize('name', ['duration', 'rate', 'delay_steps'])
def test_a_per_run_setting_of_the_wrong_length_is_named(name):
    with pytest.raises(ValueError) as error:
        simulate_batch('debc', size=3, **{name: np.array([1, 2])})
    assert str(error.value) == (f'{name} must be a number or have one value per run (3), '
                                'got shape (2,)')


@pytest.mark.parametrize('name, values', [
    ('duration', [0.01, 0.02]), ('rate', [1000.0, 500.0]), ('delay_steps', [0, 1]),
    ('substeps', [1, 2]), ('disturbance_scale', [1.0, 0.5])])
def test_any_per_run_setting_sets_the_number_of_runs(name, values):
    result = simulate_batch('debc', {'alpha_s': 0.3}, **{name: np.array(values)})
    assert len(result.plants) == 2 and result.plants.alpha_s.tolist() == [0.3, 0.3]
    assert result.settings[name].tolist() == values
    assert result.settings['delay_steps'].dtype.kind == 'i'


def test_batch_defaults_are_simulates():
    # No delay, the disturbed case, 1 kHz: the same run as simulate's defaults.
    a = simulate_batch('debc', [TRUE_PARAMETERS], duration=1.2)
    b = simulate('debc', 'disturbed', duration=1.2)
    assert a.metrics['rms_error_steady_phi'][0] == b.metrics.rms_error_steady[0]
    assert a.settings['delay_steps'].tolist() == [0] and a.settings['rate'].tolist() == [1000.0]


def test_case_count_and_zero_coefficients():
    from debc_ros.core.batch import ArmBatch
    with pytest.raises(ValueError) as error:
        simulate_batch('debc', size=3, case=['nominal', 'disturbed'])
    assert str(error.value) == 'got 2 cases for 3 runs'
    # Stiffness and friction may be zero; the input gains may not.
    assert ArmBatch.build({'alpha_s': 0.0, 'k_f': 0.0}, None).alpha_s.tolist() == [0.0]
    with pytest.raises(ValueError) as error:
        ArmBatch.build({'k_m': 0.0}, None)
    assert str(error.value) == 'arm parameter k_m must be finite and > 0, got np.float64(0.0)'
