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
One tuning problem for every law: the same objective, constraints and plants (docs/tuning.md).

A comparison of laws means little if one was tuned with care and the others were not. Here each
law is tuned over its own knobs (its search_space, declared with the law) against the same
cost:

- objective: the disturbed case's steady RMS error, phi over the reference amplitude (pi/2 rad)
  plus ell over its amplitude (0.2 m), averaged over training plants drawn uniformly from
  ModelBounds (the uncertainty every law is designed for), 5 s at 1 kHz with one sample of
  command delay; a failed run costs FAILURE_COST;
- constraints: the sampled-data loop is robustly stable over ModelBounds (check_loop at the start
  from rest and along the reference); on the paper's true arm the input's total variation per
  second is at most VARIATION_FACTOR times that of the ideal input, the one a perfect tracker
  needs (no law wins by chattering); optionally the steady peak input is within effort limits.

A candidate that breaks a constraint costs INFEASIBLE (UNSTABLE if not robustly stable, then it
is not simulated) plus how far it is off, so every feasible candidate beats every infeasible one
and among infeasible ones the nearer wins: the feasibility rules of constrained evolution, as one
number an optimiser minimises. Everything here is a function of its arguments, so a Dask worker
computes the same costs as this process (debc_ros.apps.tune).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

from debc_ros.core.batch import COEFFICIENTS, simulate_batch
from debc_ros.core.controllers import DEFAULT_BOUNDS, make_controller, ModelBounds, REGISTRY
from debc_ros.core.controllers.search import Knob, SearchSpace
from debc_ros.core.disturbance import disturbance_case
from debc_ros.core.metrics import compute_metrics
from debc_ros.core.model import TRUE_PARAMETERS
from debc_ros.core.reference import SinusoidReference
from debc_ros.core.reproduction import TRACKS_WELL
from debc_ros.core.run import REST_AT_START, Run
from debc_ros.core.sampled import check_loop, feedforward_input
import numpy as np

__all__ = ['Evaluation', 'Knob', 'SearchSpace', 'TuningProblem', 'draw_plants', 'space',
           'evaluate', 'ideal_variation', 'robust_radius', 'run_costs', 'stack_gains',
           'summarize_test_set']

RATE = 1000.0               # Hz, the controller rate of every tuning run
DELAY_STEPS = 1             # samples of command delay (separate ROS processes in real time)
DURATION = 5.0              # s per run
TRANSIENT = 1.0             # s; steady metrics use t >= TRANSIENT
CASE = 'disturbed'
_REFERENCE = SinusoidReference()
#: Error scales of the objective: the reference amplitudes (rad, m).
ERROR_SCALES = (_REFERENCE.phi.amplitude, _REFERENCE.ell.amplitude)
#: Cost of a failed run, in objective units (an error of one amplitude on both joints costs 2).
FAILURE_COST = 10.0
#: The input's total variation on the true arm may be at most this times the ideal input's.
VARIATION_FACTOR = 1.5
#: Base costs of infeasible candidates; the violation is added, so nearer ranks first.
INFEASIBLE = 1.0e3
UNSTABLE = 2.0e3
#: Instants (s) of the reference along which the loop is checked, besides the start from rest.
CHECK_TIMES = tuple(0.1 * k for k in range(10))


def checked_delays(extra_delay: int) -> tuple[int, ...]:
    """Give the delays (samples) the robust check runs at: DELAY_STEPS and extra_delay more."""
    return tuple(range(DELAY_STEPS, DELAY_STEPS + extra_delay + 1))


def training_run(law: str, gains: Mapping[str, Any] | None = None,
                 plants: Any = TRUE_PARAMETERS, rate: float = RATE) -> Run:
    """Describe the runs a tune costs and checks: the disturbed case with DELAY_STEPS."""
    return Run(law, CASE, gains=dict(gains or {}), plant=plants, rate=rate,
               delay_steps=DELAY_STEPS, duration=DURATION, transient=TRANSIENT)


def space(law: str) -> SearchSpace:
    """Give the law's search space, declared with the law; a clear error for a law without one."""
    cls = REGISTRY.get(law)
    if cls is None or cls.search_space is None:
        why = 'it is not registered' if cls is None else cls.not_tuned_because
        raise ValueError(f'{law} cannot be tuned: {why}')
    return cls.search_space


def draw_plants(seed: int, count: int, bounds: ModelBounds = DEFAULT_BOUNDS
                ) -> dict[str, np.ndarray]:
    """
    Arms drawn uniformly from the bounds: sample s from numpy's generator seeded [seed, s].

    The draws equal those of a sweep with the same seed and the bounds as plant ranges.
    """
    u = np.array([np.random.default_rng([seed, s]).random(len(COEFFICIENTS))
                  for s in range(count)]).reshape(count, len(COEFFICIENTS))
    return {c: getattr(bounds, c)[0] + (getattr(bounds, c)[1] - getattr(bounds, c)[0]) * u[:, i]
            for i, c in enumerate(COEFFICIENTS)}


def ideal_variation(rate: float = RATE, duration: float = DURATION,
                    transient: float = TRANSIENT) -> tuple[float, float]:
    """Steady total variation per second (A/s) of the ideal input on the true arm."""
    t = np.arange(int(round(duration * rate)) + 1) / rate
    u = np.stack(feedforward_input(TRUE_PARAMETERS, _REFERENCE, t, disturbance_case(CASE)),
                 axis=1)
    q_d = np.array([_REFERENCE(float(tk)).q for tk in t])
    return compute_metrics(t, q_d, q_d, u, transient).chattering_steady


@dataclass(frozen=True)
class TuningProblem:
    """
    What every evaluation shares: the training arms, the ideal variation, effort limits (A).

    rate (Hz) of every run and check. Robustly stable means: the robust spectral radius is below
    1 and at most ``1 - margin`` with DELAY_STEPS and with each of ``extra_delay`` more samples
    of delay. A radius r at rate f bounds the slowest decay of the loop's modes on the worst arm
    near ``-f ln r`` 1/s, so a margin M asks for about ``M f`` 1/s.
    """

    train: Mapping[str, np.ndarray]
    ideal_variation: tuple[float, float]
    effort_limits: tuple[float, float] | None = None
    rate: float = RATE
    margin: float = 0.0
    extra_delay: int = 0
    variation_factor: float = VARIATION_FACTOR

    @property
    def plants(self) -> int:
        return len(self.train['alpha_m'])

    @property
    def delays(self) -> tuple[int, ...]:
        return checked_delays(self.extra_delay)

    def radius(self, law: str, gains: Mapping[str, Any]) -> float:
        """Give the worst robust radius over the checked delays."""
        return max(robust_radius(law, gains, self.rate, d) for d in self.delays)

    def robust(self, radius: Any) -> Any:
        return (np.asarray(radius) < 1.0) & (np.asarray(radius) <= 1.0 - self.margin)


def robust_radius(law: str, gains: Mapping[str, Any], rate: float = RATE,
                  delay_steps: int = DELAY_STEPS) -> float:
    """
    Worst robust spectral radius of check_loop: at the start from rest and along the reference.

    Below 1: stable on every arm of ModelBounds at these operating points. SMC's loop gain
    depends on the state, so one operating point is not enough.
    """
    ctl = make_controller(law, 1.0 / rate, **gains)
    points = [(REST_AT_START, _REFERENCE(0.0))]
    for t in CHECK_TIMES:
        ref = _REFERENCE(t)
        points.append(((ref.q[0], ref.q_dot[0], ref.q[1], ref.q_dot[1]), ref))
    worst, seen = 0.0, set()
    for x, ref in points:
        # A loop already checked (most laws' loops do not depend on the state) is skipped.
        key = repr([(j.A.tolist(), j.B.tolist(), j.C.tolist(), j.D.tolist(), j.gain_range)
                    for j in ctl.loop_model(x, ref)])
        if key not in seen:
            seen.add(key)
            radius = check_loop(ctl, x, ref, 1.0 / rate, delay_steps).robust_spectral_radius
            worst = max(worst, radius)
    return worst


def run_costs(metrics: Mapping[str, np.ndarray], failed: np.ndarray) -> np.ndarray:
    """Each run's share of the objective: normalised steady RMS errors, FAILURE_COST if failed."""
    cost = (metrics['rms_error_steady_phi'] / ERROR_SCALES[0]
            + metrics['rms_error_steady_ell'] / ERROR_SCALES[1])
    return np.where(failed | ~np.isfinite(cost), FAILURE_COST, cost)


def stack_gains(gain_sets: Sequence[Mapping[str, Any]], per: int) -> dict[str, Any]:
    """
    Gains of a batch that runs each gain set on per consecutive runs.

    A float gain that differs between the sets becomes a per-run array; any other gain must be
    the same in every set (lists and flags cannot vary within a batch).
    """
    gains = {}
    for name, value in gain_sets[0].items():
        if all(g[name] == value for g in gain_sets):
            gains[name] = value
        elif isinstance(value, float):
            gains[name] = np.repeat([float(g[name]) for g in gain_sets], per)
        else:
            msg = f'gain {name} must be the same in every gain set of a batch'
            raise ValueError(msg)
    return gains


@dataclass
class Evaluation:
    """Costs of candidates and what decided them, one entry (or row) per candidate."""

    cost: np.ndarray
    objective: np.ndarray
    radius: np.ndarray
    variation_ratio: np.ndarray
    peak_input: np.ndarray
    true_failure: list = field(default_factory=list)

    @classmethod
    def concatenate(cls, parts: Sequence[Evaluation]) -> Evaluation:
        return cls(*(np.concatenate([getattr(p, n) for p in parts])
                     for n in ('cost', 'objective', 'radius', 'variation_ratio', 'peak_input')),
                   [f for p in parts for f in p.true_failure])

    def row(self, i: int) -> dict[str, Any]:
        """Candidate i's numbers for a report."""
        return {'cost': float(self.cost[i]), 'objective': float(self.objective[i]),
                'robust_spectral_radius': float(self.radius[i]),
                'variation_ratio': [float(v) for v in self.variation_ratio[i]],
                'peak_input_steady': [float(v) for v in self.peak_input[i]],
                'true_plant_failure': self.true_failure[i]}


def evaluate(problem: TuningProblem, law: str, candidates: Sequence[Mapping[str, Any]]
             ) -> Evaluation:
    """
    Cost every candidate (a full gain set) of one law; the robust ones in one batch.

    The batch holds, per robustly stable candidate, the training arms and then the true arm,
    with the candidate's gains as per-run arrays, so each run is simulate with those gains.
    """
    count = len(candidates)
    radius = np.array([problem.radius(law, g) for g in candidates])
    cost = UNSTABLE + (radius - min(1.0, 1.0 - problem.margin))
    objective = np.full(count, np.nan)
    ratio = np.full((count, 2), np.nan)
    peak = np.full((count, 2), np.nan)
    failures: list = [None] * count
    stable = np.flatnonzero(problem.robust(radius))
    if len(stable):
        per = problem.plants + 1
        plants = {c: np.tile(np.append(problem.train[c], getattr(TRUE_PARAMETERS, c)),
                             len(stable)) for c in COEFFICIENTS}
        result = simulate_batch(training_run(
            law, stack_gains([candidates[i] for i in stable], per), plants, problem.rate))
        runs = run_costs(result.metrics, result.failed).reshape(len(stable), per)
        objective[stable] = runs[:, :-1].mean(axis=1)
        true = np.arange(len(stable)) * per + per - 1
        ideal = np.array(problem.ideal_variation)
        for joint, name in enumerate(('phi', 'ell')):
            ratio[stable, joint] = result.metrics[f'chattering_steady_{name}'][true] / ideal[joint]
            peak[stable, joint] = result.metrics[f'max_input_steady_{name}'][true]
        violation = np.maximum(ratio[stable] / problem.variation_factor - 1.0, 0.0).sum(axis=1)
        if problem.effort_limits is not None:
            limits = np.array(problem.effort_limits)
            violation = violation + np.maximum(peak[stable] / limits - 1.0, 0.0).sum(axis=1)
        true_failed = result.failed[true]
        for k, i in enumerate(stable):
            failures[i] = result.failure[true[k]]
        violation = np.where(true_failed | ~np.isfinite(violation), FAILURE_COST, violation)
        cost[stable] = np.where(violation > 0.0, INFEASIBLE + violation, objective[stable])
    return Evaluation(cost, objective, radius, ratio, peak, failures)


def _stats(values: np.ndarray) -> dict[str, float | None]:
    values = values[np.isfinite(values)]
    if not len(values):
        return {'median': None, 'p2.5': None, 'p95': None, 'p97.5': None}
    lo, med, p95, hi = np.percentile(values, [2.5, 50.0, 95.0, 97.5])
    return {'median': float(med), 'p2.5': float(lo), 'p95': float(p95), 'p97.5': float(hi)}


#: The metrics a test-set summary reports, with the sweep's steady metrics.
SUMMARY_METRICS = ('rms_error_steady_phi', 'rms_error_steady_ell', 'rms_input_steady_phi',
                   'rms_input_steady_ell', 'chattering_steady_phi', 'chattering_steady_ell')


def summarize_test_set(metrics: Mapping[str, np.ndarray], failed: np.ndarray,
                       success: Mapping[str, float] | None = None) -> dict[str, Any]:
    """
    Summarise a law over a set of arms: median, p95 and 95 % interval of costs and metrics.

    Failed runs count in the cost (FAILURE_COST) and in the failures, not in the metrics; a run
    succeeds if it did not fail and meets the sweep's bounds (TRACKS_WELL by default).
    """
    failed = np.asarray(failed, dtype=bool)
    success = dict(success or {'rms_error_steady_phi': TRACKS_WELL[0],
                               'rms_error_steady_ell': TRACKS_WELL[1]})
    ok = ~failed
    for name, bound in success.items():
        ok &= np.asarray(metrics[name] <= bound)
    cost = run_costs(metrics, failed)
    alive = ~failed
    return {'plants': int(len(failed)), 'failures': int(failed.sum()),
            'success_rate': float(ok.mean()), 'success': success,
            'median': float(np.median(cost)), 'p95': float(np.percentile(cost, 95.0)),
            'interval95': [float(v) for v in np.percentile(cost, [2.5, 97.5])],
            'metrics': {m: _stats(np.asarray(metrics[m])[alive]) for m in SUMMARY_METRICS}}
