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
One schema for tunable values: name, default, description, range, runtime mutability.

Controllers, the simulator and the ROS nodes all read their parameters from these specs, so a
range or a description is written once. A float parameter may also be a 1-D numpy array, one
value per closed loop of a batch (debc_ros.core.batch), each checked as the number would be.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Iterable, Mapping

import numpy as np


class ParameterError(ValueError):
    """A parameter value was refused; the message says which and why."""


@dataclass(frozen=True)
class ParamSpec:
    """A scalar float, int, bool or str parameter, or a list of floats (or of str: ``of``)."""

    name: str
    default: Any
    description: str
    minimum: float | None = None
    maximum: float | None = None
    read_only: bool = False
    choices: tuple[str, ...] = ()
    of: type = float

    def validate(self, value: Any) -> Any:
        """Return the value coerced to the spec's type, or raise ParameterError with a reason."""
        kind = type(self.default)
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if kind is float and isinstance(value, np.ndarray):
            return self._validate_per_run(value)
        if kind is list and self.of is str:
            if not isinstance(value, (list, tuple)) or \
                    not all(isinstance(v, str) and v for v in value):
                msg = f'{self.name} must be a list of non-empty strings, got {value!r}'
                raise ParameterError(msg)
            return list(value)
        if kind is list:
            if not isinstance(value, (list, tuple)):
                msg = f'{self.name} must be a list of numbers, got {value!r}'
                raise ParameterError(msg)
            items = [float(v) for v in value]
            for v in items:
                self._check_number(v)
            return items
        if not isinstance(value, kind) or (kind is not bool and isinstance(value, bool)):
            msg = f'{self.name} must be {kind.__name__}, got {type(value).__name__} {value!r}'
            raise ParameterError(msg)
        if kind is str and self.choices and value not in self.choices:
            msg = f'{self.name} must be one of {", ".join(self.choices)}; got {value!r}'
            raise ParameterError(msg)
        if kind in (int, float):
            self._check_number(value)
        return value

    def _validate_per_run(self, values: np.ndarray) -> np.ndarray:
        if values.ndim != 1 or not np.issubdtype(values.dtype, np.number) \
                or np.issubdtype(values.dtype, np.complexfloating):
            msg = (f'{self.name} per run must be a 1-D array of real numbers, got shape '
                   f'{values.shape} of {values.dtype}')
            raise ParameterError(msg)
        values = values.astype(float)
        for v in values:
            self._check_number(float(v))
        return values

    def _check_number(self, value: float) -> None:
        if not math.isfinite(value):
            msg = f'{self.name} must be finite, got {value!r}'
            raise ParameterError(msg)
        if self.minimum is not None and value < self.minimum:
            msg = f'{self.name}={value!r} is below its minimum {self.minimum!r}'
            raise ParameterError(msg)
        if self.maximum is not None and value > self.maximum:
            msg = f'{self.name}={value!r} is above its maximum {self.maximum!r}'
            raise ParameterError(msg)


def validate_all(specs: Iterable[ParamSpec], values: Mapping[str, Any]) -> dict[str, Any]:
    """Defaults overlaid with values; unknown names are refused."""
    by_name = {s.name: s for s in specs}
    unknown = sorted(set(values) - set(by_name))
    if unknown:
        msg = f'unknown parameter(s) {", ".join(unknown)}; known: {", ".join(sorted(by_name))}'
        raise ParameterError(msg)
    result = {name: s.default for name, s in by_name.items()}
    for name, value in values.items():
        result[name] = by_name[name].validate(value)
    return result


def ros_value(value: Any) -> str:
    """Render a value as ROS reads it from ``-p name:=value`` and from a parameter file."""
    if isinstance(value, (bool, np.bool_)):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple, np.ndarray)):
        return '[' + ', '.join(ros_value(v) for v in value) + ']'
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    return str(value)
