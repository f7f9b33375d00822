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

"""The sweep: spec errors, rows that re-run with simulate, engines that agree, Ctrl-C."""

import json
import math
import os
from pathlib import Path
import re
import shutil
import signal
import subprocess
import sys
import time

from debc_ros.apps.sweep import parse_spec, run_sweep, SpecError
from debc_ros.core.batch import COEFFICIENTS, METRIC_NAMES
from debc_ros.core.disturbance import disturbance_case, ScaledDisturbance
from debc_ros.core.model import ArmParameters
from debc_ros.core.simulator import simulate
from debc_ros.nodes import launcher
import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]

SMALL = {
    'controllers': ['debc', {'name': 'smc'}, 'computed_torque'],
    'case': 'disturbed', 'duration': 1.5, 'rate': 1000.0, 'delay_steps': [0, 1],
    'samples': 5, 'seed': 3, 'chunk_size': 2,
    'plant': {'alpha_m': [0.3, 1.2], 'k_m': [0.3, 1.2], 'k_f': 0.5},
    'disturbance_scale': [0.0, 1.5],
}


def _env():
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(filter(None, [str(ROOT), env.get('PYTHONPATH')]))
    return env


def _write(path: Path, spec: dict) -> Path:
    import yaml
    path.write_text(yaml.safe_dump(spec))
    return path


@pytest.mark.parametrize('change,field', [
    ({'plant': {'alpha_m': [1.2, 0.3]}}, 'plant.alpha_m'),
    ({'plant': {'mass': 2.0}}, 'plant.mass'),
    ({'controllers': ['pid']}, 'controllers[0]'),
    ({'samples': 0}, 'samples'),
    ({'delay_steps': 0.5}, 'delay_steps'),
    ({'case': 'windy'}, 'case'),
    ({'colour': 'red'}, 'colour'),
])
def test_bad_spec_names_the_field(change, field):
    with pytest.raises(SpecError, match=re.escape(f'spec field {field}:')):
        parse_spec({**SMALL, **change})


def test_bad_spec_is_one_line_and_exit_2(tmp_path):
    spec = _write(tmp_path / 'bad.yaml', {**SMALL, 'duration': -1.0})
    out = subprocess.run([sys.executable, '-m', 'debc_ros.apps.sweep', str(spec), '--output',
                          str(tmp_path / 'out')], capture_output=True, text=True, timeout=120,
                         env=_env(), cwd=ROOT)
    assert out.returncode == 2
    assert out.stderr.strip().count('\n') == 0 and 'Traceback' not in out.stderr
    assert 'spec field duration' in out.stderr
    assert not (tmp_path / 'out').exists()


@pytest.fixture(scope='module')
def two_workers(tmp_path_factory):
    out = tmp_path_factory.mktemp('sweep2')
    result = run_sweep(parse_spec(SMALL), out, workers=2, progress=False)
    return out, result


def test_rows_columns_and_report(two_workers):
    out, result = two_workers
    assert not result.partial and result.rows == result.total == 15
    frame = pd.read_parquet(out / 'results.parquet')
    for column in ('controller', 'preset', 'sample', *COEFFICIENTS, 'disturbance_scale',
                   'rate', 'delay_steps', 'substeps', 'failure', *METRIC_NAMES):
        assert column in frame.columns, column
    assert 'rms_error_steady_phi' in frame.columns and 'chattering_steady_ell' in frame.columns
    assert list(frame['sample']) == [0, 1, 2, 3, 4] * 3
    assert set(frame['controller']) == {'debc', 'smc', 'computed_torque'}
    assert (frame['k_f'] == 0.5).all() and frame['alpha_m'].between(0.3, 1.2).all()
    assert frame['delay_steps'].isin([0, 1]).all()
    # The same plant for every controller: draws depend on the sample only.
    per = frame.groupby('sample')['alpha_m'].nunique()
    assert (per == 1).all()
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['partial'] is False and summary['rows'] == 15
    assert set(summary['controllers']) == {'debc[tuned]', 'smc[paper]',
                                           'computed_torque[paper]'}
    report = (out / 'report.md').read_text()
    figures = re.findall(r'!\[[^\]]*\]\(([^)]+)\)', report)
    assert len(figures) == 3
    for name in figures:
        assert (out / name).is_file() and (out / name).stat().st_size > 1000


def test_a_spec_takes_a_tuned_preset_and_describes_its_samples_as_one_run():
    from debc_ros.apps.sweep import draw_samples
    from debc_ros.core.batch import simulate_batch
    spec = parse_spec({**SMALL, 'rate': 500.0,
                       'controllers': [{'name': 'debc', 'preset': 'fair_500hz'}]})
    values = draw_samples(spec, 0, 3)
    run = spec.run(spec.controllers[0], values)
    assert run.preset == 'fair_500hz' and list(run.rate) == [500.0] * 3
    batch = simulate_batch(run)
    for i in range(3):
        sim = simulate(run.member(i))
        assert batch.failure[i] == sim.failure
        for key, value in sim.metrics.as_dict().items():
            assert math.isclose(batch.metrics[key][i], value, rel_tol=1e-9, abs_tol=1e-12), key


def test_rows_rerun_with_simulate(two_workers):
    out, _ = two_workers
    frame = pd.read_parquet(out / 'results.parquet')
    for _, row in frame.iloc[[0, 6, 13]].iterrows():
        plant = ArmParameters(**{c: float(row[c]) for c in COEFFICIENTS})
        case = ScaledDisturbance(disturbance_case('disturbed'), float(row['disturbance_scale']))
        sim = simulate(row['controller'], case, duration=1.5, rate=float(row['rate']),
                       delay_steps=int(row['delay_steps']), plant=plant)
        assert (sim.failure or '') == row['failure']
        for key, value in sim.metrics.as_dict().items():
            assert math.isclose(row[key], value, rel_tol=1e-9, abs_tol=1e-12), key


def test_one_worker_and_a_hand_started_cluster_give_identical_rows(two_workers, tmp_path):
    out, _ = two_workers
    expected = pd.read_parquet(out / 'results.parquet')
    run_sweep(parse_spec(SMALL), tmp_path / 'one', workers=1, progress=False)
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / 'one' / 'results.parquet'),
                                  expected, check_exact=True)

    dask = shutil.which('dask', path=str(Path(sys.executable).parent)) or shutil.which('dask')
    assert dask, 'the dask command (from the distributed package) is not installed'
    scheduler_file = tmp_path / 'scheduler.json'
    procs = [launcher.Process([dask, 'scheduler', '--host', '127.0.0.1', '--port', '0',
                               '--no-dashboard', '--scheduler-file', str(scheduler_file)],
                              tmp_path / 'scheduler.log', env=_env(), stop_timeout=20.0)]
    try:
        deadline = time.monotonic() + 60
        while not scheduler_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(scheduler_file.read_text())['address']
        procs.append(launcher.Process([dask, 'worker', address, '--nworkers', '2',
                                       '--nthreads', '1', '--no-dashboard'],
                                      tmp_path / 'worker.log', env=_env(), stop_timeout=20.0))
        from distributed import Client
        with Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=60)
        result = run_sweep(parse_spec(SMALL), tmp_path / 'ext', scheduler=address,
                           progress=False)
        assert result.timing['workers'] == 2
    finally:
        for p in reversed(procs):
            p.stop(signal.SIGTERM)
    summary = json.loads((tmp_path / 'ext' / 'summary.json').read_text())
    assert summary['engine'] == address
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / 'ext' / 'results.parquet'),
                                  expected, check_exact=True)


def test_sigint_keeps_the_finished_part_marked_partial(tmp_path):
    spec = _write(tmp_path / 'long.yaml', {
        'controllers': ['debc'], 'duration': 5.0, 'samples': 12000, 'chunk_size': 200,
        'plant': {'alpha_m': [0.3, 1.2]}})
    out = tmp_path / 'out'
    # As from a terminal: a suite started in the background of a shell inherits SIGINT ignored,
    # and Python then leaves it ignored.
    proc = launcher.Process([sys.executable, '-m', 'debc_ros.apps.sweep', str(spec), '--output',
                             str(out), '--workers', '2'], tmp_path / 'sweep.log', env=_env(),
                            cwd=ROOT, default_sigint=True, stop_timeout=60.0)
    with proc:
        deadline = time.monotonic() + 120
        # Not a terminal: one progress line per tenth.
        while not re.search(r'\] [1-9]\d*/12000 runs', proc.log_text()):
            assert proc.alive() and time.monotonic() < deadline, proc.log_text()[-3000:]
            time.sleep(0.05)
        code = proc.stop(signal.SIGINT)
        rest = proc.log_text()
    assert code == 130, rest
    assert 'Traceback' not in rest and 'marked partial' in rest
    summary = json.loads((out / 'summary.json').read_text())
    frame = pd.read_parquet(out / 'results.parquet')
    assert summary['partial'] is True and 0 < len(frame) < 12000
    assert summary['rows'] == len(frame) and len(frame) % 200 == 0
    assert 'Partial' in (out / 'report.md').read_text()


@pytest.mark.ros
def test_verify_ros_replays_a_point_through_the_nodes(tmp_path):
    spec = _write(tmp_path / 'verify.yaml', {
        'controllers': ['smc'], 'duration': 1.5, 'samples': 3, 'seed': 4, 'delay_steps': 1,
        'plant': {'alpha_m': [0.3, 1.2], 'k_s': [0.3, 1.2]}, 'disturbance_scale': [0.5, 1.5]})
    out = subprocess.run([sys.executable, '-m', 'debc_ros.apps.sweep', str(spec), '--output',
                          str(tmp_path / 'out'), '--workers', '1', '--verify-ros', '1',
                          '--no-progress'], capture_output=True, text=True, timeout=240,
                         env=_env(), cwd=ROOT)
    assert out.returncode == 0, out.stderr[-3000:]
    verify = json.loads((tmp_path / 'out' / 'summary.json').read_text())['verify_ros']
    (point,) = verify['points']
    # Real processes in lockstep against the batch at the same point: rounding apart.
    assert point['status'] == 'agree', point
    assert point['max_relative_difference'] < 1e-6
    assert 'ROS lockstep replay' in (tmp_path / 'out' / 'report.md').read_text()
