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
A run, described once.

``simulate``, ``simulate_batch``, the plant loop, the experiment, sweeps and tunes all take a
:class:`Run`.

A run is one law on one arm: the law (a registered name), its preset and gain overrides, the true
arm (``plant``) and the model the law is designed on (``model``), the arm's end stops and current
limits, the external disturbance and its scale, the reference, x_0, the rate (Hz), the input delay
(samples), the duration (s), the RK4 substeps per sample, where the steady window starts
(``transient``, s), the mode and the ROS namespace.

mode ``offline`` is the simulator; ``lockstep`` and ``realtime`` are the ROS nodes. A lockstep run
equals its offline twin bit for bit; a realtime run's twin has one sample of delay, the model of a
loop that applies each command from the next grid instant (docs/nodes.md). ``twin()`` names it.

For a batch (``simulate_batch``) the numeric settings, the gains and the six plant coefficients
may be arrays of shape (N,), the case a sequence of N cases: run i is ``run.member(i)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
import math
from pathlib import Path
from typing import Any, Callable, Mapping

from debc_ros.core.controllers import DEFAULT_LAW
from debc_ros.core.disturbance import AxisDisturbance, Disturbance, disturbance_case
from debc_ros.core.disturbance import ScaledDisturbance
from debc_ros.core.model import ArmParameters, NOMINAL_PARAMETERS, PlantLimits, TRUE_PARAMETERS
from debc_ros.core.model import UNLIMITED
from debc_ros.core.params import ros_value
from debc_ros.core.reference import SinusoidReference
import numpy as np

__all__ = ['MODES', 'REST_AT_START', 'Run']

REST_AT_START = (math.pi, 0.0, 1.0, 0.0)
MODES = ('offline', 'lockstep', 'realtime')
_AXES = ('phi', 'ell')


@dataclass(frozen=True, eq=False)
class Run:
    """One closed-loop run (or N of them, with per-run arrays); see the module's docstring."""

    law: str = DEFAULT_LAW
    case: str | Callable | Any = 'disturbed'
    disturbance_scale: Any = 1.0
    preset: str | None = None
    gains: Mapping[str, Any] = field(default_factory=dict)
    plant: ArmParameters | Mapping[str, Any] | Any = TRUE_PARAMETERS
    model: ArmParameters = NOMINAL_PARAMETERS
    limits: PlantLimits = UNLIMITED
    reference: SinusoidReference = field(default_factory=SinusoidReference)
    x0: tuple[float, float, float, float] = REST_AT_START
    rate: Any = 1000.0
    delay_steps: Any = 0
    duration: Any = 10.0
    substeps: Any = 1
    transient: float = 1.0
    mode: str = 'offline'
    namespace: str = ''

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            msg = f'mode must be one of {", ".join(MODES)}, got {self.mode!r}'
            raise ValueError(msg)
        object.__setattr__(self, 'gains', dict(self.gains))

    def replace(self, **changes: Any) -> Run:
        return replace(self, **changes)

    @property
    def live(self) -> bool:
        return self.mode != 'offline'

    def twin(self) -> Run:
        """Give the offline run this one is judged against: offline, with the loop's delay."""
        if not self.live:
            return self
        disturbance = self.disturbance()
        if isinstance(disturbance, ScaledDisturbance) and \
                isinstance(disturbance.base, Disturbance):
            # What the plant node is given (node_parameters), so lockstep stays bit-exact.
            twin = self.replace(case=disturbance.base.scaled(disturbance.scale),
                                disturbance_scale=1.0)
        else:
            twin = self
        return twin.replace(mode='offline', delay_steps=int(self.mode == 'realtime'),
                            namespace='')

    def disturbance(self) -> Callable[[float], tuple[float, float]]:
        """Give the external disturbance d(t) of a single run (a scale other than 1 applied)."""
        shape = disturbance_case(self.case) if isinstance(self.case, str) else self.case
        scale = float(self.disturbance_scale)
        return shape if scale == 1.0 else ScaledDisturbance(shape, scale)

    def case_name(self) -> str:
        return self.case if isinstance(self.case, str) else 'custom'

    def arm(self) -> ArmParameters:
        """Give the true arm of a single run."""
        if isinstance(self.plant, ArmParameters):
            return self.plant
        return ArmParameters(**{**_arm_fields(TRUE_PARAMETERS),
                                **{k: float(v) for k, v in dict(self.plant).items()}})

    def member(self, i: int) -> Run:
        """Give run i of a batch, as ``simulate`` takes it: every per-run array at its index i."""
        def pick(value: Any) -> Any:
            return value[i] if np.ndim(value) else value
        plant = self.plant
        if isinstance(plant, Mapping):
            plant = {k: float(pick(v)) for k, v in plant.items()}
        elif not isinstance(plant, ArmParameters):
            plant = list(plant)[i]
        case = self.case
        if not (isinstance(case, str) or callable(case)):
            case = list(case)[i]
        return self.replace(
            case=case, plant=plant, gains={k: pick(v) if isinstance(v, np.ndarray) else v
                                           for k, v in self.gains.items()},
            disturbance_scale=float(pick(self.disturbance_scale)), rate=float(pick(self.rate)),
            delay_steps=int(pick(self.delay_steps)), duration=float(pick(self.duration)),
            substeps=int(pick(self.substeps)))

    def settings(self) -> dict[str, Any]:
        """Give what a report states of a single run."""
        return {'mode': self.mode, 'duration': float(self.duration), 'rate': float(self.rate)}

    def node_parameters(self) -> dict[str, dict[str, Any]]:
        """
        Give each node's ROS parameters for this live run: {node name: {parameter: value}}.

        ValueError for what the nodes cannot run: a batch, a model other than the nominal one
        (the controller node designs on it), substeps, a delay (the loop has its own) or a
        disturbance that is neither a case nor a Disturbance.
        """
        if not self.live:
            msg = 'an offline run has no node parameters; give mode lockstep or realtime'
            raise ValueError(msg)
        problems = [name for name, bad in (
            ('model (the controller node designs on NOMINAL_PARAMETERS)',
             _arm_fields(self.model) != _arm_fields(NOMINAL_PARAMETERS)),
            ('substeps (the plant takes one RK4 step per sample)', int(self.substeps) != 1),
            ('delay_steps (the live loop has its own delay; see twin())',
             int(self.delay_steps) != 0))
            if bad]
        if problems:
            msg = f'a live run cannot have {"; ".join(problems)}'
            raise ValueError(msg)
        common = {'mode': self.mode, 'rate': float(self.rate)}
        effort = list(self.limits.effort) if self.limits.effort is not None else []
        twin = self.twin()
        plant = {**common, **_disturbance_parameters(twin.disturbance(), twin.case),
                 'x0': [float(v) for v in self.x0],
                 'ell_limits': list(self.limits.ell) if self.limits.ell is not None else [],
                 'effort_limits': effort,
                 **{f'arm.{k}': v for k, v in _arm_fields(self.arm()).items()}}
        controller = {**common, 'controller_type': self.law, 'effort_limits': effort}
        if self.preset is not None:
            controller[f'{self.law}.preset'] = self.preset
        controller.update({f'{self.law}.{k}': v for k, v in self.gains.items()})
        generator = dict(common)
        for axis in _AXES:
            joint = getattr(self.reference, axis)
            generator.update({f'{axis}.{f.name}': float(getattr(joint, f.name))
                              for f in fields(joint)})
        return {'plant_simulator': plant, 'trajectory_generator': generator,
                'controller': controller}

    def write_parameters(self, path: Path | str) -> Path:
        """Write node_parameters() as one ``ros__parameters`` YAML file (``--params-file``)."""
        prefix = '/' + self.namespace.strip('/') if self.namespace.strip('/') else ''
        lines = ['# The settings of one run (debc_ros.core.run.Run.write_parameters).']
        for node, values in self.node_parameters().items():
            lines += [f'{prefix}/{node}:', '  ros__parameters:']
            lines += [f'    {name}: {ros_value(value)}' for name, value in values.items()]
        path = Path(path)
        path.write_text('\n'.join(lines) + '\n')
        return path


def _arm_fields(arm: ArmParameters) -> dict[str, float]:
    return {f.name: float(getattr(arm, f.name)) for f in fields(ArmParameters)}


def _disturbance_parameters(disturbance: Any, case: Any) -> dict[str, Any]:
    """Give the plant's case and, for a custom Disturbance, its disturbance.<axis>.* parameters."""
    if isinstance(case, str) and disturbance is disturbance_case(case):
        return {'case': case}
    if not isinstance(disturbance, Disturbance):
        msg = f'a live run needs a disturbance case or a Disturbance, got {disturbance!r}'
        raise ValueError(msg)
    out: dict[str, Any] = {'case': 'custom'}
    for axis in _AXES:
        part: AxisDisturbance = getattr(disturbance, axis)
        out.update({f'disturbance.{axis}.amplitudes': [s.amplitude for s in part.sinusoids],
                    f'disturbance.{axis}.frequencies': [s.frequency for s in part.sinusoids],
                    f'disturbance.{axis}.phases': [s.phase for s in part.sinusoids],
                    f'disturbance.{axis}.constant': float(part.constant),
                    f'disturbance.{axis}.step': float(part.step),
                    f'disturbance.{axis}.step_time': float(part.step_time)})
    return out
