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
A law's tuning knobs, declared with the law (its ``search_space``) and searched by ``tune``.

A knob is one search variable in its unit; ``to_gains`` turns knob values into the law's gains,
which overlay the law's default preset (bound when the law's class is created).
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any, Callable, Mapping, Sequence

__all__ = ['Knob', 'POLE_RANGE', 'SearchSpace', 'double_pole']

#: rad/s: tracking double-pole range of the laws built on a PD loop.
POLE_RANGE = (4.0, 400.0)


@dataclass(frozen=True)
class Knob:
    """One search variable in its unit; searched in log10 when its range spans decades."""

    name: str
    low: float
    high: float
    unit: str
    log: bool = True

    @property
    def bounds(self) -> tuple[float, float]:
        """Range of the optimiser's coordinate: log10 of the value, or the value."""
        if self.log:
            return math.log10(self.low), math.log10(self.high)
        return self.low, self.high

    def value(self, coordinate: float) -> float:
        return 10.0 ** float(coordinate) if self.log else float(coordinate)

    def coordinate(self, value: float) -> float:
        return math.log10(value) if self.log else float(value)


@dataclass(frozen=True)
class SearchSpace:
    """
    A law's knobs, how they set its gains, and the knob values of its default preset.

    ``law`` and ``base`` (every gain of the default preset) are filled in when the law's class
    is created; a law module leaves them out.
    """

    knobs: tuple[Knob, ...]
    to_gains: Callable[[Mapping[str, float]], dict[str, float]]
    preset_point: Mapping[str, float]
    why: str
    law: str = ''
    base: Mapping[str, Any] = field(default_factory=dict)

    @property
    def bounds(self) -> list[tuple[float, float]]:
        return [k.bounds for k in self.knobs]

    def values(self, coordinates: Sequence[float]) -> dict[str, float]:
        """Knob values of one point of the optimiser's coordinates."""
        return {k.name: k.value(c) for k, c in zip(self.knobs, coordinates)}

    def coordinates(self, values: Mapping[str, float]) -> list[float]:
        return [k.coordinate(values[k.name]) for k in self.knobs]

    def gains(self, values: Mapping[str, float]) -> dict[str, Any]:
        """Every ParamSpec of the law: its default preset, overlaid with what the knobs set."""
        return {**self.base, **self.to_gains(values)}


def double_pole(w_phi: float, w_ell: float) -> dict[str, float]:
    """PD gains with a double pole at -w per joint (rad/s), as the DEBC preset is built."""
    return {'k1': 2.0 * w_phi, 'k2': w_phi * w_phi, 'k3': 2.0 * w_ell, 'k4': w_ell * w_ell}
