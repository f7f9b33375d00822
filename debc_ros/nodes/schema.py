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
ROS parameters declared from the core's ParamSpecs, so a range or description is written once.

:class:`NodeParameters` declares each spec with a ParameterDescriptor (description, range,
read-only), then guards later changes:

* a pre-set callback turns an integer into a double for a float spec, so that
  ``ros2 param set /controller debc.gamma 100`` works like ``100.0``;
* an on-set callback validates with ``ParamSpec.validate`` plus any whole-request checks the node
  registers, and refuses with ``SetParametersResult(successful=False, reason=...)``: nothing
  changes;
* a post-set callback hands the validated values to the node's listeners.

List specs are declared with dynamic typing: ROS infers no type from ``[]`` and YAML writes
``[3, 0, 1, 0]`` as integers; ``ParamSpec.validate`` turns either into a list of floats.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import Any, Callable, Iterable, Mapping

from debc_ros.core.params import ParameterError, ParamSpec, ros_value
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

__all__ = ['AFFINITY', 'BESIDE_LOOP', 'BESIDE_LOOP_AFFINITY', 'BESIDE_LOOP_PARAMETERS',
           'Declared', 'EXECUTOR', 'LOOP_AFFINITY', 'LOOP_PARAMETERS', 'NodeParameters',
           'ParameterError', 'WAKEUP_LATENCY', 'descriptor', 'describe', 'parameter_file',
           'usage']

_INT64_MAX = 2 ** 63 - 1

MODE = ParamSpec('mode', 'realtime',
                 'realtime: wall-clock timers; lockstep: the plant steps once per command and '
                 'publishes /clock', read_only=True, choices=('realtime', 'lockstep'))
EXECUTOR = ParamSpec('executor', 'events',
                     'events: rclpy.experimental.EventsExecutor; single: SingleThreadedExecutor',
                     read_only=True, choices=('events', 'single'))

PRIORITY = ParamSpec('realtime_priority', 0,
                     'realtime: SCHED_FIFO priority of every thread of the process, 1-99 (needs '
                     'CAP_SYS_NICE or root); 0 leaves the scheduler alone', 0, 99,
                     read_only=True)

WAKEUP_LATENCY = ParamSpec('cpu_wakeup_latency', -1,
                           'realtime: hold a request (PM QoS, /dev/cpu_dma_latency; needs root) '
                           'that every CPU of the machine wakes from idle within this many us '
                           'while the node runs; 0 keeps idle CPUs polling instead of halting '
                           '(the quickest wakeups, CPUs that never sleep); -1 leaves it to the '
                           'kernel', -1, 2_000_000_000, read_only=True)

AFFINITY = ParamSpec('cpu_affinity', [],
                     'CPUs every thread of the process may run on, as indices into the CPUs it '
                     'may use (-1: the last); empty leaves the scheduler alone', -4096.0, 4095.0,
                     read_only=True)
# The plant and the controller take turns (state, command, state, ...), so on one CPU they
# never wait for each other and the recorder and other subscribers run beside them
# (docs/nodes.md has the measurements).
LOOP_AFFINITY = [-1.0]
# The generator and the recorder take the CPU before it: unpinned, a reader woken by the plant
# tends to be pulled onto the plant's CPU and delays the loop there.
BESIDE_LOOP_AFFINITY = [-2.0]

# The plant and the controller, sharing the last CPU unless told otherwise.
LOOP_PARAMETERS = (MODE, EXECUTOR, PRIORITY, WAKEUP_LATENCY,
                   replace(AFFINITY, default=LOOP_AFFINITY))
# The recorder's, and with the mode and priority the generator's: beside the loop's CPU.
BESIDE_LOOP = replace(AFFINITY, default=BESIDE_LOOP_AFFINITY)
BESIDE_LOOP_PARAMETERS = (MODE, EXECUTOR, PRIORITY, BESIDE_LOOP)


@dataclass(frozen=True)
class Declared:
    """One declared ROS parameter: its full name, its spec and whether it may change later."""

    name: str
    spec: ParamSpec
    read_only: bool


def _kind(spec: ParamSpec) -> type:
    return type(spec.default)


def descriptor(spec: ParamSpec, read_only: bool | None = None) -> ParameterDescriptor:
    """Describe a spec for ROS: description, choices, range and read-only flag."""
    text = spec.description
    if spec.choices:
        text += '; one of: ' + ', '.join(spec.choices)
    d = ParameterDescriptor(description=text,
                            read_only=spec.read_only if read_only is None else read_only)
    kind = _kind(spec)
    if kind is list:
        d.dynamic_typing = True
        if spec.minimum is not None or spec.maximum is not None:
            d.additional_constraints = f'each element in [{spec.minimum}, {spec.maximum}]'
    elif kind is float and (spec.minimum is not None or spec.maximum is not None):
        d.floating_point_range = [FloatingPointRange(
            from_value=-math.inf if spec.minimum is None else float(spec.minimum),
            to_value=math.inf if spec.maximum is None else float(spec.maximum))]
    elif kind is int and (spec.minimum is not None or spec.maximum is not None):
        d.integer_range = [IntegerRange(
            from_value=-_INT64_MAX if spec.minimum is None else int(spec.minimum),
            to_value=_INT64_MAX if spec.maximum is None else int(spec.maximum), step=1)]
    return d


def _plain(value: Any) -> Any:
    """Python value of a parameter: arrays become lists so that ParamSpec.validate takes them."""
    if isinstance(value, (str, bytes, bool, int, float)) or value is None:
        return value
    try:
        return list(value)
    except TypeError:
        return value


def _validate(spec: ParamSpec, value: Any) -> Any:
    if value is None and _kind(spec) is list:
        value = []   # `-p name:=[]` carries no element type: ROS gives it no value
    try:
        return spec.validate(_plain(value))
    except ParameterError:
        raise
    except (TypeError, ValueError) as error:
        msg = f'{spec.name}: {error}'
        raise ParameterError(msg) from None


def describe(specs: Iterable[ParamSpec], namespace: str = '',
             defaults: Mapping[str, Any] | None = None,
             read_only: Iterable[str] = ()) -> list[str]:
    """One help line per spec: full name, type, default, range, read-only, description."""
    forced = set(read_only)
    lines = []
    for spec in specs:
        name = namespace + spec.name
        default = (defaults or {}).get(spec.name, spec.default)
        bounds = ''
        if spec.minimum is not None or spec.maximum is not None:
            bounds = f' [{spec.minimum}, {spec.maximum}]'
        flag = ' read-only' if spec.read_only or spec.name in forced else ''
        choices = f' {{{"|".join(spec.choices)}}}' if spec.choices else ''
        lines.append(f'  {name} ({_kind(spec).__name__}{choices}, default {default!r}{bounds}'
                     f'{flag}): {spec.description}')
    return lines


def usage(executable: str, summary: str, sections: Iterable[tuple[str, list[str]]]) -> str:
    """--help text: how to run the executable and every parameter it declares."""
    out = [f'usage: {executable} [--ros-args -p NAME:=VALUE ... | --params-file FILE]', '',
           summary, '']
    for title, lines in sections:
        out.append(title + ':')
        out.extend(lines)
        out.append('')
    return '\n'.join(out)


def parameter_file(node_name: str, header: str,
                   entries: Iterable[tuple[str, ParamSpec, Any]]) -> str:
    """
    Write a ``node_name: ros__parameters:`` YAML file, one commented line per parameter.

    entries are (full name, spec, value); dotted names become nested keys, in the given order.
    Empty lists are left out: ROS's YAML parser cannot type them.
    """
    lines = [f'# {text}' if text else '#' for text in header.splitlines()]
    lines += [f'{node_name}:', '  ros__parameters:']
    opened: list[str] = []
    for name, spec, value in entries:
        if isinstance(value, list) and not value:
            continue
        *path, key = name.split('.')
        common = 0
        while common < min(len(path), len(opened)) and path[common] == opened[common]:
            common += 1
        opened = opened[:common]
        for part in path[common:]:
            lines.append('    ' + '  ' * len(opened) + f'{part}:')
            opened.append(part)
        bounds = ''
        if spec.minimum is not None or spec.maximum is not None:
            bounds = f' [{spec.minimum}, {spec.maximum}]'
        text = f'{key}: {ros_value(value)}'
        lines.append(f'    {"  " * len(opened)}{text:<24} # {spec.description}{bounds}')
    return '\n'.join(lines) + '\n'


Check = Callable[[dict[str, Any]], None]
Listener = Callable[[dict[str, Any]], None]


class NodeParameters:
    """Declared parameters of one node, their validated values and the guards on changes."""

    def __init__(self, node: Node) -> None:
        self._node = node
        self._entries: dict[str, Declared] = {}
        self._values: dict[str, Any] = {}
        self._checks: list[Check] = []
        self._listeners: list[Listener] = []
        self._installed = False

    def declare(self, specs: Iterable[ParamSpec], namespace: str = '',
                defaults: Mapping[str, Any] | None = None,
                read_only: Iterable[str] = ()) -> dict[str, Any]:
        """
        Declare specs as ``namespace + spec.name``; return their validated values by spec name.

        defaults overrides spec defaults (a preset's values); read_only names specs that must
        not change at runtime although the spec allows it. Overrides from the command line or a
        parameter file win over both, and an invalid one raises ParameterError.
        """
        forced = set(read_only)
        values = {}
        for spec in specs:
            name = namespace + spec.name
            frozen = spec.read_only or spec.name in forced
            default = (defaults or {}).get(spec.name, spec.default)
            try:
                value = self._node.declare_parameter(name, default,
                                                     descriptor(spec, frozen)).value
            except (InvalidParameterTypeException, InvalidParameterValueException) as error:
                raise ParameterError(str(error)) from None
            checked = _validate(spec, value)
            self._entries[name] = Declared(name, spec, frozen)
            self._values[name] = checked
            values[spec.name] = checked
        return values

    def add_check(self, check: Check) -> None:
        """
        Run check(changes) on every request; it raises ParameterError/ValueError to refuse.

        changes maps full names to validated new values; :meth:`merged` gives the values the node
        would have if the request were accepted.
        """
        self._checks.append(check)

    def add_listener(self, listener: Listener) -> None:
        """Call listener(changes) after a request was accepted and applied."""
        self._listeners.append(listener)

    def install(self) -> None:
        """Register the callbacks; call once, after the last declare."""
        if self._installed:
            return
        self._installed = True
        self._node.add_pre_set_parameters_callback(self._coerce)
        self._node.add_on_set_parameters_callback(self._check)
        self._node.add_post_set_parameters_callback(self._apply)

    def __getitem__(self, name: str) -> Any:
        return self._values[name]

    @property
    def entries(self) -> Mapping[str, Declared]:
        return self._entries

    def merged(self, changes: Mapping[str, Any]) -> dict[str, Any]:
        """All current values overlaid with changes."""
        return {**self._values, **changes}

    def namespace_values(self, namespace: str,
                         changes: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """Values under ``namespace`` (for example 'debc.') keyed by spec name."""
        source = self.merged(changes or {})
        n = len(namespace)
        return {name[n:]: value for name, value in source.items() if name.startswith(namespace)}

    def _coerce(self, parameters: list[Parameter]) -> list[Parameter]:
        out = []
        for p in parameters:
            entry = self._entries.get(p.name)
            if entry is not None and _kind(entry.spec) is float \
                    and p.type_ == Parameter.Type.INTEGER:
                p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
            elif entry is not None and _kind(entry.spec) is list and p.type_ in (
                    Parameter.Type.INTEGER_ARRAY, Parameter.Type.BYTE_ARRAY) and \
                    all(isinstance(v, int) for v in p.value):
                p = Parameter(p.name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in p.value])
            out.append(p)
        return out

    def _validated(self, parameters: list[Parameter]) -> dict[str, Any]:
        changes = {}
        for p in parameters:
            entry = self._entries.get(p.name)
            if entry is None:
                continue
            if p.type_ == Parameter.Type.NOT_SET:
                msg = f'{p.name} cannot be undeclared'
                raise ParameterError(msg)
            if entry.read_only:
                msg = f'{p.name} is read-only: it can only be set at start'
                raise ParameterError(msg)
            changes[p.name] = _validate(entry.spec, p.value)
        for check in self._checks:
            check(changes)
        return changes

    def _check(self, parameters: list[Parameter]) -> SetParametersResult:
        try:
            self._validated(parameters)
        except (ParameterError, ValueError) as error:
            self._node.get_logger().warning(f'parameter change refused: {error}')
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def _apply(self, parameters: list[Parameter]) -> None:
        changes = {}
        for p in parameters:
            entry = self._entries.get(p.name)
            if entry is not None:
                changes[p.name] = _validate(entry.spec, p.value)
        self._values.update(changes)
        for listener in self._listeners:
            listener(changes)
