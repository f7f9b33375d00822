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
Two loops in one ROS graph, each in its own namespace (``-r __ns:=/a``), as a user starts them.

Cross-talk would show at once: in lockstep each plant steps once per command, so a state or a
command of the other loop would change the run. Each loop must equal the offline simulator to
the last bit, nothing may appear on the root names, and the recorder of one namespace records
that loop alone.
"""

import json
from pathlib import Path
import signal
import subprocess
import sys

from debc_ros import contract
from debc_ros.bag.analyze import analyze
from debc_ros.bag.reader import read_run
from debc_ros.core.simulator import simulate
import node_harness as harness
import numpy as np
import pytest


nodes, probe = harness.nodes, harness.probe

pytestmark = pytest.mark.ros

DURATION = 1.5
LAWS = {'/a': 'debc', '/b': 'smc'}


def test_two_namespaced_loops_run_side_by_side_without_cross_talk(nodes, probe, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray
    root_states = probe.subscribe(contract.JOINT_STATES, JointState)
    root_commands = probe.subscribe(contract.COMMANDS, Float64MultiArray)
    diagnostics = probe.subscribe('/diagnostics', DiagnosticArray)
    bag = tmp_path / 'a_bag'
    recorder = nodes('recorder', '-o', str(bag), '--namespace', 'a')
    both = tmp_path / 'both'
    recorder_both = nodes('recorder', '-o', str(both), '--namespace', 'a', '/b')
    runs = {ns: harness.LockstepRun(nodes, probe, law, namespace=ns) for ns, law in LAWS.items()}
    for run in runs.values():
        run.wait_for_time(DURATION)
    for run in runs.values():
        run.stop(signal.SIGINT)
    assert recorder.stop() == 0, 'recorder exit status'
    assert recorder_both.stop() == 0, 'exit status of the recorder of /a and /b'

    for ns, run in runs.items():
        states = run.samples(DURATION)
        x = np.array([(m.position[0], m.velocity[0], m.position[1], m.velocity[1])
                      for _, m, _ in states])
        u = np.array(run.command_values(len(states)))
        sim = simulate(LAWS[ns], 'disturbed', duration=DURATION, rate=harness.RATE,
                       delay_steps=0)
        np.testing.assert_array_equal(x, sim.x, err_msg=f'{ns}: states')
        np.testing.assert_array_equal(u, sim.u, err_msg=f'{ns}: commands')
    assert (len(root_states), len(root_commands)) == (0, 0), 'messages on the root names'
    assert probe.node.count_publishers(contract.JOINT_STATES) == 0

    names = {s.name for m in diagnostics.messages() for s in m.status}
    assert {'a/plant_simulator: arm', 'b/plant_simulator: arm', 'a/controller: law',
            'b/controller: law'} <= names, names

    # The recorder started with --namespace a holds /a's loop and nothing of /b's: each state it
    # wrote is the simulator's at that state's stamp (it may have joined after x_0).
    run = read_run(bag)
    assert run.namespace == '/a'
    assert all(topic.startswith('/a/') for topic in run.topics), sorted(run.topics)
    states = run.joint_states
    k = np.round(states.stamp * harness.RATE).astype(int)
    sim = simulate('debc', 'disturbed', duration=DURATION, rate=harness.RATE, delay_steps=0)
    inside = k <= round(DURATION * harness.RATE)
    assert inside.sum() > 0 and k.max() >= round(DURATION * harness.RATE), 'recorded states'
    np.testing.assert_array_equal(states.position[inside], sim.x[k[inside]][:, [0, 2]])
    assert analyze(bag, figures=False).namespace == '/a'

    # One recorder of both loops, one bag; `analyze --compare` reports them side by side, each
    # run's metrics those of its namespace's own analysis.
    for ns, law in LAWS.items():
        states = read_run(both, namespace=ns).joint_states
        k = np.round(states.stamp * harness.RATE).astype(int)
        sim = simulate(law, 'disturbed', duration=DURATION, rate=harness.RATE, delay_steps=0)
        inside = k <= round(DURATION * harness.RATE)
        assert inside.sum() > 0, f'{ns}: recorded states'
        np.testing.assert_array_equal(states.position[inside], sim.x[k[inside]][:, [0, 2]],
                                      err_msg=f'{ns} in the shared bag')
    out = subprocess.run([sys.executable, '-m', 'debc_ros.bag.analyze', str(both), '--compare',
                          '-o', str(tmp_path / 'compared')], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0 and 'Traceback' not in out.stderr, out.stderr
    report = Path(out.stdout.strip().split('report: ')[-1])
    summary = json.loads((report.parent / 'metrics.json').read_text())
    assert [(r['controller'], r['note']) for r in summary['runs']] == \
        [('debc', 'namespace /a'), ('smc', 'namespace /b')]
    for r, ns in zip(summary['runs'], LAWS):
        alone = analyze(both, tmp_path / f'alone{ns[1:]}', namespace=ns, figures=False)
        assert r['metrics'] == alone.metrics, ns
    text = report.read_text()
    assert '| debc | disturbed | ROS |' in text and '| smc | disturbed | ROS |' in text
    # adaptive did not run: the claims that name it are not judged.
    assert 'not judged' in text and '![tracking_error_disturbed]' in text


def test_one_recorder_paces_lockstep_loops_in_two_namespaces(nodes, probe, tmp_path):
    """
    Pace both loops by one recorder that reports in each namespace.

    Each recorded lockstep plant waits for the recorder's acknowledgements on recorder/status
    in its own namespace: the one recorder of /a and /b must report in both, or neither plant
    gets past its first recorder_lag steps. Every state of both loops is in the one bag.
    """
    from std_msgs.msg import Float64MultiArray
    end = 1.0
    statuses = {ns: probe.subscribe(contract.in_namespace(contract.PLANT_STATUS, ns),
                                    Float64MultiArray) for ns in LAWS}
    bag = tmp_path / 'paced'
    recorder = nodes('recorder', '-o', str(bag), '--namespace', *LAWS)
    loops = []
    for ns, law in LAWS.items():
        ros_args = ('-r', f'__ns:={ns}')
        clock = ('-r', f'/clock:={ns}/clock')
        loops += [nodes('plant_simulator', ros_args=ros_args, case='disturbed', end_time=end,
                        **contract.lockstep_plant_settings(2, recorded=True)),
                  nodes('controller', ros_args=ros_args + clock, mode='lockstep',
                        controller_type=law, use_sim_time=True),
                  nodes('trajectory_generator', ros_args=ros_args + clock, mode='lockstep',
                        use_sim_time=True)]

    def finished(ns: str) -> bool:
        last = statuses[ns].last()
        return last is not None and last.data[1] == contract.PlantState.FINISHED

    for ns in LAWS:
        harness.wait_until(lambda ns=ns: finished(ns), harness.RUN_TIMEOUT,
                           f'the plant of {ns} to finish at t = {end} s')
    for process in loops:
        process.send(signal.SIGINT)
    for process in loops:
        assert process.wait() == 0, f'{process.module} exit status'
    assert recorder.stop() == 0, 'recorder exit status'
    for ns in LAWS:
        states = read_run(bag, namespace=ns).joint_states
        # x_0 (re-sent until the first command) and every state to t = end, once each.
        assert sorted(set(np.round(states.stamp * harness.RATE).astype(int))) == \
            list(range(round(end * harness.RATE) + 1)), ns
