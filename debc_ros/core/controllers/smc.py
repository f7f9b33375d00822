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
Sliding mode control, section 4.3, eqs. (37)-(40), with a boundary layer.

Per joint, S = e_dot + lambda e and, with the nominal model q_ddot = b_hat u + f_hat::

    u = (u_eq - kappa sat(S / (lambda x_b))) / b_hat,    u_eq = q_d_ddot - f_hat - lambda e_dot

The paper gives no switching gain. Here kappa is the smallest gain that makes the layer
attractive (S S_dot <= -eta |S| outside it) for every arm inside ModelBounds and every
disturbance with |d| <= d_bound: with the true gain b = beta b_hat,
kappa = max over beta of (|beta - 1| |u_eq| + F + eta) / beta where F bounds the drift error
(stiffness, friction and disturbance). It is recomputed every sample from the measured state.

The law is static (no integral state), so effort limits need no anti-windup here: the drives
saturate the input and the boundary layer's own saturation already bounds the switching term.
"""

from __future__ import annotations

from typing import Any, NamedTuple

from debc_ros.core.controllers.base import Controller, DEFAULT_BOUNDS, JointLoop, LawStep, State
from debc_ros.core.controllers.computed_torque import nominal_inverse
from debc_ros.core.controllers.search import Knob, SearchSpace
from debc_ros.core.ops import Ops, SCALAR
from debc_ros.core.params import ParamSpec
from debc_ros.core.reference import ReferenceSample
import numpy as np


class SlidingTerms(NamedTuple):
    """The terms of the law at one sample, each a (phi, ell) pair."""

    s: tuple            # sliding variable S = e_dot + lambda e (rad/s, m/s)
    u0: tuple           # input of the equivalent control, u_eq / b_hat (A)
    kappa: tuple        # switching gain (rad/s^2, m/s^2)
    layer: tuple        # boundary layer lambda x_b (rad/s, m/s)
    inv_gain: tuple     # 1 / b_hat of the nominal model (A s^2/rad, A s^2/m)
    lam: tuple          # surface slopes lambda (1/s)


def _spread(bounds: tuple[float, float], nominal: float) -> float:
    return max(abs(bounds[0] - nominal), abs(bounds[1] - nominal))


class SlidingMode(Controller):
    """Boundary-layer SMC; the layer is |S| <= lambda x_b (x_b in rad or m)."""

    name = 'smc'
    diagnostic_labels = ('s_phi', 's_ell', 'kappa_phi', 'kappa_ell')
    PARAMETERS = (
        ParamSpec('lambda1', 15.0, 'phi sliding-surface slope (1/s)', 1.0e-3, 1.0e4),
        ParamSpec('lambda2', 8.0, 'ell sliding-surface slope (1/s)', 1.0e-3, 1.0e4),
        ParamSpec('phi_b', 0.05, 'phi boundary layer (rad)', 1.0e-6, 10.0),
        ParamSpec('ell_b', 0.02, 'ell boundary layer (m)', 1.0e-6, 10.0),
        ParamSpec('eta', 1.0, 'reaching margin of the sliding condition (rad/s^2, m/s^2)',
                  0.0, 1.0e4),
        ParamSpec('d_bound_phi', 45.0, 'assumed bound of |d1| (rad/s^2)', 0.0, 1.0e5),
        ParamSpec('d_bound_ell', 45.0, 'assumed bound of |d2| (m/s^2)', 0.0, 1.0e5),
    )
    PRESETS = {'paper': {}}
    # 'fair' (the search below, tuned by the procedure every law shares) comes from fair.json.
    default_preset = 'paper'
    search_space = SearchSpace(
        (Knob('lambda1', 1.0, 400.0, '1/s'), Knob('lambda2', 1.0, 400.0, '1/s'),
         Knob('phi_b', 1.0e-3, 0.5, 'rad'), Knob('ell_b', 1.0e-3, 0.2, 'm')),
        lambda v: dict(v), {'lambda1': 15.0, 'lambda2': 8.0, 'phi_b': 0.05, 'ell_b': 0.02},
        'surface slopes and boundary layers; eta and d_bound_* stay at the stated uncertainty '
        '(they belong to the design guarantee, not to the tuning)')

    def configure(self) -> None:
        m, b = self.model, DEFAULT_BOUNDS
        self._ratios = (b.model_gain_ratio(m, 0), b.model_gain_ratio(m, 1))
        self._spreads = (_spread(b.alpha_s, m.alpha_s), _spread(b.alpha_f, m.alpha_f),
                         _spread(b.k_s, m.k_s), _spread(b.k_f, m.k_f))

    def _kappa(self, joint: int, u_eq: Any, drift_bound: Any, ops: Ops) -> Any:
        eta = self.gains['eta']
        low, high = self._ratios[joint]
        return ops.maximum((abs(low - 1.0) * abs(u_eq) + drift_bound + eta) / low,
                           (abs(high - 1.0) * abs(u_eq) + drift_bound + eta) / high)

    def _terms(self, x: State, ref: ReferenceSample, ops: Ops = SCALAR) -> SlidingTerms:
        g, m = self.gains, self.model
        phi, phi_dot, ell, ell_dot = x
        m_ell2 = m.mass * ell * ell
        lam = (g['lambda1'], g['lambda2'])
        e = (phi - ref.q[0], ell - ref.q[1])
        e_dot = (phi_dot - ref.q_dot[0], ell_dot - ref.q_dot[1])
        s = (e_dot[0] + lam[0] * e[0], e_dot[1] + lam[1] * e[1])
        v = (ref.q_ddot[0] - lam[0] * e_dot[0], ref.q_ddot[1] - lam[1] * e_dot[1])
        # u_eq in acceleration units is v minus the nominal drift; nominal_inverse adds the drift.
        u0 = nominal_inverse(m, x, v[0], v[1], ops)
        u_eq = (u0[0] * m.alpha_m / m_ell2, u0[1] * m.k_m / m.mass)
        drift = ((self._spreads[0] * abs(phi) + self._spreads[1] * abs(phi_dot)) / m_ell2
                 + g['d_bound_phi'],
                 (self._spreads[2] * abs(ell) + self._spreads[3] * abs(ell_dot)) / m.mass
                 + g['d_bound_ell'])
        kappa = (self._kappa(0, u_eq[0], drift[0], ops), self._kappa(1, u_eq[1], drift[1], ops))
        layer = (lam[0] * g['phi_b'], lam[1] * g['ell_b'])
        return SlidingTerms(s, u0, kappa, layer, (m_ell2 / m.alpha_m, m.mass / m.k_m), lam)

    def step(self, state, t: float, x: State, ref: ReferenceSample,
             ops: Ops = SCALAR) -> LawStep:
        r = self._terms(x, ref, ops)
        s, kappa = r.s, r.kappa
        u1 = r.u0[0] - r.inv_gain[0] * kappa[0] * ops.clip(s[0] / r.layer[0], -1.0, 1.0)
        u2 = r.u0[1] - r.inv_gain[1] * kappa[1] * ops.clip(s[1] / r.layer[1], -1.0, 1.0)
        return LawStep(u1, u2, (s[0], s[1], kappa[0], kappa[1]), state)

    def loop_model(self, x: State, ref: ReferenceSample) -> tuple[JointLoop, JointLoop]:
        r = self._terms(x, ref)
        kappa, layer, lam = r.kappa, r.layer, r.lam
        loops = []
        for i in range(2):
            slope = kappa[i] / layer[i]
            loops.append(JointLoop(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)),
                                   np.array([[-slope * lam[i], -(lam[i] + slope)]]),
                                   self._ratios[i]))
        return loops[0], loops[1]
