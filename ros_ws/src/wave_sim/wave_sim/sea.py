"""Irregular sea: presets, configuration, random-phase wave field and measured records.

The sea surface is a sum of n linear deep-water wave components (Airy waves)::

    η(t, x, y) = Σᵢ aᵢ cos(ωᵢ t − kᵢ (x cos θᵢ + y sin θᵢ) + φᵢ),   kᵢ = ωᵢ²/g

with θᵢ the direction each component travels toward (world frame, θ = 0 → +x), φᵢ uniform
random phases. Frequencies are drawn by *stratified sampling of the spectrum*: the energy band
[F⁻¹(ε_lo), F⁻¹(ε_hi)] (F the normalised cumulative energy) is cut into n strata of equal energy
and one frequency is drawn uniformly in energy inside each stratum. All components then carry
equal energy aᵢ²/2 = m0_band/n, and the frequencies are incommensurate, so the record has no
repetition period (an equally spaced grid Δω repeats after 2π/Δω, e.g. 575 s for 256 components
over 0.2-3 rad/s). Short-crested seas draw one direction per component from the cos-2s
spreading function D(θ) ∝ cos^(2s)((θ − θ0)/2) (single-summation method).

A measured record (CSV ``t_s,heave_m[,roll_deg,pitch_deg]``) can replace the synthetic sea; it
is interpolated by a not-a-knot cubic spline (C², handles irregular steps), which keeps the
variance of a sampled swell within O((ωΔt)⁴) where linear interpolation loses a fraction
≈ (1 − ρ₁)/3 (ρ₁ the lag-1 autocorrelation: 1.4% of std for the 1.28 Hz buoy record).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import cumulative_trapezoid
from scipy.interpolate import CubicSpline
from scipy.special import gammaln

from wave_sim.spectra import SPECTRA, G, ittc_single_tp, spectrum
from wavecomp_common.config import ConfigError, param, validate


class SeaError(ConfigError):
    """The sea configuration or a measured record is invalid."""


class SeaPreset(NamedTuple):
    """A named sea state: significant wave height [m], peak period [s], description, source."""

    hs_m: float
    tp_s: float
    description: str
    source: str


_BEAUFORT_SRC = (
    'WMO/Met Office Beaufort scale, "probable height of waves" (well-developed wind '
    'waves of the open sea); Tp = 5.00·√Hs, the peak of the fully developed ITTC/PM '
    'spectrum (spectra.ittc_single_tp)'
)
_WMO_SRC = (
    'WMO Code Table 3700 (state of the sea), Hs = middle of the band; Tp = 5.00·√Hs '
    '(fully developed ITTC/PM peak, spectra.ittc_single_tp)'
)
_CALM_TP_S = 1.0  # nominal: calm presets have no waves, Tp only sets the frequency grid


def _preset(hs: float, desc: str, src: str) -> SeaPreset:
    tp = round(ittc_single_tp(hs), 2) if hs > 0.0 else _CALM_TP_S
    return SeaPreset(hs, tp, desc, src)


#: Beaufort 0-8 (probable wave height, Met Office/WMO) and WMO sea-state codes 0-6 (band middle).
PRESETS: dict[str, SeaPreset] = {
    'beaufort_0': _preset(0.0, 'calm, sea like a mirror', _BEAUFORT_SRC),
    'beaufort_1': _preset(0.1, 'light air, ripples', _BEAUFORT_SRC),
    'beaufort_2': _preset(0.2, 'light breeze, small wavelets', _BEAUFORT_SRC),
    'beaufort_3': _preset(0.6, 'gentle breeze, large wavelets', _BEAUFORT_SRC),
    'beaufort_4': _preset(
        1.0, 'moderate breeze, small waves (the paper\'s "fourth level wind")', _BEAUFORT_SRC
    ),
    'beaufort_5': _preset(2.0, 'fresh breeze, moderate waves', _BEAUFORT_SRC),
    'beaufort_6': _preset(3.0, 'strong breeze, large waves', _BEAUFORT_SRC),
    'beaufort_7': _preset(4.0, 'near gale, sea heaps up', _BEAUFORT_SRC),
    'beaufort_8': _preset(5.5, 'gale, moderately high waves', _BEAUFORT_SRC),
    'wmo_0': _preset(0.0, 'calm (glassy), 0 m', _WMO_SRC),
    'wmo_1': _preset(0.05, 'calm (rippled), 0-0.1 m', _WMO_SRC),
    'wmo_2': _preset(0.3, 'smooth (wavelets), 0.1-0.5 m', _WMO_SRC),
    'wmo_3': _preset(0.875, 'slight, 0.5-1.25 m', _WMO_SRC),
    'wmo_4': _preset(1.875, 'moderate, 1.25-2.5 m', _WMO_SRC),
    'wmo_5': _preset(3.25, 'rough, 2.5-4 m', _WMO_SRC),
    'wmo_6': _preset(5.0, 'very rough, 4-6 m', _WMO_SRC),
}

#: Energy quantiles of the automatic frequency band (0.1% cut at each end: Hs 0.1% low).
AUTO_BAND_QUANTILES = (0.001, 0.999)


@dataclass(frozen=True)
class SeaConfig:
    """Sea state and how the wave field is synthesised (or read from a record)."""

    preset: str = param(
        'beaufort_4',
        unit='',
        doc='named sea state (Beaufort/WMO) or custom',
        choices=(*PRESETS, 'custom'),
    )
    spectrum: str = param(
        'ittc_single', doc='wave spectrum (ittc_single is the paper Eq. 26)', choices=SPECTRA
    )
    hs_m: float = param(0.0, 0.0, 20.0, 'm', 'significant wave height; 0 = the preset value')
    tp_s: float = param(
        0.0, 0.0, 30.0, 's', 'peak period; 0 = the preset value (ittc_single: from Hs)'
    )
    gamma: float = param(3.3, 1.0, 7.0, '', 'JONSWAP peak enhancement factor')
    sigma_a: float = param(0.07, 0.01, 0.5, '', 'JONSWAP width below the peak')
    sigma_b: float = param(0.09, 0.01, 0.5, '', 'JONSWAP width above the peak')
    n_components: int = param(256, 16, 8192, '', 'number of wave components')
    omega_min_rad_s: float = param(
        0.0, 0.0, 50.0, 'rad/s', 'lower band edge; 0 = auto (0.1% energy quantile)'
    )
    omega_max_rad_s: float = param(
        0.0, 0.0, 50.0, 'rad/s', 'upper band edge; 0 = auto (99.9% energy quantile)'
    )
    spreading_s: float = param(0.0, 0.0, 100.0, '', 'cos-2s spreading exponent; 0 = long-crested')
    direction_deg: float = param(
        0.0, -360.0, 360.0, 'deg', 'mean direction the waves travel toward (0 = +x)'
    )
    record_csv: str = param(
        '', doc='measured record CSV (t_s,heave_m[,roll_deg,pitch_deg]); replaces the synthetic sea'
    )
    record_start_s: float = param(0.0, 0.0, 1.0e7, 's', 'record time at sim time 0')
    record_column: str = param('heave_m', doc='record column used as heave')
    record_scale: float = param(
        1.0,
        0.001,
        100.0,
        '',
        'length scale applied to the record: heave x record_scale (angles as recorded)',
    )
    record_froude: bool = param(
        False,
        doc='Froude-scale time too: periods x sqrt(record_scale), heave rates x sqrt(record_scale), '
        'angle rates / sqrt(record_scale)',
    )

    def __post_init__(self) -> None:
        try:
            validate(self)
        except ConfigError as exc:
            raise SeaError(str(exc)) from None
        if self.spectrum == 'ittc_single' and self.tp_s > 0.0:
            msg = (
                f'tp_s: {self.tp_s!r} is not used by spectrum ittc_single (its peak period '
                f'follows from Hs); set tp_s to 0 or choose another spectrum'
            )
            raise SeaError(msg)
        if self.preset == 'custom':
            if self.hs_m <= 0.0:
                msg = f'hs_m: {self.hs_m!r} must be > 0 with preset custom; allowed (0, 20] m'
                raise SeaError(msg)
            if self.spectrum != 'ittc_single' and self.tp_s <= 0.0:
                msg = (
                    f'tp_s: {self.tp_s!r} must be > 0 with preset custom and spectrum '
                    f'{self.spectrum}; allowed (0, 30] s'
                )
                raise SeaError(msg)
        lo, hi = self.omega_min_rad_s, self.omega_max_rad_s
        if lo > 0.0 and hi > 0.0 and lo >= hi:
            msg = f'omega_min_rad_s ({lo}) must be < omega_max_rad_s ({hi})'
            raise SeaError(msg)


def resolved_hs_tp(cfg: SeaConfig) -> tuple[float, float]:
    """(Hs [m], Tp [s]) of a config: overrides, else the preset; ittc_single's Tp from Hs."""
    if cfg.preset == 'custom':
        hs, tp = cfg.hs_m, cfg.tp_s
    else:
        p = PRESETS[cfg.preset]
        hs = cfg.hs_m if cfg.hs_m > 0.0 else p.hs_m
        tp = cfg.tp_s if cfg.tp_s > 0.0 else p.tp_s
    if cfg.spectrum == 'ittc_single':
        tp = ittc_single_tp(hs) if hs > 0.0 else PRESETS.get(cfg.preset, PRESETS['beaufort_0']).tp_s
    return hs, tp


def _spreading_inverse_cdf(s: float, u: np.ndarray) -> np.ndarray:
    """Angles Δθ ∈ (−π, π] [rad] with density ∝ cos^(2s)(Δθ/2), by inverse CDF of ``u`` ∈ [0, 1)."""
    th = np.linspace(-math.pi, math.pi, 8193)
    # log density avoids underflow for large s
    logd = 2.0 * s * np.log(np.maximum(np.cos(th / 2.0), 1e-300))
    d = np.exp(logd - logd.max())
    cdf = cumulative_trapezoid(d, th, initial=0.0)
    cdf /= cdf[-1]
    keep = np.concatenate([[True], np.diff(cdf) > 0.0])
    return np.interp(u, cdf[keep], th[keep])


def spreading_function(theta: ArrayLike, s: float) -> np.ndarray:
    """Normalised cos-2s spreading D(Δθ) = C(s) cos^(2s)(Δθ/2) [1/rad], ∫ D dΔθ = 1 over (−π, π].

    C(s) = Γ(s+1)² 2^(2s−1) / (π Γ(2s+1)) (Longuet-Higgins et al. 1963).
    """
    th = np.asarray(theta, dtype=float)
    logc = (
        2.0 * gammaln(s + 1.0)
        + (2.0 * s - 1.0) * math.log(2.0)
        - math.log(math.pi)
        - gammaln(2.0 * s + 1.0)
    )
    return np.exp(logc) * np.abs(np.cos(th / 2.0)) ** (2.0 * s)


_CHUNK = 1 << 21  # max (samples × components) per evaluation block (≈ 16 MB of float64)


class WaveField:
    """A realised linear wave field: n deep-water components.

    Attributes (all shape (n,)): ``amplitudes`` aᵢ [m], ``omegas`` ωᵢ [rad/s], ``phases`` φᵢ [rad],
    ``directions`` θᵢ [rad] (direction of travel in world, 0 → +x), ``wavenumbers`` kᵢ = ωᵢ²/g
    [rad/m]. ``band`` is the (lo, hi) frequency band [rad/s] the components were drawn from.
    """

    def __init__(
        self,
        amplitudes: ArrayLike,
        omegas: ArrayLike,
        phases: ArrayLike,
        directions: ArrayLike | float = 0.0,
        target: Callable[[np.ndarray], np.ndarray] | None = None,
        band: tuple[float, float] | None = None,
    ) -> None:
        a = np.atleast_1d(np.asarray(amplitudes, dtype=float))
        w = np.atleast_1d(np.asarray(omegas, dtype=float))
        p = np.atleast_1d(np.asarray(phases, dtype=float))
        d = np.broadcast_to(np.asarray(directions, dtype=float), a.shape).copy()
        if a.ndim != 1 or w.shape != a.shape or p.shape != a.shape:
            msg = f'amplitudes, omegas, phases must be 1-D of equal length, got {a.shape}, {w.shape}, {p.shape}'
            raise SeaError(msg)
        if not (
            np.all(np.isfinite(a))
            and np.all(np.isfinite(w))
            and np.all(np.isfinite(p))
            and np.all(np.isfinite(d))
        ):
            raise SeaError('wave components must be finite')
        if np.any(a < 0.0) or np.any(w <= 0.0):
            raise SeaError('wave amplitudes must be >= 0 and frequencies > 0 rad/s')
        self.amplitudes, self.omegas, self.phases, self.directions = a, w, p, d
        self.wavenumbers = w**2 / G
        self._target = target
        self.band = band if band is not None else (float(w.min()), float(w.max()))

    @classmethod
    def from_config(cls, cfg: SeaConfig, seed: int) -> WaveField:
        """Synthesise the field of ``cfg`` with ``np.random.default_rng(seed)``.

        Draw order (fixed, so a seed reproduces the field): frequency jitter (n), phases (n),
        directions (n, only if spreading_s > 0).
        """
        hs, tp = resolved_hs_tp(cfg)
        rng = np.random.default_rng(seed)

        def target(om: np.ndarray) -> np.ndarray:
            return spectrum(cfg.spectrum, om, hs, tp, cfg.gamma, cfg.sigma_a, cfg.sigma_b)

        # Calm sea: zero amplitudes, the grid follows a unit-Hs PM shape at the nominal Tp.
        shape = target if hs > 0.0 else (lambda om: spectrum('pierson_moskowitz', om, 1.0, tp))
        wp = 2.0 * math.pi / tp
        lo = cfg.omega_min_rad_s if cfg.omega_min_rad_s > 0.0 else wp / 4.0
        hi = cfg.omega_max_rad_s if cfg.omega_max_rad_s > 0.0 else 40.0 * wp
        # [ωp/4, 40ωp] holds all but 1e-7 of an ω⁻⁵-tailed spectrum's energy (F = exp(−1.25(ωp/ω)⁴))
        grid = np.geomspace(min(lo, wp / 4.0), max(hi, 40.0 * wp), 40001)
        e = cumulative_trapezoid(shape(grid), grid, initial=0.0)
        keep = np.concatenate([[True], np.diff(e) > 0.0])
        g_k, e_k = grid[keep], e[keep]
        total = e_k[-1]
        e_lo = (
            float(np.interp(cfg.omega_min_rad_s, g_k, e_k))
            if cfg.omega_min_rad_s > 0.0
            else AUTO_BAND_QUANTILES[0] * total
        )
        e_hi = (
            float(np.interp(cfg.omega_max_rad_s, g_k, e_k))
            if cfg.omega_max_rad_s > 0.0
            else AUTO_BAND_QUANTILES[1] * total
        )
        if e_hi <= e_lo:
            msg = (
                f'omega band [{cfg.omega_min_rad_s}, {cfg.omega_max_rad_s}] rad/s holds no wave energy '
                f'of the spectrum (peak {wp:.3f} rad/s)'
            )
            raise SeaError(msg)
        n = cfg.n_components
        strata = e_lo + (np.arange(n) + rng.uniform(0.0, 1.0, n)) * (e_hi - e_lo) / n
        omegas = np.interp(strata, e_k, g_k)
        band = (float(np.interp(e_lo, e_k, g_k)), float(np.interp(e_hi, e_k, g_k)))
        amp = math.sqrt(2.0 * (e_hi - e_lo) / n) if hs > 0.0 else 0.0
        phases = rng.uniform(0.0, 2.0 * math.pi, n)
        theta0 = math.radians(cfg.direction_deg)
        if cfg.spreading_s > 0.0:
            directions = theta0 + _spreading_inverse_cdf(cfg.spreading_s, rng.uniform(0.0, 1.0, n))
        else:
            directions = np.full(n, theta0)
        return cls(np.full(n, amp), omegas, phases, directions, target=target, band=band)

    @property
    def n(self) -> int:
        """Number of components."""
        return int(self.amplitudes.size)

    @property
    def hs_m(self) -> float:
        """Significant wave height of the realised field, 4√(Σ aᵢ²/2) [m]."""
        return 4.0 * math.sqrt(float(np.sum(self.amplitudes**2)) / 2.0)

    def target_spectrum(self, omega: ArrayLike) -> np.ndarray:
        """The spectrum S(ω) [m²·s/rad] the field was drawn from (shape of ``omega``)."""
        if self._target is None:
            raise SeaError(
                'this wave field was built from component arrays and has no target spectrum'
            )
        return self._target(np.asarray(omega, dtype=float))

    def _sum(
        self, t: ArrayLike, x: ArrayLike, y: ArrayLike, coef: np.ndarray, sine: bool
    ) -> np.ndarray:
        """Σᵢ coefᵢ·{cos|sin}(ωᵢt − kᵢ(x cosθᵢ + y sinθᵢ) + φᵢ), broadcast over t, x, y."""
        tt, xx, yy = np.broadcast_arrays(
            np.asarray(t, dtype=float), np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        )
        shape = tt.shape
        tf, xf, yf = tt.ravel(), xx.ravel(), yy.ravel()
        kx = self.wavenumbers * np.cos(self.directions)
        ky = self.wavenumbers * np.sin(self.directions)
        out = np.empty(tf.size)
        step = max(1, _CHUNK // max(self.n, 1))
        fn = np.sin if sine else np.cos
        for i in range(0, tf.size, step):
            s = slice(i, i + step)
            ph = (
                np.outer(tf[s], self.omegas)
                - np.outer(xf[s], kx)
                - np.outer(yf[s], ky)
                + self.phases
            )
            out[s] = fn(ph) @ coef
        return out.reshape(shape)

    def elevation(self, t: ArrayLike, x: ArrayLike = 0.0, y: ArrayLike = 0.0) -> np.ndarray:
        """Surface elevation η(t, x, y) [m] (world frame, z up); shape of broadcast(t, x, y)."""
        return self._sum(t, x, y, self.amplitudes, sine=False)

    def slopes(
        self, t: ArrayLike, x: ArrayLike = 0.0, y: ArrayLike = 0.0
    ) -> tuple[np.ndarray, np.ndarray]:
        """Surface slopes (∂η/∂x, ∂η/∂y) [-] in world axes, each of shape broadcast(t, x, y).

        ∂η/∂x = Σ aᵢ kᵢ cos θᵢ · sin(ωᵢt − kᵢ·x + φᵢ), likewise y with sin θᵢ.
        """
        ak = self.amplitudes * self.wavenumbers
        return (
            self._sum(t, x, y, ak * np.cos(self.directions), sine=True),
            self._sum(t, x, y, ak * np.sin(self.directions), sine=True),
        )


# --------------------------------------------------------------------------- measured records


class MeasuredRecord(NamedTuple):
    """A measured deck/sea record: times [s] (strictly increasing), heave [m], roll/pitch [rad] or None."""

    t_s: np.ndarray
    heave_m: np.ndarray
    roll_rad: np.ndarray | None
    pitch_rad: np.ndarray | None

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])

    @property
    def median_rate_hz(self) -> float:
        """1 / median sample step [Hz]."""
        return float(1.0 / np.median(np.diff(self.t_s)))


def load_record(path: str | Path, column: str = 'heave_m') -> MeasuredRecord:
    """Read a CSV record with a header line: ``t_s,<column>[,roll_deg,pitch_deg]`` (any column order).

    Irregular steps are kept (the Waverider file has 0.78-2.34 s steps at its half-hour file
    boundaries); times must be strictly increasing and values finite.

    Raises:
        SeaError: missing file or column, unparsable rows, non-increasing times, < 4 samples.
    """
    p = Path(path)
    try:
        with p.open('r', encoding='utf-8') as fh:
            header = fh.readline()
    except OSError as exc:
        msg = f'record_csv: cannot read {str(p)!r}: {exc.strerror or exc}'
        raise SeaError(msg) from None
    names = [h.strip() for h in header.strip().split(',')]
    for need in ('t_s', column):
        if need not in names:
            msg = f'record_csv {str(p)!r}: header {names} has no column {need!r}'
            raise SeaError(msg)
    want = ['t_s', column] + [c for c in ('roll_deg', 'pitch_deg') if c in names]
    try:
        data = np.loadtxt(
            p, delimiter=',', skiprows=1, usecols=[names.index(c) for c in want], ndmin=2
        )
    except ValueError as exc:
        msg = f'record_csv {str(p)!r}: unparsable data ({exc})'
        raise SeaError(msg) from None
    if data.shape[0] < 4:
        msg = f'record_csv {str(p)!r}: needs at least 4 samples, has {data.shape[0]}'
        raise SeaError(msg)
    if not np.all(np.isfinite(data)):
        row = int(np.argwhere(~np.isfinite(data))[0, 0])
        msg = f'record_csv {str(p)!r}: non-finite value on line {row + 2}'
        raise SeaError(msg)
    t = data[:, 0]
    bad = np.flatnonzero(np.diff(t) <= 0.0)
    if bad.size:
        msg = (
            f'record_csv {str(p)!r}: t_s not strictly increasing at line {bad[0] + 3} '
            f'({t[bad[0]]} -> {t[bad[0] + 1]})'
        )
        raise SeaError(msg)
    cols = dict(zip(want, data.T))
    roll = np.radians(cols['roll_deg']) if 'roll_deg' in cols else None
    pitch = np.radians(cols['pitch_deg']) if 'pitch_deg' in cols else None
    return MeasuredRecord(t.copy(), cols[column].copy(), roll, pitch)


class RecordInterpolator:
    """Continuous-time view of a record: not-a-knot cubic splines through the samples.

    ``values(t)`` → (..., 3) [heave_m, roll_rad, pitch_rad] (missing roll/pitch → 0) and
    ``rates(t)`` → the spline's analytic derivative, at record times t [s]. Outside the record
    [t0, t1] the end values are held with zero rate (no polynomial extrapolation), so a
    predictor looking a little past either end gets a bounded answer; ``covers(t)`` tells.
    """

    def __init__(self, record: MeasuredRecord) -> None:
        self.record = record
        self.t0, self.t1 = float(record.t_s[0]), float(record.t_s[-1])
        self._splines = [
            CubicSpline(record.t_s, v) if v is not None else None
            for v in (record.heave_m, record.roll_rad, record.pitch_rad)
        ]

    def covers(self, t: ArrayLike) -> bool:
        """True if every record time in t lies inside [t0, t1]."""
        tt = np.asarray(t, dtype=float)
        return bool(tt.size == 0 or (np.min(tt) >= self.t0 and np.max(tt) <= self.t1))

    def _eval(self, t: ArrayLike, nu: int) -> np.ndarray:
        tt = np.asarray(t, dtype=float)
        tc = np.clip(tt, self.t0, self.t1)
        out = np.zeros(tt.shape + (3,))
        for i, sp in enumerate(self._splines):
            if sp is not None:
                out[..., i] = sp(tc, nu)
        if nu:
            out[(tt < self.t0) | (tt > self.t1)] = 0.0
        return out

    def values(self, t: ArrayLike) -> np.ndarray:
        """[heave_m, roll_rad, pitch_rad] at record times t, shape t.shape + (3,)."""
        return self._eval(t, 0)

    def rates(self, t: ArrayLike) -> np.ndarray:
        """Time derivatives [m/s, rad/s, rad/s] at record times t, shape t.shape + (3,)."""
        return self._eval(t, 1)


def resample(
    record: MeasuredRecord,
    rate_hz: float,
    start_s: float | None = None,
    duration_s: float | None = None,
) -> MeasuredRecord:
    """Resample a record onto a uniform grid t = start + i/rate by cubic-spline interpolation.

    Args:
        record: the measured record.
        rate_hz: output sample rate [Hz].
        start_s: first output time [s] (default: the record start).
        duration_s: output span [s] (default: to the record end).
    """
    if rate_hz <= 0.0:
        msg = f'rate_hz must be > 0, got {rate_hz!r}'
        raise SeaError(msg)
    interp = RecordInterpolator(record)
    t0 = interp.t0 if start_s is None else float(start_s)
    span = (interp.t1 - t0) if duration_s is None else float(duration_s)
    n = int(math.floor(span * rate_hz + 1e-9)) + 1
    t = t0 + np.arange(n) / rate_hz
    if not interp.covers(t):
        msg = f'resample span {t0}..{t[-1]} s is outside the record [{interp.t0}, {interp.t1}] s'
        raise SeaError(msg)
    v = interp.values(t)
    return MeasuredRecord(
        t,
        v[:, 0],
        v[:, 1] if record.roll_rad is not None else None,
        v[:, 2] if record.pitch_rad is not None else None,
    )
