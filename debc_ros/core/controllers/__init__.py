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
Tracking laws behind one interface, looked up by name.

Adding a controller: one module with a Controller subclass (its presets, runtime read-only
gains and search space declared on the class), and one line in BUILT_IN. A law from another
Python package registers through the entry point group ``debc_ros.controllers``
(``name = module:Class``), found when this package is imported: the nodes, ``simulate``,
``sweep`` and ``tune`` then know it as they know the built-in ones.
"""

from __future__ import annotations

from importlib import metadata
from typing import Any
import warnings

from debc_ros.core.controllers.adaptive import AdaptiveObserver
from debc_ros.core.controllers.base import Controller, DEFAULT_BOUNDS, JointLoop, ModelBounds
from debc_ros.core.controllers.computed_torque import ComputedTorque
from debc_ros.core.controllers.debc import Debc
from debc_ros.core.controllers.fair import fair_laws
from debc_ros.core.controllers.smc import SlidingMode
from debc_ros.core.model import ArmParameters, NOMINAL_PARAMETERS, PlantLimits, UNLIMITED

__all__ = ['Controller', 'DEFAULT_BOUNDS', 'DEFAULT_LAW', 'ENTRY_POINTS', 'JointLoop',
           'ModelBounds', 'REGISTRY', 'discover', 'fair_compared', 'make_controller',
           'register', 'tunable']

BUILT_IN: tuple[type[Controller], ...] = (Debc, AdaptiveObserver, SlidingMode, ComputedTorque)
#: The law a controller node, an experiment and the launch file run unless told otherwise.
DEFAULT_LAW = Debc.name
ENTRY_POINTS = 'debc_ros.controllers'

REGISTRY: dict[str, type[Controller]] = {}


def register(cls: type[Controller]) -> type[Controller]:
    """Add a law under ``cls.name``, refusing what would break a node or a study later."""
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise TypeError(f'a controller must be a Controller subclass, got {cls!r}')
    name = getattr(cls, 'name', None)
    if not isinstance(name, str) or not name.isidentifier():
        raise ValueError(f'{cls.__qualname__}: name must be an identifier (it prefixes ROS '
                         f'parameters), got {name!r}')
    if REGISTRY.get(name, cls) is not cls:
        raise ValueError(f'controller name {name!r} is taken by {REGISTRY[name].__module__}.'
                         f'{REGISTRY[name].__qualname__}')
    preset = getattr(cls, 'default_preset', None)
    if preset not in cls.PRESETS:
        raise ValueError(f'{name}: default_preset {preset!r} is none of its presets '
                         f'({", ".join(cls.PRESETS)})')
    gains = {s.name for s in cls.PARAMETERS}
    unknown = sorted(set(cls.runtime_read_only) - gains)
    if unknown:
        raise ValueError(f'{name}: runtime_read_only names no gain: {", ".join(unknown)}')
    REGISTRY[name] = cls
    return cls


def discover() -> list[str]:
    """
    Register the laws of installed entry points not registered yet; give their names.

    A law that cannot be loaded is reported as a warning naming the entry point, and the others
    stay usable.
    """
    found = []
    for point in metadata.entry_points(group=ENTRY_POINTS):
        if point.name in REGISTRY:
            continue
        try:
            register(point.load())
        except Exception as error:  # noqa: B902 (a plugin's own failure, reported as a warning)
            warnings.warn(f'controller entry point {point.name} = {point.value} not loaded: '
                          f'{type(error).__name__}: {error}', RuntimeWarning, stacklevel=2)
            continue
        found.append(point.name)
    return found


def tunable() -> tuple[tuple[str, ...], dict[str, str]]:
    """Laws ``tune`` searches (registry order), and the others with the reason."""
    laws = tuple(n for n, cls in REGISTRY.items() if cls.search_space is not None)
    return laws, {n: cls.not_tuned_because for n, cls in REGISTRY.items() if n not in laws}


def fair_compared() -> tuple[tuple[str, ...], dict[str, str]]:
    """Laws that have a ``fair`` preset (in fair.json's order), and the others with the reason."""
    laws, untuned = tunable()
    covered = tuple(law for law in fair_laws() if law in laws)
    skipped = {n: f'not tuned: {why}' for n, why in untuned.items()}
    skipped.update({n: 'no fair preset yet: fair.json has no entry for it (run tune and copy '
                       'its tuned.json, docs/tuning.md)' for n in laws if n not in covered})
    return covered, skipped


def make_controller(name: str, period: float, preset: str | None = None,
                    model: ArmParameters = NOMINAL_PARAMETERS, limits: PlantLimits = UNLIMITED,
                    **gains: Any) -> Controller:
    """
    Build a registered controller from a preset plus overrides.

    limits: the drives' current limits the law is told (PlantLimits.effort, A); the default
    UNLIMITED is the paper's law.
    """
    try:
        cls = REGISTRY[name]
    except KeyError:
        msg = f'unknown controller {name!r}; known: {", ".join(sorted(REGISTRY))}'
        raise ValueError(msg) from None
    return cls.from_preset(preset or cls.default_preset, period, model, limits=limits,
                           **gains)


for _law in BUILT_IN:
    register(_law)
discover()
