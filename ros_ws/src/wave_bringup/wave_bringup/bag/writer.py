"""Rosbag2-compatible MCAP bag writer (what Jazzy's rosbag2_storage_mcap writes).

A bag is a directory with ``metadata.yaml`` (``rosbag2_bagfile_information``, version 9) and one
storage file ``<name>_0.mcap``: profile ``ros2``; one schema per message type (name
``pkg/msg/Type``, encoding ``ros2msg``, data the concatenated .msg text); one channel per topic
(message encoding ``cdr``, metadata ``offered_qos_profiles`` and ``topic_type_hash``);
zstd-compressed chunks with message indexes; a summary with a Statistics record; and on close a
metadata record ``rosbag2`` whose ``serialized_metadata`` is the bag metadata as YAML.

Crash safety: a chunk is closed and written to the file when it holds ``chunk_size`` bytes or
its first message is ``flush_period_s`` old (wall clock), whichever comes first, so a SIGKILL
loses at most the open chunk; :func:`wave_bringup.bag.reader.recover` rebuilds a valid bag from
the chunks on disk. The custom data is also written at open (metadata record
``wavecomp.custom_data``), so recovery restores it.
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from threading import Lock
from typing import IO, Any

import yaml
from mcap import __version__ as mcap_version
from mcap.writer import CompressionType, Writer

from .errors import BagError
from .msgdefs import message_definition
from .qos import dump_qos, parse_qos
from .records import NO_START_NS, FileInfo, TopicInfo

__all__ = ['BagError', 'BagWriter', 'metadata_dict', 'metadata_yaml']

METADATA_VERSION = 9
STORAGE_ID = 'mcap'
PROFILE = 'ros2'
LIBRARY = f'wavecomp rosbag2-compatible recorder; mcap-python/{mcap_version}'
CUSTOM_DATA_RECORD = 'wavecomp.custom_data'
#: 256 KiB uncompressed: ~0.5-1 s of the run's default traffic (~10 topics x 50 Hz).
DEFAULT_CHUNK_SIZE = 256 * 1024
DEFAULT_FLUSH_PERIOD_S = 1.0
_RECORD_OVERHEAD = 31  # opcode, length, channel id, sequence, log and publish time


class _YamlDumper(yaml.SafeDumper):
    """Block-style YAML laid out like yaml-cpp (sequences indented under their key)."""

    def increase_indent(self, flow: bool = False, indentless: bool = False) -> None:
        super().increase_indent(flow, False)


def _represent_str(dumper: yaml.SafeDumper, data: str) -> yaml.Node:
    return dumper.represent_scalar('tag:yaml.org,2002:str', data, style='"' if data == '' else None)


_YamlDumper.add_representer(str, _represent_str)


def _dump(data: Any) -> str:
    return yaml.dump(
        data, Dumper=_YamlDumper, sort_keys=False, default_flow_style=False, width=1 << 16
    )


def metadata_dict(
    *,
    file_name: str,
    topics: Sequence[TopicInfo],
    start_ns: int | None,
    end_ns: int | None,
    custom_data: Mapping[str, str] | None = None,
    ros_distro: str | None = None,
) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping (version 9, rosbag2's key order)."""
    count = sum(t.message_count for t in topics)
    if start_ns is None or end_ns is None or count == 0:
        start, duration = NO_START_NS, 0
    else:
        start, duration = start_ns, end_ns - start_ns
    distro = ros_distro if ros_distro is not None else os.environ.get('ROS_DISTRO', 'jazzy')
    return {
        'version': METADATA_VERSION,
        'storage_identifier': STORAGE_ID,
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': count,
        'topics_with_message_count': [
            {
                'topic_metadata': {
                    'name': t.name,
                    'type': t.type,
                    'serialization_format': t.serialization_format,
                    'offered_qos_profiles': [dict(q) for q in t.offered_qos_profiles],
                    'type_description_hash': t.type_description_hash,
                },
                'message_count': t.message_count,
            }
            for t in topics
        ],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [file_name],
        'files': [
            {
                'path': file_name,
                'starting_time': {'nanoseconds_since_epoch': start},
                'duration': {'nanoseconds': duration},
                'message_count': count,
            }
        ],
        'custom_data': {str(k): str(v) for k, v in custom_data.items()} if custom_data else None,
        'ros_distro': distro,
    }


def metadata_yaml(metadata: Mapping[str, Any]) -> str:
    """``metadata.yaml`` text: the mapping under ``rosbag2_bagfile_information``."""
    return _dump({'rosbag2_bagfile_information': dict(metadata)})


class _Topic:
    """Mutable per-topic state of an open writer."""

    __slots__ = ('channel_id', 'count', 'info', 'last_log_time')

    def __init__(self, info: TopicInfo, channel_id: int) -> None:
        self.info = info
        self.channel_id = channel_id
        self.count = 0
        self.last_log_time = -1


class BagWriter:
    """Writes one rosbag2 (MCAP storage) bag directory; use as a context manager or close().

    Args:
        directory: bag directory; created (it may exist, but must not hold ``metadata.yaml`` or
            the storage file unless ``overwrite``).
        name: storage file stem; the file is ``<name>_0.mcap`` (default: directory name).
        chunk_size: uncompressed bytes after which a chunk is closed and written.
        flush_period_s: wall-clock age of a chunk's first message after which it is written
            (bounds what a SIGKILL loses; 0 writes every message in its own chunk).
        custom_data: ``custom_data`` of the metadata (string values; more via
            :meth:`set_custom_data`).
        compression: ``'zstd'`` (chunk compression, default) or ``'none'``.
        overwrite: replace an existing bag in ``directory``.
    """

    def __init__(
        self,
        directory: str | os.PathLike[str],
        name: str | None = None,
        *,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        flush_period_s: float = DEFAULT_FLUSH_PERIOD_S,
        custom_data: Mapping[str, Any] | None = None,
        compression: str = 'zstd',
        overwrite: bool = False,
    ) -> None:
        if chunk_size < 1:
            msg = f'chunk_size must be >= 1 byte, got {chunk_size}'
            raise BagError(msg)
        if flush_period_s < 0:
            msg = f'flush_period_s must be >= 0 s, got {flush_period_s}'
            raise BagError(msg)
        kinds = {'zstd': CompressionType.ZSTD, 'none': CompressionType.NONE}
        if compression not in kinds:
            msg = f'compression must be one of {sorted(kinds)}, got {compression!r}'
            raise BagError(msg)
        self.directory = Path(directory)
        self.name = name or self.directory.name
        self.file_name = f'{self.name}_0.mcap'
        self.path = self.directory / self.file_name
        self.metadata_path = self.directory / 'metadata.yaml'
        self.custom_data: dict[str, str] = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self._chunk_size = chunk_size
        self._flush_period_s = flush_period_s
        self._lock = Lock()
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._start_ns: int | None = None
        self._end_ns: int | None = None
        self._pending_bytes = 0
        self._pending_since: float | None = None
        self._closed = False
        self.directory.mkdir(parents=True, exist_ok=True)
        if not overwrite:
            for p in (self.path, self.metadata_path):
                if p.exists():
                    msg = f'{p} exists; refusing to overwrite a bag (pass overwrite=True)'
                    raise BagError(msg)
        elif self.metadata_path.exists():
            self.metadata_path.unlink()
        try:
            self._stream: IO[bytes] = open(self.path, 'wb')  # noqa: SIM115 (closed in close())
        except OSError as exc:
            msg = f'cannot create {self.path}: {exc}'
            raise BagError(msg) from None
        # Size-based chunking is done here (with the time-based one), not by mcap's Writer.
        self._writer = Writer(
            self._stream, chunk_size=1 << 62, compression=kinds[compression], enable_crcs=True
        )
        self._writer.start(profile=PROFILE, library=LIBRARY)
        if self.custom_data:
            self._writer.add_metadata(CUSTOM_DATA_RECORD, dict(self.custom_data))
        self._stream.flush()

    # -- topics and messages -------------------------------------------------------------------

    def add_topic(
        self,
        name: str,
        type_name: str,
        qos_profiles: Sequence[Mapping[str, Any]] | str = (),
        type_hash: str = '',
        *,
        serialization_format: str = 'cdr',
        definition: str | None = None,
    ) -> None:
        """Create the channel (and, once per type, the schema) of topic ``name``.

        Args:
            name: absolute topic name.
            type_name: ``pkg/msg/Type``.
            qos_profiles: offered QoS profiles (version-9 mappings, or their YAML string).
            type_hash: ``RIHS01_…`` type description hash ('' if unknown).
            serialization_format: message encoding of the channel.
            definition: schema text (default: :func:`message_definition` of the type, read
                from the installed .msg files).

        Adding a topic again with the same type is a no-op; with another type it raises.
        """
        with self._lock:
            self._check_open()
            known = self._topics.get(name)
            if known is not None:
                if known.info.type != type_name:
                    msg = f'topic {name!r} already has type {known.info.type!r}, not {type_name!r}'
                    raise BagError(msg)
                return
            profiles = tuple(
                parse_qos(qos_profiles)
                if isinstance(qos_profiles, str)
                else parse_qos(list(qos_profiles))
            )
            schema_id = self._schemas.get(type_name)
            if schema_id is None:
                text = definition if definition is not None else message_definition(type_name)
                schema_id = self._writer.register_schema(type_name, 'ros2msg', text.encode())
                self._schemas[type_name] = schema_id
                self._pending_bytes += len(text) + len(type_name) + 20
            metadata = {'offered_qos_profiles': dump_qos(profiles), 'topic_type_hash': type_hash}
            channel_id = self._writer.register_channel(
                name, serialization_format, schema_id, metadata
            )
            info = TopicInfo(name, type_name, serialization_format, profiles, type_hash, 0)
            self._topics[name] = _Topic(info, channel_id)

    def write(
        self,
        topic: str,
        data: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
        sequence: int = 0,
    ) -> None:
        """Append one serialized message of ``topic`` (bytes written unchanged).

        Args:
            log_time_ns: receive time [ns] (``log_time``; the order of playback).
            publish_time_ns: source time [ns] (``publish_time``; default ``log_time_ns``).
            sequence: publisher sequence number (0 if unknown).
        """
        if log_time_ns < 0 or (publish_time_ns is not None and publish_time_ns < 0):
            msg = f'{topic}: timestamps must be >= 0 ns, got {log_time_ns}, {publish_time_ns}'
            raise BagError(msg)
        with self._lock:
            self._check_open()
            state = self._topics.get(topic)
            if state is None:
                msg = f'unknown topic {topic!r}: add_topic() it first'
                raise BagError(msg)
            publish = log_time_ns if publish_time_ns is None else publish_time_ns
            self._writer.add_message(
                state.channel_id, log_time_ns, bytes(data), publish, sequence & 0xFFFFFFFF
            )
            state.count += 1
            state.last_log_time = log_time_ns
            self._start_ns = (
                log_time_ns if self._start_ns is None else min(self._start_ns, log_time_ns)
            )
            self._end_ns = log_time_ns if self._end_ns is None else max(self._end_ns, log_time_ns)
            self._pending_bytes += len(data) + _RECORD_OVERHEAD
            if self._pending_since is None:
                self._pending_since = time.monotonic()
            self._maybe_flush(time.monotonic())

    def flush_if_due(self) -> bool:
        """Write the open chunk if its first message is ``flush_period_s`` old; True if written.

        Call this periodically (the recorder does, on a wall-clock timer) so that a quiet graph
        still gets its last messages onto the disk.
        """
        with self._lock:
            if self._closed:
                return False
            return self._maybe_flush(time.monotonic())

    def flush(self) -> None:
        """Close the open chunk and write everything buffered to the file now."""
        with self._lock:
            self._check_open()
            self._flush()

    def _maybe_flush(self, now: float) -> bool:
        due = self._pending_since is not None and now - self._pending_since >= self._flush_period_s
        if self._pending_bytes >= self._chunk_size or due:
            self._flush()
            return True
        return False

    def _flush(self) -> None:
        self._writer.flush()
        self._pending_bytes = 0
        self._pending_since = None

    # -- metadata ------------------------------------------------------------------------------

    def set_custom_data(self, key: str, value: Any) -> None:
        """Set one ``custom_data`` entry (written to metadata.yaml and the MCAP on close)."""
        with self._lock:
            self._check_open()
            self.custom_data[str(key)] = str(value)

    @property
    def message_counts(self) -> dict[str, int]:
        """Messages written so far, per topic."""
        with self._lock:
            return {name: t.count for name, t in self._topics.items()}

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        with self._lock:
            return sum(t.count for t in self._topics.values())

    @property
    def topics(self) -> tuple[TopicInfo, ...]:
        """Topics with their message counts so far."""
        with self._lock:
            return tuple(t.info._replace(message_count=t.count) for t in self._topics.values())

    def metadata(self) -> dict[str, Any]:
        """The bag metadata as it would be written now."""
        return metadata_dict(
            file_name=self.file_name,
            topics=self.topics,
            start_ns=self._start_ns,
            end_ns=self._end_ns,
            custom_data=self.custom_data,
        )

    def file_info(self) -> FileInfo:
        """The ``files[0]`` entry as it would be written now."""
        f = self.metadata()['files'][0]
        return FileInfo(
            f['path'],
            f['starting_time']['nanoseconds_since_epoch'],
            f['duration']['nanoseconds'],
            f['message_count'],
        )

    # -- closing -------------------------------------------------------------------------------

    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> Path:
        """Write the last chunk, the ``rosbag2`` metadata record, the summary and metadata.yaml.

        Idempotent. Returns the bag directory.
        """
        with self._lock:
            if self._closed:
                return self.directory
            self._closed = True
            meta = metadata_dict(
                file_name=self.file_name,
                topics=tuple(t.info._replace(message_count=t.count) for t in self._topics.values()),
                start_ns=self._start_ns,
                end_ns=self._end_ns,
                custom_data=self.custom_data,
            )
            try:
                self._writer.flush()
                self._writer.add_metadata('rosbag2', {'serialized_metadata': _dump(meta)})
                self._writer.finish()
                self._stream.flush()
                os.fsync(self._stream.fileno())
            finally:
                self._stream.close()
            tmp = self.metadata_path.with_suffix('.yaml.tmp')
            tmp.write_text(metadata_yaml(meta))
            os.replace(tmp, self.metadata_path)
            return self.directory

    def _check_open(self) -> None:
        if self._closed:
            msg = f'bag {self.directory} is closed'
            raise BagError(msg)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
