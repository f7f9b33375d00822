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
Disturbance-estimation-based tracking control, sections 2, 3.2, 4.4 and 5.3.

Per joint, with E = [e, e_dot] (e = q - q_d) and the lumped form q_ddot = u + w::

    u      = q_d_ddot - k_p_dot e_dot - k_p e - w_hat            (19), signs as in (12)
    w_hat  = w_hat_o + K_o E                                     (26), sign fixed
    d/dt w_hat_o = gamma B^T P E                                 (25), sign fixed
    A_d^T P + P A_d = -Q,   K_o A_d + gamma B^T P = 0            design equations

The second design equation makes the estimation error e_w = w - w_hat obey
e_w_dot = -lambda e_w + w_dot with lambda = K_o B = gamma q11 / (2 k_p^2): the estimator
is a first-order filter of bandwidth lambda, decoupled from the tracking loop (derivation and
Lyapunov argument in docs/derivation.md). The law uses only the tracking error and its rate.

Anti-windup (``anti_windup``, on by default, active when the law is told effort limits): the
drives apply sat(u), so the error obeys E_dot = A_d E + B (e_w + delta) with
delta = sat(u) - u, and the estimate would converge to w + delta and wind up. Back-calculation
with the tracking gain K_o B (time constant 1/lambda, at most one period) removes delta from the
estimator's input::

    d/dt w_hat_o = gamma B^T P E + k_aw (u - sat(u)),    k_aw = min(K_o B, 1 / period)

so that w_hat estimates the disturbance of the applied input, which stays bounded.
"""

from __future__ import annotations

from typing import Mapping, NamedTuple

from debc_ros.core.controllers.base import Controller, DEFAULT_BOUNDS, JointLoop, LawStep, State
from debc_ros.core.controllers.computed_torque import TRACKING_GAINS
from debc_ros.core.controllers.search import double_pole, Knob, POLE_RANGE, SearchSpace
from debc_ros.core.ops import ARRAY, Ops, SCALAR
from debc_ros.core.params import ParamSpec
from debc_ros.core.reference import ReferenceSample
import numpy as np
import scipy.linalg

B = np.array([[0.0], [1.0]])


def tracking_matrix(k_rate: float, k_pos: float) -> np.ndarray:
    """A_d of (21) for one joint."""
    return np.array([[0.0, 1.0], [-k_pos, -k_rate]])


def lyapunov_p(k_rate: float, k_pos: float, q: np.ndarray) -> np.ndarray:
    """P with A_d^T P + P A_d = -Q."""
    a_d = tracking_matrix(k_rate, k_pos)
    p = scipy.linalg.solve_continuous_lyapunov(a_d.T, -np.asarray(q, dtype=float))
    return 0.5 * (p + p.T)


def correction_gain(k_rate: float, k_pos: float, p: np.ndarray, gamma: float) -> np.ndarray:
    """K_o solving K_o A_d + gamma B^T P = 0."""
    a_d = tracking_matrix(k_rate, k_pos)
    return -gamma * (B.T @ p) @ np.linalg.inv(a_d)


def equation_27_real_roots(k_rate: float, k_pos: float, p: np.ndarray,
                           gamma: float = 1.0) -> list[np.ndarray]:
    """
    Real solutions K_o = [a, b] of the paper's (27), K_o A_d + K_o B K_o + gamma B^T P = 0.

    Eliminating a gives b^3 - k1 b^2 + (k2 + gamma p22) b - gamma p21 = 0.
    """
    p21, p22 = p[1, 0], p[1, 1]
    roots = np.roots([1.0, -k_rate, k_pos + gamma * p22, -gamma * p21])
    out = []
    for b in roots:
        if abs(b.imag) < 1e-9 * max(1.0, abs(b)):
            b = float(b.real)
            out.append(np.array([[k_rate * b - b * b - gamma * p22, b]]))
    return out


def lyapunov_row(k_rate, k_pos, q11, q22) -> tuple:
    """
    Return (p11, p21, p22) of P with A_d^T P + P A_d = -diag(q11, q22), in closed form.

    Numbers or arrays alike, so a batch designs one P per run with the operations of one law.
    """
    p21 = q11 / (2.0 * k_pos)
    p22 = (q11 / k_pos + q22) / (2.0 * k_rate)
    return k_rate * p21 + k_pos * p22, p21, p22


def correction_row(k_rate, k_pos, p21, p22, gamma) -> tuple:
    """Return K_o = -gamma B^T P A_d^-1 = (gamma / k_pos) [k_rate p21 - k_pos p22, p21]."""
    return gamma * (k_rate * p21 - k_pos * p22) / k_pos, gamma * p21 / k_pos


def _require_positive(gains: dict, why: str, names=('k1', 'k2', 'k3', 'k4')) -> None:
    for name in names:
        if np.any(np.asarray(gains[name]) <= 0.0):
            msg = f'debc needs {name} > 0 {why}, got {gains[name]!r}'
            raise ValueError(msg)


# Section 5.3 as printed. P is the Lyapunov solution for k = 16, 64 and Q = 60 I (rounded);
# K_o does not solve (27); gamma is not printed and 1 is implied by (25).
PAPER_P = [129.375, 0.4687, 1.9043]
PAPER_K_O = [62.083, 8.11]


class DebcJoint(NamedTuple):
    """The constants of one joint's law, derived from the gains by configure (or arrays)."""

    k_rate: float   # k_p_dot of (19) (1/s)
    k_pos: float    # k_p of (19) (1/s^2)
    gp21: float     # gamma P[1, 0]: estimator integrator gain on e
    gp22: float     # gamma P[1, 1]: estimator integrator gain on e_dot
    k_e: float      # K_o[0]: correction on e
    k_e_dot: float  # K_o[1]: correction on e_dot
    p: tuple        # P as (p11, p21, p22)
    k_aw: float     # back-calculation gain min(K_o B, 1/period) (1/s)


class DebcState(NamedTuple):
    """The estimator integrators w_hat_o of (25), per joint (phi, ell) in rad/s^2, m/s^2."""

    w_o: tuple


def _knob_gains(v: Mapping[str, float]) -> dict[str, float]:
    # Q = diag(w^2, 3) puts K_o on e_dot only for a double pole (q22 = q11 (k1^2 - k2) / k2^2),
    # and gamma = 2 lambda w^2 makes the phi estimator's bandwidth gamma q11 / (2 k2^2) = lambda.
    w = v['w_phi']
    return {**double_pole(w, v['w_ell']), 'q11': w * w, 'q22': 3.0,
            'gamma': 2.0 * v['lambda'] * w * w}


class Debc(Controller):
    """DEBC with a designed (or, for the paper preset, printed) estimator."""

    name = 'debc'
    diagnostic_labels = ('w_hat_phi', 'w_hat_ell')
    PARAMETERS = TRACKING_GAINS + (
        ParamSpec('q11', 64.0, 'Q[0,0] of the Lyapunov design, both joints', 1.0e-9, 1.0e9),
        ParamSpec('q22', 3.0, 'Q[1,1] of the Lyapunov design, both joints', 1.0e-9, 1.0e9),
        ParamSpec('gamma', 25600.0, 'estimator gain of (25) (dimensionless)', 0.0, 1.0e9),
        ParamSpec('p', [], 'explicit P as [p11, p12, p22]; empty: solve from Q', None, None),
        ParamSpec('k_o', [], 'explicit K_o as [k_e, k_e_dot]; empty: from the design equation',
                  None, None),
        ParamSpec('anti_windup', True,
                  'back-calculation of the estimator integrator while the input exceeds the '
                  "effort limits (tracking gain K_o B); false: the paper's estimator"),
    )
    PRESETS = {
        # Tuned (docs/derivation.md): tracking poles at -24 (double), Q chosen so that K_o acts
        # on e_dot only (q22 = q11 (k1^2 - k2) / k2^2), gamma for lambda = 400 rad/s: the
        # loop stays stable at the nominal input gain down to 500 Hz with one sample of delay.
        'tuned': {'k1': 48.0, 'k2': 576.0, 'k3': 48.0, 'k4': 576.0, 'q11': 576.0, 'q22': 3.0,
                  'gamma': 460800.0},
        # The paper's tracking gains (16, 64) with the designed 400 rad/s estimator.
        'paper_gains': {'q11': 64.0, 'q22': 3.0, 'gamma': 51200.0},
        # The numbers printed in section 5.3, used as printed with the consistent signs.
        'paper': {'q11': 60.0, 'q22': 60.0, 'gamma': 1.0, 'p': PAPER_P, 'k_o': PAPER_K_O},
    }
    # 'fair' (the search below, tuned by the procedure every law shares) comes from fair.json.
    default_preset = 'tuned'
    runtime_read_only = ('p', 'k_o')
    search_space = SearchSpace(
        (Knob('w_phi', *POLE_RANGE, 'rad/s'), Knob('w_ell', *POLE_RANGE, 'rad/s'),
         Knob('lambda', 10.0, 3000.0, '1/s')),
        _knob_gains, {'w_phi': 24.0, 'w_ell': 24.0, 'lambda': 400.0},
        'tracking double poles per joint and the estimator bandwidth on phi (Q and gamma '
        "shared by both joints, as the law has them; ell's bandwidth is lambda "
        '(w_phi / w_ell)^4), the parametrisation of the tuned preset')

    def configure(self) -> None:
        g = self.gains
        # Gains may be arrays of one value per run (a batch): the design is closed-form.
        ops = ARRAY if any(isinstance(v, np.ndarray) for v in g.values()) else SCALAR
        joints = []
        for k_rate, k_pos in ((g['k1'], g['k2']), (g['k3'], g['k4'])):
            if g['p']:
                if len(g['p']) != 3:
                    msg = f'p must have 3 elements [p11, p12, p22], got {len(g["p"])}'
                    raise ValueError(msg)
                p = tuple(g['p'])
            else:
                _require_positive(g, 'to solve P from Q')
                p = lyapunov_row(k_rate, k_pos, g['q11'], g['q22'])
            if g['k_o']:
                if len(g['k_o']) != 2:
                    msg = f'k_o must have 2 elements [k_e, k_e_dot], got {len(g["k_o"])}'
                    raise ValueError(msg)
                k_e, k_e_dot = g['k_o']
            else:
                _require_positive(g, 'for K_o of the design equation', ('k2', 'k4'))
                k_e, k_e_dot = correction_row(k_rate, k_pos, p[1], p[2], g['gamma'])
            k_aw = ops.clip(k_e_dot, 0.0, 1.0 / self.period)
            joints.append(DebcJoint(k_rate, k_pos, g['gamma'] * p[1], g['gamma'] * p[2], k_e,
                                    k_e_dot, p, k_aw))
        self._joints = tuple(joints)
        # The effort limits the back-calculation saturates against; None: the paper's estimator.
        self._effort = self.limits.effort if g['anti_windup'] else None

    def initial_state(self) -> DebcState:
        return DebcState((0.0, 0.0))

    @property
    def design(self) -> list[dict]:
        """P, K_o and the estimator bandwidth per joint, for reports and checks (scalar gains)."""
        return [{'P': [[float(j.p[0]), float(j.p[1])], [float(j.p[1]), float(j.p[2])]],
                 'K_o': [float(j.k_e), float(j.k_e_dot)], 'bandwidth': float(j.k_e_dot)}
                for j in self._joints]

    def restart(self, state, x, ref, u_prev=None, ops: Ops = SCALAR) -> DebcState:
        if u_prev is None:
            return DebcState((0.0, 0.0))
        w_o = []
        for i, j in enumerate(self._joints):
            e, e_dot = x[2 * i] - ref.q[i], x[2 * i + 1] - ref.q_dot[i]
            # The estimate that reproduces the last input keeps the switch bumpless.
            w_hat = ref.q_ddot[i] - j.k_rate * e_dot - j.k_pos * e - u_prev[i]
            w_o.append(w_hat - j.k_e * e - j.k_e_dot * e_dot)
        return DebcState((w_o[0], w_o[1]))

    def step(self, state: DebcState, t: float, x: State, ref: ReferenceSample,
             ops: Ops = SCALAR) -> LawStep:
        u, w_hat, w_o = [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]
        effort = self._effort
        for i, j in enumerate(self._joints):
            e, e_dot = x[2 * i] - ref.q[i], x[2 * i + 1] - ref.q_dot[i]
            w_hat[i] = state.w_o[i] + j.k_e * e + j.k_e_dot * e_dot
            u[i] = ref.q_ddot[i] - j.k_rate * e_dot - j.k_pos * e - w_hat[i]
            rate = j.gp21 * e + j.gp22 * e_dot
            if effort is not None:
                excess = u[i] - ops.clip(u[i], -effort[i], effort[i])
                rate = rate + j.k_aw * excess
            w_o[i] = state.w_o[i] + self.period * rate
        return LawStep(u[0], u[1], (w_hat[0], w_hat[1]), DebcState((w_o[0], w_o[1])))

    def _nominal_gain(self, x: State, joint: int) -> float:
        m = self.model
        return m.alpha_m / (m.mass * x[2] ** 2) if joint == 0 else m.k_m / m.mass

    def loop_model(self, x: State, ref: ReferenceSample) -> tuple[JointLoop, JointLoop]:
        loops = []
        for i, j in enumerate(self._joints):
            loops.append(JointLoop(np.zeros((1, 1)), np.array([[j.gp21, j.gp22]]),
                                   np.array([[-1.0]]),
                                   np.array([[-(j.k_pos + j.k_e), -(j.k_rate + j.k_e_dot)]]),
                                   DEFAULT_BOUNDS.unit_gain_range(self.model.mass, i),
                                   self._nominal_gain(x, i)))
        return loops[0], loops[1]
