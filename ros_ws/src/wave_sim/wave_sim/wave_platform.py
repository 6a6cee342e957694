"""Reference generator of the paper's 3-DOF RRP wave platform (Table 1 limits).

The serial wave platform (heave prismatic, then pitch and roll revolute) reproduces the deck
motion [heave_m, roll_rad, pitch_rad]. Each step the target is clipped to the position limits
(|heave| ≤ heave_max_m, |roll|, |pitch| ≤ angle_max_deg), then the change from the previous
reference is rate limited (|Δheave| ≤ heave_speed_max_mps·dt, |Δangle| ≤ angle_rate_max_dps·dt).
Every clip is counted per DOF and step (roll and pitch both add to the ``angle_*`` counters), so
a motion beyond the platform is a diagnostic, never silent. The rate-limited reference stays
inside the position box because the box is convex and both ends of the step lie in it.

:meth:`WavePlatformReference.run` steps through a whole array of targets with the same
arithmetic as :meth:`~WavePlatformReference.step` (which is ``run`` of one row): the simulator
steps it once per physics step, the oracle predictor (simulation only) runs a replica ahead of it
to read the deck the platform will realise. :class:`HeaveStep` is the target of the step
scenario (the paper's Fig. 10).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from wavecomp_common.config import ConfigError, param, validate

CLIP_KINDS = ('heave_position', 'angle_position', 'heave_speed', 'angle_rate')


class WavePlatformError(ConfigError):
    """Invalid wave platform limits, time step or state."""


@dataclass(frozen=True)
class WavePlatformLimits:
    """Motion limits of the 3-DOF wave platform (paper Table 1)."""

    heave_max_m: float = param(1.5, 0.01, 10.0, 'm', 'vertical travel ± about the neutral height')
    angle_max_deg: float = param(20.0, 0.1, 60.0, 'deg', 'pitch and roll travel ±')
    heave_speed_max_mps: float = param(0.5, 0.01, 10.0, 'm/s', 'moving (heave) speed limit')
    angle_rate_max_dps: float = param(20.0, 0.1, 360.0, 'deg/s', 'rotary (pitch/roll) speed limit')
    wave_height_max_m: float = param(
        2.5, 0.01, 20.0, 'm', 'largest wave height the platform is rated for'
    )

    def __post_init__(self) -> None:
        try:
            validate(self)
        except ConfigError as exc:
            raise WavePlatformError(str(exc)) from None

    def admits_wave_height(self, height_m: float) -> bool:
        """True if a sea of (significant) wave height ``height_m`` [m] is within the rating."""
        return height_m <= self.wave_height_max_m


class WavePlatformReference:
    """Clips and rate-limits the deck-motion target of the wave platform, counting every clip.

    Args:
        limits: the platform limits.
        dt_s: reference step [s].
    """

    def __init__(self, limits: WavePlatformLimits, dt_s: float) -> None:
        if not (dt_s > 0.0 and math.isfinite(dt_s)):
            msg = f'dt_s: {dt_s!r} must be a finite number > 0 s'
            raise WavePlatformError(msg)
        self.limits, self.dt_s = limits, float(dt_s)
        a = math.radians(limits.angle_max_deg)
        self._pos_max = np.array([limits.heave_max_m, a, a])
        r = math.radians(limits.angle_rate_max_dps) * self.dt_s
        self._step_max = np.array([limits.heave_speed_max_mps * self.dt_s, r, r])
        self.counts: dict[str, int] = {}
        self.saturated = False
        self.reset()

    def reset(self, hrp: ArrayLike | None = None) -> None:
        """Restart at ``hrp`` (default 0) and zero the counters.

        A start pose beyond the position limits is clipped into them and counted (so the counters
        start at the number of DOF clipped, and ``saturated`` is True).
        """
        x = np.zeros(3) if hrp is None else np.asarray(hrp, dtype=float).reshape(3)
        if not np.all(np.isfinite(x)):
            msg = f'reset hrp must be finite, got {x.tolist()}'
            raise WavePlatformError(msg)
        clip = np.abs(x) > self._pos_max
        self._hrp = np.clip(x, -self._pos_max, self._pos_max)
        self.counts = dict.fromkeys(CLIP_KINDS, 0)
        self.counts['heave_position'] = int(clip[0])
        self.counts['angle_position'] = int(clip[1]) + int(clip[2])
        self.saturated = bool(clip.any())

    @property
    def hrp(self) -> np.ndarray:
        """Current reference [heave_m, roll_rad, pitch_rad] (copy)."""
        return self._hrp.copy()

    def step(self, target_hrp: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Advance one dt_s toward ``target_hrp`` (3,) [m, rad, rad].

        Returns:
            (hrp (3,) [m, rad, rad], hrp_vel (3,) [m/s, rad/s, rad/s]) of the limited reference.
        """
        target = np.asarray(target_hrp, dtype=float).reshape(3)
        hrp, vel = self.run(target[None, :])
        return hrp[0], vel[0]

    def run(self, targets_hrp: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Advance len(targets) steps of dt_s, toward each row of ``targets_hrp`` (n, 3) in turn.

        Per step n and DOF: g = clip(target_n, ±pos_max), x_n = x_{n−1} + clip(g − x_{n−1}, ±rate·dt_s).
        The same arithmetic as n calls of :meth:`step` (IEEE double throughout, so bit for bit),
        the counters included; ``saturated`` says whether the *last* step clipped.

        Returns:
            (hrp (n, 3) [m, rad, rad], hrp_vel (n, 3) [m/s, rad/s, rad/s]) after each step.
        """
        target = np.asarray(targets_hrp, dtype=float).reshape(-1, 3)
        if not np.all(np.isfinite(target)):
            bad = target[~np.all(np.isfinite(target), axis=1)][0]
            msg = f'target_hrp must be finite, got {bad.tolist()}'
            raise WavePlatformError(msg)
        pos_clip = np.abs(target) > self._pos_max
        goal = np.clip(target, -self._pos_max, self._pos_max).tolist()
        s0, s1, s2 = self._step_max.tolist()
        x0, x1, x2 = self._hrp.tolist()
        xs: list[list[float]] = []
        ds: list[list[float]] = []
        n_rate = [0, 0, 0]
        last_rate = False
        for g0, g1, g2 in goal:  # scalar floats: ~1 us per step (numpy: ~40)
            d0, d1, d2 = g0 - x0, g1 - x1, g2 - x2
            c0, c1, c2 = abs(d0) > s0, abs(d1) > s1, abs(d2) > s2
            if c0:
                d0 = min(max(d0, -s0), s0)
                n_rate[0] += 1
            if c1:
                d1 = min(max(d1, -s1), s1)
                n_rate[1] += 1
            if c2:
                d2 = min(max(d2, -s2), s2)
                n_rate[2] += 1
            last_rate = c0 or c1 or c2
            x0, x1, x2 = x0 + d0, x1 + d1, x2 + d2
            xs.append([x0, x1, x2])
            ds.append([d0, d1, d2])
        out = np.array(xs, dtype=float).reshape(-1, 3)
        vel = np.array(ds, dtype=float).reshape(-1, 3) / self.dt_s
        self.counts['heave_position'] += int(pos_clip[:, 0].sum())
        self.counts['angle_position'] += int(pos_clip[:, 1:].sum())
        self.counts['heave_speed'] += n_rate[0]
        self.counts['angle_rate'] += n_rate[1] + n_rate[2]
        if xs:
            self.saturated = bool(pos_clip[-1].any() or last_rate)
            self._hrp = out[-1].copy()
        return out, vel


class HeaveStep:
    """Deck target of the step scenario (the paper's Fig. 10): heave ``height_m`` from ``time_s`` on.

    motion(t) = [height_m · 1(t ≥ time_s), 0, 0] [m, rad, rad]; the wave platform's limits turn
    it into a ramp at ``heave_speed_max_mps``.
    """

    def __init__(self, height_m: float, time_s: float) -> None:
        if not (math.isfinite(height_m) and math.isfinite(time_s)):
            msg = f'HeaveStep: height_m {height_m!r} and time_s {time_s!r} must be finite'
            raise WavePlatformError(msg)
        self.height_m, self.time_s = float(height_m), float(time_s)

    def motion(self, t_s: ArrayLike) -> np.ndarray:
        """[heave_m, roll_rad, pitch_rad] at t [s]: scalar → (3,), shape s → s + (3,)."""
        t = np.asarray(t_s, dtype=float)
        out = np.zeros(t.shape + (3,))
        out[..., 0] = np.where(t >= self.time_s, self.height_m, 0.0)
        return out
