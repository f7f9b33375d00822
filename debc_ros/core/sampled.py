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

The check also knows the drives' current limits (the law's own, or ``limits``): it reports the
law's input at the operating point against them (a start from rest usually saturates) and, given
the reference, the peak input that following it exactly needs on any arm within ModelBounds
(inverse dynamics along one reference period, without disturbance). ``fits_limits`` says whether
that peak fits: if not, the loop saturates in steady tracking and the linear verdict does not hold
there.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import itertools
from typing import Callable

from debc_ros.core.controllers.base import Controller, DEFAULT_BOUNDS, JointLoop, ModelBounds
from debc_ros.core.controllers.base import State
from debc_ros.core.controllers.computed_torque import inverse_dynamics
from debc_ros.core.model import PlantLimits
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

    With effort limits (A): ``command`` is the law's input at the operating point and
    ``input_fits`` whether it is within the limits; ``feedforward_peak`` is the peak input the
    reference needs on the worst arm within the stated bounds (None without a reference) and
    ``fits_limits`` whether it is within the limits (None: no limit, or no reference).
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
    effort_limits: tuple[float, float] | None = None
    command: tuple[float, float] | None = None
    input_fits: bool | None = None
    feedforward_peak: tuple[float, float] | None = None
    fits_limits: bool | None = None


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
    # One stacked eigenvalue call: a tuner checks thousands of candidate loops.
    loops = np.stack([discrete_loop(loop, g, period, delay_steps) for g in gains])
    radii = np.abs(np.linalg.eigvals(loops)).max(axis=1)
    k = int(np.argmax(radii))
    return float(radii[k]), float(gains[k])


def feedforward_input(plant, reference: Callable[[float], ReferenceSample], times: np.ndarray,
                      disturbance: Callable[[float], tuple[float, float]] | None = None
                      ) -> tuple[np.ndarray, np.ndarray]:
    """
    Return u1, u2 (A) that make the arm follow the reference exactly at the given times (s).

    The inverse dynamics of (28)-(29) along q_d(t) for ``plant`` (anything with ArmParameters'
    fields), with the disturbance d(t) it must cancel (none by default): the input a perfect
    tracker would need.
    """
    samples = [reference(float(t)) for t in times]
    q = np.array([r.q for r in samples]).reshape(-1, 2)
    q_dot = np.array([r.q_dot for r in samples]).reshape(-1, 2)
    q_ddot = np.array([r.q_ddot for r in samples]).reshape(-1, 2)
    if disturbance is not None:
        q_ddot = q_ddot + np.array([disturbance(float(t)) for t in times]).reshape(-1, 2)
    x = (q[:, 0], q_dot[:, 0], q[:, 1], q_dot[:, 1])
    p = plant
    return inverse_dynamics(p.mass, p.gravity, p.alpha_m, p.alpha_s, p.alpha_f, p.k_m, p.k_s,
                            p.k_f, x, q_ddot[:, 0], q_ddot[:, 1], np.sin(x[0]), np.cos(x[0]))


def feedforward_peak(controller: Controller, reference: Callable[[float], ReferenceSample],
                     period: float, horizon: float = 1.0,
                     bounds: ModelBounds = DEFAULT_BOUNDS) -> tuple[float, float]:
    """
    Return the peak |u1|, |u2| (A) that following the reference exactly needs, over the bounds.

    The inverse dynamics of (28)-(29) along q_d(t), t in [0, horizon) at the period, without
    disturbance, for every corner of the stated intervals of the coefficients (the input is
    linear in stiffness and friction and inverse in the input gain, so a corner is the worst).
    """
    times = np.arange(max(1, int(round(horizon / period)))) * period
    peak = [0.0, 0.0]
    for gain, stiff, fric in itertools.product((0, 1), repeat=3):
        corner = replace(controller.model, alpha_m=bounds.alpha_m[gain],
                         alpha_s=bounds.alpha_s[stiff], alpha_f=bounds.alpha_f[fric],
                         k_m=bounds.k_m[gain], k_s=bounds.k_s[stiff], k_f=bounds.k_f[fric])
        u = feedforward_input(corner, reference, times)
        peak = [max(peak[j], float(np.max(np.abs(u[j])))) for j in range(2)]
    return peak[0], peak[1]


def check_loop(controller: Controller, x: State, ref: ReferenceSample, period: float,
               delay_steps: int = 0, limits: PlantLimits | None = None,
               reference: Callable[[float], ReferenceSample] | None = None,
               horizon: float = 1.0) -> SampledDataCheck:
    """
    Check both joints at this operating point; reports the worse one.

    limits: the effort limits to check against (default: the law's own); reference: the
    trajectory whose feedforward peak over [0, horizon) s is checked against them.
    """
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
    effort = (controller.limits if limits is None else limits).effort
    u_here = fits_here = peak = fits = None
    if effort is not None:
        out = controller.step(controller.state, 0.0, x, ref)
        u_here = (float(out.u1), float(out.u2))
        fits_here = all(abs(u) <= m for u, m in zip(u_here, effort))
        body += (f'; effort limits {effort[0]:g} / {effort[1]:g} A, input here '
                 f'{u_here[0]:.0f} / {u_here[1]:.0f} A '
                 f'({"within" if fits_here else "saturates"})')
        if reference is not None:
            peak = feedforward_peak(controller, reference, period, horizon)
            fits = all(p <= m for p, m in zip(peak, effort))
            body += (f', the reference needs up to {peak[0]:.0f} / {peak[1]:.0f} A within the '
                     f'stated bounds ({"fits" if fits else "SATURATES in steady tracking"})')
    return SampledDataCheck(stable, is_robust, radius, r_radius, r_joint, gain, rate,
                            delay_steps, loop_gain, head + body, effort, u_here, fits_here, peak,
                            fits)
