"""Wave-compensation law and leg limits of the Stewart platform, pure numpy.

Compensation law. The predicted deck pose d = [x, y, z, α, β, γ] (world, at t + τ) defines
T_world_deck; the landing pad's world set-point is T_world_pad = (0, 0, pad_height_m), level,
yaw 0 (``yaw_hold``) or the deck's yaw. The platform pose in the deck frame that keeps the pad
there is

    T_deck_platform = T_world_deck⁻¹ · T_world_pad,
    i.e.  R_dp = R_dᵀ R_p,   t_dp = R_dᵀ (p_pad - p_deck),                           (C1)

then q = [t_dp, rpy(R_dp)], leg lengths L* = IK(q) (Eq. 1-2) and feed-forward velocities
L̇* = J⁻¹(q) q̇ (Eq. 3). With the deck twist (ṗ_d, ω_d = E(α, β, γ)[α̇ β̇ γ̇]ᵀ, world frame) and
the pad set-point rate ω_p = ψ̇_p e_z:

    ṫ_dp = R_dᵀ ((p_pad - p_deck) × ω_d - ṗ_d),   ω_rel = R_dᵀ (ω_p - ω_d),
    [α̇ β̇ γ̇]_q = E(q)⁻¹ ω_rel.                                                     (C2)

Lead time τ = actuator_delay_s + actuator_lag_s + sensor_delay_s + filter_delay_s: the delays of
the chain plus the first-order actuator lag (whose group delay at wave frequencies ω ≪ 1/T is
≈ T). The orchestrator passes the graph's real values.

Projection. An unreachable q (stroke, joint cone angle or near-singular, see
:func:`stewart_controller.kinematics.is_reachable`) is replaced by
q(λ) = q_n + λ (q - q_n) with the largest λ ∈ [0, 1] found reachable by bisection (q_n = the
neutral pose, reachable by construction of the geometry). Every DOF keeps the same fraction λ of
its correction, so the pad's residual motion is (1 - λ) × the demanded correction with no
cross-coupling between DOFs; the cost is fixed (``projection_iterations`` workspace checks) and
deterministic, and only verified-reachable λ are ever returned.

Leg limits (per leg, relative to the previous *command*, control period dt). Let s_k =
(L_k - L_{k-1}) / dt. Every output satisfies

    leg_min_m ≤ L_k ≤ leg_max_m,   |s_k| ≤ v_max,   |s_k - s_{k-1}| ≤ a_max dt,
    |V_k| ≤ v_max,   |V_k - V_{k-1}| ≤ a_max dt,   |V_k - s_k| ≤ a_max dt,            (C3)

(V = the published velocity; the last line makes it consistent with the position step). A stroke
end is only approached at a speed that can still be braked at a_max before the end stop:
G(s) = dt Σ_{j≥0} max(s - j a_max dt, 0) ≤ remaining stroke, G = the discrete braking distance.
This keeps the state inside a set from which braking is always feasible, so the intersection of
all bounds in (C3) is never empty. The same braking curve, relative to a target moving at its
feed-forward speed, lets large steps approach the target without overshoot. Internally the
speed and acceleration limits are reduced by 1e-9 (relative) so that rounding in any observer's
finite differences cannot show a violation of the exact limits.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from stewart_controller.geometry import StewartGeometry
from stewart_controller.kinematics import (
    euler_rate_matrix,
    inverse_jacobian,
    inverse_kinematics,
    is_reachable,
    pose_from_matrix,
    pose_matrix,
    rotation_matrix,
    wrap_angle,
)
from wavecomp_common.config import ConfigError, param, validate

#: Relative safety margin on the speed/acceleration limits used internally (see module doc).
LIMIT_MARGIN = 1e-9

#: Limit kinds reported in ``LegCommand.limited`` and counted as ``limit_<kind>``.
LIMIT_KINDS = ('stroke', 'speed', 'accel', 'stroke_braking', 'velocity', 'infeasible')


@dataclass(frozen=True)
class ControllerConfig:
    """Compensation-law settings (SI units). Validated on construction."""

    pad_height_m: float = param(
        2.2,
        0.5,
        10.0,
        'm',
        'world set-point of the pad centre above calm deck height '
        '(default = the default geometry neutral_height_m)',
    )
    yaw_hold: bool = param(True, doc='hold the pad at world yaw 0 (else follow the deck yaw)')
    # Lead-time parts. Defaults = wave_sim's defaults (actuator delay_s 0.15, lag_s 0.05, sensor
    # delay_s 0.01); the orchestrator passes the run's actual values.
    actuator_delay_s: float = param(
        0.15, 0.0, 2.0, 's', 'actuator transport delay (part of the lead time)'
    )
    actuator_lag_s: float = param(
        0.05, 0.0, 5.0, 's', 'actuator first-order lag time constant (part of the lead time)'
    )
    sensor_delay_s: float = param(
        0.01, 0.0, 2.0, 's', 'motion-sensor delay (part of the lead time)'
    )
    filter_delay_s: float = param(0.0, 0.0, 2.0, 's', 'filter group delay (part of the lead time)')
    stale_timeout_s: float = param(0.25, 0.001, 10.0, 's', 'input older/missing beyond this: hold')
    neutral_return_after_s: float = param(
        2.0, 0.0, 600.0, 's', 'continuous input loss after which the legs return to neutral'
    )
    neutral_return_speed_mps: float = param(
        0.1, 0.001, 10.0, 'm/s', 'leg speed of the neutral return'
    )
    velocity_feedforward: bool = param(
        True, doc='publish J^-1 q_dot velocities (else the position-step velocity)'
    )
    projection_iterations: int = param(
        20, 1, 60, '', 'bisection steps on the projection scale (resolution 2^-n)'
    )
    cond_max: float = param(
        1.0e3, 10.0, 1.0e12, '', 'cond(J^-1) above which a pose counts as near-singular'
    )

    def __post_init__(self) -> None:
        validate(self)

    @property
    def lead_time_s(self) -> float:
        """τ = actuator_delay_s + actuator_lag_s + sensor_delay_s + filter_delay_s [s]."""
        return (
            self.actuator_delay_s + self.actuator_lag_s + self.sensor_delay_s + self.filter_delay_s
        )


class LegCommand(NamedTuple):
    """One leg command.

    Attributes:
        lengths: leg lengths L_k [m], shape (6,), always within the limits (C3).
        velocities: leg velocities V_k [m/s], shape (6,), always within the limits (C3).
        projected: the target pose was unreachable and was projected this tick.
        limited: per limit kind (:data:`LIMIT_KINDS`), the number of legs it acted on this tick.
        mode: 'track', 'hold' or 'neutral_return'.
        q_target: target platform pose in the deck frame after projection [m, rad], shape (6,)
            (NaN in hold / neutral return).
    """

    lengths: np.ndarray
    velocities: np.ndarray
    projected: bool
    limited: dict[str, int]
    mode: str
    q_target: np.ndarray


class TrajectorySample(NamedTuple):
    """Pose and rate sampled from a predicted trajectory (see :func:`sample_trajectory`)."""

    pose: np.ndarray  # (6,) [m, rad]
    velocity: np.ndarray | None  # (6,) [m/s, rad/s] time derivative of the pose vector
    clamped: str  # '' | 'before_start' | 'after_end'


def pad_setpoint(cfg: ControllerConfig, deck_pose_world: np.ndarray) -> np.ndarray:
    """World pose of the pad set-point [0, 0, pad_height_m, 0, 0, ψ_p], ψ_p = 0 or the deck yaw."""
    yaw = 0.0 if cfg.yaw_hold else float(deck_pose_world[5])
    return np.array([0.0, 0.0, cfg.pad_height_m, 0.0, 0.0, yaw])


def platform_pose_in_deck(deck_pose_world: np.ndarray, pad_pose_world: np.ndarray) -> np.ndarray:
    """q of T_deck_platform = T_world_deck⁻¹ · T_world_pad (C1), shape (6,) [m, rad]."""
    d = np.asarray(deck_pose_world, dtype=float)
    p = np.asarray(pad_pose_world, dtype=float)
    rd = rotation_matrix(d[3], d[4], d[5])
    rp = rotation_matrix(p[3], p[4], p[5])
    t = np.eye(4)
    t[:3, :3] = rd.T @ rp
    t[:3, 3] = rd.T @ (p[:3] - d[:3])
    return pose_from_matrix(t)


def pad_pose_world(deck_pose_world: np.ndarray, q_platform_in_deck: np.ndarray) -> np.ndarray:
    """World pose of the pad, T_world_deck · T_deck_platform, shape (6,) [m, rad]."""
    return pose_from_matrix(pose_matrix(deck_pose_world) @ pose_matrix(q_platform_in_deck))


def pad_residual(
    deck_pose_world: np.ndarray, q_platform_in_deck: np.ndarray, cfg: ControllerConfig | None = None
) -> np.ndarray:
    """Pad pose error in the world, pad_pose_world - pad_setpoint, shape (6,) [m, rad].

    Angles are wrapped to [-π, π); roll/pitch entries are the pad's tilt (the set-point is level).
    """
    cfg = cfg or ControllerConfig()
    r = pad_pose_world(deck_pose_world, q_platform_in_deck) - pad_setpoint(cfg, deck_pose_world)
    r[3:] = wrap_angle(r[3:])
    return r


def platform_velocity_in_deck(
    deck_pose_world: np.ndarray,
    deck_rate: np.ndarray,
    pad_pose_world: np.ndarray,
    pad_yaw_rate: float,
    q_platform_in_deck: np.ndarray,
) -> np.ndarray:
    """q̇ of the compensating platform pose (C2), shape (6,) [m/s, rad/s].

    Args:
        deck_pose_world: d = [x, y, z, α, β, γ] [m, rad].
        deck_rate: ḋ, the time derivative of d [m/s, rad/s] (Euler-angle rates, not ω).
        pad_pose_world: the (fixed) pad set-point pose.
        pad_yaw_rate: ψ̇_p of the set-point [rad/s] (0 with yaw hold).
        q_platform_in_deck: q = (C1) of d, where E(q) is evaluated.
    """
    d = np.asarray(deck_pose_world, dtype=float)
    dd = np.asarray(deck_rate, dtype=float)
    rd = rotation_matrix(d[3], d[4], d[5])
    w_d = euler_rate_matrix(d[3], d[4], d[5]) @ dd[3:]
    w_p = np.array([0.0, 0.0, pad_yaw_rate])
    arm = np.asarray(pad_pose_world, dtype=float)[:3] - d[:3]
    tdot = rd.T @ (np.cross(arm, w_d) - dd[:3])
    w_rel = rd.T @ (w_p - w_d)
    q = np.asarray(q_platform_in_deck, dtype=float)
    rates = np.linalg.solve(euler_rate_matrix(q[3], q[4], q[5]), w_rel)
    return np.concatenate([tdot, rates])


def sample_trajectory(times_s: np.ndarray, poses: np.ndarray, t_s: float) -> TrajectorySample:
    """Pose at time ``t_s`` by linear interpolation of a predicted trajectory, with its rate.

    Angles (columns 3-5) are unwrapped first. The rate is the linear interpolation of the
    knot derivatives (second-order ``np.gradient`` on the possibly non-uniform stamps); with a
    single pose it is None. Outside [times[0], times[-1]] the end pose is used and ``clamped``
    says which end.

    Args:
        times_s: strictly increasing stamps, shape (N,) [s].
        poses: pose vectors [x, y, z, roll, pitch, yaw], shape (N, 6) [m, rad].
        t_s: query time [s].
    """
    times_s = np.asarray(times_s, dtype=float)
    poses = np.array(poses, dtype=float)
    if (
        poses.ndim != 2
        or poses.shape[1] != 6
        or times_s.shape != (poses.shape[0],)
        or len(times_s) == 0
    ):
        msg = f'need times (N,) and poses (N, 6) with N >= 1, got {times_s.shape} and {poses.shape}'
        raise ValueError(msg)
    clamped = 'before_start' if t_s < times_s[0] else 'after_end' if t_s > times_s[-1] else ''
    if len(times_s) == 1:
        return TrajectorySample(poses[0].copy(), None, clamped)
    poses[:, 3:] = np.unwrap(poses[:, 3:], axis=0)
    rates = np.gradient(poses, times_s, axis=0)
    pose = np.array([np.interp(t_s, times_s, poses[:, j]) for j in range(6)])
    vel = np.array([np.interp(t_s, times_s, rates[:, j]) for j in range(6)])
    return TrajectorySample(pose, vel, clamped)


def braking_speed(distance_m: np.ndarray, accel_mps2: float, dt_s: float) -> np.ndarray:
    """Largest step speed s ≥ 0 whose discrete braking distance G(s) ≤ ``distance_m``.

    G(s) = dt Σ_{j≥0} max(s - j a dt, 0) (this step plus braking at a per step) is piecewise
    linear in s with G(n a dt) = a dt² n(n+1)/2 for integer n; the inverse is exact:
    m = ⌊(√(1 + 8 d / (a dt²)) - 1) / 2⌋,  n = (d / (a dt²) + m(m+1)/2) / (m+1),  s = n a dt.
    """
    unit = accel_mps2 * dt_s * dt_s
    d = np.maximum(np.asarray(distance_m, dtype=float), 0.0) / unit
    m = np.floor((np.sqrt(1.0 + 8.0 * d) - 1.0) / 2.0)
    n = (d + 0.5 * m * (m + 1.0)) / (m + 1.0)
    return n * accel_mps2 * dt_s


def braking_distance(speed_mps: np.ndarray, accel_mps2: float, dt_s: float) -> np.ndarray:
    """G(|s|) = dt Σ_{j≥0} max(|s| - j a dt, 0) [m] (closed form of the sum)."""
    s = np.abs(np.asarray(speed_mps, dtype=float))
    step = accel_mps2 * dt_s
    m = np.floor(s / step)  # terms j = 0..m are positive (the j = m one may be 0)
    return dt_s * ((m + 1.0) * s - step * m * (m + 1.0) / 2.0)


class CompensationController:
    """Stateful compensation law with projection, leg limits, hold and neutral return.

    Call :meth:`command` once per control period dt_s with the predicted deck pose at t + τ,
    or :meth:`hold` when the input is stale/invalid. The limits (C3) are relative to the
    previous output of either method. The state starts at rest at the neutral leg lengths
    (the platform's power-up pose).

    Attributes:
        counts: cumulative counters: 'commands', 'holds', 'neutral_returns', 'projections',
            'invalid_input' and 'limit_<kind>' (ticks on which that limit acted).
    """

    def __init__(self, geom: StewartGeometry, cfg: ControllerConfig, dt_s: float) -> None:
        if not (np.isfinite(dt_s) and 0.0 < dt_s <= 1.0):
            msg = f'dt_s: {dt_s!r} is out of range; allowed (0, 1] s'
            raise ConfigError(msg)
        if cfg.neutral_return_speed_mps > geom.leg_speed_max_mps:
            msg = (
                f'controller.neutral_return_speed_mps: {cfg.neutral_return_speed_mps} exceeds '
                f'geometry.leg_speed_max_mps {geom.leg_speed_max_mps}; allowed '
                f'[0.001, {geom.leg_speed_max_mps}] m/s'
            )
            raise ConfigError(msg)
        self.geom = geom
        self.cfg = cfg
        self.dt_s = float(dt_s)
        self.neutral_lengths = inverse_kinematics(geom, geom.neutral_pose)
        calm = platform_pose_in_deck(np.zeros(6), pad_setpoint(cfg, np.zeros(6)))
        r = is_reachable(geom, calm, cfg.cond_max)
        if not r.ok:
            msg = (
                f'controller.pad_height_m: {cfg.pad_height_m} m is not reachable in calm sea '
                f'({"; ".join(r.reasons)}); allowed: a height whose pose is inside the workspace '
                f'(the geometry neutral height is {geom.neutral_height_m} m)'
            )
            raise ConfigError(msg)
        self._v = geom.leg_speed_max_mps * (1.0 - LIMIT_MARGIN)
        self._a = geom.leg_accel_max_mps2 * (1.0 - LIMIT_MARGIN)
        self._v_return = min(cfg.neutral_return_speed_mps, geom.leg_speed_max_mps) * (
            1.0 - LIMIT_MARGIN
        )
        self.counts: Counter[str] = Counter()
        self._lengths = self.neutral_lengths.copy()
        self._step_v = np.zeros(6)
        self._vel = np.zeros(6)
        self._q_prev: np.ndarray | None = None
        self._t_valid: float | None = None
        self._t_first: float | None = None

    # -- public API ---------------------------------------------------------------------------

    @property
    def lead_time_s(self) -> float:
        """τ [s], see :attr:`ControllerConfig.lead_time_s`."""
        return self.cfg.lead_time_s

    @property
    def last_lengths(self) -> np.ndarray:
        """Leg lengths of the last output [m], shape (6,) (neutral before the first)."""
        return self._lengths.copy()

    @property
    def last_velocities(self) -> np.ndarray:
        """Leg velocities of the last output [m/s], shape (6,)."""
        return self._vel.copy()

    @property
    def last_valid_t_s(self) -> float | None:
        """Time of the last valid :meth:`command` input [s] (None before the first)."""
        return self._t_valid

    def target_pose(self, deck_pose_world: np.ndarray) -> np.ndarray:
        """Platform pose in the deck frame that holds the pad at its set-point (C1), (6,)."""
        return platform_pose_in_deck(deck_pose_world, pad_setpoint(self.cfg, deck_pose_world))

    def pad_residual(
        self, deck_pose_world: np.ndarray, q_platform_in_deck: np.ndarray
    ) -> np.ndarray:
        """:func:`pad_residual` with this controller's set-point."""
        return pad_residual(deck_pose_world, q_platform_in_deck, self.cfg)

    def project(self, q: np.ndarray) -> tuple[np.ndarray, float]:
        """Reachable pose q_n + λ (q - q_n) with the largest λ found by bisection, and λ.

        Returns q itself and λ = 1 when q is reachable.
        """
        q = np.asarray(q, dtype=float)
        if is_reachable(self.geom, q, self.cfg.cond_max).ok:
            return q.copy(), 1.0
        qn = self.geom.neutral_pose
        dev = q - qn
        dev[3:] = wrap_angle(dev[3:])
        lo, hi = 0.0, 1.0  # lo: verified reachable, hi: not
        for _ in range(self.cfg.projection_iterations):
            mid = 0.5 * (lo + hi)
            if is_reachable(self.geom, qn + mid * dev, self.cfg.cond_max).ok:
                lo = mid
            else:
                hi = mid
        return qn + lo * dev, lo

    def command(
        self,
        t_s: float,
        deck_pose_at_t_plus_tau: np.ndarray,
        deck_velocity: np.ndarray | None = None,
    ) -> LegCommand:
        """Leg command that keeps the pad at its set-point for the predicted deck pose.

        Args:
            t_s: time of the tick [s] (the input stamp; the pose is the prediction at t + τ).
            deck_pose_at_t_plus_tau: d = [x, y, z, roll, pitch, yaw] in world [m, rad], (6,).
            deck_velocity: ḋ at t + τ [m/s, rad/s] (Euler-angle rates), (6,), or None: then q̇
                is the finite difference of successive target poses.

        Returns:
            LegCommand within the limits (C3). Non-finite input is counted ('invalid_input')
            and answered with :meth:`hold`.

        Raises:
            ValueError: wrong array shapes (a programming error, not a data error).
        """
        deck = np.asarray(deck_pose_at_t_plus_tau, dtype=float)
        vel = None if deck_velocity is None else np.asarray(deck_velocity, dtype=float)
        if deck.shape != (6,) or (vel is not None and vel.shape != (6,)):
            vshape = None if vel is None else vel.shape
            msg = f'deck pose and velocity must have shape (6,), got {deck.shape} and {vshape}'
            raise ValueError(msg)
        if self._t_first is None:
            self._t_first = t_s
        if not (np.all(np.isfinite(deck)) and (vel is None or np.all(np.isfinite(vel)))):
            self.counts['invalid_input'] += 1
            return self.hold(t_s)
        pad = pad_setpoint(self.cfg, deck)
        q = platform_pose_in_deck(deck, pad)
        q, lam = self.project(q)
        projected = lam < 1.0
        if projected:
            self.counts['projections'] += 1
        # E(q) is singular only at pitch ±90°, which the joint-cone limit (≤ 89°) excludes
        if vel is not None and not projected and abs(np.cos(q[4])) > 1e-6:
            pad_rate = 0.0 if self.cfg.yaw_hold else float(vel[5])
            qdot = platform_velocity_in_deck(deck, vel, pad, pad_rate, q)
        elif self._q_prev is not None:
            qdot = q - self._q_prev
            qdot[3:] = wrap_angle(qdot[3:])
            qdot /= self.dt_s
        else:
            qdot = np.zeros(6)
        target = inverse_kinematics(self.geom, q)
        v_ff = inverse_jacobian(self.geom, q) @ qdot
        lengths, vels, limited = self._limit(
            target, v_ff, self._v, v_ff if self.cfg.velocity_feedforward else None
        )
        self._q_prev = q
        self._t_valid = t_s
        self.counts['commands'] += 1
        return LegCommand(lengths, vels, projected, limited, 'track', q.copy())

    def hold(self, t_s: float) -> LegCommand:
        """Command for stale/invalid input.

        Holds the last command (braking at the acceleration limit if the legs were moving);
        once the input has been lost continuously for ``neutral_return_after_s`` (since the last
        valid :meth:`command`, or since the first call if there never was one), moves the legs
        to the neutral lengths at ≤ ``neutral_return_speed_mps``, approaching without overshoot.
        Always within the limits (C3).
        """
        if self._t_first is None:
            self._t_first = t_s
        since = self._t_valid if self._t_valid is not None else self._t_first
        self._q_prev = None  # no finite-difference rate across a gap
        zero = np.zeros(6)
        if t_s - since >= self.cfg.neutral_return_after_s:
            self.counts['neutral_returns'] += 1
            lengths, vels, limited = self._limit(self.neutral_lengths, zero, self._v_return, None)
            mode = 'neutral_return'
        else:
            self.counts['holds'] += 1
            lengths, vels, limited = self._limit(None, zero, self._v, None)
            mode = 'hold'
        return LegCommand(lengths, vels, False, limited, mode, np.full(6, np.nan))

    # -- limiter ------------------------------------------------------------------------------

    def _limit(
        self,
        target: np.ndarray | None,
        v_target: np.ndarray,
        v_cap: float,
        v_publish: np.ndarray | None,
    ) -> tuple[np.ndarray, np.ndarray, dict[str, int]]:
        """One limited step toward ``target`` (None: brake to rest); updates the state.

        Args:
            target: desired lengths (6,) or None (hold: stop as fast as a_max allows).
            v_target: the target's own velocity (6,) [m/s] (feed-forward).
            v_cap: speed of the approach (≤ v_max; the neutral-return speed).
            v_publish: velocity to publish (6,), or None to publish the position-step velocity.
        """
        g, dt, a, v = self.geom, self.dt_s, self._a, self._v
        lp, sp, vp = self._lengths, self._step_v, self._vel
        limited = dict.fromkeys(LIMIT_KINDS, 0)
        if target is None:
            s_des = np.zeros(6)
        else:
            tc = np.clip(target, g.leg_min_m, g.leg_max_m)
            limited['stroke'] = int(np.count_nonzero(tc != target))
            vt = np.clip(v_target, -v_cap, v_cap)
            e = tc - (lp + vt * dt)  # error against the target's own motion
            s_des = vt + np.sign(e) * np.minimum(np.abs(e) / dt, braking_speed(np.abs(e), a, dt))
            if v_cap < v:  # neutral return: a slower approach speed
                s_des = np.clip(s_des, -v_cap, v_cap)
        # Hard bounds on the step speed: acceleration, speed, braking before the end stops.
        acc_lo, acc_hi = sp - a * dt, sp + a * dt
        brk_lo = -braking_speed(lp - g.leg_min_m, a, dt)
        brk_hi = braking_speed(g.leg_max_m - lp, a, dt)
        s_lo = np.maximum.reduce([acc_lo, np.full(6, -v), brk_lo])
        s_hi = np.minimum.reduce([acc_hi, np.full(6, v), brk_hi])
        gap = s_lo - s_hi  # > 0 only by rounding on a braking curve
        infeasible = gap > 1e-12 * max(v, 1.0)
        low, high = s_des < s_lo, s_des > s_hi
        for mask, bounds in ((low, (acc_lo, -v, brk_lo)), (high, (-acc_hi, -v, -brk_hi))):
            if not np.any(mask):
                continue
            # the binding bound is the tightest one (largest lower / smallest upper bound)
            which = np.argmax(np.vstack([np.broadcast_to(b, (6,)) for b in bounds]), axis=0)
            for k, kind in enumerate(('accel', 'speed', 'stroke_braking')):
                limited[kind] += int(np.count_nonzero(mask & (which == k) & ~infeasible))
        s = np.where(gap > 0.0, 0.5 * (s_lo + s_hi), np.clip(s_des, s_lo, np.maximum(s_lo, s_hi)))
        if np.any(infeasible):  # unreachable by the invariant; keep a_max
            limited['infeasible'] = int(np.count_nonzero(infeasible))
            s = np.where(infeasible, np.clip(0.0, acc_lo, acc_hi), s)
        lengths = np.clip(lp + s * dt, g.leg_min_m, g.leg_max_m)
        s_act = (lengths - lp) / dt
        # Published velocity: feed-forward (or the step velocity), consistent with the step.
        v_des = s_act if v_publish is None else np.asarray(v_publish, dtype=float)
        v_lo = np.maximum(np.maximum(s_act, vp) - a * dt, -v)
        v_hi = np.minimum(np.minimum(s_act, vp) + a * dt, v)
        v_hi = np.maximum(v_hi, v_lo)  # non-empty by induction; guards rounding only
        vels = np.clip(v_des, v_lo, v_hi)
        limited['velocity'] = int(np.count_nonzero((v_des < v_lo) | (v_des > v_hi)))
        self._lengths, self._step_v, self._vel = lengths, s_act, vels
        for kind, n in limited.items():
            if n:
                self.counts[f'limit_{kind}'] += 1
        return lengths.copy(), vels.copy(), limited
