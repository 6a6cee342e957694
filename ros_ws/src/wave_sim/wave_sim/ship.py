"""Deck motion of the ship: [heave_m, roll_rad, pitch_rad] as a pure, vectorised function of time.

Frames and signs (REP-103): the ship's reference point moves at speed U along its world heading
ψ = direction_deg + heading_deg (ship axes x forward, y to port, z up). Roll φ > 0 lowers the
starboard side, pitch θ > 0 lowers the bow (right-hand rotations about x and y). The heading is
*relative to the waves*: μ = ψ − θ_wave, 180° = head seas (waves meet the bow), 90° = beam seas
from port (waves travel to starboard), 0° = following seas. Component i is met at the encounter frequency

    ω_e,i = ωᵢ − kᵢ U cos μᵢ                                  (kᵢ = ωᵢ²/g, deep water)

and has body-axis wavenumbers kx = k cos μ (along the ship), ky = −k sin μ (to port), so near the
ship the surface is η = Σ Re{aᵢ e^{j(ω_e,i t + φᵢ)} e^{−j(kx x + ky y)}}.

``direct`` mode (the paper's wave platform): heave = η at the moving reference point, and the
deck lies in the tangent plane of the surface there: with body slopes sx = ∂η/∂x, sy = ∂η/∂y,
θ = −atan(sx), φ = asin(sy/√(1+sx²+sy²)) (exact for R = Rz(ψ)·Ry(θ)·Rx(φ)). The point slope is
dominated by short waves (its variance grows like ln ω_max for an ω⁻⁵ tail): at Beaufort 4 its
rate exceeds the wave platform's 20°/s; ``direct_footprint=True`` uses the least-squares plane
over the L × B waterplane (factors below) for roll/pitch instead; heave stays the point value.

``vessel`` mode: linear response. Each component's excitation is the least-squares plane of the
wave over the rectangular waterplane L × B (quasi-static Froude-Krylov averaging):

    heave:  a · sinc(kx L/2) · sinc(ky B/2)
    pitch:  j kx a · Gs(kx L/2) · sinc(ky B/2)          (= −mean slope along x)
    roll:  −j ky a · Gs(ky B/2) · sinc(kx L/2)          (=  mean slope along y)

with sinc(u) = sin(u)/u and Gs(u) = 3(sin u − u cos u)/u³ (both → 1 for waves long against the
hull; ``hull_averaging=False`` sets them to 1). The excitation passes through a second-order RAO
at the encounter frequency, unit static gain (a long wave is followed exactly):

    H(ω_e) = ωn² / (ωn² − ω_e² + 2j ζ ωn ω_e),   ωn = 2π/T_n

so |H| = 1/√((1−r²)² + (2ζr)²), arg H = −atan2(2ζr, 1−r²), r = ω_e/ωn. Evaluating H at signed ω_e
(following seas can give ω_e < 0) is correct because H(−ω) = conj H(ω). Heave, roll and pitch are
uncoupled; no Smith (depth) correction, no speed-dependent damping.

With ``sea.record_csv`` set the deck follows the measured record instead (heave from the record
column, roll/pitch from ``roll_deg``/``pitch_deg`` if present, else 0), cubic-spline interpolated
at record time record_start_s + t; the vessel RAOs are NOT applied to a record (a buoy record is
already a motion, not a wave input), in either mode. Past either end of the record the end value
is held (zero rate); ``duration_s`` and ``covers(t)`` let a caller stop or warn.

A record can be scaled to a platform (``sea.record_scale`` = λ): heave × λ, angles as recorded.
With ``sea.record_froude`` time is Froude-scaled as well (a model basin's law: equal Froude
number U/√(gL)), so sim time t reads record time record_start_s + t/√λ: periods × √λ, heave rates
× √λ, accelerations × 1 (g is not scaled), angle rates / √λ. Without it only the amplitude changes:
the periods stay the sea's, heave rates × λ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import cumulative_trapezoid
from scipy.signal import welch

from wave_sim.sea import (
    MeasuredRecord,
    RecordInterpolator,
    SeaConfig,
    SeaError,
    WaveField,
    load_record,
    resolved_hs_tp,
)
from wave_sim.spectra import G, pierson_moskowitz
from wavecomp_common.config import ConfigError, param, validate

KNOT_MPS = 1852.0 / 3600.0  #: one knot [m/s]


class ShipError(ConfigError):
    """The ship configuration is invalid."""


@dataclass(frozen=True)
class ShipConfig:
    """Deck motion model and the default vessel (a ~30 m patrol boat, see docs/sea_and_ship.md)."""

    mode: str = param(
        'vessel',
        doc='vessel: linear RAO response; direct: deck follows the surface (wave platform)',
        choices=('vessel', 'direct'),
    )
    speed_kn: float = param(8.0, 0.0, 40.0, 'kn', 'ship speed through the water')
    heading_deg: float = param(
        150.0,
        -360.0,
        360.0,
        'deg',
        'heading relative to the waves: 180 head, 90 beam, 0 following seas',
    )
    length_m: float = param(30.0, 1.0, 400.0, 'm', 'waterline length (hull averaging)')
    beam_m: float = param(7.0, 0.5, 80.0, 'm', 'waterline beam (hull averaging)')
    heave_period_s: float = param(3.2, 0.5, 30.0, 's', 'heave natural period')
    heave_damping: float = param(0.25, 0.01, 2.0, '', 'heave damping ratio')
    roll_period_s: float = param(6.0, 0.5, 40.0, 's', 'roll natural period')
    roll_damping: float = param(0.10, 0.01, 2.0, '', 'roll damping ratio (incl. bilge keels)')
    pitch_period_s: float = param(3.4, 0.5, 30.0, 's', 'pitch natural period')
    pitch_damping: float = param(0.25, 0.01, 2.0, '', 'pitch damping ratio')
    hull_averaging: bool = param(
        True, doc='vessel mode: average the wave over the L x B waterplane (sinc factors)'
    )
    direct_footprint: bool = param(
        False,
        doc='direct mode: roll/pitch from the least-squares plane over L x B instead of the point slope',
    )

    def __post_init__(self) -> None:
        try:
            validate(self)
        except ConfigError as exc:
            raise ShipError(str(exc)) from None

    @property
    def speed_mps(self) -> float:
        """U [m/s]."""
        return self.speed_kn * KNOT_MPS


def second_order_rao(omega_e: ArrayLike, period_s: float, damping: float) -> np.ndarray:
    """H(ω_e) = ωn²/(ωn² − ω_e² + 2jζωnω_e), ωn = 2π/period_s: complex, shape of ``omega_e``."""
    wn = 2.0 * math.pi / period_s
    w = np.asarray(omega_e, dtype=float)
    return wn**2 / (wn**2 - w**2 + 2j * damping * wn * w)


def _sinc(u: np.ndarray) -> np.ndarray:
    """sin(u)/u (np.sinc is sin(πx)/(πx))."""
    return np.sinc(u / math.pi)


def _plane_slope_factor(u: np.ndarray) -> np.ndarray:
    """Gs(u) = 3(sin u − u cos u)/u³: least-squares slope of a cosine over [−h, h] / its point slope."""
    u = np.asarray(u, dtype=float)
    out = np.empty_like(u)
    small = np.abs(u) < 1e-3
    us = u[small]
    out[small] = 1.0 - us**2 / 10.0
    ub = u[~small]
    out[~small] = 3.0 * (np.sin(ub) - ub * np.cos(ub)) / ub**3
    return out


def _peak_of_mapped_spectrum(we: np.ndarray, cum: np.ndarray, width: float = 0.005) -> float:
    """Peak [rad/s] of the spectrum of energy ``cum`` (cumulative along a grid) mapped to |ω_e| = ``we``.

    The map ω → |ω_e| is split into monotonic pieces (it folds at ω_e = 0 and at the following-sea
    turning point ω = g/(2U cos μ)); on each piece the cumulative energy is interpolated at the
    bin edges, so each bin holds its exact energy (the Jacobian |dω_e/dω| is implicit). The peak
    bin is refined by a parabola through it and its neighbours.
    """
    d = np.sign(np.diff(we))
    cuts = np.flatnonzero(d[1:] != d[:-1]) + 1
    edges = np.arange(0.0, we.max() + 2 * width, width)
    hist = np.zeros(edges.size - 1)
    for seg in np.split(np.arange(we.size), cuts):
        if seg.size < 2:
            continue
        x, e = we[seg], cum[seg]
        if x[-1] < x[0]:
            x, e = x[::-1], e[::-1]
        ce = np.interp(edges, x, e, left=e[0], right=e[-1])
        hist += np.abs(np.diff(ce))
    i = int(np.argmax(hist))
    offset = 0.0
    if 0 < i < hist.size - 1:
        y0, y1, y2 = hist[i - 1], hist[i], hist[i + 1]
        den = y0 - 2.0 * y1 + y2
        offset = 0.5 * (y0 - y2) / den if den < 0.0 else 0.0
    return float(edges[i] + (0.5 + offset) * width)


_CHUNK = 1 << 20  # max (samples × components) per complex evaluation block (16 MB)


class DeckMotionModel:
    """Deck motion [heave_m, roll_rad, pitch_rad] of a ship in a sea, a pure function of time t [s].

    Args:
        sea: the sea (or measured record) configuration.
        ship: the ship configuration.
        seed: seed of the wave field (``WaveField.from_config(sea, seed)``).
        field: use this wave field instead of synthesising one (e.g. a 1-component sea).

    Shapes: scalar t → (3,); t of shape s → s + (3,). ``elevation(t)`` has the shape of t.
    """

    def __init__(
        self, sea: SeaConfig, ship: ShipConfig, seed: int, field: WaveField | None = None
    ) -> None:
        self.sea, self.ship, self.seed = sea, ship, seed
        self.heading_rad = math.radians(sea.direction_deg + ship.heading_deg)
        self.record: MeasuredRecord | None = None
        self._interp: RecordInterpolator | None = None
        self.field: WaveField | None = None
        self._time_rate, self._gain = 1.0, np.ones(3)
        if sea.record_csv:
            if field is not None:
                raise ShipError('give either sea.record_csv or a wave field, not both')
            self.record = load_record(sea.record_csv, sea.record_column)
            self._interp = RecordInterpolator(self.record)
            lam = sea.record_scale
            # sim time t → record time record_start_s + t·time_rate; values × gain
            self._time_rate = 1.0 / math.sqrt(lam) if sea.record_froude else 1.0
            self._gain = np.array([lam, 1.0, 1.0])
            if not (self._interp.t0 <= sea.record_start_s < self._interp.t1):
                msg = (
                    f'record_start_s: {sea.record_start_s!r} is outside the record '
                    f'[{self._interp.t0}, {self._interp.t1}) s of {sea.record_csv!r}'
                )
                raise SeaError(msg)
            return
        f = field if field is not None else WaveField.from_config(sea, seed)
        self.field = f
        mu = self.heading_rad - f.directions  # heading relative to each component
        k, a, u = f.wavenumbers, f.amplitudes, ship.speed_mps
        self.kx, self.ky = k * np.cos(mu), -k * np.sin(mu)  # body-axis wavenumbers [rad/m]
        self.encounter_omegas = f.omegas - u * self.kx  # ω_e = ω − kU cos μ [rad/s]
        self._phases = f.phases
        if ship.mode == 'direct':
            # elevation, body slope x, body slope y at the moving reference point
            sx = -1j * self.kx * a
            sy = -1j * self.ky * a
            if ship.direct_footprint:
                ux, uy = self.kx * ship.length_m / 2.0, self.ky * ship.beam_m / 2.0
                sx = sx * _plane_slope_factor(ux) * _sinc(uy)
                sy = sy * _plane_slope_factor(uy) * _sinc(ux)
            self._coef = np.column_stack([a.astype(complex), sx, sy])
        else:
            self._coef = self.component_response()

    # ------------------------------------------------------------------ closed-form response
    def excitation(self) -> np.ndarray:
        """Complex excitation per component, shape (n, 3): [heave m, roll rad, pitch rad] (hull-averaged)."""
        f, sh = self.field, self.ship
        assert f is not None
        a = f.amplitudes
        if sh.hull_averaging:
            ux, uy = self.kx * sh.length_m / 2.0, self.ky * sh.beam_m / 2.0
            sx, sy = _sinc(ux), _sinc(uy)
            gx, gy = _plane_slope_factor(ux), _plane_slope_factor(uy)
        else:
            sx = sy = gx = gy = np.ones_like(a)
        heave = a * sx * sy
        roll = -1j * self.ky * a * gy * sx
        pitch = 1j * self.kx * a * gx * sy
        return np.column_stack([heave, roll, pitch])

    def raos(self) -> np.ndarray:
        """Second-order RAOs H(ω_e,i), shape (n, 3) complex, columns heave, roll, pitch."""
        sh, w = self.ship, self.encounter_omegas
        return np.column_stack(
            [
                second_order_rao(w, sh.heave_period_s, sh.heave_damping),
                second_order_rao(w, sh.roll_period_s, sh.roll_damping),
                second_order_rao(w, sh.pitch_period_s, sh.pitch_damping),
            ]
        )

    def component_response(self) -> np.ndarray:
        """Vessel-mode complex response amplitudes per component, shape (n, 3): RAO × excitation.

        motion(t) = Re Σᵢ Cᵢ e^{j(ω_e,i t + φᵢ)} in vessel mode.
        """
        return self.raos() * self.excitation()

    # ------------------------------------------------------------------ evaluation
    def _harmonic(self, t: np.ndarray, coef: np.ndarray) -> np.ndarray:
        """Re Σᵢ coefᵢₘ e^{j(ω_e,i t + φᵢ)} for flat t (N,) and coef (n, m) → (N, m)."""
        out = np.empty((t.size, coef.shape[1]))
        step = max(1, _CHUNK // max(coef.shape[0], 1))
        for i in range(0, t.size, step):
            e = np.exp(1j * (np.outer(t[i : i + step], self.encounter_omegas) + self._phases))
            out[i : i + step] = (e @ coef).real
        return out

    def _evaluate(self, t: ArrayLike, rates: bool) -> np.ndarray:
        tt = np.asarray(t, dtype=float)
        if self._interp is not None:
            tr = self._record_time(tt)
            if rates:
                return self._interp.rates(tr) * (self._gain * self._time_rate)
            return self._interp.values(tr) * self._gain
        flat = tt.ravel()
        if self.ship.mode == 'vessel':
            c = self._coef * (1j * self.encounter_omegas[:, None]) if rates else self._coef
            return self._harmonic(flat, c).reshape(tt.shape + (3,))
        w = 1j * self.encounter_omegas[:, None]
        v = self._harmonic(flat, np.hstack([self._coef, self._coef * w]) if rates else self._coef)
        eta, sx, sy = v[:, 0], v[:, 1], v[:, 2]
        nrm = np.sqrt(1.0 + sx**2 + sy**2)
        q = sy / nrm
        if not rates:
            out = np.column_stack([eta, np.arcsin(q), -np.arctan(sx)])
        else:
            deta, dsx, dsy = v[:, 3], v[:, 4], v[:, 5]
            dq = dsy / nrm - sy * (sx * dsx + sy * dsy) / nrm**3
            out = np.column_stack([deta, dq / np.sqrt(1.0 - q**2), -dsx / (1.0 + sx**2)])
        return out.reshape(tt.shape + (3,))

    def motion(self, t: ArrayLike) -> np.ndarray:
        """Deck [heave_m, roll_rad, pitch_rad] at times t [s]; scalar → (3,), shape s → s + (3,)."""
        return self._evaluate(t, rates=False)

    def velocity(self, t: ArrayLike) -> np.ndarray:
        """Analytic time derivative of :meth:`motion` [m/s, rad/s, rad/s] (Euler-angle rates)."""
        return self._evaluate(t, rates=True)

    def elevation(self, t: ArrayLike) -> np.ndarray:
        """Surface elevation [m] at the (moving) ship reference point, shape of t.

        Record mode: the record's heave column (a buoy measures the surface elevation).
        """
        tt = np.asarray(t, dtype=float)
        if self._interp is not None:
            return self._interp.values(self._record_time(tt))[..., 0] * self._gain[0]
        c = self.field.amplitudes.astype(complex)[:, None]
        return self._harmonic(tt.ravel(), c).reshape(tt.shape)

    def reference_point(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """World (x, y) [m] of the ship reference point: U t (cos ψ, sin ψ), from the origin at t = 0."""
        tt = np.asarray(t, dtype=float)
        u = self.ship.speed_mps if self._interp is None else 0.0
        return u * tt * math.cos(self.heading_rad), u * tt * math.sin(self.heading_rad)

    def _record_time(self, t: np.ndarray) -> np.ndarray:
        """Record time [s] of sim times t [s]: record_start_s + t·time_rate (Froude: 1/√λ)."""
        return self.sea.record_start_s + t * self._time_rate

    def covers(self, t: ArrayLike) -> bool:
        """False if some t falls outside the measured record (always True for a synthetic sea)."""
        if self._interp is None:
            return True
        return self._interp.covers(self._record_time(np.asarray(t, dtype=float)))

    @property
    def duration_s(self) -> float | None:
        """Longest sim time a record covers from record_start_s [s]; None for a synthetic sea."""
        if self._interp is None:
            return None
        return (self._interp.t1 - self.sea.record_start_s) / self._time_rate

    # ------------------------------------------------------------------ dominant frequency
    def _response_gain(
        self, omega: np.ndarray, omega_e: np.ndarray, kx: np.ndarray, ky: np.ndarray
    ) -> np.ndarray:
        """|heave response / wave amplitude|² on a frequency grid (mean wave direction)."""
        if self.ship.mode == 'direct':
            return np.ones_like(omega)
        sh = self.ship
        h = second_order_rao(omega_e, sh.heave_period_s, sh.heave_damping)
        if sh.hull_averaging:
            h = h * _sinc(kx * sh.length_m / 2.0) * _sinc(ky * sh.beam_m / 2.0)
        return np.abs(h) ** 2

    @cached_property
    def dominant_frequency_hz(self) -> float:
        """Peak of the deck heave response spectrum in the encounter-frequency domain [Hz].

        Synthetic sea: S(ω)·|RAO_heave(ω_e)·averaging|² (mean direction, 40 000-point grid over
        the field band) is mapped to |ω_e| exactly (bins of 0.005 rad/s, Jacobian implicit, see
        :func:`_peak_of_mapped_spectrum`), peak bin refined by a parabola; a calm sea uses the
        unit-Hs shape. Field built from arrays: the
        component of largest heave response. Record: Welch peak of the first hour of heave, in sim time
        (Froude-scaled: × 1/√λ).
        """
        if self._interp is not None:
            t0 = self.sea.record_start_s
            t1 = min(self._interp.t1, t0 + 3600.0)
            fs = self.record.median_rate_hz
            tt = np.arange(t0, t1, 1.0 / fs)
            x = self._interp.values(tt)[:, 0]
            f, p = welch(x - x.mean(), fs=fs, nperseg=min(512, x.size))
            return float(f[1:][np.argmax(p[1:])]) * self._time_rate
        f = self.field
        assert f is not None
        try:
            lo, hi = f.band
            om = np.geomspace(lo, hi, 40000)
            s = f.target_spectrum(om)
            if not np.any(s > 0.0):  # calm: the unit-Hs shape still has a peak
                s = pierson_moskowitz(om, 1.0, resolved_hs_tp(self.sea)[1])
        except SeaError:
            resp = np.abs(self._coef[:, 0]) ** 2 if self.ship.mode == 'vessel' else f.amplitudes**2
            return float(abs(self.encounter_omegas[int(np.argmax(resp))]) / (2.0 * math.pi))
        mu = self.heading_rad - math.radians(self.sea.direction_deg)
        k = om**2 / G
        kx, ky = k * math.cos(mu), -k * math.sin(mu)
        we = np.abs(om - self.ship.speed_mps * kx)
        cum = cumulative_trapezoid(s * self._response_gain(om, we, kx, ky), om, initial=0.0)
        return _peak_of_mapped_spectrum(we, cum) / (2.0 * math.pi)
