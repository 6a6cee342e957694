"""wave_sim_node in-process: the lockstep protocol, the topic contract, and command handling."""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from wave_sim.wave_sim_node import WaveSimNode
from wavecomp_common import contract as c
from wavecomp_common.testing import NodeHarness
from wavecomp_common.time_utils import NS, stamp_to_ns

DT_NS = NS // 50  # default 50 Hz control tick


class Harness(NodeHarness):
    """The sim plus a probe node that records every contract topic and answers commands."""

    def __init__(self, ctx: Any, params: dict[str, Any], answer: bool = True) -> None:
        super().__init__(ctx)
        overrides = [Parameter(k, value=v) for k, v in params.items()]
        self.sim = WaveSimNode(context=ctx, parameter_overrides=overrides)
        self.probe = rclpy.create_node('probe', context=ctx)
        self.got: dict[str, list[Any]] = defaultdict(list)
        for topic, kind in (
            (c.CLOCK, Clock),
            (c.WAVE_ELEVATION, PointStamped),
            (c.DECK_POSE_TRUE, PoseStamped),
            (c.DECK_POSE_MEASURED, PoseStamped),
            (c.JOINT_STATES, JointState),
            (c.PLATFORM_POSE, PoseStamped),
            (c.DIAGNOSTICS, DiagnosticArray),
        ):
            qos = {c.CLOCK: c.CLOCK_QOS, c.DIAGNOSTICS: c.DIAG_QOS}.get(topic, c.DATA_QOS)
            self.probe.create_subscription(
                kind, topic, lambda m, t=topic: self.got[t].append(m), qos
            )
        self.cmd_pub = self.probe.create_publisher(JointTrajectory, c.LEG_COMMAND, c.DATA_QOS)
        self.answer = answer
        self.probe.create_subscription(PoseStamped, c.DECK_POSE_MEASURED, self._on_meas, c.DATA_QOS)
        self.add(self.sim, self.probe)

    def command(
        self, stamp: Any, lengths: np.ndarray | None = None, names: list[str] | None = None
    ) -> None:
        msg = JointTrajectory()
        msg.header.stamp = stamp
        msg.joint_names = list(c.LEG_NAMES) if names is None else names
        pos = self.sim.neutral_lengths if lengths is None else lengths
        msg.points = [JointTrajectoryPoint(positions=[float(v) for v in pos], velocities=[0.0] * 6)]
        self.cmd_pub.publish(msg)

    def _on_meas(self, msg: PoseStamped) -> None:
        if self.answer:
            self.command(msg.header.stamp)

    def wait_until(
        self, cond: Callable[[], bool], timeout_s: float = 30.0, what: str = 'condition'
    ) -> None:
        """The base harness's wait, with room for a whole short sim run (30 s)."""
        super().wait_until(cond, timeout_s, what)

    def wait_matched(self) -> None:
        # wait until the probe's endpoints match the sim's (no message may be lost)
        self.wait_until(
            lambda: (
                self.sim.pub_meas.get_subscription_count() >= 1
                and self.cmd_pub.get_subscription_count() >= 1
            )
        )

    def close(self) -> None:
        self.ex.shutdown()
        self.sim.close()
        self.sim.destroy_node()
        self.probe.destroy_node()


def test_lockstep_ticks_and_topic_contract(ros_context: Any) -> None:
    h = Harness(ros_context, {'sim.duration_s': 1.0})
    try:
        h.wait_matched()
        h.sim.start()
        h.wait_until(lambda: h.sim.finished)
        h.wait_until(lambda: len(h.got[c.PLATFORM_POSE]) >= 51)
        clocks = [stamp_to_ns(m.clock) for m in h.got[c.CLOCK]]
        assert clocks == [k * DT_NS for k in range(51)], '/clock advances by exactly one tick'
        frames = {
            c.WAVE_ELEVATION: 'world',
            c.DECK_POSE_TRUE: 'world',
            c.DECK_POSE_MEASURED: 'world',
            c.PLATFORM_POSE: 'world',
            c.JOINT_STATES: 'deck',
        }
        for topic, frame in frames.items():
            msgs = h.got[topic]
            assert [stamp_to_ns(m.header.stamp) for m in msgs] == clocks, topic
            assert {m.header.frame_id for m in msgs} == {frame}, topic
        js = h.got[c.JOINT_STATES][0]
        assert list(js.name) == list(c.LEG_NAMES) and len(js.position) == 6
        np.testing.assert_allclose(js.position, h.sim.neutral_lengths, atol=1e-6)
        # the pad stands at its neutral height above the deck, level (world z = 0 is the calm deck)
        pad = h.got[c.PLATFORM_POSE][0].pose
        deck = h.got[c.DECK_POSE_TRUE][0].pose
        assert pad.position.z - deck.position.z == pytest.approx(
            h.sim.geometry.neutral_height_m, abs=0.05
        )
        assert h.sim.stats()['deadline_misses'] == 0

        def final() -> list[Any]:
            return [
                s
                for m in h.got[c.DIAGNOSTICS]
                for s in m.status
                if s.name.endswith('wave_sim') and s.message == 'finished'
            ]

        h.wait_until(lambda: len(final()) == 1)
        values = {kv.key: kv.value for kv in final()[0].values}
        assert values['ticks'] == '51' and values['deadline_misses'] == '0'
    finally:
        h.close()


def test_lockstep_waits_for_the_tick_command_and_holds_on_a_miss(ros_context: Any) -> None:
    h = Harness(
        ros_context,
        {'sim.duration_s': 10.0, 'sim.deadline_timeout_s': 0.3, 'sim.first_tick_timeout_s': 2.0},
        answer=False,
    )
    try:
        h.wait_matched()
        h.sim.start()
        t0 = time.monotonic()
        # tick 0 waits first_tick_timeout_s (2 s), not the 0.3 s deadline of later ticks
        h.wait_until(lambda: time.monotonic() - t0 > 0.6)
        assert h.sim.tick == 0 and h.sim.misses == 0, 'no command for tick 0: the sim must not step'
        # a command with the wrong stamp is rejected and does not release the tick
        wrong = h.got[c.CLOCK][0].clock
        wrong.nanosec += 1
        h.command(wrong)
        h.wait_until(lambda: h.sim.rejections.counts['stale_stamp'] == 1)
        assert h.sim.tick == 0
        # the right stamp releases exactly one tick
        h.command(h.got[c.DECK_POSE_MEASURED][0].header.stamp)
        h.wait_until(lambda: h.sim.tick == 1)
        # now nobody answers: after the deadline the tick advances as a counted miss
        h.wait_until(lambda: h.sim.tick == 2, timeout_s=5.0)
        assert h.sim.misses == 1
        # malformed commands are rejected, counted, never applied
        stamp = h.got[c.DECK_POSE_MEASURED][-1].header.stamp
        h.command(stamp, names=['a', 'b'])
        h.command(stamp, lengths=np.full(6, np.nan))
        h.wait_until(
            lambda: (
                h.sim.rejections.counts['malformed'] == 1
                and h.sim.rejections.counts['invalid_values'] == 1
            )
        )
        assert np.all(np.isfinite(h.sim.last_cmd[0]))
    finally:
        h.close()


def test_commands_outside_the_leg_limits_are_refused_counted_and_the_legs_hold(
    ros_context: Any,
) -> None:
    # Issue 20: any process on the domain can publish a command with the right names and stamp.
    # Deadlines far away: every tick here is released by a command, never by the wall clock.
    h = Harness(
        ros_context,
        {'sim.duration_s': 0.06, 'sim.deadline_timeout_s': 60.0, 'sim.first_tick_timeout_s': 60.0},
        answer=False,
    )
    applied: list[np.ndarray] = []  # every command the actuator model (the physics) is given
    command = h.sim.actuators.command

    def spy(lengths: np.ndarray, velocities: np.ndarray) -> None:
        applied.append(np.array(lengths))
        command(lengths, velocities)

    h.sim.actuators.command = spy
    try:
        h.wait_matched()
        h.sim.start()
        g, n0 = h.sim.geometry, h.sim.neutral_lengths
        # tick 0: a normal command, half the speed limit for one tick from neutral: accepted
        ok = n0 + 0.5 * g.leg_speed_max_mps * (DT_NS / NS) * np.array([1, -1, 1, -1, 1, -1])
        h.wait_until(lambda: len(h.got[c.DECK_POSE_MEASURED]) == 1)
        h.command(h.got[c.DECK_POSE_MEASURED][0].header.stamp, ok)
        h.wait_until(lambda: h.sim.tick == 1)
        h.wait_until(lambda: len(h.got[c.DECK_POSE_MEASURED]) == 2)
        stamp = h.got[c.DECK_POSE_MEASURED][1].header.stamp
        # tick 1: 50 m, 1e6 m, a NaN, and a stroke-legal jump at 15 m/s: all refused
        nan = ok.copy()
        nan[2] = np.nan
        for bad in (np.full(6, 50.0), np.full(6, 1e6), nan, ok + 0.3):
            h.command(stamp, bad)
        h.wait_until(lambda: h.sim.stats()[c.COMMANDS_OUT_OF_LIMITS] == 4)
        counts = h.sim.rejections.counts
        assert counts[c.REJECT_OUT_OF_LIMITS] == 3 and counts['invalid_values'] == 1
        # none of them answered the tick or reached the actuators: the legs hold the last accepted
        assert h.sim.tick == 1 and len(applied) == 1
        np.testing.assert_array_equal(h.sim.last_cmd[0], ok)
        # the controller's command (the same lengths: holding) still answers the tick
        h.answer = True  # from tick 2 on the probe answers with the neutral lengths (0.5 m/s)
        h.command(stamp, ok)
        h.wait_until(lambda: h.sim.finished)
        assert h.sim.misses == 0 and h.sim.tick == 4
        want = [ok, ok, n0, n0]
        assert len(applied) == len(want)
        for got, exp in zip(applied, want):
            np.testing.assert_array_equal(got, exp)
        # the count is on /diagnostics, cumulative, beside the rejection reasons
        h.wait_until(
            lambda: any(s.message == 'finished' for m in h.got[c.DIAGNOSTICS] for s in m.status)
        )
        final = [s for m in h.got[c.DIAGNOSTICS] for s in m.status if s.message == 'finished']
        values = {kv.key: kv.value for kv in final[0].values}
        assert values[c.COMMANDS_OUT_OF_LIMITS] == '4'
        assert values['rejected_out_of_limits'] == '3' and values['rejected_invalid_values'] == '1'
        assert final[0].level == bytes([1])
        lengths = np.array([m.position for m in h.got[c.JOINT_STATES]])
        assert np.all(lengths >= g.leg_min_m) and np.all(lengths <= g.leg_max_m)
    finally:
        h.close()


def test_a_normal_run_refuses_no_command_and_reports_zero(ros_context: Any) -> None:
    h = Harness(ros_context, {'sim.duration_s': 0.2})
    try:
        h.wait_matched()
        h.sim.start()
        h.wait_until(lambda: h.sim.finished)
        st = h.sim.stats()
        assert st[c.COMMANDS_OUT_OF_LIMITS] == 0 and st['commands_rejected'] == 0
    finally:
        h.close()


def test_step_scenario_moves_the_wave_platform(ros_context: Any) -> None:
    h = Harness(
        ros_context,
        {
            'sim.duration_s': 3.0,
            'sim.scenario': 'step',
            'sim.step_height_m': 0.3,
            'sim.step_time_s': 0.5,
        },
    )
    try:
        h.wait_matched()
        h.sim.start()
        h.wait_until(lambda: h.sim.finished)
        h.wait_until(lambda: len(h.got[c.DECK_POSE_TRUE]) >= 151)
        z = np.array([m.pose.position.z for m in h.got[c.DECK_POSE_TRUE]])
        assert abs(z[:25]).max() < 1e-3  # flat before the step
        # rate-limited to the platform's 0.5 m/s: 0.3 m takes 0.6 s, so the deck is up by t = 1.5 s
        assert z[75:].min() == pytest.approx(0.3, abs=5e-3)
        assert np.diff(z).max() / 0.02 <= 0.5 + 1e-3
    finally:
        h.close()


QUIET_SENSOR = {
    'sensor.noise_heave_m': 0.0,
    'sensor.noise_angle_deg': 0.0,
    'sensor.interference_amp_heave_m': 0.0,
    'sensor.interference_amp_angle_deg': 0.0,
}


@pytest.mark.parametrize('delay', [0.01, 0.0312])
def test_the_measurement_is_the_true_deck_delayed_by_exactly_the_configured_delay(
    ros_context: Any, delay: float
) -> None:
    # Every physics step's true deck is logged beside the sim (one extra read per step, which does not
    # touch the dynamics); the reading at t_k must be that deck at t_k - delay, linear between the
    # two physics samples around it: d/h = q + r, y_k = (1 - r) x[N - q] + r x[N - q - 1].
    h = Harness(ros_context, {'sim.duration_s': 1.0, 'sensor.delay_s': delay, **QUIET_SENSOR})
    log: list[np.ndarray] = [h.sim._true_deck()[3]]
    step = h.sim.world.step

    def logged_step(n: int = 1) -> None:
        step(n)
        log.append(h.sim._true_deck()[3])

    h.sim.world.step = logged_step
    try:
        assert h.sim.sensor.effective_delay_s == delay
        h.wait_matched()
        h.sim.start()
        h.wait_until(lambda: h.sim.finished)
        h.wait_until(lambda: len(h.got[c.DECK_POSE_MEASURED]) >= 51)
    finally:
        h.close()
    from wavecomp_common.pose import hrp_of, pose_to_vector

    deck = np.array(log)  # x[n] at t = n h, h = 4 ms
    meas = np.array([hrp_of(pose_to_vector(m.pose)) for m in h.got[c.DECK_POSE_MEASURED]])
    q, r = divmod(round(delay / 0.004, 9), 1.0)
    q = int(q)
    n = 5 * np.arange(51) - q
    want = (1 - r) * deck[np.maximum(n, 0)] + r * deck[np.maximum(n - 1, 0)]
    np.testing.assert_allclose(meas, want, rtol=0, atol=1e-12)
    assert (
        0 < r < 1 and np.abs(meas[10:] - deck[5 * np.arange(10, 51)]).max() > 1e-5
    )  # not the undelayed deck


def test_domains_are_isolated() -> None:
    """Two runs on their own leased domains do not see each other's topics."""
    from rclpy.context import Context

    from wavecomp_common.domain import lease_domain

    with lease_domain() as a, lease_domain() as b:
        ctxs = []
        try:
            nodes = []
            for name, lease in (('iso_a', a), ('iso_b', b)):
                ctx = Context()
                rclpy.init(context=ctx, domain_id=lease.domain_id)
                ctxs.append(ctx)
                nodes.append(rclpy.create_node(name, context=ctx))
            pub = nodes[0].create_publisher(PoseStamped, c.DECK_POSE_TRUE, c.DATA_QOS)
            got: list[Any] = []
            nodes[1].create_subscription(PoseStamped, c.DECK_POSE_TRUE, got.append, c.DATA_QOS)
            ex = SingleThreadedExecutor(context=ctxs[1])
            ex.add_node(nodes[1])
            end = time.monotonic() + 1.5
            while time.monotonic() < end:
                pub.publish(PoseStamped())
                ex.spin_once(timeout_sec=0.05)
            assert got == []
            assert pub.get_subscription_count() == 0
            assert nodes[1].count_publishers(c.DECK_POSE_TRUE) == 0
            assert 'iso_a' not in {n for n, _ in nodes[1].get_node_names_and_namespaces()}
            assert 'iso_b' not in {n for n, _ in nodes[0].get_node_names_and_namespaces()}
            ex.shutdown()
        finally:
            for ctx in ctxs:
                rclpy.try_shutdown(context=ctx)


def test_start_waits_for_the_named_readers_not_for_any_reader(ros_context: Any) -> None:
    """Tick 0 waits for the filter and the recorder by node name (issue 19): an extra reader of
    the measurement (a live view, a ``topic echo``) can never stand in for one of them, and a
    reader whose QoS can never match this writer does not block the start."""
    from wavecomp_common.transport import data_qos

    extra: list[Any] = []

    def reader(h: Harness, name: str, qos: Any) -> None:
        node = rclpy.create_node(name, context=ros_context)
        node.create_subscription(PoseStamped, c.DECK_POSE_MEASURED, lambda _m: None, qos)
        h.ex.add_node(node)
        extra.append(node)

    def drop_readers(h: Harness) -> None:
        for node in extra:
            h.ex.remove_node(node)
            node.destroy_node()
        extra.clear()

    h = Harness(ros_context, {'sim.duration_s': 1.0, 'sim.start_readers': 'hinf_filter,recorder'})
    try:
        h.wait_matched()  # the probe reads the measurement: a reader, but not a named one
        why = h.sim.not_ready()
        assert 'hinf_filter, recorder not reading /deck/pose_measured' in why, why
        reader(h, 'hinf_filter', c.DATA_QOS)
        h.wait_until(lambda: 'recorder not reading' in h.sim.not_ready(), 10.0, 'filter seen')
        reader(h, 'recorder', c.DATA_QOS)
        h.wait_until(lambda: h.sim.not_ready() == '', 10.0, 'every visible reader matched')
        assert h.sim.pub_meas.get_subscription_count() == 4  # the probe's two, filter, recorder
    finally:
        drop_readers(h)
        h.close()
    # best-effort data topics: the probe's two reliable readers can never match; not waited for
    params = {'sim.duration_s': 1.0, 'sim.start_readers': 'hinf_filter'}
    h = Harness(ros_context, {**params, 'qos_reliability': 'best_effort'})
    try:
        assert 'hinf_filter not reading' in h.sim.not_ready()
        reader(h, 'hinf_filter', data_qos('best_effort'))
        h.wait_until(lambda: h.sim.not_ready() == '', 10.0, 'ready despite the mismatch')
        assert len(h.sim.get_subscriptions_info_by_topic(c.DECK_POSE_MEASURED)) == 3
        assert h.sim.pub_meas.get_subscription_count() == 1
    finally:
        drop_readers(h)
        h.close()
