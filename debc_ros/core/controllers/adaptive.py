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
Adaptive observer control, section 4.2, eqs. (30)-(36).

Per joint the plant is x_dot = A x + B (theta^T f + g) with x = [q, q_dot],
A = [[0, 1], [0, 0]], B = [0, 1]^T::

    phi: theta = [alpha_s, alpha_f, alpha_m],  f = [-phi, -phi_dot, u1] / (M ell^2),
         g = -2 ell_dot phi_dot / ell - g sin(phi) / ell
    ell: theta = [k_s, k_f, k_m],              f = [-ell, -ell_dot, u2] / M,
         g = phi_dot^2 ell + g cos(phi)

The observer (31) uses K = diag(l, l), so A_k = A - K is Hurwitz, and (32) is
theta_hat_dot = -Gamma f B^T P e with e = x_hat - x and A_k^T P + P A_k = -I. Unlike
(33)-(34) the regressor keeps its 1/(M ell^2) (and 1/M) factor. Estimates are projected onto
ModelBounds so the law (35)-(36) never divides by a vanishing gain estimate.

The regressor's u is the input the arm receives. With effort limits and ``anti_windup`` (the
default) the observer and the update law use the applied sat(u) instead of the commanded u:
otherwise, while the drives saturate, the observer predicts an acceleration the arm cannot have
and the update lowers alpha_m_hat, k_m_hat to explain the missing response, which raises the
next command further (the adaptive form of windup).
"""

from __future__ import annotations

from dataclasses import replace
from typing import NamedTuple

from debc_ros.core.controllers.base import Controller, DEFAULT_BOUNDS, JointLoop, LawStep, \
    pd_loop, State
from debc_ros.core.controllers.computed_torque import inverse_dynamics, TRACKING_GAINS
from debc_ros.core.controllers.search import double_pole, Knob, POLE_RANGE, SearchSpace
from debc_ros.core.ops import Ops, SCALAR
from debc_ros.core.params import ParamSpec
from debc_ros.core.reference import ReferenceSample

_NAMES = ('alpha_s', 'alpha_f', 'alpha_m', 'k_s', 'k_f', 'k_m')


class AdaptiveState(NamedTuple):
    """The estimates theta_hat (in _NAMES' order) and the observer's state x_hat."""

    theta: tuple
    x_hat: tuple


class AdaptiveObserver(Controller):
    """Certainty-equivalence computed torque with parameters from an adaptive observer."""

    name = 'adaptive'
    diagnostic_labels = tuple(n + '_hat' for n in _NAMES)
    PARAMETERS = TRACKING_GAINS + (
        ParamSpec('observer_gain', 20.0, 'observer gain l of K = diag(l, l) (1/s)', 1.0e-3, 1.0e4),
        ParamSpec('gamma_stiffness', 2.0, 'adaptation gain of alpha_s and k_s', 0.0, 1.0e6),
        ParamSpec('gamma_friction', 2.0, 'adaptation gain of alpha_f and k_f', 0.0, 1.0e6),
        ParamSpec('gamma_input', 0.2, 'adaptation gain of alpha_m and k_m', 0.0, 1.0e6),
        ParamSpec('anti_windup', True,
                  'observer and adaptation use the applied input, saturated at the effort '
                  'limits; false: the commanded input, as in the paper'),
    )
    PRESETS = {'tuned': {}}
    # 'fair' (the search below, tuned by the procedure every law shares) comes from fair.json.
    default_preset = 'tuned'
    search_space = SearchSpace(
        (Knob('w_phi', *POLE_RANGE, 'rad/s'), Knob('w_ell', *POLE_RANGE, 'rad/s'),
         Knob('observer_gain', 1.0, 1000.0, '1/s'),
         Knob('gamma_stiffness', 1.0e-2, 1.0e4, '1'), Knob('gamma_friction', 1.0e-2, 1.0e4, '1'),
         Knob('gamma_input', 1.0e-3, 1.0e3, '1')),
        lambda v: {**double_pole(v['w_phi'], v['w_ell']),
                   **{k: v[k] for k in ('observer_gain', 'gamma_stiffness', 'gamma_friction',
                                        'gamma_input')}},
        {'w_phi': 8.0, 'w_ell': 8.0, 'observer_gain': 20.0, 'gamma_stiffness': 2.0,
         'gamma_friction': 2.0, 'gamma_input': 0.2},
        'tracking double poles per joint (the same range as DEBC), observer gain and the three '
        'adaptation gains')

    def configure(self) -> None:
        g = self.gains
        # P of A_k^T P + P A_k = -I in closed form (numbers, or arrays of one gain per run).
        lo = g['observer_gain']
        self._p21 = 1.0 / (4.0 * lo * lo)
        self._p22 = (1.0 + 1.0 / (2.0 * lo * lo)) / (2.0 * lo)
        self._rates = (g['gamma_stiffness'], g['gamma_friction'], g['gamma_input'])
        b = DEFAULT_BOUNDS
        self._box = (b.alpha_s, b.alpha_f, b.alpha_m, b.k_s, b.k_f, b.k_m)
        self._effort = self.limits.effort if g['anti_windup'] else None

    def initial_state(self) -> AdaptiveState:
        m = self.model
        return AdaptiveState((m.alpha_s, m.alpha_f, m.alpha_m, m.k_s, m.k_f, m.k_m),
                             (0.0, 0.0, 1.0, 0.0))

    def initial_diagnostics(self, state: AdaptiveState) -> tuple:
        return tuple(state.theta)

    def estimated_model(self):
        t = self._state.theta
        return replace(self.model, alpha_s=t[0], alpha_f=t[1], alpha_m=t[2],
                       k_s=t[3], k_f=t[4], k_m=t[5])

    def restart(self, state, x, ref, u_prev=None, ops: Ops = SCALAR) -> AdaptiveState:
        return state._replace(x_hat=tuple(x))

    def step(self, state: AdaptiveState, t: float, x: State, ref: ReferenceSample,
             ops: Ops = SCALAR) -> LawStep:
        g = self.gains
        th, xh = list(state.theta), list(state.x_hat)
        grav, mass = self.model.gravity, self.model.mass
        v1 = ref.q_ddot[0] - g['k1'] * (x[1] - ref.q_dot[0]) - g['k2'] * (x[0] - ref.q[0])
        v2 = ref.q_ddot[1] - g['k3'] * (x[3] - ref.q_dot[1]) - g['k4'] * (x[2] - ref.q[1])
        phi, phi_dot, ell, ell_dot = x
        sin_phi, cos_phi = ops.sin(phi), ops.cos(phi)
        u1, u2 = inverse_dynamics(mass, grav, th[2], th[0], th[1], th[5], th[3], th[4], x, v1,
                                  v2, sin_phi, cos_phi)

        m_ell2 = mass * ell * ell
        a1, a2 = u1, u2
        if self._effort is not None:
            a1, a2 = self.limits.saturate(u1, u2, ops)
        regressors = ((-phi / m_ell2, -phi_dot / m_ell2, a1 / m_ell2),
                      (-ell / mass, -ell_dot / mass, a2 / mass))
        known = (-2.0 * ell_dot * phi_dot / ell - grav * sin_phi / ell,
                 phi_dot * phi_dot * ell + grav * cos_phi)
        lo, dt = g['observer_gain'], self.period
        for j in range(2):
            f = regressors[j]
            q_hat, rate_hat = xh[2 * j], xh[2 * j + 1]
            eq, erate = q_hat - x[2 * j], rate_hat - x[2 * j + 1]
            accel = th[3 * j] * f[0] + th[3 * j + 1] * f[1] + th[3 * j + 2] * f[2] + known[j]
            xh[2 * j] = q_hat + dt * (rate_hat - lo * eq)
            xh[2 * j + 1] = rate_hat + dt * (accel - lo * erate)
            s = self._p21 * eq + self._p22 * erate
            for k in range(3):
                n = 3 * j + k
                lower, upper = self._box[n]
                th[n] = ops.clip(th[n] - dt * self._rates[k] * f[k] * s, lower, upper)
        theta = tuple(th)
        return LawStep(u1, u2, theta, AdaptiveState(theta, tuple(xh)))

    def loop_model(self, x: State, ref: ReferenceSample) -> tuple[JointLoop, JointLoop]:
        g, b, model = self.gains, DEFAULT_BOUNDS, self.estimated_model()
        return (pd_loop(g['k2'], g['k1'], b.model_gain_ratio(model, 0)),
                pd_loop(g['k4'], g['k3'], b.model_gain_ratio(model, 1)))
