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

"""The loop models check_loop judges, on a model whose numbers tell the joints apart."""

import dataclasses
import itertools

from debc_ros.core.controllers import DEFAULT_BOUNDS, make_controller
from debc_ros.core.controllers.debc import equation_27_real_roots, lyapunov_p
from debc_ros.core.controllers.fair import fair_gains, fair_result
from debc_ros.core.disturbance import disturbance_case
from debc_ros.core.model import brake, NOMINAL_PARAMETERS, plant_step, PlantLimits, rk4_step, \
    TRUE_PARAMETERS
from debc_ros.core.reference import SinusoidReference
from debc_ros.core.sampled import check_loop, feedforward_input, feedforward_peak
from debc_ros.core.simulator import REST_AT_START
import numpy as np
import pytest

# Input gains whose ratios to the bounds differ per joint, and a mass that is not 1.
MODEL = dataclasses.replace(NOMINAL_PARAMETERS, mass=2.0, alpha_m=0.3, k_m=0.9)
X = (0.2, 0.1, 1.25, 0.0)


@pytest.mark.parametrize('law', ['computed_torque', 'adaptive'])
def test_model_inverting_laws_face_the_true_over_the_model_input_gain(law):
    loops = make_controller(law, 1e-3, model=MODEL).loop_model(X, SinusoidReference()(0.0))
    b = DEFAULT_BOUNDS
    assert loops[0].gain_range == (b.alpha_m[0] / 0.3, b.alpha_m[1] / 0.3)
    assert loops[1].gain_range == (b.k_m[0] / 0.9, b.k_m[1] / 0.9)
    assert loops[0].gain_range != loops[1].gain_range


def test_debc_faces_the_true_arms_input_gain_per_unit_of_its_model():
    ctl = make_controller('debc', 1e-3, preset='paper', model=MODEL)
    phi, ell = ctl.loop_model(X, SinusoidReference()(0.0))
    b = DEFAULT_BOUNDS
    assert ell.gain_range == (b.k_m[0] / 2.0, b.k_m[1] / 2.0)
    assert phi.gain_range == (b.alpha_m[0] / (2.0 * b.ell[1] ** 2),
                              b.alpha_m[1] / (2.0 * b.ell[0] ** 2))
    assert phi.nominal_gain == 0.3 / (2.0 * 1.25 ** 2) and ell.nominal_gain == 0.9 / 2.0
    # The paper's K_o acts on e too: the feedback row holds both of its entries.
    for loop, (k_rate, k_pos), design in zip((phi, ell), ((16.0, 64.0), (16.0, 64.0)),
                                             ctl.design):
        k_e, k_e_dot = design['K_o']
        assert k_e != 0.0
        np.testing.assert_array_equal(loop.D, [[-(k_pos + k_e), -(k_rate + k_e_dot)]])


def test_feedforward_peak_is_the_worst_corner_of_the_bounds_per_joint():
    ctl = make_controller('debc', 1e-3, model=MODEL)
    ref = SinusoidReference()
    b = DEFAULT_BOUNDS

    def brute(horizon, period=1e-3):
        times = np.arange(max(1, round(horizon / period))) * period
        peak = np.zeros(2)
        for gain, stiff, fric in itertools.product((0, 1), repeat=3):
            arm = dataclasses.replace(MODEL, alpha_m=b.alpha_m[gain], k_m=b.k_m[gain],
                                      alpha_s=b.alpha_s[stiff], k_s=b.k_s[stiff],
                                      alpha_f=b.alpha_f[fric], k_f=b.k_f[fric])
            u = np.abs(np.asarray(feedforward_input(arm, ref, times)))
            peak = np.maximum(peak, u.max(axis=1))
        return tuple(float(v) for v in peak)

    assert feedforward_peak(ctl, ref, 1e-3) == brute(1.0)
    assert feedforward_peak(ctl, ref, 1e-3, horizon=0.25) == brute(0.25)
    assert brute(0.25) != brute(1.0) and brute(1.0)[0] != brute(1.0)[1]
    # A horizon shorter than a period still takes the first instant, and only it.
    assert feedforward_peak(ctl, ref, 1e-3, horizon=1e-4) == brute(1e-3)
    assert brute(1e-3) != brute(2e-3)


def test_check_loop_judges_the_feedforward_over_one_second_by_default():
    ctl = make_controller('debc', 1e-3, limits=PlantLimits(None, (400.0, 500.0)))
    ref = SinusoidReference()
    check = check_loop(ctl, REST_AT_START, ref(0.0), 1e-3, 1, reference=ref)
    assert check.feedforward_peak == feedforward_peak(ctl, ref, 1e-3)
    longer = check_loop(ctl, REST_AT_START, ref(0.0), 1e-3, 1, reference=ref, horizon=0.25)
    assert longer.feedforward_peak == feedforward_peak(ctl, ref, 1e-3, horizon=0.25)
    assert longer.feedforward_peak != check.feedforward_peak


def test_equation_27_takes_gamma_one_unless_told():
    p = lyapunov_p(16.0, 64.0, 60.0 * np.eye(2))
    default = equation_27_real_roots(16.0, 64.0, p)
    assert [r.tolist() for r in default] == \
        [r.tolist() for r in equation_27_real_roots(16.0, 64.0, p, 1.0)]
    assert [r.tolist() for r in default] != \
        [r.tolist() for r in equation_27_real_roots(16.0, 64.0, p, 2.0)]


def test_fair_gains_are_a_copy_of_the_committed_result():
    gains = fair_gains('smc')
    assert gains == fair_result()['controllers']['smc']['gains']
    gains['lambda1'] = -1.0
    assert fair_gains('smc')['lambda1'] == fair_result()['controllers']['smc']['gains'][
        'lambda1'] != -1.0


def test_a_braking_step_is_the_free_step_then_the_brake_then_the_stops():
    limits = PlantLimits((0.5, 1.5), None)
    x = (0.4, 1.5, 1.0, 0.3)
    d = disturbance_case('disturbed')
    free = rk4_step(TRUE_PARAMETERS, x, 50.0, -20.0, 0.25, 1e-3, d)
    got, contact = plant_step(TRUE_PARAMETERS, x, 50.0, -20.0, 0.25, 1e-3, d, limits,
                              braking=True)
    assert (got, contact) == limits.stop(brake(TRUE_PARAMETERS, free, 1e-3))
    assert got != plant_step(TRUE_PARAMETERS, x, 50.0, -20.0, 0.25, 1e-3, d, limits)[0]


def _effort_text(check, ctl, x, ref, effort, reference=None):
    u = ctl.step(ctl.state, 0.0, x, ref)
    here = all(abs(v) <= m for v, m in zip((u.u1, u.u2), effort))
    text = (f'; effort limits {effort[0]:g} / {effort[1]:g} A, input here {u.u1:.0f} / '
            f'{u.u2:.0f} A ({"within" if here else "saturates"})')
    if reference is not None:
        peak = feedforward_peak(ctl, reference, 1e-3)
        fits = all(p <= m for p, m in zip(peak, effort))
        text += (f', the reference needs up to {peak[0]:.0f} / {peak[1]:.0f} A within the '
                 f'stated bounds ({"fits" if fits else "SATURATES in steady tracking"})')
    return text


def test_check_loop_reports_the_input_and_the_feedforward_against_the_limits():
    ref = SinusoidReference()
    x = (0.2, 0.0, 1.1, 0.0)
    ctl = make_controller('debc', 1e-3)
    u = ctl.step(ctl.state, 0.0, x, ref(0.0))
    peak = feedforward_peak(ctl, ref, 1e-3)
    assert round(u.u1) != round(u.u2) and round(peak[0]) != round(peak[1])
    # The limits at the input itself and at the peak itself: both count as within.
    for effort, fits_here, fits in (((abs(u.u1), abs(u.u2)), True, peak[0] <= abs(u.u1)),
                                    ((abs(u.u1) * 0.99, 1e4), False, peak[0] <= abs(u.u1) * .99),
                                    ((peak[0], peak[1] * 2), abs(u.u1) <= peak[0], True),
                                    ((peak[0] * 0.99, 1e4), abs(u.u1) <= peak[0] * .99, False)):
        check = check_loop(ctl, x, ref(0.0), 1e-3, 1, limits=PlantLimits(None, effort),
                           reference=ref)
        assert check.message.endswith(_effort_text(check, ctl, x, ref(0.0), effort, ref))
        assert (check.input_fits, check.fits_limits) == (fits_here, fits)
        assert check.command == (float(u.u1), float(u.u2)) and check.feedforward_peak == peak
    bare = check_loop(ctl, x, ref(0.0), 1e-3, 1, limits=PlantLimits(None, (400.0, 500.0)))
    assert bare.message.endswith(_effort_text(bare, ctl, x, ref(0.0), (400.0, 500.0)))
    assert bare.message.startswith('debc at 1000 Hz with 1 sample(s) of delay: ')
    assert bare.feedforward_peak is None and bare.fits_limits is None


@pytest.mark.parametrize('model', [
    NOMINAL_PARAMETERS, MODEL, dataclasses.replace(NOMINAL_PARAMETERS, alpha_m=0.3, k_m=0.3),
    # Off-centre in the bounds, so the spread of each coefficient is set by one end.
    dataclasses.replace(NOMINAL_PARAMETERS, alpha_s=1.0, alpha_f=0.9, k_s=0.4, k_f=1.0)])
def test_smc_switching_gain_is_the_documented_worst_case_over_the_bounds(model):
    """kappa_j = max over g in the input-gain range of (|g - 1| |u_eq| + D_j + eta) / g."""
    from debc_ros.core.controllers.computed_torque import nominal_inverse
    from debc_ros.core.model import acceleration
    ctl = make_controller('smc', 1e-3, model=model, eta=2.0, d_bound_phi=30.0, d_bound_ell=20.0)
    g = ctl.gains
    ref = SinusoidReference()(0.4)
    b = DEFAULT_BOUNDS
    for x in ((0.3, -20.0, 0.9, 3.0), (-1.0, 0.5, 1.2, -0.2), (2.0, 8.0, 0.8, -6.0)):
        e = (x[0] - ref.q[0], x[2] - ref.q[1])
        e_dot = (x[1] - ref.q_dot[0], x[3] - ref.q_dot[1])
        lam = (g['lambda1'], g['lambda2'])
        s = [e_dot[j] + lam[j] * e[j] for j in range(2)]
        v = [ref.q_ddot[j] - lam[j] * e_dot[j] for j in range(2)]
        u0 = nominal_inverse(model, x, v[0], v[1])
        free = acceleration(model, *x, 0.0, 0.0, 0.0, 0.0)
        with_u0 = acceleration(model, *x, u0[0], 0.0, 0.0, 0.0)[0], \
            acceleration(model, *x, 0.0, u0[1], 0.0, 0.0)[1]
        u_eq = [with_u0[j] - free[j] for j in range(2)]    # the model's gain times u0
        m_ell2 = model.mass * x[2] ** 2

        def spread(c):
            return max(abs(getattr(b, c)[0] - getattr(model, c)),
                       abs(getattr(b, c)[1] - getattr(model, c)))

        drift = [(spread('alpha_s') * abs(x[0]) + spread('alpha_f') * abs(x[1])) / m_ell2
                 + g['d_bound_phi'],
                 (spread('k_s') * abs(x[2]) + spread('k_f') * abs(x[3])) / model.mass
                 + g['d_bound_ell']]
        ranges = [b.model_gain_ratio(model, 0), b.model_gain_ratio(model, 1)]
        kappa = [max((abs(r - 1.0) * abs(u_eq[j]) + drift[j] + g['eta']) / r
                     for r in ranges[j]) for j in range(2)]
        out = ctl.step(ctl.state, 0.0, x, ref)
        np.testing.assert_allclose(out.diagnostics, [*s, *kappa], rtol=1e-12)
        layer = (lam[0] * g['phi_b'], lam[1] * g['ell_b'])
        gain = (model.alpha_m / m_ell2, model.k_m / model.mass)
        u = [u0[j] - kappa[j] / gain[j] * max(-1.0, min(1.0, s[j] / layer[j]))
             for j in range(2)]
        np.testing.assert_allclose((out.u1, out.u2), u, rtol=1e-12)


def test_gain_ratios_and_ranges_read_each_joints_own_bounds():
    from debc_ros.core.controllers import ModelBounds
    b = ModelBounds(alpha_m=(0.2, 0.5), k_m=(0.6, 1.1), ell=(0.8, 1.25))
    assert b.model_gain_ratio(MODEL, 0) == (0.2 / 0.3, 0.5 / 0.3)
    assert b.model_gain_ratio(MODEL, 1) == (0.6 / 0.9, 1.1 / 0.9)
    assert b.unit_gain_range(2.0, 0) == (0.2 / (2.0 * 1.25 ** 2), 0.5 / (2.0 * 0.8 ** 2))
    assert b.unit_gain_range(2.0, 1) == (0.6 / 2.0, 1.1 / 2.0)


def test_feedforward_defaults_to_one_second_and_starts_from_zero():
    from debc_ros.core.reference import JointSinusoid
    ctl = make_controller('debc', 1e-3)
    # Periods of 4 s: the first second's peak is not the first two seconds'.
    slow = SinusoidReference(JointSinusoid(1.0, 0.25, 0.5), JointSinusoid(0.2, 0.25, 1.0))
    assert feedforward_peak(ctl, slow, 1e-3) == feedforward_peak(ctl, slow, 1e-3, horizon=1.0)
    assert feedforward_peak(ctl, slow, 1e-3) != feedforward_peak(ctl, slow, 1e-3, horizon=2.0)
    limits = PlantLimits(None, (400.0, 500.0))
    law = make_controller('debc', 1e-3, limits=limits)
    check = check_loop(law, REST_AT_START, slow(0.0), 1e-3, 1, reference=slow)
    assert check.feedforward_peak == feedforward_peak(law, slow, 1e-3, horizon=1.0)
    # The report keeps the stability verdict before the limits.
    head, _, tail = check.message.partition('; effort limits ')
    assert head.startswith('debc at 1000 Hz with 1 sample(s) of delay: ') and '(spectral' in head
    assert tail
    # Hanging at rest needs under 1 A on phi: the peak starts from 0, not from any floor.
    still = SinusoidReference(JointSinusoid(0.0, 1.0, 0.0), JointSinusoid(0.0, 1.0, 1.0))
    peak = feedforward_peak(ctl, still, 1e-3)
    assert 0.0 <= peak[0] < 1.0
