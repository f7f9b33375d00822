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

from debc_ros.core.disturbance import disturbance_case
from debc_ros.core.model import acceleration, ArmParameters, ArmPlant, dynamics, \
    lumped_disturbance, PlantStateError, rk4_step, TRUE_PARAMETERS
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
