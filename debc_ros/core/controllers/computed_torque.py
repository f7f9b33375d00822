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
Computed torque, eq. (12), with the nominal model: the baseline the paper starts from.

The law is static (no integral state): effort limits change nothing in it, the drives saturate.
"""

from __future__ import annotations

from debc_ros.core.controllers.base import Controller, DEFAULT_BOUNDS, JointLoop, LawStep, \
    pd_loop, State
from debc_ros.core.ops import Ops, SCALAR
from debc_ros.core.params import ParamSpec
from debc_ros.core.reference import ReferenceSample

TRACKING_GAINS = (
    ParamSpec('k1', 16.0, 'phi error-rate gain (1/s)', 0.0, 1.0e4),
    ParamSpec('k2', 64.0, 'phi error gain (1/s^2)', 0.0, 1.0e6),
    ParamSpec('k3', 16.0, 'ell error-rate gain (1/s)', 0.0, 1.0e4),
    ParamSpec('k4', 64.0, 'ell error gain (1/s^2)', 0.0, 1.0e6),
)


def nominal_inverse(model, x: State, v1: float, v2: float,
                    ops: Ops = SCALAR) -> tuple[float, float]:
    """Return inputs that give accelerations (v1, v2) if the arm were the nominal model."""
    return inverse_dynamics(model.mass, model.gravity, model.alpha_m, model.alpha_s,
                            model.alpha_f, model.k_m, model.k_s, model.k_f, x, v1, v2,
                            ops.sin(x[0]), ops.cos(x[0]))


def inverse_dynamics(mass: float, gravity: float, alpha_m: float, alpha_s: float,
                     alpha_f: float, k_m: float, k_s: float, k_f: float, x: State, v1: float,
                     v2: float, sin_phi: float, cos_phi: float) -> tuple[float, float]:
    """
    Invert (28)-(29) without disturbance for the given coefficients (numbers or arrays).

    sin_phi and cos_phi are sin and cos of x[0], which a caller may need for itself as well.
    """
    phi, phi_dot, ell, ell_dot = x
    m_ell2 = mass * ell * ell
    u1 = m_ell2 / alpha_m * (
        v1 + (alpha_f / m_ell2 + 2.0 * ell_dot / ell) * phi_dot
        + alpha_s / m_ell2 * phi + gravity / ell * sin_phi)
    u2 = mass / k_m * (
        v2 + k_f / mass * ell_dot + (k_s / mass - phi_dot * phi_dot) * ell
        - gravity * cos_phi)
    return u1, u2


class ComputedTorque(Controller):
    """Feedback linearisation with the nominal model; no disturbance rejection."""

    name = 'computed_torque'
    diagnostic_labels = ('qdd_cmd_phi', 'qdd_cmd_ell')
    PARAMETERS = TRACKING_GAINS
    PRESETS = {'paper': {}}
    default_preset = 'paper'
    not_tuned_because = ('the nominal-model baseline the paper starts from: its gains are the '
                         "paper's, it rejects no disturbance")

    def step(self, state, t: float, x: State, ref: ReferenceSample,
             ops: Ops = SCALAR) -> LawStep:
        g = self.gains
        v1 = ref.q_ddot[0] - g['k1'] * (x[1] - ref.q_dot[0]) - g['k2'] * (x[0] - ref.q[0])
        v2 = ref.q_ddot[1] - g['k3'] * (x[3] - ref.q_dot[1]) - g['k4'] * (x[2] - ref.q[1])
        u1, u2 = nominal_inverse(self.model, x, v1, v2, ops)
        return LawStep(u1, u2, (v1, v2), state)

    def loop_model(self, x: State, ref: ReferenceSample) -> tuple[JointLoop, JointLoop]:
        g = self.gains
        return (pd_loop(g['k2'], g['k1'], DEFAULT_BOUNDS.model_gain_ratio(self.model, 0)),
                pd_loop(g['k4'], g['k3'], DEFAULT_BOUNDS.model_gain_ratio(self.model, 1)))
