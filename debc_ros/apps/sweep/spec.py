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

"""The sweep's spec (docs/sweep.md): parsed and checked, and the per-sample draws it defines."""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Any, Mapping

from debc_ros.core.batch import COEFFICIENTS, METRIC_NAMES
from debc_ros.core.controllers import REGISTRY
from debc_ros.core.disturbance import CASES, Disturbance, disturbance_from_lists
from debc_ros.core.model import TRUE_PARAMETERS
from debc_ros.core.reproduction import TRACKS_WELL
from debc_ros.core.run import Run
import numpy as np

__all__ = ['ControllerSpec', 'draw_samples', 'load_spec', 'parse_spec', 'SpecError',
           'SweepSpec']

#: Every field a sample may draw, in the order of its uniform numbers: adding or fixing a field
#: never changes the values drawn for the others.
DRAWN = COEFFICIENTS + ('disturbance_scale', 'rate', 'delay_steps', 'substeps')
INTEGER_FIELDS = ('delay_steps', 'substeps')
SETTING_COLUMNS = DRAWN
STEADY_ERRORS = ('rms_error_steady_phi', 'rms_error_steady_ell')
TABLE_METRICS = ('rms_error_steady_phi', 'rms_error_steady_ell', 'rms_input_steady_phi',
                 'rms_input_steady_ell', 'chattering_steady_phi', 'chattering_steady_ell')
KNOWN_FIELDS = ('controllers', 'case', 'duration', 'rate', 'delay_steps', 'substeps', 'samples',
                'seed', 'plant', 'disturbance_scale', 'transient', 'chunk_size', 'success')


class SpecError(ValueError):
    """The spec is refused; the message names the field and says why."""


@dataclass(frozen=True)
class ControllerSpec:
    """One law of the sweep: registered name, preset and gain overrides."""

    name: str
    preset: str
    gains: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Draw:
    """A field's values: fixed (low == high, no values), uniform in [low, high], or a choice."""

    low: float
    high: float
    values: tuple = ()

    @property
    def varies(self) -> bool:
        return bool(self.values) or self.low != self.high

    def value(self, u: np.ndarray, integer: bool) -> np.ndarray:
        """Map uniform numbers in [0, 1) to this field's values."""
        if self.values:
            index = np.minimum((u * len(self.values)).astype(int), len(self.values) - 1)
            return np.asarray(self.values)[index]
        if integer:
            span = int(self.high) - int(self.low) + 1
            return int(self.low) + np.minimum((u * span).astype(int), span - 1)
        return self.low + (self.high - self.low) * u


@dataclass(frozen=True)
class SweepSpec:
    """A validated spec; see docs/sweep.md for the fields and their defaults."""

    controllers: tuple[ControllerSpec, ...]
    case: Any
    case_name: str
    duration: float
    samples: int
    seed: int
    draws: Mapping[str, Draw]
    transient: float = 1.0
    chunk_size: int = 2500
    success: Mapping[str, float] = field(default_factory=dict)

    @property
    def varied(self) -> tuple[str, ...]:
        return tuple(name for name in DRAWN if self.draws[name].varies)

    def run(self, controller: ControllerSpec, values: Mapping[str, Any]) -> Run:
        """Give samples drawn by draw_samples (arrays per sample, or numbers) as a Run."""
        return Run(controller.name, self.case, values['disturbance_scale'], controller.preset,
                   dict(controller.gains), {c: values[c] for c in COEFFICIENTS},
                   rate=values['rate'], delay_steps=values['delay_steps'],
                   substeps=values['substeps'], duration=self.duration,
                   transient=self.transient)

    def chunks(self) -> list[tuple[int, int, int]]:
        """Return (controller index, first sample, end sample) of every task, in row order."""
        return [(c, start, min(start + self.chunk_size, self.samples))
                for c in range(len(self.controllers))
                for start in range(0, self.samples, self.chunk_size)]


def _fail(field_name: str, why: str) -> SpecError:
    return SpecError(f'spec field {field_name}: {why}')


def _number(name: str, value: Any, minimum: float | None = None, integer: bool = False,
            strict: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(name, f'must be a number, got {value!r}')
    if integer and not float(value).is_integer():
        raise _fail(name, f'must be an integer, got {value!r}')
    if not math.isfinite(value):
        raise _fail(name, f'must be finite, got {value!r}')
    if minimum is not None and (value <= minimum if strict else value < minimum):
        raise _fail(name, f'must be {">" if strict else ">="} {minimum:g}, got {value!r}')
    return int(value) if integer else float(value)


def _draw(name: str, value: Any, minimum: float | None, integer: bool = False,
          strict: bool = False) -> Draw:
    """Parse a number, [low, high] (uniform; integers inclusive) or {values: [a, ...]}."""
    if isinstance(value, Mapping):
        if set(value) != {'values'} or not isinstance(value['values'], list) \
                or not value['values']:
            raise _fail(name, 'a choice is written {values: [a, b, ...]}')
        values = tuple(_number(f'{name}.values', v, minimum, integer, strict)
                       for v in value['values'])
        return Draw(min(values), max(values), values)
    if isinstance(value, (list, tuple)):
        if len(value) != 2:
            raise _fail(name, f'a range is [low, high], got {value!r}')
        low, high = (_number(name, v, minimum, integer, strict) for v in value)
        if high < low:
            raise _fail(name, f'range [{low:g}, {high:g}] has high < low')
        return Draw(low, high)
    v = _number(name, value, minimum, integer, strict)
    return Draw(v, v)


def _controllers(value: Any) -> tuple[ControllerSpec, ...]:
    if not isinstance(value, list) or not value:
        raise _fail('controllers', f'must be a non-empty list of names, got {value!r}')
    out = []
    for i, entry in enumerate(value):
        where = f'controllers[{i}]'
        if isinstance(entry, str):
            entry = {'name': entry}
        if not isinstance(entry, Mapping) or 'name' not in entry:
            raise _fail(where, 'must be a name or {name: ..., preset: ..., gains: {...}}')
        unknown = sorted(set(entry) - {'name', 'preset', 'gains'})
        if unknown:
            raise _fail(where, f'unknown key(s) {", ".join(unknown)}')
        name = entry['name']
        if name not in REGISTRY:
            raise _fail(where, f'unknown controller {name!r}; known: '
                               f'{", ".join(sorted(REGISTRY))}')
        preset = entry.get('preset') or REGISTRY[name].default_preset
        if preset not in REGISTRY[name].PRESETS:
            raise _fail(where, f'{name} has no preset {preset!r}; known: '
                               f'{", ".join(REGISTRY[name].PRESETS)}')
        gains = entry.get('gains') or {}
        if not isinstance(gains, Mapping):
            raise _fail(where, 'gains must be a mapping name: value')
        try:
            REGISTRY[name].from_preset(preset, 1e-3, **gains)
        except ValueError as error:
            raise _fail(where, str(error)) from None
        out.append(ControllerSpec(name, preset, dict(gains)))
    return tuple(out)


def _case(value: Any) -> tuple[Any, str]:
    if isinstance(value, str):
        if value not in CASES:
            raise _fail('case', f'unknown case {value!r}; known: {", ".join(sorted(CASES))} '
                                'or a custom disturbance {phi: {...}, ell: {...}}')
        return value, value
    if not isinstance(value, Mapping) or not set(value) <= {'phi', 'ell'}:
        raise _fail('case', 'must be nominal, disturbed, or {phi: {...}, ell: {...}}')
    axes = {}
    keys = {'amplitudes', 'frequencies', 'phases', 'constant', 'step', 'step_time'}
    for axis in ('phi', 'ell'):
        spec = value.get(axis) or {}
        unknown = sorted(set(spec) - keys)
        if unknown:
            raise _fail(f'case.{axis}', f'unknown key(s) {", ".join(unknown)}; known: '
                                        f'{", ".join(sorted(keys))}')
        try:
            axes[axis] = disturbance_from_lists(
                [float(v) for v in spec.get('amplitudes', [])],
                [float(v) for v in spec.get('frequencies', [])],
                [float(v) for v in spec.get('phases', [])],
                float(spec.get('constant', 0.0)), float(spec.get('step', 0.0)),
                float(spec.get('step_time', 0.0)))
        except (TypeError, ValueError) as error:
            raise _fail(f'case.{axis}', str(error)) from None
    return Disturbance(axes['phi'], axes['ell']), 'custom'


def parse_spec(data: Any) -> SweepSpec:
    """Validate a spec as loaded from YAML; raise SpecError naming the first bad field."""
    if not isinstance(data, Mapping):
        raise SpecError('spec: must be a mapping of fields (see docs/sweep.md)')
    unknown = sorted(set(data) - set(KNOWN_FIELDS))
    if unknown:
        raise _fail(unknown[0], f'unknown field; known: {", ".join(KNOWN_FIELDS)}')
    if 'controllers' not in data:
        raise _fail('controllers', 'is required')
    controllers = _controllers(data['controllers'])
    case, case_name = _case(data.get('case', 'disturbed'))
    plant = data.get('plant', {}) or {}
    if not isinstance(plant, Mapping):
        raise _fail('plant', 'must map coefficients to a number or [low, high]')
    for name in plant:
        if name not in COEFFICIENTS:
            raise _fail(f'plant.{name}', f'unknown coefficient; known: {", ".join(COEFFICIENTS)}'
                                         ' (mass and gravity are fixed)')
    draws = {}
    for name in COEFFICIENTS:
        positive = name in ('alpha_m', 'k_m')
        draws[name] = _draw(f'plant.{name}', plant.get(name, getattr(TRUE_PARAMETERS, name)),
                            0.0, strict=positive)
    draws['disturbance_scale'] = _draw('disturbance_scale', data.get('disturbance_scale', 1.0),
                                       None)
    draws['rate'] = _draw('rate', data.get('rate', 1000.0), 0.0, strict=True)
    draws['delay_steps'] = _draw('delay_steps', data.get('delay_steps', 0), 0, integer=True)
    draws['substeps'] = _draw('substeps', data.get('substeps', 1), 1, integer=True)
    duration = _number('duration', data.get('duration', 5.0), 0.0, strict=True)
    if 'samples' not in data:
        raise _fail('samples', 'is required (plants drawn per controller)')
    samples = _number('samples', data['samples'], 1, integer=True)
    seed = _number('seed', data.get('seed', 0), 0, integer=True)
    transient = _number('transient', data.get('transient', 1.0), 0.0)
    chunk_size = _number('chunk_size', data.get('chunk_size', 2500), 1, integer=True)
    success = data.get('success', {'rms_error_steady_phi': TRACKS_WELL[0],
                                   'rms_error_steady_ell': TRACKS_WELL[1]})
    if not isinstance(success, Mapping):
        raise _fail('success', 'must map metric names to upper bounds')
    for name, bound in success.items():
        if name not in METRIC_NAMES:
            raise _fail(f'success.{name}', 'unknown metric; see TrackingMetrics')
        _number(f'success.{name}', bound, 0.0)
    return SweepSpec(controllers, case, case_name, duration, samples, seed, draws, transient,
                     chunk_size, {k: float(v) for k, v in success.items()})


def load_spec(path: Path | str) -> SweepSpec:
    """Read and validate a YAML spec file."""
    import yaml
    try:
        text = Path(path).read_text()
    except OSError as error:
        raise SpecError(f'spec: cannot read {path}: {error.strerror}') from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        mark = getattr(error, 'problem_mark', None)
        where = f' (line {mark.line + 1})' if mark is not None else ''
        raise SpecError(f'spec: not valid YAML{where}: {getattr(error, "problem", error)}') \
            from None
    return parse_spec(data)


def draw_samples(spec: SweepSpec, start: int, stop: int) -> dict[str, np.ndarray]:
    """Values of every DRAWN field for samples start..stop-1: per sample, not per chunk."""
    u = np.array([np.random.default_rng([spec.seed, s]).random(len(DRAWN))
                  for s in range(start, stop)]).reshape(stop - start, len(DRAWN))
    return {name: spec.draws[name].value(u[:, i], name in INTEGER_FIELDS)
            for i, name in enumerate(DRAWN)}
