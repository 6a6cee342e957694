"""stewart_controller_node in-process: one command per Path, rejections, staleness, diagnostics."""

from __future__ import annotations

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from stewart_controller.compensation import CompensationController, sample_trajectory
from stewart_controller.kinematics import inverse_kinematics
from stewart_controller.stewart_controller_node import StewartControllerNode
from wavecomp_common.config import ConfigError
from wavecomp_common.contract import (
    CLOCK,
    CLOCK_QOS,
    DATA_QOS,
    DECK_POSE_PREDICTED,
    DIAG_QOS,
    DIAGNOSTICS,
    JOINT_STATES,
    LEG_COMMAND,
    LEG_NAMES,
)
from wavecomp_common.pose import pose_to_vector, vector_to_pose
from wavecomp_common.testing import NodeHarness
from wavecomp_common.time_utils import NS, ns_to_stamp, stamp_to_ns

DT_NS = 20_000_000
T0_NS = 10 * NS  # first tick at 10 s sim time


def deck_at(t_s: float) -> np.ndarray:
    return np.array(
        [
            0.0,
            0.0,
            0.3 * np.sin(0.9 * t_s),
            0.06 * np.sin(0.7 * t_s + 1.0),
            0.03 * np.sin(1.1 * t_s + 2.0),
            0.0,
        ]
    )


def make_path(stamp_ns: int, n: int = 50, frame: str = 'world', step_ns: int = DT_NS) -> Path:
    """Predicted path: poses stamped stamp + i·step, i < n, along :func:`deck_at`."""
    msg = Path()
    ns_to_stamp(stamp_ns, msg.header.stamp)
    msg.header.frame_id = frame
    for i in range(n):
        ps = PoseStamped()
        t_ns = stamp_ns + i * step_ns
        ns_to_stamp(t_ns, ps.header.stamp)
        ps.header.frame_id = frame
        vector_to_pose(deck_at(t_ns / NS), ps.pose)
        msg.poses.append(ps)
    return msg


class Harness(NodeHarness):
    """The controller node plus a peer node publishing inputs and recording outputs."""

    def __init__(self, ctx: object, overrides: list[Parameter]) -> None:
        super().__init__(ctx)
        self.node = StewartControllerNode(
            context=ctx, parameter_overrides=[Parameter('use_sim_time', value=True), *overrides]
        )
        self.peer = Node('peer', context=ctx)
        self.path_pub = self.peer.create_publisher(Path, DECK_POSE_PREDICTED, DATA_QOS)
        self.clock_pub = self.peer.create_publisher(Clock, CLOCK, CLOCK_QOS)
        self.js_pub = self.peer.create_publisher(JointState, JOINT_STATES, DATA_QOS)
        self.cmds: list[JointTrajectory] = []
        self.diags: list[DiagnosticArray] = []
        self.peer.create_subscription(JointTrajectory, LEG_COMMAND, self.cmds.append, DATA_QOS)
        self.peer.create_subscription(DiagnosticArray, DIAGNOSTICS, self.diags.append, DIAG_QOS)
        self.add(self.node, self.peer)
        assert self.spin_until(
            lambda: (
                self.path_pub.get_subscription_count() > 0
                and self.clock_pub.get_subscription_count() > 0
                and len(self.peer.get_publishers_info_by_topic(LEG_COMMAND)) > 0
            )
        )

    def set_clock(self, t_ns: int) -> None:
        msg = Clock()
        ns_to_stamp(t_ns, msg.clock)
        self.clock_pub.publish(msg)
        assert self.spin_until(lambda: self.node.get_clock().now().nanoseconds >= t_ns)

    def send(self, path: Path, answered: bool = True) -> None:
        """Publish a Path; wait for its answer (or, if none is expected, let callbacks run)."""
        n = len(self.cmds)
        self.path_pub.publish(path)
        if answered:
            assert self.spin_until(lambda: len(self.cmds) > n), 'no command for the Path'
        else:
            self.settle(0.1)

    def close(self) -> None:
        self.ex.shutdown()
        self.node.destroy_node()
        self.peer.destroy_node()


@pytest.fixture
def harness_factory(ros_context: object):
    made: list[Harness] = []

    def make(**params: object) -> Harness:
        h = Harness(ros_context, [Parameter(k, value=v) for k, v in params.items()])
        made.append(h)
        return h

    yield make
    for h in made:
        h.close()


def _positions(cmds: list[JointTrajectory]) -> np.ndarray:
    return np.array([c.points[0].positions for c in cmds])


def test_one_command_per_path_with_its_stamp(harness_factory, limits_check) -> None:
    h = harness_factory()
    stamps = [T0_NS + k * DT_NS for k in range(40)]
    for s in stamps:
        h.send(make_path(s))
    h.settle(0.1)
    assert [stamp_to_ns(c.header.stamp) for c in h.cmds] == stamps
    for c in h.cmds:
        assert c.header.frame_id == 'deck' and list(c.joint_names) == list(LEG_NAMES)
        assert (
            len(c.points) == 1
            and len(c.points[0].positions) == 6
            and len(c.points[0].velocities) == 6
        )
        assert c.points[0].time_from_start.sec == 0 and c.points[0].time_from_start.nanosec == 0
    # the node is the pure controller fed the Path sampled at t + τ (same numbers, no hidden state)
    ref = CompensationController(h.node.geom, h.node.cfg, 0.02)
    tau = ref.lead_time_s
    expect = []
    for s in stamps:
        path = make_path(s)
        t_rel = np.array([(stamp_to_ns(p.header.stamp) - s) / NS for p in path.poses])
        smp = sample_trajectory(t_rel, np.array([pose_to_vector(p.pose) for p in path.poses]), tau)
        expect.append(ref.command(s / NS, smp.pose, smp.velocity))
    # 1e-9: the node's window-only quaternion→Euler conversion differs by rounding only
    np.testing.assert_allclose(_positions(h.cmds), [e.lengths for e in expect], atol=1e-9)
    np.testing.assert_allclose(
        [c.points[0].velocities for c in h.cmds], [e.velocities for e in expect], atol=1e-9
    )

    class _Cmd:  # adapter for the shared limits check
        def __init__(self, m: JointTrajectory) -> None:
            self.lengths = np.array(m.points[0].positions)
            self.velocities = np.array(m.points[0].velocities)

    limits_check(h.node.geom, 0.02, [_Cmd(c) for c in h.cmds])
    assert h.node.rejections.total == 0 and h.node.counts['beyond_horizon'] == 0


def test_bad_paths_are_rejected_counted_and_held(harness_factory) -> None:
    h = harness_factory()
    t = [T0_NS + k * DT_NS for k in range(10)]
    h.send(make_path(t[0]))
    h.send(make_path(t[1], n=0))  # empty
    h.send(make_path(t[2], frame='map'))  # wrong frame
    nan = make_path(t[3])
    nan.poses[7].pose.position.z = float('nan')
    h.send(nan)  # non-finite
    back = make_path(t[4])
    back.poses[5].header.stamp = back.poses[4].header.stamp
    h.send(back)  # pose stamps not increasing
    h.send(make_path(t[2]), answered=False)  # out of order: nothing
    h.send(make_path(t[4]), answered=False)  # already answered: nothing
    h.send(make_path(t[5], n=3))  # τ beyond the horizon: last pose
    h.send(make_path(t[6]))
    h.settle(0.1)
    # a Path older than stale_timeout_s by the node clock (realtime lag): held. The stale timer is
    # cancelled here only to make the order deterministic (it would answer the late tick first).
    h.node._stale_timer.cancel()
    h.set_clock(t[7] + 300_000_000)
    h.send(make_path(t[7]))
    assert [stamp_to_ns(c.header.stamp) for c in h.cmds] == [
        t[0],
        t[1],
        t[2],
        t[3],
        t[4],
        t[5],
        t[6],
        t[7],
    ]
    assert dict(h.node.rejections.counts) == {
        'empty': 1,
        'wrong_frame': 1,
        'non_finite': 1,
        'stamps_not_increasing': 1,
        'out_of_order': 1,
        'duplicate_stamp': 1,
        'stale': 1,
    }
    assert h.node.counts['mode_hold'] == 5 and h.node.counts['mode_track'] == 3
    assert h.node.counts['beyond_horizon'] == 1
    geom = h.node.geom
    pos = _positions(h.cmds)
    assert np.all(pos >= geom.leg_min_m) and np.all(pos <= geom.leg_max_m)


@pytest.mark.parametrize('rogue', ['z_1e4_m', 'pitch_1_rad'])
def test_an_implausible_path_is_refused_unanswered_and_the_predictors_path_is_answered(
    harness_factory, rogue: str
) -> None:
    # Issue 20: a stranger's Path stamped like the predictor's next one, sent just before it, must
    # neither be answered nor take the stamp (the real Path would then be a duplicate).
    h = harness_factory()
    t = [T0_NS + k * DT_NS for k in range(6)]
    for s in t[:3]:
        h.send(make_path(s))
    bad = make_path(t[3])
    if rogue == 'z_1e4_m':
        for ps in bad.poses:
            ps.pose.position.z = 1e4
    else:  # one pose of the forecast pitched by 1 rad
        vector_to_pose(np.array([0.0, 0.0, 0.0, 0.0, 1.0, 0.0]), bad.poses[20].pose)
    h.send(bad, answered=False)
    assert len(h.cmds) == 3 and h.node.rejections.counts['out_of_range'] == 1
    for s in t[3:]:
        h.send(make_path(s))
    h.settle(0.1)
    assert [stamp_to_ns(c.header.stamp) for c in h.cmds] == t
    assert dict(h.node.rejections.counts) == {'out_of_range': 1}
    assert h.node.counts['mode_track'] == 6  # every tick answered from the predictor's Path
    # the commands are the pure controller's for the same Paths, as if there were no stranger
    ref = CompensationController(h.node.geom, h.node.cfg, 0.02)
    expect = []
    for s in t:
        path = make_path(s)
        t_rel = np.array([(stamp_to_ns(p.header.stamp) - s) / NS for p in path.poses])
        poses = np.array([pose_to_vector(p.pose) for p in path.poses])
        smp = sample_trajectory(t_rel, poses, ref.lead_time_s)
        expect.append(ref.command(s / NS, smp.pose, smp.velocity).lengths)
    np.testing.assert_allclose(_positions(h.cmds), expect, atol=1e-9)


def test_stale_timer_holds_without_double_answers_and_diagnostics(harness_factory) -> None:
    """With sim time: no Paths → hold, then neutral return, stamped with the clock; a late Path
    for an answered tick is not answered again; /diagnostics once per sim second."""
    h = harness_factory(
        **{'controller.stale_timeout_s': 0.1, 'controller.neutral_return_after_s': 0.3}
    )
    geom = h.node.geom
    js = JointState()
    js.name = list(LEG_NAMES)
    js.position = [
        float(x) for x in inverse_kinematics(geom, geom.neutral_pose + [0, 0, 0.1, 0.02, 0, 0])
    ]
    clock = [T0_NS + k * DT_NS for k in range(60)]
    for c in clock[:40]:  # 0.8 s without any Path
        h.set_clock(c)
        h.js_pub.publish(js)
        h.settle(0.025)
    stale = [stamp_to_ns(m.header.stamp) for m in h.cmds]
    assert stale and all(s in clock for s in stale)
    assert stale == sorted(set(stale))  # strictly increasing, no repeats
    assert stale[0] - clock[0] >= 0.1 * NS  # only after stale_timeout_s
    assert h.node.counts['stale_timer_commands'] == len(stale)
    assert h.node.counts['mode_hold'] > 0 and h.node.counts['mode_neutral_return'] > 0
    # before its first Path the node also reports its writer's matched readers on /diagnostics
    # (wall clock, until the first input: QosWatch.watch_matches); the periodic ones come after
    n_before = len(h.diags)
    # the predictor comes back: per tick the clock first, then its Path (lockstep order)
    for c in clock[40:]:
        h.set_clock(c)
        h.settle(0.025)
        h.path_pub.publish(make_path(c))
        h.settle(0.05)
    stamps = [stamp_to_ns(m.header.stamp) for m in h.cmds]
    assert stamps == sorted(set(stamps))  # never two answers for a tick
    assert set(clock[41:]) <= set(stamps)  # every tick answered
    assert h.node.counts['mode_track'] >= len(clock) - 42  # by the Paths, not the timer
    # /diagnostics: clock ran 10.0 → 11.18 s: one or two messages at the 1 s period
    h.set_clock(clock[-1] + NS)
    h.settle(0.1)
    assert 1 <= len(h.diags) - n_before <= 3
    values = {kv.key: kv.value for kv in h.diags[-1].status[0].values}
    assert h.diags[-1].status[0].name.endswith('stewart_controller')
    for key in (
        'stale_timer_commands',
        'commands_published',
        'controller_projections',
        'rejections',
        'fk_iterations_last',
        'tracking_error_max_m',
        'cond_command',
        'lead_time_s',
    ):
        assert key in values, key
    assert int(values['fk_solves']) > 0 and int(values['fk_iterations_last']) <= 10
    assert float(values['lead_time_s']) == pytest.approx(0.21)


@pytest.mark.parametrize(
    'params,match',
    [
        ({'controller.stale_timeout_s': 0.01}, r'controller\.stale_timeout_s.*allowed'),
        ({'geometry.leg_min_m': 0.0}, r'geometry\.leg_min_m out of range Min: 0\.1, Max: 20\.0'),
        ({'geometry.leg_min_m': 3.0}, r'geometry.*neutral pose unreachable'),
        ({'controller.pad_height_m': 4.0}, r'controller\.pad_height_m: 4\.0 m is not reachable'),
        ({'control_dt_s': 5.0}, r'control_dt_s out of range'),
        ({'controller.yaw_hold': 3.0}, r"controller\.yaw_hold.*expecting type 'BOOL'"),
    ],
)
def test_config_errors_name_the_parameter(ros_context: object, params: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        node = StewartControllerNode(
            context=ros_context,
            parameter_overrides=[Parameter(k, value=v) for k, v in params.items()],
        )
        node.destroy_node()


def test_executable_exits_2_with_a_one_line_config_error(ros_domain_id: int) -> None:
    """The console entry point (via wavecomp_common.node_main.run_node) on a bad parameter."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain_id))
    proc = subprocess.run(
        [
            sys.executable,
            '-m',
            'stewart_controller.stewart_controller_node',
            '--ros-args',
            '-p',
            'controller.neutral_return_speed_mps:=5.0',
        ],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
    )
    assert proc.returncode == 2
    assert 'configuration error: controller.neutral_return_speed_mps: 5.0 exceeds' in proc.stderr


def test_lead_time_follows_the_announced_filter_delay(harness_factory) -> None:
    """An announcement on deck/filter_delay (as the filter publishes it) changes τ from its start
    stamp on, linearly over the blend, for the mean of the channels; commands before it keep τ."""
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    from wavecomp_common.contract import FILTER_DELAY, FILTER_DELAY_QOS
    from wavecomp_common.filter_delay import DelayChange, fill_status

    h = harness_factory(**{'controller.filter_delay_s': 0.02})
    pub = h.peer.create_publisher(DiagnosticArray, FILTER_DELAY, FILTER_DELAY_QOS)
    assert h.spin_until(lambda: pub.get_subscription_count() > 0)
    tau0 = h.node.controller.lead_time_s
    t_start = (T0_NS + 10 * DT_NS) / NS
    msg = DiagnosticArray()
    for ch in range(3):  # heave 0.02 -> 0.05 s; roll, pitch unchanged
        st = DiagnosticStatus()
        fill_status(
            st,
            KeyValue,
            DelayChange(ch, t_start, 0.1, 0.02, 0.05 if ch == 0 else 0.02, 1.6),
            'hinf_filter',
        )
        msg.status.append(st)
    pub.publish(msg)
    assert h.spin_until(lambda: h.node.counts['filter_delay_changes'] == 3)
    taus = []
    for k in range(20):
        s = T0_NS + k * DT_NS
        h.send(make_path(s))
        taus.append(h.node._tau_ns / NS)
    # mean over channels: +0.03/3 = +10 ms after the 0.1 s blend, linear in between (1 ns rounding)
    expect = [
        tau0 + 0.01 * min(1.0, max(0.0, (k * DT_NS / NS - 10 * DT_NS / NS) / 0.1))
        for k in range(20)
    ]
    np.testing.assert_allclose(taus, expect, atol=2e-9)
    assert h.node.counts['filter_delay_late'] == 0
    # the commands sample the Path at the scheduled τ (last one: τ0 + 10 ms)
    ref = CompensationController(h.node.geom, h.node.cfg, 0.02)
    assert h.node.lead_time_at_s((T0_NS + 19 * DT_NS) / NS) == pytest.approx(
        ref.lead_time_s + 0.01, abs=1e-12
    )
    # an invalid announcement is rejected and counted, τ unchanged
    bad = DiagnosticArray()
    st = DiagnosticStatus()
    st.name = 'hinf_filter: delay change'
    bad.status.append(st)
    pub.publish(bad)
    assert h.spin_until(lambda: h.node.rejections.counts.get('filter_delay_invalid', 0) == 1)
