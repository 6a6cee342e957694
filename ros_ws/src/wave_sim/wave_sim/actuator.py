"""Leg actuator model: transport delay, first-order lag, then stroke/speed/acceleration limits.

Per leg, with step h = dt_s, delay d = ⌊delay_s/h + ½⌋ ticks and lag τ = lag_s:

1. Command hold: the latest command (p, v) [m, m/s] is extrapolated with its velocity for at
   most one command interval (first-order hold: a command given every m steps is followed as a
   ramp between commands; a missing command is then held), giving at step k the segment
   u(s) = u_k + u̇_k·s, s ∈ [0, h].
2. Transport delay: the segment of step k drives the lag at step k + d (FIFO of d segments,
   filled with the initial lengths at rest). A command given before step n therefore first
   moves the output at the end of step n + d, i.e. d·h after it was given: ``delay_s`` rounded
   to whole steps (:func:`applied_delay_s`; 0.15 s at 250 Hz physics is 38 steps = 0.152 s). The
   rounding is stated at start (wave_sim's log, the run's ``config.yaml`` and ``metrics.json``
   ``lead_time`` block), and the controller's lead time uses the applied value.
3. First-order lag τ ẋ + x = u(s), solved exactly over the step (ramp input):
       x(h) = u + u̇(h − τ) + (x₀ − u + u̇τ) e^{−h/τ},   ẋ(h) = u̇ − (x₀ − u + u̇τ) e^{−h/τ}/τ
   (τ = 0: x = u + u̇h). A step command reaches 1 − e^{−1} = 63.2% at τ after the delay.
4. Limits from :class:`StewartGeometry`, in this order, each counted per leg and step:
   'accel' |ẋ − ẋ_prev|/h ≤ leg_accel_max_mps2, 'speed' |ẋ| ≤ leg_speed_max_mps (on a clip the
   position follows the trapezoid x_prev + (ẋ_prev + ẋ)h/2), 'stroke' x ∈ [leg_min_m, leg_max_m]
   (at an end stop ẋ = 0). The limited state is the actuator's state for the next step.

Command screening (issue 20, :func:`command_violation`): before a command reaches this model,
wave_sim refuses one that no actuator could follow, so that an accepted command never leaves
the limits. For the command (L, V) [m, m/s] stamped t, against the last accepted (L₀, t₀):

    leg_min_m ≤ Lᵢ ≤ leg_max_m,   |Vᵢ| ≤ v_max (1 + ε),   |Lᵢ − L₀ᵢ| ≤ v_max (t − t₀)(1 + ε)

with ε = :data:`SPEED_TOLERANCE`. These are the quantities stewart_controller's limiter clamps
(C3 of :mod:`stewart_controller.compensation`): it clips lengths to the stroke with the same
doubles, so the stroke test is exact (no tolerance: an accepted command is never outside the
stroke); its step speed and published velocity stay 1e-9 (relative) inside v_max, and over
ticks the sim did not accept (missed or refused) its steps add up to at most v_max times the
stamp difference (triangle inequality), which is why the change is taken over t − t₀ and not
over one tick.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from stewart_controller.geometry import StewartGeometry
from wavecomp_common.config import ConfigError, param, validate

SATURATION_KINDS = ('stroke', 'speed', 'accel')

#: Relative tolerance ε of the speed tests of :func:`command_violation`. The controller keeps its
#: speeds 1e-9 inside the limit, but its control period (``control_dt_s`` = 1/rate) and the sim's
#: stamps (whole nanoseconds, round(1e9/rate) per tick) differ by up to 1e-9 relative at odd rates,
#: and the length difference of two ~3 m doubles carries ~1e-15 m of rounding; 1e-6 covers both
#: with room to spare and lets no command through that an actuator could not follow (1 µm/s at
#: 1 m/s).
SPEED_TOLERANCE = 1e-6


class ActuatorError(ConfigError):
    """Invalid actuator configuration, time step, state or command."""


@dataclass(frozen=True)
class ActuatorConfig:
    """Dynamics of the six leg actuators (limits come from StewartGeometry)."""

    delay_s: float = param(
        0.15,
        0.0,
        2.0,
        's',
        'transport delay of the leg servo chain (rounded to whole physics steps)',
    )
    lag_s: float = param(
        0.05, 0.0, 5.0, 's', 'first-order lag time constant of the leg servo (0 = none)'
    )

    def __post_init__(self) -> None:
        try:
            validate(self)
        except ConfigError as exc:
            raise ActuatorError(str(exc)) from None


def delay_steps(delay_s: float, dt_s: float) -> int:
    """Whole steps of the transport delay: d = ⌊delay_s/dt_s + ½⌋ (round half up)."""
    return int(math.floor(delay_s / dt_s + 0.5 + 1e-9))


def applied_delay_s(delay_s: float, dt_s: float) -> float:
    """The transport delay :class:`LegActuators` applies at step ``dt_s`` [s]: d·dt_s (:func:`delay_steps`)."""
    return delay_steps(delay_s, dt_s) * dt_s


def command_violation(
    geom: StewartGeometry,
    lengths: ArrayLike,
    velocities: ArrayLike,
    ref_lengths: ArrayLike,
    elapsed_s: float,
) -> str:
    """Why a leg command is outside the limits ('' = within them); see the module doc.

    Args:
        geom: stroke [leg_min_m, leg_max_m] and speed limit leg_speed_max_mps.
        lengths: commanded leg lengths L (6,) [m].
        velocities: commanded leg velocities V (6,) [m/s].
        ref_lengths: lengths L₀ (6,) [m] of the last accepted command.
        elapsed_s: t − t₀ [s], stamp of this command minus that of the last accepted one. At
            ``elapsed_s <= 0`` only a command with the same lengths passes the speed test.

    Returns:
        '' or one line naming the first violated limit, its leg and value.
    """
    p = np.asarray(lengths, dtype=float)
    v = np.asarray(velocities, dtype=float)
    p0 = np.asarray(ref_lengths, dtype=float)
    if (
        p.shape != (6,)
        or v.shape != (6,)
        or not (np.all(np.isfinite(p)) and np.all(np.isfinite(v)))
    ):
        return f'not 6 finite lengths and velocities: {p.tolist()}, {v.tolist()}'
    g = geom
    bad = np.flatnonzero((p < g.leg_min_m) | (p > g.leg_max_m))
    if bad.size:
        i = int(bad[0])
        return (
            f'leg_{i + 1} length {p[i]:.9g} m outside the stroke [{g.leg_min_m}, {g.leg_max_m}] m'
        )
    vmax = g.leg_speed_max_mps * (1.0 + SPEED_TOLERANCE)
    bad = np.flatnonzero(np.abs(v) > vmax)
    if bad.size:
        i = int(bad[0])
        return (
            f'leg_{i + 1} velocity {v[i]:.9g} m/s beyond the speed limit {g.leg_speed_max_mps} m/s'
        )
    step = np.abs(p - p0)
    bad = np.flatnonzero(step > vmax * max(float(elapsed_s), 0.0))
    if bad.size:
        i = int(bad[0])
        return (
            f'leg_{i + 1} moves {step[i]:.9g} m in {elapsed_s:.9g} s since the last accepted command: '
            f'beyond the speed limit {g.leg_speed_max_mps} m/s'
        )
    return ''


def _vec6(name: str, v: ArrayLike) -> np.ndarray:
    x = np.asarray(v, dtype=float)
    if x.shape != (6,) or not np.all(np.isfinite(x)):
        msg = f'{name} must be 6 finite numbers, got {np.asarray(v).tolist()!r}'
        raise ActuatorError(msg)
    return x.copy()


class LegActuators:
    """Six leg actuators stepped at a fixed dt_s (physics or control rate).

    Args:
        cfg: delay and lag.
        geom: Stewart geometry (stroke, speed and acceleration limits).
        dt_s: step [s].
        initial_lengths: (6,) leg lengths at rest [m], inside the stroke.

    Attributes:
        counts: {'stroke', 'speed', 'accel'} → number of leg-steps clipped by that limit.
        saturated: True if the last step clipped any leg.
    """

    def __init__(
        self, cfg: ActuatorConfig, geom: StewartGeometry, dt_s: float, initial_lengths: ArrayLike
    ) -> None:
        if not (dt_s > 0.0 and math.isfinite(dt_s)):
            msg = f'dt_s: {dt_s!r} must be a finite number > 0 s'
            raise ActuatorError(msg)
        self.cfg, self.geom, self.dt_s = cfg, geom, float(dt_s)
        self.delay_steps = delay_steps(cfg.delay_s, self.dt_s)
        tau = cfg.lag_s
        self._decay = math.exp(-self.dt_s / tau) if tau > 0.0 else 0.0
        self.counts: dict[str, int] = {}
        self.reset(initial_lengths)

    @property
    def effective_delay_s(self) -> float:
        """The delay actually applied, delay_steps·dt_s [s] (= :func:`applied_delay_s`)."""
        return applied_delay_s(self.cfg.delay_s, self.dt_s)

    def reset(self, lengths: ArrayLike) -> None:
        """Hold ``lengths`` (6,) [m] at rest: state, held command and delay line; zero the counters."""
        x = _vec6('lengths', lengths)
        g = self.geom
        if np.any(x < g.leg_min_m) or np.any(x > g.leg_max_m):
            msg = f'lengths {x.tolist()} outside the stroke [{g.leg_min_m}, {g.leg_max_m}] m'
            raise ActuatorError(msg)
        self._x, self._v = x, np.zeros(6)
        self._cmd_p, self._cmd_v = x.copy(), np.zeros(6)
        self._age = 0  # steps since the held command was given
        self._interval = 1  # steps between the last two commands (extrapolation horizon)
        self._since_last = 0  # steps since the previous command() call
        self._seen = False
        zero = np.zeros(6)
        self._fifo: deque[tuple[np.ndarray, np.ndarray]] = deque(
            [(x.copy(), zero)] * self.delay_steps
        )
        self.counts = dict.fromkeys(SATURATION_KINDS, 0)
        self.saturated = False

    @property
    def lengths(self) -> np.ndarray:
        """Current reference leg lengths (6,) [m]."""
        return self._x.copy()

    @property
    def velocities(self) -> np.ndarray:
        """Current reference leg velocities (6,) [m/s]."""
        return self._v.copy()

    def command(self, lengths: ArrayLike, velocities: ArrayLike) -> None:
        """Queue a new leg command: lengths (6,) [m] and velocities (6,) [m/s]; effective from the next step."""
        p, v = _vec6('lengths', lengths), _vec6('velocities', velocities)
        if self._seen:
            self._interval = max(1, self._since_last)
        self._seen = True
        self._since_last = 0
        self._cmd_p, self._cmd_v, self._age = p, v, 0

    def step(self) -> tuple[np.ndarray, np.ndarray]:
        """Advance one dt_s; return (ref_lengths (6,) [m], ref_velocities (6,) [m/s])."""
        h = self.dt_s
        # 1. first-order hold of the latest command, at most one command interval
        if self._age < self._interval:
            seg = (self._cmd_p + self._cmd_v * (self._age * h), self._cmd_v.copy())
        else:
            seg = (self._cmd_p + self._cmd_v * (self._interval * h), np.zeros(6))
        self._age += 1
        self._since_last += 1
        # 2. transport delay
        if self.delay_steps:
            self._fifo.append(seg)
            u, ud = self._fifo.popleft()
        else:
            u, ud = seg
        # 3. exact first-order lag over the step with a ramp input
        tau = self.cfg.lag_s
        x0, v0 = self._x, self._v
        if tau > 0.0:
            c = (x0 - u + ud * tau) * self._decay
            x = u + ud * (h - tau) + c
            v = ud - c / tau
        else:
            x, v = u + ud * h, ud.copy()
        # 4. limits
        g = self.geom
        amax, vmax = g.leg_accel_max_mps2 * h, g.leg_speed_max_mps
        acc = np.abs(v - v0) > amax
        v = np.where(acc, v0 + np.clip(v - v0, -amax, amax), v)
        spd = np.abs(v) > vmax
        v = np.clip(v, -vmax, vmax)
        clipped = acc | spd
        x = np.where(clipped, x0 + 0.5 * (v0 + v) * h, x)
        low, high = x < g.leg_min_m, x > g.leg_max_m
        stroke = low | high
        x = np.clip(x, g.leg_min_m, g.leg_max_m)
        v = np.where(stroke, 0.0, v)
        self.counts['accel'] += int(acc.sum())
        self.counts['speed'] += int(spd.sum())
        self.counts['stroke'] += int(stroke.sum())
        self.saturated = bool(acc.any() or spd.any() or stroke.any())
        self._x, self._v = x, v
        return x.copy(), v.copy()
