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
Tracking and effort metrics from time series: the same code runs on simulations and bags.

Inputs are t (N,) in s and q, q_d, u (N, 2) in joint order (phi, ell): errors
are in rad and m, inputs in A, chattering (total variation of the input per second) in A/s.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

JOINTS = ('phi', 'ell')


@dataclass(frozen=True)
class TrackingMetrics:
    """Per-joint pairs (phi, ell); *_steady use only samples with t >= transient."""

    duration: float
    transient: float
    samples: int
    rms_error: tuple[float, float]
    max_error: tuple[float, float]
    rms_error_steady: tuple[float, float]
    max_error_steady: tuple[float, float]
    rms_input: tuple[float, float]
    max_input: tuple[float, float]
    chattering: tuple[float, float]
    rms_input_steady: tuple[float, float]
    max_input_steady: tuple[float, float]
    chattering_steady: tuple[float, float]

    def as_dict(self) -> dict:
        """Flatten to {'rms_error_phi': ..., 'duration': ...} for JSON and tables."""
        out = {}
        for key, value in asdict(self).items():
            if isinstance(value, tuple):
                for joint, v in zip(JOINTS, value):
                    out[f'{key}_{joint}'] = float(v)
            else:
                out[key] = value
        return out


class RunningSum:
    """
    Column sums taken in sample order, carried from piece to piece.

    A whole run's ``np.sum(values, axis=0)`` adds the rows one after another; so does this,
    starting each piece from the sum of the pieces before, so a run analysed in one piece and
    one streamed chunk by chunk give the same sums to the last bit.
    """

    def __init__(self, width: int) -> None:
        self._total = np.zeros((1, width))
        self._empty = True

    def add(self, values: np.ndarray) -> None:
        """Add the rows of values (n, width)."""
        values = np.asarray(values, dtype=float).reshape(-1, self._total.shape[1])
        if values.size == 0:
            return
        if self._empty:
            self._total = np.cumsum(values, axis=0)[-1:]
            self._empty = False
        else:
            self._total = np.cumsum(np.concatenate((self._total, values)), axis=0)[-1:]

    def result(self) -> np.ndarray:
        """Return the sums (0 for no rows)."""
        return self._total[0].copy()


class MetricsAccumulator:
    """
    :func:`compute_metrics` over a run given in pieces, in time order, in bounded memory.

    ``add`` takes consecutive slices of the run's arrays; ``result`` equals compute_metrics of
    the whole arrays exactly, since every sum is taken in sample order (RunningSum).
    """

    def __init__(self, transient: float = 1.0) -> None:
        self.transient = float(transient)
        self.samples = 0
        self._steady_count = 0
        self._t0 = self._t_last = self._t_steady = None
        self._last_u: np.ndarray | None = None
        self._last_steady = False
        # Over all samples, and over the steady ones (t >= t0 + transient).
        self._squares = {part: (RunningSum(2), RunningSum(2)) for part in ('all', 'steady')}
        self._variation = {part: RunningSum(2) for part in ('all', 'steady')}
        self._max = {part: [np.zeros(2), np.zeros(2)] for part in ('all', 'steady')}

    def add(self, t: np.ndarray, q: np.ndarray, q_d: np.ndarray, u: np.ndarray) -> None:
        """Add the next samples: t (n,) s, q, q_d, u (n, 2); all finite."""
        t = np.asarray(t, dtype=float).reshape(-1)
        q, q_d, u = (np.asarray(a, dtype=float).reshape(len(t), 2) for a in (q, q_d, u))
        if len(t) == 0:
            return
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(q_d)) and np.all(np.isfinite(u))):
            msg = 'metrics input contains non-finite values'
            raise ValueError(msg)
        if self._t0 is None:
            self._t0 = t[0]
        err = q - q_d
        steady = t >= self._t0 + self.transient
        if self._t_steady is None and steady.any():
            self._t_steady = t[np.argmax(steady)]
        # Steps between consecutive inputs, the first against the previous piece's last.
        previous = u[:1] if self._last_u is None else self._last_u[None, :]
        steps = np.abs(np.diff(np.concatenate((previous, u)), axis=0))
        steady_steps = steady & np.concatenate(([self._last_steady], steady[:-1]))
        if self._last_u is None:
            steady_steps[0] = False
        for part, rows, step_rows in (('all', slice(None), slice(None)),
                                      ('steady', steady, steady_steps)):
            errors, inputs = self._squares[part]
            errors.add(err[rows] ** 2)
            inputs.add(u[rows] ** 2)
            self._variation[part].add(steps[step_rows])
            peaks = self._max[part]
            if part == 'all' or rows.any():
                peaks[0] = np.maximum(peaks[0], np.max(np.abs(err[rows]), axis=0))
                peaks[1] = np.maximum(peaks[1], np.max(np.abs(u[rows]), axis=0))
        self.samples += len(t)
        self._steady_count += int(steady.sum())
        self._t_last = t[-1]
        self._last_u = u[-1]
        self._last_steady = bool(steady[-1])

    def result(self) -> TrackingMetrics:
        """Return the metrics of every sample added so far (at least 2)."""
        if self.samples < 2:
            msg = f'need at least 2 samples for metrics, got {self.samples}'
            raise ValueError(msg)
        duration = float(self._t_last - self._t0)
        # A run shorter than its transient is judged whole.
        part = 'steady' if self._t_steady is not None else 'all'
        n_steady = self._steady_count if part == 'steady' else self.samples
        steady_duration = float(self._t_last - (self._t_steady if part == 'steady'
                                                else self._t0))

        def rms(total: RunningSum, n: int) -> tuple[float, float]:
            return _pair(np.sqrt(total.result() / n))

        def per_second(total: RunningSum, seconds: float) -> tuple[float, float]:
            variation = total.result()
            return _pair(variation / seconds if seconds > 0 else variation)

        errors, inputs = self._squares['all']
        errors_steady, inputs_steady = self._squares[part]
        return TrackingMetrics(
            duration=duration,
            transient=self.transient,
            samples=self.samples,
            rms_error=rms(errors, self.samples),
            max_error=_pair(self._max['all'][0]),
            rms_error_steady=rms(errors_steady, n_steady),
            max_error_steady=_pair(self._max[part][0]),
            rms_input=rms(inputs, self.samples),
            max_input=_pair(self._max['all'][1]),
            chattering=per_second(self._variation['all'], duration),
            rms_input_steady=rms(inputs_steady, n_steady),
            max_input_steady=_pair(self._max[part][1]),
            chattering_steady=per_second(self._variation[part], steady_duration),
        )


def _pair(values: np.ndarray) -> tuple[float, float]:
    return float(values[0]), float(values[1])


def compute_metrics(t: np.ndarray, q: np.ndarray, q_d: np.ndarray, u: np.ndarray,
                    transient: float = 1.0) -> TrackingMetrics:
    """Compute RMS/max error overall and after transient s, RMS/max input, chattering."""
    t = np.asarray(t, dtype=float)
    if len(t) < 2:
        msg = f'need at least 2 samples for metrics, got {len(t)}'
        raise ValueError(msg)
    metrics = MetricsAccumulator(transient)
    metrics.add(t, q, q_d, u)
    return metrics.result()


def reacquisition_time(t: np.ndarray, q: np.ndarray, q_d: np.ndarray, after: float,
                       bound: tuple[float, float], hold: float = 0.5) -> float | None:
    """
    First time >= after (s) from which |q - q_d| stays within bound (rad, m) for hold s.

    None if tracking is not re-acquired in the samples given. t (N,), q and q_d (N, 2).
    """
    inside = np.all(np.abs(q - q_d) <= np.asarray(bound), axis=1) & (t >= after)
    start = None
    for k in range(t.size):
        if inside[k]:
            if start is None:
                start = t[k]
            if t[k] - start >= hold:
                return float(start)
        else:
            start = None
    return None
