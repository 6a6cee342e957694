"""HinfFilterNode in-process (rclpy test_executor pattern): headers, one output per accepted input,
bad input (NaN, Inf, zero quaternion, reversed and duplicate stamps), gaps, bypass, diagnostics,
parameters. Every spin loop is bounded by a wall-clock deadline.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.parameter import Parameter

from hinf_filter.design import HinfConfig
from hinf_filter.filter import HinfFilterBank
from hinf_filter.hinf_filter_node import HinfFilterNode
from wavecomp_common.config import ConfigError
from wavecomp_common.contract import DATA_QOS, DECK_POSE_FILTERED, DECK_POSE_MEASURED, DIAG_QOS
from wavecomp_common.pose import pose_to_vector, quat_from_rpy
from wavecomp_common.testing import NodeHarness
from wavecomp_common.time_utils import NS

DT_NS = 20_000_000
T0_NS = 5 * NS


class Harness(NodeHarness):
    """The node under test plus a peer publishing measurements and collecting outputs."""

    def __init__(self, ctx: object, overrides: list[Parameter] | None = None) -> None:
        super().__init__(ctx)
        self.node = HinfFilterNode(context=ctx, parameter_overrides=overrides or [])
        self.peer = Node('hinf_test_peer', context=ctx)
        self.out: list[PoseStamped] = []
        self.diag: list[DiagnosticArray] = []
        self.pub = self.peer.create_publisher(PoseStamped, DECK_POSE_MEASURED, DATA_QOS)
        self.peer.create_subscription(PoseStamped, DECK_POSE_FILTERED, self.out.append, DATA_QOS)
        self.peer.create_subscription(DiagnosticArray, '/diagnostics', self.diag.append, DIAG_QOS)
        self.add(self.node, self.peer)
        self.spin_until(
            lambda: (
                self.pub.get_subscription_count() > 0 and self.node.pub.get_subscription_count() > 0
            ),
            10.0,
        )

    def send(
        self,
        t_ns: int,
        xyz: tuple[float, float, float],
        rpy: tuple[float, float, float],
        quat: tuple[float, float, float, float] | None = None,
        wait: bool = True,
    ) -> None:
        n = len(self.out)
        m = PoseStamped()
        m.header.frame_id = 'world'
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(t_ns, NS)
        m.pose.position.x, m.pose.position.y, m.pose.position.z = xyz
        q = quat if quat is not None else quat_from_rpy(*rpy)
        m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w = (
            float(v) for v in q
        )
        self.pub.publish(m)
        if wait:
            assert self.spin_until(lambda: len(self.out) > n), f'no output for stamp {t_ns}'

    def close(self) -> None:
        self.ex.remove_node(self.node)
        self.ex.remove_node(self.peer)
        self.node.destroy_node()
        self.peer.destroy_node()
        self.ex.shutdown()


@pytest.fixture
def harness(ros_context: object) -> Iterator[Callable[..., Harness]]:
    made: list[Harness] = []

    def make(overrides: list[Parameter] | None = None) -> Harness:
        h = Harness(ros_context, overrides)
        made.append(h)
        return h

    try:
        yield make
    finally:
        for h in made:
            h.close()


def _sample(k: int) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    t = k * DT_NS / NS
    xyz = (
        0.1 + 0.01 * k,
        -0.2,
        0.4 * math.sin(2 * math.pi * 0.2 * t) + 0.05 * math.sin(2 * math.pi * 1.7 * t),
    )
    rpy = (
        0.03 * math.sin(2 * math.pi * 0.18 * t),
        0.02 * math.cos(2 * math.pi * 0.21 * t),
        0.3 + 0.001 * k,
    )
    return xyz, rpy


def pose_to_vector_raw(msg: PoseStamped) -> np.ndarray:
    """The seven pose numbers [x y z qx qy qz qw] as sent (no conversion that could hide a NaN)."""
    p, o = msg.pose.position, msg.pose.orientation
    return np.array([p.x, p.y, p.z, o.x, o.y, o.z, o.w])


def _stamp_ns(msg: PoseStamped) -> int:
    return msg.header.stamp.sec * NS + msg.header.stamp.nanosec


def test_one_output_per_input_same_header_hrp_filtered_rest_passed(
    harness: Callable[..., Harness],
) -> None:
    h = harness()
    ref = HinfFilterBank(HinfConfig(), gap_reset_s=0.5)
    for k in range(60):
        xyz, rpy = _sample(k)
        h.send(T0_NS + k * DT_NS, xyz, rpy)
        exp = ref.update(k * DT_NS / NS, np.array([xyz[2], rpy[0], rpy[1]]))
        got = h.out[-1]
        assert _stamp_ns(got) == T0_NS + k * DT_NS and got.header.frame_id == 'world'
        v = pose_to_vector(got.pose)
        np.testing.assert_allclose(v[[2, 3, 4]], exp, atol=1e-9)  # heave, roll, pitch filtered
        np.testing.assert_allclose(v[[0, 1]], xyz[:2], atol=1e-12)  # x, y passed through
        assert v[5] == pytest.approx(rpy[2], abs=1e-9)  # yaw passed through
    h.settle(0.2)
    assert len(h.out) == 60 and h.node.accepted == 60 and h.node.rejections.total == 0


def test_bad_inputs_are_counted_answered_or_dropped_and_never_corrupt_the_state(
    harness: Callable[..., Harness],
) -> None:
    h = harness()
    ref = HinfFilterBank(HinfConfig(), gap_reset_s=0.5)
    for k in range(10):
        xyz, rpy = _sample(k)
        h.send(T0_NS + k * DT_NS, xyz, rpy)
        ref.update(k * DT_NS / NS, np.array([xyz[2], rpy[0], rpy[1]]))
    xyz, rpy = _sample(10)
    # NaN, Inf, zero quaternion at newer stamps: answered with an all-NaN no-measurement sample
    h.send(T0_NS + 10 * DT_NS, (xyz[0], xyz[1], math.nan), rpy)
    h.send(T0_NS + 11 * DT_NS, (math.inf, xyz[1], xyz[2]), rpy)
    h.send(T0_NS + 12 * DT_NS, xyz, rpy, quat=(0.0, 0.0, 0.0, 0.0))
    h.send(T0_NS + 13 * DT_NS, xyz, rpy, quat=(0.0, math.nan, 0.0, 1.0))
    for i, invalid in enumerate(h.out[-4:]):
        assert _stamp_ns(invalid) == T0_NS + (10 + i) * DT_NS
        assert invalid.header.frame_id == 'world'
        assert np.isnan(pose_to_vector_raw(invalid)).all()
    # duplicate and reversed stamps: nothing at all
    n = len(h.out)
    h.send(T0_NS + 13 * DT_NS, xyz, rpy, wait=False)
    h.send(T0_NS + 3 * DT_NS, xyz, rpy, wait=False)
    h.settle(0.4)
    assert len(h.out) == n
    # the next good sample is filtered from the uncorrupted state (bridging the 5 lost ticks)
    xyz, rpy = _sample(14)
    h.send(T0_NS + 14 * DT_NS, xyz, rpy)
    exp = ref.update(14 * DT_NS / NS, np.array([xyz[2], rpy[0], rpy[1]]))
    np.testing.assert_allclose(pose_to_vector(h.out[-1].pose)[[2, 3, 4]], exp, atol=1e-9)
    c = h.node.rejections.counts
    assert (c['nan'], c['inf'], c['zero_quaternion'], c['duplicate'], c['out_of_order']) == (
        2,
        1,
        1,
        1,
        1,
    )
    assert h.node.invalid_outputs == 4 and h.node.accepted == 11
    assert h.node.published == len(h.out) == 15


@pytest.mark.parametrize(
    ('xyz', 'rpy'),
    [
        ((0.0, 0.0, 1e4), (0.0, 0.0, 0.0)),
        ((-25.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
        (None, (0.0, 1.2, 0.0)),
    ],
    ids=['z_1e4_m', 'x_25_m', 'pitch_1.2_rad'],
)
def test_an_implausible_pose_is_refused_and_the_real_sample_with_its_stamp_is_filtered(
    harness: Callable[..., Harness],
    xyz: tuple[float, float, float] | None,
    rpy: tuple[float, float, float],
) -> None:
    # Issue 20: a stranger on the domain publishes a rogue measurement stamped like the sensor's
    # next sample, just before it. It must neither be filtered nor take that stamp.
    h = harness()
    ref = HinfFilterBank(HinfConfig(), gap_reset_s=0.5)
    for k in range(10):
        real = _sample(k)
        if k == 5:
            n = len(h.out)
            h.send(T0_NS + k * DT_NS, xyz or real[0], rpy, wait=False)
            h.settle(0.3)
            assert len(h.out) == n, 'the rogue sample was answered'
            assert h.node.rejections.counts['out_of_range'] == 1
        h.send(T0_NS + k * DT_NS, *real)
        exp = ref.update(k * DT_NS / NS, np.array([real[0][2], real[1][0], real[1][1]]))
        assert _stamp_ns(h.out[-1]) == T0_NS + k * DT_NS
        np.testing.assert_allclose(pose_to_vector(h.out[-1].pose)[[2, 3, 4]], exp, atol=1e-9)
    assert h.node.accepted == 10 and len(h.out) == 10 and h.node.invalid_outputs == 0
    assert dict(h.node.rejections.counts) == {'out_of_range': 1}
    assert h.node.diagnostics_values()['rejected_out_of_range'] == 1


def test_the_plausibility_bounds_are_parameters_with_ranges(
    harness: Callable[..., Harness],
) -> None:
    h = harness([Parameter('max_abs_position_m', value=1.0)])
    h.send(T0_NS, (0.0, 0.0, 1.5), (0.0, 0.0, 0.0), wait=False)
    h.settle(0.2)
    assert h.out == [] and h.node.rejections.counts['out_of_range'] == 1
    desc = h.node.describe_parameter('max_abs_angle_rad')
    assert desc.floating_point_range[0].from_value > 0.0
    result = h.node.set_parameters([Parameter('max_abs_angle_rad', value=1.0)])[0]
    assert not result.successful and 'restart' in result.reason


def test_rejected_first_sample_is_answered_as_invalid(harness: Callable[..., Harness]) -> None:
    h = harness()
    xyz, rpy = _sample(0)
    h.send(T0_NS, (math.nan, 0.0, 0.0), rpy)  # lockstep: even the first tick gets its answer
    assert len(h.out) == 1 and np.isnan(pose_to_vector_raw(h.out[0])).all()
    assert h.node.rejections.counts['nan'] == 1
    h.send(T0_NS + DT_NS, xyz, rpy)
    assert len(h.out) == 2 and np.isfinite(pose_to_vector_raw(h.out[1])).all()


def test_frozen_sensor_is_detected_answered_as_invalid_and_the_filter_restarts(
    harness: Callable[..., Harness],
) -> None:
    """A measurement repeated bit for bit: accepted for frozen_after_s, then rejected as 'frozen'."""
    h = harness(
        [
            Parameter('frozen_after_s', value=0.1),
            Parameter('gap_reset_s', value=0.5),
            Parameter('bypass', value=False),
        ]
    )
    for k in range(20):
        h.send(T0_NS + k * DT_NS, *_sample(k))
    stuck = _sample(19)
    for k in range(20, 60):  # 0.8 s frozen at the value of tick 19
        h.send(T0_NS + k * DT_NS, *stuck)
    # ticks 20..23 are < 0.1 s after the freeze began at tick 19: accepted; 24..59 rejected
    assert h.node.accepted == 24
    assert h.node.rejections.counts['frozen'] == 36 and h.node.frozen_episodes == 1
    assert h.node.invalid_outputs == 36
    assert all(np.isnan(pose_to_vector_raw(m)).all() for m in h.out[24:60])
    assert h.node.diagnostics_values()['sensor_frozen'] is True
    # live again: the freeze (0.82 s since the last accepted sample) exceeded gap_reset_s, so the
    # filter restarts from the fresh sample, exactly as a new filter would
    xyz, rpy = _sample(60)
    h.send(T0_NS + 60 * DT_NS, xyz, rpy)
    assert (
        h.node.bank.stats.gap_resets == 1 and h.node.diagnostics_values()['sensor_frozen'] is False
    )
    fresh = HinfFilterBank(HinfConfig(), gap_reset_s=0.5)
    exp = fresh.update(0.0, np.array([xyz[2], rpy[0], rpy[1]]))
    np.testing.assert_allclose(pose_to_vector(h.out[-1].pose)[[2, 3, 4]], exp, atol=1e-9)


def test_a_live_sensor_is_never_frozen(harness: Callable[..., Harness]) -> None:
    """Slowly varying but changing values (1e-12 m a tick) are not a freeze."""
    h = harness([Parameter('frozen_after_s', value=0.05)])
    xyz, rpy = _sample(0)
    for k in range(30):
        h.send(T0_NS + k * DT_NS, (xyz[0], xyz[1], xyz[2] + 1e-12 * k), rpy)
    assert h.node.accepted == 30 and h.node.rejections.total == 0 and h.node.frozen_episodes == 0


def test_gap_reinitialises_the_filter(harness: Callable[..., Harness]) -> None:
    h = harness([Parameter('gap_reset_s', value=0.5)])
    for k in range(20):
        h.send(T0_NS + k * DT_NS, *_sample(k))
    xyz, rpy = _sample(21)
    h.send(T0_NS + 20 * DT_NS + 2 * NS, xyz, rpy)
    assert h.node.bank.stats.gap_resets == 1
    fresh = HinfFilterBank(HinfConfig(), gap_reset_s=0.5)
    exp = fresh.update(0.0, np.array([xyz[2], rpy[0], rpy[1]]))
    np.testing.assert_allclose(pose_to_vector(h.out[-1].pose)[[2, 3, 4]], exp, atol=1e-9)


def test_bypass_publishes_the_measurement_and_can_be_switched(
    harness: Callable[..., Harness],
) -> None:
    h = harness([Parameter('bypass', value=True)])
    xyz, rpy = _sample(3)
    h.send(T0_NS, xyz, rpy)
    v = pose_to_vector(h.out[-1].pose)
    np.testing.assert_allclose(v, [*xyz, *rpy], atol=1e-12)
    res = h.node.set_parameters([Parameter('bypass', value=False)])
    assert res[0].successful and h.node.bypass is False
    res = h.node.set_parameters([Parameter('design.xi', value=0.1)])
    assert not res[0].successful and 'restart' in res[0].reason


def test_diagnostics_carry_counts_gamma_delay_and_omega0(harness: Callable[..., Harness]) -> None:
    h = harness()
    h.send(T0_NS, *_sample(0))
    h.send(T0_NS - DT_NS, *_sample(1), wait=False)
    h.settle(0.2)
    assert h.node.diag_timer.timer_period_ns == NS  # once per second of node time
    h.node._publish_diagnostics()
    assert h.spin_until(
        lambda: any(s.name.endswith('hinf_filter') for a in h.diag for s in a.status)
    )
    st = [s for a in h.diag for s in a.status if s.name.endswith('hinf_filter')][-1]
    kv = {k.key: k.value for k in st.values}
    for key in (
        'gamma',
        'gamma_min',
        'delay_at_f0_s',
        'group_delay_at_f0_s',
        'lag_at_f0_deg',
        'omega0_rad_s.heave',
        'omega0_rad_s.roll',
        'omega0_rad_s.pitch',
        'accepted',
        'rejected_out_of_order',
    ):
        assert key in kv, key
    assert float(kv['gamma']) == pytest.approx(1.5 * float(kv['gamma_min']), rel=1e-5)
    assert kv['rejected_out_of_order'] == '1' and st.level == bytes([1])


@pytest.mark.parametrize(
    'name, value, field',
    [
        ('design.xi', -1.0, 'design.xi'),
        ('design.form', 'kalman', 'design.form'),
        ('gap_reset_s', 100.0, 'gap_reset_s'),
        ('design.omega0_rad_s', 5.0, 'omega0_rad_s'),
    ],
)
def test_parameter_errors_name_the_field(
    ros_context: object, name: str, value: object, field: str
) -> None:
    from rclpy.exceptions import ParameterException

    with pytest.raises((ConfigError, ParameterException), match=field.replace('.', r'\.')):
        HinfFilterNode(context=ros_context, parameter_overrides=[Parameter(name, value=value)])


def test_an_online_redesign_is_announced_on_filter_delay_before_it_takes_effect(
    harness: Callable[..., Harness],
) -> None:
    """Configured ω0 = 2π·0.18 on a deck at 0.30 Hz: once adapt_min_s of input is in, the node
    publishes the channel's DelayChange on deck/filter_delay, stamped with the input that caused it,
    starting adapt_announce_s later, in absolute stamps."""
    from wavecomp_common.contract import FILTER_DELAY, FILTER_DELAY_QOS
    from wavecomp_common.filter_delay import parse_status

    h = harness(
        [
            Parameter('design.omega0_rad_s', value=2 * math.pi * 0.18),
            Parameter('design.adapt_min_s', value=12.0),
            Parameter('design.adapt_period_s', value=2.0),
            Parameter('design.adapt_announce_s', value=1.0),
        ]
    )
    got: list[DiagnosticArray] = []
    h.peer.create_subscription(DiagnosticArray, FILTER_DELAY, got.append, FILTER_DELAY_QOS)
    assert h.spin_until(lambda: h.node.pub_delay.get_subscription_count() > 0)
    sent_at = None
    for k in range(int(16.0 / (DT_NS / NS))):
        t = k * DT_NS / NS
        z = 0.3 * math.sin(2 * math.pi * 0.30 * t) + 0.1 * math.sin(2 * math.pi * 0.27 * t + 1.0)
        h.send(T0_NS + k * DT_NS, (0.0, 0.0, z), (0.0, 0.0, 0.0))
        if h.node.delay_announced and sent_at is None:
            sent_at = T0_NS + k * DT_NS
            assert h.spin_until(lambda: len(got) > 0)
    assert sent_at is not None
    msg = got[0]
    assert msg.header.stamp.sec * NS + msg.header.stamp.nanosec == sent_at
    ev = [parse_status(st) for st in msg.status]
    heave = [e for e in ev if e is not None and e.channel == 0]
    assert heave, [st.message for st in msg.status]
    assert heave[0].t_start_s == pytest.approx(sent_at / NS + 1.0, abs=1e-6)
    assert heave[0].old_delay_s != heave[0].new_delay_s
    assert 2 * math.pi * 0.25 <= heave[0].omega0_rad_s <= 2 * math.pi * 0.33
    vals = h.node.diagnostics_values()
    assert vals['delay_changes_announced'] == h.node.delay_announced >= 1
