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
Sampled-data check: is a controller at this rate and loop delay stable on the arm.

Each controller linearises its feedback per joint (Controller.loop_model). At high frequency
the arm is a double integrator e_ddot = g u whose gain g is only known to lie in an
interval, so the check builds the exact discrete-time loop (plant by zero-order hold, controller
states by forward Euler as the controllers integrate them, delay_steps samples of transport
delay) and takes its spectral radius at the worst gain of the interval. The continuous-time
design can be fine and the sampled loop still oscillate or diverge; this says so before a run.
"""

from __future__ import annotations

from dataclasses import dataclass

from debc_ros.core.controllers.base import Controller, JointLoop, State
from debc_ros.core.reference import ReferenceSample
import numpy as np

JOINT_NAMES = ('phi', 'ell')


@dataclass(frozen=True)
class SampledDataCheck:
    """
    Verdict of check_loop.

    stable: the loop is stable at the gain the controller's model predicts. robust: also at
    every gain of the stated uncertainty interval (ModelBounds). A loop can be stable on the
    nominal arm and still not be robust: that is a warning, not an error.
    """

    stable: bool
    robust: bool
    spectral_radius: float
    robust_spectral_radius: float
    joint: str
    worst_gain: float
    rate: float
    delay_steps: int
    loop_gain: float
    message: str


def discrete_loop(loop: JointLoop, gain: float, period: float, delay_steps: int) -> np.ndarray:
    """State matrix of [e, e_dot, controller states, delayed inputs] over one period."""
    t = period
    phi = np.array([[1.0, t], [0.0, 1.0]])
    gam = np.array([[0.5 * t * t], [t]]) * gain
    nc = loop.A.shape[0]
    n = 2 + nc + delay_steps
    m = np.zeros((n, n))
    u_row = np.zeros((1, n))
    u_row[0, :2] = loop.D[0]
    if nc:
        u_row[0, 2:2 + nc] = loop.C[0]
    m[:2, :2] = phi
    if delay_steps == 0:
        m[:2, :] += gam @ u_row
    else:
        m[:2, 2 + nc + delay_steps - 1] = gam[:, 0]
        m[2 + nc, :] = u_row[0]
        for j in range(1, delay_steps):
            m[2 + nc + j, 2 + nc + j - 1] = 1.0
    if nc:
        m[2:2 + nc, 2:2 + nc] = np.eye(nc) + t * loop.A
        m[2:2 + nc, :2] = t * loop.B
    return m


def spectral_radius(loop: JointLoop, period: float, delay_steps: int,
                    samples: int = 25) -> tuple[float, float]:
    """Largest spectral radius over the gain interval and the gain where it occurs."""
    lo, hi = loop.gain_range
    gains = np.unique(np.concatenate([np.geomspace(lo, hi, samples), [lo, hi]]))
    radii = [max(abs(np.linalg.eigvals(discrete_loop(loop, g, period, delay_steps))))
             for g in gains]
    k = int(np.argmax(radii))
    return float(radii[k]), float(gains[k])


def check_loop(controller: Controller, x: State, ref: ReferenceSample, period: float,
               delay_steps: int = 0) -> SampledDataCheck:
    """Check both joints at this operating point; reports the worse one."""
    if delay_steps < 0:
        msg = f'delay_steps must be >= 0, got {delay_steps}'
        raise ValueError(msg)
    nominal, robust = [], []
    for joint, loop in zip(JOINT_NAMES, controller.loop_model(x, ref)):
        g = loop.nominal_gain
        nominal_loop = JointLoop(loop.A, loop.B, loop.C, loop.D, (g, g), g)
        nominal.append((spectral_radius(nominal_loop, period, delay_steps, 1)[0], joint))
        radius, gain = spectral_radius(loop, period, delay_steps)
        robust.append((radius, gain, joint, loop.gain_range[1] * abs(loop.D[0, 1]) * period))
    radius, joint = max(nominal)
    r_radius, gain, r_joint, loop_gain = max(robust)
    rate = 1.0 / period
    stable, is_robust = radius < 1.0, r_radius < 1.0
    head = f'{controller.name} at {rate:g} Hz with {delay_steps} sample(s) of delay: '
    if not stable:
        body = (f'UNSTABLE at the nominal input gain (spectral radius {radius:.4f} on {joint}): '
                'expect oscillation or divergence; lower the gains or raise the rate')
    elif not is_robust:
        body = (f'stable at the nominal gain (spectral radius {radius:.4f}) but not for every arm '
                f'within the stated bounds (radius {r_radius:.4f} on {r_joint} at input gain '
                f'{gain:.3g})')
    else:
        body = (f'stable (spectral radius {radius:.4f} nominal, {r_radius:.4f} worst case '
                'within the stated bounds)')
    return SampledDataCheck(stable, is_robust, radius, r_radius, r_joint, gain, rate,
                            delay_steps, loop_gain, head + body)
