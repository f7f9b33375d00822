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

"""Start recorder, replay and feed processes for the bag node tests, and stop them by signal."""

from __future__ import annotations

import json
from pathlib import Path
import subprocess
import sys
import time
from typing import Callable

from debc_ros.nodes import launcher

ROOT = Path(__file__).resolve().parents[2]
FEED = Path(__file__).with_name('run_feed.py')


_LIVE: list[Process] = []


class Process(launcher.Process):
    """A node in its own session (launcher.Process), so a signal reaches it as from a terminal."""

    def __init__(self, args: list[str], log: Path) -> None:
        super().__init__([sys.executable, *args], log, cwd=ROOT, stop_timeout=30.0)
        _LIVE.append(self)

    def wait(self, timeout: float | None = 30.0) -> int:
        """Wait for the exit; on a timeout kill the group and raise TimeoutError."""
        try:
            return super().wait(timeout)
        except TimeoutError:
            self.kill()
            raise

    def output(self) -> str:
        return self.log_text()


def reap() -> None:
    """Kill what a failed test left running, so no stale node joins the next test's graph."""
    while _LIVE:
        _LIVE.pop().kill()


def recorder(output: Path, *args: str) -> Process:
    return Process(['-m', 'debc_ros.nodes.recorder', '-o', str(output), *args],
                   output.with_name(output.name + '.recorder.log'))


def replay(bag: Path, log: Path, *args: str) -> Process:
    return Process(['-m', 'debc_ros.nodes.replay', str(bag), *args], log)


def feed(topics: list[str], count: int, rate: float = 1000.0, *args: str) -> dict:
    """Publish ``count`` rounds once the recorder matched; return the feed's final report."""
    proc = subprocess.run([sys.executable, str(FEED), '--topics', *topics, '--count', str(count),
                           '--rate', str(rate), *args],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    return report


def wait_until(condition: Callable[[], bool], timeout: float, what: str) -> None:
    """Poll a condition (not a fixed sleep): fail with ``what`` if it never holds."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f'timed out waiting for {what}')
        time.sleep(0.05)
