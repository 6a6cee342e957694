"""Deck motion sensor (MRU) model: delay, bias, white noise and high-frequency interference.

    y_k = x(t_k − d) + b + n_k + Σ_j A sin(2π f_j t_k + φ_j),   d = delay_s exactly

per DOF [heave_m, roll_rad, pitch_rad]: x the true motion, b the bias, n_k ~ N(0, σ²) white noise
(independent per tick and DOF), A the interference amplitude of *each* listed frequency (so the
interference rms is A·√(m/2) for m frequencies), φ_j uniform random phases drawn once per DOF and
frequency. The interference models engine/structural vibration above 0.5 Hz, the band the
H-infinity filter is designed to reject. Angles are configured in degrees and output in radians.

The delay is applied as configured, not rounded to ticks. The sensor is fed true samples on a
grid t = n·h (``truth_dt_s`` = h, e.g. the simulator's physics step; h divides the tick period
dt_s) and reads x(t_k − d) by linear interpolation between the two grid samples around it: with
d/h = q + r (q whole, 0 ≤ r < 1), x(t_k − d) = (1 − r)·x[N − q] + r·x[N − q − 1], N = t_k/h. Only
those samples are used, so a caller asks :meth:`MotionSensor.wants` before reading one
(the simulator reads the deck pose at most twice per tick for it). The interpolation is exact for
a motion linear between grid samples; for a sinusoid of amplitude A and angular frequency ω its
error is at most A·(ωh)²/8 (gain 1 − r(1 − r)(ωh)²/2 + O((ωh)⁴), delay exact to O((ωh)²)): with
the 250 Hz physics grid (h = 4 ms) 3·10⁻⁶·A at the 0.2 Hz wave peak and 8·10⁻⁵·A at 1 Hz, far
below the sensor noise. Before the first true sample (t_k − d < its time) that sample is held:
the deck stood still at its start pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from wavecomp_common.config import ConfigError, param, validate


class SensorError(ConfigError):
    """Invalid sensor configuration or time step."""


def ticks(duration_s: float, dt_s: float) -> int:
    """Whole ticks of a duration: ⌊duration/dt + ½⌋ (round half up)."""
    return int(math.floor(duration_s / dt_s + 0.5 + 1e-9))


def applied_delay_s(delay_s: float) -> float:
    """The measurement delay :class:`MotionSensor` applies [s]: exactly ``delay_s`` (see the module doc)."""
    return float(delay_s)


@dataclass(frozen=True)
class SensorConfig:
    """Motion sensor error model (defaults: a good marine MRU on a vibrating deck)."""

    noise_heave_m: float = param(0.005, 0.0, 1.0, 'm', 'white-noise std of heave')
    noise_angle_deg: float = param(0.02, 0.0, 5.0, 'deg', 'white-noise std of roll and pitch')
    interference_amp_heave_m: float = param(
        0.01, 0.0, 1.0, 'm', 'heave amplitude of each interference tone'
    )
    interference_amp_angle_deg: float = param(
        0.05, 0.0, 5.0, 'deg', 'roll/pitch amplitude of each interference tone'
    )
    interference_freqs_hz: tuple[float, ...] = param(
        (0.9, 1.7, 3.3), 0.5, 100.0, 'Hz', 'interference tones (engine/structural vibration)'
    )
    bias_heave_m: float = param(0.0, -1.0, 1.0, 'm', 'constant heave bias')
    bias_angle_deg: float = param(0.0, -10.0, 10.0, 'deg', 'constant roll and pitch bias')
    delay_s: float = param(
        0.01,
        0.0,
        1.0,
        's',
        'measurement delay (applied exactly: interpolated between true samples)',
    )

    def __post_init__(self) -> None:
        try:
            validate(self)
        except ConfigError as exc:
            raise SensorError(str(exc)) from None


class MotionSensor:
    """Sampled motion sensor; call :meth:`measure` once per tick, in time order.

    Args:
        cfg: error model.
        dt_s: sample (tick) period [s]; every interference tone must lie below Nyquist 1/(2 dt_s).
        seed: seeds ``np.random.default_rng``: the interference phases (drawn first, 3 × m), then
            the noise sequence (3 per tick).
        truth_dt_s: period h of the true-motion grid [s] (default dt_s: the tick samples given to
            :meth:`measure` are the only true samples); dt_s must be a whole multiple of it, and
            ticks lie on the grid (t_k = k·dt_s). Samples between ticks come in through
            :meth:`record`, each one only if :meth:`wants` it.
    """

    def __init__(
        self, cfg: SensorConfig, dt_s: float, seed: int, truth_dt_s: float | None = None
    ) -> None:
        if not (dt_s > 0.0 and math.isfinite(dt_s)):
            msg = f'dt_s: {dt_s!r} must be a finite number > 0 s'
            raise SensorError(msg)
        h = float(dt_s if truth_dt_s is None else truth_dt_s)
        if not (h > 0.0 and math.isfinite(h)):
            msg = f'truth_dt_s: {truth_dt_s!r} must be a finite number > 0 s'
            raise SensorError(msg)
        per_tick = int(round(dt_s / h))
        if per_tick < 1 or abs(per_tick * h - dt_s) > 1e-9 * dt_s:
            msg = f'dt_s ({dt_s} s) must be a whole multiple of truth_dt_s ({h} s)'
            raise SensorError(msg)
        nyq = 0.5 / dt_s
        for f in cfg.interference_freqs_hz:
            if f >= nyq:
                msg = f'interference_freqs_hz: {f} Hz is not below the Nyquist frequency {nyq:g} Hz of dt_s = {dt_s} s'
                raise SensorError(msg)
        self.cfg, self.dt_s, self.seed = cfg, float(dt_s), seed
        self.truth_dt_s, self.per_tick = h, per_tick
        lag = cfg.delay_s / h  # d/h = q + r
        q = int(math.floor(lag + 1e-9))
        r = lag - q
        self._q, self._r = q, (0.0 if abs(r) < 1e-9 else r)
        deg = math.radians(1.0)
        self._sigma = np.array(
            [cfg.noise_heave_m, cfg.noise_angle_deg * deg, cfg.noise_angle_deg * deg]
        )
        self._amp = np.array(
            [
                cfg.interference_amp_heave_m,
                cfg.interference_amp_angle_deg * deg,
                cfg.interference_amp_angle_deg * deg,
            ]
        )
        self._bias = np.array(
            [cfg.bias_heave_m, cfg.bias_angle_deg * deg, cfg.bias_angle_deg * deg]
        )
        self._freqs = np.asarray(cfg.interference_freqs_hz, dtype=float)
        self.reset()

    def reset(self) -> None:
        """Empty the delay line and restart the random sequences from the seed."""
        self._rng = np.random.default_rng(self.seed)
        self._phases = self._rng.uniform(0.0, 2.0 * math.pi, (3, self._freqs.size))
        self._samples: dict[int, np.ndarray] = {}  # grid index -> true sample (only wanted ones)
        self._first: tuple[int, np.ndarray] | None = None

    @property
    def effective_delay_s(self) -> float:
        """The delay actually applied [s]: ``cfg.delay_s`` exactly (:func:`applied_delay_s`)."""
        return applied_delay_s(self.cfg.delay_s)

    def _index(self, t_s: float) -> int:
        return int(round(t_s / self.truth_dt_s))

    def wants(self, t_s: float) -> bool:
        """True if the true sample at grid time ``t_s`` is read by some tick's measurement."""
        n = self._index(t_s)
        return (n + self._q) % self.per_tick == 0 or (
            self._r > 0.0 and (n + self._q + 1) % self.per_tick == 0
        )

    def record(self, t_s: float, true_hrp: ArrayLike) -> None:
        """A true sample (3,) [m, rad, rad] at grid time ``t_s``; kept only if :meth:`wants` it (or the first)."""
        n = self._index(t_s)
        if self._first is None:
            self._first = (n, np.asarray(true_hrp, dtype=float).reshape(3).copy())
        if self.wants(t_s):
            self._samples[n] = np.asarray(true_hrp, dtype=float).reshape(3).copy()

    def _sample(self, n: int) -> np.ndarray:
        assert self._first is not None
        if n <= self._first[0]:
            return self._first[1]  # before the first sample: it is held
        x = self._samples.get(n)
        if x is None:
            msg = f'true sample at t = {n * self.truth_dt_s:.6f} s was wanted but never recorded'
            raise SensorError(msg)
        return x

    def delayed(self, t_s: float) -> np.ndarray:
        """The true motion at t_s − delay_s (3,), from the recorded grid samples; forgets older ones."""
        if self._first is None:
            msg = 'delayed() before any true sample was recorded'
            raise SensorError(msg)
        n = self._index(t_s) - self._q
        x = self._sample(n)
        if self._r > 0.0:
            x = (1.0 - self._r) * x + self._r * self._sample(n - 1)
        lo = n - 1
        for k in [k for k in self._samples if k < lo]:
            del self._samples[k]
        return x

    def interference(self, t_s: ArrayLike) -> np.ndarray:
        """Interference [m, rad, rad] at times t_s, shape t.shape + (3,)."""
        t = np.asarray(t_s, dtype=float)
        ph = 2.0 * math.pi * t[..., None, None] * self._freqs + self._phases  # (..., 3, m)
        return self._amp * np.sin(ph).sum(axis=-1)

    def measure(self, t_s: float, true_hrp: ArrayLike) -> np.ndarray:
        """Reading (3,) [heave_m, roll_rad, pitch_rad] at tick time t_s of the true motion ``true_hrp`` at t_s.

        ``true_hrp`` is recorded as the grid sample at t_s; the reading is x(t_s − delay_s) (module doc).
        """
        x = np.asarray(true_hrp, dtype=float).reshape(3)
        self.record(t_s, x)
        delayed = self.delayed(t_s)
        noise = self._sigma * self._rng.standard_normal(3)
        return delayed + self._bias + noise + self.interference(t_s)
