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
config/*.yaml and launch/tracking.launch.py against the nodes' parameter schemas.

Every key of a parameter file must be a parameter its node declares, with a value of the type
ROS would accept at declaration (a float parameter needs a float in YAML) that passes the
schema's validation; the nodes must start from the files. launch and launch_ros are not on
PyPI, so the launch file runs here against stand-ins that record what it asks for.
"""

import ast
import importlib.util
import itertools
from pathlib import Path
import sys
import types

from debc_ros.core.controllers import make_controller, REGISTRY
from debc_ros.core.model import ArmParameters, PlantLimits
from debc_ros.core.run import Run
from debc_ros.nodes import controller, plant_simulator, trajectory_generator
from debc_ros.nodes.trajectory_generator import reference_from_values
import node_harness as harness
import pytest
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import JointState
import yaml


nodes, probe = harness.nodes, harness.probe

ROOT = harness.ROOT
CONFIG = ROOT / 'config'
FILES = {
    'plant_nominal.yaml': ('plant_simulator', plant_simulator),
    'plant_disturbed.yaml': ('plant_simulator', plant_simulator),
    'trajectory.yaml': ('trajectory_generator', trajectory_generator),
    'controller.yaml': ('controller', controller),
}


def flatten(tree: dict, prefix: str = '') -> dict:
    out = {}
    for key, value in tree.items():
        if isinstance(value, dict):
            out.update(flatten(value, f'{prefix}{key}.'))
        else:
            out[f'{prefix}{key}'] = value
    return out


def parameters_of(name: str) -> tuple[str, dict]:
    data = yaml.safe_load((CONFIG / name).read_text())
    assert isinstance(data, dict) and len(data) == 1, f'{name}: one node per file'
    (node_name, body), = data.items()
    assert set(body) == {'ros__parameters'}, f'{name}: node_name: ros__parameters: layout'
    return node_name, flatten(body['ros__parameters'])


def ros_accepts(spec, value) -> bool:
    """Whether rclpy would take this YAML value for the spec's declared type."""
    kind = type(spec.default)
    if kind is list and spec.of is str:
        return isinstance(value, list) and all(isinstance(v, str) for v in value)
    if kind is list:
        return isinstance(value, list) and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    if kind in (int, float):
        return type(value) is kind
    return isinstance(value, kind)


@pytest.mark.parametrize('name', sorted(FILES))
def test_every_key_is_a_declared_parameter_with_a_valid_value(name):
    expected_node, module = FILES[name]
    node_name, values = parameters_of(name)
    assert node_name == expected_node
    declared = module.declared_parameters()
    unknown = sorted(set(values) - set(declared))
    assert not unknown, f'{name}: not declared by /{node_name}: {unknown}'
    for key, value in values.items():
        spec = declared[key]
        assert ros_accepts(spec, value), \
            f'{name}: {key}: {value!r} is not a {type(spec.default).__name__} for ROS'
        values[key] = spec.validate(value)
    if module is plant_simulator:
        ArmParameters(**{k[4:]: v for k, v in values.items() if k.startswith('arm.')})
    if module is trajectory_generator:
        defaults = {k: s.default for k, s in declared.items()}
        reference_from_values({**defaults, **values})
    if module is controller:
        assert values['controller_type'] in REGISTRY
        for law in REGISTRY:
            gains = {k[len(law) + 1:]: v for k, v in values.items() if k.startswith(law + '.')}
            preset = gains.pop('preset', None)
            make_controller(law, 1.0 / values.get('rate', 1000.0), preset, **gains)


MODULES = {'plant_simulator': plant_simulator, 'trajectory_generator': trajectory_generator,
           'controller': controller}


@pytest.mark.parametrize('run', [
    Run('adaptive', 'nominal', preset='fair', gains={'k1': 20.0}, mode='lockstep',
        plant=ArmParameters(alpha_m=0.4), limits=PlantLimits((0.9, 1.4), (300.0, 400.0))),
    Run('smc', 'disturbed', disturbance_scale=0.5, mode='realtime', namespace='a', rate=500.0),
], ids=['lockstep', 'realtime-scaled'])
def test_a_runs_parameter_file_is_declared_parameters_with_valid_values(run, tmp_path):
    data = yaml.safe_load(run.write_parameters(tmp_path / 'parameters.yaml').read_text())
    prefix = '/a/' if run.namespace else '/'
    assert set(data) == {prefix + n for n in MODULES}
    for node, module in MODULES.items():
        values = data[prefix + node]['ros__parameters']
        declared = module.declared_parameters()
        assert not set(values) - set(declared), f'{node}: {set(values) - set(declared)}'
        for key, value in values.items():
            assert value == [] or ros_accepts(declared[key], value), f'{node}: {key}: {value!r}'
            declared[key].validate(value)
    assert data[prefix + 'controller']['ros__parameters']['controller_type'] == run.law


def test_the_controller_offers_every_tuned_preset():
    declared = controller.declared_parameters()
    for law in ('debc', 'adaptive', 'smc'):
        assert {'fair', 'fair_500hz'} <= set(declared[f'{law}.preset'].choices), law


def test_controller_yaml_is_the_generated_one():
    text = (CONFIG / 'controller.yaml').read_text()
    assert text == controller.config_text(), \
        'config/controller.yaml is stale: regenerate it with ' \
        '`python -m debc_ros.nodes.controller --print-config > config/controller.yaml`'


def test_plant_cases_match_their_names():
    for case in ('nominal', 'disturbed'):
        _, values = parameters_of(f'plant_{case}.yaml')
        assert values['case'] == case


@pytest.mark.ros
def test_nodes_start_from_the_files(nodes, probe):
    """ROS itself parses the files: each node starts and reports the file's values."""
    groups = [['plant_nominal.yaml', 'trajectory.yaml', 'controller.yaml'],
              ['plant_disturbed.yaml']]
    for group in groups:
        started = []
        for name in group:
            node_name, values = parameters_of(name)
            process = nodes(FILES[name][1].__name__.rsplit('.', 1)[1],
                            ros_args=('--params-file', str(CONFIG / name)))
            started.append((process, node_name, values))
        for process, node_name, values in started:
            client = AsyncParameterClient(probe.node, node_name)
            assert client.wait_for_services(timeout_sec=harness.DISCOVERY_TIMEOUT), \
                f'/{node_name} did not come up from its file:\n{process.log()}'
            names = sorted(values)
            got = probe.wait_future(client.get_parameters(names), 20.0, 'parameters').values
            for key, value in zip(names, got):
                assert parameter_value_to_python(value) == values[key], key
        for process, _, _ in started:
            assert process.stop() == 0


class _Recorded:
    """Stand-in for a launch action or substitution: keeps its arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class _Configuration(_Recorded):
    """Stand-in for LaunchConfiguration: performs to the argument's value in the context."""

    def perform(self, context):
        return context[self.args[0]]


def _launch_module(monkeypatch):
    fakes = {
        'launch': {'LaunchDescription': _Recorded},
        'launch.actions': {'DeclareLaunchArgument': _Recorded, 'OpaqueFunction': _Recorded},
        'launch.substitutions': {'LaunchConfiguration': _Configuration},
        'launch_ros': {},
        'launch_ros.actions': {'Node': _Recorded},
        'ament_index_python.packages': {'get_package_share_directory': lambda pkg: str(ROOT)},
    }
    for name, attributes in fakes.items():
        module = types.ModuleType(name)
        module.__dict__.update(attributes)
        monkeypatch.setitem(sys.modules, name, module)
    path = ROOT / 'launch' / 'tracking.launch.py'
    spec = importlib.util.spec_from_file_location('tracking_launch', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _console_scripts():
    tree = ast.parse((ROOT / 'setup.py').read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and getattr(node.targets[0], 'id', '') == \
                'console_scripts':
            return {ast.literal_eval(e).split('=')[0].strip() for e in node.value.elts}
    raise AssertionError('setup.py has no console_scripts list')


def test_launch_file_arguments_and_nodes(monkeypatch):
    module = _launch_module(monkeypatch)
    description = module.generate_launch_description()
    actions = description.args[0]
    arguments = {a.args[0]: a.kwargs for a in actions if 'default_value' in a.kwargs}
    assert set(arguments) == {'controller_type', 'case', 'mode', 'bag', 'namespace', 'laws'}
    assert sorted(arguments['controller_type']['choices']) == sorted(REGISTRY)
    assert arguments['controller_type']['default_value'] in REGISTRY
    assert set(arguments['mode']['choices']) == set(plant_simulator.LOOP_PARAMETERS[0].choices)
    for case in arguments['case']['choices']:
        assert (CONFIG / f'plant_{case}.yaml').exists()
    (function,) = [a for a in actions if 'function' in a.kwargs]
    scripts = _console_scripts()
    for mode, bag, namespace in itertools.product(('realtime', 'lockstep'), ('', 'runs/x'),
                                                  ('', 'a/')):
        context = {'controller_type': 'smc', 'case': 'nominal', 'mode': mode, 'bag': bag,
                   'namespace': namespace, 'laws': ''}
        started = function.kwargs['function'](context)
        executables = [n.kwargs['executable'] for n in started]
        assert set(executables) <= scripts
        assert ('recorder' in executables) == bool(bag)
        for node in started:
            # One namespace for the whole loop; nodes on simulated time read its clock.
            assert node.kwargs['namespace'] == ('/a' if namespace else '/')
            if node.kwargs['executable'] != 'plant_simulator':
                assert node.kwargs['remappings'] == ([('/clock', '/a/clock')] if namespace
                                                     else [])
            files = [p for p in node.kwargs['parameters'] if isinstance(p, str)]
            assert all(Path(f).exists() for f in files), files
            merged = {}
            for p in node.kwargs['parameters']:
                if isinstance(p, dict):
                    merged.update(p)
            if node.kwargs['executable'] != 'plant_simulator':
                assert merged['use_sim_time'] == (mode == 'lockstep')
            if node.kwargs['executable'] != 'recorder':
                assert merged['mode'] == mode
            if node.kwargs['executable'] == 'controller':
                assert merged['controller_type'] == 'smc'


def test_launch_file_starts_one_loop_per_listed_law_and_one_recorder(monkeypatch):
    module = _launch_module(monkeypatch)
    actions = module.generate_launch_description().args[0]
    (function,) = [a for a in actions if 'function' in a.kwargs]
    context = {'controller_type': 'debc', 'case': 'disturbed', 'mode': 'lockstep',
               'bag': 'runs/side', 'namespace': '', 'laws': 'debc, smc'}
    started = function.kwargs['function'](context)
    loops = {}
    for node in started:
        loops.setdefault(node.kwargs['namespace'], []).append(node.kwargs['executable'])
    assert loops == {'/debc': ['plant_simulator', 'trajectory_generator', 'controller'],
                     '/smc': ['plant_simulator', 'trajectory_generator', 'controller'],
                     '/': ['recorder']}
    for node in started:
        merged = {k: v for p in node.kwargs.get('parameters', []) if isinstance(p, dict)
                  for k, v in p.items()}
        if node.kwargs['executable'] == 'controller':
            assert merged['controller_type'] == node.kwargs['namespace'][1:]
        if node.kwargs['executable'] == 'plant_simulator':
            # Each plant paces itself by the shared recorder, which reports in its namespace.
            assert merged['recorder_lag'] > 0 and merged['wait_for_subscribers'] == 2
        if node.kwargs['executable'] == 'recorder':
            assert node.kwargs['arguments'] == ['-o', 'runs/side', '--namespace', '/debc', '/smc']
    for bad in ('debc,debc', 'debc,nope'):
        with pytest.raises(ValueError, match='at most once'):
            function.kwargs['function']({**context, 'laws': bad})


_PLAIN_PROFILE = """<?xml version="1.0" encoding="UTF-8"?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="plain" is_default_profile="true"><rtps/></participant>
</profiles>
"""


@pytest.mark.parametrize('discovery', ['LOCALHOST', None], ids=['localhost', 'default_range'])
def test_a_node_uses_no_shared_memory_unless_the_user_gives_a_profile(nodes, probe, tmp_path,
                                                                      discovery):
    # A node that opens another process's shared-memory port can sleep 333 ms in its health
    # check, every publisher stopped (eProsima/Fast-DDS#6535, debc_ros/nodes/fastdds.xml): the
    # nodes have no shared-memory transport, under both ranges, and so map no Fast DDS segment
    # even when a participant at Fast DDS's defaults (the probe) receives their states. A
    # user's own profile wins, and with it Fast DDS's shared memory.
    states = probe.subscribe('/joint_states', JointState)
    mine = tmp_path / 'plain.xml'
    mine.write_text(_PLAIN_PROFILE)
    chosen = {'ROS_AUTOMATIC_DISCOVERY_RANGE': discovery, 'FASTRTPS_DEFAULT_PROFILES_FILE': None,
              'DEBC_ROS_FASTDDS_PROFILE': None}
    ours = nodes('plant_simulator', env_changes=chosen, wait_for_first_command=False)
    theirs = nodes('plant_simulator', ros_args=('-r', '__node:=plant_with_own_profile'),
                   env_changes={**chosen, 'FASTRTPS_DEFAULT_PROFILES_FILE': str(mine)},
                   wait_for_first_command=False)
    probe.wait_matched(states, 2)
    count = len(states)
    harness.wait_until(lambda: len(states) > count + 2000, 30.0, 'states from both plants')
    assert ours.fastdds_shm_segments() == [], ours.log()
    assert theirs.fastdds_shm_segments(), theirs.log()
