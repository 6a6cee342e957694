"""PredictorNode in-process (rclpy test_executor pattern): one Path per accepted input with the
input stamp, pose stamps t + i·dt and length, x/y/yaw carried; NaN/Inf/zero-quaternion answered
from the state and counted; reversed/duplicate stamps dropped and counted; gap re-initialisation;
every predictor behind the same node name and topics; the oracle reads the model. Every spin
loop is bounded by a wall-clock deadline.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.node import Node
from rclpy.parameter import Parameter

from wave_predictor.fusion import FusedPredictor
from wave_predictor.nodes import NODE_NAME, PredictorNode
from wave_predictor.persistence import PersistenceConfig, PersistencePredictor
from wave_predictor.registry import PREDICTORS, PredictorSpec
from wavecomp_common.config import ConfigError
from wavecomp_common.contract import (
    DATA_QOS,
    DECK_POSE_FILTERED,
    DECK_POSE_PREDICTED,
    DECK_POSE_TRUE,
    DIAG_QOS,
)
from wavecomp_common.pose import pose_to_vector, quat_from_rpy
from wavecomp_common.testing import NodeHarness
from wavecomp_common.time_utils import NS

DT_NS = 20_000_000
T0_NS = 3 * NS


class Harness(NodeHarness):
    """The node under test plus a peer that publishes deck poses and collects Paths/diagnostics."""

    def __init__(
        self, ctx: object, predictor: str, overrides: list[Parameter] | None = None
    ) -> None:
        super().__init__(ctx)
        self.node = PredictorNode(predictor, context=ctx, parameter_overrides=overrides or [])
        self.peer = Node('predictor_test_peer', context=ctx)
        self.out: list[Path] = []
        self.diag: list[DiagnosticArray] = []
        self.pub = self.peer.create_publisher(PoseStamped, DECK_POSE_FILTERED, DATA_QOS)
        self.pub_true = self.peer.create_publisher(PoseStamped, DECK_POSE_TRUE, DATA_QOS)
        self.peer.create_subscription(Path, DECK_POSE_PREDICTED, self.out.append, DATA_QOS)
        self.peer.create_subscription(DiagnosticArray, '/diagnostics', self.diag.append, DIAG_QOS)
        self.add(self.node, self.peer)
        assert self.spin_until(
            lambda: (
                self.pub.get_subscription_count() > 0 and self.node.pub.get_subscription_count() > 0
            ),
            10.0,
        )

    @staticmethod
    def pose(
        t_ns: int,
        xyz: tuple[float, float, float],
        rpy: tuple[float, float, float],
        quat: tuple[float, ...] | None = None,
    ) -> PoseStamped:
        m = PoseStamped()
        m.header.frame_id = 'world'
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(t_ns, NS)
        m.pose.position.x, m.pose.position.y, m.pose.position.z = xyz
        q = quat if quat is not None else quat_from_rpy(*rpy)
        m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w = (
            float(v) for v in q
        )
        return m

    def send(
        self,
        t_ns: int,
        xyz: tuple[float, float, float],
        rpy: tuple[float, float, float],
        quat: tuple[float, ...] | None = None,
        expect: bool = True,
    ) -> Path | None:
        n = len(self.out)
        self.pub.publish(self.pose(t_ns, xyz, rpy, quat))
        if expect:
            assert self.spin_until(lambda: len(self.out) > n), f'no Path for stamp {t_ns}'
            return self.out[-1]
        self.settle(0.15)
        assert len(self.out) == n, f'unexpected Path for stamp {t_ns}'
        return None

    def close(self) -> None:
        self.ex.remove_node(self.node)
        self.ex.remove_node(self.peer)
        self.node.destroy_node()
        self.peer.destroy_node()
        self.ex.shutdown()


@pytest.fixture
def harness(ros_context: object) -> Iterator[Callable[..., Harness]]:
    made: list[Harness] = []

    def make(predictor: str = 'fft_kalman', overrides: list[Parameter] | None = None) -> Harness:
        h = Harness(ros_context, predictor, overrides)
        made.append(h)
        return h

    try:
        yield make
    finally:
        for h in made:
            h.close()


def _sample(k: int) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    t = k * DT_NS / NS
    xyz = (1.5 + 0.001 * k, -0.4, 0.3 * math.sin(2 * math.pi * 0.2 * t))
    rpy = (0.04 * math.sin(2 * math.pi * 0.17 * t), 0.02 * math.cos(2 * math.pi * 0.25 * t), 0.25)
    return xyz, rpy


def _ns(stamp: object) -> int:
    return stamp.sec * NS + stamp.nanosec  # type: ignore[attr-defined]


def _hrp(path: Path) -> np.ndarray:
    return np.array([[v[2], v[3], v[4]] for v in (pose_to_vector(p.pose) for p in path.poses)])


@pytest.mark.parametrize('predictor', ['persistence', 'ar', 'fft_kalman'])
def test_one_path_per_input_with_stamps_length_and_carried_pose(
    harness: Callable[..., Harness], predictor: str
) -> None:
    # fusion_alpha = 1: the raw predictor, whose h = 0 pose is the newest input (forecast fusion
    # averages every horizon, h = 0 included: test_fusion.py)
    h = harness(
        predictor,
        [
            Parameter('horizon_s', value=0.5),
            Parameter('path_dt_s', value=0.05),
            Parameter('fusion_alpha', value=1.0),
        ],
    )
    assert h.node.get_name() == NODE_NAME
    for k in range(30):
        t_ns = T0_NS + k * DT_NS
        path = h.send(t_ns, *_sample(k))
        assert path is not None
        assert _ns(path.header.stamp) == t_ns and path.header.frame_id == 'world'
        assert len(path.poses) == 11  # round(0.5 / 0.05) + 1
        for i, ps in enumerate(path.poses):
            assert _ns(ps.header.stamp) == t_ns + i * 50_000_000
            assert ps.header.frame_id == 'world'
        xyz, rpy = _sample(k)
        v = pose_to_vector(path.poses[-1].pose)
        assert (
            v[0] == pytest.approx(xyz[0])
            and v[1] == pytest.approx(xyz[1])
            and v[5] == pytest.approx(rpy[2])
        )
        v0 = pose_to_vector(path.poses[0].pose)  # h = 0 is the newest input (all three here)
        assert v0[2] == pytest.approx(xyz[2], abs=1e-6) and v0[3] == pytest.approx(rpy[0], abs=1e-6)
    h.settle(0.1)
    assert len(h.out) == 30 and h.node.accepted == 30 and h.node.rejections.total == 0


def test_bad_inputs_are_rejected_counted_and_answered_without_corrupting_the_state(
    harness: Callable[..., Harness],
) -> None:
    h = harness('ar', [Parameter('horizon_s', value=0.2)])
    for k in range(200):
        h.send(T0_NS + k * DT_NS, *_sample(k))
    before = _hrp(h.out[-1])
    t_last = T0_NS + 199 * DT_NS
    # NaN with a newer stamp: answered, re-stamped, forecast from the state shifted by one step
    xyz, rpy = _sample(200)
    path = h.send(t_last + DT_NS, (xyz[0], xyz[1], float('nan')), rpy)
    assert path is not None and _ns(path.header.stamp) == t_last + DT_NS
    assert np.allclose(
        _hrp(path)[0], h.node.predictor.predict(np.array([DT_NS / NS]))[0], atol=1e-9
    )
    # Inf and a zero quaternion: answered as well
    h.send(t_last + 2 * DT_NS, (math.inf, 0.0, 0.0), rpy)
    h.send(t_last + 3 * DT_NS, xyz, rpy, quat=(0.0, 0.0, 0.0, 0.0))
    # reversed and duplicate stamps: nothing
    h.send(t_last, *_sample(199), expect=False)
    h.send(t_last + 3 * DT_NS, *_sample(203), expect=False)
    c = h.node.rejections.counts
    assert (c['nan'], c['inf'], c['zero_quaternion'], c['out_of_order'], c['duplicate']) == (
        1,
        1,
        1,
        1,
        1,
    )
    assert h.node.coasted == 3 and h.node.accepted == 200
    assert h.node.predictor.t_last == pytest.approx(t_last / NS)  # state untouched
    # the stream continues normally
    path = h.send(t_last + 4 * DT_NS, *_sample(204))
    assert path is not None and np.all(np.isfinite(_hrp(path)))
    assert h.node.accepted == 201 and before.shape == _hrp(path).shape


@pytest.mark.parametrize(
    ('xyz', 'rpy'),
    [
        ((0.0, 0.0, 1e4), (0.0, 0.0, 0.0)),
        ((0.0, 30.0, 0.0), (0.0, 0.0, 0.0)),
        (None, (-1.0, 0.0, 0.0)),
    ],
    ids=['z_1e4_m', 'y_30_m', 'roll_-1_rad'],
)
def test_an_implausible_pose_is_refused_and_the_filters_sample_with_its_stamp_is_taken(
    harness: Callable[..., Harness],
    xyz: tuple[float, float, float] | None,
    rpy: tuple[float, float, float],
) -> None:
    # Issue 20: a rogue z = 1e4 m on /deck/pose_filtered, stamped like the filter's next sample and
    # sent just before it, was taken and the real sample then dropped as a duplicate.
    h = harness(
        'persistence', [Parameter('horizon_s', value=0.2), Parameter('fusion_alpha', value=1.0)]
    )
    for k in range(10):
        real = _sample(k)
        if k == 5:
            h.send(T0_NS + k * DT_NS, xyz or real[0], rpy, expect=False)
            assert h.node.rejections.counts['out_of_range'] == 1
        path = h.send(T0_NS + k * DT_NS, *real)
        assert path is not None and _ns(path.header.stamp) == T0_NS + k * DT_NS
        v0 = pose_to_vector(path.poses[0].pose)  # persistence: the newest input, the real one
        assert v0[2] == pytest.approx(real[0][2], abs=1e-9)
        assert v0[3] == pytest.approx(real[1][0], abs=1e-9)
    assert h.node.accepted == 10 and len(h.out) == 10 and h.node.coasted == 0
    assert dict(h.node.rejections.counts) == {'out_of_range': 1}
    assert h.node.diagnostics_values()['rejected_out_of_range'] == 1


def test_bad_first_sample_is_answered_with_an_empty_path(harness: Callable[..., Harness]) -> None:
    h = harness('persistence')
    path = h.send(
        T0_NS, (0.0, 0.0, float('nan')), (0.0, 0.0, 0.0)
    )  # lockstep: answered, no forecast
    assert path is not None and path.poses == [] and _ns(path.header.stamp) == T0_NS
    assert h.node.rejections.counts['nan'] == 1 and h.node.empty_paths == 1


def test_invalid_input_coasts_on_the_model_then_gives_up_with_empty_paths(
    harness: Callable[..., Harness],
) -> None:
    """All-NaN samples (the filter's answer to a frozen or invalid sensor): open-loop forecasts for
    coast_limit_s after the last good sample, then empty Paths; a good sample ends the outage."""
    h = harness('ar', [Parameter('horizon_s', value=0.2), Parameter('coast_limit_s', value=0.1)])
    for k in range(200):
        h.send(T0_NS + k * DT_NS, *_sample(k))
    t_last = T0_NS + 199 * DT_NS
    nan3 = (float('nan'),) * 3
    paths = [
        h.send(t_last + i * DT_NS, nan3, (0.0, 0.0, 0.0), quat=(float('nan'),) * 4)
        for i in range(1, 9)
    ]
    assert all(
        p is not None and _ns(p.header.stamp) == t_last + (i + 1) * DT_NS
        for i, p in enumerate(paths)
    )
    # 1..5 ticks (≤ 0.1 s) after the last good sample: the model's own forecast that far ahead
    for i, p in enumerate(paths[:5], start=1):
        expected = h.node.predictor.predict(np.array([i * DT_NS / NS]))[0]
        np.testing.assert_allclose(_hrp(p)[0], expected, atol=1e-9)
    assert all(p.poses == [] for p in paths[5:])  # beyond: no forecast
    assert h.node.coasted == 5 and h.node.empty_paths == 3 and h.node.accepted == 200
    path = h.send(t_last + 9 * DT_NS, *_sample(209))
    assert path is not None and len(path.poses) > 0 and np.all(np.isfinite(_hrp(path)))


def test_gap_reinitialises_and_says_so(harness: Callable[..., Harness]) -> None:
    h = harness(
        'fft_kalman', [Parameter('gap_reset_s', value=0.5), Parameter('min_window_s', value=2.0)]
    )
    for k in range(150):
        h.send(T0_NS + k * DT_NS, *_sample(k))
    assert h.node.predictor.healthy
    h.send(T0_NS + 150 * DT_NS + NS, *_sample(200))  # 1 s gap > 0.5 s
    assert h.node.gap_resets == 1 and not h.node.predictor.healthy
    assert h.node.predictor.n_updates == 1
    assert h.spin_until(
        lambda: any('re-initialised' in s.message for d in h.diag for s in d.status), 5.0
    )


def test_diagnostics_report_rejections_health_and_frequencies(
    harness: Callable[..., Harness],
) -> None:
    h = harness(
        'fft_kalman',
        [Parameter('min_window_s', value=2.0), Parameter('diagnostics_period_s', value=0.1)],
    )
    for k in range(600):
        h.send(T0_NS + k * DT_NS, *_sample(k))
    h.send(T0_NS, *_sample(0), expect=False)
    assert h.spin_until(
        lambda: any(
            {kv.key for kv in s.values}
            >= {'healthy', 'rejected_out_of_order', 'frequencies_hz.heave'}
            for d in h.diag
            for s in d.status
        ),
        5.0,
    )
    vals = {kv.key: kv.value for kv in h.diag[-1].status[0].values}
    assert vals['predictor'] == 'fft_kalman'
    f_heave = [float(f) for f in vals['frequencies_hz.heave'].split(',')]
    assert min(abs(f - 0.2) for f in f_heave) < 0.05


def test_oracle_node_forecasts_the_model_and_reads_the_truth(
    harness: Callable[..., Harness],
) -> None:
    """The generic node runs wave_sim's oracle plugin (skipped where wave_sim is not installed)."""
    pytest.importorskip('wave_sim.oracle')
    from wave_sim.sea import SeaConfig
    from wave_sim.ship import DeckMotionModel, ShipConfig

    h = harness(
        'oracle',
        [
            Parameter('seed', value=7),
            Parameter('input_delay_s', value=0.1),
            Parameter('horizon_s', value=0.4),
            Parameter('path_dt_s', value=0.02),
            Parameter('sea.preset', value='beaufort_5'),
        ],
    )
    from wave_sim.wave_platform import WavePlatformLimits, WavePlatformReference

    model = DeckMotionModel(SeaConfig(preset='beaufort_5'), ShipConfig(), 7)
    # the deck wave_sim realises: the model through its wave platform (Table 1, 250 Hz physics),
    # reset to the model at t = 0; at Beaufort 5 the 0.5 m/s heave limit binds
    ref = WavePlatformReference(WavePlatformLimits(), 0.004)
    ref.reset(model.motion(0.0))
    grid = 0.004 * np.arange(1, 2701)
    deck = np.vstack([ref.hrp, np.array([ref.step(g)[0] for g in model.motion(grid)])])
    grid = np.concatenate([[0.0], grid])

    def realised(t: np.ndarray) -> np.ndarray:
        return np.column_stack([np.interp(t, grid, deck[:, i]) for i in range(3)])

    t_ns = 10 * NS
    truth = realised(np.array([t_ns / NS]))[0]
    true_msg = h.pose(
        t_ns, (0.0, 0.0, float(truth[0]) + 0.05), (float(truth[1]), float(truth[2]), 0.0)
    )
    h.pub_true.publish(true_msg)
    assert h.spin_until(lambda: h.node.truth_samples == 1)
    path = h.send(t_ns, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert path is not None
    hs = np.arange(len(path.poses)) * 0.02
    want = realised(t_ns / NS + hs - 0.1)
    got = _hrp(path)
    assert np.allclose(got[:, 0], want[:, 0] + 0.05, atol=1e-9)  # offset from /deck/pose_true
    assert np.allclose(got[:, 1:], want[:, 1:], atol=1e-6)
    assert (
        np.abs(want[:, 0] - model.motion(t_ns / NS + hs - 0.1)[:, 0]).max() > 1e-3
    )  # the limits matter here
    assert any('ORACLE' in s.message for d in h.diag for s in d.status) or h.spin_until(
        lambda: any('ORACLE' in s.message for d in h.diag for s in d.status), 3.0
    )


@pytest.mark.parametrize(
    ('name', 'value', 'field'),
    [
        ('horizon_s', -1.0, 'horizon_s'),
        ('path_dt_s', 0.0, 'path_dt_s'),
        ('window_s', 1.0, 'window_s'),
        ('n_harmonics', 0, 'n_harmonics'),
    ],
)
def test_parameter_errors_name_the_field(
    ros_context: object, name: str, value: object, field: str
) -> None:
    with pytest.raises(ConfigError, match=field):
        PredictorNode(
            'fft_kalman', context=ros_context, parameter_overrides=[Parameter(name, value=value)]
        )


def test_unknown_predictor_is_a_config_error(ros_context: object) -> None:
    with pytest.raises(ConfigError, match='unknown predictor'):
        PredictorNode('ls_ar_ref', context=ros_context)


def test_the_node_wraps_its_predictor_when_fusion_alpha_is_below_one(
    harness: Callable[..., Harness],
) -> None:
    # persistence (R_k(h) = y_k for every h) fused with alpha, heave 0 at tick -1 then 1 from
    # tick 0 on: S_k(h_j) = 1 - beta^(k+1) while j + k < J (the oldest term is tick -1's 0),
    # exactly 1 once j + k >= J (every term, the far end's R_k(H) included, is after the step)
    alpha = 0.5
    h = harness(
        'persistence',
        [
            Parameter('fusion_alpha', value=alpha),
            Parameter('horizon_s', value=0.2),
            Parameter('path_dt_s', value=0.02),
        ],
    )
    assert isinstance(h.node.predictor, FusedPredictor) and h.node.predictor.alpha == alpha
    assert h.node.predictor.name == 'persistence' and h.node.predictor_name == 'persistence'
    h.send(T0_NS - DT_NS, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    for k in range(3):
        path = h.send(T0_NS + k * DT_NS, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0))
    assert path is not None
    heave = np.array([pose_to_vector(ps.pose)[2] for ps in path.poses])  # k = 2, horizons 0..0.2 s
    j = np.arange(heave.size)
    want = np.where(j + 2 < 10, 1.0 - (1 - alpha) ** 3, 1.0)  # J = 0.2 s / 0.02 s = 10, k = 2
    np.testing.assert_allclose(heave, want, rtol=0, atol=1e-12)
    assert h.node.diagnostics_values()['predictor'] == 'persistence'


def test_the_node_does_not_wrap_at_fusion_alpha_one(harness: Callable[..., Harness]) -> None:
    h = harness('persistence', [Parameter('fusion_alpha', value=1.0)])
    assert not isinstance(h.node.predictor, FusedPredictor)


class _Faulty(PersistencePredictor):
    """Persistence with bugs at chosen sample times [s] (issue 16: a plugin's faults): ``update``
    raises at FAIL_UPDATE; ``predict`` raises, returns NaN or returns a wrong shape when its newest
    sample is at FAIL_PREDICT, NAN_AT or SHAPE_AT."""

    FAIL_UPDATE, FAIL_PREDICT, NAN_AT, SHAPE_AT = (
        (T0_NS + k * DT_NS) / NS for k in (20, 24, 28, 32)
    )

    def _update(self, t_s: float, y: np.ndarray, dt_s: float | None) -> None:
        if t_s == self.FAIL_UPDATE:
            raise RuntimeError('plugin bug in update')
        super()._update(t_s, y, dt_s)

    def _predict(self, horizons_s: np.ndarray) -> np.ndarray:
        out = super()._predict(horizons_s)
        if self.t_last == self.FAIL_PREDICT:
            raise ValueError('plugin bug in predict')
        if self.t_last == self.NAN_AT:
            return out * np.nan
        if self.t_last == self.SHAPE_AT:
            return out[:, :2]
        return out


def test_a_predictor_that_raises_or_returns_garbage_is_counted_and_every_tick_answered(
    harness: Callable[..., Harness], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Exceptions in update/predict and malformed forecasts never crash the node nor reach the
    controller: a failed update coasts on the model (its last good forecast), a failed forecast is
    an empty Path (the controller holds); each is counted on /diagnostics at level ERROR with the
    exception's text, and the next good sample is forecast as before."""
    monkeypatch.setitem(
        PREDICTORS,
        'faulty',
        PredictorSpec(PersistenceConfig, lambda dt, cfg: _Faulty(dt, cfg), 'test', True),
    )
    h = harness(
        'faulty',
        [Parameter('fusion_alpha', value=1.0), Parameter('diagnostics_period_s', value=0.1)],
    )
    paths = {k: h.send(T0_NS + k * DT_NS, *_sample(k)) for k in range(40)}
    assert all(p is not None and _ns(p.header.stamp) == T0_NS + k * DT_NS for k, p in paths.items())
    coast = paths[20]  # update failed: coasted from the sample of tick 19
    assert coast is not None and len(coast.poses) > 0
    np.testing.assert_allclose(_hrp(coast)[0], _hrp(paths[19])[0], atol=1e-12)
    for k in (24, 28, 32):  # forecast raised / NaN / wrong shape: no forecast
        assert paths[k] is not None and paths[k].poses == [], k
    good = [k for k in range(40) if k not in (20, 24, 28, 32)]
    assert all(len(paths[k].poses) == h.node.cfg.n_poses for k in good)  # type: ignore[union-attr]
    assert np.all(np.isfinite(np.vstack([_hrp(paths[k]) for k in good])))  # type: ignore[arg-type]
    assert h.node.predictor_faults == 4 and h.node.coasted == 1 and h.node.empty_paths == 3
    assert h.spin_until(
        lambda: any(
            {kv.key: kv.value for kv in s.values}.get('predictor_faults') == '4'
            for d in h.diag
            for s in d.status
        ),
        5.0,
    )
    st = next(
        s
        for d in reversed(h.diag)
        for s in d.status
        if {kv.key: kv.value for kv in s.values}.get('predictor_faults') == '4'
    )
    vals = {kv.key: kv.value for kv in st.values}
    assert vals['predictor_fault_first'].startswith(
        'faulty.update: RuntimeError: plugin bug in update (in _update, test_nodes.py:'
    )
    assert 'returned shape (' in vals['predictor_fault_last']
    levels = [s.level for d in h.diag for s in d.status if 'predictor faults' in s.message]
    assert levels and all(lv in (b'\x02', 2) for lv in levels)
