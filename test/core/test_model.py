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

"""Plant model: RK4 against scipy, failure modes, parameter checks."""

import math
import re

from debc_ros.core.disturbance import disturbance_case
from debc_ros.core.model import acceleration, ArmParameters, ArmPlant, brake, BRAKE_DAMPING, \
    check_state, dynamics, lumped_disturbance, MAX_LENGTH, MAX_RATE, PlantLimits, \
    PlantStateError, rk4_step, TRUE_PARAMETERS
import numpy as np
import pytest
from scipy.integrate import solve_ivp


def test_rk4_matches_solve_ivp_under_disturbance():
    d = disturbance_case('disturbed')
    u = (3.0, 12.0)
    x = (math.pi + 0.1, 0.5, 1.0, 0.1)
    dt, n = 1e-3, 500
    t = 0.0
    for _ in range(n):
        x = rk4_step(TRUE_PARAMETERS, x, u[0], u[1], t, dt, d)
        t += dt
    ref = solve_ivp(lambda tt, xx: dynamics(tt, xx, np.array(u), TRUE_PARAMETERS, d),
                    (0.0, n * dt), [math.pi + 0.1, 0.5, 1.0, 0.1], rtol=1e-11, atol=1e-12,
                    method='DOP853')
    np.testing.assert_allclose(x, ref.y[:, -1], rtol=0, atol=1e-7)


def test_equations_28_29_at_a_known_point():
    p = ArmParameters(mass=2.0, alpha_m=0.5, alpha_s=0.2, alpha_f=0.3, k_m=0.4, k_s=0.6,
                      k_f=0.7)
    phi, dphi, ell, dell, u1, u2, d1, d2 = 0.3, 0.2, 1.5, -0.1, 2.0, 3.0, 0.4, -0.5
    m_ell2 = 2.0 * ell ** 2
    a1 = 0.3 / m_ell2 + 2 * dell / ell
    a2 = 0.2 / m_ell2
    a3 = 0.7 / 2.0
    a4 = 0.6 / 2.0 - dphi ** 2
    expected_phi = 0.5 / m_ell2 * u1 - a1 * dphi - a2 * phi - 9.81 / ell * math.sin(phi) - d1
    expected_ell = 0.4 / 2.0 * u2 - a3 * dell - a4 * ell + 9.81 * math.cos(phi) - d2
    got = acceleration(p, phi, dphi, ell, dell, u1, u2, d1, d2)
    assert got == pytest.approx((expected_phi, expected_ell), rel=1e-12)


def test_lumped_disturbance_is_acceleration_minus_input():
    x = (3.0, 1.0, 1.1, 0.2)
    w = lumped_disturbance(TRUE_PARAMETERS, x, 5.0, -2.0, 1.0, 2.0)
    acc = acceleration(TRUE_PARAMETERS, *x, 5.0, -2.0, 1.0, 2.0)
    assert w == pytest.approx((acc[0] - 5.0, acc[1] + 2.0))


def test_collapsing_arm_raises_specific_error():
    plant = ArmPlant(x0=(math.pi, 0.0, 0.05, -10.0))
    with pytest.raises(PlantStateError, match='ell'):
        for _ in range(100):
            plant.step(0.0, -1000.0, 1e-3)


def test_non_finite_input_raises_specific_error():
    plant = ArmPlant()
    with pytest.raises(PlantStateError):
        plant.step(float('nan'), 0.0, 1e-3)


@pytest.mark.parametrize('field,value', [('mass', 0.0), ('alpha_m', -1.0), ('k_s', math.nan)])
def test_invalid_parameters_are_refused(field, value):
    with pytest.raises(ValueError, match=field):
        ArmParameters(**{field: value})


def test_arm_plant_steps_the_rk4_model_in_its_own_time():
    # The plant node's arm: each step integrates over [t, t + dt) with the disturbance at the
    # plant's time, which starts at t0 and advances by dt.
    d = disturbance_case('disturbed')
    plant = ArmPlant(TRUE_PARAMETERS, d, x0=(3.0, 0.1, 1.1, -0.2), t0=0.25)
    assert plant.t == 0.25 and plant.x == (3.0, 0.1, 1.1, -0.2)
    x, t = (3.0, 0.1, 1.1, -0.2), 0.25
    for k in range(20):
        u = (2.0 + k, -1.0)
        assert plant.lumped_disturbance(*u) == lumped_disturbance(TRUE_PARAMETERS, x, *u, *d(t))
        x = rk4_step(TRUE_PARAMETERS, x, *u, t, 1e-3, d)
        t += 1e-3
        assert plant.step(*u, 1e-3) == x and plant.x == x
        assert plant.t == t
    assert ArmPlant().t == 0.0 and ArmPlant().x == (math.pi, 0.0, 1.0, 0.0)


def test_arm_plant_refuses_a_singular_start_with_its_time():
    with pytest.raises(PlantStateError, match=r'ell=0 m <= 0 at t=0\.250000 s'):
        ArmPlant(x0=(math.pi, 0.0, 0.0, 0.0), t0=0.25)


def test_no_disturbance_is_zero_on_both_axes():
    x, u = np.array([3.0, 0.5, 1.2, -0.1]), np.array([4.0, 6.0])
    expected = acceleration(TRUE_PARAMETERS, *x, *u, 0.0, 0.0)
    np.testing.assert_array_equal(dynamics(0.7, x, u, TRUE_PARAMETERS)[[1, 3]], expected)
    plant = ArmPlant(x0=tuple(x))
    assert plant.lumped_disturbance(*u) == lumped_disturbance(TRUE_PARAMETERS, x, *u, 0.0, 0.0)


def test_parameter_bounds_and_mass_change():
    # Coefficients may be zero (no friction, no stiffness); mass and input gains may not.
    free = ArmParameters(alpha_s=0.0, alpha_f=0.0, k_s=0.0, k_f=0.0)
    assert free.alpha_s == 0.0 and free.k_f == 0.0
    for name in ('mass', 'alpha_m', 'k_m'):
        with pytest.raises(ValueError, match=f'{name} must be > 0'):
            ArmParameters(**{name: 0.0})
    heavy = TRUE_PARAMETERS.with_mass(2.5)
    assert heavy.mass == 2.5 and heavy == ArmParameters(mass=2.5)
    assert TRUE_PARAMETERS.mass == 1.0


@pytest.mark.parametrize('x', [(0.0, MAX_RATE, MAX_LENGTH, -MAX_RATE),
                               (0.0, -MAX_RATE, 1e-9, 0.0)])
def test_states_at_the_limits_are_accepted(x):
    check_state(x, 0.0)


@pytest.mark.parametrize('x,message', [
    ((0.0, 0.0, MAX_LENGTH * (1 + 1e-12), 0.0), 'plant state diverged at t=1.500000 s: '),
    ((0.0, 2 * MAX_RATE, 1.0, 0.0), 'plant state diverged at t=1.500000 s: '),
    ((0.0, 0.0, 1.0, -2 * MAX_RATE), 'plant state diverged at t=1.500000 s: '),
    ((0.0, 0.0, 0.0, 0.0), 'arm length ell=0 m <= 0 at t=1.500000 s: the model is singular'),
    ((math.inf, 0.0, 1.0, 0.0), 'plant state became non-finite at t=1.500000 s: '),
    ((0.0, 0.0, 1.0, math.nan), 'plant state became non-finite at t=1.500000 s: '),
])
def test_each_limit_alone_stops_the_plant_with_its_reason(x, message):
    with pytest.raises(PlantStateError) as error:
        check_state(x, 1.5)
    text = str(error.value)
    assert text.startswith(message)
    if 'diverged' in message or 'non-finite' in message:
        assert text == message + str(x)


def test_an_arithmetic_failure_inside_a_step_is_a_plant_state_error():
    # sin(inf) inside the step: one PlantStateError naming the step's start and the cause.
    with pytest.raises(PlantStateError) as error:
        rk4_step(TRUE_PARAMETERS, (1e308, 1e308, 1.0, 0.0), 0.0, 0.0, 0.5, 1e-3)
    assert str(error.value) == ('plant state diverged within the step from t=0.500000 s: '
                                '(1e+308, 1e+308, 1.0, 0.0) (math domain error)')


# An arm whose length accelerates at exactly -1 m/s^2 (no gravity, stiffness or friction,
# u2 = -2 A at k_m = 0.5 N/A) and whose angle stays at rest, so that with a step of 2^-8 s the
# RK4 stage lengths are exact binary numbers: each stage's length check can be hit at zero.
FALLING = ArmParameters(gravity=0.0, k_s=0.0, k_f=0.0, k_m=0.5)
H = 2.0 ** -9


@pytest.mark.parametrize('ell,stage_time', [
    (H, '1.001953'),                 # stage 2: ell + h/2 ell_dot = 0
    (H + H * H, '1.001953'),         # stage 3: ell + h/2 (ell_dot + h/2 ell_ddot) = 0
    (2 * H + 2 * H * H, '1.003906'),  # stage 4: ell + h (ell_dot + h/2 ell_ddot) = 0
])
def test_a_stage_reaching_zero_length_stops_the_step_at_its_time(ell, stage_time):
    with pytest.raises(PlantStateError) as error:
        rk4_step(FALLING, (0.0, 0.0, ell, -1.0), 0.0, -2.0, 1.0, 2 * H)
    assert str(error.value) == (f'arm length ell=0 m <= 0 at t={stage_time} s: the model is '
                                'singular')


def test_limits_from_parameter_lists():
    assert PlantLimits.from_lists([], []) == PlantLimits(None, None)
    limits = PlantLimits.from_lists([0.5, 1.5], [400.0, 500.0])
    assert limits == PlantLimits((0.5, 1.5), (400.0, 500.0))
    assert type(limits.ell) is tuple and type(limits.effort) is tuple
    assert PlantLimits.from_lists([], [300.0, 200.0]) == PlantLimits(None, (300.0, 200.0))
    assert PlantLimits.from_lists([0.6, 1.4], []) == PlantLimits((0.6, 1.4), None)
    with pytest.raises(ValueError, match=r'^ell_limits must be empty or have 2 elements, '
                                         r'got \[0\.5\]$'):
        PlantLimits.from_lists([0.5], [])
    with pytest.raises(ValueError, match=r'^effort_limits must be empty or have 2 elements, '
                                         r'got \[1\.0, 2\.0, 3\.0\]$'):
        PlantLimits.from_lists([], [1.0, 2.0, 3.0])


def test_the_brake_damps_each_velocity_by_its_own_time_constant():
    p = ArmParameters(mass=2.0)
    x = (0.3, 2.0, 1.25, -0.5)
    dt, (d_phi, d_ell) = 1e-3, BRAKE_DAMPING
    got = brake(p, x, dt)
    assert got[0] == 0.3 and got[2] == 1.25
    assert got[1] == 2.0 * math.exp(-d_phi * dt / (2.0 * 1.25 * 1.25))
    assert got[3] == -0.5 * math.exp(-d_ell * dt / 2.0)
    slow = (0.3, 2.0 * math.exp(-3.0 * dt / 3.125), 1.25, -0.5 * math.exp(-7.0 * dt / 2.0))
    assert brake(p, x, dt, (3.0, 7.0)) == slow
    assert 0.0 < got[1] < 2.0 and -0.5 < got[3] < 0.0


@pytest.mark.parametrize('ell', [(0.0, 1.0), (1.0, 1.0), (1.0, 0.5), (math.nan, 1.0),
                                 (0.5, math.inf)])
def test_end_stops_must_be_an_interval_of_positive_lengths(ell):
    text = re.escape(', '.join(map(str, ell)))
    with pytest.raises(ValueError, match=r'^ell_limits must be \[min, max\] with 0 < min < max '
                                         r'\(m\), got \[' + text):
        PlantLimits(ell, None)


@pytest.mark.parametrize('effort', [(0.0, 1.0), (1.0,), (1.0, 2.0, 3.0), (math.nan, 1.0),
                                    (1.0, -2.0)])
def test_current_limits_must_be_two_positive_values(effort):
    text = re.escape(', '.join(map(str, effort)))
    with pytest.raises(ValueError, match=r'^effort_limits must be \[u1_max, u2_max\], both > 0 '
                                         r'\(A\), got \[' + text):
        PlantLimits(None, effort)


def test_small_limits_are_limits():
    assert PlantLimits((0.1, 0.2), (0.5, 0.25)).effort == (0.5, 0.25)


def test_the_end_stops_hold_the_length_at_the_stop_itself():
    limits = PlantLimits((0.5, 1.5), None)
    assert limits.stop((0.1, 0.2, 0.5, -0.3)) == ((0.1, 0.2, 0.5, 0.0), -1)
    assert limits.stop((0.1, 0.2, 1.5, 0.3)) == ((0.1, 0.2, 1.5, 0.0), 1)
    assert limits.stop((0.1, 0.2, 0.5, 0.3)) == ((0.1, 0.2, 0.5, 0.3), -1)
    assert limits.stop((0.1, 0.2, 1.0, -0.3)) == ((0.1, 0.2, 1.0, -0.3), 0)
    assert PlantLimits(None, (1.0, 1.0)).stop((0.1, 0.2, 9.0, 0.3)) == ((0.1, 0.2, 9.0, 0.3), 0)
