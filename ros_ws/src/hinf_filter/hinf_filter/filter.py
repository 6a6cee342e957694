"""Sample-by-sample filtering of deck motion: the H-infinity bank and a Butterworth reference.

:class:`HinfFilterBank` runs one discrete H-infinity filter (``design.design(cfg).discrete``) per
channel (heave [m], roll [rad], pitch [rad]), on explicit time stamps::

    x[k+1] = Ad x[k] + Bd y[k],   z_hat[k] = Cd x[k] + Dd y[k]

* ``reset(z0)`` puts every channel in the steady state of a constant input ``z0``:
  ``x = (I - Ad)^-1 Bd z0`` (no start-up transient).
* Samples are expected every ``cfg.sample_dt_s``; a longer step of k sample times (up to
  ``gap_reset_s``) is bridged by k filter steps on linearly interpolated input; a gap longer
  than ``gap_reset_s`` re-initialises the channel from the fresh sample.
* Bad input never reaches the state: a non-finite value holds that channel's last output, a
  time stamp that does not increase holds every output; both are counted in :attr:`stats`.
* ``adaptive_omega0``: once ``adapt_min_s`` of input is buffered, and then every
  ``adapt_period_s``, the spectral peak of the last (up to) ``adapt_window_s`` of input (Welch
  periodogram of 60 s Hann segments, parabolic peak interpolation, restricted to
  [adapt_omega_min, adapt_omega_max]) updates an exponentially smoothed omega0 per channel (the
  first estimate replaces the configured omega0); when it moves by more than
  ``adapt_min_change`` the channel is redesigned. The new filter is warmed up on the buffered
  last ``adapt_warmup_s`` of input and runs beside the old one for ``adapt_announce_s``; then the
  output is cross-faded from the old to the new filter over ``adapt_blend_s`` (no output jump).
  Each redesign is recorded in :attr:`HinfFilterBank.delay_events` as a :class:`DelayChange`
  (when the cross-fade starts, over how long, the channel's new delay) *before* it takes
  effect, so a consumer of the filtered signal (the controller's lead time) can follow the
  delay at exactly the same sample. At most one redesign per channel is in flight (bounded rate:
  one per ``adapt_period_s``).

:class:`ButterworthFilter` has the same interface for a Butterworth low-pass reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy import signal
from scipy.optimize import brentq

from hinf_filter.design import (
    STOP_BAND_GAIN,
    STOP_BAND_HZ,
    HinfConfig,
    HinfDesign,
    StateSpace,
    design,
    filter_delay_s,
    with_omega0,
)
from wavecomp_common.filter_delay import DelayChange

N_CHANNELS = 3


def steady_state(sys: StateSpace, u0: float) -> np.ndarray:
    """State of a stable discrete system held at constant input ``u0``: (I - A)^-1 B u0, (n,)."""
    n = sys.A.shape[0]
    return np.linalg.solve(np.eye(n) - sys.A, sys.B[:, 0] * u0)


class _Lti:
    """One discrete SISO filter state (A, B, C, D) stepped one sample at a time."""

    __slots__ = ('sys', 'x', '_b', '_c', '_d')

    def __init__(self, sys: StateSpace, u0: float = 0.0) -> None:
        self.sys = sys
        self._b = np.ascontiguousarray(sys.B[:, 0])
        self._c = np.ascontiguousarray(sys.C[0])
        self._d = float(sys.D[0, 0])
        self.x = steady_state(sys, u0)

    def reset(self, u0: float) -> float:
        self.x = steady_state(self.sys, u0)
        return float(self._c @ self.x) + self._d * u0

    def step(self, u: float) -> float:
        y = float(self._c @ self.x) + self._d * u
        x = self.sys.A @ self.x + self._b * u
        if np.all(np.isfinite(x)):  # the state is never corrupted
            self.x = x
        return y


class _Channel:
    """Time bookkeeping of one channel: last time/value, gap bridging and reset."""

    def __init__(self) -> None:
        self.t: float | None = None
        self.u = 0.0
        self.y = 0.0


@dataclass
class FilterStats:
    """Counters of a filter bank."""

    updates: int = 0
    held_time: int = 0  # update() with a non-increasing or non-finite time stamp
    held_value: int = 0  # channel samples that were not finite
    resets: int = 0  # explicit reset() plus gap re-initialisations (per call)
    gap_resets: int = 0
    bridged_steps: int = (
        0  # extra steps on interpolated input across short gaps (summed over channels)
    )
    redesigns: int = 0


class _BankBase:
    """Shared time handling of the filter banks (3 channels unless told otherwise)."""

    def __init__(self, dt_s: float, gap_reset_s: float, n_channels: int) -> None:
        if not (dt_s > 0.0 and math.isfinite(dt_s)):
            msg = f'dt_s must be > 0, got {dt_s!r}'
            raise ValueError(msg)
        if not (gap_reset_s > 0.0):
            msg = f'gap_reset_s must be > 0, got {gap_reset_s!r}'
            raise ValueError(msg)
        self.dt_s = float(dt_s)
        self.gap_reset_s = float(gap_reset_s)
        self.n = int(n_channels)
        self._ch = [_Channel() for _ in range(self.n)]
        self.stats = FilterStats()

    # subclass hooks
    def _reset_channel(self, i: int, u0: float) -> float:
        raise NotImplementedError

    def _step_channel(self, i: int, u: float) -> float:
        raise NotImplementedError

    @property
    def initialised(self) -> bool:
        """True once every channel has seen a sample (or a reset)."""
        return all(c.t is not None for c in self._ch)

    @property
    def last_output(self) -> np.ndarray:
        """Most recent output of each channel, shape (n,)."""
        return np.array([c.y for c in self._ch])

    def reset(self, z0: np.ndarray, t_s: float | None = None) -> np.ndarray:
        """Steady state for the constant input ``z0`` (n,) at time ``t_s``; returns the output.

        With ``t_s=None`` the next :meth:`update` re-initialises from its own sample.
        """
        z = self._vector(z0)
        self.stats.resets += 1
        for i, c in enumerate(self._ch):
            u = float(z[i]) if math.isfinite(z[i]) else 0.0
            c.y = self._reset_channel(i, u)
            c.u = u
            c.t = None if t_s is None or not math.isfinite(t_s) else float(t_s)
        return self.last_output

    def _vector(self, z: np.ndarray) -> np.ndarray:
        v = np.asarray(z, dtype=float).reshape(-1)
        if v.shape != (self.n,):
            msg = f'expected {self.n} values, got shape {np.shape(z)}'
            raise ValueError(msg)
        return v

    def update(self, t_s: float, z: np.ndarray) -> np.ndarray:
        """Filter one sample ``z`` (n,) taken at ``t_s`` [s]; returns the filtered values (n,).

        A channel without history (first sample, or after a gap > gap_reset_s) is initialised
        at the steady state of ``z``. Non-finite values or a non-increasing ``t_s`` change no
        state and return the held outputs.
        """
        z = self._vector(z)
        self.stats.updates += 1
        t = float(t_s)
        if not math.isfinite(t):
            self.stats.held_time += 1
            return self.last_output
        if any(c.t is not None and t <= c.t for c in self._ch):
            self.stats.held_time += 1
            return self.last_output
        gap_reset = False
        for i, c in enumerate(self._ch):
            u = float(z[i])
            if not math.isfinite(u):
                self.stats.held_value += 1
                continue
            if c.t is None:
                c.y = self._reset_channel(i, u)
            elif t - c.t > self.gap_reset_s:
                gap_reset = True
                c.y = self._reset_channel(i, u)
            else:
                steps = max(1, int(round((t - c.t) / self.dt_s)))
                for k in range(1, steps):  # bridge a short gap on interpolated input
                    c.y = self._step_channel(i, c.u + (u - c.u) * k / steps)
                self.stats.bridged_steps += steps - 1
                c.y = self._step_channel(i, u)
            c.t, c.u = t, u
        if gap_reset:
            self.stats.gap_resets += 1
            self.stats.resets += 1
        return self.last_output


class _Adaptive:
    """Per-channel omega0 estimator, ring buffer of input, and redesign/blend state."""

    def __init__(self, cfg: HinfConfig) -> None:
        self.cfg = cfg
        self.size = max(8, int(round(cfg.adapt_window_s / cfg.sample_dt_s)))
        self.buf = np.zeros(self.size)
        self.count = 0  # samples written since the last clear
        self.since = 0  # samples since the last estimate
        self.period = max(1, int(round(cfg.adapt_period_s / cfg.sample_dt_s)))
        self.omega_est = cfg.omega0_rad_s
        self.min_count = max(8, min(self.size, int(round(cfg.adapt_min_s / cfg.sample_dt_s))))
        self.estimated = False  # the first estimate replaces the configured omega0
        self.old: _Lti | None = None  # previous filter while blending
        self.blend_k = 0
        self.blend_n = max(1, int(round(cfg.adapt_blend_s / cfg.sample_dt_s)))
        self.pending: tuple[_Lti, HinfDesign] | None = None  # announced, not yet in effect
        self.pending_k = 0  # samples until it takes effect
        self.announce_n = int(round(cfg.adapt_announce_s / cfg.sample_dt_s))

    def push(self, u: float) -> None:
        self.buf[self.count % self.size] = u
        self.count += 1
        self.since += 1

    def clear(self) -> None:
        self.count = 0
        self.since = 0
        self.old = None
        self.pending = None

    def history(self, seconds: float) -> np.ndarray:
        """The last ``seconds`` of buffered input, oldest first."""
        n = min(self.count, self.size, int(round(seconds / self.cfg.sample_dt_s)))
        if n <= 0:
            return np.zeros(0)
        idx = (np.arange(self.count - n, self.count)) % self.size
        return self.buf[idx]


def spectral_peak_rad_s(
    x: np.ndarray, dt_s: float, omega_min: float, omega_max: float, segment_s: float = 60.0
) -> float | None:
    """Dominant angular frequency [rad/s] of record ``x`` within [omega_min, omega_max].

    Welch estimate (Hann segments of ``segment_s``, 50 % overlap, linear detrend, zero-padded x4)
    to tame the variance of an irregular-sea periodogram, then parabolic interpolation of the log
    peak. None if the record is too short or the band holds no power.
    """
    n = x.size
    nseg = min(n, max(16, int(round(segment_s / dt_s))))
    if n < 16:
        return None
    nfft = 1 << int(math.ceil(math.log2(4 * nseg)))
    f, p = signal.welch(
        x,
        fs=1.0 / dt_s,
        window='hann',
        nperseg=nseg,
        noverlap=nseg // 2,
        nfft=nfft,
        detrend='linear',
    )
    w = 2.0 * math.pi * f
    band = np.nonzero((w >= omega_min) & (w <= omega_max))[0]
    if band.size < 3 or not np.any(p[band] > 0.0):
        return None
    i = int(band[np.argmax(p[band])])
    i_f = float(i)
    if 0 < i < p.size - 1 and min(p[i - 1], p[i], p[i + 1]) > 0.0:
        a, b, c = np.log(p[i - 1]), np.log(p[i]), np.log(p[i + 1])
        den = a - 2.0 * b + c
        if den < 0.0:
            i_f = i + float(np.clip(0.5 * (a - c) / den, -0.5, 0.5))
    return float(np.clip(i_f * (w[1] - w[0]), omega_min, omega_max))


class HinfFilterBank(_BankBase):
    """Independent H-infinity filters for heave, roll and pitch (see module docstring).

    Args:
        cfg: design configuration (its ``sample_dt_s`` is the expected sample spacing).
        gap_reset_s: input gap [s] after which a channel re-initialises from the fresh sample.
        n_channels: number of channels (3: heave, roll, pitch).
    """

    def __init__(
        self, cfg: HinfConfig, gap_reset_s: float = 0.5, n_channels: int = N_CHANNELS
    ) -> None:
        super().__init__(cfg.sample_dt_s, gap_reset_s, n_channels)
        self.cfg = cfg
        base = design(cfg)
        self._designs: list[HinfDesign] = [base] * self.n
        self._f = [_Lti(base.discrete) for _ in range(self.n)]
        self._ad = [_Adaptive(cfg) for _ in range(self.n)] if cfg.adaptive_omega0 else None
        self._delays = [filter_delay_s(cfg)] * self.n
        self.delay_events: list[DelayChange] = []  # announced redesigns, oldest first

    @property
    def designs(self) -> tuple[HinfDesign, ...]:
        """Current design of each channel."""
        return tuple(self._designs)

    @property
    def omega0_rad_s(self) -> np.ndarray:
        """omega0 each channel's filter is designed for, shape (n,)."""
        return np.array([d.cfg.omega0_rad_s for d in self._designs])

    @property
    def delays_s(self) -> np.ndarray:
        """Delay of each channel's newest (possibly announced, not yet active) design [s], (n,)."""
        return np.array(self._delays)

    def _reset_channel(self, i: int, u0: float) -> float:
        if self._ad is not None:
            self._ad[i].clear()
        return self._f[i].reset(u0)

    def _step_channel(self, i: int, u: float) -> float:
        y = self._f[i].step(u)
        if self._ad is None:
            return y
        ad = self._ad[i]
        if ad.old is not None:  # cross-fade old -> new
            ad.blend_k += 1
            lam = min(1.0, ad.blend_k / ad.blend_n)
            y = (1.0 - lam) * ad.old.step(u) + lam * y
            if lam >= 1.0:
                ad.old = None
        if ad.pending is not None:  # announced: runs beside the current filter
            f_new, d_new = ad.pending
            f_new.step(u)
            ad.pending_k -= 1
            if ad.pending_k <= 0:
                ad.old, ad.blend_k = self._f[i], 0
                self._f[i], self._designs[i] = f_new, d_new
                ad.pending = None
        ad.push(u)
        busy = ad.old is not None or ad.pending is not None
        if ad.since >= ad.period and ad.count >= ad.min_count and not busy:
            ad.since = 0
            self._adapt(i)
        return y

    def _adapt(self, i: int) -> None:
        """Re-estimate omega0 of channel i; announce a redesign if it moved enough."""
        ad, cfg = self._ad[i], self.cfg
        w = spectral_peak_rad_s(
            ad.history(cfg.adapt_window_s),
            cfg.sample_dt_s,
            cfg.adapt_omega_min_rad_s,
            cfg.adapt_omega_max_rad_s,
        )
        if w is None:
            return
        if ad.estimated:
            ad.omega_est += cfg.adapt_smoothing * (w - ad.omega_est)
        else:
            ad.omega_est, ad.estimated = w, True
        current = self._designs[i].cfg.omega0_rad_s
        if abs(ad.omega_est - current) <= cfg.adapt_min_change * current:
            return
        new_cfg = with_omega0(cfg, ad.omega_est)
        new = design(new_cfg)
        hist = ad.history(cfg.adapt_warmup_s)
        f_new = _Lti(new.discrete, float(hist[0]) if hist.size else 0.0)
        for u in hist:  # warm start on the buffered input
            f_new.step(float(u))
        c = self._ch[i]
        t_now = c.t if c.t is not None else 0.0  # stamp of the previous sample of this channel
        old_delay, new_delay = self._delays[i], filter_delay_s(new_cfg)
        self._delays[i] = new_delay
        # this sample is the first of the countdown; the new filter is in from sample announce_n
        t_start = t_now + (ad.announce_n + 1) * cfg.sample_dt_s
        self.delay_events.append(
            DelayChange(
                i, t_start, ad.blend_n * cfg.sample_dt_s, old_delay, new_delay, float(ad.omega_est)
            )
        )
        if ad.announce_n <= 0:
            ad.old, ad.blend_k = self._f[i], 0
            self._f[i], self._designs[i] = f_new, new
        else:
            ad.pending, ad.pending_k = (f_new, new), ad.announce_n
        self.stats.redesigns += 1


class ButterworthDesign(NamedTuple):
    """Digital Butterworth low-pass: order, -3 dB cutoff [Hz], state space and SOS."""

    order: int
    cutoff_hz: float
    discrete: StateSpace
    sos: np.ndarray


def butterworth_reference(
    dt_s: float,
    f0_hz: float,
    stop_hz: float = STOP_BAND_HZ,
    stop_gain: float = STOP_BAND_GAIN,
    pass_tol_db: float = 1.0,
    max_order: int = 12,
) -> ButterworthDesign:
    """Lowest-order digital Butterworth low-pass with |H| <= stop_gain for f >= stop_hz.

    The cutoff is placed so that |H(stop_hz)| = 0.98 stop_gain (the digital Butterworth is
    monotone, so the whole stop band is below it); the order is the lowest one whose gain at
    ``f0_hz`` is within ``pass_tol_db`` — the least-lag Butterworth meeting the same spec.
    """
    fs = 1.0 / dt_s
    target = 0.98 * stop_gain
    for order in range(1, max_order + 1):

        def excess(fc: float, n: int = order) -> float:
            b, a = signal.butter(n, fc, fs=fs)
            return abs(signal.freqz(b, a, [stop_hz], fs=fs)[1][0]) - target

        lo, hi = 1e-3 * stop_hz, stop_hz * (1.0 - 1e-9)
        if excess(lo) > 0.0 or excess(hi) < 0.0:
            continue
        fc = float(brentq(excess, lo, hi, xtol=1e-12))
        z, p, k = signal.butter(order, fc, fs=fs, output='zpk')
        g0 = abs(signal.freqz_zpk(z, p, k, [f0_hz], fs=fs)[1][0])
        if abs(20.0 * math.log10(g0)) <= pass_tol_db:
            a, b, c, d = signal.zpk2ss(z, p, k)
            sys = StateSpace(np.real(a), np.real(b), np.real(c), np.real(np.atleast_2d(d)))
            return ButterworthDesign(order, fc, sys, signal.zpk2sos(z, p, k))
    msg = f'no Butterworth of order <= {max_order} meets the stop band and +-{pass_tol_db} dB at f0'
    raise ValueError(msg)


class ButterworthFilter(_BankBase):
    """Butterworth low-pass reference with the interface of :class:`HinfFilterBank`."""

    def __init__(
        self,
        bw: ButterworthDesign,
        dt_s: float,
        gap_reset_s: float = 0.5,
        n_channels: int = N_CHANNELS,
    ) -> None:
        super().__init__(dt_s, gap_reset_s, n_channels)
        self.design = bw
        self._f = [_Lti(bw.discrete) for _ in range(self.n)]

    def _reset_channel(self, i: int, u0: float) -> float:
        return self._f[i].reset(u0)

    def _step_channel(self, i: int, u: float) -> float:
        return self._f[i].step(u)
