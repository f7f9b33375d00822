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
N closed loops of ``simulate`` at once: every state, input and coefficient an array of shape (N,).

A robustness study runs one law on thousands of arms. Stepping them one by one in Python costs
the interpreter's overhead per run and step; stepping them together costs it once per step. The
laws (``Controller.step``) and the plant (``rk4_kernel``) are the very functions ``simulate`` and
the nodes run, called with ``ops=ARRAY``, so run i of a batch is ``simulate`` of run i: same
timing (see debc_ros.core.simulator), same operations in the same order.

Per run: the six plant coefficients (mass and gravity are shared), the disturbance (one of a few
shapes times a per-run scale), the law's numeric gains (a tuner evaluates many candidates in one
batch), and rate, delay_steps, substeps and duration (runs with equal values are stepped
together). A run whose command turns non-finite or whose plant leaves the
model's domain stops there, as in ``simulate``, with the same message and its time; the others go
on. One PlantLimits holds for every run of a batch: the applied input saturates and the end stops
act as in ``simulate(limits=...)``, and the law is told the same limits. Metrics are accumulated
while stepping (nothing of shape (N, steps) is kept unless ``record=True``) and equal
``compute_metrics`` of the recorded series up to summation order.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
import math
from typing import Any, Mapping, Sequence

from debc_ros.core.controllers import make_controller
from debc_ros.core.disturbance import disturbance_case, ScaledDisturbance
from debc_ros.core.metrics import JOINTS, TrackingMetrics
from debc_ros.core.model import ArmParameters, MAX_LENGTH, MAX_RATE, NOMINAL_PARAMETERS
from debc_ros.core.model import PlantLimits, PlantStateError, rk4_kernel, rk4_step
from debc_ros.core.model import TRUE_PARAMETERS, UNLIMITED
from debc_ros.core.ops import ARRAY
from debc_ros.core.reference import SinusoidReference
from debc_ros.core.run import REST_AT_START, Run
import numpy as np

__all__ = ['ArmBatch', 'BatchResult', 'COEFFICIENTS', 'METRIC_NAMES', 'RunRecord',
           'simulate_batch']

#: The plant coefficients that may differ between the runs of a batch.
COEFFICIENTS = ('alpha_m', 'alpha_s', 'alpha_f', 'k_m', 'k_s', 'k_f')
#: Names of TrackingMetrics.as_dict(), the simulator's metric names.
METRIC_NAMES = tuple(TrackingMetrics(0.0, 0.0, 0, *([(0.0, 0.0)] * 10)).as_dict())
_PAIRS = tuple(f.name for f in fields(TrackingMetrics) if f.type.startswith('tuple'))


@dataclass(frozen=True)
class ArmBatch:
    """ArmParameters of N arms: the six coefficients are arrays of shape (N,)."""

    mass: float
    gravity: float
    alpha_m: np.ndarray
    alpha_s: np.ndarray
    alpha_f: np.ndarray
    k_m: np.ndarray
    k_s: np.ndarray
    k_f: np.ndarray

    @classmethod
    def build(cls, plants: Sequence[ArmParameters] | Mapping[str, Any] | None,
              size: int | None, base: ArmParameters = TRUE_PARAMETERS) -> ArmBatch:
        """From ArmParameters, or a mapping of coefficient -> number or (N,) array over base."""
        if plants is None:
            plants = {}
        if not isinstance(plants, Mapping):
            plants = list(plants)
            for name in ('mass', 'gravity'):
                if len({getattr(p, name) for p in plants}) > 1:
                    msg = f'the runs of a batch share {name}; got several values'
                    raise ValueError(msg)
            first = plants[0] if plants else base
            columns = {n: np.array([getattr(p, n) for p in plants], dtype=float)
                       for n in COEFFICIENTS}
            return cls(first.mass, first.gravity, **columns)
        unknown = sorted(set(plants) - set(COEFFICIENTS) - {'mass', 'gravity'})
        if unknown:
            msg = f'unknown plant field(s) {", ".join(unknown)}; known: {", ".join(COEFFICIENTS)}'
            raise ValueError(msg)
        mass = float(plants.get('mass', base.mass))
        gravity = float(plants.get('gravity', base.gravity))
        ArmParameters(mass=mass, gravity=gravity)
        n = size if size is not None else 1
        columns = {}
        for name in COEFFICIENTS:
            value = np.asarray(plants.get(name, getattr(base, name)), dtype=float)
            if value.ndim > 1 or (value.ndim == 1 and size is not None and len(value) != size):
                msg = f'plant {name} must be a number or have one value per run ({n})'
                raise ValueError(msg)
            columns[name] = value
        n = max([n] + [len(v) for v in columns.values() if v.ndim == 1])
        for name, value in columns.items():
            value = np.broadcast_to(value, (n,)).astype(float)
            positive = name in ('alpha_m', 'k_m')
            bad = ~np.isfinite(value) | (value <= 0.0 if positive else value < 0.0)
            if bad.any():
                msg = (f'arm parameter {name} must be finite and {"> 0" if positive else ">= 0"},'
                       f' got {value[bad][0]!r}')
                raise ValueError(msg)
            columns[name] = value
        return cls(mass, gravity, **columns)

    def __len__(self) -> int:
        return len(self.alpha_m)

    def take(self, index) -> ArmBatch:
        return ArmBatch(self.mass, self.gravity,
                        **{n: getattr(self, n)[index] for n in COEFFICIENTS})

    def arm(self, i: int) -> ArmParameters:
        """Return the ArmParameters of run i, to re-run it with ``simulate(plant=...)``."""
        return ArmParameters(mass=self.mass, gravity=self.gravity,
                             **{n: float(getattr(self, n)[i]) for n in COEFFICIENTS})


@dataclass
class RunRecord:
    """One run's series, as SimResult holds them (``record=True`` only)."""

    t: np.ndarray
    x: np.ndarray
    q_d: np.ndarray
    u: np.ndarray
    diagnostics: np.ndarray


@dataclass
class BatchResult:
    """
    Run i of the batch: settings[...][i], failure[i], failure_time[i], metrics[...][i].

    metrics maps every name of TrackingMetrics.as_dict() to an (N,) array, NaN for a run that
    recorded fewer than two samples. A failed run's metrics cover the samples before its failure,
    as simulate's do.
    """

    controller: str
    preset: str
    diagnostic_labels: tuple[str, ...]
    plants: ArmBatch
    settings: dict[str, np.ndarray]
    failure: list[str | None]
    failure_time: np.ndarray
    samples: np.ndarray
    metrics: dict[str, np.ndarray]
    records: list[RunRecord] | None = None
    cases: list[Any] = field(default_factory=list)
    #: The batch as one Run: ``run.member(i)`` is run i, for ``simulate``.
    run: Run | None = None

    def __len__(self) -> int:
        return len(self.failure)

    @property
    def failed(self) -> np.ndarray:
        return np.array([f is not None for f in self.failure])

    def metrics_of(self, i: int) -> TrackingMetrics | None:
        """Run i's metrics as simulate would return them."""
        m = {name: self.metrics[name][i] for name in METRIC_NAMES}
        if not math.isfinite(m['duration']):
            return None
        pairs = {name: (float(m[f'{name}_{JOINTS[0]}']), float(m[f'{name}_{JOINTS[1]}']))
                 for name in _PAIRS}
        return TrackingMetrics(float(m['duration']), float(m['transient']), int(m['samples']),
                               **pairs)


class _StageCheck:
    """The batch form of rk4_step's intermediate check: which runs met ell <= 0."""

    def __init__(self) -> None:
        self.bad = None

    def __call__(self, phi, phi_dot, ell, ell_dot, t: float) -> None:
        low = ell <= 0.0
        self.bad = low if self.bad is None else np.logical_or(self.bad, low, out=self.bad)


def _outside(x: tuple) -> np.ndarray:
    """Mark the runs whose state check_state refuses: non-finite, ell <= 0 or diverged."""
    phi, phi_dot, ell, ell_dot = x
    ok = ell > 0.0
    ok &= ell <= MAX_LENGTH
    ok &= np.abs(phi_dot) <= MAX_RATE
    ok &= np.abs(ell_dot) <= MAX_RATE
    ok &= np.isfinite(phi)
    return ~ok


class _Disturbance:
    """d(t) of every run: shapes[index[i]](t) * scale[i]; numbers when all runs share one."""

    def __init__(self, shapes: list, index: np.ndarray, scale: np.ndarray) -> None:
        self.shapes, self.index, self.scale = shapes, index, scale
        self.shared = len(shapes) == 1 and bool(np.all(scale == 1.0))

    def take(self, keep) -> _Disturbance:
        return _Disturbance(self.shapes, self.index[keep], self.scale[keep])

    def run(self, i: int):
        return ScaledDisturbance(self.shapes[self.index[i]], float(self.scale[i]))

    def __call__(self, t: float):
        if self.shared:
            return self.shapes[0](t)
        if len(self.shapes) == 1:
            d1, d2 = self.shapes[0](t)
            return self.scale * d1, self.scale * d2
        values = np.array([shape(t) for shape in self.shapes])
        return self.scale * values[self.index, 0], self.scale * values[self.index, 1]


class _Sums:
    """Running sums and maxima of compute_metrics, apart before and after the transient."""

    QUANTITIES = ('e2', 'emax', 'u2', 'umax', 'var')

    def __init__(self, n: int) -> None:
        self.parts = [{q: [np.full(n, -np.inf if q.endswith('max') else 0.0) for _ in JOINTS]
                       for q in self.QUANTITIES} for _ in range(2)]
        self.u_prev = None

    def take(self, keep) -> _Sums:
        """Return the sums of the runs selected by keep (a mask or positions)."""
        other = _Sums(0)
        other.parts = [{q: [a[keep] for a in part[q]] for q in self.QUANTITIES}
                       for part in self.parts]
        if self.u_prev is not None:
            other.u_prev = tuple(v[keep] if np.ndim(v) else v for v in self.u_prev)
        return other

    def add(self, errors: tuple, inputs: tuple, sample_steady: bool, pair_steady: bool) -> None:
        s, p = self.parts[sample_steady], self.parts[pair_steady]
        for j in range(2):
            e, u = errors[j], inputs[j]
            s['e2'][j] += e * e
            np.maximum(s['emax'][j], np.abs(e), out=s['emax'][j])
            s['u2'][j] += u * u
            np.maximum(s['umax'][j], np.abs(u), out=s['umax'][j])
            if self.u_prev is not None:
                p['var'][j] += np.abs(u - self.u_prev[j])
        self.u_prev = inputs

    def metrics(self, samples: np.ndarray, k_steady: int, period: float,
                transient: float) -> dict[str, np.ndarray]:
        """Return TrackingMetrics' values for runs that recorded `samples` samples each."""
        pre, st = self.parts
        n = samples.astype(float)
        n_pre = np.minimum(samples, k_steady)
        n_st = samples - n_pre
        has_steady = n_st > 0
        t_last = (samples - 1) * period
        duration = t_last - 0.0
        steady_duration = np.where(has_steady, t_last - k_steady * period, duration)
        out = {'duration': duration, 'transient': np.full(len(n), float(transient)),
               'samples': n}
        with np.errstate(divide='ignore', invalid='ignore'):
            for j, joint in enumerate(JOINTS):
                e2 = pre['e2'][j] + st['e2'][j]
                u2 = pre['u2'][j] + st['u2'][j]
                var = pre['var'][j] + st['var'][j]
                st_e2 = np.where(has_steady, st['e2'][j], e2)
                st_u2 = np.where(has_steady, st['u2'][j], u2)
                st_var = np.where(has_steady, st['var'][j], var)
                st_n = np.where(has_steady, n_st, n)
                out[f'rms_error_{joint}'] = np.sqrt(e2 / n)
                out[f'max_error_{joint}'] = np.maximum(pre['emax'][j], st['emax'][j])
                out[f'rms_error_steady_{joint}'] = np.sqrt(st_e2 / st_n)
                out[f'max_error_steady_{joint}'] = np.where(has_steady, st['emax'][j],
                                                            out[f'max_error_{joint}'])
                out[f'rms_input_{joint}'] = np.sqrt(u2 / n)
                out[f'max_input_{joint}'] = np.maximum(pre['umax'][j], st['umax'][j])
                out[f'chattering_{joint}'] = np.where(duration > 0, var / duration, var)
                out[f'rms_input_steady_{joint}'] = np.sqrt(st_u2 / st_n)
                out[f'max_input_steady_{joint}'] = np.where(has_steady, st['umax'][j],
                                                            out[f'max_input_{joint}'])
                out[f'chattering_steady_{joint}'] = np.where(steady_duration > 0,
                                                             st_var / steady_duration, st_var)
        few = samples < 2
        for name in out:
            out[name] = np.where(few, np.nan, out[name])
        return {name: out[name] for name in METRIC_NAMES}


def _plants_of(plant: Any) -> Any:
    """simulate_batch's plants argument from a Run's plant field."""
    if isinstance(plant, ArmParameters):
        return {f.name: getattr(plant, f.name) for f in fields(ArmParameters)}
    return plant


def _take(tree, keep):
    """Index every per-run array of a nested tuple (NamedTuples stay NamedTuples)."""
    if isinstance(tree, np.ndarray) and tree.ndim:
        return tree[keep]
    if isinstance(tree, tuple):
        items = [_take(v, keep) for v in tree]
        return type(tree)._make(items) if hasattr(tree, '_fields') else tuple(items)
    if isinstance(tree, list):
        return [_take(v, keep) for v in tree]
    return tree


def _per_run(name: str, value: Any, n: int, kind=float) -> np.ndarray:
    array = np.asarray(value)
    if array.ndim == 0:
        return np.full(n, array, dtype=kind)
    if array.shape != (n,):
        msg = f'{name} must be a number or have one value per run ({n}), got shape {array.shape}'
        raise ValueError(msg)
    return array.astype(kind)


def _size(plants, size, *values) -> int:
    if size is not None:
        return int(size)
    if plants is not None and not isinstance(plants, Mapping):
        return len(plants)
    candidates = [np.ndim(v) and len(v) for v in values]
    if plants is not None:
        candidates += [np.ndim(v) and len(v) for v in plants.values()]
    return max([1] + [c for c in candidates if c])


def simulate_batch(controller: str | Run,
                   plants: Sequence[ArmParameters] | Mapping[str, Any] | None = None,
                   case: Any = 'disturbed', disturbance_scale: Any = 1.0,
                   duration: Any = 10.0, rate: Any = 1000.0, delay_steps: Any = 0,
                   substeps: Any = 1, preset: str | None = None, gains: dict | None = None,
                   x0: tuple[float, float, float, float] = REST_AT_START,
                   model: ArmParameters = NOMINAL_PARAMETERS,
                   reference: SinusoidReference | None = None, transient: float = 1.0,
                   size: int | None = None, record: bool = False,
                   limits: PlantLimits = UNLIMITED) -> BatchResult:
    """
    Run N closed loops of one law; run i equals ``simulate`` with run i's arguments.

    Give a Run (per-run arrays where runs differ; ``result.run.member(i)`` is run i) or a law
    name and the Run's fields as arguments:
    plants: ArmParameters per run, or a mapping coefficient -> number or (N,) array (the rest
    from TRUE_PARAMETERS). case: a case name or disturbance for all runs, or one per run.
    disturbance_scale, duration (s), rate (Hz), delay_steps and substeps: a number or (N,).
    gains: overrides of the preset; a float gain given as an (N,) numpy array is per run (run i
    uses gains[name][i]). limits: end stops and current limits of every arm, told to the law.
    """
    if isinstance(controller, Run):
        run = controller.twin()
        return simulate_batch(
            run.law, _plants_of(run.plant), run.case, run.disturbance_scale, run.duration,
            run.rate, run.delay_steps, run.substeps, run.preset, dict(run.gains), run.x0,
            run.model, run.reference, run.transient, size, record, run.limits)
    run = Run(controller, case, disturbance_scale, preset, dict(gains or {}),
              TRUE_PARAMETERS if plants is None else plants, model, limits,
              reference or SinusoidReference(), x0, rate, delay_steps, duration, substeps,
              transient)
    if case is None or isinstance(case, str) or callable(case):
        cases_in = None
    else:
        cases_in = list(case)
    gains = dict(gains or {})
    per_run = {name: np.asarray(v) for name, v in gains.items() if isinstance(v, np.ndarray)}
    n = _size(plants, size, disturbance_scale, duration, rate, delay_steps, substeps,
              cases_in if cases_in is not None else 0, *per_run.values())
    for name, v in per_run.items():
        if v.shape != (n,):
            msg = f'gain {name} per run must have one value per run ({n}), got shape {v.shape}'
            raise ValueError(msg)
    arms = ArmBatch.build(plants, n)
    if len(arms) != n:
        msg = f'got {len(arms)} plants for {n} runs'
        raise ValueError(msg)
    shapes, index = _shapes(case, cases_in, n)
    settings = _settings(n, rate=rate, duration=duration, delay_steps=delay_steps,
                         substeps=substeps, disturbance_scale=disturbance_scale)
    # Build once up front so that a bad name, preset or gain fails before any stepping.
    probe = make_controller(controller, 1.0 / float(settings['rate'][0]), preset, model,
                            limits, **(gains or {}))
    preset = preset or probe.default_preset
    disturbance = _Disturbance(shapes, index, settings['disturbance_scale'])
    reference = reference or SinusoidReference()
    result = BatchResult(probe.name, preset, tuple(probe.diagnostic_labels), arms, settings,
                         [None] * n, np.full(n, np.nan), np.zeros(n, dtype=int),
                         {name: np.full(n, np.nan) for name in METRIC_NAMES},
                         [None] * n if record else None, shapes, run)
    keys = np.stack([settings['rate'], settings['duration'], settings['delay_steps'],
                     settings['substeps']], axis=1)
    for key in np.unique(keys, axis=0):
        members = np.flatnonzero(np.all(keys == key, axis=1))
        rate_g, duration_g = float(key[0]), float(key[1])
        group_gains = {name: v[members] for name, v in per_run.items()}
        ctl = make_controller(controller, 1.0 / rate_g, preset, model, limits,
                              **{**gains, **group_gains})
        _Group(ctl, members, arms.take(members), disturbance.take(members), rate_g,
               duration_g, int(key[2]), int(key[3]), x0, reference, transient, result,
               limits, group_gains).run()
    return result


def _shapes(case: Any, cases_in: list | None, n: int) -> tuple[list, np.ndarray]:
    """Give the distinct disturbance shapes of a batch and each run's index into them."""
    shapes, index = [], np.zeros(n, dtype=int)
    seen: dict = {}
    for i, c in enumerate(cases_in if cases_in is not None else [case]):
        shape = disturbance_case(c) if isinstance(c, str) else c
        key = shape if getattr(shape, '__hash__', None) else id(shape)
        if key not in seen:
            seen[key] = len(shapes)
            shapes.append(shape)
        if cases_in is not None:
            index[i] = seen[key]
    if cases_in is not None and len(cases_in) != n:
        msg = f'got {len(cases_in)} cases for {n} runs'
        raise ValueError(msg)
    return shapes, index


def _settings(n: int, **values: Any) -> dict[str, np.ndarray]:
    """Give the per-run settings as (n,) arrays, checked."""
    settings = {name: _per_run(name, value, n, int if name in ('delay_steps', 'substeps')
                               else float) for name, value in values.items()}
    for name in ('rate', 'duration'):
        if not np.all(settings[name] > 0.0) or not np.all(np.isfinite(settings[name])):
            msg = f'{name} must be finite and > 0'
            raise ValueError(msg)
    if np.any(settings['delay_steps'] < 0) or np.any(settings['substeps'] < 1):
        msg = 'delay_steps must be >= 0 and substeps >= 1'
        raise ValueError(msg)
    if not np.all(np.isfinite(settings['disturbance_scale'])):
        msg = 'disturbance_scale must be finite'
        raise ValueError(msg)
    return settings


class _Group:
    """The runs of a batch that share rate, duration, delay and substeps, stepped together."""

    def __init__(self, ctl, members: np.ndarray, plant: ArmBatch, disturbance: _Disturbance,
                 rate: float, duration: float, delay_steps: int, substeps: int, x0: tuple,
                 reference, transient: float, result: BatchResult,
                 limits: PlantLimits = UNLIMITED, per_run: dict | None = None) -> None:
        self.ctl, self.members, self.plant, self.disturbance = ctl, members, plant, disturbance
        self.delay_steps, self.substeps, self.reference = delay_steps, substeps, reference
        self.transient, self.result, self.limits = transient, result, limits
        self.limited = limits != UNLIMITED
        self.period = 1.0 / rate
        self.n_steps = int(round(duration * rate))
        self.h = self.period / substeps
        size = len(members)
        self.active = np.arange(size)
        self.x = tuple(np.full(size, float(v)) for v in x0)
        self.state = ctl.restart(ctl.initial_state(), self.x, reference(0.0), None, ARRAY)
        self.pending: list = [(0.0, 0.0)] * delay_steps
        self.sums = _Sums(size)
        self.samples = np.zeros(size, dtype=int)
        threshold = 0.0 + transient
        self.k_steady = next((k for k in range(self.n_steps + 1)
                              if k * self.period >= threshold), self.n_steps + 1)
        self.metrics_parts: list[tuple[np.ndarray, dict]] = []
        self.per_run = dict(per_run or {})
        self.rec = None
        if result.records is not None:
            n_diag, steps = len(ctl.diagnostic_labels), self.n_steps + 1
            self.rec = {'x': np.full((size, steps, 4), np.nan),
                        'q_d': np.full((size, steps, 2), np.nan),
                        'u': np.full((size, steps, 2), np.nan),
                        'd': np.full((size, steps, n_diag), np.nan)}

    def retire(self, positions: np.ndarray, count: int, messages: list[str], tk: float) -> None:
        for p, message in zip(positions, messages):
            i = self.members[self.active[p]]
            self.result.failure[i] = message
            self.result.failure_time[i] = tk
        self.samples[self.active[positions]] = count

    def finish(self, positions: np.ndarray) -> None:
        idx = self.active[positions]
        self.metrics_parts.append((idx, self.sums.take(positions).metrics(
            self.samples[idx], self.k_steady, self.period, self.transient)))

    def compact(self, keep: np.ndarray) -> None:
        """Go on with the kept runs only; the others' metrics are final."""
        self.finish(np.flatnonzero(~keep))
        if self.per_run:
            self.per_run = {name: v[keep] for name, v in self.per_run.items()}
            self.ctl.set_gains(**self.per_run)
        self.active = self.active[keep]
        self.x = _take(self.x, keep)
        self.state = _take(self.state, keep)
        self.pending = _take(self.pending, keep)
        self.plant = self.plant.take(keep)
        self.disturbance = self.disturbance.take(keep)
        self.sums = self.sums.take(keep)

    def command(self, k: int, tk: float, ref):
        """Give the law's output at t_k, runs with a non-finite one retired (None: none left)."""
        out = self.ctl.step(self.state, tk, self.x, ref, ARRAY)
        finite = np.isfinite(out.u1) & np.isfinite(out.u2)
        if not finite.all():
            finite = np.broadcast_to(finite, (len(self.active),))
            bad = np.flatnonzero(~finite)
            u1b, u2b = (np.broadcast_to(u, (len(self.active),)) for u in (out.u1, out.u2))
            self.retire(bad, k, [f'{self.ctl.name} produced a non-finite input '
                                 f'{(float(u1b[p]), float(u2b[p]))} at t={tk:.6f} s'
                                 for p in bad], tk)
            out = _take(out, finite)
            self.compact(finite)
            if not len(self.active):
                return None
        return out

    def record(self, k: int, ref, u1, u2, diagnostics) -> None:
        rec, at = self.rec, self.active
        rec['x'][at, k] = np.stack(self.x, axis=1)
        rec['q_d'][at, k] = ref.q
        rec['u'][at, k, 0], rec['u'][at, k, 1] = u1, u2
        for c, value in enumerate(diagnostics):
            rec['d'][at, k, c] = value

    def integrate(self, k: int, tk: float, u1, u2) -> bool:
        """Step the plant over [t_k, t_k+1); retire the runs that failed; False if none left."""
        x_start = x = self.x
        failed = None
        for j in range(self.substeps):
            check = _StageCheck()
            x = rk4_kernel(self.plant, x, u1, u2, tk + j * self.h, self.h, self.disturbance,
                           ARRAY, check)
            bad = _outside(x)
            if check.bad is not None:
                bad |= check.bad
            failed = bad if failed is None else (failed | bad)
            if self.limited:
                x = _stop(self.limits, x)
        self.x = x
        if failed.any():
            positions = np.flatnonzero(failed)
            self.retire(positions, k + 1,
                        [_plant_message(self.plant, self.disturbance, x_start, u1, u2, p, tk,
                                        self.h, self.substeps, self.limits)
                         for p in positions], tk)
            self.compact(~failed)
        return bool(len(self.active))

    def run(self) -> None:
        with np.errstate(all='ignore'):
            for k in range(self.n_steps + 1):
                tk = k * self.period
                ref = self.reference(tk)
                out = self.command(k, tk, ref)
                if out is None:
                    break
                self.state = out.state
                if self.delay_steps:
                    self.pending.append((out.u1, out.u2))
                    u1, u2 = self.pending.pop(0)
                else:
                    u1, u2 = out.u1, out.u2
                if self.limited:
                    u1, u2 = self.limits.saturate(u1, u2, ARRAY)
                x = self.x
                self.sums.add((x[0] - ref.q[0], x[2] - ref.q[1]), (u1, u2), k >= self.k_steady,
                              k > self.k_steady)
                if self.rec is not None:
                    self.record(k, ref, u1, u2, out.diagnostics)
                if k == self.n_steps:
                    self.samples[self.active] = k + 1
                    break
                if not self.integrate(k, tk, u1, u2):
                    break
        if len(self.active):
            self.finish(np.arange(len(self.active)))
        self.store()

    def store(self) -> None:
        result, members = self.result, self.members
        for idx, part in self.metrics_parts:
            for name, values in part.items():
                result.metrics[name][members[idx]] = values
        result.samples[members] = self.samples
        if self.rec is not None:
            for p, i in enumerate(members):
                m = self.samples[p]
                t = np.arange(m) * self.period
                result.records[i] = RunRecord(t, self.rec['x'][p, :m], self.rec['q_d'][p, :m],
                                              self.rec['u'][p, :m], self.rec['d'][p, :m])


def _stop(limits: PlantLimits, x: tuple) -> tuple:
    """PlantLimits.stop on arrays of runs: the same selection, elementwise."""
    if limits.ell is None:
        return x
    lo, hi = limits.ell
    phi, phi_dot, ell, ell_dot = x
    below, above = ell <= lo, ell >= hi
    ell_dot = np.where(below, np.maximum(ell_dot, 0.0),
                       np.where(above, np.minimum(ell_dot, 0.0), ell_dot))
    ell = np.where(below, lo, np.where(above, hi, ell))
    return phi, phi_dot, ell, ell_dot


def _plant_message(plant: ArmBatch, disturbance: _Disturbance, x_start: tuple, u1, u2,
                   p: int, tk: float, h: float, substeps: int,
                   limits: PlantLimits = UNLIMITED) -> str:
    """Replay run p's failed step with rk4_step for simulate's own message."""
    x = tuple(float(v[p]) for v in x_start)
    v1 = float(u1[p]) if np.ndim(u1) else float(u1)
    v2 = float(u2[p]) if np.ndim(u2) else float(u2)
    arm, dist = plant.arm(p), disturbance.run(p)
    try:
        for j in range(substeps):
            x = rk4_step(arm, x, v1, v2, tk + j * h, h, dist)
            if limits != UNLIMITED:
                x, _ = limits.stop(x)
    except PlantStateError as exc:
        return str(exc)
    return f'plant state left the model domain in the step from t={tk:.6f} s'
