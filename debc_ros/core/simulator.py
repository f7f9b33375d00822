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
Offline closed-loop simulation with the same objects the ROS nodes use.

Timing (the lockstep ROS mode reproduces it): at sample k, t_k = t0 + k / rate, the
controller sees x(t_k) and ref(t_k) and returns u_k. With delay_steps = 0, u_k
is held over [t_k, t_k+1); with delay_steps = d the plant applies u_(k-d) there and
(0, 0) before the first command arrives. The plant takes substeps RK4 steps per sample.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any

from debc_ros.core.controllers import Controller, make_controller
from debc_ros.core.disturbance import Disturbance
from debc_ros.core.metrics import compute_metrics, TrackingMetrics
from debc_ros.core.model import ArmParameters, lumped_disturbance, NOMINAL_PARAMETERS
from debc_ros.core.model import PlantLimits, PlantStateError, rk4_step, TRUE_PARAMETERS
from debc_ros.core.model import UNLIMITED
from debc_ros.core.reference import SinusoidReference
from debc_ros.core.run import REST_AT_START, Run
import numpy as np


@dataclass
class SimResult:
    """Sampled at the controller instants t_k; u[k] is the input applied over step k."""

    controller: str
    t: np.ndarray
    x: np.ndarray
    q_d: np.ndarray
    u: np.ndarray
    w: np.ndarray
    diagnostics: np.ndarray
    diagnostic_labels: tuple[str, ...]
    metrics: TrackingMetrics | None
    failure: str | None = None
    settings: dict[str, Any] = field(default_factory=dict)
    #: t_k (s) of the sample whose command was not finite or whose plant step failed.
    failure_time: float | None = None
    #: The run simulated (the offline twin of a live one).
    run: Run | None = None


def simulate(controller: str | Controller | Run, case: str | Disturbance = 'disturbed',
             duration: float = 10.0, rate: float = 1000.0, delay_steps: int = 0,
             preset: str | None = None, gains: dict | None = None,
             x0: tuple[float, float, float, float] = REST_AT_START,
             plant: ArmParameters = TRUE_PARAMETERS, model: ArmParameters = NOMINAL_PARAMETERS,
             reference: SinusoidReference | None = None, substeps: int = 1,
             transient: float = 1.0, limits: PlantLimits = UNLIMITED) -> SimResult:
    """
    Run one closed loop; a plant failure ends the run early and is reported, not raised.

    Give a Run, or a law (a name, or a Controller object that keeps its own settings) and the
    Run's fields as arguments. A live Run is simulated as its offline twin (``Run.twin``).
    ``limits`` are the arm's end stops and current limits (the default is the paper's model,
    without either); the recorded input u is the applied, saturated one. A law built here by name
    is told the same limits.
    """
    if isinstance(controller, Run):
        return _simulate(controller.twin(), None)
    run = Run(controller.name if isinstance(controller, Controller) else controller, case,
              preset=preset, gains=gains or {}, plant=plant, model=model, limits=limits,
              reference=reference or SinusoidReference(), x0=x0, rate=rate,
              delay_steps=delay_steps, duration=duration, substeps=substeps,
              transient=transient)
    return _simulate(run, controller if isinstance(controller, Controller) else None)


def _simulate(run: Run, ctl: Controller | None) -> SimResult:
    duration, rate, delay_steps = run.duration, run.rate, run.delay_steps
    substeps, transient, limits, x0 = run.substeps, run.transient, run.limits, run.x0
    plant, reference, preset = run.arm(), run.reference, run.preset
    period = 1.0 / rate
    if ctl is None:
        ctl = make_controller(run.law, period, preset, run.model, limits, **run.gains)
    disturbance = run.disturbance()
    n = int(round(duration * rate))
    t, xs, qd, us, ws, diag = [], [], [], [], [], []
    x = tuple(float(v) for v in x0)
    ctl.reset(0.0, x, reference(0.0))
    pending = [(0.0, 0.0)] * delay_steps
    h = period / substeps
    failure = failure_time = None
    update, step = ctl.update, rk4_step
    limited = limits != UNLIMITED
    for k in range(n + 1):
        tk = k * period
        ref = reference(tk)
        command = update(tk, x, ref)
        if not (math.isfinite(command[0]) and math.isfinite(command[1])):
            failure = f'{ctl.name} produced a non-finite input {command} at t={tk:.6f} s'
            failure_time = tk
            break
        if delay_steps:
            pending.append(command)
            u1, u2 = pending.pop(0)
        else:
            u1, u2 = command
        if limited:
            u1, u2 = limits.saturate(u1, u2)
        d1, d2 = disturbance(tk)
        t.append(tk)
        xs.append(x)
        qd.append(ref.q)
        us.append((u1, u2))
        diag.append(ctl.diagnostics)
        ws.append(lumped_disturbance(plant, x, u1, u2, d1, d2))
        if k == n:
            break
        try:
            for j in range(substeps):
                x = step(plant, x, u1, u2, tk + j * h, h, disturbance)
                if limited:
                    x, _ = limits.stop(x)
        except PlantStateError as exc:
            failure, failure_time = str(exc), tk
            break
    t, xs, qd, us = np.array(t), np.array(xs).reshape(-1, 4), np.array(qd), np.array(us)
    ws = np.array(ws)
    diag = np.array(diag).reshape(-1, len(ctl.diagnostic_labels))
    metrics = None
    if len(t) >= 2:
        metrics = compute_metrics(t, xs[:, [0, 2]], qd, us, transient)
    return SimResult(ctl.name, t, xs, qd, us, ws, diag,
                     tuple(ctl.diagnostic_labels), metrics, failure,
                     {'rate': rate, 'delay_steps': delay_steps, 'duration': duration,
                      'case': run.case_name(), 'preset': preset,
                      'substeps': substeps, 'ell_limits': limits.ell,
                      'effort_limits': limits.effort}, failure_time, run)
