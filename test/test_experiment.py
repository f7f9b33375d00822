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

"""The main job end to end: real node processes, a bag, the analysis and the report."""

import json
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

pytestmark = pytest.mark.ros


def _experiment(tmp_path: Path, *args: str, timeout: float) -> subprocess.CompletedProcess:
    """Run the experiment command as a user would, its output under tmp_path."""
    return subprocess.run([sys.executable, '-m', 'debc_ros.apps.experiment', *args,
                           '--output', str(tmp_path)], capture_output=True, text=True,
                          timeout=timeout)


def _report_of(out) -> Path:
    assert out.returncode == 0, out.stderr[-2000:]
    assert 'Traceback' not in out.stderr
    return Path(out.stdout.strip().split('report: ')[-1])


def test_single_lockstep_run_gives_bag_report_and_offline_match(tmp_path: Path):
    report = _report_of(_experiment(tmp_path, '--controller', 'smc', '--case', 'disturbed',
                                    '--duration', '2.0', timeout=240))
    assert report.is_file()
    data = json.loads((report.parent / 'metrics.json').read_text())
    run = data['runs'][0]
    ros, offline = run['metrics'], run['offline']
    # Lockstep is simulate(delay_steps=0) number for number: every state of 0..2 s recorded,
    # every metric equal to rounding of the analysis arithmetic (README: 2e-13 relative).
    assert ros['samples'] == offline['samples'] == 2001
    assert ros.keys() == offline.keys()
    for key, value in offline.items():
        assert ros[key] == pytest.approx(value, rel=2e-13, abs=1e-300), key
    bag = report.parent / run['bag']
    assert (bag / 'metadata.yaml').is_file()
    text = report.read_text()
    assert '| smc | disturbed | ROS |' in text and '![' in text
    # The disturbed case shows the arm moving: 20 frames per second of the 2 s, played at 20 Hz.
    from PIL import Image
    gif = report.parent / 'smc_disturbed' / 'analysis' / 'arm.gif'
    assert f'![smc disturbed arm]({gif.relative_to(report.parent)})' in text
    with Image.open(gif) as image:
        assert (image.n_frames, image.info['duration']) == (41, 50)


def test_bad_arguments_are_one_line_errors(tmp_path: Path):
    out = _experiment(tmp_path, '--duration', '-1', timeout=60)
    assert out.returncode == 2
    assert 'Traceback' not in out.stderr and 'duration' in out.stderr


def test_switch_scenario_marks_the_instant_and_the_jump(tmp_path: Path):
    """--switch goes through the parameter service like ros2 param set, in one recorded run."""
    report = _report_of(_experiment(tmp_path, '--controller', 'smc', '--duration', '2.0',
                                    '--switch', '1.0:debc', timeout=240))
    (run,) = json.loads((report.parent / 'metrics.json').read_text())['runs']
    first, second = run['segments']
    assert first['labels'] == ['s_phi', 's_ell', 'kappa_phi', 'kappa_ell']
    assert second['labels'] == ['w_hat_phi', 'w_hat_ell'] and second['start'] >= 1.0
    # debc takes over bumplessly (docs/nodes.md): its first input repeats smc's last, to
    # rounding of inputs of hundreds of A.
    assert max(abs(v) for v in second['u_jump']) <= 1e-10
    assert f'switch at t = {second["start"]:.3f} s to debc: jump in u = [' in report.read_text()
    assert run['offline'] is None


def _assert_equals_offline(run: dict, samples: int) -> None:
    """Assert a lockstep run is simulate(delay_steps=0) number for number (README: 2e-13)."""
    ros, offline = run['metrics'], run['offline']
    assert ros['samples'] == offline['samples'] == samples, run
    assert ros.keys() == offline.keys()
    for key, value in offline.items():
        assert ros[key] == pytest.approx(value, rel=2e-13, abs=1e-300), (run, key)


def test_saturation_scenario_runs_every_law_with_and_without_anti_windup(tmp_path: Path):
    """--saturation: lockstep runs at the stated limits equal simulate(limits=...) in each mode."""
    from debc_ros.core.model import PlantLimits
    from debc_ros.core.saturation import summarize
    from debc_ros.core.simulator import simulate
    duration = 1.2
    report = _report_of(_experiment(tmp_path, '--saturation', '400:500', '--duration',
                                    str(duration), timeout=600))
    runs = json.loads((report.parent / 'metrics.json').read_text())['runs']
    assert [(r['controller'], r['variant']) for r in runs] == [
        ('debc', '400 / 500 A, anti-windup on'), ('debc', '400 / 500 A, anti-windup off'),
        ('adaptive', '400 / 500 A, anti-windup on'),
        ('adaptive', '400 / 500 A, anti-windup off'),
        ('smc', '400 / 500 A'), ('computed_torque', '400 / 500 A')]
    limits = PlantLimits(effort=(400.0, 500.0))
    for run in runs:
        _assert_equals_offline(run, 1201)
        gains = {} if 'anti-windup' not in run['variant'] else \
            {'anti_windup': run['variant'].endswith('on')}
        expected = summarize(simulate(run['controller'], 'disturbed', duration=duration,
                                      gains=gains, limits=limits), limits)
        assert run['scenario']['time_saturated'] == pytest.approx(
            expected['time_saturated'], rel=1e-9, abs=0.0)
        assert run['scenario']['recovery_time'] == pytest.approx(expected['recovery_time'])
    debc_on, debc_off = runs[0], runs[1]
    # docs/derivation.md: with its anti-windup DEBC leaves the start-up saturation within
    # 0.23 s; without it the estimate winds up and tracking is lost.
    assert debc_on['scenario']['recovery_time'] < 0.3
    assert debc_off['scenario']['recovery_time'] is None
    assert debc_off['metrics']['rms_error_steady_phi'] > \
        100.0 * debc_on['metrics']['rms_error_steady_phi']
    text = report.read_text()
    assert '| debc (400 / 500 A, anti-windup off) | disturbed | ROS |' in text
    assert '- time at the current limit: ' in text


def test_saturation_limits_must_be_positive(tmp_path: Path):
    out = _experiment(tmp_path, '--saturation', '0:500', timeout=60)
    assert out.returncode == 2 and 'Traceback' not in out.stderr
    assert "--saturation '0:500': want U1:U2 with both limits > 0 (A)" in out.stderr


def test_outage_scenario_brakes_recovers_and_reports_reacquisition(tmp_path: Path):
    """--realtime --outage: the bag holds the brake while the controller is gone, then tracking."""
    from debc_ros import contract
    from debc_ros.bag import read_run
    report = _report_of(_experiment(tmp_path, '--realtime', '--duration', '14', '--outage',
                                    '2:3', timeout=300))
    (run,) = json.loads((report.parent / 'metrics.json').read_text())['runs']
    note = run['note']
    run_dir = (report.parent / run['bag']).parent
    logs = '\n'.join(f'--- {log.name}\n{log.read_text()[-1500:]}'
                     for log in sorted(run_dir.glob('*.log')))
    assert 'controller killed at t = ' in note and 'braked, restarted at t = ' in note, note
    assert 're-acquired at t = ' in note, f'{note}\n{logs}'
    status = read_run(report.parent / run['bag']).status
    state, time_, braking = (status.column(k) for k in ('state', 'time', 'braking'))
    killed = float(note.split('killed at t = ')[1].split(' s')[0])
    resumed = float(note.split('commanding again at t = ')[1].split(' s')[0])
    back = float(note.split('re-acquired at t = ')[1].split(' s')[0])
    timeout = state == contract.PlantState.COMMAND_TIMEOUT
    running = state == contract.PlantState.RUNNING
    assert timeout.any() and np.all(braking[timeout] == 1.0)
    # The watchdog trips 0.1 s after the last command and holds until commands return.
    tripped = time_[timeout].min()
    assert killed < tripped <= killed + 0.2, logs
    assert np.all(timeout[(time_ >= tripped) & (time_ < resumed)]), logs
    # The status sent at the resume instant may first report the trip that this very step
    # ended (a timeout is reported even when it begins and ends within one call), then running;
    # the last status of that instant and the next one after it both say running.
    at_resume = np.flatnonzero(np.abs(time_ - resumed) <= 1e-3)
    assert not len(at_resume) or running[at_resume[-1]], logs
    assert running[np.flatnonzero(time_ > resumed + 1e-3)[0]], logs
    # A restarted controller's first second may hold one more short trip on a loaded two-core
    # machine (a CI run: 0.23 s, 0.36 s after its first command; a participant joining the loop
    # stalls it, docs/nodes.md "Fast DDS"); it clears, and tracking is re-acquired.
    later = timeout[time_ >= resumed].astype(int)
    assert np.count_nonzero(np.diff(later) == 1) <= 1, logs
    assert running[-1] and np.all(running[time_ > back]), logs
    assert resumed < back < 14.0


def test_compare_runs_the_fair_presets_beside_the_defaults_with_overlays(tmp_path: Path):
    """--compare: default and fair presets, each equal to the offline simulator, overlaid."""
    report = _report_of(_experiment(tmp_path, '--compare', '--controllers', 'debc',
                                    '--duration', '0.5', timeout=600))
    data = json.loads((report.parent / 'metrics.json').read_text())
    runs = data['runs']
    assert [(r['controller'], r['preset'], r['case']) for r in runs] == [
        ('debc', '', 'nominal'), ('debc', '', 'disturbed'),
        ('debc', 'fair', 'nominal'), ('debc', 'fair', 'disturbed')]
    for run in runs:
        _assert_equals_offline(run, 501)
    # The fair preset is another law: its runs differ from the default's.
    assert runs[3]['metrics']['rms_error_phi'] != runs[1]['metrics']['rms_error_phi']
    assert set(data['preset_verdicts']) == {'fair'}
    text = report.read_text()
    assert '| debc (fair preset) | disturbed | ROS |' in text
    for stem in ('tracking_error_nominal', 'input_nominal', 'tracking_error_disturbed',
                 'input_disturbed'):
        assert f'![{stem}]({stem}.png)' in text and (report.parent / f'{stem}.png').is_file()


def test_a_run_description_reaches_the_nodes_and_equals_its_twin_to_the_last_bit(tmp_path):
    """A Run of our own (arm, reference, x_0, gains, rate, namespace) through run_case."""
    import yaml

    from debc_ros.apps.cli import Progress
    from debc_ros.apps.experiment import Monitor, run_case
    from debc_ros.bag import read_run
    from debc_ros.core.disturbance import AxisDisturbance, Disturbance, Sinusoid
    from debc_ros.core.model import ArmParameters, PlantLimits
    from debc_ros.core.reference import JointSinusoid, SinusoidReference
    from debc_ros.core.run import Run
    from debc_ros.core.simulator import simulate
    run = Run('adaptive', Disturbance(phi=AxisDisturbance((Sinusoid(15.0, 0.7, 0.2),)),
                                      ell=AxisDisturbance(constant=3.0)),
              preset='fair', gains={'observer_gain': 30.0}, rate=500.0, duration=1.0,
              plant=ArmParameters(alpha_m=0.4, k_s=0.9), x0=(3.0, 0.0, 1.1, 0.0),
              reference=SinusoidReference(ell=JointSinusoid(0.15, 1.5, 1.05)),
              limits=PlantLimits((0.6, 1.4), (450.0, 550.0)), mode='lockstep', namespace='arm')
    monitor = Monitor(run.namespace)
    try:
        summary = run_case(run, tmp_path / 'run', monitor, Progress())
        with pytest.raises(ValueError, match="namespace ''"):
            run_case(run.replace(namespace=''), tmp_path / 'root', monitor, Progress())
    finally:
        monitor.close()
    # Every setting on disk beside the bag, as the nodes were given them.
    stored = yaml.safe_load((tmp_path / 'run' / 'parameters.yaml').read_text())
    for node, values in run.node_parameters().items():
        assert stored[f'/arm/{node}']['ros__parameters'] == values
    twin = simulate(run)
    assert twin.failure is None and twin.settings['delay_steps'] == 0
    states = read_run(summary.bag).joint_states
    stamps, first = np.unique(states.stamp, return_index=True)   # each state once, in order
    n = len(twin.t)
    np.testing.assert_array_equal(np.round(stamps[:n] * run.rate), np.arange(n))
    np.testing.assert_array_equal(states.position[first[:n]], twin.x[:, [0, 2]])
    np.testing.assert_array_equal(states.velocity[first[:n]], twin.x[:, [1, 3]])
    assert summary.offline == twin.metrics.as_dict()
    assert summary.preset == 'fair' and summary.settings == run.settings()
