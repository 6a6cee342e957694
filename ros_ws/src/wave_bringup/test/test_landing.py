"""Landing-window metric on synthetic surface motions with closed-form answers.

Tolerances: a threshold crossing between two samples misplaces at most half a time cell, so a
signal with c crossings per period T sampled at Δt has |error| ≤ c·Δt/(2T) in the fraction;
each test states its bound from that.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from wave_bringup.landing import (
    LandingError,
    LandingLimits,
    heave_rate,
    landing_window,
    pose_landing_window,
    quiescent_mask,
    time_weights,
    windows,
)
from wavecomp_common.config import ConfigError, from_mapping

DEG = math.pi / 180.0


def _grid(periods: int, period_s: float, per_period: int) -> np.ndarray:
    return np.linspace(0.0, periods * period_s, periods * per_period + 1)


def test_sinusoidal_roll_fraction_is_two_over_pi_arcsin() -> None:
    """|A sin ωt| ≤ L for a fraction (2/π)·arcsin(L/A) of the time (4 crossings per period)."""
    period, n = 8.0, 2000
    t = _grid(20, period, n)
    lim = LandingLimits()
    for amp_deg in (2.6, 3.0, 5.0, 10.0, 40.0):
        roll = amp_deg * DEG * np.sin(2 * math.pi * t / period)
        w = landing_window(t, np.zeros_like(t), roll, np.zeros_like(t), lim)
        expected = 2.0 / math.pi * math.asin(lim.roll_deg / amp_deg)
        assert w.fraction == pytest.approx(expected, abs=4 / (2 * n))
        assert w.fraction_roll == pytest.approx(expected, abs=4 / (2 * n))
        assert w.fraction_pitch == 1.0 and w.fraction_heave_rate == 1.0
        assert w.total_s == pytest.approx(20 * period)
        assert w.time_inside_s == pytest.approx(w.fraction * w.total_s)


def test_irregular_sampling_gives_the_same_fraction() -> None:
    """Jittered sample times (seeded): the time weights keep the closed form (bound from max Δt)."""
    rng = np.random.default_rng(4154)
    period = 6.0
    steps = rng.uniform(0.002, 0.008, 40000)
    t = np.concatenate([[0.0], np.cumsum(steps)])
    periods = math.floor(t[-1] / period)
    t *= periods * period / t[-1]  # end on a whole period
    roll = 5.0 * DEG * np.sin(2 * math.pi * t / period)
    w = landing_window(t, np.zeros_like(t), roll, np.zeros_like(t))
    bound = 4 * periods * (np.diff(t).max() / 2) / t[-1]  # 4 crossings per period
    assert w.fraction == pytest.approx(1.0 / 3.0, abs=bound)
    assert w.total_s == pytest.approx(t[-1] - t[0])
    assert time_weights(t).sum() == pytest.approx(t[-1])


def test_small_motion_is_always_inside() -> None:
    t = _grid(5, 4.0, 200)
    roll = 2.5 * DEG * np.sin(2 * math.pi * t / 4.0)  # amplitude = the limit (inclusive)
    pitch = 1.0 * DEG * np.cos(2 * math.pi * t / 3.0)
    z = 0.1 * np.sin(2 * math.pi * t / 4.0)  # |ż| ≤ 0.16 m/s
    w = landing_window(t, z, roll, pitch)
    assert w.fraction == 1.0 and w.n_windows == 1
    assert w.longest_s == pytest.approx(20.0) and w.mean_window_s == pytest.approx(20.0)


def test_square_wave_duty_cycle() -> None:
    """Pitch 3° for 30 % of each 10 s period, 1° otherwise: inside 70 % (2 crossings per period)."""
    period, n = 10.0, 1000
    t = _grid(12, period, n)
    phase = (t % period) / period
    pitch = np.where(phase < 0.3, 3.0, 1.0) * DEG
    w = landing_window(t, np.zeros_like(t), np.zeros_like(t), pitch)
    assert w.fraction == pytest.approx(0.7, abs=2 / (2 * n) + 1e-12)
    assert w.n_windows == 12
    assert w.mean_window_s == pytest.approx(7.0, abs=period / n)


def test_heave_velocity_by_central_differences() -> None:
    """z = a sin ωt: ż = aω cos ωt; |ż| ≤ V for (2/π)·arcsin(V/(aω)) of the time."""
    a, omega, n = 2.0, 1.0, 4000
    period = 2 * math.pi / omega
    t = _grid(10, period, n)
    z = a * np.sin(omega * t)
    v = heave_rate(t, z)
    dt = t[1] - t[0]
    # central differences: relative error (ωΔt)²/6 inside, O(ωΔt) at the two end samples
    assert (
        np.max(np.abs(v[1:-1] - a * omega * np.cos(omega * t[1:-1])))
        < a * omega * (omega * dt) ** 2 / 6 * 1.01
    )
    w = landing_window(t, z, np.zeros_like(t), np.zeros_like(t), LandingLimits(heave_rate_mps=1.0))
    assert w.fraction == pytest.approx(2 / math.pi * math.asin(1.0 / (a * omega)), abs=4 / (2 * n))
    assert w.fraction_heave_rate == w.fraction


def test_roll_and_pitch_in_quadrature() -> None:
    """roll = A sin θ, pitch = B cos θ: inside iff |sin θ| ≤ a and |cos θ| ≤ b (a = L_r/A, b = L_p/B);
    over a period that is the fraction (2/π)·max(0, arcsin a − arccos b) (8 crossings per period)."""
    period, n = 5.0, 4000
    t = _grid(10, period, n)
    th = 2 * math.pi * t / period
    lim = LandingLimits()
    for amp_r, amp_p in ((5.0, 1.5 / 0.9), (3.0, 2.0), (2.6, 1.6), (10.0, 10.0)):
        a, b = lim.roll_deg / amp_r, lim.pitch_deg / amp_p
        w = landing_window(
            t, np.zeros_like(t), amp_r * DEG * np.sin(th), amp_p * DEG * np.cos(th), lim
        )
        expected = 2 / math.pi * max(0.0, math.asin(a) - math.acos(b))
        assert w.fraction == pytest.approx(expected, abs=8 / (2 * n)), (amp_r, amp_p)
        assert w.fraction_roll == pytest.approx(2 / math.pi * math.asin(a), abs=4 / (2 * n))
        assert w.fraction_pitch == pytest.approx(2 / math.pi * math.asin(b), abs=4 / (2 * n))


def test_minimum_quiescent_duration_on_a_sinusoid() -> None:
    """roll = A cos ωt over whole periods: 2 windows per period, each 2·arcsin(L/A)/ω long."""
    period, n, periods = 8.0, 2000, 6
    t = _grid(periods, period, n)
    omega = 2 * math.pi / period
    amp = 5.0
    roll = amp * DEG * np.cos(omega * t)
    d = 2 * math.asin(2.5 / amp) / omega  # 4/3 s
    frac = 2 / math.pi * math.asin(2.5 / amp)
    tol_t = period / n
    w0 = landing_window(t, np.zeros_like(t), roll, np.zeros_like(t))
    assert w0.n_windows == 2 * periods
    assert w0.mean_window_s == pytest.approx(d, abs=tol_t) and w0.longest_s == pytest.approx(
        d, abs=tol_t
    )
    shorter = landing_window(
        t, np.zeros_like(t), roll, np.zeros_like(t), LandingLimits(min_quiescent_s=d - 0.05)
    )
    assert (
        shorter.fraction == pytest.approx(frac, abs=4 / (2 * n))
        and shorter.n_windows == 2 * periods
    )
    longer = landing_window(
        t, np.zeros_like(t), roll, np.zeros_like(t), LandingLimits(min_quiescent_s=d + 0.05)
    )
    assert longer.fraction == 0.0 and longer.n_windows == 0 and longer.longest_s == 0.0
    assert longer.fraction_roll == pytest.approx(
        frac, abs=4 / (2 * n)
    )  # per-limit fractions ignore T


def test_minimum_quiescent_duration_keeps_only_long_windows() -> None:
    """Pattern per 6 s: inside 1 s, out 1 s, inside 3 s, out 1 s. T = 2 s keeps the 3 s windows."""
    dt = 0.001
    t = np.arange(0.0, 60.0 + dt / 2, dt)
    ph = t % 6.0
    inside = (ph < 1.0) | ((ph >= 2.0) & (ph < 5.0))
    roll = np.where(inside, 0.0, 5.0) * DEG
    all_w = landing_window(t, np.zeros_like(t), roll, np.zeros_like(t))
    assert all_w.fraction == pytest.approx(4 / 6, abs=20 * dt / 60)
    assert all_w.n_windows == 21  # 10 periods × 2, plus t = 60 s itself
    long_w = landing_window(
        t, np.zeros_like(t), roll, np.zeros_like(t), LandingLimits(min_quiescent_s=2.0)
    )
    assert long_w.fraction == pytest.approx(3 / 6, abs=20 * dt / 60)
    assert long_w.n_windows == 10
    assert long_w.longest_s == pytest.approx(3.0, abs=dt) and long_w.mean_window_s == pytest.approx(
        3.0, abs=dt
    )


def test_windows_and_mask_primitives() -> None:
    flags = np.array([1, 1, 0, 1, 0, 0, 1, 1, 1], dtype=bool)
    w = np.ones(flags.size)
    s, e, d = windows(flags, w)
    assert s.tolist() == [0, 3, 6] and e.tolist() == [2, 4, 9] and d.tolist() == [2.0, 1.0, 3.0]
    assert quiescent_mask(flags, w, 2.0).tolist() == [1, 1, 0, 0, 0, 0, 1, 1, 1]
    assert quiescent_mask(flags, w, 0.0).tolist() == flags.tolist()
    assert windows(np.zeros(4, dtype=bool), np.ones(4))[2].size == 0


def test_pose_series_with_warmup_and_pad_offset() -> None:
    """(n, 6) poses: samples before t_start are dropped; a constant z offset does not change ż."""
    t = _grid(4, 5.0, 500)
    pose = np.zeros((t.size, 6))
    pose[:, 2] = 2.2
    pose[:, 3] = np.where(t < 5.0, 10.0, 0.0) * DEG  # tilted during the first 5 s only
    full = pose_landing_window(t, pose)
    late = pose_landing_window(t, pose, t_start=5.0, z_ref=2.2)
    assert full.fraction == pytest.approx(0.75, abs=1 / 500)
    assert late.fraction == 1.0 and late.total_s == pytest.approx(15.0)


def test_limits_are_validated() -> None:
    with pytest.raises(LandingError, match='roll_deg'):
        LandingLimits(roll_deg=-1.0)
    with pytest.raises(ConfigError, match='min_quiescent_s'):
        LandingLimits(min_quiescent_s=1e9)
    with pytest.raises(ConfigError, match='heave_rate_mps'):
        from_mapping(LandingLimits, {'heave_rate_mps': 'fast'})
    assert from_mapping(LandingLimits, {'pitch_deg': 2}).pitch_deg == 2.0
    t = np.array([0.0, 1.0, 1.0, 2.0])
    with pytest.raises(LandingError, match='strictly increasing'):
        landing_window(t, np.zeros(4), np.zeros(4), np.zeros(4))
    with pytest.raises(LandingError, match='shape'):
        landing_window(np.arange(4.0), np.zeros(3), np.zeros(4), np.zeros(4))
    with pytest.raises(LandingError, match='at least 2'):
        landing_window(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1))
