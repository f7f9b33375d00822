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
Pieces for analysing a bag as it is read, in memory that does not grow with the run.

Each piece takes a series in consecutive slices and gives what the whole-run computation would:
:class:`Reorder` the sort by stamp with repeated stamps dropped, :class:`OnReference`
``np.interp`` at the samples' stamps inside the reference's range; :class:`Envelope` keeps a
series at display resolution and :class:`TrailingRms` the RMS over a trailing window. Stamps
are seconds; values are (n, width) arrays.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ['Envelope', 'HORIZON', 'OnReference', 'Reorder', 'TrailingRms']

#: Seconds of stamp disorder that streaming puts right: a sample that comes later than this
#: after a newer one is left out (and counted) instead of being sorted in.
HORIZON = 1.0


def _rows(values: np.ndarray, n: int) -> np.ndarray:
    values = np.asarray(values, dtype=float)
    return values.reshape(n, values.shape[-1] if values.ndim > 1 else -1)


class Reorder:
    """
    Samples released in stamp order, each stamp once: a whole-run stable sort and unique.

    A sample is held until one ``HORIZON`` s newer has been added; of equal stamps the first
    added stays.
    """

    def __init__(self, width: int, horizon: float = HORIZON) -> None:
        self.horizon = horizon
        self._stamps = np.zeros(0)
        self._values = np.zeros((0, width))
        self._newest = -math.inf
        self._released = -math.inf
        #: Samples left out: older than one already released.
        self.late = 0

    def add(self, stamps: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Add samples in arrival order; return the ones now released, in stamp order."""
        stamps = np.asarray(stamps, dtype=float).reshape(-1)
        if stamps.size:
            self._stamps = np.concatenate((self._stamps, stamps))
            self._values = np.concatenate((self._values, _rows(values, stamps.size)))
            self._newest = max(self._newest, float(np.max(stamps)))
        return self._release(self._newest - self.horizon)

    def flush(self) -> tuple[np.ndarray, np.ndarray]:
        """Release everything held (the end of the run)."""
        return self._release(math.inf)

    def _release(self, before: float) -> tuple[np.ndarray, np.ndarray]:
        order = np.argsort(self._stamps, kind='stable')
        stamps, values = self._stamps[order], self._values[order]
        n = int(np.searchsorted(stamps, before, side='left'))
        out, out_values = stamps[:n], values[:n]
        self._stamps, self._values = stamps[n:], values[n:]
        if n == 0:
            return out, out_values
        self.late += int((out < self._released).sum())
        keep = (out > self._released) & np.concatenate(([True], np.diff(out) > 0))
        out, out_values = out[keep], out_values[keep]
        if out.size:
            self._released = float(out[-1])
        return out, out_values


class OnReference:
    """
    Samples with a reference interpolated at their stamps, as ``np.interp`` over the whole run.

    Only samples inside the reference's stamp range are given (the others are counted in
    ``outside``); reference rows with non-finite values are not used. Both streams come in
    stamp order (from :class:`Reorder`); a sample waits until the reference has passed it.
    """

    def __init__(self, width: int, reference_width: int) -> None:
        self._t = np.zeros(0)
        self._values = np.zeros((0, width))
        self._ref_t = np.zeros(0)
        self._ref = np.zeros((0, reference_width))
        self._first: float | None = None
        self._decided = -math.inf
        #: Usable reference rows seen, and samples outside the reference's range.
        self.references = 0
        self.outside = 0

    def reference(self, stamps: np.ndarray, values: np.ndarray) -> None:
        values = _rows(values, len(stamps))
        ok = np.all(np.isfinite(values), axis=1)
        if ok.any():
            self._ref_t = np.concatenate((self._ref_t, np.asarray(stamps, dtype=float)[ok]))
            self._ref = np.concatenate((self._ref, values[ok]))
            self.references += int(ok.sum())
            if self._first is None:
                self._first = float(self._ref_t[0])

    def samples(self, stamps: np.ndarray, values: np.ndarray,
                final: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Add samples; return (stamps, values, reference at stamps) of those now decided."""
        stamps = np.asarray(stamps, dtype=float).reshape(-1)
        self._t = np.concatenate((self._t, stamps))
        self._values = np.concatenate((self._values, _rows(values, stamps.size)))
        empty = (np.zeros(0), self._values[:0], self._ref[:0])
        if self._first is None:
            if final:
                self.outside += self._t.size
                self._t, self._values = self._t[:0], self._values[:0]
            return empty
        before = int(np.searchsorted(self._t, self._first, side='left'))
        self.outside += before
        last = self._ref_t[-1]
        ready = int(np.searchsorted(self._t, last, side='right'))
        t, values = self._t[before:ready], self._values[before:ready]
        if final:
            self.outside += self._t.size - ready
            ready = self._t.size
        self._t, self._values = self._t[ready:], self._values[ready:]
        ref = np.column_stack([np.interp(t, self._ref_t, self._ref[:, j])
                               for j in range(self._ref.shape[1])]) if t.size else self._ref[:0]
        if t.size:
            self._decided = float(t[-1])
        # Later samples come after the last one decided: keep the reference from the last row
        # at or before it on.
        nxt = self._t[0] if self._t.size else self._decided
        keep = max(0, int(np.searchsorted(self._ref_t, nxt, side='right')) - 1)
        self._ref_t, self._ref = self._ref_t[keep:], self._ref[keep:]
        return t, values, ref


class TrailingRms:
    """The RMS of each column over the trailing window (s) ending at every sample."""

    def __init__(self, width: int, window: float) -> None:
        self.window = window
        self._t = np.zeros(0)
        self._squares = np.zeros((0, width))

    def add(self, t: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Return the RMS at each of these samples (t increasing across calls)."""
        t = np.asarray(t, dtype=float)
        carried = self._t.size
        times = np.concatenate((self._t, t))
        squares = np.concatenate((self._squares, _rows(values, t.size) ** 2))
        sums = np.concatenate((np.zeros((1, squares.shape[1])), np.cumsum(squares, axis=0)))
        end = np.arange(carried + 1, times.size + 1)
        start = np.searchsorted(times, t - self.window + 1e-12, side='left')
        rms = np.sqrt(np.maximum(sums[end] - sums[start], 0.0) / (end - start)[:, None])
        if times.size:
            keep = int(np.searchsorted(times, times[-1] - self.window + 1e-12, side='left'))
            self._t, self._squares = times[keep:], squares[keep:]
        return rms


class Envelope:
    """
    A series at display resolution.

    Every sample is kept while there are at most ``points``; past that, each of ``bins`` time
    bins keeps its lowest and highest value per column, at their own times, so that a line
    through them looks like the whole series and a spike of one sample stays visible. Bins
    double in width as the run grows.
    """

    def __init__(self, width: int, points: int = 20_000, bins: int = 2_000) -> None:
        self.width, self.points, self.bins = width, points, bins
        self._raw_t: list[np.ndarray] = []
        self._raw: list[np.ndarray] = []
        self._count = 0
        self._origin = 0.0
        self._bin_width = 0.0   # 0 while every sample is kept
        # Per column: bin index, and (time, value) of its lowest and highest sample.
        self._index: list[np.ndarray] = []
        self._low: list[tuple[np.ndarray, np.ndarray]] = []
        self._high: list[tuple[np.ndarray, np.ndarray]] = []

    def __len__(self) -> int:
        return self._count

    def add(self, t: np.ndarray, values: np.ndarray) -> None:
        """Add samples; t increases across calls."""
        t = np.asarray(t, dtype=float).reshape(-1)
        if t.size == 0:
            return
        values = _rows(values, t.size)
        self._count += t.size
        if not self._bin_width:
            self._raw_t.append(t)
            self._raw.append(values)
            if self._count <= self.points:
                return
            t, values = np.concatenate(self._raw_t), np.concatenate(self._raw)
            self._raw_t, self._raw = [], []
            self._origin = float(t[0])
            span = float(t[-1] - t[0])
            self._bin_width = span / (self.bins // 2) if span > 0 else 1.0
            self._index = [np.zeros(0, dtype=np.int64) for _ in range(self.width)]
            self._low = [(np.zeros(0), np.zeros(0)) for _ in range(self.width)]
            self._high = [(np.zeros(0), np.zeros(0)) for _ in range(self.width)]
        bin_of = np.floor((t - self._origin) / self._bin_width).astype(np.int64)
        for j in range(self.width):
            self._merge(j, bin_of, t, values[:, j])
        while self._index[0].size and self._index[0][-1] - self._index[0][0] >= self.bins:
            self._coarsen()

    def _merge(self, j: int, bin_of: np.ndarray, t: np.ndarray, v: np.ndarray) -> None:
        index, (t_low, v_low), (t_high, v_high) = self._index[j], self._low[j], self._high[j]
        if index.size and bin_of.size and index[-1] == bin_of[0]:
            # The last bin goes on in these samples: its extremes take part again.
            bin_of = np.concatenate(([index[-1]] * 2, bin_of))
            t = np.concatenate(([t_low[-1], t_high[-1]], t))
            v = np.concatenate(([v_low[-1], v_high[-1]], v))
            index, t_low, v_low, t_high, v_high = (a[:-1] for a in (index, t_low, v_low, t_high,
                                                                    v_high))
        new = _extremes(bin_of, t, v)
        self._index[j] = np.concatenate((index, new[0]))
        self._low[j] = (np.concatenate((t_low, new[1])), np.concatenate((v_low, new[2])))
        self._high[j] = (np.concatenate((t_high, new[3])), np.concatenate((v_high, new[4])))

    def _coarsen(self) -> None:
        self._bin_width *= 2.0
        for j in range(self.width):
            index, (t_low, v_low), (t_high, v_high) = self._index[j], self._low[j], self._high[j]
            both = np.concatenate((index, index)) // 2
            times = np.concatenate((t_low, t_high))
            values = np.concatenate((v_low, v_high))
            order = np.lexsort((times, both))
            new = _extremes(both[order], times[order], values[order])
            self._index[j], self._low[j], self._high[j] = new[0], new[1:3], new[3:5]

    def columns(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Return (t, values) per column, in time order, for plotting."""
        if not self._bin_width:
            t = np.concatenate(self._raw_t) if self._raw_t else np.zeros(0)
            values = np.concatenate(self._raw) if self._raw else np.zeros((0, self.width))
            return [(t, values[:, j]) for j in range(self.width)]
        out = []
        for j in range(self.width):
            (t_low, v_low), (t_high, v_high) = self._low[j], self._high[j]
            t = np.concatenate((t_low, t_high))
            v = np.concatenate((v_low, v_high))
            order = np.argsort(t, kind='stable')
            out.append((t[order], v[order]))
        return out


def _extremes(bin_of: np.ndarray, t: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per bin (bin_of non-decreasing): index, and time and value of its lowest and highest."""
    if bin_of.size == 0:
        empty = np.zeros(0)
        return np.zeros(0, dtype=np.int64), empty, empty, empty, empty
    starts = np.flatnonzero(np.concatenate(([True], np.diff(bin_of) != 0)))
    nan = np.isnan(v)
    low_order = np.lexsort((np.where(nan, np.inf, v), bin_of))
    high_order = np.lexsort((np.where(nan, -np.inf, v), bin_of))
    stops = np.concatenate((starts[1:], [bin_of.size])) - 1
    low, high = low_order[starts], high_order[stops]
    return bin_of[starts], t[low], v[low], t[high], v[high]
