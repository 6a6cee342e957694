"""The live view (issue 19): its pure parts, and the node with a Foxglove-protocol client.

The client is wave_bringup.live_client, written from the protocol spec; it decodes every payload
with the schema its channel advertised (ros2msg through rosbags, protobuf through
google.protobuf), so what is checked is what a Foxglove or Lichtblick client would decode.
"""

from __future__ import annotations

import json
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message

from stewart_controller.geometry import StewartGeometry
from stewart_controller.kinematics import inverse_kinematics
from wave_bringup import live_view as lv
from wave_bringup.bag.samples import sample_message
from wavecomp_common.config import ConfigError
from wavecomp_common.pose import quat_from_rpy

REPO = Path(__file__).resolve().parents[4]


# ---- pure parts ---------------------------------------------------------------------------------


@pytest.mark.parametrize('topic', sorted(lv.LIVE_TOPICS))
def test_cdr_stamp_is_the_first_field_of_every_contract_type(topic: str) -> None:
    """The stamp read from the bytes equals the message's own (header.stamp or Clock.clock)."""
    rng = np.random.default_rng(3)
    for ns in (0, 1, 999_999_999, 12_345_678_901, 2**31 * 10**9 - 1):
        msg = sample_message(lv.LIVE_TOPICS[topic], rng, ns)
        assert lv.cdr_stamp_ns(serialize_message(msg)) == ns


def test_cdr_stamp_refuses_what_is_not_plain_cdr() -> None:
    assert lv.cdr_stamp_ns(b'') is None
    assert lv.cdr_stamp_ns(b'\x00\x01\x00\x00\x01') is None  # too short
    assert lv.cdr_stamp_ns(b'\x00\x03' + bytes(10)) is None  # PL_CDR_LE: not a plain struct
    bad_nsec = b'\x00\x01\x00\x00' + (5).to_bytes(4, 'little') + (10**9).to_bytes(4, 'little')
    assert lv.cdr_stamp_ns(bad_nsec) is None
    big_endian = b'\x00\x00\x00\x00' + (7).to_bytes(4, 'big') + (5).to_bytes(4, 'big')
    assert lv.cdr_stamp_ns(big_endian) == 7 * 10**9 + 5
    before_epoch = b'\x00\x01\x00\x00' + (-3).to_bytes(4, 'little', signed=True) + bytes(4)
    assert lv.cdr_stamp_ns(before_epoch) is None  # a log time is unsigned


def test_live_options_and_addresses() -> None:
    from wave_bringup.graph import LiveView, live_flag_argv
    from wave_bringup.live_node import ws_url

    # `replay --live BAG`: the bag is not taken for the port; a port given is kept
    assert live_flag_argv(['replay', '--live', 'runs/a']) == ['replay', '--live=8765', 'runs/a']
    assert live_flag_argv(['run', '--live', '0', '--quiet']) == ['run', '--live', '0', '--quiet']
    assert live_flag_argv(['run', '--live']) == ['run', '--live=8765']
    assert live_flag_argv(['run', '--live', '--quiet']) == ['run', '--live=8765', '--quiet']
    assert LiveView.from_args(None, None) is None
    assert LiveView.from_args(None, '0.0.0.0') == LiveView('0.0.0.0', 8765)  # the host implies it
    assert LiveView.from_args(0, None) == LiveView('127.0.0.1', 0)
    with pytest.raises(ValueError, match='--live-host'):
        LiveView.from_args(None, '')
    with pytest.raises(ValueError, match=r'--live PORT: expected a port in \[0, 65535\]'):
        LiveView.from_args(70000, None)
    assert LiveView('127.0.0.1').warning() == '' and LiveView('::1').warning() == ''
    assert 'every address of this machine' in LiveView('0.0.0.0').warning()
    assert 'no authentication' in LiveView('10.0.0.5').warning()
    assert ws_url('::1', 9) == 'ws://[::1]:9' and ws_url('127.0.0.1', 9) == 'ws://127.0.0.1:9'


def test_leg_usage_closed_form_cases() -> None:
    lo, hi, vmax = 1.7, 3.3, 1.0
    mid = 0.5 * (lo + hi)
    use = lv.leg_usage(
        [mid, lo, hi, mid, mid + 0.4, float('nan')], [0, 0, 0, -0.5, 0, 0], lo, hi, vmax
    )
    np.testing.assert_allclose(use, [0.0, 1.0, 1.0, 0.5, 0.5, 1.0])
    # the larger of stroke and speed use; beyond a limit clipped to 1
    assert lv.leg_usage([mid + 0.4], [0.9], lo, hi, vmax)[0] == pytest.approx(0.9)
    assert lv.leg_usage([hi + 1.0], [5.0], lo, hi, vmax)[0] == 1.0
    # velocities missing (wrong length): the stroke alone
    np.testing.assert_allclose(lv.leg_usage([lo, mid], [], lo, hi, vmax), [1.0, 0.0])


def test_usage_colour_goes_green_amber_red_monotonically() -> None:
    uses = np.linspace(0.0, 1.0, 101)
    rgb = np.array([lv.usage_color(float(u)) for u in uses])
    assert np.all((rgb >= 0.0) & (rgb <= 1.0))
    green = rgb[uses <= lv.USAGE_GREEN]
    assert np.all(green == green[0]) and green[0][1] > 0.7 and green[0][0] < 0.2
    red = rgb[uses >= lv.USAGE_RED]
    assert np.all(red == red[0]) and red[0][0] > 0.8 and red[0][1] < 0.2
    assert np.all(np.diff(rgb[:, 1][uses >= 0.725]) <= 1e-12)  # green fades from amber on


def test_leg_endpoints_give_the_inverse_kinematics_lengths() -> None:
    """Independent cross-check: legs drawn from the deck and pad poses in world have the lengths
    stewart_controller's inverse kinematics gives for the pad pose relative to the deck."""
    geom = StewartGeometry()
    scene = lv.SceneGeometry.from_stewart(geom)
    deck = lv.PoseSample((1.0, -2.0, 0.3), tuple(quat_from_rpy(0.0, 0.0, 0.0)), 0)
    q = np.array([0.05, -0.1, geom.neutral_height_m + 0.2, 0.04, -0.06, 0.02])
    from scipy.spatial.transform import Rotation

    quat = Rotation.from_euler('xyz', q[3:]).as_quat()
    pad = lv.PoseSample(tuple(np.asarray(deck.position) + q[:3]), tuple(quat), 0)
    ends = lv.leg_endpoints(scene, lv.SceneInput(deck=deck, platform=pad))
    assert ends is not None and ends.shape == (6, 2, 3)
    lengths = np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1)
    np.testing.assert_allclose(lengths, inverse_kinematics(geom, q), atol=1e-9)
    assert lv.leg_endpoints(scene, lv.SceneInput(deck=deck)) is None


def test_scene_has_deck_pad_legs_and_forecast_with_limit_colours() -> None:
    geom = StewartGeometry()
    scene = lv.SceneGeometry.from_stewart(geom)
    deck = lv.PoseSample((0.0, 0.0, 0.5), (0.0, 0.0, 0.0, 1.0), 7_000_000_000)
    pad = lv.PoseSample((0.0, 0.0, 2.7), (0.0, 0.0, 0.0, 1.0), 7_000_000_000)
    lengths = (2.5, 2.5, 2.5, 2.5, 2.5, geom.leg_max_m)  # leg_6 at its end stop
    predicted = tuple(lv.PoseSample((0.0, 0.0, 0.5 + 0.01 * i), (0, 0, 0, 1), i) for i in range(21))
    inp = lv.SceneInput(deck, pad, lengths, (0.0,) * 6, predicted)
    su = lv.decode_protobuf(lv.scene_update(scene, inp))
    by_id = {e.id: e for e in su.entities}
    assert set(by_id) == {'deck', 'pad', 'legs', 'predicted_deck'}
    assert by_id['deck'].frame_id == 'deck' and by_id['pad'].frame_id == 'platform'
    assert by_id['legs'].frame_id == 'world' and by_id['predicted_deck'].frame_id == 'world'
    assert by_id['pad'].cubes[0].size.x == pytest.approx(geom.pad_size_m)
    assert by_id['legs'].timestamp.seconds == 7
    legs = by_id['legs'].lines[0]
    assert len(legs.points) == 12 and len(legs.colors) == 12
    assert legs.colors[0].g > 0.7 and legs.colors[0].r < 0.2  # mid-stroke: green
    assert legs.colors[11].r > 0.8 and legs.colors[11].g < 0.2  # at the end stop: red
    path = by_id['predicted_deck'].lines[0]
    assert [p.z for p in path.points] == pytest.approx([0.5 + 0.01 * i for i in range(21)])
    tf = lv.decode_protobuf(lv.frame_transforms(inp))
    assert [(t.parent_frame_id, t.child_frame_id) for t in tf.transforms] == [
        ('world', 'deck'),
        ('world', 'platform'),
    ]
    assert tf.transforms[1].translation.z == pytest.approx(2.7)
    assert lv.frame_transforms(lv.SceneInput()) is None


def test_the_committed_layout_is_the_generated_one() -> None:
    """docs/foxglove/wavecomp_live.json is `python -m wave_bringup.live_view layout`'s output,
    and every topic a panel plots is one the live view serves."""
    path = REPO / 'docs' / 'foxglove' / 'wavecomp_live.json'
    assert path.read_text() == lv.layout_json(), (
        'regenerate: python -m wave_bringup.live_view layout'
    )
    text = path.read_text()
    served = set(lv.LIVE_TOPICS) | {lv.SCENE_TOPIC, lv.TF_TOPIC}
    import re

    plotted = set(re.findall(r'"value": "(/[a-z_/]+)\.', text)) | set(
        re.findall(r'"(/live/[a-z]+)"', text)
    )
    assert plotted and plotted <= served, plotted - served


# ---- the node -----------------------------------------------------------------------------------


class _Harness:
    """The live view node and a publisher node spun in a background thread."""

    def __init__(self, ctx: Any, tmp: Path, **params: Any) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from wave_bringup.live_node import LiveViewNode

        overrides = [
            Parameter('port', value=0),
            Parameter('port_file', value=str(tmp / 'live.json')),
        ]
        overrides += [Parameter(k, value=v) for k, v in params.items()]
        self.node = LiveViewNode(context=ctx, parameter_overrides=overrides)
        self.pub_node = rclpy.create_node('feeder', context=ctx)
        self.executor = SingleThreadedExecutor(context=ctx)
        self.executor.add_node(self.node)
        self.executor.add_node(self.pub_node)
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                self.executor.spin_once(timeout_sec=0.01)

    def call(self, fn: Any, *args: Any) -> Any:
        with self._lock:  # the node's state is the executor thread's
            return fn(*args)

    def wait_for(self, cond: Any, timeout_s: float = 10.0) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if self.call(cond):
                return True
            time.sleep(0.02)
        return False

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5.0)
        self.node.close()
        self.executor.shutdown()
        self.node.destroy_node()
        self.pub_node.destroy_node()


@pytest.fixture
def live(ros_context: Any, tmp_path: Path) -> Iterator[_Harness]:
    h = _Harness(ros_context, tmp_path)
    try:
        yield h
    finally:
        h.close()


def test_node_serves_every_contract_topic_with_its_schema(live: _Harness, tmp_path: Path) -> None:
    from wave_bringup.bag.msgdefs import message_definition
    from wave_bringup.live_client import LiveClient

    address = json.loads((tmp_path / 'live.json').read_text())
    assert address['url'] == live.node.url and address['port'] == live.node.port > 0
    with LiveClient(live.node.url) as client:
        channels = {c.topic: c for c in client.channels.values()}
    assert set(channels) == set(lv.LIVE_TOPICS) | {lv.SCENE_TOPIC, lv.TF_TOPIC}
    for topic, type_name in lv.LIVE_TOPICS.items():
        ch = channels[topic]
        assert (ch.encoding, ch.schema_encoding, ch.schema_name) == ('cdr', 'ros2msg', type_name)
        assert ch.schema == message_definition(type_name)
    assert channels[lv.SCENE_TOPIC].schema_name == 'foxglove.SceneUpdate'
    assert channels[lv.TF_TOPIC].schema_encoding == 'protobuf'
    # every topic the contract module names (DESIGN.md §4) is served
    from wavecomp_common import contract

    named = {
        '/' + v.lstrip('/')
        for k, v in vars(contract).items()
        if k.isupper() and isinstance(v, str) and '/' in v and not k.startswith('REJECT')
    }
    assert len(named) >= 10 and named <= set(lv.LIVE_TOPICS), named - set(lv.LIVE_TOPICS)


def test_node_subscribes_only_while_a_client_watches(live: _Harness) -> None:
    from geometry_msgs.msg import PoseStamped

    from wave_bringup.live_client import Decoder, LiveClient
    from wavecomp_common.contract import DATA_QOS

    pub = live.pub_node.create_publisher(PoseStamped, '/platform/pose', DATA_QOS)
    time.sleep(0.3)
    assert live.call(lambda: live.node.subscribed_topics) == ()  # nobody watches: nothing taken
    client = LiveClient(live.node.url)
    client.subscribe(['/platform/pose'])
    assert live.wait_for(lambda: live.node.subscribed_topics == ('/platform/pose',))
    assert live.wait_for(lambda: pub.get_subscription_count() == 1)
    for k in range(1, 11):
        m = PoseStamped()
        m.header.stamp.sec, m.header.frame_id = k, 'world'
        m.pose.position.z, m.pose.orientation.w = 0.1 * k, 1.0
        pub.publish(m)
        time.sleep(0.05)  # slower than the sampling (max_rate_hz 60): every one is taken
    got = list(client.messages(1.0))
    decoder = Decoder()
    decoded = [decoder.decode(g) for g in got]
    assert [g.log_time_ns for g in got] == [d.header.stamp.sec * 10**9 for d in decoded]
    assert [d.header.stamp.sec for d in decoded] == sorted({d.header.stamp.sec for d in decoded})
    assert len(decoded) >= 8  # best effort on one host; a sample may be lost, never reordered
    assert decoded[-1].pose.position.z == pytest.approx(1.0)
    client.close()  # the client goes: so does the subscription
    assert live.wait_for(lambda: live.node.subscribed_topics == ())


def test_node_samples_a_fast_topic_at_its_rate_and_sends_the_newest(live: _Harness) -> None:
    """A topic published far faster than ``max_rate_hz`` (a lockstep graph at many times real
    time): the client gets at most that many messages per wall second, in order, and the last one
    it gets is the last one published (DDS keeps the newest sample; nothing queues up)."""
    from geometry_msgs.msg import PoseStamped

    from wave_bringup.live_client import Decoder, LiveClient
    from wavecomp_common.contract import DATA_QOS

    rate = live.call(lambda: live.node.cfg.max_rate_hz)
    pub = live.pub_node.create_publisher(PoseStamped, '/deck/pose_true', DATA_QOS)
    client = LiveClient(live.node.url)
    client.subscribe(['/deck/pose_true'])
    assert live.wait_for(lambda: pub.get_subscription_count() == 1)
    n, t0 = 0, time.monotonic()
    while time.monotonic() - t0 < 1.0:  # ~2000 messages/s for 1 s
        n += 1
        m = PoseStamped()
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(n * 1_000_000, 10**9)
        m.pose.orientation.w = 1.0
        pub.publish(m)
        time.sleep(0.0005)
    wall = time.monotonic() - t0
    got = list(client.messages(0.5))
    client.close()
    stamps = [g.log_time_ns for g in got]
    assert n > 5 * rate * wall  # the publisher was much faster than the sampling
    assert 0.3 * rate * wall <= len(got) <= rate * (wall + 0.5) + 2, (len(got), rate, wall)
    assert stamps == sorted(set(stamps))
    assert Decoder().decode(got[-1]).header.stamp.nanosec == (n * 1_000_000) % 10**9
    assert live.call(lambda: live.node.sent['/deck/pose_true']) == len(got)


def test_node_rejects_bad_input_counts_it_and_goes_on(live: _Harness) -> None:
    from geometry_msgs.msg import PoseStamped

    def msg(sec: int, nanosec: int = 0) -> bytes:
        m = PoseStamped()
        m.header.stamp.sec, m.header.stamp.nanosec, m.pose.orientation.w = sec, nanosec, 1.0
        return serialize_message(m)

    node = live.node
    live.call(node.on_message, '/platform/pose', msg(5))
    live.call(node.on_message, '/platform/pose', msg(4, 700_000_000))  # reordered: dropped
    live.call(node.on_message, '/platform/pose', msg(4, 500_000_000))  # 0.5 s back: dropped
    live.call(node.on_message, '/platform/pose', b'\x07garbage')
    nan = PoseStamped()
    nan.header.stamp.sec, nan.pose.position.z = 6, float('nan')
    live.call(node.on_message, '/deck/pose_true', serialize_message(nan))
    live.call(node.scene_input)
    counts = live.call(lambda: dict(node.rejections.counts))
    assert counts == {'out_of_order': 2, 'undecodable': 1, 'non_finite': 1}
    values = live.call(node.status_values)
    assert values['rejected_out_of_order'] == 2 and values['rejected_non_finite'] == 1
    assert live.call(lambda: node.newest_stamp_ns) == 6 * 10**9
    # time that goes back by more than TIME_RESET_NS (a replay's next --loop pass): a restart
    live.call(node.on_message, '/platform/pose', msg(1))
    assert live.call(lambda: (node.time_resets, node.newest_stamp_ns)) == (1, 10**9)
    assert live.call(lambda: node.rejections.counts['out_of_order']) == 2
    # /diagnostics: one status per node, each on its own clock: never judged for order
    from diagnostic_msgs.msg import DiagnosticArray

    for sec in (9, 3, 7):
        arr = DiagnosticArray()
        arr.header.stamp.sec = sec
        live.call(node.on_message, '/diagnostics', serialize_message(arr))
    assert live.call(lambda: node.rejections.counts['out_of_order']) == 2
    assert live.call(lambda: (node.time_resets, node.newest_stamp_ns)) == (1, 10**9)


def test_node_scene_follows_the_poses_it_is_fed(live: _Harness) -> None:
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import JointState

    from wave_bringup.live_client import Decoder, LiveClient
    from wavecomp_common.contract import DATA_QOS

    pubs = {
        t: live.pub_node.create_publisher(cls, t, DATA_QOS)
        for t, cls in (
            ('/deck/pose_true', PoseStamped),
            ('/platform/pose', PoseStamped),
            ('/stewart/joint_states', JointState),
        )
    }
    client = LiveClient(live.node.url)
    client.subscribe([lv.SCENE_TOPIC, lv.TF_TOPIC])
    assert live.wait_for(lambda: set(lv.SCENE_INPUTS) <= set(live.node.subscribed_topics))
    assert live.wait_for(lambda: all(p.get_subscription_count() for p in pubs.values()))
    for k in range(1, 16):
        for topic, z in (('/deck/pose_true', 0.01 * k), ('/platform/pose', 2.2 + 0.01 * k)):
            m = PoseStamped()
            m.header.stamp.sec, m.header.frame_id = k, 'world'
            m.pose.position.z, m.pose.orientation.w = z, 1.0
            pubs[topic].publish(m)
        js = JointState()
        js.header.stamp.sec = k
        js.name = [f'leg_{i}' for i in range(1, 7)]
        js.position, js.velocity = [2.5] * 6, [0.0] * 6
        pubs['/stewart/joint_states'].publish(js)
        time.sleep(0.04)
    got = list(client.messages(1.0))
    client.close()
    decoder = Decoder()
    scenes = [decoder.decode(g) for g in got if g.channel.topic == lv.SCENE_TOPIC]
    tfs = [decoder.decode(g) for g in got if g.channel.topic == lv.TF_TOPIC]
    assert scenes and tfs
    assert len(scenes) <= 1.0 * 30 + 1.5 * 30  # scene_rate_hz over the ~1.6 s fed (+ margin)
    legs = [e for s in scenes for e in s.entities if e.id == 'legs']
    assert legs, 'no scene with both poses'
    stamps = [e.timestamp.seconds for e in legs]
    assert stamps == sorted(stamps) and stamps[-1] == 15
    last_tf = {t.child_frame_id: t.translation.z for t in tfs[-1].transforms}
    assert last_tf == pytest.approx({'deck': 0.15, 'platform': 2.35})


def test_a_busy_port_is_a_config_error_naming_it(ros_context: Any, tmp_path: Path) -> None:
    from wave_bringup.live_node import LiveViewNode

    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(ConfigError, match=rf'port: cannot listen on 127\.0\.0\.1:{port}'):
            LiveViewNode(context=ros_context, parameter_overrides=[Parameter('port', value=port)])


def test_bad_settings_are_refused_naming_the_field(ros_context: Any) -> None:
    from wave_bringup.live_node import LiveViewNode

    with pytest.raises(ConfigError, match='scene_rate_hz'):
        LiveViewNode(
            context=ros_context,
            parameter_overrides=[Parameter('port', value=0), Parameter('scene_rate_hz', value=0.0)],
        )


def test_node_gets_the_filter_delay_announced_before_it_subscribed(live: _Harness) -> None:
    """/deck/filter_delay is latched (transient local): a client that starts watching after the
    filter announced its delay changes still gets them (issue 19 review: a best-effort reader
    is sent none of the writer's history)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    from wave_bringup.live_client import Decoder, LiveClient
    from wavecomp_common.contract import FILTER_DELAY_QOS

    pub = live.pub_node.create_publisher(DiagnosticArray, '/deck/filter_delay', FILTER_DELAY_QOS)
    for sec in (1, 2):
        arr = DiagnosticArray()
        arr.header.stamp.sec = sec
        arr.status = [DiagnosticStatus(name=f'announcement {sec}')]
        pub.publish(arr)
    client = LiveClient(live.node.url)
    client.subscribe(['/deck/filter_delay'])
    got = list(client.messages(1.5))
    client.close()
    names = [Decoder().decode(g).status[0].name for g in got]
    assert names == ['announcement 1', 'announcement 2']
