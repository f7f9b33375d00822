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
The launcher: real processes, their groups, logs and resource usage; the contract's readiness.

The process tests need no ROS; the last ones start a run with launcher.Launch and count, from a
probe, the subscriptions the contract (SUBSCRIBED_BY) says each node makes.
"""

import os
from pathlib import Path
import signal
import sys
import time

from debc_ros import contract
from debc_ros.nodes import launcher
import node_harness as harness
import pytest

nodes, probe = harness.nodes, harness.probe


def python(code: str, tmp_path: Path, name: str = 'child', **options) -> launcher.Process:
    return launcher.Process([sys.executable, '-c', code], tmp_path / f'{name}.log', **options)


def wait_for_file(path: Path, timeout: float = 20.0) -> str:
    deadline = time.monotonic() + timeout
    while not path.exists() or not path.read_text():
        assert time.monotonic() < deadline, f'{path} never written'
        time.sleep(0.01)
    return path.read_text()


def test_stop_kills_a_child_that_ignores_sigint_and_says_so(tmp_path):
    ready = tmp_path / 'ready'
    child = python('import signal, time, pathlib\n'
                   'signal.signal(signal.SIGINT, signal.SIG_IGN)\n'
                   f'pathlib.Path({str(ready)!r}).write_text("1")\n'
                   'time.sleep(60)', tmp_path)
    wait_for_file(ready)
    started = time.monotonic()
    assert child.stop(signal.SIGINT, timeout=0.5) == -signal.SIGKILL
    assert child.forced and not child.alive()
    assert time.monotonic() - started < 10.0


def test_stop_of_a_child_that_exits_on_sigint_is_not_forced(tmp_path):
    ready = tmp_path / 'ready'
    child = python('import time, pathlib\n'
                   f'pathlib.Path({str(ready)!r}).write_text("1")\n'
                   'try:\n    time.sleep(60)\nexcept KeyboardInterrupt:\n    raise SystemExit(7)',
                   tmp_path)
    wait_for_file(ready)
    assert child.stop() == 7 and not child.forced and child.returncode == 7


def test_a_group_signal_reaches_a_grandchild(tmp_path):
    pid_file, got = tmp_path / 'grandchild.pid', tmp_path / 'got'
    code = ('import os, signal, time, pathlib\n'
            'if os.fork() == 0:\n'
            '    def on_term(*_):\n'
            f'        pathlib.Path({str(got)!r}).write_text("SIGTERM")\n'
            '        os._exit(0)\n'
            '    signal.signal(signal.SIGTERM, on_term)\n'
            f'    pathlib.Path({str(pid_file)!r}).write_text(str(os.getpid()))\n'
            '    time.sleep(60)\n'
            '    os._exit(1)\n'
            'signal.signal(signal.SIGTERM, signal.SIG_IGN)\n'
            'time.sleep(60)')
    with python(code, tmp_path) as child:
        grandchild = int(wait_for_file(pid_file))
        assert os.getpgid(grandchild) == child.pid != os.getpgid(0)
        child.send(signal.SIGTERM)
        assert wait_for_file(got) == 'SIGTERM'
        assert child.alive(), 'the child ignores SIGTERM'
    assert child.returncode == -signal.SIGKILL


def test_the_log_holds_stdout_and_stderr_and_stdin_is_empty(tmp_path):
    child = python('import sys\nprint("to stdout", flush=True)\n'
                   'print("to stderr", file=sys.stderr, flush=True)\n'
                   'print("stdin:", repr(sys.stdin.read()))', tmp_path)
    assert child.wait(30) == 0
    text = child.log_text()
    assert 'to stdout' in text and 'to stderr' in text and "stdin: ''" in text


def test_wait4_gives_the_peak_rss_and_cpu_of_the_finished_process(tmp_path):
    child = python('block = bytearray(80_000_000)\nsum(range(3_000_000))', tmp_path)
    assert child.peak_rss_mb != child.peak_rss_mb   # NaN while it runs
    assert child.wait(60) == 0
    assert child.peak_rss_mb > 80.0 and child.cpu_seconds > 0.0


def test_env_changes_set_and_unset_variables(tmp_path, monkeypatch):
    monkeypatch.setenv('DEBC_LAUNCHER_GONE', 'here')
    monkeypatch.setenv('DEBC_LAUNCHER_KEPT', 'kept')
    child = python('import os\nprint([os.environ.get(n) for n in ("DEBC_LAUNCHER_GONE", '
                   '"DEBC_LAUNCHER_KEPT", "DEBC_LAUNCHER_NEW")])', tmp_path,
                   env={'DEBC_LAUNCHER_GONE': None, 'DEBC_LAUNCHER_NEW': 'new'}, cwd=tmp_path)
    assert child.wait(30) == 0
    assert "[None, 'kept', 'new']" in child.log_text()


def test_wait_times_out_with_the_process_named(tmp_path):
    with python('import time\ntime.sleep(60)', tmp_path, name='sleeper') as child:
        with pytest.raises(TimeoutError, match='sleeper still running after 0.2 s'):
            child.wait(0.2)
        assert child.alive()


def test_ros_values_render_as_the_nodes_read_them():
    assert launcher.ros_value(True) == 'true' and launcher.ros_value(False) == 'false'
    assert launcher.ros_value([]) == '[]'
    assert launcher.ros_value([400, 500]) == '[400, 500]'
    assert launcher.ros_value([400.0, 0.1]) == '[400.0, 0.1]'
    assert launcher.ros_value(['phi', 'ell']) == '[phi, ell]'
    assert launcher.ros_value(1e-7) == '1e-07' and launcher.ros_value(3) == '3'
    assert launcher.ros_value('debc') == 'debc'
    command = launcher.node_command('controller', {'rate': 500.0, 'controller_type': 'smc'},
                                    namespace='a/', args=('--x',), params_file='/tmp/p.yaml')
    assert command[1:] == ['-m', 'debc_ros.nodes.controller', '--x', '--ros-args', '-r',
                           '__ns:=/a', '--params-file', '/tmp/p.yaml', '-p', 'rate:=500.0',
                           '-p', 'controller_type:=smc']


class _Graph:
    """A stand-in for an observer's rclpy node: an empty graph."""

    subscriptions = ()

    def count_subscribers(self, topic: str) -> int:
        return 0


class _Observer:
    node = _Graph()

    def spin(self, seconds: float) -> None:
        time.sleep(seconds)


def test_a_node_that_exits_during_start_up_is_named_with_its_log(tmp_path):
    def start(node: launcher.Node, namespace: str) -> launcher.Process:
        return python('import sys\nsys.exit(3)', tmp_path, name=node.module)

    launch = launcher.Launch(_Observer(), tmp_path, start=start)
    with pytest.raises(launcher.LaunchError) as error:
        launch.start([launcher.Node('controller')])
    text = str(error.value)
    assert 'controller exited with status 3 while waiting for' in text
    assert str(tmp_path / 'controller.log') in text


def test_a_wait_that_times_out_names_the_last_started_and_their_logs(tmp_path):
    def start(node: launcher.Node, namespace: str) -> launcher.Process:
        return python('import time\ntime.sleep(60)', tmp_path, name=node.module)

    launch = launcher.Launch(_Observer(), tmp_path, timeout=0.5, start=start)
    with launch, pytest.raises(launcher.LaunchError) as error:
        launch.start([launcher.Node('controller')])
    text = str(error.value)
    assert 'timed out after 0.5 s waiting for 1 subscriber(s) of /joint_states' in text
    assert f'controller: {tmp_path / "controller.log"}' in text
    assert all(not p.alive() for p in launch.processes)


def test_a_launch_refuses_a_node_that_is_not_part_of_a_run(tmp_path):
    with pytest.raises(ValueError, match='replay'):
        launcher.Launch(_Observer(), tmp_path).start([launcher.Node('replay')])


def _counts(probe, launch) -> dict[str, tuple[int, int]]:
    """(seen, expected) subscriber counts of every contract topic."""
    found = {}
    for topic in contract.SUBSCRIBED_BY:
        expected = (len(contract.subscribers(topic, launch.modules, launch.mode))
                    + launch.observer_subscriptions(topic))
        found[topic] = (probe.node.count_subscribers(launch.topic(topic)), expected)
    return found


@pytest.mark.ros
@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_a_launched_run_subscribes_what_the_contract_says(nodes, probe, tmp_path, mode):
    """Counted from outside: each node's subscriptions, as SUBSCRIBED_BY gives them."""
    from sensor_msgs.msg import JointState
    states = probe.subscribe('/ns/joint_states', JointState)
    launch = launcher.Launch(
        probe, mode=mode, namespace='/ns',
        start=lambda node, ns: nodes(node.module, *node.args,
                                     ros_args=launcher.namespace_args(ns), **node.params))
    # The recorder on the wall clock and without --clock: /clock is the generator's alone.
    launch.start([launcher.Node('recorder', {}, ('-o', str(tmp_path / 'bag'))),
                  launcher.Node('trajectory_generator'), launcher.Node('controller'),
                  launcher.Node('plant_simulator')])
    assert launch.modules == list(launcher.START_ORDER)
    harness.wait_until(lambda: len(states) > 0, harness.DISCOVERY_TIMEOUT, 'a state')
    try:
        harness.wait_until(lambda: all(seen == want for seen, want in
                                       _counts(probe, launch).values()),
                           harness.DISCOVERY_TIMEOUT, 'the contract counts')
    finally:
        print(mode, _counts(probe, launch))
    counts = _counts(probe, launch)
    # Spot checks that the contract is not empty where it matters.
    assert counts[contract.JOINT_STATES][1] == 3            # controller, recorder, probe
    assert counts[contract.PLANT_STATUS][1] == (3 if mode == 'realtime' else 2)
    assert counts[contract.RECORDER_STATUS][1] == (1 if mode == 'lockstep' else 0)
    launch.stop()
    assert all(p.returncode == 0 for p in launch.processes), launch.processes
