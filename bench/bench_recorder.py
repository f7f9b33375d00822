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
Recorder CPU use at 1 kHz: process CPU time over wall time while a replay feeds it.

A synthetic run (the six run topics at 1 kHz, ``--duration`` s) is played by the replay node
into the recorder, once per rclpy executor. CPU time (user + system, from /proc) is taken when
the replay starts playing and when it has sent its last message. Also reports messages lost
(sent minus recorded). Prints JSON. Runs on a private ROS_DOMAIN_ID, localhost only.
"""

import argparse
import json
import os
from pathlib import Path
import signal
import sys
import tempfile
import time

from common import claim_domain, cpu_seconds
from debc_ros.bag.reader import open_bag
from debc_ros.bag.synthetic import write_synthetic_run
from debc_ros.contract import RUN_TOPICS
from debc_ros.nodes.launcher import Process

ROOT = Path(__file__).resolve().parents[1]


def wait_line(process: Process, marker: str, timeout: float) -> str:
    """Wait until a line of the process's log holds marker; give that line."""
    deadline = time.monotonic() + timeout
    while True:
        lines = process.log_text().splitlines()
        found = next((line for line in lines if marker in line), None)
        if found is not None:
            return found
        if not process.alive() or time.monotonic() > deadline:
            seen = [line.strip() for line in lines[-3:]]
            raise RuntimeError(f'replay never printed {marker!r}: {" | ".join(seen)}')
        time.sleep(0.01)


def measure(source: Path, out: Path, executor: str, env: dict) -> dict:
    rec = Process([sys.executable, '-m', 'debc_ros.nodes.recorder', '-o', str(out),
                   '--executor', executor], out.with_suffix('.log'), cwd=ROOT, env=env,
                  stop_timeout=60.0)
    play = Process([sys.executable, '-m', 'debc_ros.nodes.replay', str(source)],
                   out.with_name(out.name + '.replay.log'), cwd=ROOT, env=env)
    try:
        wait_line(play, ']: playing', 60)
        cpu0, cpu0_play, wall0 = cpu_seconds(rec.pid), cpu_seconds(play.pid), time.monotonic()
        wait_line(play, ']: sent ', 600)
        cpu1, cpu1_play, wall1 = cpu_seconds(rec.pid), cpu_seconds(play.pid), time.monotonic()
        play.wait(60)
    finally:
        play.kill()
        rec.stop(signal.SIGINT)
    sent = open_bag(source).message_count
    recorded = open_bag(out).message_count
    wall = wall1 - wall0
    return {
        'recorder_cpu_fraction': round((cpu1 - cpu0) / wall, 3),
        'replay_cpu_fraction': round((cpu1_play - cpu0_play) / wall, 3),
        'wall_s': round(wall, 3),
        'messages_sent': sent,
        'messages_recorded': recorded,
        'lost': sent - recorded,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--duration', type=float, default=10.0, help='seconds of playback')
    parser.add_argument('--rate', type=float, default=1000.0, help='messages/s per topic')
    options = parser.parse_args()
    domain, lock = claim_domain()
    env = {'ROS_DOMAIN_ID': str(domain), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
           'ROS_LOCALHOST_ONLY': None}
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        source = Path(tmp) / 'source'
        write_synthetic_run(source, options.duration, options.rate, topics=RUN_TOPICS)
        for executor in ('events', 'single'):
            results[executor] = measure(source, Path(tmp) / f'rec_{executor}', executor, env)
    lock.close()
    print(json.dumps({
        'benchmark': 'recorder_cpu',
        'topics': len(RUN_TOPICS),
        'rate_hz': options.rate,
        'messages_per_s': round(len(RUN_TOPICS) * options.rate),
        'cores': os.cpu_count(),
        'executors': results,
    }, indent=1))


if __name__ == '__main__':
    main()
