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

"""The run description: one Run gives simulate, simulate_batch and the nodes the same run."""

import math

from debc_ros.core.batch import COEFFICIENTS, simulate_batch
from debc_ros.core.disturbance import (AxisDisturbance, Disturbance, disturbance_case,
                                       ScaledDisturbance, Sinusoid)
from debc_ros.core.model import ArmParameters, PlantLimits, TRUE_PARAMETERS
from debc_ros.core.reference import JointSinusoid, SinusoidReference
from debc_ros.core.run import Run
from debc_ros.core.simulator import simulate
import numpy as np
import pytest
import yaml

TOL = 1e-9   # test_batch's bound: a batch sums its metrics in another order than simulate


def assert_same_run(batch, i, sim):
    assert batch.failure[i] == sim.failure and batch.samples[i] == len(sim.t)
    rec = batch.records[i]
    for ours, theirs in ((rec.x, sim.x), (rec.u, sim.u)):
        size = np.maximum(1.0, np.abs(theirs).max(axis=0))
        assert np.all(np.abs(ours - theirs) <= TOL * size)
    ours, theirs = batch.metrics_of(i).as_dict(), sim.metrics.as_dict()
    for key, value in theirs.items():
        assert math.isclose(ours[key], value, rel_tol=TOL, abs_tol=1e-12), (i, key)


CUSTOM = Disturbance(phi=AxisDisturbance((Sinusoid(5.0, 2.0, 0.3),), constant=1.0),
                     ell=AxisDisturbance(step=3.0, step_time=0.4))
ARM = ArmParameters(alpha_m=0.4, k_s=0.9)


def _same(a, b):
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.u, b.u)
    assert a.metrics == b.metrics and a.failure == b.failure and a.settings == b.settings


def test_a_run_is_simulates_arguments_bit_for_bit():
    reference = SinusoidReference(JointSinusoid(1.0, 0.5, 3.0), JointSinusoid(0.1, 2.0, 1.1))
    limits = PlantLimits((0.9, 1.3), (300.0, 400.0))
    kwargs = {'duration': 0.6, 'rate': 500.0, 'delay_steps': 2, 'preset': 'fair',
              'gains': {'k1': 11.0}, 'x0': (3.0, 0.1, 1.05, 0.0), 'plant': ARM,
              'reference': reference, 'substeps': 2, 'transient': 0.2, 'limits': limits}
    run = Run('debc', CUSTOM, **kwargs)
    _same(simulate(run), simulate('debc', CUSTOM, **kwargs))
    assert simulate(run).run is run


def test_a_live_run_is_simulated_as_its_twin():
    lockstep = Run('smc', 'disturbed', duration=0.4, mode='lockstep', namespace='a')
    realtime = lockstep.replace(mode='realtime')
    assert lockstep.twin().delay_steps == 0 and realtime.twin().delay_steps == 1
    assert lockstep.twin().mode == 'offline' and lockstep.twin().namespace == ''
    _same(simulate(lockstep), simulate('smc', 'disturbed', duration=0.4))
    _same(simulate(realtime), simulate('smc', 'disturbed', duration=0.4, delay_steps=1))
    offline = Run('smc', duration=0.4)
    assert offline.twin() is offline
    with pytest.raises(ValueError, match='^mode must be one of offline, lockstep, realtime, '
                                         "got 'live'$"):
        Run(mode='live')


def test_every_member_of_a_batch_run_is_simulate_of_it():
    n = 4
    rng = np.random.default_rng(3)
    run = Run('adaptive', ['nominal', 'disturbed', CUSTOM, 'disturbed'],
              disturbance_scale=np.array([1.0, 0.5, 1.5, 2.0]),
              gains={'k1': rng.uniform(15.0, 30.0, n)},
              plant={c: rng.uniform(0.3, 1.2, n) for c in COEFFICIENTS},
              rate=np.array([1000.0, 500.0, 1000.0, 1000.0]), delay_steps=np.array([0, 1, 1, 2]),
              substeps=np.array([1, 1, 2, 1]), duration=0.7)
    batch = simulate_batch(run, record=True)
    assert len(batch) == n and batch.run.law == 'adaptive'
    for i in range(n):
        member = batch.run.member(i)
        assert member.rate == run.rate[i] and member.gains['k1'] == run.gains['k1'][i]
        assert isinstance(member.rate, float) and isinstance(member.delay_steps, int)
        assert_same_run(batch, i, simulate(member))
    # The argument form and the Run form are one batch.
    same = simulate_batch('adaptive', run.plant, run.case, run.disturbance_scale, 0.7, run.rate,
                          run.delay_steps, run.substeps, gains=run.gains)
    for name, values in batch.metrics.items():
        np.testing.assert_array_equal(values, same.metrics[name])


def test_a_batch_of_one_arm_takes_armparameters():
    batch = simulate_batch(Run('debc', plant=ARM, duration=0.3, mode='realtime'))
    assert batch.plants.arm(0) == ARM
    assert batch.metrics_of(0) == simulate_batch('debc', [ARM], duration=0.3,
                                                 delay_steps=1).metrics_of(0)


def test_node_parameters_describe_the_run():
    run = Run('debc', 'nominal', preset='fair', gains={'k1': 12.0}, plant=ARM, mode='lockstep',
              rate=500.0, limits=PlantLimits((0.9, 1.4), (300.0, 400.0)), x0=(3.0, 0.0, 1.1, 0.0),
              reference=SinusoidReference(ell=JointSinusoid(0.1, 2.0, 1.2)))
    nodes = run.node_parameters()
    assert set(nodes) == {'plant_simulator', 'trajectory_generator', 'controller'}
    plant, generator, controller = (nodes[n] for n in ('plant_simulator', 'trajectory_generator',
                                                       'controller'))
    assert plant['case'] == 'nominal' and plant['mode'] == 'lockstep' and plant['rate'] == 500.0
    assert plant['x0'] == [3.0, 0.0, 1.1, 0.0] and plant['ell_limits'] == [0.9, 1.4]
    assert plant['effort_limits'] == controller['effort_limits'] == [300.0, 400.0]
    assert ArmParameters(**{k[4:]: v for k, v in plant.items() if k.startswith('arm.')}) == ARM
    assert controller == {'mode': 'lockstep', 'rate': 500.0, 'controller_type': 'debc',
                          'effort_limits': [300.0, 400.0], 'debc.preset': 'fair',
                          'debc.k1': 12.0}
    assert generator['ell.amplitude'] == 0.1 and generator['ell.frequency'] == 2.0
    assert generator['ell.offset'] == 1.2 and generator['phi.offset'] == math.pi
    paper = Run(mode='realtime').node_parameters()
    assert paper['plant_simulator']['ell_limits'] == [] == paper['controller']['effort_limits']
    assert 'debc.preset' not in paper['controller']


def test_a_custom_or_scaled_disturbance_reaches_the_plant_as_parameters():
    plant = Run(case=CUSTOM, mode='lockstep').node_parameters()['plant_simulator']
    assert plant['case'] == 'custom'
    assert plant['disturbance.phi.amplitudes'] == [5.0]
    assert plant['disturbance.phi.frequencies'] == [2.0]
    assert plant['disturbance.phi.phases'] == [0.3] and plant['disturbance.phi.constant'] == 1.0
    assert plant['disturbance.ell.step'] == 3.0 and plant['disturbance.ell.step_time'] == 0.4
    scaled = Run(case='disturbed', disturbance_scale=0.5, mode='lockstep')
    plant = scaled.node_parameters()['plant_simulator']
    assert plant['case'] == 'custom' and plant['disturbance.ell.amplitudes'] == [10.0, 12.5]
    # The twin runs what the plant node runs: the scaled shape, not a scale of it.
    twin = scaled.replace(duration=0.5).twin()
    assert twin.disturbance_scale == 1.0 and twin.case == disturbance_case('disturbed').scaled(0.5)
    # Every part of a shape scales: sinusoids, constant and step (CUSTOM has all three).
    for shape in (disturbance_case('disturbed'), CUSTOM):
        for t in np.linspace(0.0, 2.0, 41):
            d, s = shape.scaled(0.5)(t), ScaledDisturbance(shape, 0.5)(t)
            assert d == pytest.approx(s, rel=1e-15, abs=1e-15), t


@pytest.mark.parametrize(('run', 'says'), [
    (Run(), 'an offline run has no node parameters'),
    (Run(mode='lockstep', model=TRUE_PARAMETERS), 'model'),
    (Run(mode='lockstep', substeps=2), 'substeps'),
    (Run(mode='realtime', delay_steps=1), 'delay_steps'),
    (Run(mode='lockstep', case=lambda t: (0.0, 0.0)), 'a disturbance case or a Disturbance'),
])
def test_what_the_nodes_cannot_run_is_refused_by_name(run, says):
    with pytest.raises(ValueError, match=says):
        run.node_parameters()


def test_the_parameter_file_holds_every_node_parameter(tmp_path):
    run = Run('smc', CUSTOM, preset='fair', plant=ARM, mode='lockstep', namespace='/a/b/')
    path = run.write_parameters(tmp_path / 'parameters.yaml')
    data = yaml.safe_load(path.read_text())
    assert set(data) == {'/a/b/plant_simulator', '/a/b/trajectory_generator', '/a/b/controller'}
    for node, values in run.node_parameters().items():
        assert data[f'/a/b/{node}']['ros__parameters'] == values
    root = yaml.safe_load(Run(mode='lockstep').write_parameters(tmp_path / 'r.yaml').read_text())
    assert '/controller' in root
    # A float keeps every bit through the file.
    odd = Run(plant=ArmParameters(alpha_m=0.1 + 0.2), mode='lockstep')
    text = odd.write_parameters(tmp_path / 'odd.yaml').read_text()
    assert yaml.safe_load(text)['/plant_simulator']['ros__parameters']['arm.alpha_m'] == 0.1 + 0.2
