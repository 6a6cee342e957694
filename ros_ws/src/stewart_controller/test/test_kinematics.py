"""Kinematics (Eq. 1-3): conventions, inverse Jacobian, forward kinematics, workspace check."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from stewart_controller.compensation import CompensationController, ControllerConfig
from stewart_controller.geometry import GeometryError, StewartGeometry
from stewart_controller.kinematics import (
    KinematicsError,
    euler_rate_matrix,
    forward_kinematics,
    inverse_jacobian,
    inverse_kinematics,
    is_reachable,
    jacobian_condition,
    joint_angles_deg,
    leg_velocities,
    rotation_matrix,
    rpy_from_matrix,
)


def test_rotation_convention_matches_scipy_fixed_axis_xyz() -> None:
    """R = Rz(γ)Ry(β)Rx(α) is scipy's extrinsic 'xyz' (the REP-103 convention of wavecomp_common.pose)."""
    rng = np.random.default_rng(0)
    for _ in range(200):
        rpy = rng.uniform([-np.pi, -1.5, -np.pi], [np.pi, 1.5, np.pi])
        r = rotation_matrix(*rpy)
        np.testing.assert_allclose(r, Rotation.from_euler('xyz', rpy).as_matrix(), atol=1e-14)
        np.testing.assert_allclose(rpy_from_matrix(r), rpy, atol=1e-12)


def test_euler_rate_matrix_maps_rates_to_angular_velocity() -> None:
    """ω = E(α,β,γ) [α̇ β̇ γ̇]ᵀ against vee(Ṙ Rᵀ) by central differences (independent of E)."""
    rng = np.random.default_rng(1)
    h = 1e-6
    for _ in range(100):
        rpy = rng.uniform([-np.pi, -1.4, -np.pi], [np.pi, 1.4, np.pi])
        rate = rng.normal(size=3)
        rdot = (rotation_matrix(*(rpy + h * rate)) - rotation_matrix(*(rpy - h * rate))) / (2 * h)
        w_hat = rdot @ rotation_matrix(*rpy).T
        w = np.array([w_hat[2, 1], w_hat[0, 2], w_hat[1, 0]])
        # FD truncation O(h²) ~ 1e-12, rounding ~ eps/h ~ 1e-10
        np.testing.assert_allclose(euler_rate_matrix(*rpy) @ rate, w, atol=1e-8)
        assert np.linalg.det(euler_rate_matrix(*rpy)) == pytest.approx(np.cos(rpy[1]), abs=1e-14)


def test_inverse_jacobian_matches_central_differences(
    geom: StewartGeometry, workspace_poses
) -> None:
    """Analytic J⁻¹ = ∂L/∂q vs central differences, ≤ 1e-6 relative (Frobenius, per pose).

    h = 1e-5: truncation ~ h² |L'''| ~ 1e-10, rounding ~ eps·L/h ~ 1e-10, both ≪ 1e-6.
    """
    h = 1e-5
    worst = 0.0
    for q in workspace_poses(geom, 300, seed=2):
        fd = np.column_stack(
            [
                (inverse_kinematics(geom, q + h * e) - inverse_kinematics(geom, q - h * e))
                / (2 * h)
                for e in np.eye(6)
            ]
        )
        jinv = inverse_jacobian(geom, q)
        worst = max(worst, np.linalg.norm(jinv - fd) / np.linalg.norm(fd))
        assert np.max(np.abs(jinv - fd)) <= 1e-6 * np.max(np.abs(fd))
    assert worst <= 1e-6
    print(f'J^-1 vs central differences: worst relative error {worst:.2e}')


def test_leg_velocities_are_time_derivative_of_leg_lengths(
    geom: StewartGeometry, workspace_poses
) -> None:
    rng = np.random.default_rng(3)
    h = 1e-6
    for q in workspace_poses(geom, 50, seed=3):
        qdot = rng.normal(size=6) * [0.3, 0.3, 0.3, 0.2, 0.2, 0.2]
        fd = (inverse_kinematics(geom, q + h * qdot) - inverse_kinematics(geom, q - h * qdot)) / (
            2 * h
        )
        np.testing.assert_allclose(leg_velocities(geom, q, qdot), fd, atol=1e-8)


def test_fk_inverts_ik_over_1000_random_poses(geom: StewartGeometry, workspace_poses) -> None:
    """FK(IK(q)) = q within 1e-9 m / 1e-9 rad from the neutral pose (a cold start).

    tol = 1e-12 m on the leg residual and cond(J⁻¹) ≤ 4 in this workspace bound the pose error
    by ~4e-12, so 1e-9 leaves a wide margin for rounding.
    """
    poses = workspace_poses(geom, 1000, seed=5)
    iters, errs = [], []
    for q in poses:
        fk = forward_kinematics(geom, inverse_kinematics(geom, q), geom.neutral_pose)
        assert fk.converged, fk
        assert fk.residual <= 1e-12
        iters.append(fk.iterations)
        errs.append(np.abs(fk.q - q))
    errs = np.array(errs)
    assert errs[:, :3].max() <= 1e-9
    assert errs[:, 3:].max() <= 1e-9
    print(
        f'FK cold start: iterations max {max(iters)} mean {np.mean(iters):.2f}; '
        f'max error {errs[:, :3].max():.1e} m, {errs[:, 3:].max():.1e} rad'
    )


def test_fk_converges_within_10_iterations_from_previous_tick(
    geom: StewartGeometry, deck_motion
) -> None:
    """Along a Beaufort-4 compensation trajectory at 50 Hz, warm-started FK needs ≤ 10 updates."""
    ctrl = CompensationController(geom, ControllerConfig(), 0.02)
    t = np.arange(0.0, 120.0, 0.02)
    qs = np.array([ctrl.target_pose(d) for d in deck_motion[0](t)])
    q_prev = qs[0]
    iters, err = [], 0.0
    for q in qs[1:]:
        fk = forward_kinematics(geom, inverse_kinematics(geom, q), q_prev)
        assert fk.converged
        iters.append(fk.iterations)
        err = max(err, float(np.max(np.abs(fk.q - q))))
        q_prev = fk.q
    assert max(iters) <= 10
    assert err <= 1e-9
    print(
        f'FK warm start (Beaufort 4, 50 Hz, {len(iters)} ticks): iterations max {max(iters)} '
        f'mean {np.mean(iters):.2f}; max error {err:.1e}'
    )


def test_singular_configuration_is_reported(geom: StewartGeometry) -> None:
    """Yaw ±90° of this semi-regular 6-6 layout is an architectural singularity (cond ~ 1e16)."""
    q = geom.neutral_pose.copy()
    q[5] = np.pi / 2
    assert jacobian_condition(geom, q) > 1e12
    fk = forward_kinematics(geom, inverse_kinematics(geom, q), q + 1e-3)
    assert not fk.converged and fk.reason == 'singular'
    assert np.all(np.isnan(fk.q))
    assert not is_reachable(geom, q).ok  # out of stroke with the default legs
    long_legs = StewartGeometry(leg_max_m=5.0, joint_angle_max_deg=80.0)
    r = is_reachable(long_legs, q, cond_max=1e3)  # within stroke and cones, but singular
    assert not r.ok and r.reasons == (r.reasons[0],) and r.reasons[0].startswith('singular:')
    assert is_reachable(long_legs, q).ok  # without cond_max only limits count
    # planar pose (all legs horizontal): ∂L/∂z = 0 for every leg
    q0 = geom.neutral_pose.copy()
    q0[2] = 0.0
    assert jacobian_condition(geom, q0) == np.inf
    fk = forward_kinematics(geom, inverse_kinematics(geom, q0), q0)
    assert not fk.converged and fk.reason == 'singular'


def test_non_convergence_is_reported(geom: StewartGeometry) -> None:
    """Leg lengths no rigid pose can have (one leg 10 m, five 1.7 m): converged False, q NaN."""
    fk = forward_kinematics(
        geom, np.array([1.7, 1.7, 1.7, 1.7, 1.7, 10.0]), geom.neutral_pose, max_iter=30
    )
    assert not fk.converged and fk.reason in ('not_converged', 'singular')
    assert np.all(np.isnan(fk.q)) and fk.residual > 1e-3


def test_fk_rejects_invalid_input(geom: StewartGeometry) -> None:
    with pytest.raises(KinematicsError, match='non-finite'):
        forward_kinematics(geom, np.array([2.7, 2.7, np.nan, 2.7, 2.7, 2.7]), geom.neutral_pose)
    with pytest.raises(KinematicsError, match='shape'):
        forward_kinematics(geom, np.ones(5), geom.neutral_pose)
    with pytest.raises(KinematicsError, match='shape'):
        is_reachable(geom, np.zeros(3))


def test_reachability_reports_stroke_and_joint_angle(geom: StewartGeometry) -> None:
    assert is_reachable(geom, geom.neutral_pose).ok
    up = geom.neutral_pose + [0, 0, 1.5, 0, 0, 0]
    r = is_reachable(geom, up)
    assert not r.ok and all(s.startswith('stroke:') and 'leg_max_m' in s for s in r.reasons)
    assert len(r.reasons) == 6
    down = geom.neutral_pose - [0, 0, 1.6, 0, 0, 0]  # horizontal span 1.54 m, height 0.6 m
    assert any('leg_min_m' in s for s in is_reachable(geom, down).reasons)
    # tighter joint cones: neutral (35.05°) still fine, a 0.4 m sway tilts some legs past 40°
    tight = StewartGeometry(joint_angle_max_deg=40.0)
    side = tight.neutral_pose + [0.0, 0.4, 0, 0, 0, 0]
    r = is_reachable(tight, side)
    assert not r.ok and all(s.startswith('joint_angle:') for s in r.reasons)
    base, top = joint_angles_deg(tight, side)
    assert max(base.max(), top.max()) > 40.0
    assert np.all((r.lengths > tight.leg_min_m) & (r.lengths < tight.leg_max_m))
    nan = is_reachable(geom, np.full(6, np.nan))
    assert not nan.ok and nan.reasons[0].startswith('non_finite')


def test_joint_angles_at_neutral_equal_the_cone_geometry(geom: StewartGeometry) -> None:
    """At neutral both normals are e_z: angle = atan(horizontal leg span / height)."""
    legs = geom.top_points() + [0, 0, geom.neutral_height_m] - geom.base_points()
    expect = np.degrees(np.arctan2(np.hypot(legs[:, 0], legs[:, 1]), legs[:, 2]))
    base, top = joint_angles_deg(geom, geom.neutral_pose)
    np.testing.assert_allclose(base, expect, atol=1e-12)
    np.testing.assert_allclose(top, expect, atol=1e-12)


def test_geometry_rejects_neutral_joint_angle_beyond_limit() -> None:
    with pytest.raises(GeometryError, match='joint_angle_max_deg'):
        StewartGeometry(joint_angle_max_deg=30.0)
    with pytest.raises(GeometryError, match=r'leg_min_m.*\[0\.1, 20\.0\] m'):
        StewartGeometry(leg_min_m=0.0)
