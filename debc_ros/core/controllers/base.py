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
The controller interface every tracking law implements.

A controller is called once per sample period period (s) with the measured state
x = [phi, phi_dot, ell, ell_dot] and a ReferenceSample, returns (u1, u2) (A) and then
advances its own internal states by one period (forward in time, at its own rate). It never sees
the plant's true parameters: model-based laws get the nominal ArmParameters.

Each law is written once, as ``step(state, t, x, ref, ops) -> LawStep``: a function of its
internal state (a NamedTuple, returned anew rather than changed in place) in plain arithmetic and
the functions of ``ops``. ``update`` and ``reset`` run it on floats for the nodes and
``simulate``; ``debc_ros.core.batch`` runs the same ``step`` on arrays of shape (N,), one element
per closed loop, with a shared reference sample.

A law is told the drives' current limits (``limits``, a PlantLimits of which it reads
``effort``): the plant saturates the input, the law may command beyond the limit, and a law with
integral state uses the limit to keep that state from winding up (docs/derivation.md,
"Saturation and anti-windup"). With :data:`UNLIMITED` (the default) every law is the paper's.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, replace
from typing import Any, ClassVar, Iterator, Mapping, NamedTuple

from debc_ros.core.controllers import fair
from debc_ros.core.controllers.search import SearchSpace
from debc_ros.core.model import ArmParameters, NOMINAL_PARAMETERS, PlantLimits, UNLIMITED
from debc_ros.core.ops import Ops, SCALAR
from debc_ros.core.params import ParamSpec, validate_all
from debc_ros.core.reference import ReferenceSample
import numpy as np

State = tuple[float, float, float, float]


class NoState(NamedTuple):
    """The internal state of a static law: none."""


class LawStep(NamedTuple):
    """One sample of a law: inputs u1, u2 (A), the values of diagnostic_labels, next state."""

    u1: Any
    u2: Any
    diagnostics: tuple
    state: Any


@dataclass(frozen=True)
class JointLoop:
    """
    Linearised feedback of one joint for the sampled-data check.

    The controller is xc_dot = A xc + B y, u = C xc + D y with y = [e, e_dot] and
    the plant is e_ddot = g u for an input gain g in gain_range (the true gain in
    units of the controller's own output, over the stated uncertainty and the workspace).
    ``nominal_gain`` is the gain the controller's own model predicts here.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    gain_range: tuple[float, float]
    nominal_gain: float = 1.0


class Presets(Mapping):
    """
    A law's named gain sets, and its tuned presets (``fair``, ...) once a tune has covered it.

    The tune results are read when a tuned preset is first asked for, not at import, so a law a
    tune has not reached yet has no such preset instead of failing to load.
    """

    def __init__(self, law: str, fixed: Mapping[str, Mapping[str, Any]], tuned: bool) -> None:
        self._law, self._fixed, self._tuned = law, dict(fixed), tuned

    def _tuned_names(self) -> list[str]:
        if not self._tuned:
            return []
        return [name for name in fair.TUNED_PRESETS
                if name not in self._fixed and self._law in fair.tuned_laws(name)]

    def __getitem__(self, name: str) -> Mapping[str, Any]:
        if name in self._fixed:
            return self._fixed[name]
        if name in self._tuned_names():
            return fair.tuned_gains(self._law, name)
        raise KeyError(name)

    def __iter__(self) -> Iterator[str]:
        yield from self._fixed
        yield from self._tuned_names()

    def __len__(self) -> int:
        return len(self._fixed) + len(self._tuned_names())


class Controller(ABC):
    """
    Base of all tracking laws; see the module docstring for the calling convention.

    Everything the package needs to know of a law is declared here, with the law: its presets
    and the one it starts from, the gains a running node may not change, and the knobs ``tune``
    searches. A registered law (debc_ros.core.controllers.REGISTRY) is taken up by the nodes,
    the simulators, ``sweep``, ``tune`` and the studies without further edits.
    """

    name: ClassVar[str]
    diagnostic_labels: ClassVar[tuple[str, ...]]
    PARAMETERS: ClassVar[tuple[ParamSpec, ...]]
    PRESETS: ClassVar[Mapping[str, Mapping[str, Any]]] = {}
    #: The preset the law starts from unless told otherwise.
    default_preset: ClassVar[str]
    #: Gains fixed once a node has started: design choices the other gains do not re-derive.
    runtime_read_only: ClassVar[tuple[str, ...]] = ()
    #: What ``tune`` searches; None: the law is not tuned and has no ``fair`` preset.
    search_space: ClassVar[SearchSpace | None] = None
    #: Why a law without a search space is left out of tuning (said by the studies).
    not_tuned_because: ClassVar[str] = 'it declares no search space'

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if 'PRESETS' in cls.__dict__ or 'search_space' in cls.__dict__:
            fixed = cls.PRESETS._fixed if isinstance(cls.PRESETS, Presets) else cls.PRESETS
            cls.PRESETS = Presets(cls.name, fixed, cls.search_space is not None)
        space = cls.__dict__.get('search_space')
        if space is not None:
            base = {s.name: s.default for s in cls.PARAMETERS}
            base.update(cls.PRESETS[cls.default_preset])
            cls.search_space = replace(space, law=cls.name, base=base)

    def __init__(self, period: float, model: ArmParameters = NOMINAL_PARAMETERS, *,
                 limits: PlantLimits = UNLIMITED, **gains: Any) -> None:
        if not period > 0.0:
            msg = f'controller period must be > 0 s, got {period!r}'
            raise ValueError(msg)
        self.period = float(period)
        self.model = model
        self.limits = _check_limits(limits)
        self.gains = validate_all(self.PARAMETERS, gains)
        self.configure()
        self._state = self.initial_state()
        self._diagnostics: tuple[float, ...] = self.initial_diagnostics(self._state)

    @classmethod
    def from_preset(cls, preset: str, period: float, model: ArmParameters = NOMINAL_PARAMETERS,
                    *, limits: PlantLimits = UNLIMITED, **overrides: Any) -> Controller:
        if preset not in cls.PRESETS:
            msg = f'{cls.name} has no preset {preset!r}; known: {", ".join(cls.PRESETS)}'
            raise ValueError(msg)
        return cls(period, model, limits=limits, **{**cls.PRESETS[preset], **overrides})

    def configure(self) -> None:
        """Derive internal constants from self.gains; called again after a gain change."""

    def initial_state(self) -> NamedTuple:
        """Return the state of a new law, before its first reset; gain changes keep it."""
        return NoState()

    def initial_diagnostics(self, state: NamedTuple) -> tuple[float, ...]:
        """Diagnostics before the first update."""
        return (0.0,) * len(self.diagnostic_labels)

    def restart(self, state: NamedTuple, x: State, ref: ReferenceSample,
                u_prev: tuple[Any, Any] | None = None, ops: Ops = SCALAR) -> NamedTuple:
        """Return the state to (re)start from at x; u_prev is the last applied input, if any."""
        return state

    @abstractmethod
    def step(self, state: NamedTuple, t: float, x: State, ref: ReferenceSample,
             ops: Ops = SCALAR) -> LawStep:
        """Compute the input for this sample and the internal state one period later."""

    def reset(self, t: float, x: State, ref: ReferenceSample,
              u_prev: tuple[float, float] | None = None) -> None:
        """(Re)start from the current state; u_prev is the last applied input, if any."""
        self._state = self.restart(self._state, x, ref, u_prev)

    def update(self, t: float, x: State, ref: ReferenceSample) -> tuple[float, float]:
        """Compute the input for this sample, then advance internal states by one period."""
        u1, u2, self._diagnostics, self._state = self.step(self._state, t, x, ref)
        return u1, u2

    @property
    def state(self) -> NamedTuple:
        """Return the law's internal state, as the next update will start from it."""
        return self._state

    @abstractmethod
    def loop_model(self, x: State, ref: ReferenceSample) -> tuple[JointLoop, JointLoop]:
        """Linearised per-joint feedback at this operating point, for the sampled-data check."""

    @property
    def diagnostics(self) -> tuple[float, ...]:
        """Values named by diagnostic_labels, from the latest update."""
        return self._diagnostics

    def set_gains(self, **changes: Any) -> None:
        """Apply validated gain changes; internal states are kept."""
        self.gains = validate_all(self.PARAMETERS, {**self.gains, **changes})
        self.configure()

    def set_limits(self, limits: PlantLimits) -> None:
        """Tell the law new effort limits (A); internal states are kept."""
        self.limits = _check_limits(limits)
        self.configure()

    @property
    def effort_limits(self) -> tuple[float, float] | None:
        """Return [u1_max, u2_max] (A) the law is told, or None without a current limit."""
        return self.limits.effort


def _check_limits(limits: PlantLimits) -> PlantLimits:
    if not isinstance(limits, PlantLimits):
        msg = f'limits must be a PlantLimits, got {type(limits).__name__} {limits!r}'
        raise TypeError(msg)
    return limits


def pd_loop(kp: float, kd: float, gain_range: tuple[float, float]) -> JointLoop:
    """Describe a static u = -kp e - kd e_dot loop."""
    return JointLoop(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)),
                     np.array([[-kp, -kd]]), gain_range)


@dataclass(frozen=True)
class ModelBounds:
    """
    Stated uncertainty: intervals that contain the true coefficients (section 5's and more).

    The sliding mode design and the sampled-data check use them; the nominal model and the true
    plant both lie inside.
    """

    alpha_m: tuple[float, float] = (0.3, 1.2)
    alpha_s: tuple[float, float] = (0.3, 1.2)
    alpha_f: tuple[float, float] = (0.3, 1.2)
    k_m: tuple[float, float] = (0.3, 1.2)
    k_s: tuple[float, float] = (0.3, 1.2)
    k_f: tuple[float, float] = (0.3, 1.2)
    ell: tuple[float, float] = (0.7, 1.3)

    def unit_gain_range(self, mass: float, joint: int) -> tuple[float, float]:
        """Range of ``d q_ddot / d u`` of the true arm: what a model-free law faces."""
        if joint == 0:
            return (self.alpha_m[0] / (mass * self.ell[1] ** 2),
                    self.alpha_m[1] / (mass * self.ell[0] ** 2))
        return self.k_m[0] / mass, self.k_m[1] / mass

    def model_gain_ratio(self, model: ArmParameters, joint: int) -> tuple[float, float]:
        """Return true input gain over the model's: what a law that inverts the model faces."""
        lo, hi = self.alpha_m if joint == 0 else self.k_m
        nominal = model.alpha_m if joint == 0 else model.k_m
        return lo / nominal, hi / nominal


DEFAULT_BOUNDS = ModelBounds()
