"""Reading bags: ``bag info``, messages in log-time order, and recovery after a crash.

:func:`bag_info` reads ``metadata.yaml`` (what ``ros2 bag info`` shows) or, for a bare MCAP file
or a directory without one, the MCAP summary; either way it checks the storage files it describes
(:func:`verify_storage`: the summary's message count, or a streaming pass with CRC checks when
there is no summary), so a truncated or garbage file is reported as damaged instead of described
by a stale metadata.yaml. :func:`read_messages` yields the serialized
messages in log-time order. :func:`recover` turns an MCAP whose writer was killed (no summary,
no footer, maybe a partial last chunk) into a valid bag again: every record up to the first
incomplete or corrupt one (chunk CRCs are checked) is rewritten, and metadata.yaml regenerated.
"""

from __future__ import annotations

import heapq
import os
import shutil
import time
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any, NamedTuple

import yaml
from mcap.exceptions import EndOfFile, InvalidMagic, McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from .errors import BagError
from .lock import RecordingLock, is_being_recorded
from .qos import parse_qos
from .records import NO_START_NS, BagInfo, BagMessage, FileInfo, TopicInfo
from .writer import CUSTOM_DATA_RECORD, BagWriter

__all__ = [
    'BagError',
    'Recovery',
    'bag_info',
    'format_info',
    'needs_recovery',
    'read_messages',
    'recover',
    'recover_bag',
    'storage_files',
    'verify_storage',
]

_MAGIC = bytes([137, 77, 67, 65, 80, 48, 13, 10])


def _bag_dir(path: str | os.PathLike[str]) -> Path:
    p = Path(path)
    if p.is_file() and p.suffix == '.mcap':
        return p.parent
    if not p.exists():
        msg = f'no bag at {p}'
        raise BagError(msg)
    return p


def _load_metadata(directory: Path) -> dict[str, Any] | None:
    path = directory / 'metadata.yaml'
    if not path.is_file():
        return None
    try:
        data = yaml.safe_load(path.read_text())
        meta = data['rosbag2_bagfile_information']
    except UnicodeDecodeError:  # binary garbage where the YAML should be
        msg = f'{path}: not a rosbag2 metadata file (not UTF-8 text)'
        raise BagError(msg) from None
    except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
        msg = f'{path}: not a rosbag2 metadata file ({exc!r})'
        raise BagError(msg) from None
    if not isinstance(meta, dict):
        msg = f'{path}: rosbag2_bagfile_information is not a mapping'
        raise BagError(msg)
    return meta


def storage_files(path: str | os.PathLike[str]) -> list[Path]:
    """The MCAP storage files of a bag (directory, or one .mcap file)."""
    p = Path(path)
    if p.is_file():
        return [p]
    directory = _bag_dir(p)
    meta = _load_metadata(directory)
    if meta is not None:
        files = [directory / Path(f).name for f in meta.get('relative_file_paths', [])]
        if missing := [str(f) for f in files if not f.is_file()]:
            msg = f'{directory}: storage files listed in metadata.yaml are missing: {missing}'
            raise BagError(msg)
        if meta.get('storage_identifier') != 'mcap':
            msg = f'{directory}: storage {meta.get("storage_identifier")!r} is not supported (mcap only)'
            raise BagError(msg)
        return files
    files = sorted(directory.glob('*.mcap'))
    if not files:
        msg = f'{directory}: no metadata.yaml and no .mcap file'
        raise BagError(msg)
    return files


def _damage(path: Path, exc: BaseException) -> str:
    """Why an MCAP file cannot be read, in words (one line)."""
    try:
        size = path.stat().st_size
    except OSError:
        size = -1
    if size == 0:
        return 'empty file (0 bytes)'
    if isinstance(exc, InvalidMagic):
        return 'not an MCAP file (no MCAP magic at its start)'
    if isinstance(exc, EndOfFile):
        return f'truncated: the file ({size} B) ends inside a record'
    text = ' '.join(str(exc).split())
    return f'{type(exc).__name__}: {text}' if text else type(exc).__name__


def _stream_count(f: Any) -> tuple[int, bool]:
    """(messages, footer reached) of a streaming pass over an MCAP file with CRC checks."""
    n, complete = 0, False
    for rec in StreamReader(f, validate_crcs=True).records:
        if isinstance(rec, Message):
            n += 1
        elif isinstance(rec, Footer):
            complete = True
    return n, complete


def verify_storage(path: Path, *, full: bool = False) -> tuple[int, bool]:
    """Check one MCAP storage file: (its message count, whether it has a summary).

    The count comes from the summary's Statistics record (written when the bag was closed); a
    file without one, or any file with ``full`` (slower: ~2 s for a 120 s run's bag), is streamed
    through with CRC checks to its footer (and with ``full``, compared with the summary).

    Raises:
        BagError: the file is missing, empty, not an MCAP file, truncated (no footer: its writer
            died or it was cut) or corrupt (a CRC mismatch), naming the file and the damage.
    """
    try:
        with path.open('rb') as f:
            try:
                summary = SeekingReader(f, validate_crcs=True).get_summary()
            except Exception:  # noqa: BLE001 - the streaming pass below names the damage
                summary = None
            counted = summary.statistics.message_count if summary and summary.statistics else None
            if counted is not None and not full:
                return counted, True
            f.seek(0)
            try:
                n, complete = _stream_count(f)
            except Exception as exc:  # noqa: BLE001 - any decoding failure is damage
                raise BagError(f'{path}: damaged: {_damage(path, exc)}') from None
    except OSError as exc:
        raise BagError(f'{path}: cannot read: {exc.strerror or exc}') from None
    if not complete:
        raise BagError(f'{path}: damaged: truncated (no footer)')
    if counted is not None and n != counted:
        raise BagError(f'{path}: damaged: holds {n} messages, its summary says {counted}')
    return n, counted is not None


def _info_from_metadata(directory: Path, meta: dict[str, Any]) -> BagInfo:
    try:
        topics = tuple(
            TopicInfo(
                t['topic_metadata']['name'],
                t['topic_metadata']['type'],
                t['topic_metadata']['serialization_format'],
                tuple(parse_qos(t['topic_metadata'].get('offered_qos_profiles'))),
                t['topic_metadata'].get('type_description_hash', ''),
                int(t['message_count']),
            )
            for t in meta.get('topics_with_message_count') or []
        )
        files = tuple(
            FileInfo(
                f['path'],
                int(f['starting_time']['nanoseconds_since_epoch']),
                int(f['duration']['nanoseconds']),
                int(f['message_count']),
            )
            for f in meta.get('files') or []
        )
        count = int(meta['message_count'])
        start = int(meta['starting_time']['nanoseconds_since_epoch'])
        duration = int(meta['duration']['nanoseconds'])
        version = int(meta['version'])
        storage = str(meta['storage_identifier'])
    except (KeyError, TypeError, ValueError) as exc:
        msg = f'{directory}/metadata.yaml: missing or invalid field {exc!r}'
        raise BagError(msg) from None
    paths = [directory / Path(p).name for p in meta.get('relative_file_paths', [])]
    return BagInfo(
        path=directory,
        version=version,
        storage_identifier=storage,
        files=files,
        size_bytes=sum(p.stat().st_size for p in paths if p.is_file()),
        start_ns=start,
        duration_ns=duration,
        message_count=count,
        topics=topics,
        compression_format=str(meta.get('compression_format') or ''),
        compression_mode=str(meta.get('compression_mode') or ''),
        ros_distro=str(meta.get('ros_distro') or ''),
        custom_data=MappingProxyType(
            {str(k): str(v) for k, v in (meta.get('custom_data') or {}).items()}
        ),
    )


def _info_from_mcap(directory: Path, files: Sequence[Path]) -> BagInfo:
    topics: dict[str, TopicInfo] = {}
    file_infos = []
    custom: dict[str, str] = {}
    distro = ''
    for path in files:
        with path.open('rb') as f:
            try:
                reader = SeekingReader(f)
                summary = reader.get_summary()
            except Exception:  # noqa: BLE001 - verify_storage below names the damage
                summary = None
            if summary is None or summary.statistics is None:
                if is_being_recorded(directory):
                    msg = f'{path}: a recorder is still writing this bag (no summary yet)'
                    raise BagError(msg)
                verify_storage(path)  # raises, naming the damage (or a file without summary)
                msg = (
                    f'{path}: damaged: no summary (was the recorder killed?); '
                    f'recover it with `wavecomp bag recover {directory}`'
                )
                raise BagError(msg)
            stats = summary.statistics
            for cid, ch in summary.channels.items():
                schema = summary.schemas.get(ch.schema_id)
                n = stats.channel_message_counts.get(cid, 0)
                old = topics.get(ch.topic)
                topics[ch.topic] = TopicInfo(
                    ch.topic,
                    schema.name if schema else '',
                    ch.message_encoding,
                    tuple(parse_qos(ch.metadata.get('offered_qos_profiles'))),
                    ch.metadata.get('topic_type_hash', ''),
                    n + (old.message_count if old else 0),
                )
            start = stats.message_start_time if stats.message_count else NO_START_NS
            file_infos.append(
                FileInfo(
                    path.name,
                    start,
                    stats.message_end_time - stats.message_start_time if stats.message_count else 0,
                    stats.message_count,
                )
            )
            for rec in reader.iter_metadata():
                if rec.name == CUSTOM_DATA_RECORD:
                    custom.update(rec.metadata)
                elif rec.name == 'rosbag2' and 'serialized_metadata' in rec.metadata:
                    meta = yaml.safe_load(rec.metadata['serialized_metadata']) or {}
                    custom.update(
                        {str(k): str(v) for k, v in (meta.get('custom_data') or {}).items()}
                    )
                    distro = str(meta.get('ros_distro') or distro)
    counted = [f for f in file_infos if f.message_count]
    start = min((f.starting_time_ns for f in counted), default=NO_START_NS)
    end = max((f.starting_time_ns + f.duration_ns for f in counted), default=NO_START_NS)
    return BagInfo(
        path=directory,
        version=9,
        storage_identifier='mcap',
        files=tuple(file_infos),
        size_bytes=sum(p.stat().st_size for p in files),
        start_ns=start,
        duration_ns=end - start,
        message_count=sum(f.message_count for f in file_infos),
        topics=tuple(topics.values()),
        ros_distro=distro,
        custom_data=MappingProxyType(custom),
    )


def bag_info(path: str | os.PathLike[str], *, full_check: bool = False) -> BagInfo:
    """Metadata of a bag directory (from metadata.yaml) or of a bare .mcap (from its summary).

    Raises:
        BagError: no bag there, an unclosed MCAP (use :func:`recover`), a damaged storage file,
            or one whose message count is not what metadata.yaml lists.

    ``full_check`` streams through every storage file with CRC checks (:func:`verify_storage`).
    """
    p = Path(path)
    if p.is_file():
        info = _info_from_mcap(p.parent, [p])
        if full_check:
            verify_storage(p, full=True)
        return info
    directory = _bag_dir(p)
    meta = _load_metadata(directory)
    if meta is None:
        info = _info_from_mcap(directory, storage_files(directory))
        for f in storage_files(directory) if full_check else ():
            verify_storage(f, full=True)
        return info
    info = _info_from_metadata(directory, meta)
    listed = {f.path: f.message_count for f in info.files}
    for path in storage_files(directory):
        try:
            count, _summary = verify_storage(path, full=full_check)
        except BagError as exc:
            msg = (
                f'{exc} (metadata.yaml lists {listed.get(path.name, info.message_count)} '
                f'messages; `wavecomp bag recover {directory}` keeps the intact part)'
            )
            raise BagError(msg) from None
        want = listed.get(path.name, info.message_count if len(listed) <= 1 else None)
        if want is not None and count != want:
            msg = (
                f'{path}: holds {count} messages but {directory}/metadata.yaml lists {want}: '
                f'the bag is damaged or was rewritten (`wavecomp bag recover --force {directory}` '
                'rebuilds metadata.yaml from the file)'
            )
            raise BagError(msg)
    return info


def _size_text(n: int) -> str:
    size = float(n)
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if size < 1024 or unit == 'GiB':
            return f'{size:.0f} {unit}' if unit == 'B' else f'{size:.1f} {unit}'
        size /= 1024
    return f'{n} B'


def _time_text(ns: int) -> str:
    sec, nsec = divmod(ns, 10**9)
    try:
        stamp = time.strftime('%b %e %Y %H:%M:%S', time.localtime(sec))
    except (OverflowError, OSError, ValueError):
        stamp = '-'
    return f'{stamp}.{nsec:09d} ({sec}.{nsec:09d})'


def format_info(info: BagInfo) -> str:
    """The ``ros2 bag info`` text of a bag (plus its custom data)."""
    label = '{:<19}'.format
    files = [f.path for f in info.files] or ['-']
    lines = [label('Files:') + files[0]] + [label('') + f for f in files[1:]]
    lines += [
        label('Bag size:') + _size_text(info.size_bytes),
        label('Storage id:') + info.storage_identifier,
        label('ROS Distro:') + (info.ros_distro or '-'),
    ]
    if info.message_count:
        lines += [
            label('Duration:') + f'{info.duration_ns // 10**9}.{info.duration_ns % 10**9:09d}s',
            label('Start:') + _time_text(info.start_ns),
            label('End:') + _time_text(info.end_ns),
        ]
    else:
        lines += [label('Duration:') + '0.000000000s', label('Start:') + '-', label('End:') + '-']
    lines.append(label('Messages:') + str(info.message_count))
    width = max((len(t.name) for t in info.topics), default=0)
    tw = max((len(t.type) for t in info.topics), default=0)
    rows = [
        f'Topic: {t.name:<{width}} | Type: {t.type:<{tw}} | Count: {t.message_count} | '
        f'Serialization Format: {t.serialization_format}'
        for t in info.topics
    ]
    lines += [label('Topic information:' if i == 0 else '') + r for i, r in enumerate(rows)] or [
        label('Topic information:')
    ]
    lines += [label('Service:') + '0', label('Service information:').rstrip()]
    if info.compression_format or info.compression_mode:
        lines.append(label('Compression:') + f'{info.compression_format} ({info.compression_mode})')
    for i, (k, v) in enumerate(sorted(info.custom_data.items())):
        lines.append(label('Custom data:' if i == 0 else '') + f'{k}: {v}')
    return '\n'.join(lines)


def read_messages(
    path: str | os.PathLike[str],
    topics: Iterable[str] | None = None,
    start_ns: int | None = None,
    end_ns: int | None = None,
) -> Iterator[BagMessage]:
    """Messages of a bag in log-time order (ties: file order), with type names.

    Args:
        topics: only these topics (default all).
        start_ns: only messages with ``log_time >= start_ns``.
        end_ns: only messages with ``log_time < end_ns``.

    Raises:
        BagError: an unclosed or damaged MCAP (recover it first).
    """
    wanted = None if topics is None else set(topics)
    files = storage_files(path)

    def one(path: Path) -> Iterator[BagMessage]:
        with path.open('rb') as f:
            reader = SeekingReader(f, validate_crcs=True)
            try:
                if reader.get_summary() is None:
                    msg = f'{path} was not closed (no summary); run `wavecomp bag recover {path}`'
                    raise BagError(msg)
                for schema, channel, message in reader.iter_messages(
                    topics=None if wanted is None else sorted(wanted),
                    log_time_order=True,
                    starting_at=start_ns,
                    ending_before=end_ns,
                ):
                    yield BagMessage(
                        channel.topic,
                        schema.name if schema else '',
                        message.data,
                        message.log_time,
                        message.publish_time,
                    )
            except (McapError, ValueError, OSError) as exc:
                msg = f'{path}: cannot read messages: {exc!r}'
                raise BagError(msg) from None

    if len(files) == 1:
        yield from one(files[0])
    else:
        yield from heapq.merge(*(one(f) for f in files), key=lambda m: m.log_time)


# -- recovery ----------------------------------------------------------------------------------


def needs_recovery(path: str | os.PathLike[str]) -> bool:
    """True if the bag was not closed: no metadata.yaml, or an MCAP without its footer.

    (What the orchestrator checks after a recorder died; :func:`recover` repairs it.)
    """
    p = Path(path)
    directory = p.parent if p.is_file() else _bag_dir(p)
    if not (directory / 'metadata.yaml').is_file():
        return True
    for f in storage_files(directory):
        with f.open('rb') as stream:
            size = stream.seek(0, os.SEEK_END)
            if size < 2 * len(_MAGIC):
                return True
            stream.seek(size - len(_MAGIC))
            if stream.read(len(_MAGIC)) != _MAGIC:
                return True
    return False


class Recovery(NamedTuple):
    """Outcome of :func:`recover_bag`."""

    path: Path  # the (recovered) bag directory
    messages: int  # messages in the recovered bag
    truncated: bool  # the input ended before its footer (killed writer)
    error: str  # why reading stopped ('' if the input was complete)
    original: Path | None  # where the damaged input was kept (None: removed or untouched)


def _scan(
    path: Path,
) -> tuple[dict[int, Schema], dict[int, Channel], list[Message], dict[str, str], bool, str]:
    """Read every intact record of an MCAP file up to the first incomplete/corrupt one."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    custom: dict[str, str] = {}
    complete, error = False, ''
    with path.open('rb') as f:
        try:
            for rec in StreamReader(f, validate_crcs=True).records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    messages.append(rec)
                elif isinstance(rec, Metadata):
                    if rec.name == CUSTOM_DATA_RECORD:
                        custom.update(rec.metadata)
                    elif rec.name == 'rosbag2' and 'serialized_metadata' in rec.metadata:
                        meta = yaml.safe_load(rec.metadata['serialized_metadata']) or {}
                        custom.update(
                            {str(k): str(v) for k, v in (meta.get('custom_data') or {}).items()}
                        )
                elif isinstance(rec, Footer):
                    complete = True
        except Exception as exc:  # noqa: BLE001 - any decoding failure ends the intact prefix
            error = _damage(path, exc)
    return schemas, channels, messages, custom, complete, error


def recover_bag(
    path: str | os.PathLike[str],
    output: str | os.PathLike[str] | None = None,
    *,
    keep_original: bool = True,
    force: bool = False,
) -> Recovery:
    """Rebuild a valid bag from an MCAP whose writer died (e.g. SIGKILL of the recorder).

    Every schema, channel and message up to the first incomplete or corrupt record (chunk CRCs
    checked) is rewritten into a new MCAP with summary, and metadata.yaml is regenerated. The
    custom data recorded at open is restored, plus ``recovered: true``.

    Args:
        path: bag directory or its .mcap file.
        output: write the recovered bag to this new directory (default: in place; the damaged
            file is kept as ``<file>.truncated`` unless ``keep_original`` is False).
        force: rewrite even a bag that is complete and has its metadata.yaml.

    Raises:
        BagError: no bag there; a recorder still writes it (it holds the recording lock, see
            :mod:`wave_bringup.bag.lock`); or nothing to recover (no intact message in a
            damaged file: the bag is left as it is).
    """
    p = Path(path)
    directory = p.parent if p.is_file() else _bag_dir(p)
    lock = RecordingLock(directory, create=False).acquire()  # refuses while a recorder writes
    try:
        result = _recover_locked(p, directory, output, keep_original=keep_original, force=force)
        if output is None and lock.held:
            lock.release()  # the stale lock file of a killed recorder goes with the damage
        return result
    finally:
        lock.release(remove=False)


def _recover_locked(
    p: Path,
    directory: Path,
    output: str | os.PathLike[str] | None,
    *,
    keep_original: bool,
    force: bool,
) -> Recovery:
    if p.is_file():
        source = p
    else:
        candidates = sorted(directory.glob('*.mcap'))
        if len(candidates) != 1:
            msg = f'{directory}: expected one .mcap file to recover, found {len(candidates)}'
            raise BagError(msg)
        source = candidates[0]
    schemas, channels, messages, custom, complete, error = _scan(source)
    if complete and (directory / 'metadata.yaml').is_file() and not force and output is None:
        return Recovery(directory, len(messages), False, '', None)
    if not complete and not messages:
        msg = (
            f'{source}: nothing to recover: no intact message ({error or "no footer"}); '
            'the bag is left as it is'
        )
        raise BagError(msg)
    if not complete:
        custom['recovered'] = 'true'
    stem = source.stem[:-2] if source.stem.endswith('_0') else source.stem
    target = Path(output) if output is not None else directory / '.recovering'
    if target.exists():
        if output is not None:
            msg = f'{target} exists; choose a new output directory'
            raise BagError(msg)
        shutil.rmtree(target)
    writer = BagWriter(target, stem, custom_data=custom, flush_period_s=3600.0)
    try:
        by_topic: dict[int, str] = {}
        for cid, ch in sorted(channels.items()):
            schema = schemas.get(ch.schema_id)
            if schema is None:
                continue  # a channel without its schema cannot be decoded: skip it
            writer.add_topic(
                ch.topic,
                schema.name,
                ch.metadata.get('offered_qos_profiles', ''),
                ch.metadata.get('topic_type_hash', ''),
                serialization_format=ch.message_encoding,
                definition=schema.data.decode('utf-8', 'replace'),
            )
            by_topic[cid] = ch.topic
        written = 0
        for m in messages:
            topic = by_topic.get(m.channel_id)
            if topic is not None:
                writer.write(topic, m.data, m.log_time, m.publish_time, m.sequence)
                written += 1
    finally:
        writer.close()
    if output is not None:
        return Recovery(target, written, not complete, error, None)
    kept: Path | None = None
    if keep_original:
        kept = source.with_name(
            source.name + '.truncated' if not complete else source.name + '.orig'
        )
        os.replace(source, kept)
    else:
        source.unlink()
    os.replace(writer.path, directory / writer.file_name)
    os.replace(writer.metadata_path, directory / 'metadata.yaml')
    shutil.rmtree(target, ignore_errors=True)
    return Recovery(directory, written, not complete, error, kept)


def recover(
    path: str | os.PathLike[str],
    output: str | os.PathLike[str] | None = None,
    *,
    keep_original: bool = True,
) -> Path:
    """:func:`recover_bag`, returning the recovered bag directory."""
    return recover_bag(path, output, keep_original=keep_original).path
