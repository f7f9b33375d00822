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
The generator and the controller drive a robot that is not the package's plant.

The robot (standin_robot.py, plain rclpy) publishes only JointState, with its joints in another
order, a joint more and jittered stamps, and takes only efforts: no plant status, no clock. Plant
time 0 is the state the controller answers first (its ~/status says so, and the generator
follows it); every state gets a command, the bag of the run analyses, and the arm tracks as the
offline simulator's with one sample of delay does.
"""

import json
from pathlib import Path
import signal
import sys

from debc_ros import contract
from debc_ros.bag.analyze import analyze
from debc_ros.bag.reader import read_run
from debc_ros.contract import ORIGIN_SOURCES
from debc_ros.core.simulator import simulate
from debc_ros.nodes import launcher
import node_harness as harness
import numpy as np
import pytest


nodes, probe = harness.nodes, harness.probe

pytestmark = pytest.mark.ros

ROBOT = Path(__file__).with_name('standin_robot.py')
COMMANDED = 5.0      # s of commanded motion
# The done-when bound of the issue, for a 15 s run: within 2x the offline loop's steady error.
WITHIN = 2.0


@pytest.fixture
def robot(tmp_path):
    started: list[launcher.Process] = []

    def start(*args: str) -> launcher.Process:
        # A user's robot: Fast DDS defaults.
        env = {'PYTHONPATH': str(harness.ROOT), 'PYTHONUNBUFFERED': '1',
               'FASTRTPS_DEFAULT_PROFILES_FILE': None}
        process = launcher.Process([sys.executable, str(ROBOT), *args],
                                   tmp_path / f'robot-{len(started)}.log', name='robot',
                                   env=env, cwd=harness.ROOT,
                                   stop_timeout=harness.EXIT_TIMEOUT)
        started.append(process)
        return process

    yield start
    for process in started:
        process.kill()
        print(f'----- stand-in robot log -----\n{process.log_text()}')


@pytest.mark.parametrize('rate,jitter', [(1000.0, 200.0), (500.0, 250.0)])
def test_a_robot_without_the_plant_is_driven_and_tracks(nodes, probe, robot, tmp_path, rate,
                                                        jitter):
    from std_msgs.msg import Float64MultiArray
    bag = tmp_path / 'bag'
    standin = robot('--rate', str(rate), '--names', 'wrist,ell,phi', '--jitter', str(jitter))
    commands = probe.subscribe(contract.COMMANDS, Float64MultiArray)
    recorder = nodes('recorder', '-o', str(bag))
    controller = nodes('controller', rate=rate)
    probe.wait_for_subscriber(contract.JOINT_STATES, 2)       # the controller and the recorder
    probe.wait_for_subscriber(contract.REFERENCE, 2)
    probe.wait_matched(commands)
    generator = nodes('trajectory_generator', rate=rate)
    harness.wait_until(lambda: len(commands) >= COMMANDED * rate, harness.RUN_TIMEOUT,
                       f'{COMMANDED * rate:.0f} commands', poll=0.05)
    standin.stop(signal.SIGINT)
    assert not standin.forced, 'the stand-in robot did not exit on SIGINT'
    # Its one line on stdout, among its log lines on stderr.
    report = json.loads(next(line for line in reversed(standin.log_text().splitlines())
                             if line.startswith('{')))
    for process in (generator, controller, recorder):
        assert process.stop() == 0, f'{process.module} exit status'

    # One command per state, as a separate subscriber counts them: one for each state the robot
    # published while it moved (a few of the last were answered after it stopped), and at most
    # one for each x_0 it held before. The robot itself applies the newest only.
    assert report['fault'] is None and report['rejected'] == 0, report
    sent = len(commands)
    assert report['states'] - 10 <= sent <= report['states'] + report['held'], (sent, report)
    run = read_run(bag, required=(contract.CONTROLLER_STATUS, contract.TELEMETRY))
    status = run.get(contract.CONTROLLER_STATUS)
    known = np.isfinite(status.column('origin'))
    assert known.any() and len(set(status.column('origin')[known])) == 1, status.values
    assert set(status.column('source')[known]) == {ORIGIN_SOURCES.index('first answered state')}
    stats = run.loop_stats
    assert stats.column('stale_states')[-1] == 0, 'a jittered state fell on a used instant'
    assert stats.column('withheld')[-1] == 0

    # Plant time 0 is the first answered state: analyze aligns the bag on it, and the arm
    # tracks as well as the offline loop with one sample of delay.
    result = analyze(bag, figures=False)
    ours = result.metrics['rms_error_steady_phi']
    model = simulate('debc', 'disturbed', duration=COMMANDED, rate=rate,
                     delay_steps=1).metrics.rms_error_steady[0]
    print(f'{rate:g} Hz: steady RMS e_phi {ours:.3e} rad, model {model:.3e} rad, '
          f'{ours / model:.2f}x; robot {report}')
    assert ours <= WITHIN * model, (ours, model)
