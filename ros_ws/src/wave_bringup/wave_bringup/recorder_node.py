"""Recorder node: every topic of the graph into a rosbag2-compatible MCAP bag (DESIGN.md §6).

The node discovers the topics of the graph (at start and every ``discovery_period_s`` of wall
time, so it also catches topics that appear later), and subscribes to each with ``raw=True`` as
soon as it has a publisher, with a QoS compatible with all of its publishers (reliable if they all
are, transient local if they all are, keep-last ``max_cache``). The CDR bytes are written
unchanged by :class:`wave_bringup.bag.writer.BagWriter` into ``<output_dir>/<bag_name>_0.mcap``;
``metadata.yaml`` is written on close (SIGINT, SIGTERM, or :meth:`RecorderNode.close`).

Timestamps:

* ``log_time`` = receive time on the node clock. The orchestrator starts the recorder with
  ``use_sim_time:=true``, so in lockstep this is the sim time of the tick. Before the first
  /clock message the ROS clock reads 0: such messages (latched or early ones) are logged at 0,
  the sim epoch, rather than at wall time, which would put them after the whole run. Per topic
  ``log_time`` never decreases (a message is never logged before the previous one of its topic).
* ``publish_time`` = the DDS source timestamp of the message (``message_info``; wall clock), as
  rosbag2 Jazzy's ``send_timestamp``; the receive time if the middleware gives none. Under the
  EventsExecutor (``run.executor: events``), whose callbacks cannot take a MessageInfo in this
  rclpy, it is the wall-clock receive time, and the record's sequence is the recorder's own
  per-topic count of the messages it received (1, 2, ...) instead of the publisher's.

Parameters: ``output_dir``, ``bag_name`` (file stem, default the directory name),
``discovery_period_s``, ``topics`` (empty: all), ``exclude_topics``, ``include_hidden``,
``custom_data_json`` (a JSON object stored in ``custom_data``: config hash, predictor, …),
``max_cache`` (subscription depth), ``chunk_size_bytes``, ``flush_period_s``,
``diagnostics_period_s``.

While it writes, the recorder holds an exclusive ``flock`` on ``<output_dir>/.recording.lock``
(:mod:`wave_bringup.bag.lock`; released and removed on close, released by the kernel if the
process dies), so ``wavecomp bag recover`` refuses to touch a bag that is still being written.
A write that fails (a full disk: ENOSPC, or any other OSError) stops the recording: the error is
logged with its cause ("no space left on device (ENOSPC)"), the node shuts down, the bag is closed
as far as the disk allows, and the process exits with :data:`EXIT_WRITE_FAILED`.

The recorder does not record its own /diagnostics status (rosbag2's recorder publishes none): it
is published on the wall clock, and would make the bag of a lockstep run depend on wall time.

For the orchestrator (start the recorder first, then wait before starting the sim): the node
logs ``subscribed <topic> [<type>] ...`` per topic, and its /diagnostics status (name
``/recorder``) carries ``subscribed_topics`` (count), ``subscribed`` (names), ``matched`` (topics
whose subscription has matched at least one publisher: the subscriber side of discovery, after
which nothing published is lost) and ``unmatched``; it is published every
``diagnostics_period_s`` and at once whenever the matched set changes.
:meth:`RecorderNode.subscribed_topics` and :meth:`RecorderNode.matched_publishers` give the same
in-process. (A publisher's ``get_subscription_count() > 0`` is the other side of discovery; the
subscription may match a few ms later and drop what comes before.)
"""

from __future__ import annotations

import errno
import json
import os
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterDescriptor
from rclpy._rclpy_pybind11 import RCLError
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.serialization import deserialize_message

from wave_bringup.bag.errors import BagError
from wave_bringup.bag.lock import RecordingLock
from wave_bringup.bag.msgdefs import message_class
from wave_bringup.bag.msgdefs import type_hash as installed_type_hash
from wave_bringup.bag.qos import adapt_request, qos_to_dict
from wave_bringup.bag.writer import DEFAULT_CHUNK_SIZE, BagWriter
from wavecomp_common.config import ConfigError, param, validate
from wavecomp_common.diagnostics import DiagnosticsPublisher
from wavecomp_common.node_main import run_node
from wavecomp_common.ros_params import declare_config
from wavecomp_common.spin import executor_kind

#: exit code of a recorder whose bag could not be written (sysexits EX_IOERR), e.g. a full disk
EXIT_WRITE_FAILED = 74


class RecorderWriteError(BagError):
    """The bag cannot be written (the disk is full, read-only, ...); names the cause."""


def write_failure_text(exc: OSError, path: str | os.PathLike[str]) -> str:
    """One line naming a failed bag write and its cause, e.g. '... no space left on device
    (ENOSPC) ...', and what to do about the incomplete bag."""
    name = errno.errorcode.get(exc.errno) if exc.errno else None
    reason = (exc.strerror or str(exc) or type(exc).__name__).lower()
    cause = f'{reason} ({name})' if name else reason
    bag = Path(path)
    return (
        f'cannot write the bag {bag}: {cause}; recording stopped, the bag is incomplete '
        f'(make room, then `wavecomp bag recover {bag.parent}`)'
    )


@dataclass(frozen=True)
class RecorderConfig:
    """Scalar parameters of the recorder (the topic lists are declared separately)."""

    output_dir: str = param('.', doc='bag directory (created; e.g. runs/<run_id>)')
    bag_name: str = param('', doc='storage file stem: <bag_name>_0.mcap (default: directory name)')
    discovery_period_s: float = param(0.2, 0.01, 60.0, 's', 'wall-clock period of topic discovery')
    include_hidden: bool = param(
        False, doc='also record hidden topics (a name part starting with _)'
    )
    custom_data_json: str = param('', doc='JSON object stored in metadata custom_data')
    max_cache: int = param(
        1000, 1, 1_000_000, 'messages', 'subscription depth (keep-last) per topic'
    )
    chunk_size_bytes: int = param(
        DEFAULT_CHUNK_SIZE, 1024, 1 << 30, 'B', 'uncompressed size after which a chunk is written'
    )
    flush_period_s: float = param(
        1.0, 0.0, 60.0, 's', 'wall-clock age after which an open chunk is written'
    )
    diagnostics_period_s: float = param(1.0, 0.05, 60.0, 's', 'wall-clock period of /diagnostics')

    def __post_init__(self) -> None:
        validate(self)


def custom_data_from_json(text: str) -> dict[str, str]:
    """``custom_data_json`` -> string mapping (non-string values as JSON text)."""
    if not text.strip():
        return {}
    try:
        data = json.loads(text)
    except ValueError as exc:
        raise ConfigError(f'custom_data_json: not JSON ({exc})') from None
    if not isinstance(data, dict):
        raise ConfigError(f'custom_data_json: expected a JSON object, got {type(data).__name__}')
    return {str(k): v if isinstance(v, str) else json.dumps(v) for k, v in data.items()}


def is_hidden(topic: str) -> bool:
    """True for hidden topics (some name token starts with ``_``), as ``ros2 bag record`` skips."""
    return any(part.startswith('_') for part in topic.split('/'))


class RecorderNode(Node):
    """Records every (selected) topic of the graph into one bag; see the module docstring."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__('recorder', **kwargs)
        try:
            self.cfg = declare_config(self, RecorderConfig)
        except (InvalidParameterValueException, InvalidParameterTypeException) as exc:
            raise ConfigError(str(exc)) from None
        self.topics_filter = self._string_list('topics', 'record only these topics (empty: all)')
        self.exclude_topics = self._string_list('exclude_topics', 'never record these topics')
        custom = custom_data_from_json(self.cfg.custom_data_json)
        out = Path(self.cfg.output_dir)
        self._lock = RecordingLock(out)
        try:
            self._lock.acquire()  # held until close(): `bag recover` refuses meanwhile
            self.writer = BagWriter(
                out,
                self.cfg.bag_name or None,
                chunk_size=self.cfg.chunk_size_bytes,
                flush_period_s=self.cfg.flush_period_s,
                custom_data=custom,
            )
        except BagError as exc:
            self._lock.release()
            raise ConfigError(f'output_dir: {exc}') from None
        except OSError as exc:  # the header could not be written (a full disk)
            self._lock.release()
            name = self.cfg.bag_name or out.name
            raise RecorderWriteError(write_failure_text(exc, out / f'{name}_0.mcap')) from None
        #: set (one line naming the cause) when a write failed and the recording stopped
        self.write_failure: str | None = None
        self._subs: dict[str, Any] = {}
        self._types: dict[str, str] = {}
        self._last_log: dict[str, int] = {}
        self._received: dict[str, int] = {}  # per topic, when the executor gives no MessageInfo
        #: callbacks take a MessageInfo (not under the EventsExecutor: wavecomp_common.spin)
        self._with_info = executor_kind() != 'events'
        self._skipped: dict[str, str] = {}
        self._matched: frozenset[str] = frozenset()
        self.write_errors = 0
        self._closed = False
        self._diag = DiagnosticsPublisher(self, hardware_id='recorder')
        self._own_name = self.get_fully_qualified_name()
        self._own_marker = self._own_name.encode()
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._discovery_timer = self.create_timer(
            self.cfg.discovery_period_s, self.discover, clock=wall
        )
        self._flush_timer = self.create_timer(
            max(0.05, min(self.cfg.flush_period_s, 1.0) / 2), self._flush_if_due, clock=wall
        )
        self._diag_timer = self.create_timer(
            self.cfg.diagnostics_period_s, self.publish_diagnostics, clock=wall
        )
        self.get_logger().info(f'recording to {self.writer.path}')
        self.discover()

    def _string_list(self, name: str, doc: str) -> tuple[str, ...]:
        # dynamically typed: an empty list override arrives as a (byte) array of no type
        p = self.declare_parameter(
            name,
            None,
            ParameterDescriptor(
                name=name, description=f'{doc}; a list of topic names', dynamic_typing=True
            ),
        )
        value = p.value if p.value is not None else []
        if isinstance(value, str) or not all(isinstance(v, str) for v in value):
            raise ConfigError(f'{name}: expected a list of topic names, got {value!r}')
        return tuple(self.resolve_topic_name(v) for v in value if v)

    # -- discovery -----------------------------------------------------------------------------

    def selected(self, topic: str) -> bool:
        """True if ``topic`` is to be recorded (topic filter, exclusions, hidden topics)."""
        if topic in self.exclude_topics:
            return False
        if self.topics_filter:
            return topic in self.topics_filter
        return self.cfg.include_hidden or not is_hidden(topic)

    def discover(self) -> None:
        """Subscribe to every selected topic that has a publisher and no subscription yet."""
        if self._closed:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in self._skipped or not self.selected(topic):
                continue
            if len(types) != 1:
                self._skip(topic, f'has {len(types)} types {types}; recording none')
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # subscribers only: wait for a publisher to learn the offered QoS
            self._subscribe(topic, types[0], infos)
        matched = frozenset(t for t, n in self.matched_publishers().items() if n > 0)
        if matched != self._matched:  # tell a waiting orchestrator at once
            self._matched = matched
            self.publish_diagnostics()

    def _skip(self, topic: str, why: str) -> None:
        self._skipped[topic] = why
        self.get_logger().warning(f'not recording {topic}: {why}')

    def _subscribe(self, topic: str, type_name: str, infos: list[Any]) -> None:
        try:
            cls = message_class(type_name)
        except BagError as exc:
            self._skip(topic, str(exc))
            return
        profiles = [qos_to_dict(i.qos_profile) for i in infos]
        hashes = [str(i.topic_type_hash) for i in infos]
        digest = next((h for h in hashes if h.startswith('RIHS')), '') or installed_type_hash(
            type_name
        )
        try:
            self.writer.add_topic(topic, type_name, profiles, digest)
        except BagError as exc:
            self._skip(topic, str(exc))
            return
        qos = adapt_request(profiles, depth=self.cfg.max_cache)
        self._types[topic] = type_name
        self._last_log[topic] = 0
        if self._with_info:
            cb = lambda data, info, t=topic: self._on_message(t, data, info)  # noqa: E731
        else:  # the EventsExecutor cannot pass a MessageInfo (wavecomp_common.spin)
            cb = lambda data, t=topic: self._on_message(t, data, None)  # noqa: E731
        self._subs[topic] = self.create_subscription(cls, topic, cb, qos, raw=True)
        self.get_logger().info(
            f'subscribed {topic} [{type_name}] {qos.reliability.name.lower()}/'
            f'{qos.durability.name.lower()} depth {qos.depth} ({len(infos)} publisher(s))'
        )

    # -- recording -----------------------------------------------------------------------------

    def _on_message(self, topic: str, data: bytes, info: dict[str, Any] | None) -> None:
        if self._closed or self.write_failure is not None:
            return
        if topic == '/diagnostics' and self._is_own_status(data):
            return
        now = self.get_clock().now().nanoseconds
        log_time = max(now, self._last_log[topic])
        self._last_log[topic] = log_time
        if info is not None:
            publish_time = int(info.get('source_timestamp') or 0) or log_time
            seq = int(info.get('publication_sequence_number') or 0)
        else:
            publish_time = time.time_ns()
            seq = self._received[topic] = self._received.get(topic, 0) + 1
        try:
            self.writer.write(topic, data, log_time, publish_time, seq)
        except BagError as exc:
            self.write_errors += 1
            if self.write_errors == 1 or self.write_errors % 100 == 0:
                self.get_logger().error(f'write failed ({self.write_errors}x): {exc}')
        except OSError as exc:  # the disk refused the bytes: ENOSPC, EIO, EROFS, ...
            self.write_errors += 1
            self.fail_write(exc)

    def _flush_if_due(self) -> None:
        if self._closed or self.write_failure is not None:
            return
        try:
            self.writer.flush_if_due()
        except OSError as exc:
            self.fail_write(exc)

    def fail_write(self, exc: OSError) -> None:
        """A bag write failed: log its cause, stop recording and shut the node down.

        The process then exits with :data:`EXIT_WRITE_FAILED` (see :func:`main`); :meth:`close`
        closes the bag as far as the disk allows.
        """
        if self.write_failure is not None:
            return
        self.write_failure = write_failure_text(exc, self.writer.path)
        self.get_logger().fatal(self.write_failure)
        self.context.try_shutdown()

    def _is_own_status(self, data: bytes) -> bool:
        """True for the recorder's own /diagnostics status (not recorded: see module docstring)."""
        if self._own_marker not in data:
            return False

        status = deserialize_message(data, DiagnosticArray).status
        return bool(status) and all(st.name == self._own_name for st in status)

    def subscribed_topics(self) -> dict[str, str]:
        """``{topic: type}`` of every topic being recorded."""
        return dict(self._types)

    def matched_publishers(self) -> dict[str, int]:
        """``{topic: publishers its subscription has matched}`` (the subscriber side of discovery).

        A topic is safe to publish on (nothing lost to discovery) once this is > 0.
        """
        return {t: sub.get_publisher_count() for t, sub in self._subs.items()}

    @property
    def message_counts(self) -> dict[str, int]:
        """Messages recorded so far, per topic."""
        return self.writer.message_counts

    def publish_diagnostics(self) -> None:
        """One /diagnostics status: subscribed topics, counts, bag path, write errors."""
        if self._closed:
            return
        counts = self.writer.message_counts
        matched = self.matched_publishers()
        values: dict[str, object] = {
            'bag': str(self.writer.directory),
            'subscribed_topics': len(self._subs),
            'subscribed': ','.join(sorted(self._subs)),
            'matched': ','.join(sorted(t for t, n in matched.items() if n > 0)),
            'unmatched': ','.join(sorted(t for t, n in matched.items() if n == 0)),
            'messages': sum(counts.values()),
            'write_errors': self.write_errors,
        }
        values.update({f'count {t}': n for t, n in sorted(counts.items())})
        level = 1 if self.write_errors else 0
        self._diag.publish(values, level=level, message='write errors' if level else 'recording')

    def close(self) -> Path:
        """Stop recording: write the last chunk, the summary and metadata.yaml (idempotent)."""
        if self._closed:
            return self.writer.directory
        self._closed = True
        path = self.writer.directory
        try:
            self.writer.close()
        except OSError as exc:
            if self.write_failure is None:
                self.write_failure = write_failure_text(exc, self.writer.path)
            text = f'bag not closed: {self.write_failure}'
        else:
            text = (
                f'bag closed: {self.writer.path} ({self.writer.message_count} messages, '
                f'{len(self._subs)} topics)'
            )
        finally:
            self._lock.release()
        if self.context.ok():
            self.get_logger().info(text)
        else:  # after SIGINT/SIGTERM (or a failed write) the context (and /rosout) is gone
            print(f'[recorder] {text}', file=sys.stderr, flush=True)
        return path


def main(args: list[str] | None = None) -> int:
    """``recorder_node [--ros-args -p output_dir:=... -p bag_name:=...]``; SIGINT/SIGTERM close."""
    # rclpy's SIGINT handler shuts the context down (spin returns, run_node closes the bag) and
    # then calls Python's handler, whose KeyboardInterrupt could land in the middle of a write:
    # let Python's part do nothing.
    signal.signal(signal.SIGINT, lambda *_: None)
    nodes: list[RecorderNode] = []

    def factory() -> RecorderNode:
        nodes.append(RecorderNode())
        return nodes[-1]

    try:
        code = run_node(factory, args)
    except RecorderWriteError as exc:  # at start: not even the file header could be written
        print(f'[recorder] {exc}', file=sys.stderr, flush=True)
        return EXIT_WRITE_FAILED
    except RCLError as exc:
        # rclpy race: the signal handler shut the context down between the executor's checks,
        # so spin fails to build its wait set. run_node has closed the bag in its finally.
        if 'context is not valid' not in str(exc):
            raise
        code = 0
    failure = nodes[0].write_failure if nodes else None
    if failure is not None:  # the last line of the log names the cause
        print(f'[recorder] {failure}', file=sys.stderr, flush=True)
        return EXIT_WRITE_FAILED
    return code


if __name__ == '__main__':
    sys.exit(main())
