"""Immutable records describing a bag: topics, files and the whole bag (``ros2 bag info``)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, NamedTuple

#: ``starting_time`` rosbag2 writes for a bag without messages (``time_point::max()``).
NO_START_NS = 2**63 - 1


class TopicInfo(NamedTuple):
    """One topic of a bag (``topics_with_message_count[i]``)."""

    name: str
    type: str
    serialization_format: str
    offered_qos_profiles: tuple[Mapping[str, Any], ...]
    type_description_hash: str
    message_count: int


class FileInfo(NamedTuple):
    """One storage file of a bag (``files[i]``), times in ns."""

    path: str
    starting_time_ns: int
    duration_ns: int
    message_count: int


class BagMessage(NamedTuple):
    """One recorded message: serialized CDR bytes and its two timestamps [ns]."""

    topic: str
    type: str
    data: bytes
    log_time: int
    publish_time: int


@dataclass(frozen=True)
class BagInfo:
    """What ``ros2 bag info`` shows: metadata of a bag directory, with its on-disk size."""

    path: Path
    version: int
    storage_identifier: str
    files: tuple[FileInfo, ...]
    size_bytes: int
    start_ns: int
    duration_ns: int
    message_count: int
    topics: tuple[TopicInfo, ...]
    compression_format: str = ''
    compression_mode: str = ''
    ros_distro: str = ''
    custom_data: Mapping[str, str] = field(default_factory=lambda: MappingProxyType({}))

    @property
    def end_ns(self) -> int:
        """Log time of the last message [ns] (``start_ns`` for an empty bag)."""
        return self.start_ns + self.duration_ns

    def topic(self, name: str) -> TopicInfo:
        """The topic called ``name`` (KeyError if the bag has none)."""
        for t in self.topics:
            if t.name == name:
                return t
        raise KeyError(name)

    @property
    def counts(self) -> dict[str, int]:
        """``{topic: message_count}``."""
        return {t.name: t.message_count for t in self.topics}
