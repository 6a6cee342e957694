"""A minimal Foxglove WebSocket client, written from the protocol spec (foxglove.sdk.v1).

For tests, benchmarks and a quick look without Foxglove (``python -m wave_bringup.live_client
ws://127.0.0.1:8765 /platform/pose``): connect, read the server's ``advertise`` list, subscribe to
channels by topic, take the binary ``messageData`` frames (opcode 1: uint32 subscription id,
uint64 log time [ns], payload; little-endian), and decode a payload with the schema its channel
advertised: ``ros2msg``/``cdr`` through rosbags (from the definition text, not from the installed
ROS types), ``protobuf`` through google.protobuf (from the advertised FileDescriptorSet).
"""

from __future__ import annotations

import argparse
import base64
import json
import signal
import struct
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

#: the WebSocket subprotocol of the Foxglove SDK's server
SUBPROTOCOL = 'foxglove.sdk.v1'
OP_MESSAGE_DATA = 1
_HEADER = struct.Struct('<BIQ')


class LiveClientError(RuntimeError):
    """The server did not answer as the protocol says (or not in time)."""


@dataclass(frozen=True)
class ChannelInfo:
    """One advertised channel."""

    id: int
    topic: str
    encoding: str
    schema_name: str
    schema_encoding: str
    schema: str


@dataclass(frozen=True)
class Message:
    """One ``messageData`` frame: the channel, its log time [ns] and payload bytes."""

    channel: ChannelInfo
    log_time_ns: int
    data: bytes


class LiveClient:
    """A connection to a live view; ``subscribe()`` then iterate ``messages()``."""

    def __init__(self, url: str, timeout_s: float = 10.0) -> None:
        import websocket  # lazy: websocket-client, the client's only dependency

        self._ws = websocket.create_connection(url, subprotocols=[SUBPROTOCOL], timeout=timeout_s)
        self.server_info: dict[str, Any] = {}
        self.channels: dict[int, ChannelInfo] = {}
        self._subs: dict[int, ChannelInfo] = {}
        self._pending: list[Message] = []
        deadline = time.monotonic() + timeout_s
        while not self.channels and time.monotonic() < deadline:
            self._read_one()
        if not self.channels:
            raise LiveClientError(f'{url}: no channels advertised within {timeout_s:g} s')

    def _read_one(self) -> None:
        frame = self._ws.recv()
        if frame in ('', b''):  # the server closed the connection
            import websocket  # lazy: as __init__

            raise websocket.WebSocketConnectionClosedException('closed by the server')
        if isinstance(frame, str):
            msg = json.loads(frame)
            op = msg.get('op')
            if op == 'serverInfo':
                self.server_info = msg
            elif op == 'advertise':
                for ch in msg['channels']:
                    info = ChannelInfo(
                        int(ch['id']),
                        ch['topic'],
                        ch['encoding'],
                        ch.get('schemaName', ''),
                        ch.get('schemaEncoding', ''),
                        ch.get('schema', ''),
                    )
                    self.channels[info.id] = info
            elif op == 'unadvertise':
                for cid in msg.get('channelIds', []):
                    self.channels.pop(int(cid), None)
            return
        if len(frame) >= _HEADER.size and frame[0] == OP_MESSAGE_DATA:
            _op, sub_id, log_time = _HEADER.unpack_from(frame)
            ch = self._subs.get(sub_id)
            if ch is not None:
                self._pending.append(Message(ch, log_time, bytes(frame[_HEADER.size :])))

    def topic_channel(self, topic: str) -> ChannelInfo:
        for ch in self.channels.values():
            if ch.topic == topic:
                return ch
        msg = f'no channel {topic!r}; advertised: {", ".join(sorted(self.topics()))}'
        raise LiveClientError(msg)

    def topics(self) -> list[str]:
        return [c.topic for c in self.channels.values()]

    def subscribe(self, topics: Sequence[str]) -> None:
        subs = []
        for topic in topics:
            ch = self.topic_channel(topic)
            sub_id = len(self._subs) + 1
            self._subs[sub_id] = ch
            subs.append({'id': sub_id, 'channelId': ch.id})
        self._ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))

    def messages(self, duration_s: float, stop: threading.Event | None = None) -> Iterator[Message]:
        """Messages of the subscribed channels for ``duration_s`` of wall time (or until
        ``stop`` is set, or the server closes the connection)."""
        import websocket  # lazy: as __init__

        end = time.monotonic() + duration_s
        while time.monotonic() < end and not (stop is not None and stop.is_set()):
            while self._pending:
                yield self._pending.pop(0)
            self._ws.settimeout(max(0.01, min(0.5, end - time.monotonic())))
            try:
                self._read_one()
            except websocket.WebSocketTimeoutException:
                continue
            except websocket.WebSocketConnectionClosedException:
                break
        yield from self._pending
        self._pending.clear()

    def close(self) -> None:
        self._ws.close()

    def __enter__(self) -> LiveClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ---- decoding with the advertised schema ------------------------------------------------------


class Decoder:
    """Decodes payloads with their channel's advertised schema (cached per channel)."""

    def __init__(self) -> None:
        self._ros: dict[int, Any] = {}
        self._proto: dict[int, Any] = {}

    def decode(self, msg: Message) -> Any:
        ch = msg.channel
        if ch.encoding == 'cdr' and ch.schema_encoding == 'ros2msg':
            return self._ros_decoder(ch)(msg.data)
        if ch.encoding == 'protobuf' and ch.schema_encoding == 'protobuf':
            cls = self._proto_class(ch)
            out = cls()
            out.ParseFromString(msg.data)
            return out
        raise LiveClientError(f'{ch.topic}: no decoder for {ch.encoding}/{ch.schema_encoding}')

    def _ros_decoder(self, ch: ChannelInfo) -> Any:
        if ch.id not in self._ros:
            from rosbags.typesys import Stores, get_typestore  # lazy: decoding only
            from rosbags.typesys.msg import get_types_from_msg  # lazy: as above

            store = get_typestore(Stores.EMPTY)
            types: dict[str, Any] = {}
            # the ros2msg schema: the main definition, then each dependency after a separator
            parts = ch.schema.split('=' * 80 + '\n')
            types.update(get_types_from_msg(parts[0], ch.schema_name))
            for part in parts[1:]:
                head, _, body = part.partition('\n')
                name = head.removeprefix('MSG: ').strip()
                types.update(get_types_from_msg(body, name))
            store.register(types)
            name = ch.schema_name
            self._ros[ch.id] = lambda data, s=store, n=name: s.deserialize_cdr(data, n)
        return self._ros[ch.id]

    def _proto_class(self, ch: ChannelInfo) -> Any:
        if ch.id not in self._proto:
            from google.protobuf import descriptor_pb2, descriptor_pool  # lazy: decoding only
            from google.protobuf.message_factory import GetMessageClass  # lazy: as above

            fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(ch.schema))
            pool = descriptor_pool.DescriptorPool()
            for fd in fds.file:
                pool.Add(fd)
            self._proto[ch.id] = GetMessageClass(pool.FindMessageTypeByName(ch.schema_name))
        return self._proto[ch.id]


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog='python -m wave_bringup.live_client',
        description='Connect to a live view (wavecomp run --live), print what it advertises, and '
        'the log time and type of the messages of the given topics.',
    )
    p.add_argument('url', help='e.g. ws://127.0.0.1:8765')
    p.add_argument('topics', nargs='*', help='topics to subscribe to (none: list the channels)')
    p.add_argument('--all', action='store_true', help='subscribe to every advertised channel')
    p.add_argument(
        '--count',
        action='store_true',
        help='print one line at the end (messages and bytes received) instead of each message',
    )
    p.add_argument('--seconds', type=float, default=5.0, help='how long to listen (default 5)')
    args = p.parse_args(argv)
    try:
        client = LiveClient(args.url)
    except (OSError, ValueError, LiveClientError) as exc:
        print(f'live_client: cannot connect to {args.url}: {exc}', file=sys.stderr)
        return 2
    topics = client.topics() if args.all else args.topics
    stopped = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stopped.set())
    with client:
        if not args.count:
            for ch in sorted(client.channels.values(), key=lambda c: c.topic):
                print(f'{ch.topic}  [{ch.schema_name}, {ch.encoding}]')
        if not topics:
            return 0
        try:
            client.subscribe(topics)
        except LiveClientError as exc:
            print(f'live_client: {exc}', file=sys.stderr)
            return 2
        decoder = Decoder()
        n = size = 0
        t0 = time.monotonic()
        for m in client.messages(args.seconds, stop=stopped):
            n, size = n + 1, size + len(m.data)
            if not args.count:
                value = decoder.decode(m)
                print(f'{m.log_time_ns / 1e9:12.3f} s  {m.channel.topic}  {type(value).__name__}')
        if args.count:
            wall = time.monotonic() - t0
            print(
                f'{n} messages, {size / 1e6:.1f} MB in {wall:.1f} s ({n / max(wall, 1e-9):.0f}/s)'
            )
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
