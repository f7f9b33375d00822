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

"""Desired trajectories q_d(t) with analytic first and second derivatives."""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import NamedTuple


class ReferenceSample(NamedTuple):
    """q_d, q_d_dot, q_d_ddot, each (phi, ell) in rad, m and their time derivatives."""

    q: tuple[float, float]
    q_dot: tuple[float, float]
    q_ddot: tuple[float, float]

    def flat(self) -> tuple[float, ...]:
        """[phi_d, ell_d, phi_d_dot, ell_d_dot, phi_d_ddot, ell_d_ddot]: the wire order."""
        return (*self.q, *self.q_dot, *self.q_ddot)

    @classmethod
    def from_flat(cls, v) -> ReferenceSample:
        return cls((v[0], v[1]), (v[2], v[3]), (v[4], v[5]))


@dataclass(frozen=True)
class JointSinusoid:
    """offset + amplitude sin(2 pi frequency t + phase); frequency in Hz."""

    amplitude: float
    frequency: float
    offset: float
    phase: float = 0.0

    def __post_init__(self) -> None:
        if not all(math.isfinite(v) for v in (self.amplitude, self.frequency, self.offset,
                                              self.phase)):
            msg = f'reference parameters must be finite: {self}'
            raise ValueError(msg)
        if self.frequency < 0.0:
            msg = f'reference frequency must be >= 0 Hz, got {self.frequency}'
            raise ValueError(msg)

    def sample(self, t: float) -> tuple[float, float, float]:
        w = 2.0 * math.pi * self.frequency
        s, c = math.sin(w * t + self.phase), math.cos(w * t + self.phase)
        return (self.offset + self.amplitude * s, self.amplitude * w * c,
                -self.amplitude * w * w * s)


@dataclass(frozen=True)
class SinusoidReference:
    """Section 5: phi_d = pi/2 sin(2 pi t) + pi, ell_d = 0.2 sin(2 pi t) + 1."""

    phi: JointSinusoid = JointSinusoid(math.pi / 2.0, 1.0, math.pi)
    ell: JointSinusoid = JointSinusoid(0.2, 1.0, 1.0)

    def __post_init__(self) -> None:
        if self.ell.offset - abs(self.ell.amplitude) <= 0.0:
            msg = 'the length reference must stay > 0 m'
            raise ValueError(msg)

    def __call__(self, t: float) -> ReferenceSample:
        p, pd, pdd = self.phi.sample(t)
        e, ed, edd = self.ell.sample(t)
        return ReferenceSample((p, e), (pd, ed), (pdd, edd))
