"""Landing window: the fraction of time a surface (ship deck or landing pad) is inside landing limits.

A UAV may land when the surface it lands on is still enough. A sample at time t is *inside* when

    |roll(t)| ≤ roll_deg,   |pitch(t)| ≤ pitch_deg,   |ż(t)| ≤ heave_rate_mps          (L1)

with the defaults roll 2.5°, pitch 1.5°, heave velocity 1.0 m/s: the helicopter-operations
criteria of NATO STANAG 4154 ("Common procedures for seakeeping in the ship design process").
The standard states them as statistics of a sea state (the literature quotes them as RMS
values); here they are applied sample by sample, as instantaneous thresholds, which is what a
landing window (a quiescent period) needs, hence "STANAG 4154-style". Roll and pitch are the world
(REP-103) angles of the surface, ż the vertical velocity of its reference point (deck frame
origin, or pad centre), estimated from the recorded pose by :func:`numpy.gradient`: second-order
central differences inside the record ((z_{i+1} − z_{i−1})/(2Δt) for uniform steps, numpy's
second-order weighted form for non-uniform ones), first-order one-sided differences at the two
end samples.

Time weights. Sample i stands for the time cell between the midpoints to its neighbours,
w_i = (t_{i+1} − t_{i−1})/2 (half cells at the ends), so ``fraction = Σ w_i·inside_i / Σ w_i``
is the fraction of *time*, independent of irregular sampling.

Quiescent windows. A window is a maximal run of consecutive inside samples; its duration is the
sum of its cells. With ``min_quiescent_s = T > 0`` only windows lasting at least T count (a UAV
needs T seconds of quiescence to descend and lash down); the default T = 0 counts every inside
sample, i.e. the plain fraction of time inside (L1). Windows cut by the start or the end of the
record are counted with their observed duration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from wavecomp_common.config import ConfigError, param, validate

#: where the default limits come from (shown in reports and docs/experiments.md)
LIMITS_SOURCE = (
    'STANAG 4154-style helicopter-operation deck limits (roll 2.5 deg, pitch 1.5 deg, '
    'vertical velocity 1.0 m/s; sea-state statistics in the standard, applied here '
    'per sample)'
)


class LandingError(ConfigError):
    """Invalid landing limits or time series."""


@dataclass(frozen=True)
class LandingLimits:
    """Limits of a landable surface (inclusive) and the minimum quiescent window."""

    roll_deg: float = param(2.5, 0.0, 90.0, 'deg', 'largest |roll| of the surface')
    pitch_deg: float = param(1.5, 0.0, 90.0, 'deg', 'largest |pitch| of the surface')
    heave_rate_mps: float = param(
        1.0, 0.0, 20.0, 'm/s', 'largest |vertical velocity| of the surface'
    )
    min_quiescent_s: float = param(
        0.0,
        0.0,
        3600.0,
        's',
        'a window counts only if the limits hold this long (0 = every sample)',
    )

    def __post_init__(self) -> None:
        try:
            validate(self)
        except ConfigError as exc:
            raise LandingError(str(exc)) from None


class LandingWindow(NamedTuple):
    """Landing-window statistics of one surface over one record (durations in s, fractions 0..1).

    Attributes:
        fraction: time inside all limits, in windows of at least ``min_quiescent_s``, / total.
        fraction_roll, fraction_pitch, fraction_heave_rate: time inside each limit alone / total.
        total_s: duration of the record Σ w_i.
        time_inside_s: ``fraction · total_s``.
        n_windows: number of counted windows.
        longest_s: longest counted window (0 if none).
        mean_window_s: mean duration of the counted windows (0 if none).
    """

    fraction: float
    fraction_roll: float
    fraction_pitch: float
    fraction_heave_rate: float
    total_s: float
    time_inside_s: float
    n_windows: int
    longest_s: float
    mean_window_s: float

    def as_dict(self, percent: bool = True) -> dict[str, float | int]:
        """Plain dict; fractions as % if ``percent``."""
        k = 100.0 if percent else 1.0
        suffix = '_pct' if percent else ''
        return {
            f'inside{suffix}': k * self.fraction,
            f'roll{suffix}': k * self.fraction_roll,
            f'pitch{suffix}': k * self.fraction_pitch,
            f'heave_rate{suffix}': k * self.fraction_heave_rate,
            'total_s': self.total_s,
            'time_inside_s': self.time_inside_s,
            'n_windows': self.n_windows,
            'longest_s': self.longest_s,
            'mean_window_s': self.mean_window_s,
        }


def _times(t: ArrayLike) -> np.ndarray:
    tt = np.asarray(t, dtype=float)
    if tt.ndim != 1 or tt.size < 2:
        msg = f'times must be 1-D with at least 2 samples, got shape {tt.shape}'
        raise LandingError(msg)
    if not np.all(np.isfinite(tt)):
        raise LandingError('times must be finite')
    if np.any(np.diff(tt) <= 0.0):
        i = int(np.flatnonzero(np.diff(tt) <= 0.0)[0])
        msg = f'times must be strictly increasing (t[{i}] = {tt[i]} s, t[{i + 1}] = {tt[i + 1]} s)'
        raise LandingError(msg)
    return tt


def time_weights(t: ArrayLike) -> np.ndarray:
    """Time cell of each sample [s]: w_i = (t_{i+1} − t_{i−1})/2, half cells at the ends; Σ w = t_n − t_0."""
    tt = _times(t)
    mid = 0.5 * (tt[1:] + tt[:-1])
    edges = np.concatenate([[tt[0]], mid, [tt[-1]]])
    return np.diff(edges)


def heave_rate(t: ArrayLike, z: ArrayLike) -> np.ndarray:
    """Vertical velocity ż [m/s] of heave z [m] at times t [s] (``numpy.gradient``, see module doc)."""
    tt = _times(t)
    zz = np.asarray(z, dtype=float)
    if zz.shape != tt.shape:
        msg = f'heave must have the shape of the times {tt.shape}, got {zz.shape}'
        raise LandingError(msg)
    return np.gradient(zz, tt)


def inside_limits(
    roll_rad: ArrayLike, pitch_rad: ArrayLike, heave_rate_mps: ArrayLike, limits: LandingLimits
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-sample flags (roll ok, pitch ok, heave rate ok) of (L1), each a bool array."""
    r = np.abs(np.asarray(roll_rad, dtype=float)) <= math.radians(limits.roll_deg)
    p = np.abs(np.asarray(pitch_rad, dtype=float)) <= math.radians(limits.pitch_deg)
    v = np.abs(np.asarray(heave_rate_mps, dtype=float)) <= limits.heave_rate_mps
    return r, p, v


def windows(flags: ArrayLike, weights: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Maximal runs of True in ``flags``: start index, end index (exclusive) and duration Σ w [s]."""
    f = np.asarray(flags, dtype=bool)
    w = np.asarray(weights, dtype=float)
    d = np.diff(np.concatenate([[0], f.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    csum = np.concatenate([[0.0], np.cumsum(w)])
    return starts, ends, csum[ends] - csum[starts]


def quiescent_mask(flags: ArrayLike, weights: ArrayLike, min_duration_s: float) -> np.ndarray:
    """``flags`` with the runs shorter than ``min_duration_s`` cleared (bool array)."""
    f = np.asarray(flags, dtype=bool)
    if min_duration_s <= 0.0:
        return f.copy()
    out = np.zeros_like(f)
    for s, e, dur in zip(*windows(f, weights)):
        if dur >= min_duration_s * (1.0 - 1e-12):
            out[s:e] = True
    return out


def landing_window(
    t: ArrayLike,
    z: ArrayLike,
    roll_rad: ArrayLike,
    pitch_rad: ArrayLike,
    limits: LandingLimits | None = None,
) -> LandingWindow:
    """Landing-window statistics of a surface from its recorded heave, roll and pitch.

    Args:
        t: sample times [s], strictly increasing, shape (n,), n ≥ 2.
        z: heave (world z) [m] of the surface reference point, shape (n,); ż by ``numpy.gradient``.
        roll_rad, pitch_rad: world roll and pitch [rad], shape (n,).
        limits: the landing limits (default :class:`LandingLimits`).
    """
    limits = limits or LandingLimits()
    tt = _times(t)
    arrays = [np.asarray(a, dtype=float) for a in (z, roll_rad, pitch_rad)]
    for name, a in zip(('z', 'roll_rad', 'pitch_rad'), arrays):
        if a.shape != tt.shape:
            msg = f'{name} must have the shape of the times {tt.shape}, got {a.shape}'
            raise LandingError(msg)
    w = time_weights(tt)
    r, p, v = inside_limits(arrays[1], arrays[2], heave_rate(tt, arrays[0]), limits)
    return window_stats(r, p, v, w, limits.min_quiescent_s)


def window_stats(
    roll_ok: np.ndarray,
    pitch_ok: np.ndarray,
    rate_ok: np.ndarray,
    weights: np.ndarray,
    min_quiescent_s: float = 0.0,
) -> LandingWindow:
    """:class:`LandingWindow` of per-sample flags with time weights [s] (see module doc)."""
    w = np.asarray(weights, dtype=float)
    total = float(w.sum())
    ok = quiescent_mask(roll_ok & pitch_ok & rate_ok, w, min_quiescent_s)
    _s, _e, dur = windows(ok, w)
    inside = float(w[ok].sum())

    def frac(x: np.ndarray) -> float:
        return float(w[x].sum()) / total if total > 0 else float('nan')

    return LandingWindow(
        fraction=inside / total if total > 0 else float('nan'),
        fraction_roll=frac(roll_ok),
        fraction_pitch=frac(pitch_ok),
        fraction_heave_rate=frac(rate_ok),
        total_s=total,
        time_inside_s=inside,
        n_windows=int(dur.size),
        longest_s=float(dur.max()) if dur.size else 0.0,
        mean_window_s=float(dur.mean()) if dur.size else 0.0,
    )


def pose_landing_window(
    t: ArrayLike,
    pose: ArrayLike,
    limits: LandingLimits | None = None,
    t_start: float | None = None,
    z_ref: float = 0.0,
) -> LandingWindow:
    """:func:`landing_window` of a recorded pose series ``pose`` (n, 6) [x, y, z, roll, pitch, yaw].

    ``t_start`` drops the samples before it (the warm-up); ``z_ref`` is subtracted from z (it does
    not change ż; kept so callers can pass the pad set-point for symmetry with the heave RMS).
    """
    tt = np.asarray(t, dtype=float)
    q = np.asarray(pose, dtype=float)
    if q.ndim != 2 or q.shape[1] < 5 or q.shape[0] != tt.shape[0]:
        msg = f'pose must be (n, 6) with n = len(t) = {tt.shape[0]}, got {q.shape}'
        raise LandingError(msg)
    keep = tt >= t_start if t_start is not None else np.ones(tt.shape, dtype=bool)
    return landing_window(tt[keep], q[keep, 2] - z_ref, q[keep, 3], q[keep, 4], limits)
