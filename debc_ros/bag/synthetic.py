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
Synthetic runs with the topic contract's layouts, for tests and benchmarks without a plant.

The signals are smooth, plausible tracking data (a reference, a state lagging it, inputs and a
disturbance), serialized with rosbags to the exact CDR bytes a Fast DDS publisher puts on the
wire.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from debc_ros.contract import (COMMANDS, DISTURBANCE, DISTURBANCE_LABELS, JOINT_STATES,
                               LOOP_STATS_LABELS, PLANT_STATUS, PLANT_STATUS_LABELS, REFERENCE,
                               REFERENCE_LABELS, TELEMETRY, TIME, window_dims)
from debc_ros.contract import TYPES as CONTRACT_TYPES
import numpy as np
from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability
from rosbags.interfaces import QosTime
from rosbags.typesys import get_typestore, Stores

from .writer import Writer

__all__ = ['DEFAULT_QOS', 'copy_to_sqlite3', 'write_simulated_run', 'write_synthetic_run']

_INFINITE = QosTime(9223372036, 854775807)

#: What Fast DDS reports for a default rclpy publisher (history is not sent over discovery).
DEFAULT_QOS = Qos(QosHistory.UNKNOWN, 0, QosReliability.RELIABLE, QosDurability.VOLATILE,
                  _INFINITE, _INFINITE, QosLiveliness.AUTOMATIC, _INFINITE, False)


class _Serializer:
    """Build wire CDR of the contract's messages."""

    def __init__(self) -> None:
        self.store = get_typestore(Stores.ROS2_JAZZY)
        types = self.store.types
        self._time = types['builtin_interfaces/msg/Time']
        self._header = types['std_msgs/msg/Header']
        self._joint_state = types['sensor_msgs/msg/JointState']
        self._array = types['std_msgs/msg/Float64MultiArray']
        self._layout = types['std_msgs/msg/MultiArrayLayout']
        self._dim = types['std_msgs/msg/MultiArrayDimension']
        self._clock = types['rosgraph_msgs/msg/Clock']

    def _stamp(self, t: float):  # noqa: ANN202 - rosbags' generated type
        # The fraction is rounded apart from the seconds (t * 1e9 loses ns past 2**53 ns), and
        # a fraction that rounds up to a whole second carries into sec.
        sec = int(np.floor(t))
        carry, nanosec = divmod(int(round((t - sec) * 1e9)), 1_000_000_000)
        return self._time(sec=sec + carry, nanosec=nanosec)

    def joint_state(self, t: float, q: np.ndarray, dq: np.ndarray, u: np.ndarray) -> bytes:
        msg = self._joint_state(
            header=self._header(stamp=self._stamp(t), frame_id=''), name=['phi', 'ell'],
            position=np.asarray(q, float), velocity=np.asarray(dq, float),
            effort=np.asarray(u, float))
        return bytes(self.store.serialize_cdr(msg, CONTRACT_TYPES['/joint_states']))

    def array(self, dims: list[tuple[str, int, int]], data: np.ndarray, offset: int) -> bytes:
        layout = self._layout(
            dim=[self._dim(label=label, size=size, stride=stride) for label, size, stride in dims],
            data_offset=offset)
        msg = self._array(layout=layout, data=np.asarray(data, float))
        return bytes(self.store.serialize_cdr(msg, 'std_msgs/msg/Float64MultiArray'))

    def clock(self, t: float) -> bytes:
        return bytes(self.store.serialize_cdr(self._clock(clock=self._stamp(t)),
                                              'rosgraph_msgs/msg/Clock'))


def write_synthetic_run(
    path: Path | str,
    duration: float = 5.0,
    rate: float = 1000.0,
    *,
    topics: tuple[str, ...] = ('/joint_states', '/reference', '/controller/commands',
                               '/controller/diagnostics', '/plant_simulator/disturbance'),
    switch_at: float | None = None,
    compression: str = 'none',
    start: float = 100.0,
    window: int = 0,
    max_file_size: int = 0,
    max_file_duration: float = 0.0,
) -> dict[str, int]:
    """
    Write a run of ``duration`` s at ``rate`` Hz starting at bag time ``start`` s.

    With ``switch_at`` the diagnostics labels change at that time, as when the controller is
    switched. ``window`` > 0 writes /reference, /controller/telemetry and the disturbance in the
    windowed layout (rows keyed by plant time, origin ``start`` on /plant_simulator/status, as
    a realtime run does); 0 writes the older per-sample layout. ``max_file_size`` (bytes) and
    ``max_file_duration`` (s) split the bag as the recorder does. Returns the number of
    messages written per topic.
    """
    options = {'compression': compression, 'max_file_size': max_file_size,
               'max_file_duration': max_file_duration}
    if window > 0:
        return _write_windowed(path, duration, rate, topics, switch_at, options, start,
                               window)
    ser = _Serializer()
    step = 1.0 / rate
    count = int(round(duration * rate))
    counts = dict.fromkeys(topics, 0)
    with Writer(path, **options) as writer:
        conns = {topic: writer.add_topic(topic, CONTRACT_TYPES[topic],
                                         offered_qos_profiles=[DEFAULT_QOS])
                 for topic in topics}
        for k in range(count):
            t = k * step
            stamp = start + t
            ns = int(round(stamp * 1e9))
            q_d = np.array([np.pi + 0.3 * np.sin(t), 0.5 + 0.1 * np.sin(0.5 * t)])
            dq_d = np.array([0.3 * np.cos(t), 0.05 * np.cos(0.5 * t)])
            ddq_d = np.array([-0.3 * np.sin(t), -0.025 * np.sin(0.5 * t)])
            lag = 0.05 * np.exp(-t)
            q = q_d + lag
            u = np.array([np.cos(t), 0.2 * np.sin(t)])
            w = np.array([0.2 * np.sin(2 * t), 0.1 * np.cos(3 * t)])
            payload: dict[str, bytes] = {}
            if '/clock' in conns:
                payload['/clock'] = ser.clock(stamp)
            if '/joint_states' in conns:
                payload['/joint_states'] = ser.joint_state(stamp, q, dq_d, u)
            if '/reference' in conns:
                payload['/reference'] = ser.array(
                    [('derivative', 3, 6), ('joint', 2, 2)],
                    np.concatenate(([stamp], q_d, dq_d, ddq_d)), 1)
            if '/controller/commands' in conns:
                payload['/controller/commands'] = ser.array([], u, 0)
            if '/controller/diagnostics' in conns:
                if switch_at is not None and t >= switch_at:
                    label, values = 's_phi,s_ell', lag * np.ones(2)
                else:
                    label, values = 'w_hat_phi,w_hat_ell,e_phi,e_ell', np.concatenate(
                        (0.95 * w, [lag, lag]))
                payload['/controller/diagnostics'] = ser.array(
                    [(label, values.size, values.size)], np.concatenate(([stamp], values)), 1)
            if '/controller/loop_stats' in conns:
                payload['/controller/loop_stats'] = ser.array(
                    [('period_ms,compute_ms', 2, 2)], np.array([stamp, 1.0, 0.05]), 1)
            if '/plant_simulator/disturbance' in conns:
                payload['/plant_simulator/disturbance'] = ser.array(
                    [('w_phi,w_ell', 2, 2)], np.concatenate(([stamp], w)), 1)
            for topic, data in payload.items():
                writer.write(conns[topic], ns, data)
                counts[topic] += 1
    return counts


def _signals(t: float) -> tuple[np.ndarray, ...]:
    """q_d, dq_d, ddq_d, q, u, w and the tracking lag of the synthetic run at plant time t."""
    q_d = np.array([np.pi + 0.3 * np.sin(t), 0.5 + 0.1 * np.sin(0.5 * t)])
    dq_d = np.array([0.3 * np.cos(t), 0.05 * np.cos(0.5 * t)])
    ddq_d = np.array([-0.3 * np.sin(t), -0.025 * np.sin(0.5 * t)])
    lag = 0.05 * np.exp(-t)
    u = np.array([np.cos(t), 0.2 * np.sin(t)])
    w = np.array([0.2 * np.sin(2 * t), 0.1 * np.cos(3 * t)])
    return q_d, dq_d, ddq_d, q_d + lag, u, w, lag


def _write_windowed(path: Path | str, duration: float, rate: float, topics: tuple[str, ...],
                    switch_at: float | None, options: dict, start: float,
                    window: int) -> dict[str, int]:
    ser = _Serializer()
    step = 1.0 / rate
    count = int(round(duration * rate))
    counts = dict.fromkeys(topics, 0)
    rows: dict[str, list[np.ndarray]] = {topic: [] for topic in topics}
    columns: dict[str, tuple[str, ...]] = {}
    with Writer(path, **options) as writer:
        conns = {topic: writer.add_topic(topic, CONTRACT_TYPES[topic],
                                         offered_qos_profiles=[DEFAULT_QOS])
                 for topic in topics}

        def put(topic: str, ns: int, data: bytes) -> None:
            writer.write(conns[topic], ns, data)
            counts[topic] += 1

        def flush(topic: str, ns: int) -> None:
            if rows[topic]:
                block = np.array(rows[topic])
                put(topic, ns, ser.array(list(window_dims(columns[topic], len(block))),
                                         block.ravel(), 0))
                rows[topic] = []

        def add(topic: str, names: tuple[str, ...], row: np.ndarray, ns: int) -> None:
            if topic not in conns:
                return
            if columns.get(topic) != names:
                flush(topic, ns)
                columns[topic] = names
            rows[topic].append(row)
            if len(rows[topic]) >= window:
                flush(topic, ns)

        for k in range(count):
            t = k * step
            ns = int(round((start + t) * 1e9))
            q_d, dq_d, ddq_d, q, u, w, lag = _signals(t)
            if k % 100 == 0 and PLANT_STATUS in conns:
                put(PLANT_STATUS, ns, ser.array(
                    [(','.join(PLANT_STATUS_LABELS), len(PLANT_STATUS_LABELS),
                      len(PLANT_STATUS_LABELS))],
                    [start + t, 1.0, start, t, *([0.0] * (len(PLANT_STATUS_LABELS) - 3))], 1))
            if JOINT_STATES in conns:
                put(JOINT_STATES, ns, ser.joint_state(start + t, q, dq_d, u))
            if COMMANDS in conns:
                put(COMMANDS, ns, ser.array([], u, 0))
            add(REFERENCE, (TIME, *REFERENCE_LABELS),
                np.concatenate(([t], q_d, dq_d, ddq_d)), ns)
            if switch_at is not None and t >= switch_at:
                names, diag = ('s_phi', 's_ell'), lag * np.ones(2)
            else:
                names = ('w_hat_phi', 'w_hat_ell', 'e_phi', 'e_ell')
                diag = np.concatenate((0.95 * w, [lag, lag]))
            stats = np.zeros(len(LOOP_STATS_LABELS))
            stats[:4] = (1e-3, 5e-5, 4e-4, 1e-4)   # period, exec_time, latency, arrival
            add(TELEMETRY, (TIME, *names, *LOOP_STATS_LABELS),
                np.concatenate(([t], diag, stats)), ns)
            add(DISTURBANCE, (TIME, *DISTURBANCE_LABELS), np.concatenate(([t], w)), ns)
        end = int(round((start + count * step) * 1e9))
        for topic in rows:
            if topic in columns:
                flush(topic, end)
    return counts


def copy_to_sqlite3(source: Path | str, target: Path | str) -> None:
    """Copy a bag's messages into a sqlite3 rosbag2 bag, the storage before Jazzy."""
    from rosbags.rosbag2 import StoragePlugin, Writer as Rosbag2Writer

    from .reader import open_bag
    bag = open_bag(source, whole=True)
    store = get_typestore(Stores.ROS2_JAZZY)
    with Rosbag2Writer(target, version=8, storage_plugin=StoragePlugin.SQLITE3) as writer:
        conns = {name: writer.add_connection(name, info.msgtype, typestore=store)
                 for name, info in bag.topics.items()}
        for message in bag.messages():
            writer.write(conns[message.topic], message.log_time, message.data)


def write_simulated_run(path: Path | str, result: Any, reference: Callable | None = None, *,
                        compression: str = 'none') -> dict[str, int]:
    """
    Write a ``debc_ros.core.simulator.SimResult`` as the lockstep nodes publish it.

    State k is stamped t_k and its ``effort`` is the input applied during the step that ended
    there (zero for the first state); the reference sample, the command u_k, the diagnostics and
    the true disturbance of instant k carry stamp t_k. ``reference`` (default: the paper's
    sinusoid, as ``simulate`` uses) gives the reference derivatives the result does not keep.
    Since the last state has no next input, the analysis of a result of n + 1 steps reproduces
    the metrics of the same simulation run for n steps. Returns the messages per topic.
    """
    if reference is None:
        from debc_ros.core.reference import SinusoidReference
        reference = SinusoidReference()
    ser = _Serializer()
    topics = ('/joint_states', '/reference', '/controller/commands', '/controller/diagnostics',
              '/plant_simulator/disturbance')
    counts = dict.fromkeys(topics, 0)
    label = ','.join(result.diagnostic_labels)
    with Writer(path, compression=compression) as writer:
        conns = {topic: writer.add_topic(topic, CONTRACT_TYPES[topic],
                                         offered_qos_profiles=[DEFAULT_QOS])
                 for topic in topics}
        for k, t in enumerate(result.t):
            t = float(t)
            ns = int(round(t * 1e9))
            x = result.x[k]
            effort = result.u[k - 1] if k else np.zeros(2)
            ref = reference(t)
            diag = np.asarray(result.diagnostics[k], float)
            payload = {
                '/joint_states': ser.joint_state(t, x[[0, 2]], x[[1, 3]], effort),
                '/reference': ser.array([('derivative', 3, 6), ('joint', 2, 2)],
                                        np.array([t, *ref.flat()]), 1),
                '/controller/commands': ser.array([], result.u[k], 0),
                '/controller/diagnostics': ser.array([(label, diag.size, diag.size)],
                                                     np.concatenate(([t], diag)), 1),
                '/plant_simulator/disturbance': ser.array([('w_phi,w_ell', 2, 2)],
                                                          np.concatenate(([t], result.w[k])), 1),
            }
            for topic, data in payload.items():
                writer.write(conns[topic], ns, data)
                counts[topic] += 1
    return counts
