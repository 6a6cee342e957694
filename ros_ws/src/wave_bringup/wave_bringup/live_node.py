"""Live view node: a Foxglove WebSocket server for a running graph or a replay (issue 19).

Started by the orchestrator with ``wavecomp run --live [PORT]`` (and by ``wavecomp replay
--live``) as a process of its own, node name ``live_view``. What it serves is described in
:mod:`wave_bringup.live_view`: every contract topic as a ``ros2msg``/CDR channel, a 3D scene and
the frames' transforms.

It never changes the run:

* it publishes nothing the graph reads: only its own status on /diagnostics (a wall-clock
  period, stamped with the newest sim time it has seen), /rosout and /parameter_events;
* it subscribes **only to what a client watches**: every ``poll_period_s`` of wall time it
  creates the subscription of each channel some client has subscribed to (the four scene inputs
  when the scene or the transforms are watched) and destroys the ones nobody watches, so with no
  client connected it takes no message at all;
* it **samples** rather than receives: its subscriptions live on a second node that no executor
  spins (``live_view_sampler``), best-effort, raw, keep-last 1 on the data topics, so DDS keeps
  only the newest sample of each and no Python callback runs per message; every
  ``1 / max_rate_hz`` of wall time the view takes what is there (the newest data sample; every
  queued /diagnostics and /deck/filter_delay message, depth :data:`STATUS_DEPTH`) and sends it.
  A lockstep graph at many times real time thus costs it ``max_rate_hz`` takes per channel per
  wall second, whatever the sim rate; a slow live view loses samples, it never holds a writer
  back. The CDR bytes go to the client as they came (never deserialized; the scene's inputs are
  decoded at ``scene_rate_hz`` only);
* the SDK keeps at most ``backlog_messages`` per client (the oldest dropped when a client is
  slow).

Parameters (LiveConfig): ``host`` (loopback by default), ``port`` (0: any free port),
``port_file`` (a JSON file written once the server listens: ``{"url", "host", "port"}``),
``max_rate_hz``, ``scene_rate_hz``, ``backlog_messages``, ``poll_period_s``,
``diagnostics_period_s``, and the Stewart geometry (``geometry.*``) the scene is drawn with.

Rejected inputs (counted on /diagnostics as ``rejected_<reason>``, logged, never a crash):
``undecodable`` (no CDR time stamp, a negative one, or a scene input that does not
deserialize), ``out_of_order`` (on a data topic, a stamp less than :data:`TIME_RESET_NS` older
than the topic's last one: not forwarded; the status topics, one status per publisher on its
own clock, are forwarded as they come),
``non_finite`` (a scene pose with NaN). Time that goes back further (``replay --loop``) starts
a new session: the clients are told to drop what they have (``time_resets``).
"""

from __future__ import annotations

import json
import math
import os
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import foxglove
from builtin_interfaces.msg import Time
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from stewart_controller.geometry import StewartGeometry
from wave_bringup.bag.msgdefs import message_class, message_definition
from wave_bringup.live_view import (
    LIVE_TOPICS,
    SCENE_INPUTS,
    SCENE_TOPIC,
    TF_TOPIC,
    PoseSample,
    SceneGeometry,
    SceneInput,
    cdr_stamp_ns,
    frame_transforms,
    scene_update,
)
from wavecomp_common.config import ConfigError, param, validate
from wavecomp_common.diagnostics import DiagnosticsPublisher, Rejections
from wavecomp_common.lifeline import PARENT_FD_ENV
from wavecomp_common.node_main import run_node
from wavecomp_common.ros_params import declare_config

NODE_NAME = 'live_view'
#: Foxglove's default WebSocket port (foxglove_bridge's too)
DEFAULT_PORT = 8765
LOOPBACK = '127.0.0.1'
#: a stamp this far behind its topic's last one is time starting over (a replay's next --loop
#: pass), not a reordered message [ns]
TIME_RESET_NS = 1_000_000_000


@dataclass(frozen=True)
class LiveConfig:
    """Settings of the live view node."""

    host: str = param(LOOPBACK, doc='address to listen on (loopback: this machine only)')
    port: int = param(DEFAULT_PORT, 0, 65535, '', 'WebSocket port (0: any free port)')
    port_file: str = param('', doc='JSON file written once listening: {"url", "host", "port"}')
    max_rate_hz: float = param(
        60.0,
        1.0,
        1000.0,
        'Hz',
        'wall rate of sampling every watched data topic (its newest sample)',
    )
    scene_rate_hz: float = param(30.0, 1.0, 120.0, 'Hz', 'scene and transform updates per wall s')
    backlog_messages: int = param(
        256, 8, 100_000, 'messages', 'per-client send queue (the oldest dropped when full)'
    )
    poll_period_s: float = param(
        0.1, 0.01, 5.0, 's', 'wall period of matching subscriptions to what clients watch'
    )
    diagnostics_period_s: float = param(1.0, 0.05, 60.0, 's', 'wall-clock period of /diagnostics')

    def __post_init__(self) -> None:
        validate(self)
        if not self.host.strip():
            raise ConfigError('host: expected an address to listen on, e.g. 127.0.0.1')


#: best-effort keep-last 1: DDS keeps the newest sample only; a slow live view never holds a
#: reliable writer back
LIVE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)
#: queue depth of the status topics, whose every message counts (one per node per period)
STATUS_DEPTH = 100
STATUS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=STATUS_DEPTH,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)
#: /deck/filter_delay is latched (transient local): the announcements made before, too. Reliable,
#: because Fast DDS sends a late joiner the writer's history only over a reliable match; a
#: keep-last reader never holds the writer back (a full history drops its oldest sample)
LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=STATUS_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
QOS_OF = {'/diagnostics': STATUS_QOS, '/deck/filter_delay': LATCHED_QOS}
#: topics with a status per publisher (each stamped on its own clock): every message is
#: forwarded, none is judged for its order or taken as the time going back
STATUS_TOPICS = frozenset(QOS_OF)


class _Watchers:
    """Client subscriptions per channel id, counted from the SDK's server thread."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.by_channel: dict[int, int] = {}

    def on_subscribe(self, client: Any, channel: Any) -> None:
        with self._lock:
            self.by_channel[channel.id] = self.by_channel.get(channel.id, 0) + 1

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        with self._lock:
            n = self.by_channel.get(channel.id, 0) - 1
            if n > 0:
                self.by_channel[channel.id] = n
            else:
                self.by_channel.pop(channel.id, None)

    def total(self) -> int:
        with self._lock:
            return sum(self.by_channel.values())


class LiveViewNode(Node):
    """Serves the graph to Foxglove clients; see the module docstring."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        try:
            self.cfg = declare_config(self, LiveConfig)
            geom = declare_config(self, StewartGeometry, 'geometry.')
        except (InvalidParameterValueException, InvalidParameterTypeException) as exc:
            raise ConfigError(str(exc)) from None
        self.scene_geometry = SceneGeometry.from_stewart(geom)
        self.rejections = Rejections(self)
        self._fox = foxglove.Context()
        self._channels: dict[str, Any] = {}
        for topic, type_name in LIVE_TOPICS.items():
            schema = foxglove.Schema(
                name=type_name, encoding='ros2msg', data=message_definition(type_name).encode()
            )
            self._channels[topic] = foxglove.Channel(
                topic, message_encoding='cdr', schema=schema, context=self._fox
            )
        self._scene_channel = SceneUpdateChannel(SCENE_TOPIC, context=self._fox)
        self._tf_channel = FrameTransformsChannel(TF_TOPIC, context=self._fox)
        self._watchers = _Watchers()
        try:
            self.server = foxglove.start_server(
                name=f'wavecomp {self.get_namespace().strip("/") or "live view"}',
                host=self.cfg.host,
                port=self.cfg.port,
                context=self._fox,
                server_listener=self._watchers,
                message_backlog_size=self.cfg.backlog_messages,
            )
        except Exception as exc:  # noqa: BLE001 - the SDK raises its own error types
            raise ConfigError(
                f'port: cannot listen on {self.cfg.host}:{self.cfg.port} ({exc}); choose another '
                'port (--live PORT), or 0 for any free port'
            ) from None
        self.port = int(self.server.port)
        self.url = ws_url(self.cfg.host, self.port)
        if self.cfg.port_file:
            self._write_port_file(Path(self.cfg.port_file))
        self.sent: dict[str, int] = dict.fromkeys(LIVE_TOPICS, 0)
        #: holds the subscriptions; never spun (the view takes from them at its own rate)
        self._sampler = Node(
            f'{NODE_NAME}_sampler',
            context=self.context,
            enable_rosout=False,
            start_parameter_services=False,
        )
        self._subs: dict[str, Any] = {}
        self._last_stamp: dict[str, int] = {}
        self._latest: dict[str, bytes] = {}
        self._scene_dirty = False
        self._scene_input = SceneInput()
        self.scene_updates = 0
        self.time_resets = 0
        self.newest_stamp_ns = 0
        self._closed = False
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._diag = DiagnosticsPublisher(self, hardware_id='live_view')
        self._poll_timer = self.create_timer(
            self.cfg.poll_period_s, self.sync_subscriptions, clock=wall
        )
        self._sample_timer = self.create_timer(1.0 / self.cfg.max_rate_hz, self.sample, clock=wall)
        self._scene_timer = self.create_timer(
            1.0 / self.cfg.scene_rate_hz, self.publish_scene, clock=wall
        )
        self._diag_timer = self.create_timer(
            self.cfg.diagnostics_period_s, self.publish_diagnostics, clock=wall
        )
        self.get_logger().info(
            f'live view on {self.url} ({len(self._channels)} topics, {SCENE_TOPIC}, {TF_TOPIC}); '
            'connect Foxglove or Lichtblick: Open connection -> Foxglove WebSocket'
        )

    def _write_port_file(self, path: Path) -> None:
        tmp = path.with_name(path.name + '.tmp')
        tmp.write_text(json.dumps({'url': self.url, 'host': self.cfg.host, 'port': self.port}))
        os.replace(tmp, path)

    # ---- what the clients watch ---------------------------------------------------------------

    def watched_topics(self) -> set[str]:
        """Contract topics to subscribe now: those a client watches, plus the scene's inputs
        while the scene or the transforms are watched."""
        out = {t for t, ch in self._channels.items() if ch.has_sinks()}
        if self._scene_channel.has_sinks() or self._tf_channel.has_sinks():
            out.update(SCENE_INPUTS)
        return out

    def sync_subscriptions(self) -> None:
        """Create the subscriptions of the watched topics, destroy the others."""
        if self._closed:
            return
        want = self.watched_topics()
        for topic in sorted(set(self._subs) - want):
            self._sampler.destroy_subscription(self._subs.pop(topic))
            self._latest.pop(topic, None)
        for topic in sorted(want - set(self._subs)):
            self._subs[topic] = self._sampler.create_subscription(
                message_class(LIVE_TOPICS[topic]),
                topic,
                _never_called,
                QOS_OF.get(topic, LIVE_QOS),
                raw=True,
            )

    def sample(self) -> None:
        """Take what each subscription holds (the newest data sample; every queued status
        message) and hand it to :meth:`on_message`."""
        if self._closed:
            return
        for topic, sub in self._subs.items():
            for _ in range(STATUS_DEPTH):
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, True)
                if taken is None:
                    break
                self.on_message(topic, taken[0])

    @property
    def subscribed_topics(self) -> tuple[str, ...]:
        return tuple(sorted(self._subs))

    # ---- forwarding ---------------------------------------------------------------------------

    def on_message(self, topic: str, data: bytes) -> None:
        """One raw message: to its channel if watched and, if a scene input, kept for the scene."""
        stamp = cdr_stamp_ns(data)
        if stamp is None:
            self.rejections.reject('undecodable', f'{topic}: no CDR time stamp')
            return
        if topic not in STATUS_TOPICS and not self._in_order(topic, stamp):
            return
        if topic in SCENE_INPUTS:
            self._latest[topic] = data
            self._scene_dirty = True
        channel = self._channels[topic]
        if channel.has_sinks():
            channel.log(data, log_time=stamp)
            self.sent[topic] += 1

    def _in_order(self, topic: str, stamp: int) -> bool:
        """A data topic's stamp against its last one: False (rejected) if it is a little older;
        a new session if time went back further (a replay's next --loop pass)."""
        last = self._last_stamp.get(topic)
        if last is not None and stamp < last:
            if last - stamp < TIME_RESET_NS:
                self.rejections.reject(
                    'out_of_order', f'{topic}: stamp {stamp} ns < last {last} ns'
                )
                return False
            # time went back by more than a step: a replay's next --loop pass, or a new run on
            # this domain. Start over, and tell the clients to drop what they have (new session)
            self.time_resets += 1
            self._last_stamp.clear()
            self._latest.clear()
            self._scene_input = SceneInput()
            self.newest_stamp_ns = 0
            self.server.clear_session()
            self.get_logger().info(
                f'{topic}: time went back from {last / 1e9:.3f} s to {stamp / 1e9:.3f} s: '
                'a new session for the clients'
            )
        self._last_stamp[topic] = stamp
        self.newest_stamp_ns = max(self.newest_stamp_ns, stamp)
        return True

    # ---- the scene ----------------------------------------------------------------------------

    def _decode(self, topic: str) -> Any:
        data = self._latest.get(topic)
        if data is None:
            return None
        try:
            return deserialize_message(data, message_class(LIVE_TOPICS[topic]))
        except Exception as exc:  # noqa: BLE001 - a malformed CDR buffer
            self._latest.pop(topic, None)
            self.rejections.reject('undecodable', f'{topic}: {exc}')
            return None

    def _pose(self, topic: str, msg: Any, previous: PoseSample | None) -> PoseSample | None:
        if msg is None:
            return previous
        p, o = msg.pose.position, msg.pose.orientation
        values = (p.x, p.y, p.z, o.x, o.y, o.z, o.w)
        if not all(math.isfinite(v) for v in values):
            self.rejections.reject('non_finite', f'{topic}: a pose with NaN or Inf')
            return previous
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        return PoseSample((p.x, p.y, p.z), (o.x, o.y, o.z, o.w), stamp)

    def scene_input(self) -> SceneInput:
        """The newest samples of the scene's inputs (decoded now), merged into the last ones."""
        old = self._scene_input
        deck = self._pose('/deck/pose_true', self._decode('/deck/pose_true'), old.deck)
        pad = self._pose('/platform/pose', self._decode('/platform/pose'), old.platform)
        js = self._decode('/stewart/joint_states')
        lengths, vels = old.leg_lengths_m, old.leg_velocities_mps
        if js is not None:
            lengths, vels = tuple(js.position), tuple(js.velocity)
        path = self._decode('/deck/pose_predicted')
        predicted = old.predicted
        if path is not None:
            poses = [self._pose('/deck/pose_predicted', ps, None) for ps in path.poses]
            predicted = tuple(p for p in poses if p is not None)
        for topic in SCENE_INPUTS:  # decoded: the next scene decodes only what is new
            self._latest.pop(topic, None)
        self._scene_input = SceneInput(deck, pad, lengths, vels, predicted)
        return self._scene_input

    def publish_scene(self) -> None:
        """Send the scene and the transforms if watched and something new came in."""
        if self._closed or not self._scene_dirty:
            return
        scene_watched = self._scene_channel.has_sinks()
        tf_watched = self._tf_channel.has_sinks()
        if not (scene_watched or tf_watched):
            return
        self._scene_dirty = False
        inp = self.scene_input()
        if inp.stamp_ns == 0 and inp.deck is None and inp.platform is None:
            return
        if tf_watched:
            tf = frame_transforms(inp)
            if tf is not None:
                self._tf_channel.log(tf, log_time=inp.stamp_ns)
        if scene_watched:
            self._scene_channel.log(scene_update(self.scene_geometry, inp), log_time=inp.stamp_ns)
        self.scene_updates += 1

    # ---- status -------------------------------------------------------------------------------

    def status_values(self) -> dict[str, object]:
        values: dict[str, object] = {
            'url': self.url,
            'client_subscriptions': self._watchers.total(),
            'subscribed_topics': len(self._subs),
            'scene_updates': self.scene_updates,
            'time_resets': self.time_resets,
        }
        values.update({f'sent.{t}': n for t, n in self.sent.items() if n})
        values.update(self.rejections.diagnostic_values())
        return values

    def publish_diagnostics(self) -> None:
        if self._closed:
            return
        sec, nsec = divmod(self.newest_stamp_ns, 1_000_000_000)
        level = 1 if self.rejections.total else 0
        self._diag.publish(
            self.status_values(),
            level=level,
            message='streaming' if self._subs else 'no client watching',
            stamp=Time(sec=sec, nanosec=nsec),
        )

    def close(self) -> None:
        """Stop the server (idempotent); clients see the connection close."""
        if self._closed:
            return
        self._closed = True
        self.server.stop()
        self._sampler.destroy_node()


def ws_url(host: str, port: int) -> str:
    """``ws://host:port``, an IPv6 address in brackets."""
    return f'ws://[{host}]:{port}' if ':' in host else f'ws://{host}:{port}'


def _never_called(_msg: Any) -> None:
    """The sampler's subscriptions are taken from, never spun."""


class LiveProcess:
    """A live view node as a child process (``wavecomp replay --live``): started, waited for
    until it listens, stopped with SIGINT."""

    def __init__(
        self,
        host: str,
        port: int,
        workdir: Path,
        params: dict[str, Any] | None = None,
        env: dict[str, str] | None = None,
        owns_workdir: bool = False,
    ) -> None:
        import subprocess  # lazy: only for a replay

        self.workdir = workdir
        self._owns_workdir = owns_workdir  # removed by stop()
        self.port_file = workdir / 'live.json'
        self.log_path = workdir / 'live_view.log'
        args = [sys.executable, '-m', 'wave_bringup.live_node', '--ros-args']
        values = {'host': host, 'port': port, 'port_file': str(self.port_file), **(params or {})}
        for k, v in values.items():
            args += ['-p', f'{k}:={json.dumps(v) if isinstance(v, str) else v}']
        self._log = open(self.log_path, 'wb')  # noqa: SIM115 - closed in stop()
        # a lifeline (wavecomp_common.lifeline): if this process dies, even by SIGKILL, the live
        # view sees end-of-file and stops: never an orphan server holding the port
        self._lifeline = os.pipe()
        self.proc = subprocess.Popen(
            args,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env={**os.environ, **(env or {}), PARENT_FD_ENV: str(self._lifeline[0])},
            start_new_session=True,
            pass_fds=(self._lifeline[0],),
        )
        os.close(self._lifeline[0])
        self.url = ''

    def wait_listening(self, timeout_s: float = 30.0) -> str:
        """The server's URL once it listens; ConfigError with the node's last log line if it
        died or did not listen in time."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if self.port_file.exists():
                self.url = json.loads(self.port_file.read_text())['url']
                return self.url
            if self.proc.poll() is not None:
                break
            time.sleep(0.05)
        code = self.proc.poll()
        self._log.flush()
        lines = self.log_path.read_text(errors='replace').strip().splitlines()
        self.stop()
        why = lines[-1] if lines else f'exit code {code}'
        raise ConfigError(f'the live view did not start: {why}')

    def stop(self, timeout_s: float = 5.0) -> int | None:
        """SIGINT, then SIGKILL after ``timeout_s``; the exit code."""
        import signal  # lazy: as __init__
        import subprocess  # lazy: as __init__

        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout_s)
        self._log.close()
        if self._lifeline[1] >= 0:
            os.close(self._lifeline[1])
            self._lifeline = (-1, -1)
        if self._owns_workdir:
            import shutil  # lazy: as __init__

            shutil.rmtree(self.workdir, ignore_errors=True)
        return self.proc.returncode


def main(args: list[str] | None = None) -> int:
    """``python -m wave_bringup.live_node [--ros-args -p port:=8765 ...]``; SIGINT stops it."""
    return run_node(LiveViewNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
