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
A law added from outside the package (one module and one entry point) runs everywhere.

The toy law (test/plugins/debc_toy_law.py) is found through its entry point, by this process,
by the Dask workers of a sweep and by a controller node in a process of its own; nothing in the
package names it.
"""

import importlib
import math
import os
from pathlib import Path
import signal
import sys

from debc_ros.apps.sweep import parse_spec, run_sweep
from debc_ros.apps.tune import TuneSettings
from debc_ros.core.batch import COEFFICIENTS, simulate_batch
from debc_ros.core.controllers import discover, fair_compared, REGISTRY, tunable
from debc_ros.core.model import ArmParameters
from debc_ros.core.simulator import simulate
import node_harness as harness
import numpy as np
import pandas as pd
import pytest

nodes, probe = harness.nodes, harness.probe

PLUGINS = Path(__file__).resolve().parents[1] / 'plugins'
NAME = 'toy_pd'
STIFF = {'k1': 40.0, 'k2': 400.0, 'k3': 40.0, 'k4': 400.0}


@pytest.fixture(scope='module')
def toy(tmp_path_factory):
    """Install the toy law's entry point for this process and every process it starts."""
    saved_path, saved_env = list(sys.path), os.environ.get('PYTHONPATH')
    sys.path.insert(0, str(PLUGINS))
    plugin = importlib.import_module('debc_toy_law')
    site = plugin.install(tmp_path_factory.mktemp('site'))
    sys.path.insert(0, str(site))
    os.environ['PYTHONPATH'] = os.pathsep.join(
        filter(None, [str(PLUGINS), str(site), saved_env]))
    importlib.invalidate_caches()
    try:
        yield discover()
    finally:
        REGISTRY.pop(NAME, None)
        sys.path[:] = saved_path
        if saved_env is None:
            os.environ.pop('PYTHONPATH', None)
        else:
            os.environ['PYTHONPATH'] = saved_env


def test_the_entry_point_registers_the_law_with_what_it_declares(toy):
    assert toy == [NAME] and list(REGISTRY)[-1] == NAME
    cls = REGISTRY[NAME]
    assert cls.__module__ == 'debc_toy_law' and discover() == []
    # Tunable, and no fair preset until a tune covers it: said, not a KeyError.
    assert NAME in tunable()[0] and NAME in TuneSettings().laws
    assert list(cls.PRESETS) == ['base', 'stiff']
    assert fair_compared()[1][NAME].startswith('no fair preset yet')
    assert cls.search_space.law == NAME
    assert cls.search_space.gains({'w': 10.0}) == {**STIFF, 'scale': 1.0, 'k1': 20.0,
                                                   'k2': 100.0, 'k3': 20.0, 'k4': 100.0}


def test_simulate_runs_the_toy_law(toy):
    # The toy at scale 1 is computed torque: the same run to the last bit, then scaled apart.
    toy_run = simulate(NAME, 'disturbed', duration=1.0, delay_steps=1)
    ct = simulate('computed_torque', 'disturbed', duration=1.0, delay_steps=1, gains=STIFF)
    assert toy_run.failure is None and toy_run.diagnostic_labels == ('e_phi', 'e_ell')
    np.testing.assert_array_equal(toy_run.x, ct.x)
    np.testing.assert_array_equal(toy_run.u, ct.u)
    scaled = simulate(NAME, 'disturbed', duration=1.0, delay_steps=1, gains={'scale': 0.5})
    assert scaled.u[0].tolist() == [0.5 * v for v in ct.u[0]]
    assert not np.array_equal(scaled.x, ct.x)


def test_simulate_batch_runs_the_toy_law_as_simulate_does(toy):
    rng = np.random.default_rng(4)
    plants = {c: rng.uniform(0.5, 1.0, 3) for c in COEFFICIENTS}
    batch = simulate_batch(NAME, plants, 'disturbed', duration=1.0, delay_steps=1, record=True)
    assert batch.controller == NAME and batch.preset == 'stiff'
    for i in range(3):
        sim = simulate(NAME, 'disturbed', duration=1.0, delay_steps=1, plant=batch.plants.arm(i))
        assert batch.failure[i] is None and sim.failure is None
        for key, value in sim.metrics.as_dict().items():
            assert math.isclose(batch.metrics_of(i).as_dict()[key], value, rel_tol=1e-9,
                                abs_tol=1e-12), key


def test_a_sweep_on_dask_workers_runs_the_toy_law(toy, tmp_path):
    spec = {'controllers': [NAME, {'name': NAME, 'preset': 'base'}], 'case': 'disturbed',
            'duration': 1.0, 'rate': 1000.0, 'delay_steps': 1, 'samples': 2, 'seed': 5,
            'plant': {'k_m': [0.5, 1.0]}}
    result = run_sweep(parse_spec(spec), tmp_path, workers=2, progress=False)
    assert not result.partial and result.rows == 4
    frame = pd.read_parquet(tmp_path / 'results.parquet')
    assert set(frame['controller']) == {NAME}
    assert sorted(frame['preset']) == ['base', 'base', 'stiff', 'stiff']
    assert (frame['failure'] == '').all(), frame['failure']
    # Each row is the run simulate gives on the row's arm.
    for _, row in frame.iterrows():
        sim = simulate(NAME, 'disturbed', duration=1.0, delay_steps=1, preset=row['preset'],
                       plant=ArmParameters(**{c: float(row[c]) for c in COEFFICIENTS}))
        for key, value in sim.metrics.as_dict().items():
            assert math.isclose(row[key], value, rel_tol=1e-9, abs_tol=1e-12), key


@pytest.mark.ros
def test_a_controller_node_runs_the_toy_law_and_guards_its_read_only_gain(toy, nodes, probe):
    run = harness.LockstepRun(nodes, probe, NAME)
    run.wait_for_time(0.5)
    # Set from another process as ros2 param set does: the read-only gain is refused.
    done = harness.ros_tool('param', 'set', '/controller', f'{NAME}.scale', '2.0')
    assert done.returncode == 1 and 'read-only' in done.stdout, done
    done = harness.ros_tool('param', 'get', '/controller', f'{NAME}.preset')
    assert (done.returncode, done.stdout.strip()) == (0, 'stiff'), done
    run.stop(signal.SIGINT)
    states = run.samples(0.5)
    commands = run.command_values(len(states))
    sim = simulate(NAME, 'disturbed', duration=0.5, rate=harness.RATE, delay_steps=0)
    x = np.array([(m.position[0], m.velocity[0], m.position[1], m.velocity[1])
                  for _, m, _ in states])
    np.testing.assert_array_equal(x, sim.x)
    np.testing.assert_array_equal(np.array(commands), sim.u)
