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
Read recorded runs without ROS: raw messages for replay, numpy arrays for analysis.

Works on bags from this package's recorder and from ``ros2 bag record`` (MCAP storage, CDR),
closed or not: a directory without metadata.yaml, or a lone ``.mcap`` whose writer was killed,
is read up to its last complete record and reported as not closed.

Messages keep the order in which they were recorded. Times are seconds: ``t`` is the bag's
receive time (the recorder's node clock), ``stamp`` the time carried by the message itself.

Multi-array topics whose labels change during a run (the controller was switched) are kept in
one table: ``names`` is the union of element names in order of first appearance, ``values`` has
NaN where a message lacks an element, and ``label_index`` tells for each message which entry
of ``labels`` (the distinct name lists) it carried; ``segments()`` gives the runs of equal
labels.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Union

from debc_ros.contract import (CONTROLLER_STATUS, DIAGNOSTICS_OLD, LayoutError, LOOP_STATS_LABELS,
                               LOOP_STATS_OLD, namespaces, normalize_namespace, parse_window,
                               PLANT_STATUS, REFERENCE_LABELS, TELEMETRY)
import numpy as np
import yaml

from ._cdr import decode_messages, Decoded, LAYOUTS
from ._mcap_scan import Block, blocks, scan, ScanResult
from ._sqlite_scan import scan_sqlite
from .errors import BagError

__all__ = [
    'ArraySeries',
    'Bag',
    'ClockSeries',
    'JointStateSeries',
    'RawMessage',
    'RunData',
    'TopicInfo',
    'law_internals',
    'open_bag',
    'read_run',
]

JOINT_STATE = 'sensor_msgs/msg/JointState'
MULTI_ARRAY = 'std_msgs/msg/Float64MultiArray'
CLOCK = 'rosgraph_msgs/msg/Clock'

#: Reference payload names, docs/interfaces.md: element (i, j) is derivative i of joint j.
REFERENCE_NAMES = REFERENCE_LABELS

_YamlLoader = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)

#: Names for multi-array topics that carry no layout (ros2_control forward commands).
UNLABELLED_NAMES = {'/controller/commands': ('u1', 'u2')}


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag: type, messages read, and what its publishers offered."""

    name: str
    msgtype: str
    message_count: int
    offered_qos_profiles: tuple[dict[str, Any], ...] = ()
    type_description_hash: str = ''


@dataclass(frozen=True)
class RawMessage:
    """One message as recorded: CDR bytes and receive time in ns."""

    topic: str
    log_time: int
    data: bytes


@dataclass
class JointStateSeries:
    """sensor_msgs/JointState messages: columns follow ``names``, shapes (N, len(names))."""

    topic: str
    t: np.ndarray
    stamp: np.ndarray
    names: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray

    def __len__(self) -> int:
        return self.t.size


@dataclass
class ArraySeries:
    """Stamped Float64MultiArray messages, see the module docstring for changing labels."""

    topic: str
    t: np.ndarray
    stamp: np.ndarray
    names: tuple[str, ...]
    values: np.ndarray
    label_index: np.ndarray
    labels: tuple[tuple[str, ...], ...]

    def __len__(self) -> int:
        return self.t.size

    def column(self, name: str) -> np.ndarray:
        """Return the (N,) values of one element, NaN where a message lacks it."""
        try:
            return self.values[:, self.names.index(name)]
        except ValueError:
            msg = f'{self.topic} has no element {name!r} (has {", ".join(self.names)})'
            raise BagError(msg) from None

    def segments(self) -> list[tuple[int, int, tuple[str, ...]]]:
        """Return (start, stop, names) for each run of messages with the same labels."""
        if self.label_index.size == 0:
            return []
        cuts = np.flatnonzero(np.diff(self.label_index)) + 1
        starts = np.concatenate(([0], cuts))
        stops = np.concatenate((cuts, [self.label_index.size]))
        return [(int(a), int(b), self.labels[self.label_index[a]]) for a, b in zip(starts, stops)]


@dataclass
class ClockSeries:
    """rosgraph_msgs/Clock messages: the published clock in ``stamp``."""

    topic: str
    t: np.ndarray
    stamp: np.ndarray

    def __len__(self) -> int:
        return self.t.size


Series = Union[JointStateSeries, ArraySeries, ClockSeries]


@dataclass
class RunData:
    """A decoded run: one series per topic of a known type, plus what the bag says of itself."""

    path: Path
    files: tuple[Path, ...]
    #: metadata.yaml present and every file complete; False for a recorder that was killed.
    closed: bool
    #: A file ended inside a record, so its last part was lost.
    truncated: bool
    topics: dict[str, TopicInfo]
    series: dict[str, Series] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    #: The namespace of the run read ('' for the root): its topics are also under the root
    #: names of the contract (``series['/joint_states']`` is that of ``/a/joint_states``).
    namespace: str = ''

    def get(self, topic: str) -> Series:
        """Return a topic's series or raise BagError naming the topics that are present."""
        try:
            return self.series[topic]
        except KeyError:
            have = ', '.join(sorted(self.topics)) or 'none'
            msg = (f'{self.path}: no messages on required topic {self.namespace}{topic} '
                   f'(topics: {have})')
            raise BagError(msg) from None

    @property
    def joint_states(self) -> JointStateSeries | None:
        return self._typed('/joint_states', JointStateSeries)

    @property
    def reference(self) -> ArraySeries | None:
        return self._typed('/reference', ArraySeries)

    @property
    def commands(self) -> ArraySeries | None:
        return self._typed('/controller/commands', ArraySeries)

    @property
    def diagnostics(self) -> ArraySeries | None:
        """Give the law's internals per sample, from telemetry windows or the older topic."""
        telemetry = self._typed(TELEMETRY, ArraySeries)
        if telemetry is None:
            return self._typed(DIAGNOSTICS_OLD, ArraySeries)
        return law_internals(telemetry)

    @property
    def loop_stats(self) -> ArraySeries | None:
        """Give loop statistics per sample, from telemetry windows or the older topic."""
        telemetry = self._typed(TELEMETRY, ArraySeries)
        if telemetry is None:
            return self._typed(LOOP_STATS_OLD, ArraySeries)
        return _columns(telemetry, lambda name: name in LOOP_STATS_LABELS, LOOP_STATS_OLD)

    @property
    def status(self) -> ArraySeries | None:
        return self._typed(PLANT_STATUS, ArraySeries)

    def plant_time(self, stamps: np.ndarray, t: np.ndarray) -> np.ndarray:
        """
        Plant time (s) of states with these stamps and receive times.

        The windowed topics carry plant time; states carry their stamp, which in realtime is
        origin + plant time. Each state takes the origin of the newest plant status received
        before it (a reset moves it), or, for a robot without that status, of the controller's
        status; bags of the older layout keep their stamps.
        """
        for status in (self.status, self._typed(CONTROLLER_STATUS, ArraySeries)):
            if status is not None and 'origin' in status.names and \
                    np.isfinite(status.column('origin')).any():
                break
        else:
            return stamps
        origin = status.column('origin')
        ok = np.isfinite(origin)
        times, origin = status.t[ok], origin[ok]
        i = np.searchsorted(times, t, side='right') - 1
        return stamps - origin[np.clip(i, 0, None)]

    @property
    def disturbance(self) -> ArraySeries | None:
        return self._typed('/plant_simulator/disturbance', ArraySeries)

    @property
    def clock(self) -> ClockSeries | None:
        return self._typed('/clock', ClockSeries)

    def _typed(self, topic: str, kind: type) -> Any:
        found = self.series.get(topic)
        return found if isinstance(found, kind) else None


def _bag_error(path: Path, what: str) -> BagError:
    return BagError(f'{path}: {what}')


def _load_metadata(path: Path) -> dict[str, Any]:
    try:
        doc = yaml.load(path.read_text('utf-8'), Loader=_YamlLoader)
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise _bag_error(path, f'unreadable metadata ({first})') from None
    info = doc.get('rosbag2_bagfile_information') if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise _bag_error(path, 'not rosbag2 metadata (no rosbag2_bagfile_information)')
    return info


def _file_order(path: Path) -> tuple[str, int, str]:
    stem = path.name.split('.mcap')[0]
    base, _, index = stem.rpartition('_')
    return (base, int(index), path.name) if base and index.isdigit() else (stem, -1, path.name)


def _locate(path: Path) -> tuple[Path, list[Path], dict[str, Any] | None]:
    """Return the bag's root, its storage files in order, and metadata.yaml if present."""
    if not path.exists():
        raise _bag_error(path, 'no such file or directory')
    if path.is_file() and path.name == 'metadata.yaml':
        path = path.parent
    if path.is_file():
        return path, [path], None
    meta_path = path / 'metadata.yaml'
    if meta_path.is_file():
        info = _load_metadata(meta_path)
        storage = info.get('storage_identifier')
        if storage not in ('mcap', 'sqlite3'):
            raise _bag_error(path, f'storage {storage!r} is not supported, only mcap and '
                             'sqlite3')
        names = info.get('relative_file_paths') or []
        if not isinstance(names, list) or not names:
            raise _bag_error(meta_path, 'lists no storage files')
        files = [path / str(name) for name in names]
        missing = [f.name for f in files if not f.is_file()]
        if missing:
            raise _bag_error(path, f'storage file missing: {", ".join(missing)}')
        return path, files, info
    # A split bag's files in their order: <bag>_2.mcap before <bag>_10.mcap.
    files = sorted([*path.glob('*.mcap'), *path.glob('*.mcap.zstd')], key=_file_order)
    if not files:
        raise _bag_error(path, 'not a bag (no metadata.yaml and no .mcap file)')
    return path, files, None


def _qos_list(value: Any) -> tuple[dict[str, Any], ...]:
    """Offered profiles as dicts: version 9 stores a list, version 8 and MCAP a YAML string."""
    if isinstance(value, str):
        try:
            value = yaml.load(value, Loader=_YamlLoader) if value.strip() else []
        except yaml.YAMLError:
            return ()
    if not isinstance(value, list):
        return ()
    return tuple(item for item in value if isinstance(item, dict))


class Bag:
    """An opened bag: every storage file scanned once, messages kept as raw CDR."""

    def __init__(self, path: Path | str, *, whole: bool = False) -> None:
        """
        Open a bag, reading every file once.

        ``whole`` keeps every message in memory (for :meth:`decode` and :meth:`messages`);
        otherwise only definitions and counts are kept and :meth:`stream` reads the files
        again chunk by chunk.
        """
        self.path, self.files, self.metadata = _locate(Path(path))
        self._strict = self.metadata is not None
        self._scans: list[ScanResult] | None = None
        if self._strict and self.metadata.get('storage_identifier') == 'sqlite3':
            self._scans = scan_sqlite(self.path)
        elif whole:
            self._scans = [scan(f, strict=self._strict) for f in self.files]
        if self._scans is not None:
            found = [(r, _counts(r.channel_id)) for r in self._scans]
        else:
            found = []
            for f in self.files:
                result = ScanResult(path=f)
                counts: dict[int, int] = {}
                for block in blocks(f, result, strict=self._strict):
                    for cid, n in _counts(block.channel_id).items():
                        counts[cid] = counts.get(cid, 0) + n
                found.append((result, counts))
        self.closed = self._strict and all(r.complete for r, _ in found)
        self.truncated = any(r.truncated for r, _ in found)
        self.warnings: list[str] = []
        self.topics = self._topics(found)

    @property
    def scans(self) -> list[ScanResult]:
        """Every file's messages as one table each, read on first use (whole files in memory)."""
        if self._scans is None:
            self._scans = [scan(f, strict=self._strict) for f in self.files]
        return self._scans

    def stream(self, topics: Sequence[str]) -> Iterator[dict[str, Series]]:
        """
        Yield the messages of ``topics`` (of known types) chunk by chunk, in file order.

        Each item maps a topic to its messages in one chunk. Memory is bounded by one chunk
        whatever the bag's length: the way to read long runs. A topic's pieces concatenated
        equal :meth:`decode` of it.
        """
        wanted = {name for name in topics
                  if name in self.topics and self.topics[name].msgtype in LAYOUTS}
        if self._scans is not None:   # read whole already (sqlite3 bags are, when opened)
            files: Iterable = ((r, [_as_block(r)]) for r in self._scans)
        else:
            files = ((r, blocks(r.path, r, strict=self._strict))
                     for r in (ScanResult(path=f) for f in self.files))
        for result, found in files:
            for block in found:
                by_topic: dict[str, list[int]] = {}
                for cid, channel in result.channels.items():
                    if channel.topic in wanted:
                        by_topic.setdefault(channel.topic, []).append(cid)
                pieces = {}
                for topic, cids in by_topic.items():
                    rows = np.flatnonzero(np.isin(block.channel_id, cids))
                    if rows.size:
                        msgtype = self.topics[topic].msgtype
                        pieces[topic] = _series(
                            topic, msgtype, block.log_time[rows] * 1e-9,
                            decode_messages(msgtype, block.buffer, block.start[rows],
                                            block.end[rows], topic))
                if pieces:
                    yield pieces

    def _topics(self, found: list[tuple[ScanResult, dict[int, int]]]) -> dict[str, TopicInfo]:
        counts: dict[str, int] = {}
        types: dict[str, str] = {}
        qos: dict[str, tuple[dict[str, Any], ...]] = {}
        hashes: dict[str, str] = {}
        for result, per_channel in found:
            for cid, channel in result.channels.items():
                schema = result.schemas.get(channel.schema_id)
                types.setdefault(channel.topic, schema.name if schema else '')
                counts[channel.topic] = counts.get(channel.topic, 0) + per_channel.get(cid, 0)
                qos.setdefault(channel.topic,
                               _qos_list(channel.metadata.get('offered_qos_profiles', '')))
                hashes.setdefault(channel.topic, channel.metadata.get('topic_type_hash', ''))
            unknown = set(per_channel) - set(result.channels)
            if unknown:
                self.warnings.append(f'{result.path.name}: messages on undeclared channels '
                                     f'{sorted(unknown)} skipped')
        listed: dict[str, int] = {}
        for entry in (self.metadata or {}).get('topics_with_message_count') or []:
            meta = entry.get('topic_metadata', {}) if isinstance(entry, dict) else {}
            name = meta.get('name')
            if not name:
                continue
            types.setdefault(name, str(meta.get('type', '')))
            counts.setdefault(name, 0)
            qos[name] = _qos_list(meta.get('offered_qos_profiles')) or qos.get(name, ())
            hashes[name] = str(meta.get('type_description_hash') or hashes.get(name, ''))
            listed[name] = int(entry.get('message_count', 0))
        for name, count in listed.items():
            if count != counts[name]:
                self.warnings.append(f'{name}: metadata.yaml lists {count} messages, '
                                     f'read {counts[name]}')
        return {name: TopicInfo(name, types[name], counts[name], qos.get(name, ()),
                                hashes.get(name, ''))
                for name in sorted(counts)}

    def run_namespace(self, wanted: str | None = None) -> str:
        """Name the run to read: ``wanted``, or the only one; raises BagError."""
        return _run_namespace(self.path, list(self.topics), wanted)

    @property
    def message_count(self) -> int:
        return sum(info.message_count for info in self.topics.values())

    def _selection(self, result: ScanResult, topics: Sequence[str] | None) -> np.ndarray:
        wanted = [cid for cid, ch in result.channels.items()
                  if topics is None or ch.topic in topics]
        return np.flatnonzero(np.isin(result.channel_id, wanted))

    def first_time(self, topics: Sequence[str] | None = None) -> int:
        """Return the earliest receive time (ns) of ``topics`` (all when None)."""
        times = []
        for result in self.scans:
            rows = self._selection(result, topics)
            if rows.size:
                times.append(int(result.log_time[rows].min()))
        if not times:
            raise _bag_error(self.path, 'bag has no messages')
        return min(times)

    def messages(self, topics: Sequence[str] | None = None) -> Iterator[RawMessage]:
        """Yield messages of ``topics`` (all when None) in receive-time order."""
        order_parts = []
        for number, result in enumerate(self.scans):
            rows = self._selection(result, topics)
            order_parts.append(np.stack([result.log_time[rows],
                                         np.full(rows.size, number), rows], axis=1))
        if not order_parts:
            return
        table = np.concatenate(order_parts)
        table = table[np.argsort(table[:, 0], kind='stable')]
        names = [{cid: ch.topic for cid, ch in r.channels.items()} for r in self.scans]
        for log_time, number, row in table.tolist():
            result = self.scans[number]
            yield RawMessage(names[number][int(result.channel_id[row])], log_time,
                             bytes(result.buffer[result.start[row]:result.end[row]]))

    def decode(self, topic: str) -> Series | None:
        """Decode one topic of a known type into arrays; None for other types or no messages."""
        info = self.topics.get(topic)
        if info is None or info.message_count == 0 or info.msgtype not in LAYOUTS:
            return None
        times: list[np.ndarray] = []
        groups: list[Decoded] = []
        base = 0
        for result in self.scans:
            rows = self._selection(result, [topic])
            if rows.size == 0:
                continue
            for group in decode_messages(info.msgtype, result.buffer, result.start[rows],
                                         result.end[rows], topic):
                group.rows = group.rows + base
                groups.append(group)
            times.append(result.log_time[rows])
            base += rows.size
        t = np.concatenate(times) * 1e-9
        return _series(topic, info.msgtype, t, groups)


def _counts(channel_id: np.ndarray) -> dict[int, int]:
    ids, per_id = np.unique(channel_id, return_counts=True)
    return dict(zip(ids.tolist(), per_id.tolist()))


def _as_block(result: ScanResult) -> Block:
    return Block(result.buffer, result.channel_id, result.log_time, result.publish_time,
                 result.start, result.end)


def _series(topic: str, msgtype: str, t: np.ndarray, groups: Sequence[Decoded]) -> Series:
    """Arrays of one topic's messages (receive times t, s), from their decoded groups."""
    ordered = sorted(groups, key=lambda group: int(group.rows.min()))
    if msgtype == JOINT_STATE:
        return _joint_states(topic, t, ordered)
    if msgtype == MULTI_ARRAY:
        return _arrays(topic, t, ordered)
    return _clock(topic, t, ordered)


def _stamp(group: Decoded) -> np.ndarray:
    return group.values['sec'][:, 0] + group.values['nanosec'][:, 0] * 1e-9


def _union(name_lists: Sequence[tuple[str, ...]]) -> tuple[str, ...]:
    seen: dict[str, None] = {}
    for names in name_lists:
        seen.update(dict.fromkeys(names))
    return tuple(seen)


def _joint_states(topic: str, t: np.ndarray, groups: list[Decoded]) -> JointStateSeries:
    names = _union([g.layout.info['names'] for g in groups])
    n = t.size
    stamp = np.empty(n)
    arrays = {key: np.full((n, len(names)), np.nan) for key in ('position', 'velocity', 'effort')}
    for group in groups:
        stamp[group.rows] = _stamp(group)
        cols = [names.index(name) for name in group.layout.info['names']]
        for key, array in arrays.items():
            values = group.values[key]
            width = min(values.shape[1], len(cols))
            if width:
                array[group.rows[:, None], cols[:width]] = values[:, :width]
    return JointStateSeries(topic, t, stamp, names, arrays['position'], arrays['velocity'],
                            arrays['effort'])


def _element_names(topic: str, dims: tuple[tuple[str, int, int], ...], count: int
                   ) -> tuple[str, ...]:
    """Name payload elements from the layout, see docs/interfaces.md."""
    if not dims:
        fixed = UNLABELLED_NAMES.get(topic, ())
        if len(fixed) == count:
            return fixed
        return tuple(f'data{i}' for i in range(count))
    labels = [label for label, _, _ in dims]
    sizes = [size for _, size, _ in dims]
    if labels == ['derivative', 'joint'] and sizes == [3, 2] and count == 6:
        return REFERENCE_NAMES
    if len(dims) == 1:
        parts = [part.strip() for part in labels[0].split(',')]
        if len(parts) == count and all(parts):
            if len(set(parts)) == len(parts):
                return tuple(parts)
        base = labels[0] or 'data'
        return tuple(f'{base}{i}' for i in range(count))
    return tuple(f'data{i}' for i in range(count))


def _group_rows(topic: str, t: np.ndarray, group: Decoded
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[str, ...], np.ndarray]:
    """(message index, receive t, stamp, names, payload) of one group, a row per sample."""
    data = group.values['data']
    dims = group.layout.info['dims']
    offset = int(group.layout.info['data_offset'])
    try:
        names, _ = parse_window(dims, offset, data[0] if len(data) else ())
    except LayoutError:
        names = None
    if names is not None:
        n, m = dims[0][1], len(names)
        rows = data.reshape(-1, m)
        index = np.repeat(group.rows, n)
        return index, t[index], rows[:, 0], names[1:], rows[:, 1:]
    stamp = data[:, 0] if offset >= 1 and data.shape[1] >= 1 else np.full(len(data), np.nan)
    payload = data[:, min(offset, data.shape[1]):]
    return (group.rows, t[group.rows], stamp,
            _element_names(topic, dims, payload.shape[1]), payload)


def _arrays(topic: str, t: np.ndarray, groups: list[Decoded]) -> ArraySeries:
    """
    One row per sample: a windowed message gives its n rows (receive time repeated, stamp = t).

    Rows keep message order, and within a window, row order.
    """
    parts = [_group_rows(topic, t, group) for group in groups]
    labels: dict[tuple[str, ...], int] = {}
    for part in parts:
        labels.setdefault(part[3], len(labels))
    names_all = _union(list(labels))
    index = np.concatenate([p[0] for p in parts]) if parts else np.zeros(0, dtype=np.int64)
    order = np.argsort(index, kind='stable')
    n = index.size
    values = np.full((n, len(names_all)), np.nan)
    label_index = np.zeros(n, dtype=np.int32)
    times, stamps = np.empty(n), np.empty(n)
    start = 0
    for _, rt, stamp, names, payload in parts:
        stop = start + rt.size
        if names:
            cols = [names_all.index(name) for name in names]
            values[start:stop, cols] = payload
        label_index[start:stop] = labels[names]
        times[start:stop], stamps[start:stop] = rt, stamp
        start = stop
    return ArraySeries(topic, times[order], stamps[order], names_all, values[order],
                       label_index[order], tuple(labels))


def _columns(series: ArraySeries, keep: Callable[[str], bool], topic: str) -> ArraySeries:
    """Keep the elements whose names pass keep (telemetry -> diagnostics, stats)."""
    cols = [i for i, name in enumerate(series.names) if keep(name)]
    names = tuple(series.names[i] for i in cols)
    labels = tuple(tuple(n for n in group if keep(n)) for group in series.labels)
    return ArraySeries(topic, series.t, series.stamp, names, series.values[:, cols],
                       series.label_index, labels)


def law_internals(telemetry: ArraySeries) -> ArraySeries:
    """Give the law's elements of a telemetry series, its loop statistics left out."""
    return _columns(telemetry, lambda name: name not in LOOP_STATS_LABELS, DIAGNOSTICS_OLD)


def _clock(topic: str, t: np.ndarray, groups: list[Decoded]) -> ClockSeries:
    stamp = np.empty(t.size)
    for group in groups:
        stamp[group.rows] = _stamp(group)
    return ClockSeries(topic, t, stamp)


def _run_namespace(path: Path, topics: list[str], wanted: str | None) -> str:
    found = namespaces(topics)
    listed = ', '.join(ns or '/' for ns in found)
    if wanted is None:
        if len(found) > 1:
            raise _bag_error(path, f'bag holds the runs of namespaces {listed}; choose one')
        return found[0] if found else ''
    wanted = normalize_namespace(wanted)
    if found and wanted not in found:
        raise _bag_error(path, f'no run in namespace {wanted or "/"} (runs: {listed})')
    return wanted


def open_bag(path: Path | str, *, whole: bool = False) -> Bag:
    """Open a bag directory, a metadata.yaml or a lone ``.mcap``; raises BagError."""
    return Bag(path, whole=whole)


def read_run(path: Path | str | Bag, required: Sequence[str] = ('/joint_states',),
             namespace: str | None = None) -> RunData:
    """
    Decode a run's topics into numpy arrays.

    Every JointState, Float64MultiArray and Clock topic is decoded; ``required`` topics must
    have messages, else BagError. ``namespace`` picks the run of a bag that holds several
    (loops in namespaces); None takes the only one. ``path`` may be a bag already opened, so
    that the runs of several namespaces are read from one scan.
    """
    bag = path if isinstance(path, Bag) else open_bag(path, whole=True)
    if bag.message_count == 0:
        raise _bag_error(bag.path, 'bag has no messages')
    run = RunData(bag.path, tuple(bag.files), bag.closed, bag.truncated, bag.topics,
                  warnings=list(bag.warnings))
    for topic in bag.topics:
        series = bag.decode(topic)
        if series is not None:
            run.series[topic] = series
    run.namespace = _run_namespace(bag.path, list(bag.topics), namespace)
    if run.namespace:
        prefix = run.namespace + '/'
        run.series.update({name[len(run.namespace):]: series
                           for name, series in list(run.series.items())
                           if name.startswith(prefix)})
    if not bag.closed:
        run.warnings.append('bag was not closed (recorder stopped without finishing it)')
    for topic in required:
        run.get(topic)
    return run
