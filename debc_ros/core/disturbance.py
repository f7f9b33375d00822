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

"""External disturbances d = [d1, d2] (rad/s^2, m/s^2) entering the brackets of (28)-(29)."""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Callable


@dataclass(frozen=True)
class Sinusoid:
    """amplitude * sin(2 pi frequency t + phase); frequency in Hz, phase in rad."""

    amplitude: float
    frequency: float
    phase: float = 0.0


@dataclass(frozen=True)
class AxisDisturbance:
    """Sum of sinusoids, a constant and a step of height step from step_time on."""

    sinusoids: tuple[Sinusoid, ...] = ()
    constant: float = 0.0
    step: float = 0.0
    step_time: float = 0.0

    def __call__(self, t: float) -> float:
        value = self.constant
        if self.step and t >= self.step_time:
            value += self.step
        for s in self.sinusoids:
            value += s.amplitude * math.sin(2.0 * math.pi * s.frequency * t + s.phase)
        return value


@dataclass(frozen=True)
class Disturbance:
    """Both axes; callable as d(t) -> (d1, d2) for the plant."""

    phi: AxisDisturbance = field(default_factory=AxisDisturbance)
    ell: AxisDisturbance = field(default_factory=AxisDisturbance)

    def __call__(self, t: float) -> tuple[float, float]:
        return self.phi(t), self.ell(t)

    @property
    def bound(self) -> tuple[float, float]:
        """Upper bound of |d| per axis, used by robust designs that are told the case."""
        return tuple(abs(a.constant) + abs(a.step) + sum(abs(s.amplitude) for s in a.sinusoids)
                     for a in (self.phi, self.ell))

    def scaled(self, scale: float) -> Disturbance:
        """
        Give this shape with every amplitude, constant and step times scale.

        The plant node's custom case takes it; it equals ScaledDisturbance to rounding.
        """
        def axis(a: AxisDisturbance) -> AxisDisturbance:
            return AxisDisturbance(tuple(Sinusoid(scale * s.amplitude, s.frequency, s.phase)
                                         for s in a.sinusoids),
                                   scale * a.constant, scale * a.step, a.step_time)
        return Disturbance(axis(self.phi), axis(self.ell))


@dataclass(frozen=True)
class ScaledDisturbance:
    """A disturbance's shape at another level: scale * base(t), as a sweep varies it."""

    base: Callable[[float], tuple[float, float]]
    scale: float

    def __call__(self, t: float) -> tuple[float, float]:
        d1, d2 = self.base(t)
        return self.scale * d1, self.scale * d2

    @property
    def bound(self) -> tuple[float, float]:
        return tuple(abs(self.scale) * b for b in self.base.bound)


# Section 5: "20 sin(pi t) + 25 sin(2 pi t) acts on both axes".
_PAPER_AXIS = AxisDisturbance(sinusoids=(Sinusoid(20.0, 0.5), Sinusoid(25.0, 1.0)))
CASES = {
    'nominal': Disturbance(),
    'disturbed': Disturbance(phi=_PAPER_AXIS, ell=_PAPER_AXIS),
}


def disturbance_case(name: str) -> Disturbance:
    try:
        return CASES[name]
    except KeyError:
        msg = f'unknown disturbance case {name!r}; known: {", ".join(sorted(CASES))}'
        raise ValueError(msg) from None


def disturbance_from_lists(amplitudes: list[float], frequencies: list[float],
                           phases: list[float], constant: float = 0.0, step: float = 0.0,
                           step_time: float = 0.0) -> AxisDisturbance:
    """Build one axis from parallel lists, the shape ROS parameters arrive in."""
    if not (len(amplitudes) == len(frequencies) and len(phases) in (0, len(amplitudes))):
        msg = (f'disturbance lists differ in length: {len(amplitudes)} amplitudes, '
               f'{len(frequencies)} frequencies, {len(phases)} phases')
        raise ValueError(msg)
    phases = phases or [0.0] * len(amplitudes)
    values = [*amplitudes, *frequencies, *phases, constant, step, step_time]
    if not all(math.isfinite(v) for v in values):
        msg = 'disturbance parameters must be finite'
        raise ValueError(msg)
    return AxisDisturbance(tuple(Sinusoid(a, f, p) for a, f, p in
                                 zip(amplitudes, frequencies, phases)), constant, step, step_time)
