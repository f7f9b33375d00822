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
Apply each known one-line breakage to a scratch copy of HEAD and run the tests that catch it.

The changes are ones the suite once let pass (docs/testing.md); each must now fail. Run from the
repository root: ``.venv/bin/python tools/one_line_changes.py`` (a few minutes; exit status 1
if any change survives). Every change runs in a detached git worktree that is removed after.
"""

from __future__ import annotations

import os
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile

# (what breaks, file, original text, broken text, tests that must fail)
CHANGES = (
    ('a runtime gain change is ignored', 'debc_ros/nodes/controller.py',
     'self.law.set_gains(**gains)', 'pass', ['test/nodes/test_node_claims.py']),
    ('non-finite commands are published', 'debc_ros/nodes/controller.py',
     'if not (math.isfinite(u1) and math.isfinite(u2)):', 'if False:',
     ['test/nodes/test_node_claims.py']),
    ('period and latency swapped in the loop statistics', 'debc_ros/nodes/controller.py',
     'period, done - start, latency,', 'latency, done - start, period,',
     ['test/nodes/test_node_claims.py']),
    ("the realtime plant's catch-up of missed periods dropped", 'debc_ros/nodes/plant_loop.py',
     'for i in range(due):', 'for i in range(min(due, 1)):',
     ['test/nodes/test_plant_loop.py']),
    ('the recorder drops one /joint_states message', 'debc_ros/nodes/recorder.py',
     '            writer.write(topic.connection, stamp, data)\n',
     "            if topic.name == '/joint_states' and topic.count == 100:\n"
     '                topic.count += 1\n'
     '                return\n'
     '            writer.write(topic.connection, stamp, data)\n',
     ['test/test_experiment.py::test_single_lockstep_run_gives_bag_report_and_offline_match']),
    ('the experiment compares with the wrong delay', 'debc_ros/apps/experiment.py',
     "delay_steps=0 if mode == 'lockstep' else 1", "delay_steps=1 if mode == 'lockstep' else 1",
     ['test/test_experiment.py::test_single_lockstep_run_gives_bag_report_and_offline_match']),
    ('replay ignores --rate', 'debc_ros/nodes/replay.py', "rate = self.options['rate']",
     'rate = 1.0', ['test/nodes/test_replay.py']),
)


def main() -> int:
    repo = Path.cwd()
    survived = []
    with tempfile.TemporaryDirectory(prefix='one_line_') as tmp:
        for what, path, old, new, tests in CHANGES:
            copy = Path(tmp) / 'src'
            subprocess.run(['git', 'worktree', 'add', '--detach', str(copy), 'HEAD'], cwd=repo,
                           check=True, capture_output=True)
            try:
                target = copy / path
                text = target.read_text()
                if text.count(old) != 1:
                    print(f'{what}: the original line is gone from {path}; update CHANGES')
                    survived.append(what)
                    continue
                target.write_text(text.replace(old, new))
                env = {**os.environ, 'PYTHONPATH': str(copy)}
                out = subprocess.run([sys.executable, '-m', 'pytest', '-q', '-x', '-p',
                                      'no:cacheprovider', *tests], cwd=copy, env=env,
                                     capture_output=True, text=True)
                last = (out.stdout.strip().splitlines() or [''])[-1]
                verdict = 'caught' if out.returncode != 0 else 'NOT CAUGHT'
                print(f'{what}: {verdict} ({last})', flush=True)
                if out.returncode == 0:
                    survived.append(what)
            finally:
                subprocess.run(['git', 'worktree', 'remove', '--force', str(copy)], cwd=repo,
                               capture_output=True)
                shutil.rmtree(copy, ignore_errors=True)
    print('every change caught' if not survived else f'not caught: {", ".join(survived)}')
    return 1 if survived else 0


if __name__ == '__main__':
    sys.exit(main())
