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

"""What the process benchmarks share: a private ROS domain, CPU, peak memory and steal time."""

import fcntl
import os
from pathlib import Path
import tempfile
import time

from debc_ros.nodes.launcher import Process

TICK = os.sysconf('SC_CLK_TCK')


def claim_domain() -> tuple[int, object]:
    """Lock a ROS domain id the way the test suite does, so the two never share one."""
    for domain in range(201, 1, -1):
        handle = open(f'/tmp/debc_ros_test_domain_{domain}.lock', 'w')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        return domain, handle
    raise RuntimeError('no free ROS domain id')


def cpu_seconds(pid: int) -> float:
    """Return user plus system CPU time (s) of a process, from /proc."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def steal_seconds() -> dict[int, float]:
    """
    Return each CPU's steal time (s) from /proc/stat: time the hypervisor ran something else.

    A virtual CPU that is stolen for a few milliseconds stops every process on it, which a
    1 kHz loop sees as a late tick or a late command; it is the machine's share, not ours.
    """
    steal = {}
    for line in Path('/proc/stat').read_text().splitlines():
        name, *fields = line.split()
        if name.startswith('cpu') and name != 'cpu' and len(fields) >= 8:
            steal[int(name[3:])] = int(fields[7]) / TICK
    return steal


def peak_rss_run(command: list[str], cwd: Path) -> dict:
    """
    Run a command to its end: exit status, wall time, peak RSS (MB, from wait4) and output.

    The launcher's Process reaps it with wait4 and keeps its output in a file while it runs, so
    a chatty command cannot fill a pipe and stall. out: its first lines, err: the output's end.
    """
    with tempfile.TemporaryDirectory() as tmp:
        started = time.monotonic()
        child = Process(command, Path(tmp) / 'output.log', cwd=cwd)
        code = child.wait()
        seconds = time.monotonic() - started
        text = child.log_text()
        return {'exit': code, 'seconds': round(seconds, 2),
                'peak_rss_mb': round(child.peak_rss_mb, 1),
                'out': text.strip().splitlines()[:6], 'err': text[-500:]}
