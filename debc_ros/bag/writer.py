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
Write rosbag2 bags (metadata version 9, MCAP storage) from raw CDR bytes.

rosbags provides the bag layer (metadata.yaml, connections, message definitions, RIHS01
hashes); the storage underneath is the official ``mcap`` writer, so that chunks are bounded,
carry CRCs and reach the operating system as soon as they are complete: a recorder killed with
SIGKILL leaves every chunk up to the last flush readable.

A bag may be split as rosbag2 splits it (``--max-bag-size``, ``--max-bag-duration``): files
``<bag>_0.mcap``, ``<bag>_1.mcap``, ..., each a complete MCAP with every topic's schema and
channel, listed in order in metadata.yaml (``relative_file_paths``, one ``files`` entry each).
A file is ended at the first chunk boundary past the size limit (so by at most one chunk over
it), or before the first message at or past its duration limit (receive time). Every finished
file stays intact whatever happens to the recorder later.
"""

from __future__ import annotations

from collections.abc import Sequence
from importlib.metadata import version as _package_version
import os
from pathlib import Path
from typing import Any

from mcap.writer import CompressionType, Writer as McapWriter
from rosbags.interfaces import (
    Connection,
    ConnectionExtRosbag2,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.rosbag2 import Writer as _Rosbag2Writer
from rosbags.rosbag2.errors import WriterError
from rosbags.typesys import get_typestore, Stores, TypesysError
from rosbags.typesys.store import Typestore
import yaml
import zstandard

from .errors import BagError

__all__ = [
    'COMPRESSIONS',
    'DEFAULT_CHUNK_SIZE',
    'StoragePlugin',
    'Writer',
    'qos_from_dict',
    'qos_to_dict',
]

#: Chunk size bound in bytes (uncompressed); rosbag2's MCAP plugin uses 768 KiB by default.
DEFAULT_CHUNK_SIZE = 512 * 1024

#: ``none``: plain chunks; ``chunk``: zstd-compressed MCAP chunks (rosbag2's storage preset
#: ``zstd_fast``, metadata compression fields empty); ``file``: the whole ``.mcap`` is compressed
#: to ``.mcap.zstd`` on close (rosbag2 ``--compression-mode file``). rosbag2's MCAP plugin refuses
#: per-message compression, so it is not offered.
COMPRESSIONS = ('none', 'chunk', 'file')

_RECORD_OVERHEAD = 9 + 22  # MCAP record opcode+length, Message header fields

_TYPESTORE: Typestore | None = None


def _typestore() -> Typestore:
    """Build the Jazzy typestore once; it is the source of message definitions and hashes."""
    global _TYPESTORE
    if _TYPESTORE is None:
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


def qos_to_dict(qos: Qos) -> dict[str, Any]:
    """Return one profile in rosbag2 Jazzy's metadata form (policy names, sec/nsec durations)."""
    return {
        'history': qos.history.name.lower(),
        'depth': qos.depth,
        'reliability': qos.reliability.name.lower(),
        'durability': qos.durability.name.lower(),
        'deadline': {'sec': qos.deadline.sec, 'nsec': qos.deadline.nsec},
        'lifespan': {'sec': qos.lifespan.sec, 'nsec': qos.lifespan.nsec},
        'liveliness': qos.liveliness.name.lower(),
        'liveliness_lease_duration': {
            'sec': qos.liveliness_lease_duration.sec,
            'nsec': qos.liveliness_lease_duration.nsec,
        },
        'avoid_ros_namespace_conventions': qos.avoid_ros_namespace_conventions,
    }


def _policy(enum: Any, value: Any) -> Any:
    """Accept a policy by rmw number or by rosbag2 name; unknown values map to UNKNOWN."""
    try:
        if isinstance(value, int):
            return enum(value)
        return enum[str(value).upper()]
    except (KeyError, ValueError):
        return enum.UNKNOWN


def _time(value: Any) -> QosTime:
    return QosTime(int(value['sec']), int(value['nsec']))


def qos_from_dict(data: dict[str, Any]) -> Qos:
    """Parse one profile as found in metadata.yaml (version 9 names or version 8 numbers)."""
    try:
        return Qos(
            _policy(QosHistory, data['history']),
            int(data['depth']),
            _policy(QosReliability, data['reliability']),
            _policy(QosDurability, data['durability']),
            _time(data['deadline']),
            _time(data['lifespan']),
            _policy(QosLiveliness, data['liveliness']),
            _time(data['liveliness_lease_duration']),
            bool(data['avoid_ros_namespace_conventions']),
        )
    except (KeyError, TypeError, ValueError) as exc:
        msg = f'malformed QoS profile {data!r}: {exc}'
        raise BagError(msg) from None


class _McapStorage:
    """rosbags storage plugin on the ``mcap`` writer: bounded, flushed, CRC-checked chunks."""

    def __init__(self, path: Path, compression: CompressionMode, chunk_size: int,
                 file_name: str = '') -> None:
        self.path = path / (file_name or f'{path.name}.mcap')
        self._file = self.path.open('xb')
        # (connection, offered QoS as stored): what a split bag's next file registers again.
        self.registered: list[tuple[Connection, str]] = []
        self.messages = 0
        self.first = self.last = 0   # receive stamps (ns) of the file's first and last message
        # The mcap writer's own size trigger is set out of reach: chunks are closed here so
        # that every closed chunk is also flushed to the operating system.
        self._mcap = McapWriter(
            self._file,
            chunk_size=2**62,
            compression=(CompressionType.ZSTD if compression == CompressionMode.STORAGE
                         else CompressionType.NONE),
            enable_crcs=True,
        )
        self._mcap.start(profile='ros2', library=f'debc_ros rosbags-{_package_version("rosbags")}')
        self._chunk_size = chunk_size
        self._pending = 0
        self._schemas: dict[str, int] = {}
        self._channels: dict[int, int] = {}

    def add_msgtype(self, connection: Connection) -> None:
        encoding = 'ros2msg' if connection.msgdef.format.name == 'MSG' else 'ros2idl'
        self._schemas[connection.msgtype] = self._mcap.register_schema(
            name=connection.msgtype, encoding=encoding,
            data=connection.msgdef.data.encode())

    def add_connection(self, connection: Connection, offered_qos_profiles: str) -> None:
        self.registered.append((connection, offered_qos_profiles))
        ext = connection.ext
        assert isinstance(ext, ConnectionExtRosbag2)
        self._channels[connection.id] = self._mcap.register_channel(
            topic=connection.topic,
            message_encoding=ext.serialization_format,
            schema_id=self._schemas[connection.msgtype],
            metadata={
                'offered_qos_profiles': offered_qos_profiles,
                'topic_type_hash': connection.digest,
            },
        )

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview,
              publish_time: int | None = None) -> None:
        self._mcap.add_message(
            channel_id=self._channels[connection.id], log_time=timestamp, data=bytes(data),
            publish_time=timestamp if publish_time is None else publish_time)
        if self.messages:
            self.first, self.last = min(self.first, timestamp), max(self.last, timestamp)
        else:
            self.first = self.last = timestamp
        self.messages += 1
        self._pending += len(data) + _RECORD_OVERHEAD
        if self._pending >= self._chunk_size:
            self.flush()

    def flush(self) -> None:
        self._mcap.flush()
        self._pending = 0

    def size(self) -> int:
        """Return the bytes in the file so far (closed chunks; the open one is in memory)."""
        return self._file.tell()

    def info(self) -> dict[str, Any]:
        """Return this file's entry of metadata.yaml's ``files``."""
        return {'path': self.path.name,
                'starting_time': {'nanoseconds_since_epoch': self.first},
                'duration': {'nanoseconds': self.last - self.first if self.messages else 0},
                'message_count': self.messages}

    def close(self, version: int, metadata: str) -> None:
        del version
        self._mcap.add_metadata('rosbag2', {'serialized_metadata': metadata})
        self._mcap.finish()
        self._file.close()

    def abort(self) -> None:
        try:
            self._mcap.flush()
        finally:
            self._file.close()


class Writer(_Rosbag2Writer):
    """
    A rosbag2 bag writer for wire-format CDR messages with ns timestamps.

    Use as a context manager or call :meth:`open` and :meth:`close`. Topics are added with
    :meth:`add_topic`; definitions and RIHS01 hashes come from rosbags' Jazzy typestore unless
    given, and offered QoS profiles are stored as rosbag2 Jazzy does (metadata.yaml and the MCAP
    channel's ``offered_qos_profiles``).
    """

    def __init__(
        self,
        path: Path | str,
        version: int = 9,
        storage_plugin: StoragePlugin = StoragePlugin.MCAP,
        *,
        compression: str = 'none',
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        max_file_size: int = 0,
        max_file_duration: float = 0.0,
    ) -> None:
        path = Path(path)
        if storage_plugin != StoragePlugin.MCAP:
            msg = f'storage plugin {storage_plugin.name.lower()} is not supported; use mcap'
            raise BagError(msg)
        if version != 9:
            msg = f'bag version {version} is not supported; rosbag2 Jazzy writes version 9'
            raise BagError(msg)
        if compression not in COMPRESSIONS:
            msg = f'compression {compression!r} is not one of {", ".join(COMPRESSIONS)}'
            raise BagError(msg)
        if chunk_size <= 0:
            msg = f'chunk size must be positive, got {chunk_size}'
            raise BagError(msg)
        if max_file_size < 0 or not max_file_duration >= 0.0:
            msg = (f'max file size and duration must be >= 0 (0: no limit), got '
                   f'{max_file_size} bytes and {max_file_duration} s')
            raise BagError(msg)
        self.max_file_size = int(max_file_size)
        self.max_file_duration_ns = round(max_file_duration * 1e9)
        self.split = bool(self.max_file_size or self.max_file_duration_ns)
        if self.split and compression == 'file':
            msg = 'file compression cannot be combined with splitting; use chunk compression'
            raise BagError(msg)
        self._closed_files: list[dict[str, Any]] = []
        try:
            super().__init__(path, version=9, storage_plugin=StoragePlugin.MCAP)
        except WriterError as exc:
            raise BagError(str(exc)) from None
        if compression == 'chunk':
            self.compression_mode = CompressionMode.STORAGE
            self.compression_format = 'zstd'
        elif compression == 'file':
            self.set_compression(CompressionMode.FILE, CompressionFormat.ZSTD)
        self.chunk_size = chunk_size

    def open(self) -> None:  # noqa: A003
        """Create the bag directory and its ``.mcap``; refuses an existing path."""
        try:
            self.path.mkdir(mode=0o755, parents=True)
        except FileExistsError:
            msg = f'{self.path} exists already, not overwriting'
            raise BagError(msg) from None
        except OSError as exc:
            msg = f'cannot create bag {self.path}: {exc.strerror}'
            raise BagError(msg) from None
        self.storage = _McapStorage(self.path, self.compression_mode, self.chunk_size,
                                    self._file_name(0))
        _typestore()  # built now rather than while the first messages queue up

    def add_topic(
        self,
        topic: str,
        msgtype: str,
        *,
        offered_qos_profiles: Sequence[Qos] = (),
        type_hash: str | None = None,
        msgdef: str | None = None,
    ) -> Connection:
        """Add a topic (``msgtype`` like ``sensor_msgs/msg/JointState``) and return its handle."""
        store = _typestore()
        if msgdef is None:
            try:
                msgdef, _ = store.generate_msgdef(msgtype, ros_version=2)
            except (KeyError, TypesysError):
                msg = f'unknown message type {msgtype}; pass its definition'
                raise BagError(msg) from None
        if not type_hash:
            try:
                type_hash = store.hash_rihs01(msgtype)
            except (KeyError, TypesysError):
                msg = f'unknown message type {msgtype}; pass its RIHS01 hash'
                raise BagError(msg) from None
        try:
            return self.add_connection(
                topic, msgtype, msgdef=msgdef, rihs01=type_hash,
                offered_qos_profiles=list(offered_qos_profiles))
        except WriterError as exc:
            raise BagError(str(exc)) from None

    def add_offered_qos(self, connection: Connection, profiles: Sequence[Qos]) -> None:
        """Record publishers' offers seen after the topic was added (metadata.yaml only)."""
        ext = connection.ext
        assert isinstance(ext, ConnectionExtRosbag2)
        for profile in profiles:
            if profile not in ext.offered_qos_profiles:
                ext.offered_qos_profiles.append(profile)

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview,
              publish_time: int | None = None) -> None:
        """Append one serialized message; ``timestamp`` (receive) and ``publish_time`` in ns."""
        storage = self.storage
        if storage is None:
            msg = f'bag {self.path} is not open'
            raise BagError(msg)
        cid = connection.id
        connections = self.connections
        if cid > len(connections) or connections[cid - 1] is not connection:
            msg = f'topic {connection.topic} was not added to bag {self.path}'
            raise BagError(msg)
        if self.max_file_duration_ns and storage.messages and \
                timestamp - storage.first >= self.max_file_duration_ns:
            storage = self._next_file()
        storage.write(connection, timestamp, data, publish_time)
        if self.max_file_size and storage.size() >= self.max_file_size:
            self._next_file()
        self.counts[cid] += 1
        if timestamp < self.min_timestamp:
            self.min_timestamp = timestamp
        if timestamp > self.max_timestamp:
            self.max_timestamp = timestamp

    def flush(self) -> None:
        """Close the current chunk and hand it to the operating system."""
        if self.storage is not None:
            self.storage.flush()

    def _file_name(self, index: int) -> str:
        """rosbag2's names for a split bag (``<bag>_<n>.mcap``); one file keeps ``<bag>.mcap``."""
        return f'{self.path.name}_{index}.mcap' if self.split else f'{self.path.name}.mcap'

    def _next_file(self) -> _McapStorage:
        """Finish the current file (a complete MCAP) and go on in a new one, same topics."""
        old = self.storage
        old.flush()
        self._closed_files.append(old.info())
        old.close(self.version, _dump_yaml(self._bagfile_information(self._closed_files)))
        new = _McapStorage(self.path, self.compression_mode, self.chunk_size,
                           self._file_name(len(self._closed_files)))
        for connection, offered in old.registered:
            if connection.msgtype not in new._schemas:
                new.add_msgtype(connection)
            new.add_connection(connection, offered)
        self.storage = new
        return new

    def close(self) -> None:
        """Finish the MCAP summary and write metadata.yaml; a no-op when already closed."""
        storage = self.storage
        if storage is None:
            return
        mcap_path = storage.path
        file_compressed = self.compression_mode == CompressionMode.FILE
        final = mcap_path.with_name(mcap_path.name + '.zstd') if file_compressed else mcap_path
        last = {**storage.info(), 'path': final.name}
        info = self._bagfile_information([*self._closed_files, last])
        storage.close(self.version, _dump_yaml(info))
        self.storage = None
        if file_compressed:
            tmp = final.with_name(final.name + '.tmp')
            with mcap_path.open('rb') as src, tmp.open('wb') as dst:
                zstandard.ZstdCompressor().copy_stream(src, dst)
            tmp.replace(final)
            mcap_path.unlink()
        tmp = self.metapath.with_name('metadata.yaml.tmp')
        tmp.write_text(_dump_yaml({'rosbag2_bagfile_information': info}), 'utf-8')
        tmp.replace(self.metapath)

    def _bagfile_information(self, files: list[dict[str, Any]]) -> dict[str, Any]:
        """Build metadata in rosbag2 Jazzy's key order, so diffs against its bags stay small."""
        count = sum(self.counts.values())
        start = self.min_timestamp if count else 0
        duration = max(0, self.max_timestamp - self.min_timestamp) if count else 0
        if self.compression_mode == CompressionMode.FILE:
            compression_format, compression_mode = 'zstd', 'FILE'
        else:
            compression_format, compression_mode = '', ''
        topics = []
        for connection in self.connections:
            ext = connection.ext
            assert isinstance(ext, ConnectionExtRosbag2)
            topics.append({
                'topic_metadata': {
                    'name': connection.topic,
                    'type': connection.msgtype,
                    'serialization_format': ext.serialization_format,
                    'offered_qos_profiles': [qos_to_dict(q) for q in ext.offered_qos_profiles],
                    'type_description_hash': connection.digest,
                },
                'message_count': self.counts[connection.id],
            })
        return {
            'version': self.version,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': count,
            'topics_with_message_count': topics,
            'compression_format': compression_format,
            'compression_mode': compression_mode,
            'relative_file_paths': [f['path'] for f in files],
            'files': files,
            'custom_data': dict(self.custom_data) or None,
            'ros_distro': os.environ.get('ROS_DISTRO') or 'jazzy',
        }


def _dump_yaml(data: dict[str, Any]) -> str:
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=False, width=2**16)
