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
The topic contract between nodes, bags and tools, without ROS (docs/interfaces.md).

Topic names and types, element labels, the plant's states and the two array layouts live here
once; nodes, the bag reader, the experiment and the tests import them.

Topic names are written as they resolve in the root namespace (``/joint_states``); nodes
create them relative (:func:`relative`), so a node started in a namespace (``-r __ns:=/a``)
uses ``/a/joint_states`` and so on, and remapping applies as usual. A bag holds each run's
topics under its namespace (:func:`namespaces`, :func:`in_namespace`).

Windowed layout (``/reference``, ``/controller/telemetry``, ``/plant_simulator/disturbance``):
one message carries ``n`` consecutive samples as rows of a 2-D array,
``layout.dim = [("sample", n, n * m), (<m comma-separated column names>, m, m)]``,
``data_offset = 0``, row-major: element ``(i, j)`` is ``data[i * m + j]``. Column 0 is always
``t``, the plant time of the sample in s (0 at the plant's first state; see
:data:`PLANT_TIME_NOTE`).

Stamped layout (status topics; bags recorded before windows also carry it on the three topics
above): one sample, ``data_offset = 1``, ``data[0]`` = stamp in s, ``dim = [(<names>, n, n)]``.
"""

from __future__ import annotations

from enum import IntEnum
import math
from typing import NamedTuple, Sequence

import numpy as np

__all__ = ['CLOCK', 'COMMANDS', 'CONTROLLER_STATUS', 'CONTROLLER_STATUS_LABELS',
           'DIAGNOSTICS_OLD', 'DISTURBANCE', 'DISTURBANCE_LABELS', 'in_namespace', 'JOINT_NAMES',
           'JOINT_STATES', 'labelled_values', 'LATCHED_TOPICS', 'LayoutError',
           'LOCKSTEP_COMMAND_TIMEOUT', 'lockstep_plant_settings', 'LOOP_STATS_LABELS',
           'LOOP_STATS_OLD', 'MARKERS', 'namespaces', 'normalize_namespace', 'ORIGIN_SOURCES',
           'PAPER_CONTROLLER', 'PAPER_PLANT', 'parse_labels', 'parse_window', 'PLANT_STATUS',
           'PLANT_STATUS_LABELS', 'PlantState', 'PlantStatus', 'PUBLISHED_BY', 'publishers',
           'RECORDER_LAG', 'RECORDER_STATUS', 'REFERENCE', 'REFERENCE_LABELS', 'relative',
           'ROBOT_DESCRIPTION', 'RUN_TOPICS', 'SAMPLE_DIM', 'sample_time', 'SUBSCRIBED_BY',
           'subscribers', 'TELEMETRY', 'TIME', 'TRACKING', 'TRACKING_LABELS', 'TYPES',
           'window_dims']

JOINT_NAMES = ('phi', 'ell')

JOINT_STATES = '/joint_states'
REFERENCE = '/reference'
COMMANDS = '/controller/commands'
TELEMETRY = '/controller/telemetry'
DISTURBANCE = '/plant_simulator/disturbance'
PLANT_STATUS = '/plant_simulator/status'
CONTROLLER_STATUS = '/controller/status'
MARKERS = '/controller/markers'
TRACKING = '/controller/tracking'
ROBOT_DESCRIPTION = '/robot_description'
RECORDER_STATUS = '/recorder/status'
CLOCK = '/clock'
# Per-sample topics of bags recorded before the windowed layout; still read.
DIAGNOSTICS_OLD = '/controller/diagnostics'
LOOP_STATS_OLD = '/controller/loop_stats'

JOINT_STATE_TYPE = 'sensor_msgs/msg/JointState'
ARRAY_TYPE = 'std_msgs/msg/Float64MultiArray'
CLOCK_TYPE = 'rosgraph_msgs/msg/Clock'
MARKERS_TYPE = 'visualization_msgs/msg/MarkerArray'
STRING_TYPE = 'std_msgs/msg/String'

TYPES = {JOINT_STATES: JOINT_STATE_TYPE, REFERENCE: ARRAY_TYPE, COMMANDS: ARRAY_TYPE,
         TELEMETRY: ARRAY_TYPE, DISTURBANCE: ARRAY_TYPE, PLANT_STATUS: ARRAY_TYPE,
         CONTROLLER_STATUS: ARRAY_TYPE, MARKERS: MARKERS_TYPE, TRACKING: ARRAY_TYPE,
         ROBOT_DESCRIPTION: STRING_TYPE,
         RECORDER_STATUS: ARRAY_TYPE, CLOCK: CLOCK_TYPE, DIAGNOSTICS_OLD: ARRAY_TYPE,
         LOOP_STATS_OLD: ARRAY_TYPE}

# The node that publishes each topic of a run.
PUBLISHED_BY = {JOINT_STATES: 'plant_simulator', DISTURBANCE: 'plant_simulator',
                PLANT_STATUS: 'plant_simulator', CLOCK: 'plant_simulator',
                ROBOT_DESCRIPTION: 'plant_simulator', MARKERS: 'controller',
                TRACKING: 'controller',
                REFERENCE: 'trajectory_generator', COMMANDS: 'controller',
                TELEMETRY: 'controller', CONTROLLER_STATUS: 'controller',
                RECORDER_STATUS: 'recorder'}

# The nodes of a run that subscribe each topic, and when: '' always, or only in 'realtime', in
# 'lockstep', or in a 'recorded lockstep' run (the plant paced by the recorder, recorder_lag > 0,
# as lockstep_plant_settings(recorded=True) sets). The recorder takes every RUN_TOPICS topic
# (and /clock when told to record it, besides its time source's on simulated time: not listed).
# The trajectory generator follows /clock in lockstep and the two origins in realtime. The
# launcher derives the plant's wait_for_* counts and its readiness waits from this.
SUBSCRIBED_BY = {JOINT_STATES: (('controller', ''), ('recorder', '')),
                 REFERENCE: (('controller', ''), ('recorder', '')),
                 COMMANDS: (('plant_simulator', ''), ('recorder', '')),
                 PLANT_STATUS: (('controller', ''), ('trajectory_generator', 'realtime'),
                                ('recorder', '')),
                 CONTROLLER_STATUS: (('trajectory_generator', 'realtime'), ('recorder', '')),
                 TELEMETRY: (('recorder', ''),), DISTURBANCE: (('recorder', ''),),
                 TRACKING: (('recorder', ''),), MARKERS: (('recorder', ''),),
                 ROBOT_DESCRIPTION: (('recorder', ''),),
                 RECORDER_STATUS: (('plant_simulator', 'recorded lockstep'),),
                 CLOCK: (('trajectory_generator', 'lockstep'),)}


def subscribers(topic: str, nodes: Sequence[str], mode: str) -> tuple[str, ...]:
    """Those of nodes that subscribe a topic in a run of this mode (SUBSCRIBED_BY)."""
    def applies(when: str) -> bool:
        if when == 'recorded lockstep':
            return mode == 'lockstep' and 'recorder' in nodes
        return when in ('', mode)
    return tuple(node for node, when in SUBSCRIBED_BY.get(topic, ())
                 if node in nodes and applies(when))


def publishers(topics: Sequence[str], nodes: Sequence[str]) -> int:
    """
    Count the topics among these that the nodes publish (PUBLISHED_BY): a recorder's matches.

    The controller's markers and tracking count: they exist while its display_rate > 0.
    """
    return sum(PUBLISHED_BY.get(topic) in nodes for topic in topics)


# Published reliable and transient local (the last message kept for late joiners, like a latched
# ROS 1 topic); subscribers that need the last one subscribe so too.
LATCHED_TOPICS = (CONTROLLER_STATUS, ROBOT_DESCRIPTION)

# What a run consists of: the recorder's default selection.
RUN_TOPICS = (JOINT_STATES, REFERENCE, COMMANDS, TELEMETRY, DISTURBANCE, PLANT_STATUS,
              CONTROLLER_STATUS, TRACKING, MARKERS, ROBOT_DESCRIPTION)


def relative(topic: str) -> str:
    """Give the name a node creates for a contract topic: relative, resolved in its namespace."""
    return topic.lstrip('/')


def normalize_namespace(namespace: str) -> str:
    """Give a namespace as a prefix: '' for the root, else '/a' or '/a/b' (no trailing slash)."""
    namespace = namespace.strip().strip('/')
    return f'/{namespace}' if namespace else ''


def in_namespace(topic: str, namespace: str) -> str:
    """Give a contract topic's name in a namespace ('/a', '' or '/' for the root)."""
    return normalize_namespace(namespace) + topic


def namespaces(topics: Sequence[str]) -> list[str]:
    """List the namespaces that hold a run's states in these topics: '' is the root."""
    found = {t[:-len(JOINT_STATES)] for t in topics if t.endswith(JOINT_STATES)}
    return sorted(found)


TIME = 't'
SAMPLE_DIM = 'sample'

PLANT_TIME_NOTE = (
    'plant time: 0 at the state the first command answered (x_0), k / rate at step k; in '
    "lockstep it equals the states' stamps, in realtime stamp = origin + plant time")

# Reference columns after t: derivative i of joint j (rad, m; rad/s, m/s; rad/s^2, m/s^2).
REFERENCE_LABELS = ('phi_d', 'ell_d', 'phi_d_dot', 'ell_d_dot', 'phi_d_ddot', 'ell_d_ddot')
DISTURBANCE_LABELS = ('w_phi', 'w_ell')
# Loop statistics per sample: s of wall clock except the counters (cumulative counts).
LOOP_STATS_LABELS = ('period', 'exec_time', 'latency', 'arrival', 'overruns', 'stale_states',
                     'skipped', 'ref_offset', 'withheld')


class PlantState(IntEnum):
    """``state`` of ``/plant_simulator/status``."""

    WAITING = 0
    RUNNING = 1
    COMMAND_TIMEOUT = 2
    STOPPED = 3
    FINISHED = 4

    @property
    def description(self) -> str:
        return _STATE_TEXT[self]


_STATE_TEXT = {
    PlantState.WAITING: 'waiting for the first command',
    PlantState.RUNNING: 'running',
    PlantState.COMMAND_TIMEOUT: 'command timeout: timeout action applied',
    PlantState.STOPPED: 'stopped after a plant state error',
    PlantState.FINISHED: 'finished at end_time, every state acknowledged',
}


class PlantStatus(NamedTuple):
    """
    ``/plant_simulator/status`` by name; its labels are these fields, in this order.

    Counters count since the plant started (``resets`` included); the rest are as noted.
    """

    state: float                 # a PlantState
    origin: float                # stamp (s) of plant time 0, NaN until the plant runs
    time: float                  # plant time (s) of the newest state
    commands: float
    rejected_nonfinite: float
    rejected_length: float
    watchdog_trips: float
    steps: float
    late_ticks: float
    missed_steps: float
    held_commands: float
    saturated_steps: float
    contact_steps: float
    resets: float
    discarded_after_reset: float
    contact: float               # -1 at the lower end stop, +1 at the upper, 0 free
    braking: float               # 1 while the brake holds the arm (timeout_action brake)
    # Realtime: s after a grid instant until which the plant waits for that period's command
    # (0 in lockstep).
    latch_delay: float

    @classmethod
    def from_labelled(cls, values: dict[str, float]) -> PlantStatus:
        """Take values by label; one a plant of an older layout did not send is NaN."""
        return cls(*(float(values.get(name, math.nan)) for name in cls._fields))

    @property
    def waiting(self) -> bool:
        return self.state == PlantState.WAITING


PLANT_STATUS_LABELS = PlantStatus._fields

# Status of the controller (stamped, labelled; transient local, so a node that joins late gets
# the last one): origin = stamp (s) of plant time 0 as the controller uses it, NaN until known.
# With the package's plant it is the plant's origin; with any other robot (no plant status) it
# is the stamp of the first state the controller answered, which is plant time 0 (the
# trajectory generator follows it). source: ORIGIN_SOURCES.index of where it came from.
CONTROLLER_STATUS_LABELS = ('origin', 'source')
ORIGIN_SOURCES = ('none', 'plant status', 'first answered state')

# What a viewer plots (stamped, labelled, at the controller's display_rate): e = q - q_d of the
# state it answered (rad, m) and the input it sent (A).
TRACKING_LABELS = ('e_phi', 'e_ell', 'u1', 'u2')


# Lockstep runs: a late command on a loaded machine must not count as a dead controller (the run
# would stop being deterministic), and a recorded run never lets the plant get more than
# RECORDER_LAG states ahead of what the recorder wrote (well below the topics' depth, 1000).
LOCKSTEP_COMMAND_TIMEOUT = 5.0
RECORDER_LAG = 300


# Plant parameters of the paper's model: no end stops, no current limits (the reproduction, the
# comparison experiment and the offline simulator's default).
PAPER_PLANT = {'ell_limits': [], 'effort_limits': []}
# ... and the controller parameter that tells the laws the same (no current limits).
PAPER_CONTROLLER = {'effort_limits': []}


def lockstep_plant_settings(subscribers: int = 0, recorded: bool = False) -> dict:
    """
    Plant parameters of a lockstep run: launch file, experiment, tests and benchmarks use these.

    subscribers: /joint_states subscribers (controller, recorder, ...) to wait for before x_0.
    """
    settings = {'mode': 'lockstep', 'command_timeout': LOCKSTEP_COMMAND_TIMEOUT}
    if subscribers:
        settings['wait_for_subscribers'] = subscribers
    if recorded:
        settings['recorder_lag'] = RECORDER_LAG
    return settings


class LayoutError(ValueError):
    """A multi-array did not carry the layout its topic promises."""


def window_dims(columns: Sequence[str], rows: int) -> tuple[tuple[str, int, int], ...]:
    """Give the ``layout.dim`` of a window of ``rows`` samples with these columns (t first)."""
    m = len(columns)
    return ((SAMPLE_DIM, rows, rows * m), (','.join(columns), m, m))


def parse_labels(label: str) -> tuple[str, ...]:
    """Column names of a comma-separated label; LayoutError for empty or repeated names."""
    names = tuple(part.strip() for part in label.split(',')) if label else ()
    if not all(names) or len(set(names)) != len(names):
        msg = f'label {label!r} does not list distinct element names'
        raise LayoutError(msg)
    return names


def labelled_values(dims: Sequence[tuple[str, int, int]], data_offset: int,
                    data: Sequence[float]) -> dict[str, float]:
    """Values by name of a stamped, labelled one-dimension array (the status topics)."""
    if len(dims) != 1 or data_offset != 1:
        msg = f'not a stamped one-dimension array: dims {list(dims)}, data_offset {data_offset}'
        raise LayoutError(msg)
    names = parse_labels(dims[0][0])
    if len(data) != 1 + len(names):
        msg = f'stamped array has {len(data) - 1} values for {len(names)} label(s)'
        raise LayoutError(msg)
    return dict(zip(names, data[1:]))


def parse_window(dims: Sequence[tuple[str, int, int]], data_offset: int,
                 data: Sequence[float] | np.ndarray) -> tuple[tuple[str, ...], np.ndarray]:
    """
    (column names, rows (n, m)) of a windowed array; LayoutError for any other layout.

    Rows keep their values as sent (NaN included); the caller decides what is usable.
    """
    if len(dims) != 2 or dims[0][0] != SAMPLE_DIM or data_offset != 0:
        msg = (f'not a window: dims {list(dims)}, data_offset {data_offset} '
               f'(expected [("{SAMPLE_DIM}", n, n*m), (names, m, m)], data_offset 0)')
        raise LayoutError(msg)
    (_, n, stride), (label, m, inner) = dims
    names = parse_labels(label)
    if len(names) != m or inner != m or stride != n * m or names[0] != TIME:
        msg = f'window layout is inconsistent: {list(dims)} for columns {names}'
        raise LayoutError(msg)
    values = np.asarray(data, dtype=float)
    if values.size != n * m:
        msg = f'window carries {values.size} values for {n} x {m}'
        raise LayoutError(msg)
    return names, values.reshape(n, m)


def sample_time(stamp_ns: int, period_ns: int, period: float) -> float:
    """
    Float seconds of a stamp, computed as k * period on the sample grid.

    The offline simulator's sample k is at ``k * period``; computing the time the same way here
    makes lockstep runs equal to it to the last bit. Off the grid, plain stamp seconds.
    """
    k, rest = divmod(stamp_ns, period_ns)
    return k * period if rest == 0 else stamp_ns / 1_000_000_000
