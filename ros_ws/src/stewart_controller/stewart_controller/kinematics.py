"""Stewart platform kinematics (paper Eq. 1-3), pure numpy.

Pose vector q = [x, y, z, α, β, γ] of the platform frame in the deck frame [m, rad], with
α = roll (about x), β = pitch (about y), γ = yaw (about z) and the fixed-axis convention
R = Rz(γ) · Ry(β) · Rx(α) (REP-103; same as scipy ``Rotation.from_euler('xyz', [α, β, γ])``).
Top joint points in the deck frame: A_i = R a_i + t (Eq. 1); base points B_i (Eq. 2);
leg lengths L_i = |A_i - B_i|.

Rates. With the fixed-axis order above the angular velocity of the platform, expressed in the
deck frame, is ω = γ̇ e_z + β̇ Rz(γ) e_y + α̇ Rz(γ) Ry(β) e_x = E(α, β, γ) [α̇ β̇ γ̇]ᵀ with

    E = [[cβ cγ, -sγ, 0],
         [cβ sγ,  cγ, 0],
         [-sβ,    0,  1]],      det E = cβ  (singular only at β = ±90°).

Inverse Jacobian (Eq. 3). dL_i = u_iᵀ dt + ((R a_i) × u_i)ᵀ ω with u_i = l_i / L_i, so

    J⁻¹ = ∂L/∂q,   row i = [u_iᵀ,  ((R a_i) × u_i)ᵀ E(α, β, γ)],   L̇ = J⁻¹ q̇.

Forward kinematics solves IK(q) = L by Newton iteration on the leg lengths,
q ← q − (J⁻¹(q))⁻¹ (IK(q) − L), warm-started from the previous pose; it returns an
:class:`FkResult` whose ``converged`` is False (and ``q`` NaN) on non-convergence or a singular
configuration instead of a wrong pose. Invalid *inputs* (wrong shape, non-finite) raise
:class:`KinematicsError`.
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np

from stewart_controller.geometry import StewartGeometry

#: Default condition-number threshold of J⁻¹ above which a configuration counts as singular.
#: In the default workspace cond(J⁻¹) is ~2-10 (see docs); 1e4 means a 1e-12 m length residual
#: can still move the pose by up to ~1e-8, the edge of what FK should report as a solution.
COND_MAX_DEFAULT = 1.0e4


class KinematicsError(RuntimeError):
    """Invalid kinematics input (wrong shape, non-finite lengths or poses)."""


class FkResult(NamedTuple):
    """Result of :func:`forward_kinematics`.

    Attributes:
        q: pose [x, y, z, roll, pitch, yaw] (m, rad), shape (6,); all NaN unless ``converged``.
        iterations: Newton updates applied.
        converged: True iff max_i |L_i(q) - L_i| <= tol and cond <= cond_max.
        cond: 2-norm condition number of J⁻¹ at the final iterate.
        residual: max_i |L_i(q) - L_i| at the final iterate [m].
        reason: '' when converged, else 'singular' or 'not_converged'.
    """

    q: np.ndarray
    iterations: int
    converged: bool
    cond: float
    residual: float
    reason: str = ''


class Reachability(NamedTuple):
    """Result of :func:`is_reachable`.

    Attributes:
        ok: True iff no limit is violated.
        reasons: one human-readable text per violated limit, each starting with its kind
            ('non_finite:', 'stroke:', 'joint_angle:', 'singular:').
        lengths: leg lengths L_i [m], shape (6,).
        base_angles_deg: angle between leg i and the deck normal at base joint i, shape (6,).
        top_angles_deg: angle between leg i and the platform normal at top joint i, shape (6,).
        cond: condition number of J⁻¹ (NaN unless ``cond_max`` was given and the stroke and
            joint-angle limits hold).
    """

    ok: bool
    reasons: tuple[str, ...]
    lengths: np.ndarray
    base_angles_deg: np.ndarray
    top_angles_deg: np.ndarray
    cond: float = float('nan')


def rotation_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll), shape (3, 3)."""
    ca, sa = np.cos(roll), np.sin(roll)
    cb, sb = np.cos(pitch), np.sin(pitch)
    cg, sg = np.cos(yaw), np.sin(yaw)
    return np.array(
        [
            [cg * cb, cg * sb * sa - sg * ca, cg * sb * ca + sg * sa],
            [sg * cb, sg * sb * sa + cg * ca, sg * sb * ca - cg * sa],
            [-sb, cb * sa, cb * ca],
        ]
    )


def rpy_from_matrix(rot: np.ndarray) -> np.ndarray:
    """[roll, pitch, yaw] [rad] of R = Rz(yaw) Ry(pitch) Rx(roll); pitch in [-π/2, π/2]."""
    rot = np.asarray(rot, dtype=float)
    pitch = np.arctan2(-rot[2, 0], np.hypot(rot[0, 0], rot[1, 0]))
    roll = np.arctan2(rot[2, 1], rot[2, 2])
    yaw = np.arctan2(rot[1, 0], rot[0, 0])
    return np.array([roll, pitch, yaw])


def euler_rate_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """E(α, β, γ), shape (3, 3): ω = E [α̇, β̇, γ̇]ᵀ, ω in the parent (deck) frame [rad/s].

    Column 1 = Rz(γ)Ry(β) e_x, column 2 = Rz(γ) e_y, column 3 = e_z (fixed-axis x-y-z order).
    ``roll`` does not enter: E depends on pitch and yaw only.
    """
    del roll
    cb, sb = np.cos(pitch), np.sin(pitch)
    cg, sg = np.cos(yaw), np.sin(yaw)
    return np.array(
        [
            [cb * cg, -sg, 0.0],
            [cb * sg, cg, 0.0],
            [-sb, 0.0, 1.0],
        ]
    )


def pose_matrix(q: np.ndarray) -> np.ndarray:
    """Homogeneous transform T (4, 4) of pose q = [x, y, z, roll, pitch, yaw]."""
    q = np.asarray(q, dtype=float)
    t = np.eye(4)
    t[:3, :3] = rotation_matrix(q[3], q[4], q[5])
    t[:3, 3] = q[:3]
    return t


def pose_from_matrix(t: np.ndarray) -> np.ndarray:
    """Pose q = [x, y, z, roll, pitch, yaw] of a homogeneous transform T (4, 4)."""
    t = np.asarray(t, dtype=float)
    return np.concatenate([t[:3, 3], rpy_from_matrix(t[:3, :3])])


def wrap_angle(a: np.ndarray | float) -> np.ndarray:
    """Angle(s) wrapped to [-π, π)."""
    return (np.asarray(a, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


@lru_cache(maxsize=32)
def _joints(geom: StewartGeometry) -> tuple[np.ndarray, np.ndarray]:
    """(a_i, B_i) of a (frozen, hashable) geometry, computed once; read-only (6, 3) arrays."""
    a, b = geom.top_points(), geom.base_points()
    a.flags.writeable = False
    b.flags.writeable = False
    return a, b


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Row-wise u × v for (6, 3) arrays (np.cross has a large fixed overhead)."""
    return np.column_stack(
        [
            u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1],
            u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2],
            u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0],
        ]
    )


def top_points_in_deck(geom: StewartGeometry, q: np.ndarray) -> np.ndarray:
    """A_i = R(α, β, γ) a_i + [x, y, z] (Eq. 1), shape (6, 3) [m] in the deck frame."""
    q = np.asarray(q, dtype=float)
    return _joints(geom)[0] @ rotation_matrix(q[3], q[4], q[5]).T + q[:3]


def leg_vectors(geom: StewartGeometry, q: np.ndarray) -> np.ndarray:
    """l_i = A_i - B_i, shape (6, 3) [m]."""
    return top_points_in_deck(geom, q) - _joints(geom)[1]


def inverse_kinematics(geom: StewartGeometry, q: np.ndarray) -> np.ndarray:
    """Leg lengths L_i = |A_i - B_i| for pose q, shape (6,) [m]."""
    return np.linalg.norm(leg_vectors(geom, q), axis=1)


def inverse_jacobian(geom: StewartGeometry, q: np.ndarray) -> np.ndarray:
    """J⁻¹ = ∂L/∂q (Eq. 3), shape (6, 6): row i = [u_iᵀ, ((R a_i) × u_i)ᵀ E(α, β, γ)].

    Columns are per [m] for x, y, z and per [rad] for roll, pitch, yaw; L̇ = J⁻¹ q̇.
    """
    q = np.asarray(q, dtype=float)
    a, b = _joints(geom)
    ra = a @ rotation_matrix(q[3], q[4], q[5]).T  # R a_i, (6, 3)
    legs = ra + q[:3] - b  # l_i
    u = legs / np.linalg.norm(legs, axis=1, keepdims=True)
    moment = _cross(ra, u)  # (R a_i) × u_i
    return np.hstack([u, moment @ euler_rate_matrix(q[3], q[4], q[5])])


def leg_velocities(geom: StewartGeometry, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
    """L̇ = J⁻¹(q) q̇, shape (6,) [m/s]; q̇ = [ẋ, ẏ, ż, α̇, β̇, γ̇] (m/s, rad/s)."""
    return inverse_jacobian(geom, q) @ np.asarray(qdot, dtype=float)


def jacobian_condition(geom: StewartGeometry, q: np.ndarray) -> float:
    """2-norm condition number of J⁻¹(q) (inf when singular)."""
    with np.errstate(divide='ignore', invalid='ignore'):
        c = float(np.linalg.cond(inverse_jacobian(geom, q)))
    return c if np.isfinite(c) else float('inf')


def joint_angles_deg(geom: StewartGeometry, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint cone angles [deg], each shape (6,).

    base: ∠(l_i, e_z) at the base joints (deck normal); top: ∠(l_i, R e_z) at the top joints
    (platform normal). 0° means the leg is along the normal.
    """
    q = np.asarray(q, dtype=float)
    rot = rotation_matrix(q[3], q[4], q[5])
    legs = _joints(geom)[0] @ rot.T + q[:3] - _joints(geom)[1]
    return _cone_angles(legs, np.linalg.norm(legs, axis=1), rot[:, 2])


def _cone_angles(
    legs: np.ndarray, n: np.ndarray, normal_top: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    cb = np.clip(legs[:, 2] / n, -1.0, 1.0)
    ct = np.clip(legs @ normal_top / n, -1.0, 1.0)
    return np.degrees(np.arccos(cb)), np.degrees(np.arccos(ct))


def is_reachable(
    geom: StewartGeometry, q: np.ndarray, cond_max: float | None = None
) -> Reachability:
    """Workspace check of pose q (deck frame).

    Reachable iff every leg satisfies leg_min_m <= L_i <= leg_max_m, every joint cone angle
    (base and top, see :func:`joint_angles_deg`) <= joint_angle_max_deg and, if ``cond_max`` is
    given, cond(J⁻¹(q)) <= cond_max (not near a singularity; checked only when the other limits
    hold, since the pose is unreachable anyway otherwise).
    """
    q = np.asarray(q, dtype=float)
    if q.shape != (6,):
        msg = f'pose must have shape (6,), got {q.shape}'
        raise KinematicsError(msg)
    nan6 = np.full(6, np.nan)
    if not np.all(np.isfinite(q)):
        return Reachability(False, (f'non_finite: pose {q.tolist()}',), nan6, nan6, nan6)
    rot = rotation_matrix(q[3], q[4], q[5])
    legs = _joints(geom)[0] @ rot.T + q[:3] - _joints(geom)[1]
    lengths = np.linalg.norm(legs, axis=1)
    base, top = _cone_angles(legs, lengths, rot[:, 2])
    reasons: list[str] = []
    bad = (
        (lengths < geom.leg_min_m)
        | (lengths > geom.leg_max_m)
        | (base > geom.joint_angle_max_deg)
        | (top > geom.joint_angle_max_deg)
    )
    for i in np.flatnonzero(bad):
        name = f'leg_{i + 1}'
        if lengths[i] < geom.leg_min_m:
            reasons.append(f'stroke: {name} {lengths[i]:.4f} m < leg_min_m {geom.leg_min_m} m')
        elif lengths[i] > geom.leg_max_m:
            reasons.append(f'stroke: {name} {lengths[i]:.4f} m > leg_max_m {geom.leg_max_m} m')
        if base[i] > geom.joint_angle_max_deg:
            reasons.append(
                f'joint_angle: {name} base {base[i]:.2f} deg > {geom.joint_angle_max_deg} deg'
            )
        if top[i] > geom.joint_angle_max_deg:
            reasons.append(
                f'joint_angle: {name} top {top[i]:.2f} deg > {geom.joint_angle_max_deg} deg'
            )
    cond = float('nan')
    if cond_max is not None and not reasons:  # only meaningful (and needed) inside the limits
        cond = jacobian_condition(geom, q)
        if cond > cond_max:
            reasons.append(f'singular: cond(J^-1) {cond:.3g} > {cond_max:.3g}')
    return Reachability(not reasons, tuple(reasons), lengths, base, top, cond)


def forward_kinematics(
    geom: StewartGeometry,
    lengths: np.ndarray,
    q0: np.ndarray,
    tol: float = 1e-12,
    max_iter: int = 50,
    cond_max: float = COND_MAX_DEFAULT,
) -> FkResult:
    """Pose q with IK(q) = ``lengths`` by Newton iteration warm-started from ``q0``.

    Iteration: f(q) = IK(q) - L,  Δq = (J⁻¹(q))⁻¹ f(q),  q ← q - λ Δq, with λ halved (up to 30
    times) while the max-norm residual does not decrease (damped Newton; λ = 1 near the solution,
    so convergence is quadratic from a warm start).

    Args:
        geom: platform geometry.
        lengths: measured leg lengths L_i [m], shape (6,).
        q0: initial guess (previous pose) [m, rad], shape (6,).
        tol: convergence threshold on max_i |f_i| [m]. 1e-12 m is ~10³ × the rounding noise of
            IK at L ≈ 3 m, so it is always attainable away from singularities.
        max_iter: maximum Newton updates.
        cond_max: cond(J⁻¹) above which the configuration is reported singular.

    Returns:
        FkResult; ``converged`` False and ``q`` NaN when no solution within ``tol`` was found in
        ``max_iter`` updates ('not_converged') or cond(J⁻¹) exceeded ``cond_max`` ('singular').

    Raises:
        KinematicsError: wrong shapes or non-finite ``lengths``/``q0``.
    """
    lengths = np.asarray(lengths, dtype=float)
    q = np.array(q0, dtype=float)
    if lengths.shape != (6,) or q.shape != (6,):
        msg = f'lengths and q0 must have shape (6,), got {lengths.shape} and {q.shape}'
        raise KinematicsError(msg)
    if not (np.all(np.isfinite(lengths)) and np.all(np.isfinite(q))):
        msg = f'non-finite FK input: lengths={lengths.tolist()} q0={q.tolist()}'
        raise KinematicsError(msg)
    nan6 = np.full(6, np.nan)
    f = inverse_kinematics(geom, q) - lengths
    res = float(np.max(np.abs(f)))
    cond = float('inf')
    for it in range(max_iter + 1):
        jinv = inverse_jacobian(geom, q)
        with np.errstate(divide='ignore', invalid='ignore'):
            cond = float(np.linalg.cond(jinv))
        if not np.isfinite(cond) or cond > cond_max:
            return FkResult(
                nan6, it, False, cond if np.isfinite(cond) else float('inf'), res, 'singular'
            )
        if res <= tol:
            q[3:] = wrap_angle(q[3:])
            return FkResult(q, it, True, cond, res, '')
        if it == max_iter:
            break
        dq = np.linalg.solve(jinv, f)
        step = 1.0
        for _ in range(30):
            q_new = q - step * dq
            f_new = inverse_kinematics(geom, q_new) - lengths
            res_new = float(np.max(np.abs(f_new)))
            if res_new < res:
                break
            step *= 0.5
        else:  # no descent along the Newton direction: stagnation at a local minimum / rounding
            return FkResult(nan6, it, False, cond, res, 'not_converged')
        q, f, res = q_new, f_new, res_new
    return FkResult(nan6, max_iter, False, cond, res, 'not_converged')
