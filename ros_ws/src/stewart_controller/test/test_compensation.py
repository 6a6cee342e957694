"""Compensation law (C1-C2), projection, trajectory sampling and configuration errors."""

from __future__ import annotations

import numpy as np
import pytest

from stewart_controller.compensation import (
    CompensationController,
    ControllerConfig,
    pad_pose_world,
    pad_residual,
    pad_setpoint,
    platform_pose_in_deck,
    platform_velocity_in_deck,
    sample_trajectory,
)
from stewart_controller.geometry import StewartGeometry
from stewart_controller.kinematics import (
    inverse_jacobian,
    inverse_kinematics,
    is_reachable,
    jacobian_condition,
    rotation_matrix,
    top_points_in_deck,
)
from wavecomp_common.config import ConfigError, from_mapping

DT = 0.02


def _ctrl(geom: StewartGeometry, **cfg: object) -> CompensationController:
    return CompensationController(geom, ControllerConfig(**cfg), DT)


def _pad_in_world(
    geom: StewartGeometry, deck: np.ndarray, q: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Pad centre (mean of the top joints) and pad normal in the world, from Eq. 1 + the deck transform."""
    a_world = top_points_in_deck(geom, q) @ rotation_matrix(*deck[3:]).T + deck[:3]
    normal = np.cross(a_world[2] - a_world[0], a_world[4] - a_world[0])
    return a_world.mean(axis=0), normal / np.linalg.norm(normal)


def test_heave_only_gives_exact_opposite_platform_heave(geom: StewartGeometry) -> None:
    """Deck heave +0.3 m only: q = neutral - 0.3 m in z, exactly (identity rotation, no rounding)."""
    q = _ctrl(geom).target_pose(np.array([0.0, 0.0, 0.3, 0.0, 0.0, 0.0]))
    assert q[2] == geom.neutral_height_m - 0.3
    assert np.all(q[[0, 1, 3, 4, 5]] == 0.0)


def test_roll_only_counter_rolls_and_keeps_the_pad_at_the_setpoint(geom: StewartGeometry) -> None:
    """Deck roll θ: platform roll -θ; pad centre at (0, 0, pad_height) and level within 1e-12."""
    ctrl = _ctrl(geom)
    for theta in np.radians([-8.0, -3.0, 0.5, 4.0, 8.0]):
        deck = np.array([0.0, 0.0, 0.0, theta, 0.0, 0.0])
        q = ctrl.target_pose(deck)
        assert q[3] == pytest.approx(-theta, abs=1e-15)
        assert q[4] == pytest.approx(0.0, abs=1e-15) and q[5] == pytest.approx(0.0, abs=1e-15)
        centre, normal = _pad_in_world(geom, deck, q)
        np.testing.assert_allclose(centre, [0.0, 0.0, ctrl.cfg.pad_height_m], atol=1e-12)
        np.testing.assert_allclose(normal, [0.0, 0.0, 1.0], atol=1e-12)


@pytest.mark.parametrize('yaw_hold', [True, False])
def test_pad_stays_at_setpoint_for_general_deck_poses(
    geom: StewartGeometry, yaw_hold: bool
) -> None:
    """Random deck poses (all 6 DOF): pad_residual of the target pose is 0 within 1e-12."""
    ctrl = _ctrl(geom, yaw_hold=yaw_hold, pad_height_m=2.0)
    rng = np.random.default_rng(11)
    for _ in range(200):
        deck = np.r_[rng.uniform(-0.3, 0.3, 3), np.radians(rng.uniform(-10, 10, 3))]
        q = ctrl.target_pose(deck)
        np.testing.assert_allclose(ctrl.pad_residual(deck, q), 0.0, atol=1e-12)
        centre, normal = _pad_in_world(geom, deck, q)
        np.testing.assert_allclose(centre, [0.0, 0.0, 2.0], atol=1e-12)
        np.testing.assert_allclose(normal, [0.0, 0.0, 1.0], atol=1e-12)
        yaw = pad_pose_world(deck, q)[5]
        assert yaw == pytest.approx(0.0 if yaw_hold else deck[5], abs=1e-12)


def test_pad_residual_of_an_uncompensated_platform_is_the_deck_motion(
    geom: StewartGeometry,
) -> None:
    deck = np.array([0.0, 0.0, 0.25, 0.05, -0.02, 0.0])
    r = pad_residual(deck, geom.neutral_pose)
    assert r[3] == pytest.approx(0.05, abs=1e-12) and r[4] == pytest.approx(-0.02, abs=1e-12)
    assert r[2] > 0.2


def test_platform_velocity_matches_finite_differences(geom: StewartGeometry, deck_motion) -> None:
    """(C2) against central differences of (C1) along the Beaufort-4 deck motion (1e-8 abs)."""
    deck_f, rate_f = deck_motion
    cfg = ControllerConfig()
    h = 1e-5
    for t in np.linspace(0.0, 60.0, 50):
        d, dd = deck_f(t)[0], rate_f(t)[0]
        d = d + [0.1, -0.05, 0, 0, 0, 0.2]  # exercise x, y and yaw as well
        dd = dd + [0.05, 0.02, 0.0, 0.0, 0.0, 0.03]
        for cfg in (ControllerConfig(yaw_hold=True), ControllerConfig(yaw_hold=False)):

            def q_of(dp: np.ndarray, cfg: ControllerConfig = cfg) -> np.ndarray:
                return platform_pose_in_deck(dp, pad_setpoint(cfg, dp))

            fd = (q_of(d + h * dd) - q_of(d - h * dd)) / (2 * h)
            pad = pad_setpoint(cfg, d)
            an = platform_velocity_in_deck(d, dd, pad, 0.0 if cfg.yaw_hold else dd[5], q_of(d))
            np.testing.assert_allclose(an, fd, atol=1e-8)


def test_lead_time_is_the_sum_of_the_chain_delays(geom: StewartGeometry) -> None:
    ctrl = _ctrl(
        geom, actuator_delay_s=0.15, actuator_lag_s=0.05, sensor_delay_s=0.01, filter_delay_s=0.02
    )
    assert ctrl.lead_time_s == pytest.approx(0.23, abs=1e-15)
    assert ControllerConfig().lead_time_s == pytest.approx(0.21, abs=1e-15)  # wave_sim defaults


def test_smooth_motion_is_tracked_exactly_with_feedforward(
    geom: StewartGeometry, deck_motion
) -> None:
    """Within the limits the command equals IK(target) and the velocity equals J⁻¹ q̇, unlimited.

    The Beaufort-4 motion is scaled by 0.6: at full scale its peaks need leg speeds just above
    the 1.0 m/s limit (tested in test_limits).
    """
    deck_f, rate_f = deck_motion
    ctrl = _ctrl(geom)
    t = np.arange(0.0, 60.0, DT)
    decks, rates = 0.6 * deck_f(t + ctrl.lead_time_s), 0.6 * rate_f(t + ctrl.lead_time_s)
    ramp = np.minimum(1.0, t / 10.0)[:, None]  # fade the sea in over 10 s from calm (rest)
    rate_ramped = rates * ramp + decks * (t[:, None] < 10.0) / 10.0
    for k in range(len(t)):
        d, dd = decks[k] * ramp[k], rate_ramped[k]
        cmd = ctrl.command(t[k], d, dd)
        q = ctrl.target_pose(d)
        assert not cmd.projected
        np.testing.assert_allclose(cmd.lengths, inverse_kinematics(geom, q), atol=1e-12)
        ff = inverse_jacobian(geom, q) @ platform_velocity_in_deck(
            d, dd, pad_setpoint(ctrl.cfg, d), 0.0, q
        )
        np.testing.assert_allclose(cmd.velocities, ff, atol=1e-12)
        assert not any(cmd.limited.values()), cmd.limited
    assert ctrl.counts['commands'] == len(t) and not any(
        k.startswith('limit_') for k in ctrl.counts
    )


def test_unreachable_pose_is_projected_reachable_and_counted(geom: StewartGeometry) -> None:
    """Deck heave -1.5 m (platform would need +1.5 m): projected along the segment to neutral."""
    ctrl = _ctrl(geom)
    deck = np.array([0.0, 0.0, -1.5, np.radians(5.0), 0.0, 0.0])
    q_full = ctrl.target_pose(deck)
    assert not is_reachable(geom, q_full).ok
    q, lam = ctrl.project(q_full)
    assert 0.0 < lam < 1.0 and is_reachable(geom, q, ctrl.cfg.cond_max).ok
    dev = q_full - geom.neutral_pose
    np.testing.assert_allclose(q, geom.neutral_pose + lam * dev, atol=1e-15)
    # maximal within the bisection resolution: one resolution step further is unreachable
    step = 2.0**-ctrl.cfg.projection_iterations
    assert not is_reachable(geom, geom.neutral_pose + (lam + step) * dev).ok
    for k in range(200):
        cmd = ctrl.command(k * DT, deck)
        assert cmd.projected
        assert np.all(cmd.lengths <= geom.leg_max_m) and np.all(cmd.lengths >= geom.leg_min_m)
    assert ctrl.counts['projections'] == 200
    np.testing.assert_allclose(cmd.q_target, q, atol=1e-15)
    np.testing.assert_allclose(cmd.lengths, inverse_kinematics(geom, q), atol=1e-9)  # settled on it


def test_singular_target_is_projected_away() -> None:
    """Deck yaw 90° with yaw hold asks for platform yaw -90°, singular for this 6-6 layout."""
    geom = StewartGeometry(leg_max_m=5.0, joint_angle_max_deg=80.0)
    ctrl = CompensationController(geom, ControllerConfig(yaw_hold=True), DT)
    cmd = ctrl.command(0.0, np.array([0.0, 0.0, 0.0, 0.0, 0.0, np.pi / 2]))
    assert cmd.projected and ctrl.counts['projections'] == 1
    assert jacobian_condition(geom, cmd.q_target) <= ctrl.cfg.cond_max
    assert abs(cmd.q_target[5]) < np.pi / 2


def test_sample_trajectory_interpolates_linearly_and_clamps() -> None:
    t = np.arange(0.0, 1.0, 0.02)
    poses = np.column_stack([0.1 * t, -0.2 * t, 1.0 + 0.5 * t, 0.01 * t, 0.02 * t, 0.03 * t])
    s = sample_trajectory(t, poses, 0.151)
    np.testing.assert_allclose(
        s.pose, [0.0151, -0.0302, 1.0755, 0.00151, 0.00302, 0.00453], atol=1e-14
    )
    np.testing.assert_allclose(s.velocity, [0.1, -0.2, 0.5, 0.01, 0.02, 0.03], atol=1e-12)
    assert s.clamped == ''
    end = sample_trajectory(t, poses, 5.0)
    assert end.clamped == 'after_end'
    np.testing.assert_allclose(end.pose, poses[-1], atol=0)
    assert sample_trajectory(t, poses, -1.0).clamped == 'before_start'
    one = sample_trajectory(t[:1], poses[:1], 0.15)
    assert one.velocity is None and one.clamped == 'after_end'
    # yaw crossing ±π is unwrapped before interpolation
    yaw = np.array([[0, 0, 0, 0, 0, np.pi - 0.01], [0, 0, 0, 0, 0, -np.pi + 0.01]])
    mid = sample_trajectory(np.array([0.0, 1.0]), yaw, 0.5)
    assert abs(abs(mid.pose[5]) - np.pi) < 1e-12 and mid.velocity[5] == pytest.approx(
        0.02, abs=1e-12
    )
    with pytest.raises(ValueError, match='poses'):
        sample_trajectory(t, poses[:, :3], 0.1)


def test_config_errors_name_field_and_range(geom: StewartGeometry) -> None:
    with pytest.raises(ConfigError, match=r'stale_timeout_s.*allowed \[0\.001, 10\.0\] s'):
        ControllerConfig(stale_timeout_s=0.0)
    with pytest.raises(ConfigError, match=r'actuator_delay_s.*allowed \[0\.0, 2\.0\] s'):
        ControllerConfig(actuator_delay_s=-0.1)
    with pytest.raises(ConfigError, match='yaw_hold: expected true/false'):
        ControllerConfig(yaw_hold='yes')  # type: ignore[arg-type]
    with pytest.raises(
        ConfigError, match=r"controller\.projection_iterations: expected an integer"
    ):
        from_mapping(ControllerConfig, {'projection_iterations': 2.5}, 'controller')
    with pytest.raises(ConfigError, match=r"unknown key 'controller\.gain'"):
        from_mapping(ControllerConfig, {'gain': 1.0}, 'controller')
    with pytest.raises(
        ConfigError, match=r'neutral_return_speed_mps.*exceeds geometry\.leg_speed_max_mps'
    ):
        CompensationController(geom, ControllerConfig(neutral_return_speed_mps=2.0), DT)
    with pytest.raises(ConfigError, match=r'controller\.pad_height_m: 4\.0 m is not reachable'):
        CompensationController(geom, ControllerConfig(pad_height_m=4.0), DT)
    with pytest.raises(ConfigError, match='dt_s'):
        CompensationController(geom, ControllerConfig(), 0.0)


def test_installed_params_file_holds_the_dataclass_defaults() -> None:
    """config/stewart_controller.yaml parses into exactly the default configs (no drift)."""
    from pathlib import Path

    import yaml

    from stewart_controller.stewart_controller_node import NodeConfig

    path = Path(__file__).resolve().parents[1] / 'config' / 'stewart_controller.yaml'
    params = yaml.safe_load(path.read_text())['stewart_controller']['ros__parameters']
    split: dict[str, dict[str, object]] = {'geometry': {}, 'controller': {}, '': {}}
    for key, value in params.items():
        prefix, _, name = key.rpartition('.')
        split[prefix][name] = value
    assert from_mapping(StewartGeometry, split['geometry'], 'geometry') == StewartGeometry()
    assert from_mapping(ControllerConfig, split['controller'], 'controller') == ControllerConfig()
    assert from_mapping(NodeConfig, split[''], '') == NodeConfig()
