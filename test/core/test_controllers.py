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

"""Every registered controller through the same checks."""

from importlib import metadata
import math
import re

from debc_ros.core import controllers
from debc_ros.core.controllers import discover, fair, fair_compared, make_controller, \
    register, REGISTRY
from debc_ros.core.controllers.base import DEFAULT_BOUNDS
from debc_ros.core.disturbance import AxisDisturbance, Disturbance
from debc_ros.core.model import NOMINAL_PARAMETERS, TRUE_PARAMETERS
from debc_ros.core.params import ParameterError
from debc_ros.core.reference import ReferenceSample, SinusoidReference
from debc_ros.core.simulator import simulate
import numpy as np
import pytest

NAMES = sorted(REGISTRY)
REF = SinusoidReference()


def on_reference(t):
    s = REF(t)
    return (s.q[0], s.q_dot[0], s.q[1], s.q_dot[1]), s


def test_registry_has_the_four_laws_with_their_presets():
    assert list(REGISTRY) == ['debc', 'adaptive', 'smc', 'computed_torque']
    assert {n: c.default_preset for n, c in REGISTRY.items()} == {
        'debc': 'tuned', 'adaptive': 'tuned', 'smc': 'paper', 'computed_torque': 'paper'}
    assert {n: 'fair' in c.PRESETS for n, c in REGISTRY.items()} == {
        'debc': True, 'adaptive': True, 'smc': True, 'computed_torque': False}
    assert {n: c.runtime_read_only for n, c in REGISTRY.items()} == {
        'debc': ('p', 'k_o'), 'adaptive': (), 'smc': (), 'computed_torque': ()}


@pytest.mark.parametrize('name', NAMES)
def test_interface_contract(name):
    ctl = make_controller(name, 1e-3)
    x, ref = on_reference(0.2)
    ctl.reset(0.2, x, ref)
    u = ctl.update(0.2, x, ref)
    assert len(u) == 2 and all(math.isfinite(v) for v in u)
    assert len(ctl.diagnostics) == len(ctl.diagnostic_labels) > 0
    assert len(set(ctl.diagnostic_labels)) == len(ctl.diagnostic_labels)
    for loop in ctl.loop_model(x, ref):
        assert loop.D.shape == (1, 2)
        assert loop.A.shape[0] == loop.B.shape[0] == loop.C.shape[1]
        assert 0 < loop.gain_range[0] <= loop.gain_range[1]
    for spec in type(ctl).PARAMETERS:
        assert spec.description
    for preset in type(ctl).PRESETS:
        make_controller(name, 1e-3, preset=preset)


@pytest.mark.parametrize('name', NAMES)
def test_invalid_gains_are_refused_with_a_reason(name):
    ctl = make_controller(name, 1e-3)
    spec = next(s for s in type(ctl).PARAMETERS if isinstance(s.default, float))
    before = dict(ctl.gains)
    with pytest.raises(ParameterError, match=spec.name):
        ctl.set_gains(**{spec.name: -1.0e12})
    with pytest.raises(ParameterError, match='unknown parameter'):
        ctl.set_gains(no_such_gain=1.0)
    with pytest.raises(ParameterError, match='finite'):
        ctl.set_gains(**{spec.name: math.nan})
    assert ctl.gains == before
    with pytest.raises(ValueError, match='unknown controller'):
        make_controller('pid', 1e-3)


@pytest.mark.parametrize('name', [n for n in NAMES if n != 'computed_torque'])
def test_nominal_case_tracks(name):
    r = simulate(name, 'nominal', duration=3.0)
    assert r.failure is None
    assert max(r.metrics.rms_error_steady) < 0.05
    assert np.all(np.isfinite(r.diagnostics))


def test_computed_torque_with_the_wrong_model_does_not_track():
    # The paper's starting point: without the true parameters eq. (12) leaves a large error.
    r = simulate('computed_torque', 'nominal', duration=3.0)
    assert r.failure is not None or max(r.metrics.rms_error_steady) > 0.1


@pytest.mark.parametrize('preset', ['tuned', 'paper', 'paper_gains'])
@pytest.mark.parametrize('t', [0.3, 1.1])
def test_debc_switch_is_bumpless(preset, t):
    # docs/nodes.md: DEBC chooses its estimate so that its first output is u_prev (jump 0 A);
    # what remains is the rounding of the law's terms, a few ulps of 100 A.
    ctl = make_controller('debc', 1e-3, preset=preset)
    x, ref = on_reference(t)
    x = (x[0] + 0.01, x[1] - 0.05, x[2] - 0.02, x[3] + 0.1)
    u_prev = (37.5, -12.25)
    ctl.reset(t, x, ref, u_prev=u_prev)
    assert ctl.update(t, x, ref) == pytest.approx(u_prev, rel=0, abs=1e-13)


def _moving_frame(run, offset, rate):
    """Yield (t, x, ref) of a run seen from a frame moving at constant rate: E is unchanged."""
    for k, t in enumerate(run.t):
        s, x = REF(t), run.x[k]
        shift = [offset[j] + rate[j] * t for j in range(2)]
        q = tuple(s.q[j] + shift[j] for j in range(2))
        q_dot = tuple(s.q_dot[j] + rate[j] for j in range(2))
        yield t, (x[0] + shift[0], x[1] + rate[0], x[2] + shift[1], x[3] + rate[1]), \
            ReferenceSample(q, q_dot, s.q_ddot)


# Which laws use only E = [q - q_d, q_dot - q_d_dot] and q_d_ddot (docs/derivation.md 2.2: "The
# estimator uses only E, never the plant's acceleration"); the model-based ones use q itself.
ERROR_ONLY = [('debc', 'nominal', True), ('debc', 'disturbed', True),
              ('smc', 'nominal', False), ('computed_torque', 'nominal', False)]


@pytest.mark.parametrize('name,case,error_only', ERROR_ONLY)
def test_debc_uses_only_tracking_error(name, case, error_only):
    # A closed-loop run on the arm, replayed to a fresh law in a frame where q, q_d move together
    # (q + c + v t, q_dot + v): the tracking error trajectory is the same, the plant and the
    # reference are not. A law of E alone gives the same inputs up to the rounding of the shift.
    run = simulate(name, case, duration=2.0)
    ctl = make_controller(name, 1e-3)
    frame = list(_moving_frame(run, (0.75, -0.5), (3.0, -2.0)))
    ctl.reset(*frame[0])
    u = np.array([ctl.update(t, x, ref) for t, x, ref in frame])
    gap = np.max(np.abs(u - run.u))
    if error_only:
        assert gap < 1e-9 * np.max(np.abs(run.u))
    else:
        assert gap > 1.0


def _estimates(run):
    """Diagnostics of the adaptive law by parameter name."""
    return {label[:-len('_hat')]: run.diagnostics[:, i]
            for i, label in enumerate(run.diagnostic_labels)}


def _shifted_case(constant):
    axis = AxisDisturbance(constant=constant)
    return Disturbance(axis, axis)


@pytest.mark.parametrize('case', ['disturbed', 'nominal', 'pushed up', 'pushed down'])
def test_adaptive_estimates_stay_in_bounds(case):
    # docs/derivation.md 3: every estimate is clipped to the ModelBounds box [0.3, 1.2].
    cases = {'pushed up': _shifted_case(30.0), 'pushed down': _shifted_case(-30.0)}
    r = simulate('adaptive', cases.get(case, case), duration=3.0)
    assert r.failure is None
    estimates = _estimates(r)
    assert set(estimates) == {'alpha_s', 'alpha_f', 'alpha_m', 'k_s', 'k_f', 'k_m'}
    for name, values in estimates.items():
        lower, upper = getattr(DEFAULT_BOUNDS, name)
        assert lower <= values.min() and values.max() <= upper, (name, values.min(), values.max())


def test_adaptive_projection_is_active_at_both_edges():
    # The disturbance drives estimates onto both edges of the box, so the bounds test above
    # exercises the projection rather than trajectories that never leave the box.
    estimates = _estimates(simulate('adaptive', 'disturbed', duration=3.0))
    at_lower = {n for n, v in estimates.items() if v.min() == getattr(DEFAULT_BOUNDS, n)[0]}
    at_upper = {n for n, v in estimates.items() if v.max() == getattr(DEFAULT_BOUNDS, n)[1]}
    assert {'alpha_f', 'alpha_m', 'k_m'} <= at_lower and 'alpha_s' in at_upper


def test_adaptive_regressor_keeps_the_length_factor():
    # With 1/(M ell^2) in the regressor (docs/derivation.md 3) the nominal case tracks within
    # 0.02 rad / 0.01 m and the excited input-gain estimates settle on the truth within about
    # 2 s: from then on they stay within a tenth of their initial error (nominal 1.0, true 0.35).
    r = simulate('adaptive', 'nominal', duration=5.0)
    assert r.metrics.rms_error_steady[0] < 0.02 and r.metrics.rms_error_steady[1] < 0.01
    estimates = _estimates(r)
    settled = r.t >= 2.0
    for name in ('alpha_m', 'k_m'):
        start, truth = getattr(NOMINAL_PARAMETERS, name), getattr(TRUE_PARAMETERS, name)
        assert estimates[name][0] == start
        worst = np.max(np.abs(estimates[name][settled] - truth))
        assert worst < 0.1 * abs(start - truth), (name, worst)


def test_construction_refusals_say_why():
    for period in (0.0, -1e-3):
        with pytest.raises(ValueError) as error:
            make_controller('debc', period)
        assert str(error.value) == f'controller period must be > 0 s, got {period!r}'
    with pytest.raises(ValueError) as error:
        make_controller('debc', 1e-3, preset='fast')
    assert str(error.value) == ("debc has no preset 'fast'; known: tuned, paper_gains, paper, "
                                'fair, fair_500hz')
    with pytest.raises(ValueError) as error:
        make_controller('pid', 1e-3)
    assert str(error.value) == ("unknown controller 'pid'; known: adaptive, computed_torque, "
                                'debc, smc')
    with pytest.raises(ValueError) as error:
        make_controller('debc', 1e-3, p=[1.0, 2.0])
    assert str(error.value) == 'p must have 3 elements [p11, p12, p22], got 2'
    with pytest.raises(ValueError) as error:
        make_controller('debc', 1e-3, k_o=[1.0, 2.0, 3.0])
    assert str(error.value) == 'k_o must have 2 elements [k_e, k_e_dot], got 3'


@pytest.mark.parametrize('name', ['debc', 'smc', 'computed_torque'])
def test_diagnostics_start_at_zero(name):
    ctl = make_controller(name, 1e-3)
    assert ctl.diagnostics == (0.0,) * len(ctl.diagnostic_labels)


@pytest.mark.parametrize('name', NAMES)
def test_a_gain_change_keeps_the_laws_state(name):
    # set_gains re-runs the design but must not reset estimator or observer states: after
    # re-sending the same gains the law continues exactly like an untouched twin.
    a, b = make_controller(name, 1e-3), make_controller(name, 1e-3)
    x, ref = on_reference(0.2)
    x = (x[0] + 0.02, x[1], x[2] - 0.01, x[3] + 0.1)
    for ctl in (a, b):
        ctl.reset(0.2, x, ref)
        for k in range(30):
            ctl.update(0.2, x, ref)
    a.set_gains(**a.gains)
    assert a.update(0.2, x, ref) == b.update(0.2, x, ref)
    assert a.diagnostics == b.diagnostics


def test_adaptive_observer_starts_at_rest_at_one_metre_without_a_reset():
    fresh, reset = make_controller('adaptive', 1e-3), make_controller('adaptive', 1e-3)
    x, ref = on_reference(0.2)
    reset.reset(0.0, (0.0, 0.0, 1.0, 0.0), ref)
    for _ in range(20):
        assert fresh.update(0.2, x, ref) == reset.update(0.2, x, ref)
    assert fresh.diagnostics == reset.diagnostics
    assert make_controller('adaptive', 1e-3).diagnostics == (0.65, 0.65, 1.0, 0.65, 0.65, 1.0)


@pytest.mark.parametrize('mass', [0.5, 2.0])
def test_adaptive_update_law_is_eq_32_with_the_mass_in_the_regressor(mass):
    # One step from an observer error, on a model whose mass is not 1 kg so that M and 1/M
    # differ: theta_hat moves by -dt Gamma f B^T P e with f = [-phi, -phi_dot, u1] / (M ell^2)
    # and [-ell, -ell_dot, u2] / M (the module docstring), P from the Lyapunov equation.
    from dataclasses import replace
    from scipy.linalg import solve_continuous_lyapunov
    model, dt = replace(NOMINAL_PARAMETERS, mass=mass), 1e-3
    ctl = make_controller('adaptive', dt, model=model)
    x_hat = (0.0, 0.0, 1.0, 0.0)        # the observer starts at rest at one metre
    x = (0.3, 0.4, 1.2, -0.25)
    _, ref = on_reference(0.2)
    u = ctl.update(0.2, x, ref)
    lo = ctl.gains['observer_gain']
    a_k = np.array([[-lo, 1.0], [0.0, -lo]])
    p = solve_continuous_lyapunov(a_k.T, -np.eye(2))
    phi, phi_dot, ell, ell_dot = x
    regressors = (np.array([-phi, -phi_dot, u[0]]) / (mass * ell ** 2),
                  np.array([-ell, -ell_dot, u[1]]) / mass)
    start = np.array([getattr(model, n) for n in ('alpha_s', 'alpha_f', 'alpha_m',
                                                  'k_s', 'k_f', 'k_m')])
    gamma = np.array([ctl.gains['gamma_stiffness'], ctl.gains['gamma_friction'],
                      ctl.gains['gamma_input']])
    expected = []
    for j in range(2):
        e = np.array(x_hat[2 * j:2 * j + 2]) - np.array(x[2 * j:2 * j + 2])
        expected.extend(start[3 * j:3 * j + 3] - dt * gamma * regressors[j] * (p[1] @ e))
    assert np.all(np.array(expected) != start)
    np.testing.assert_allclose(ctl.diagnostics, expected, rtol=1e-12, atol=0.0)


class _Toy(REGISTRY['computed_torque']):
    name = 'toy_ct'


@pytest.mark.parametrize('change,message', [
    ({'name': 'two words'}, 'must be an identifier'),
    ({'name': 'debc'}, "name 'debc' is taken by debc_ros.core.controllers.debc.Debc"),
    ({'default_preset': 'gentle'}, "default_preset 'gentle' is none of its presets (paper)"),
    ({'runtime_read_only': ('k9',)}, 'runtime_read_only names no gain: k9'),
])
def test_register_refuses_a_law_that_would_break_later_with_the_reason(change, message):
    bad = type('Bad', (_Toy,), dict(change))
    with pytest.raises(ValueError, match=re.escape(message)):
        register(bad)
    assert 'toy_ct' not in REGISTRY and REGISTRY['debc'].__name__ == 'Debc'
    with pytest.raises(TypeError, match='Controller subclass'):
        register(dict)


def test_a_broken_entry_point_is_a_warning_naming_it_and_the_rest_stays(monkeypatch):
    class Point:
        name, value = 'broken', 'nowhere:Law'

        def load(self):
            raise ImportError("No module named 'nowhere'")

    monkeypatch.setattr(metadata, 'entry_points', lambda group: [Point()])
    before = dict(REGISTRY)
    expected = ('entry point broken = nowhere:Law not loaded: ImportError: No module named '
                "'nowhere'")
    with pytest.warns(RuntimeWarning, match=re.escape(expected)):
        assert discover() == []
    assert REGISTRY == before


def test_a_tunable_law_without_a_tune_has_no_fair_preset_instead_of_failing(monkeypatch):
    covered = {'fair': ('debc', 'adaptive')}
    monkeypatch.setattr(fair, 'tuned_laws', lambda preset='fair': covered.get(preset, ()))
    monkeypatch.setattr(controllers, 'fair_laws', lambda: covered['fair'])
    smc = REGISTRY['smc']
    assert list(smc.PRESETS) == ['paper'] and 'fair' not in smc.PRESETS
    with pytest.raises(ValueError, match="smc has no preset 'fair'; known: paper"):
        make_controller('smc', 1e-3, preset='fair')
    assert fair_compared()[1]['smc'].startswith('no fair preset yet')
    assert 'fair' in REGISTRY['debc'].PRESETS
