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
Reading a run into numpy: ``read_run`` against a straightforward rosbags loop.

Writes a 60 s, 1 kHz bag (/joint_states, /reference, /controller/commands,
/controller/diagnostics, wire CDR from rosbags) with the package's writer, then times
(a) rosbags ``AnyReader`` + ``deserialize_cdr`` per message, appending to lists and building
numpy arrays at the end, and (b) ``read_run``. Both results are compared before timing counts.
Prints JSON; best of ``--repeats`` runs each.
"""

import argparse
import json
from pathlib import Path
import tempfile
import time

from debc_ros.bag.reader import read_run
from debc_ros.bag.synthetic import write_synthetic_run
import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores

TOPICS = ('/joint_states', '/reference', '/controller/commands', '/controller/diagnostics')


def rosbags_loop(path: Path) -> dict[str, dict[str, np.ndarray]]:
    """Decode every message with rosbags and collect the same arrays read_run gives."""
    store = get_typestore(Stores.ROS2_JAZZY)
    cols: dict[str, dict[str, list]] = {t: {} for t in TOPICS}
    with AnyReader([path], default_typestore=store) as reader:
        for conn, log_time, raw in reader.messages():
            msg = store.deserialize_cdr(raw, conn.msgtype)
            c = cols[conn.topic]
            c.setdefault('t', []).append(log_time * 1e-9)
            if conn.msgtype == 'sensor_msgs/msg/JointState':
                stamp = msg.header.stamp
                c.setdefault('stamp', []).append(stamp.sec + stamp.nanosec * 1e-9)
                c.setdefault('position', []).append(msg.position)
                c.setdefault('velocity', []).append(msg.velocity)
                c.setdefault('effort', []).append(msg.effort)
            else:
                offset = msg.layout.data_offset
                c.setdefault('stamp', []).append(msg.data[0] if offset else np.nan)
                c.setdefault('labels', []).append(
                    tuple(d.label for d in msg.layout.dim))
                c.setdefault('values', []).append(msg.data[offset:])
    out: dict[str, dict[str, np.ndarray]] = {}
    for topic, c in cols.items():
        out[topic] = {k: (np.array(v) if k != 'values' else v) for k, v in c.items()}
    return out


def best_of(fn, repeats: int) -> tuple[float, object]:
    best, result = float('inf'), None
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - start)
    return best, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--duration', type=float, default=60.0, help='bag length, s')
    parser.add_argument('--repeats', type=int, default=3)
    options = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / 'bench'
        start = time.perf_counter()
        counts = write_synthetic_run(path, options.duration, topics=TOPICS,
                                     switch_at=options.duration / 2)
        write_s = time.perf_counter() - start
        messages = sum(counts.values())
        size = sum(f.stat().st_size for f in path.iterdir())
        t_rosbags, ref = best_of(lambda: rosbags_loop(path), options.repeats)
        t_ours, run = best_of(lambda: read_run(path), options.repeats)
    js = run.joint_states
    assert np.array_equal(js.position, ref['/joint_states']['position'])
    assert np.array_equal(js.stamp, ref['/joint_states']['stamp'])
    assert np.array_equal(run.reference.values, np.array(ref['/reference']['values']))
    print(json.dumps({
        'benchmark': 'bag_read',
        'duration_s': options.duration,
        'messages': messages,
        'bag_bytes': size,
        'write_s': round(write_s, 3),
        'rosbags_anyreader_s': round(t_rosbags, 4),
        'read_run_s': round(t_ours, 4),
        'rosbags_messages_per_s': round(messages / t_rosbags),
        'read_run_messages_per_s': round(messages / t_ours),
        'speedup': round(t_rosbags / t_ours, 2),
        'goal_speedup': 5.0,
    }, indent=1))


if __name__ == '__main__':
    main()
