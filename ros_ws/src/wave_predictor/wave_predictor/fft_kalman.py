"""The paper's adaptive FFT + Kalman harmonic predictor (Eq. 10-25).

Per channel (heave, roll, pitch are independent), the signal is modelled as a slow offset plus
N harmonics (Eq. 10-11)::

    y(t) = rho(t) + sum_i A_i cos(w_i t + phi_i) + v(t)

1. **Identification (Eq. 10)**, every ``update_period_s`` (at least ``min_update_samples``
   samples), one channel per sample: the last ``window_s`` (ΔT) of samples
   are linearly detrended, windowed (Hann by default) and zero-padded by ``zero_pad``; the N
   largest local maxima of |X(f)| in ``[max(f_min_hz, 1/ΔT), f_max_hz]`` (at least
   ``min_separation_bins``/ΔT apart, above ``min_peak_rel`` of the largest) are the harmonics.
   Each peak bin k is refined by **quadratic (Gaussian) interpolation of the log magnitude**,
   ``δ = ½(α−γ)/(α−2β+γ)`` with α, β, γ = ln|X| at k−1, k, k+1, ``f̂ = (k+δ)·fs/n_fft``;
   amplitude ``Â = 2 exp(β − ¼(α−γ)δ) / Σw`` and phase ``φ̂ = arg X_k + 2π(f_k − f̂)·c·dt``
   (c = window centre). **Accuracy bound** (Hann, ``zero_pad >= 4``): a single tone
   ``|f̂ − f| <= 0.001/ΔT`` (:data:`FREQ_BOUND_BINS_SINGLE`); tones at least 4/ΔT apart with
   amplitude ratios <= 3, ``|f̂ − f| <= 0.05/ΔT`` (:data:`FREQ_BOUND_BINS`, 5 % of the FFT
   resolution; mutual leakage dominates). Both are asserted by the tests. The interpolated
   frequencies are then refined by ``refine_iters`` Gauss-Newton steps of the non-linear
   least-squares fit on the window (:func:`refine_frequencies`, each frequency within ±½/ΔT of
   its peak), which removes the leakage bias for line spectra.
2. **Observer (Eq. 11-18)**: each harmonic is an oscillator with state
   ``(c_i, s_i) = A_i (cos θ_i, sin θ_i)``, ``θ_i = w_i t + φ_i``; the offset ρ is a random walk.
   Discrete model over one nominal step dt (Eq. 11-13)::

       x_{k+1} = A x_k + w_k,   A = blockdiag(g R(w_1 dt), ..., g R(w_N dt), 1),  Q = E[w wᵀ]
       y_k     = C x_k + v_k,   C = [1 0 1 0 ... 1],                              R = E[v²]

   (state stored as ``[c_1..c_N, s_1..s_N, ρ]``; ``g = exp(−dt/τ)``, τ the filter's coherence
   time, g = 1 for the paper's undamped oscillators). The correction (Eq. 15-16) is the filter form
   ``x⁺ = x⁻ + K (y − C x⁻)``, ``x⁻ = A x⁺_prev``, with the steady-state gain
   ``K = P Cᵀ (C P Cᵀ + R)⁻¹`` from the **discrete** Riccati equation (Eq. 17-18)::

       P = A P Aᵀ − A P Cᵀ (C P Cᵀ + R)⁻¹ C P Aᵀ + Q

   solved with :func:`scipy.linalg.solve_discrete_are`, cached per frequency set (LRU). The
   estimation error obeys ``e⁺_k = (A − K C A) e⁺_{k−1}``, |eig| < 1 (tested). Q and R are
   relative to the channel variance and given as an intensity ``q`` [1/s] and a density
   ``r_s`` [s], ``Q_i = q·w_i·dt`` on c_i and s_i (``w_i`` ∝ identified A_i², mean 1),
   ``Q_ρ = offset_q_rel·q·dt``, ``R = r_s/dt``, so the observer bandwidth does not depend on
   the input rate (and the gain, a function of Q/R only, is the same for heave in m and roll in
   rad).
3. **Amplitude and phase (Eq. 19-23)**: ``A_i = sqrt(c_i² + s_i²)``, ``θ_i = atan2(s_i, c_i)``.
4. **Prediction (Eq. 24-25)**: propagate the observer state h ahead::

       ŷ(t+h) = ρ + g^{h/dt} Σ_i A_i cos(θ_i + w_i h) = ρ + g^{h/dt} Σ_i c_i cos(w_i h) − s_i sin(w_i h)

5. **Q from the data (multiple models).** The right process noise differs by orders of magnitude
   between a stationary line spectrum in sensor noise (Q → 0: constant amplitudes average the
   noise out) and a broadband sea (large Q: amplitudes and phases must follow the wave groups).
   The observer therefore runs a small bank of filters (``q_levels`` with ``coherence_levels_s``)
   that share the frequencies and differ only in Q and damping (vectorised: one extra array
   axis). Each filter's forecasts at the ``select_horizons_s`` are scored when their target
   samples arrive (exponentially weighted MSE, memory ``select_memory_s``); per reference horizon
   the weights move towards the currently best filter with time constant ``crossfade_s`` (so
   the output never jumps), and a forecast at horizon h blends the filters with the weights
   interpolated in log h between the reference horizons: the best filter for short horizons
   (often high q, undamped) and for long ones (often damped: the forecast relaxes to the mean
   for a broadband sea) need not be the same.
6. **Adaptation and hand-over**: when a re-identification moves any frequency by more than
   ``retune_tol_bins``/ΔT (or changes the number of harmonics), the observer switches to the new
   set. The new state is the least-squares re-projection of the old observer's trajectory
   ŷ_old(τ), τ ∈ [−span, +span], onto the new oscillators, with τ = 0 weighted heavily and a
   ridge towards the frequency-proximity map (:func:`reproject`): the estimate at the switch is
   kept and the forecast over the span changes only by what the new frequencies cannot
   represent — no jump in the prediction (tested). Below the tolerance the old frequencies (and
   their cached gains) are kept.

Before the first identification (``min_window_s`` of data) the forecast is persistence and
``healthy`` is False.
"""

from __future__ import annotations

import dataclasses
from collections import OrderedDict
from typing import Any

import numpy as np
from scipy import fft as sfft
from scipy.linalg import solve_discrete_are
from scipy.signal import detrend, find_peaks, get_window

from wave_predictor.base import Predictor, RingBuffer
from wave_predictor.shrink import ShrinkSettings
from wavecomp_common.config import ConfigError, param, validate

#: Stated frequency-interpolation bound, in units of the FFT resolution 1/ΔT: single tone
#: (Hann, zero_pad >= 4) and tones at least 4/ΔT apart (amplitude ratio <= 3). Asserted by the tests.
FREQ_BOUND_BINS_SINGLE = 0.001
FREQ_BOUND_BINS = 0.05


@dataclasses.dataclass(frozen=True)
class FftKalmanConfig(ShrinkSettings):
    """Tunables of :class:`FftKalmanPredictor` (defaults tuned on the buoy record and Beaufort 4)."""

    window_s: float = param(
        120.0,
        2.0,
        1800.0,
        's',
        'ΔT: identification window, last ΔT seconds of each channel (Eq. 10)',
    )
    min_window_s: float = param(
        10.0,
        1.0,
        1800.0,
        's',
        'data needed before the first identification (shorter window until ΔT fills)',
    )
    n_harmonics: int = param(8, 1, 32, '', 'N: harmonics tracked per channel (Eq. 10-11)')
    update_period_s: float = param(2.0, 0.01, 600.0, 's', 'period of frequency re-identification')
    min_update_samples: int = param(
        16,
        1,
        100000,
        '',
        'at least this many samples between re-identifications (low-rate records)',
    )
    zero_pad: int = param(4, 1, 64, '', 'FFT length = zero_pad x window samples (next fast length)')
    window: str = param('hann', unit='', doc='FFT window', choices=('hann', 'hamming', 'blackman'))
    f_min_hz: float = param(0.03, 0.0, 10.0, 'Hz', 'lowest harmonic frequency searched')
    f_max_hz: float = param(
        1.0, 0.01, 50.0, 'Hz', 'highest harmonic frequency searched (capped at 0.45 fs)'
    )
    min_peak_rel: float = param(
        0.06, 0.0, 1.0, '', 'ignore spectral peaks below this fraction of the largest'
    )
    min_separation_bins: float = param(
        1.5, 0.5, 20.0, 'bins', 'minimum spacing of harmonics, in FFT resolutions 1/ΔT'
    )
    refine_iters: int = param(
        2,
        0,
        10,
        '',
        'Gauss-Newton refinement steps of the frequencies on the '
        'window (0 = FFT interpolation only)',
    )
    q_levels: tuple[float, ...] = param(
        (0.01, 0.1, 2.0, 2.0),
        1e-9,
        1e3,
        '1/s',
        'process-noise intensity q of each filter of the bank (Q, Eq. 14), '
        'relative to channel variance; one level = the plain single filter',
    )
    coherence_levels_s: tuple[float, ...] = param(
        (0.0, 0.0, 0.0, 20.0),
        0.0,
        1e4,
        's',
        'coherence time τ of each filter: harmonics decay as exp(−t/τ); 0 = undamped (the paper)',
    )
    select_horizons_s: tuple[float, ...] = param(
        (0.25, 1.0, 4.0),
        0.01,
        60.0,
        's',
        'horizons whose forecast errors weight the filters (ascending)',
    )
    select_memory_s: float = param(30.0, 0.1, 3600.0, 's', 'memory of the per-level forecast MSE')
    crossfade_s: float = param(
        5.0,
        0.01,
        600.0,
        's',
        'weights move towards the currently best filter with this time constant',
    )
    offset_q_rel: float = param(
        0.05,
        1e-9,
        1e3,
        '',
        'offset ρ random-walk intensity as a fraction of each filter\'s q (Q, Eq. 14)',
    )
    r_s: float = param(
        0.01,
        1e-9,
        1e3,
        's',
        'measurement-noise density relative to channel variance; per-sample R = r_s/dt (Eq. 14)',
    )
    q_weighting: str = param(
        'power',
        doc="Q of each harmonic: 'equal' or 'power' (∝ identified A_i², mean 1)",
        choices=('equal', 'power'),
    )
    forcing: str = param(
        'amplitude',
        doc="process noise on the oscillator velocity (smooth, C¹) or on both "
        "amplitude components ('amplitude', the plain random walk)",
        choices=('velocity', 'amplitude'),
    )
    retune_tol_bins: float = param(
        0.25, 0.0, 10.0, 'bins', 'keep the current frequencies if none moved more than this x 1/ΔT'
    )
    handover_span_s: float = param(
        2.0, 0.0, 120.0, 's', 'hand-over re-projection window ±span (cover the horizons used)'
    )
    handover_ridge: float = param(
        0.01, 0.0, 1e3, '', 'hand-over: pull towards the frequency-proximity map (relative ridge)'
    )
    gain_cache_size: int = param(64, 1, 4096, '', 'observer gains cached per frequency set')

    def __post_init__(self) -> None:
        validate(self)
        if self.min_window_s > self.window_s:
            msg = f'min_window_s ({self.min_window_s}) must not exceed window_s ({self.window_s})'
            raise ConfigError(msg)
        if self.f_min_hz >= self.f_max_hz:
            msg = f'f_min_hz ({self.f_min_hz}) must be below f_max_hz ({self.f_max_hz})'
            raise ConfigError(msg)
        if not self.q_levels:
            raise ConfigError('q_levels: give at least one process-noise intensity')
        if len(self.coherence_levels_s) != len(self.q_levels):
            msg = (
                f'coherence_levels_s has {len(self.coherence_levels_s)} entries, q_levels '
                f'{len(self.q_levels)}: give one coherence time per filter'
            )
            raise ConfigError(msg)
        if not self.select_horizons_s or list(self.select_horizons_s) != sorted(
            set(self.select_horizons_s)
        ):
            raise ConfigError('select_horizons_s: give at least one horizon, strictly ascending')


@dataclasses.dataclass(frozen=True)
class Harmonics:
    """Identified harmonics of one channel (Eq. 10), strongest first.

    Attributes:
        freq_hz: (n,) interpolated frequencies [Hz], n <= N.
        amp: (n,) amplitudes [signal unit].
        phase_rad: (n,) phase at the LAST sample of the window [rad] (y ≈ Σ A cos(phase + w τ)).
        resolution_hz: 1/ΔT of the window used [Hz].
    """

    freq_hz: np.ndarray
    amp: np.ndarray
    phase_rad: np.ndarray
    resolution_hz: float


def identify_harmonics(
    x: np.ndarray,
    dt_s: float,
    n_harmonics: int,
    *,
    zero_pad: int = 4,
    window: str = 'hann',
    f_min_hz: float = 0.0,
    f_max_hz: float = np.inf,
    min_peak_rel: float = 0.0,
    min_separation_bins: float = 1.5,
) -> Harmonics:
    """FFT peak detection with log-quadratic interpolation (Eq. 10).

    Args:
        x: (n,) uniformly sampled window, oldest first.
        dt_s: sample period [s].
        n_harmonics: N, the maximum number of harmonics returned.

    Returns:
        :class:`Harmonics`, strongest first (possibly fewer than N, or none for a flat signal).
    """
    x = np.asarray(x, dtype=float)
    n = x.size
    res = 1.0 / (n * dt_s)
    empty = Harmonics(np.zeros(0), np.zeros(0), np.zeros(0), res)
    if n < 8:
        return empty
    w = get_window(window, n, fftbins=False)
    xd = detrend(x, type='linear')
    nfft = sfft.next_fast_len(max(n, zero_pad * n), real=True)
    spec = sfft.rfft(xd * w, nfft)
    mag = np.abs(spec)
    df = 1.0 / (nfft * dt_s)
    f_hi = min(f_max_hz, 0.45 / dt_s)
    k_lo = max(1, int(np.ceil(max(f_min_hz, res) / df)))  # >= 1/ΔT: clear of the detrended DC
    k_hi = min(mag.size - 2, int(np.floor(f_hi / df)))
    if k_hi <= k_lo or mag.max() <= 1e-300:
        return empty
    band = mag[k_lo - 1 : k_hi + 2]
    peaks, _ = find_peaks(band)
    peaks = peaks[(peaks >= 1) & (peaks <= band.size - 2)] + (k_lo - 1)
    if peaks.size == 0:
        return empty
    peaks = peaks[np.argsort(mag[peaks])[::-1]]
    floor = min_peak_rel * mag[peaks[0]]
    if mag[peaks[0]] <= 1e-12 * (np.sqrt(np.sum(xd**2)) * np.sum(w) / np.sqrt(n) + 1e-300):
        return empty
    min_sep = min_separation_bins * res
    chosen: list[int] = []
    for k in peaks:
        if mag[k] < floor or len(chosen) >= n_harmonics:
            break
        if all(abs(k - j) * df >= min_sep for j in chosen):
            chosen.append(int(k))
    kk = np.array(chosen)
    la, lb, lc = (np.log(np.maximum(mag[kk + d], 1e-300)) for d in (-1, 0, 1))
    den = la - 2.0 * lb + lc
    delta = np.where(den < 0.0, 0.5 * (la - lc) / np.where(den < 0.0, den, -1.0), 0.0)
    delta = np.clip(delta, -0.5, 0.5)
    f = (kk + delta) * df
    amp = 2.0 * np.exp(lb - 0.25 * (la - lc) * delta) / np.sum(w)
    centre = 0.5 * (n - 1)
    phase0 = np.angle(spec[kk]) + 2.0 * np.pi * (kk * df - f) * centre * dt_s
    phase_last = np.angle(np.exp(1j * (phase0 + 2.0 * np.pi * f * (n - 1) * dt_s)))
    return Harmonics(f, amp, phase_last, res)


def oscillator_model(
    freq_hz: np.ndarray, dt_s: float, decay: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """Discrete oscillator-bank model (Eq. 11-13), state ``[c_1..c_N, s_1..s_N, ρ]``.

    Args:
        freq_hz: (N,) frequencies; dt_s: step; decay: per-step amplitude factor of the harmonics
            (``exp(−dt/τ)``, 1 = the paper's undamped oscillators).
    Returns:
        A: (2N+1, 2N+1) transition over ``dt_s``; C: (1, 2N+1) output row.
    """
    nh = freq_hz.size
    wd = 2.0 * np.pi * freq_hz * dt_s
    cs, sn = decay * np.diag(np.cos(wd)), decay * np.diag(np.sin(wd))
    a = np.zeros((2 * nh + 1, 2 * nh + 1))
    a[:nh, :nh], a[:nh, nh : 2 * nh] = cs, -sn
    a[nh : 2 * nh, :nh], a[nh : 2 * nh, nh : 2 * nh] = sn, cs
    a[-1, -1] = 1.0
    c = np.zeros((1, 2 * nh + 1))
    c[0, :nh] = 1.0
    c[0, -1] = 1.0
    return a, c


def process_noise(
    freq_hz: np.ndarray, dt_s: float, q_osc: np.ndarray, q_offset: float, forcing: str = 'velocity'
) -> np.ndarray:
    """Per-step process-noise covariance Q (Eq. 14) of the oscillator bank, state ``[c, s, ρ]``.

    Args:
        freq_hz: (N,) frequencies [Hz]; dt_s: step [s].
        q_osc: (N,) continuous-time noise intensities of the oscillators [1/s, relative].
        q_offset: intensity of the offset random walk [1/s, relative].
        forcing: ``'amplitude'`` — white noise on c and s alike (random walk of the complex
            amplitude, ``Q_i = q_i dt I₂``); ``'velocity'`` — white noise enters ṡ only, i.e. the
            signal's velocity ẏ = −w s (a wave-forced oscillator), so y stays C¹ and the observer
            extrapolates its curvature: ``Q_i = q_i ∫₀^dt [−sin wτ, cos wτ]ᵀ[−sin wτ, cos wτ] dτ``.
    Returns:
        Q: (2N+1, 2N+1).
    """
    f = np.asarray(freq_hz, dtype=float)
    nh = f.size
    q_osc = np.broadcast_to(np.asarray(q_osc, dtype=float), (nh,))
    qm = np.zeros((2 * nh + 1, 2 * nh + 1))
    i = np.arange(nh)
    if forcing == 'amplitude':
        qm[i, i] = qm[nh + i, nh + i] = q_osc * dt_s
    else:
        w = 2.0 * np.pi * f
        wt = w * dt_s
        safe = np.where(w > 0.0, w, 1.0)
        s2 = np.where(w > 0.0, dt_s / 2.0 - np.sin(2.0 * wt) / (4.0 * safe), 0.0)
        c2 = np.where(w > 0.0, dt_s / 2.0 + np.sin(2.0 * wt) / (4.0 * safe), dt_s)
        sc = np.where(w > 0.0, np.sin(wt) ** 2 / (2.0 * safe), 0.0)
        qm[i, i] = q_osc * s2
        qm[nh + i, nh + i] = q_osc * c2
        qm[i, nh + i] = qm[nh + i, i] = -q_osc * sc
    qm[-1, -1] = q_offset * dt_s
    return qm


def observer_gain(
    freq_hz: np.ndarray, dt_s: float, q: np.ndarray, r: float, decay: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """Steady-state Kalman gain of the oscillator bank from the discrete Riccati equation (Eq. 17-18).

    Args:
        freq_hz: (N,) frequencies [Hz]; dt_s: step [s].
        q: (2N+1, 2N+1) per-step process-noise covariance (:func:`process_noise`).
        r: per-step measurement-noise variance; decay: per-step harmonic amplitude factor.
    Returns:
        K: (2N+1,) filter-form gain ``P Cᵀ (C P Cᵀ + R)⁻¹``; P: (2N+1, 2N+1) prior covariance
        solving ``P = A P Aᵀ − A P Cᵀ (C P Cᵀ + R)⁻¹ C P Aᵀ + Q``.
    """
    a, c = oscillator_model(np.asarray(freq_hz, dtype=float), dt_s, decay)
    rr = np.array([[r]])
    p = solve_discrete_are(a.T, c.T, q, rr)
    p = 0.5 * (p + p.T)
    k = (p @ c.T) / (c @ p @ c.T + rr)
    return k[:, 0], p


def reproject(
    freq_old_hz: np.ndarray,
    x_old: np.ndarray,
    freq_new_hz: np.ndarray,
    span_s: float,
    match_tol_hz: float,
    ridge: float = 0.1,
    n_points: int = 121,
    w0: float = 1e4,
) -> np.ndarray:
    """Hand-over: state on the new oscillators that reproduces the old observer's trajectory.

    1. Proximity map: each new oscillator within ``match_tol_hz`` of an old one (closest pairs
       first) inherits its ``(c, s)`` — the phase at t_last is continuous; others start at 0;
       the offset is kept. This is ``x_map``.
    2. Re-projection: minimise ``Σ_τ ω(τ)(ŷ_old(τ) − ŷ_new(τ))² + λ‖x_new − x_map‖²`` over
       τ ∈ [−span, span] (``ω(0) = w0``, else 1; ``λ = ridge·n_points·mean(ŷ_old²)``-scaled),
       ``ŷ(τ) = ρ + Σ c_i cos(w_i τ) − s_i sin(w_i τ)`` (Eq. 24-25). The heavy weight at τ = 0
       keeps the current estimate; the ridge keeps the solution near the proximity map where
       the span cannot separate close frequencies.

    Args:
        freq_old_hz: (N_old,); x_old: (2 N_old + 1,); freq_new_hz: (N_new,).
    Returns:
        x_new: (2 N_new + 1,).
    """
    no, nn = freq_old_hz.size, freq_new_hz.size
    x_map = np.zeros(2 * nn + 1)
    x_map[-1] = x_old[-1]
    if no and nn:
        dist = np.abs(freq_new_hz[:, None] - freq_old_hz[None, :])
        used_new, used_old = set(), set()
        for flat in np.argsort(dist, axis=None):
            i, j = divmod(int(flat), no)
            if dist[i, j] > match_tol_hz:
                break
            if i in used_new or j in used_old:
                continue
            used_new.add(i)
            used_old.add(j)
            x_map[i], x_map[nn + i] = x_old[j], x_old[no + j]
    tau = np.linspace(-span_s, span_s, n_points) if span_s > 0.0 else np.zeros(1)
    wo = 2.0 * np.pi * freq_old_hz
    y_old = (
        x_old[-1]
        + np.cos(np.outer(tau, wo)) @ x_old[:no]
        - np.sin(np.outer(tau, wo)) @ x_old[no : 2 * no]
    )
    wn = 2.0 * np.pi * freq_new_hz
    basis = np.hstack(
        [np.cos(np.outer(tau, wn)), -np.sin(np.outer(tau, wn)), np.ones((tau.size, 1))]
    )
    wt = np.ones(tau.size)
    wt[np.argmin(np.abs(tau))] = w0
    sw = np.sqrt(wt)
    lam = ridge * tau.size
    lhs = np.vstack([basis * sw[:, None], np.sqrt(lam) * np.eye(2 * nn + 1)])
    rhs = np.concatenate([y_old * sw, np.sqrt(lam) * x_map])
    sol, *_ = np.linalg.lstsq(lhs, rhs, rcond=None)
    return sol


def _lsq(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Least squares ``min ‖a x − b‖`` via the (tiny, ridge-stabilised) normal equations.

    ``a`` is tall and thin (≤ a few thousand × ≤ 97) and well conditioned for separated
    frequencies; the normal equations are ~10x faster than an SVD ``lstsq`` here. A relative
    ridge of 1e-10 keeps near-collinear columns (close frequencies) from blowing up.
    """
    g = a.T @ a
    g[np.diag_indices_from(g)] += 1e-10 * (np.trace(g) / g.shape[0] + 1e-300)
    return np.linalg.solve(g, a.T @ b)


def ls_fit_state(x: np.ndarray, dt_s: float, freq_hz: np.ndarray) -> np.ndarray:
    """Least-squares amplitudes/phases on a window (initial observer state, refines Eq. 10).

    Fits ``y(τ_j) = ρ + Σ c_i cos(w_i τ_j) − s_i sin(w_i τ_j)`` with τ_j ≤ 0 the sample times
    relative to the newest sample, so the result is the observer state at the newest sample.

    Args:
        x: (n,) window, oldest first. Returns: (2N+1,) state ``[c, s, ρ]``.
    """
    n = x.size
    tau = (np.arange(n) - (n - 1)) * dt_s
    w = 2.0 * np.pi * np.asarray(freq_hz, dtype=float)
    basis = np.hstack([np.cos(np.outer(tau, w)), -np.sin(np.outer(tau, w)), np.ones((n, 1))])
    return _lsq(basis, x)


def refine_frequencies(
    x: np.ndarray,
    dt_s: float,
    freq_hz: np.ndarray,
    max_step_hz: float,
    iters: int = 2,
    max_points: int = 800,
) -> np.ndarray:
    """Gauss-Newton refinement of the interpolated frequencies on the window (after Eq. 10).

    Non-linear least squares of ``y(τ) = ρ + Σ a_i cos(w_i τ) + b_i sin(w_i τ)`` in all of
    ``(a, b, ρ, w)``, started at the FFT estimate; each frequency may move by at most
    ``max_step_hz`` in total (half a resolution: the FFT peak stays the identity of the harmonic),
    and a step is kept only if it lowers the residual. For sinusoids in white noise this is the
    maximum-likelihood estimate: it removes the mutual-leakage bias of the interpolation
    (:data:`FREQ_BOUND_BINS`) that would otherwise make the phase drift at long horizons.
    The window is subsampled to at most ``max_points`` (uniform stride) for speed.

    Args:
        x: (n,) window, oldest first; freq_hz: (N,) start. Returns: (N,) refined frequencies.
    """
    nh = freq_hz.size
    if nh == 0 or iters <= 0:
        return freq_hz
    stride = max(1, int(np.ceil(x.size / max_points)))
    xs = x[::-1][::stride][::-1]
    tau = (np.arange(x.size)[::-1][::stride][::-1] - (x.size - 1)) * dt_s
    f0 = np.asarray(freq_hz, dtype=float)
    f = f0.copy()

    def fit(fr: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        ph = 2.0 * np.pi * np.outer(tau, fr)
        basis = np.hstack([np.cos(ph), np.sin(ph), np.ones((tau.size, 1))])
        sol = _lsq(basis, xs)
        res = xs - basis @ sol
        return sol, ph, float(res @ res)

    sol, ph, cost = fit(f)
    for _ in range(iters):
        a, b = sol[:nh], sol[nh : 2 * nh]
        cs, sn = np.cos(ph), np.sin(ph)
        jw = 2.0 * np.pi * tau[:, None] * (-a * sn + b * cs)  # ∂y/∂f_i
        jac = np.hstack([cs, sn, np.ones((tau.size, 1)), jw])
        res = xs - np.hstack([cs, sn, np.ones((tau.size, 1))]) @ sol
        step = _lsq(jac, res)
        f_try = np.clip(f + step[-nh:], f0 - max_step_hz, f0 + max_step_hz)
        sol_t, ph_t, cost_t = fit(f_try)
        if not cost_t < cost:
            break
        f, sol, ph, cost = f_try, sol_t, ph_t, cost_t
    return f


class FftKalmanPredictor(Predictor):
    """Adaptive FFT + Kalman harmonic predictor (Eq. 10-25), vectorised over q levels and channels.

    State: (L, m, 2N+1) ``[c_1..c_N, s_1..s_N, ρ]`` for L = len(q_levels) filters and m channels;
    unused harmonic slots have zero frequency, state and gain. Per sample: a handful of
    (L, m, N) numpy operations; the FFT, peak search, refinement and (on a retune) the DAREs run
    once per ``update_period_s``.
    """

    name = 'fft_kalman'

    def __init__(self, sample_dt_s: float, config: FftKalmanConfig | None = None) -> None:
        super().__init__(sample_dt_s)
        self.config = config or FftKalmanConfig()
        cfg = self.config
        self._q = np.asarray(cfg.q_levels, dtype=float)  # (L,)
        self._tau = np.array([c if c > 0.0 else np.inf for c in cfg.coherence_levels_s])  # (L,)
        self._decay = np.exp(-self.sample_dt_s / self._tau)  # (L,) per step
        self._cap = int(np.ceil(cfg.window_s / self.sample_dt_s)) + 1
        self._min_n = max(8, int(np.ceil(cfg.min_window_s / self.sample_dt_s)))
        self._update_period_s = max(cfg.update_period_s, cfg.min_update_samples * self.sample_dt_s)
        self._n_sel = [max(1, int(round(h / self.sample_dt_s))) for h in cfg.select_horizons_s]
        self._n_sel_arr = np.array(self._n_sel)
        self._h_sel = self._n_sel_arr * self.sample_dt_s  # (R,)
        self._g_sel = np.exp(-self._h_sel[:, None] / self._tau[None, :])  # (R, L)
        self._alpha_sel = 1.0 - float(np.exp(-self.sample_dt_s / cfg.select_memory_s))
        self._alpha_x = 1.0 - float(np.exp(-self.sample_dt_s / cfg.crossfade_s))
        self._gains: OrderedDict[tuple[Any, ...], np.ndarray] = OrderedDict()
        self.n_identifications = 0
        self.n_handovers = 0
        self.n_gain_solves = 0
        self._init_state(0)

    # -- state -----------------------------------------------------------------------------
    def _init_state(self, m: int) -> None:
        nh = self.config.n_harmonics
        nl, nr = self._q.size, self._h_sel.size
        self._m = m
        self._buf: RingBuffer | None = RingBuffer(self._cap, m) if m else None
        self._freq = np.zeros((m, nh))  # Hz, 0 = unused slot
        # per horizon set: cos/sin(2π f h), the decays and the weight interpolation (_horizon_terms)
        self._terms: dict[bytes, tuple[np.ndarray, ...]] = {}
        self._active = np.zeros((m, nh), bool)
        self._x = np.zeros((nl, m, 2 * nh + 1))  # [c, s, rho] per level and channel
        self._k = np.zeros((nl, m, 2 * nh + 1))  # filter gains
        self._rot_dt = -1.0
        self._cos = np.ones((m, nh))
        self._sin = np.zeros((m, nh))
        self._g_step = np.ones((nl, 1, 1))
        self._cos_sel = np.ones((nr, m, nh))
        self._sin_sel = np.zeros((nr, m, nh))
        self._identified = np.zeros(m, bool)
        self._t_ident = -np.inf
        self._pending: list[int] = []
        self._innov_var = np.zeros(m)
        self._sig_var = np.ones(m)
        self._amp_fft = np.zeros((m, nh))
        # filter weighting: per reference horizon r, forecasts waiting n_sel[r] samples for their
        # target, the exponentially weighted MSE per filter, and the weights
        n_max = max(self._n_sel)
        self._sel_buf = np.full((n_max + 1, nr, nl, m), np.nan)  # ring of queued forecasts
        self._sel_i = 0  # slot of the newest forecasts
        self._mse = np.ones((nr, nl, m))
        self._n_scored = np.zeros(nr, int)
        self._w = np.full((nr, nl, m), 1.0 / nl)

    def _reset(self) -> None:
        self._init_state(0)

    @property
    def healthy(self) -> bool:
        if self._m == 0 or not np.all(self._identified) or not np.all(np.isfinite(self._x)):
            return False
        return bool(np.all(self._innov_var <= 4.0 * self._sig_var + 1e-300))

    @property
    def frequencies_hz(self) -> list[list[float]]:
        """Active harmonic frequencies per channel [Hz] (ascending)."""
        return [sorted(float(f) for f in self._freq[c][self._active[c]]) for c in range(self._m)]

    @property
    def level_weights(self) -> np.ndarray:
        """(R, L, m) weights of the filters at each reference horizon (sum over L is 1)."""
        return self._w.copy()

    def stats(self) -> dict[str, Any]:
        out = super().stats()
        out.update(
            frequencies_hz=[[round(f, 5) for f in fc] for fc in self.frequencies_hz],
            n_identifications=self.n_identifications,
            n_handovers=self.n_handovers,
            n_gain_solves=self.n_gain_solves,
            filter_weights={
                f'{h:g}s': [[round(float(v), 3) for v in self._w[r, :, c]] for c in range(self._m)]
                for r, h in enumerate(self._h_sel)
            },
        )
        return out

    # -- gains ------------------------------------------------------------------------------
    def _q_weights(self, amp: np.ndarray) -> np.ndarray:
        """(n,) relative Q of each active harmonic: 1, or ∝ A_i² with mean 1 (quarter-octave steps)."""
        if self.config.q_weighting == 'equal' or amp.size == 0:
            return np.ones(amp.size)
        pw = np.maximum(amp, 1e-12) ** 2
        w = pw / pw.mean()
        return 2.0 ** (np.round(4.0 * np.log2(w)) / 4.0)  # quantised: gain-cache hits, stable Q

    def _model(
        self, freq: np.ndarray, amp: np.ndarray, q: float
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """(f_active, Q, R) of one filter in relative units (Eq. 14)."""
        cfg = self.config
        act = np.flatnonzero(freq > 0.0)
        w = self._q_weights(amp[act])
        qm = process_noise(freq[act], self.sample_dt_s, q * w, cfg.offset_q_rel * q, cfg.forcing)
        return freq[act], qm, cfg.r_s / self.sample_dt_s

    def _gain(self, freq: np.ndarray, amp: np.ndarray) -> np.ndarray:
        """(L, 2N+1) slot-layout gains for a channel's (N,) slot frequencies (0 = unused), cached."""
        cfg = self.config
        nh = freq.size
        act = np.flatnonzero(freq > 0.0)
        w = self._q_weights(amp[act])
        out = np.zeros((self._q.size, 2 * nh + 1))
        for lev, (q, g) in enumerate(zip(self._q, self._decay)):
            key = (self.sample_dt_s, float(q), float(g)) + tuple(np.round(freq[act], 12)) + tuple(w)
            k = self._gains.get(key)
            if k is None:
                f_act, qm, r = self._model(freq, amp, float(q))
                ka, _ = observer_gain(f_act, self.sample_dt_s, qm, r, float(g))
                self.n_gain_solves += 1
                k = np.zeros(2 * nh + 1)
                k[act] = ka[: act.size]
                k[nh + act] = ka[act.size : 2 * act.size]
                k[-1] = ka[-1]
                self._gains[key] = k
                if len(self._gains) > cfg.gain_cache_size:
                    self._gains.popitem(last=False)
            else:
                self._gains.move_to_end(key)
            out[lev] = k
        return out

    def _set_rotation(self, dt_s: float) -> None:
        wd = 2.0 * np.pi * self._freq * dt_s
        self._cos, self._sin = np.cos(wd), np.sin(wd)
        self._g_step = np.exp(-dt_s / self._tau)[:, None, None]
        self._rot_dt = dt_s

    def _set_selection_rotation(self) -> None:
        wh = 2.0 * np.pi * self._freq[None] * self._h_sel[:, None, None]  # (R, m, N)
        self._cos_sel, self._sin_sel = np.cos(wh), np.sin(wh)

    # -- Predictor ----------------------------------------------------------------------------
    def _update(self, t_s: float, y: np.ndarray, dt_s: float | None) -> None:
        if self._m != y.size:
            self._init_state(y.size)
        assert self._buf is not None
        nh = self.config.n_harmonics
        if dt_s is not None:
            # bridge missing samples in the identification buffer (linear in between)
            miss = self._missing_steps(dt_s)
            if miss:
                assert self._y_last is not None
                for j in range(1, min(miss, self._cap) + 1):
                    a = j / (miss + 1)
                    self._buf.append((1.0 - a) * self._y_last + a * y)
            if np.any(self._identified):
                self._score_levels(y, miss + 1)
                # Eq. 15-16: propagate x⁻ = A x⁺ over the actual step, correct with the gains
                if abs(dt_s - self._rot_dt) > 1e-9 * self.sample_dt_s:
                    self._set_rotation(dt_s)
                c, s = self._x[..., :nh], self._x[..., nh : 2 * nh]
                c_new = self._g_step * (self._cos * c - self._sin * s)
                s_new = self._g_step * (self._sin * c + self._cos * s)
                self._x[..., :nh], self._x[..., nh : 2 * nh] = c_new, s_new
                e = y - (c_new.sum(axis=-1) + self._x[..., -1])  # (L, m)
                self._x += self._k * e[..., None]
                e_best = np.sum(self._w[0] * e, axis=0)
                self._innov_var += 0.01 * (e_best * e_best - self._innov_var)
                if not np.all(np.isfinite(self._x)):
                    self._init_state(self._m)
                    self._buf.append(y)
                    return
                self._queue_selection_forecasts()
        self._buf.append(y)
        if self._buf.size >= self._min_n and t_s - self._t_ident >= self._update_period_s - 1e-9:
            self._t_ident = t_s
            self.n_identifications += 1
            self._pending = list(range(self._m))
        if self._pending:
            # one channel per sample: spreads the FFT/refine/DARE work (no 3x latency spike)
            self._identify_channel(self._pending.pop(0))

    def _level_forecasts(self, cw: np.ndarray, sw: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Eq. 24-25 for every filter: cos/sin(w h) (m, N, k), decay g (L, k) -> (L, m, k)."""
        nh = self.config.n_harmonics
        c, s = self._x[..., :nh], self._x[..., nh : 2 * nh]  # (L, m, N)
        osc = np.einsum('lmn,mnk->lmk', c, cw) - np.einsum('lmn,mnk->lmk', s, sw)
        return g[:, None, :] * osc + self._x[..., -1:]

    def _queue_selection_forecasts(self) -> None:
        """Queue each filter's forecast at every reference horizon; scored when the target arrives."""
        nh = self.config.n_harmonics
        c, s = self._x[None, ..., :nh], self._x[None, ..., nh : 2 * nh]  # (1, L, m, N)
        osc = np.sum(self._cos_sel[:, None] * c - self._sin_sel[:, None] * s, axis=-1)  # (R, L, m)
        self._sel_buf[self._sel_i] = self._g_sel[..., None] * osc + self._x[None, ..., -1]

    def _score_levels(self, y: np.ndarray, steps: int) -> None:
        """Advance the forecast queue by ``steps`` samples, score the forecasts that are due, and
        move each reference horizon's weights towards its currently best filter.

        All filters are scored on the same samples, so the measurement noise (common to every
        filter's error) cancels in the comparison: the argmin is reliable even when the noise
        dominates every MSE, where MSE-ratio weights would barely discriminate.
        """
        n_ring = self._sel_buf.shape[0]
        if steps != 1:  # a gap: the queued forecasts no longer match sample slots
            self._sel_buf[:] = np.nan
            self._sel_i = (self._sel_i + 1) % n_ring
            return
        self._sel_i = (self._sel_i + 1) % n_ring
        r_idx = np.arange(self._h_sel.size)
        due = self._sel_buf[(self._sel_i - self._n_sel_arr) % n_ring, r_idx]  # (R, L, m)
        ok = np.all(np.isfinite(due), axis=(1, 2))  # (R,)
        if np.any(ok):
            err2 = (due[ok] - y) ** 2
            first = self._n_scored[ok] == 0
            mse = self._mse[ok]
            mse = np.where(first[:, None, None], err2, mse + self._alpha_sel * (err2 - mse))
            self._mse[ok] = mse
            self._n_scored[ok] += 1
            best = np.argmin(mse, axis=1)  # (R', m)
            target = np.zeros_like(mse)
            np.put_along_axis(target, best[:, None, :], 1.0, axis=1)
            self._w[ok] += self._alpha_x * (target - self._w[ok])
        self._sel_buf[self._sel_i] = np.nan

    def _identify_channel(self, ch: int) -> None:
        """Re-identify one channel's frequencies (Eq. 10), then hand over or initialise its states."""
        cfg = self.config
        assert self._buf is not None
        nh = cfg.n_harmonics
        win = self._buf.last(self._cap)
        xc = win[:, ch]
        h = identify_harmonics(
            xc,
            self.sample_dt_s,
            nh,
            zero_pad=cfg.zero_pad,
            window=cfg.window,
            f_min_hz=cfg.f_min_hz,
            f_max_hz=cfg.f_max_hz,
            min_peak_rel=cfg.min_peak_rel,
            min_separation_bins=cfg.min_separation_bins,
        )
        self._sig_var[ch] = max(float(np.var(xc)), 1e-300)
        order = np.argsort(h.freq_hz)
        n_new = order.size
        f_new = np.zeros(nh)
        f_new[:n_new] = refine_frequencies(
            xc, self.sample_dt_s, h.freq_hz[order], 0.5 * h.resolution_hz, cfg.refine_iters
        )
        amp = np.zeros(nh)
        amp[:n_new] = h.amp[order]
        old_act = self._active[ch]
        f_old = self._freq[ch]
        if self._identified[ch]:
            n_old = int(old_act.sum())
            if n_old == n_new and (
                n_new == 0
                or np.max(np.abs(f_new[:n_new] - f_old[:n_old]))
                <= cfg.retune_tol_bins * h.resolution_hz
            ):
                return  # hysteresis: keep frequencies, states and gains
            x_new = np.stack(
                [
                    reproject(
                        f_old[old_act],
                        np.concatenate([xl[:nh][old_act], xl[nh : 2 * nh][old_act], xl[-1:]]),
                        f_new[:n_new],
                        cfg.handover_span_s,
                        match_tol_hz=h.resolution_hz,
                        ridge=cfg.handover_ridge,
                    )
                    for xl in self._x[:, ch]
                ]
            )
            self.n_handovers += 1
        else:
            x0 = ls_fit_state(xc, self.sample_dt_s, f_new[:n_new])
            x_new = np.tile(x0, (self._q.size, 1))
            self._identified[ch] = True
            self._innov_var[ch] = 0.0
        self._freq[ch] = f_new
        self._terms.clear()
        self._amp_fft[ch] = amp
        self._active[ch] = f_new > 0.0
        self._x[:, ch] = 0.0
        self._x[:, ch, :n_new] = x_new[:, :n_new]
        self._x[:, ch, nh : nh + n_new] = x_new[:, n_new : 2 * n_new]
        self._x[:, ch, -1] = x_new[:, -1]
        self._k[:, ch] = self._gain(f_new, amp)
        self._rot_dt = -1.0
        self._set_selection_rotation()

    def _horizon_terms(self, horizons_s: np.ndarray) -> tuple[np.ndarray, ...]:
        """What the forecast at a horizon set needs besides the state: cos/sin(2π f h) (m, N, k),
        the decays g (L, k), and the weight interpolation (i0 (k,), a (k,), or none with a
        single reference horizon). Cached per horizon set (the Path's and the shrink's are the
        same every call) until a hand-over changes the frequencies."""
        key = horizons_s.tobytes()
        terms = self._terms.get(key)
        if terms is None:
            wh = 2.0 * np.pi * self._freq[:, :, None] * horizons_s[None, None, :]  # (m, N, k)
            g = np.exp(-horizons_s[None, :] / self._tau[:, None])  # (L, k) decay
            lh = np.log(np.maximum(horizons_s, 1e-6))
            lr = np.log(self._h_sel)
            if lr.size == 1:
                i0 = a = np.zeros(0)
            else:
                pos = np.clip(np.interp(lh, lr, np.arange(lr.size)), 0.0, lr.size - 1.0)
                i0 = np.minimum(pos.astype(int), lr.size - 2)
                a = pos - i0
            terms = (np.cos(wh), np.sin(wh), g, i0, a)
            if len(self._terms) >= 8:  # a caller with ever-changing horizons: keep a few
                self._terms.clear()
            self._terms[key] = terms
        return terms

    def _horizon_weights(self, i0: np.ndarray, a: np.ndarray, k: int) -> np.ndarray:
        """(L, m, k) filter weights at k horizons: linear in log h between the reference
        horizons, constant outside them (i0, a from :meth:`_horizon_terms`)."""
        if self._h_sel.size == 1:
            return np.repeat(self._w[0][..., None], k, axis=-1)
        return self._w[i0].transpose(1, 2, 0) * (1.0 - a) + self._w[i0 + 1].transpose(1, 2, 0) * a

    def _predict(self, horizons_s: np.ndarray) -> np.ndarray:
        if self._m == 0 or not np.any(self._identified):
            return self._persistence(horizons_s)
        cw, sw, g, i0, a = self._horizon_terms(horizons_s)
        yl = self._level_forecasts(cw, sw, g)  # (L, m, k), Eq. 24-25
        out = np.sum(self._horizon_weights(i0, a, horizons_s.size) * yl, axis=0).T  # (k, m)
        if not np.all(self._identified):
            out[:, ~self._identified] = self._persistence(horizons_s)[:, ~self._identified]
        return out

    # -- introspection (tests, diagnostics) ------------------------------------------------------
    def amplitudes_phases(self) -> tuple[np.ndarray, np.ndarray]:
        """Eq. 19-23: (m, N) amplitudes ``sqrt(c²+s²)`` and phases ``atan2(s, c)`` at t_last
        (state blended with the shortest reference horizon's weights)."""
        nh = self.config.n_harmonics
        xb = np.einsum('lm,lmn->mn', self._w[0], self._x)
        c, s = xb[:, :nh], xb[:, nh : 2 * nh]
        return np.hypot(c, s), np.arctan2(s, c)

    @property
    def offset(self) -> np.ndarray:
        """(m,) slow offset ρ(t_last) (blend, as :meth:`amplitudes_phases`)."""
        return np.einsum('lm,lm->m', self._w[0], self._x[..., -1])

    def gain_matrices(self, channel: int = 0, level: int = 0) -> dict[str, np.ndarray]:
        """A, C, Q, R, K, P of a channel's current active model (relative units) for one filter."""
        act = self._active[channel]
        g = float(self._decay[level])
        f_act, qm, r = self._model(
            self._freq[channel], self._amp_fft[channel], float(self._q[level])
        )
        k, p = observer_gain(f_act, self.sample_dt_s, qm, r, g)
        a, c = oscillator_model(f_act, self.sample_dt_s, g)
        nh = self.config.n_harmonics
        used = np.concatenate([np.flatnonzero(act), nh + np.flatnonzero(act), [2 * nh]])
        assert np.allclose(self._k[level, channel][used], k)
        return {'A': a, 'C': c, 'Q': qm, 'R': np.array([[r]]), 'K': k, 'P': p}
