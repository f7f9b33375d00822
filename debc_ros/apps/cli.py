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
What the command-line apps share.

The progress display, Ctrl-C handling, the Dask session and the error convention (``error:
<reason>`` on stderr, exit status 2; 130 when interrupted).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from typing import Any, Callable

__all__ = ['dask_client', 'fail', 'hold_sigint', 'interrupted', 'Progress', 'shut_down']


def fail(message: object) -> int:
    """Print the one-line error of a command and return its exit status."""
    print(f'error: {message}', file=sys.stderr)
    return 2


def interrupted(message: object) -> int:
    """Print what a Ctrl-C left behind and return the exit status of an interrupted command."""
    print(message, file=sys.stderr)
    return 130


class Progress:
    """
    One display for every app: rewritten in place on a terminal, a few lines otherwise.

    ``update`` draws a bar of done / total (sweep, tune); ``run`` a run's plant time against its
    duration (experiment); ``line`` a message between them.
    """

    def __init__(self, total: float = 0, stream=sys.stderr, label: str = '',
                 unit: str = 'runs') -> None:
        self.total, self.stream, self.start = total, stream, time.monotonic()
        self.label, self.unit = label, unit
        self.tty = stream.isatty()
        self._step = -1        # the tenth (bar) or quarter (run) last written without a tty
        self._width = 0

    def _show(self, text: str, step: int) -> None:
        if self.tty:
            self.stream.write('\r' + text.ljust(self._width))
            self._width = max(self._width, len(text))
        elif step != self._step:
            self._step = step
            self.stream.write(text + '\n')
        self.stream.flush()

    def update(self, done: int, note: str = '') -> None:
        elapsed = time.monotonic() - self.start
        fraction = done / self.total if self.total else 1.0
        bar = '#' * int(30 * fraction)
        self._show(f'{self.label} [{bar:<30}] {done}/{self.total} {self.unit}, {elapsed:.1f} s'
                   + (f' {note}' if note else ''), int(10 * fraction))

    def run(self, label: str, t: float, duration: float, wall: float) -> None:
        speed = t / wall if wall > 0 else 0.0
        self._show(f'{label}: t = {t:6.2f} / {duration:g} s ({speed:4.2f}x real time)',
                   int(4 * t / duration) if duration > 0 else 4)

    def line(self, text: str) -> None:
        if self.tty:
            self.stream.write('\r' + ' ' * self._width + '\r')
        self.stream.write(text + '\n')
        self.stream.flush()
        self._step = -1

    def close(self) -> None:
        if self.tty:
            self.stream.write('\n')
            self.stream.flush()


def _ignore_sigint_in_children(start: Callable[[], Any]) -> Any:
    """Start processes with SIGINT ignored, so Ctrl-C on the terminal stops only this one."""
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        return start()
    finally:
        signal.signal(signal.SIGINT, previous)


def shut_down(client, cluster, cancel: list) -> None:
    """Cancel what is pending and close the client and the cluster, whatever fails."""
    try:
        if cancel:
            client.cancel(cancel)
        client.close()
        if cluster is not None:
            cluster.close()
    except Exception:  # noqa: B902 - a failing shutdown must not hide the results
        pass


def hold_sigint() -> Callable[[], None]:
    """Ignore SIGINT until the returned function is called (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    return lambda: signal.signal(signal.SIGINT, previous)


def dask_client(scheduler: str | None, workers: int | None):
    """Connect to a scheduler by address, or start an embedded LocalCluster (one per core)."""
    import logging

    from distributed import Client, LocalCluster
    if scheduler:
        return Client(scheduler, timeout=30), None
    n = workers or os.cpu_count() or 1
    # Workers log errors of shutdown races (a heartbeat to a closed scheduler); a task's own
    # error comes back through its future.
    cluster = _ignore_sigint_in_children(lambda: LocalCluster(
        n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
        silence_logs=logging.CRITICAL))
    return Client(cluster), cluster
