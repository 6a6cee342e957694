"""H-infinity filter design for deck motion (the paper's Eq. 4-9), pure numpy/scipy.

Plant (Eq. 4-6), one scalar channel (heave [m], roll or pitch [rad]; only ratios of the noise
levels matter, so one design serves every channel)::

    x' = A x + B1 d                     d = unit-intensity disturbances (w, w_b, n_v)
    y  = C2 x + sigma_v e               measurement with interference (Eq. 4-5)
    z  = C1 x                           the deck motion to estimate

The wave part is the paper's second-order wave model (Eq. 6),
``h(s) = 2 xi omega0 sigma_w s / (s^2 + 2 xi omega0 s + omega0^2)``, realised as
``A_w = [[0, 1], [-omega0^2, -2 xi omega0]]``, ``B_w = [0, 2 xi omega0 sigma_w]^T``,
``C_w = [0, 1]`` (|h(j omega0)| = sigma_w).

``form='paper'`` uses that plant alone with white interference ``v = sigma_v e``. Its optimal
filter is second order with relative degree one (|F| ~ 1/f above f0): +-1 dB at f0 together with
<= 0.05 above 0.5 Hz is reached only as a sinusoid tracker (xi <= 0.006 at f0 = 1/5.5 Hz: group
delay ~14 s, |F| ~ 0.45 at f0 +- 10 %) and by no (xi, sigma_v, gamma) at the simulated vessel's
f0 = 0.253 Hz (docs/hinf_filter.md). ``form='weighted'`` (default) adds what a control engineer
would add, each term a physical disturbance model:

* interference weighting ``W_v(s) = k_v HP_n(s) omega_h/(s + omega_h)``: an n-th order
  Butterworth high-pass at ``interference_corner_hz`` (engine/structural vibration lives above
  0.5 Hz), strictly proper through a roll-off pole ``omega_h`` placed at the continuous image of
  0.99 x Nyquist, so ``B1 D21^T = 0`` and Eq. 8 applies unchanged. The H-infinity bound then
  reads ``|F(j omega)| |W_v(j omega)| <= gamma``: the weight is what buys the stop band.
* sensor bias as a random walk ``b' = sigma_b w_b`` added to the measurement (not to z): this
  makes the filter block DC exactly (F(0) = 0) and keeps it from amplifying the band below the
  waves, where the paper's model is silent (the Kalman/H-infinity filter of the paper's model has
  |F| up to 3 there, with phase reversal).

``form='lines'`` (default since issue 13) weights the plant with what the motion sensor actually
measures (DESIGN.md §6a): white noise plus a few narrow interference lines above the wave band.

* a *broad* wave model, low-pass second order at the measured dominant frequency,
  ``h_b(s) = sigma_w omega0^2 / (s^2 + 2 wave_xi omega0 s + omega0^2)`` (wave_xi ~ 1: the
  deck spectrum is broadband, not a tone), plus a slow deck offset ``o' = offset_sigma w_o`` in
  z and y: the filter passes DC exactly (F(0) = 1) and a step or a trim change goes through;
* one *undamped* oscillator per interference line ``f_j`` (``lines_hz``),
  ``l_j'' + omega_j^2 l_j = line_gain omega_j w_j``, added to y only. An undamped line is the
  internal model of a sinusoid: F has an exact zero at every line (prewarped so that the zero
  lands on the discrete line), and ``line_gain`` sets the notch width (how fast a line's
  amplitude and phase may drift) against the in-band error;
* white measurement noise of level ``noise_sigma`` (relative to sigma_w = the wave level).

Over the wave band the result is close to a pure delay (|F| within about 1.5 % of 1 and a
phase delay of about 20 ms over 0.05-0.5 Hz at the defaults); :func:`band_delay_s` is that
delay, which the controller adds to its lead time. The paper-form band-pass (``'weighted'``,
light wave damping xi and a high-pass interference weight, blocking DC) and the bare
``'paper'`` plant stay available for comparison (docs/hinf_filter.md).

Riccati equation (Eq. 8), with the measurement normalised by sigma_v (``C2n = C2/sigma_v``)::

    A X + X A^T - X (C2n^T C2n - gamma^-2 C1^T C1) X + B1 B1^T = 0

solved through the stable invariant subspace of its Hamiltonian (ordered real Schur form).
gamma_min comes from bisection on the solvability test; the design uses
``gamma = (1 + gamma_margin) gamma_min``. Filter (Eq. 9), in raw measurement units::

    xf' = Af xf + Bf y,   z_hat = Cf xf,   Af = A - X C2n^T C2n,  Bf = X C2n^T / sigma_v,
    Cf = C1,  Df = 0.

Discretisation: Tustin (bilinear) prewarped at omega0 (default). It maps the j omega axis onto
the unit circle, so stability and the H-infinity norm of the continuous design carry over
exactly; the frequency warp ``omega_c = alpha tan(omega_d T / 2)`` is monotone with
``omega_c >= omega_d`` for every discrete frequency above f0, so the continuous stop band covers
the discrete one up to Nyquist; prewarping makes the response exact at f0, where the spec is
tightest (at 50 Hz the prewarp factor is 1 - 4e-5, i.e. plain Tustin is almost identical). ZOH is
available for comparison: it is exact only for piecewise-constant inputs, adds about T/2 of lag
and folds the response above Nyquist.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import scipy.linalg as sla
from scipy import signal

from wavecomp_common.config import ConfigError, param, validate

#: The issue's stop band: >= 95 % of the signal above this frequency removed.
STOP_BAND_HZ = 0.5
#: Gain ceiling in the stop band (95 % removed).
STOP_BAND_GAIN = 0.05
#: Default dominant wave period of Beaufort-4 deck motion [s].
BEAUFORT4_PERIOD_S = 5.5


class HinfError(ConfigError):
    """The H-infinity design cannot be built from the given configuration."""


class HinfNotSolvable(HinfError):
    """The H-infinity Riccati equation has no admissible solution at this gamma."""

    def __init__(self, reason: str, gamma: float) -> None:
        super().__init__(f'H-infinity Riccati not solvable at gamma={gamma:.6g}: {reason}')
        self.reason = reason
        self.gamma = gamma


@dataclass(frozen=True)
class HinfConfig:
    """Design parameters of the deck-motion H-infinity filter (one design for heave, roll, pitch).

    Signal and noise levels are in the unit of the channel (m or rad); only their ratios change the
    filter, so the same numbers serve heave and the angles.
    """

    form: str = param(
        'lines',
        doc="'lines' (broad wave model + interference lines, passes DC), "
        "'weighted' (the paper-form band-pass: light xi + high-pass interference weight "
        "+ bias) or 'paper' (Eq. 4-9 plant only)",
        choices=('lines', 'weighted', 'paper'),
    )
    xi: float = param(
        0.02, 0.005, 1.0, '', "damping of the wave model h(s) (Eq. 6; forms 'weighted', 'paper')"
    )
    omega0_rad_s: float = param(
        2.0 * math.pi / BEAUFORT4_PERIOD_S,
        0.1,
        6.0,
        'rad/s',
        'dominant wave frequency of the wave model (Eq. 6)',
    )
    sigma_w: float = param(1.0, 1e-9, 1e9, 'unit', 'wave intensity sigma_w (Eq. 6); |h(j omega0)|')
    sigma_v: float = param(
        0.05, 1e-9, 1e9, 'unit', "white measurement-noise level (forms 'weighted', 'paper')"
    )
    wave_xi: float = param(
        1.0, 0.2, 5.0, '', "form 'lines': damping of the broad low-pass wave model"
    )
    offset_sigma: float = param(
        0.2,
        1e-6,
        1e3,
        'unit/sqrt(s)',
        "form 'lines': random-walk intensity of the deck offset (makes F(0) = 1)",
    )
    noise_sigma: float = param(
        0.01, 1e-6, 10.0, 'unit', "form 'lines': white measurement-noise level"
    )
    lines_hz: tuple[float, ...] = param(
        (0.9, 1.7, 3.3),
        0.05,
        1000.0,
        'Hz',
        "form 'lines': interference lines of the sensor (empty = none)",
    )
    line_gain: float = param(
        0.01,
        1e-6,
        10.0,
        '',
        "form 'lines': drive of each undamped line model: notch width and settling "
        "(12 s at 0.9 Hz) vs in-band error",
    )
    interference_gain: float = param(
        2.0, 0.0, 1e9, 'unit', 'k_v of the high-pass interference weighting (0 disables)'
    )
    interference_corner_hz: float = param(
        0.6, 0.05, 10.0, 'Hz', 'corner of the interference weighting'
    )
    interference_order: int = param(6, 1, 8, '', 'order of the Butterworth interference weighting')
    bias_sigma: float = param(
        0.01,
        0.0,
        1e9,
        'unit/sqrt(s)',
        'random-walk intensity of the sensor bias model (0 disables)',
    )
    gamma_margin: float = param(0.5, 0.01, 1e6, '', 'gamma = (1 + margin) * gamma_min')
    discretisation: str = param(
        'tustin', doc='tustin (bilinear, prewarped at omega0) or zoh', choices=('tustin', 'zoh')
    )
    sample_dt_s: float = param(0.02, 1e-4, 1.0, 's', 'sample time of the discrete filter')
    adaptive_omega0: bool = param(
        True, doc='re-estimate omega0 online (spectral peak of the measurement) and redesign'
    )
    adapt_window_s: float = param(180.0, 10.0, 1800.0, 's', 'window of the spectral-peak estimate')
    adapt_min_s: float = param(
        60.0,
        10.0,
        1800.0,
        's',
        'input needed before the first estimate (the window fills up to adapt_window_s)',
    )
    adapt_announce_s: float = param(
        1.0,
        0.0,
        60.0,
        's',
        'a redesign takes effect this long after it is computed and announced '
        '(its delay reaches the controller first)',
    )
    adapt_period_s: float = param(20.0, 0.5, 600.0, 's', 'time between omega0 estimates')
    adapt_smoothing: float = param(
        0.2, 0.01, 1.0, '', 'weight of a new estimate (exponential smoothing)'
    )
    adapt_min_change: float = param(
        0.05, 0.0, 1.0, '', 'relative omega0 change that triggers a redesign'
    )
    adapt_warmup_s: float = param(
        30.0, 0.0, 1800.0, 's', 'buffered history replayed into a new design'
    )
    adapt_blend_s: float = param(
        5.0, 0.0, 600.0, 's', 'cross-fade time from the old to the new design'
    )
    adapt_omega_min_rad_s: float = param(
        2.0 * math.pi * 0.06, 0.1, 6.0, 'rad/s', 'lowest adapted omega0'
    )
    adapt_omega_max_rad_s: float = param(
        2.0 * math.pi * 0.30, 0.1, 6.0, 'rad/s', 'highest adapted omega0'
    )

    def __post_init__(self) -> None:
        validate(self)
        nyq = math.pi / self.sample_dt_s
        if self.omega0_rad_s >= 0.5 * nyq:
            msg = (
                f'omega0_rad_s: {self.omega0_rad_s:.6g} rad/s is not below half the Nyquist '
                f'frequency {0.5 * nyq:.6g} rad/s of sample_dt_s={self.sample_dt_s}'
            )
            raise HinfError(msg)
        if self.form == 'weighted' and 2.0 * math.pi * self.interference_corner_hz >= 0.9 * nyq:
            msg = (
                f'interference_corner_hz: {self.interference_corner_hz} Hz must be below 0.9 x '
                f'Nyquist ({0.45 / self.sample_dt_s:.6g} Hz)'
            )
            raise HinfError(msg)
        if self.form == 'weighted' and self.interference_gain > 0.0:
            corner = 2.0 * math.pi * self.interference_corner_hz
            if self.omega0_rad_s >= corner:
                msg = (
                    f'omega0_rad_s: {self.omega0_rad_s:.6g} rad/s must be below the interference '
                    f'corner 2 pi x interference_corner_hz = {corner:.6g} rad/s'
                )
                raise HinfError(msg)
            if self.adaptive_omega0 and self.adapt_omega_max_rad_s >= corner:
                msg = (
                    f'adapt_omega_max_rad_s: {self.adapt_omega_max_rad_s:.6g} rad/s must be below the '
                    f'interference corner {corner:.6g} rad/s'
                )
                raise HinfError(msg)
        if self.form == 'lines':
            # the wave band reaches 1.5 x the highest dominant frequency the design may take
            w_top = max(
                self.omega0_rad_s, self.adapt_omega_max_rad_s if self.adaptive_omega0 else 0.0
            )
            f_low = 1.5 * w_top / (2.0 * math.pi)
            for f in self.lines_hz:
                if 2.0 * math.pi * f >= 0.95 * nyq:
                    msg = f'lines_hz: {f} Hz must be below 0.95 x Nyquist ({0.475 / self.sample_dt_s:.6g} Hz)'
                    raise HinfError(msg)
                if f <= f_low:
                    top = (
                        'max(omega0_rad_s, adapt_omega_max_rad_s)'
                        if self.adaptive_omega0
                        else 'omega0_rad_s'
                    )
                    msg = (
                        f'lines_hz / omega0_rad_s: the line {f} Hz is inside the wave band; it must be above '
                        f'{f_low:.4g} Hz (1.5 x {top}/2pi)'
                    )
                    raise HinfError(msg)
        if self.adapt_omega_min_rad_s >= self.adapt_omega_max_rad_s:
            msg = (
                f'adapt_omega_min_rad_s: {self.adapt_omega_min_rad_s} must be below '
                f'adapt_omega_max_rad_s={self.adapt_omega_max_rad_s}'
            )
            raise HinfError(msg)
        if self.adapt_omega_max_rad_s >= 0.5 * nyq:
            msg = f'adapt_omega_max_rad_s: {self.adapt_omega_max_rad_s} must be below {0.5 * nyq:.6g} rad/s'
            raise HinfError(msg)
        if self.adapt_warmup_s > self.adapt_window_s:
            msg = f'adapt_warmup_s: {self.adapt_warmup_s} s exceeds adapt_window_s={self.adapt_window_s} s'
            raise HinfError(msg)
        if self.adapt_min_s > self.adapt_window_s:
            msg = (
                f'adapt_min_s: {self.adapt_min_s} s exceeds adapt_window_s={self.adapt_window_s} s'
            )
            raise HinfError(msg)

    @property
    def f0_hz(self) -> float:
        """Dominant wave frequency [Hz]."""
        return self.omega0_rad_s / (2.0 * math.pi)


class StateSpace(NamedTuple):
    """Continuous or discrete LTI system ``(A, B, C, D)``."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


class Plant(NamedTuple):
    """The filter design plant (Eq. 4-5), measurement normalised by sigma_v.

    Shapes: A (n, n); B1 (n, m) columns = unit disturbances named in ``inputs``; C1 (1, n)
    estimated output z; C2n (1, n) = C2 / sigma_v; ``states`` names the n states.
    """

    A: np.ndarray
    B1: np.ndarray
    C1: np.ndarray
    C2n: np.ndarray
    sigma_v: float
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    weight: StateSpace | None  # interference weighting W_v(s) (None for the paper form)


def wave_model_ss(cfg: HinfConfig) -> StateSpace:
    """Eq. 6 in state space: ``h(s) = 2 xi w0 sigma_w s / (s^2 + 2 xi w0 s + w0^2)``.

    Returns (A (2,2), B (2,1), C (1,2), D (1,1)); input: unit white noise w; output: wave motion.
    """
    w0, xi = cfg.omega0_rad_s, cfg.xi
    a = np.array([[0.0, 1.0], [-w0 * w0, -2.0 * xi * w0]])
    b = np.array([[0.0], [2.0 * xi * w0 * cfg.sigma_w]])
    c = np.array([[0.0, 1.0]])
    return StateSpace(a, b, c, np.zeros((1, 1)))


def _tustin_alpha(cfg: HinfConfig) -> float:
    """alpha of the prewarped bilinear map s = alpha (z - 1)/(z + 1) [1/s]."""
    half = 0.5 * cfg.omega0_rad_s * cfg.sample_dt_s
    return cfg.omega0_rad_s / math.tan(half)


def _balanced(sys: StateSpace) -> StateSpace:
    """Balanced realisation (square-root method) of a stable, minimal system.

    The weighting spans corners from 0.5 Hz to ~1 kHz; balancing keeps X well conditioned
    (Riccati residual ~1e-14 instead of ~1e-8 with the companion form).
    """
    a, b, c, d = sys
    wc = sla.solve_continuous_lyapunov(a, -b @ b.T)
    wo = sla.solve_continuous_lyapunov(a.T, -c.T @ c)
    lc = np.linalg.cholesky(0.5 * (wc + wc.T))
    u, s2, _ = np.linalg.svd(lc.T @ wo @ lc)
    t = lc @ u @ np.diag(s2**-0.25)
    ti = np.linalg.inv(t)
    return StateSpace(ti @ a @ t, ti @ b, c @ t, d)


def interference_weight_ss(cfg: HinfConfig) -> StateSpace:
    """W_v(s) = k_v HP_n(s) omega_h / (s + omega_h), balanced (strictly proper, D = 0).

    HP_n is the n-th order analog Butterworth high-pass at ``interference_corner_hz``; omega_h is
    the continuous image of 0.99 x Nyquist under the prewarped bilinear map.
    """
    alpha = _tustin_alpha(cfg)
    omega_h = alpha * math.tan(0.5 * 0.99 * math.pi)
    z, p, k = signal.butter(
        cfg.interference_order,
        2.0 * math.pi * cfg.interference_corner_hz,
        btype='high',
        analog=True,
        output='zpk',
    )
    p = np.append(p, -omega_h)
    k = k * cfg.interference_gain * omega_h
    a, b, c, d = signal.zpk2ss(z, p, k)
    return _balanced(StateSpace(np.real(a), np.real(b), np.real(c), np.real(np.atleast_2d(d))))


def prewarp_hz(cfg: HinfConfig, f_hz: float) -> float:
    """Continuous frequency [Hz] that the prewarped bilinear map sends to the discrete ``f_hz``.

    ``omega_c = alpha tan(omega_d T / 2)`` (identity for ZOH), so a zero or pole designed at
    omega_c lands exactly on omega_d after :func:`discretise`.
    """
    if cfg.discretisation != 'tustin':
        return float(f_hz)
    return _tustin_alpha(cfg) * math.tan(math.pi * f_hz * cfg.sample_dt_s) / (2.0 * math.pi)


def lines_plant_ss(cfg: HinfConfig) -> Plant:
    """Plant of ``form='lines'`` (module docstring); measurement normalised by noise_sigma.

    States: [wave, wave_rate, offset, line_1, line_1_rate, ...]; inputs: [w, w_offset, w_line_1, ...].
    z = wave + offset; y = wave + offset + sum of lines (+ noise_sigma e).
    """
    w0, xi = cfg.omega0_rad_s, cfg.wave_xi
    a_blocks = [np.array([[0.0, 1.0], [-w0 * w0, -2.0 * xi * w0]]), np.zeros((1, 1))]
    b_blocks = [np.array([[0.0], [w0 * w0 * cfg.sigma_w]]), np.array([[cfg.offset_sigma]])]
    c1 = [np.array([[1.0, 0.0]]), np.ones((1, 1))]
    c2 = [np.array([[1.0, 0.0]]), np.ones((1, 1))]
    states = ['wave', 'wave_rate', 'offset']
    inputs = ['w', 'w_offset']
    for j, f in enumerate(cfg.lines_hz):
        wj = 2.0 * math.pi * prewarp_hz(cfg, f)
        a_blocks.append(np.array([[0.0, 1.0], [-wj * wj, 0.0]]))
        b_blocks.append(np.array([[0.0], [cfg.line_gain * wj * cfg.sigma_w]]))
        c1.append(np.zeros((1, 2)))
        c2.append(np.array([[1.0, 0.0]]))
        states += [f'line_{j}', f'line_{j}_rate']
        inputs.append(f'w_line_{j}')
    a = sla.block_diag(*a_blocks)
    b1 = sla.block_diag(*b_blocks)
    return Plant(
        a,
        b1,
        np.hstack(c1),
        np.hstack(c2) / cfg.noise_sigma,
        cfg.noise_sigma,
        tuple(states),
        tuple(inputs),
        None,
    )


def plant_ss(cfg: HinfConfig) -> Plant:
    """Design plant of ``cfg.form`` (see module docstring), measurement normalised by sigma_v."""
    if cfg.form == 'lines':
        return lines_plant_ss(cfg)
    wave = wave_model_ss(cfg)
    a_blocks, b_blocks = [wave.A], [wave.B]
    c1 = [wave.C]
    c2 = [wave.C]
    states = ['wave_integral', 'wave']
    inputs = ['w']
    weight = None
    if cfg.form == 'weighted':
        if cfg.bias_sigma > 0.0:
            a_blocks.append(np.zeros((1, 1)))
            b_blocks.append(np.array([[cfg.bias_sigma]]))
            c1.append(np.zeros((1, 1)))
            c2.append(np.ones((1, 1)))
            states.append('bias')
            inputs.append('w_bias')
        if cfg.interference_gain > 0.0:
            weight = interference_weight_ss(cfg)
            nv = weight.A.shape[0]
            a_blocks.append(weight.A)
            b_blocks.append(weight.B)
            c1.append(np.zeros((1, nv)))
            c2.append(weight.C)
            states += [f'interference_{i}' for i in range(nv)]
            inputs.append('n_interference')
    a = sla.block_diag(*a_blocks)
    b1 = sla.block_diag(*b_blocks)
    return Plant(
        a,
        b1,
        np.hstack(c1),
        np.hstack(c2) / cfg.sigma_v,
        cfg.sigma_v,
        tuple(states),
        tuple(inputs),
        weight,
    )


def riccati_residual(
    A: np.ndarray, B1: np.ndarray, C1: np.ndarray, C2: np.ndarray, gamma: float, X: np.ndarray
) -> float:
    """Relative residual of Eq. 8: ||Res||_F / (2||A X||_F + ||X R X||_F + ||B1 B1^T||_F)."""
    r = _r_matrix(C1, C2, gamma)
    ax = A @ X
    xrx = X @ r @ X
    q = B1 @ B1.T
    res = ax + ax.T - xrx + q
    den = 2.0 * np.linalg.norm(ax) + np.linalg.norm(xrx) + np.linalg.norm(q)
    return float(np.linalg.norm(res) / den) if den > 0.0 else float(np.linalg.norm(res))


def _r_matrix(C1: np.ndarray, C2: np.ndarray, gamma: float) -> np.ndarray:
    inv_g2 = 0.0 if math.isinf(gamma) else 1.0 / (gamma * gamma)
    return C2.T @ C2 - inv_g2 * (C1.T @ C1)


def _hurwitz_margin(m: np.ndarray) -> float:
    return float(np.max(np.linalg.eigvals(m).real))


def solve_hinf_riccati(
    A: np.ndarray, B1: np.ndarray, C1: np.ndarray, C2: np.ndarray, gamma: float
) -> np.ndarray:
    """Stabilising solution X of Eq. 8 through the Hamiltonian's stable invariant subspace.

    ``A X + X A^T - X (C2^T C2 - gamma^-2 C1^T C1) X + B1 B1^T = 0`` with (unit) measurement noise
    already normalised into C2. Hamiltonian ``H = [[A^T, -R], [-B1 B1^T, -A]]``; the ordered real
    Schur form puts the n stable eigenvalues first, their basis [X1; X2] gives X = X2 X1^-1;
    a symplectic diagonal scaling (from ``scipy.linalg.matrix_balance`` of H) is applied first
    and one Newton (Kleinman) step refines X. ``gamma = inf`` gives the Kalman filter.

    Args:
        A: (n, n); B1: (n, m); C1: (p, n) estimated output; C2: (q, n) normalised measurement;
        gamma: attenuation level > 0 (may be ``math.inf``).

    Returns:
        X (n, n), symmetric positive semidefinite.

    Raises:
        HinfNotSolvable: Hamiltonian eigenvalues on the imaginary axis, X1 singular (X unbounded),
            X not symmetric PSD, A - X R not Hurwitz, or the filter Af = A - X C2^T C2 unstable.
    """
    a = np.asarray(A, dtype=float)
    b1, c1, c2 = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (B1, C1, C2))
    n = a.shape[0]
    if a.shape != (n, n) or b1.shape[0] != n or c1.shape[1] != n or c2.shape[1] != n:
        msg = f'inconsistent shapes A {a.shape}, B1 {b1.shape}, C1 {c1.shape}, C2 {c2.shape}'
        raise HinfError(msg)
    if not (gamma > 0.0):
        msg = f'gamma must be > 0, got {gamma!r}'
        raise HinfError(msg)
    # symplectic diagonal scaling S = diag(D, D^-1) (x = D x~): H~ = S H S^-1 is the Hamiltonian
    # of (D^-1 A D, D^-1 B1, C D); it equilibrates badly scaled plants, X = D X~ D.
    r0 = _r_matrix(c1, c2, gamma)
    ham0 = np.block([[a.T, -r0], [-(b1 @ b1.T), -a]])
    _, (sca, _) = sla.matrix_balance(ham0, permute=False, separate=True)
    dsc = np.sqrt(sca[n:] / sca[:n])
    a_s = a * (dsc[None, :] / dsc[:, None])
    b1_s, c1_s, c2_s = b1 / dsc[:, None], c1 * dsc[None, :], c2 * dsc[None, :]
    r = _r_matrix(c1_s, c2_s, gamma)
    q = b1_s @ b1_s.T
    ham = np.block([[a_s.T, -r], [-q, -a_s]])
    scale = float(np.linalg.norm(ham, 1))
    ev = np.linalg.eigvals(ham)
    if np.min(np.abs(ev.real)) <= 1e-10 * scale:
        raise HinfNotSolvable('Hamiltonian has eigenvalues on the imaginary axis', gamma)
    _, z, sdim = sla.schur(ham, output='real', sort='lhp')
    if sdim != n:
        raise HinfNotSolvable(f'stable invariant subspace has dimension {sdim}, not {n}', gamma)
    x1, x2 = z[:n, :n], z[n:, :n]
    if np.linalg.cond(x1) > 1e12:
        raise HinfNotSolvable('X1 is singular (X unbounded: gamma below gamma_min)', gamma)
    xs = np.linalg.solve(x1.T, x2.T).T
    if np.linalg.norm(xs - xs.T) > 1e-6 * max(np.linalg.norm(xs), 1e-300):
        raise HinfNotSolvable('X is not symmetric', gamma)
    xs = 0.5 * (xs + xs.T)
    # one Newton-Kleinman step: (A - X R) dX + dX (A - X R)^T = -Res(X), in scaled coordinates
    res0 = riccati_residual(a_s, b1_s, c1_s, c2_s, gamma, xs)
    if res0 > 1e-15:
        resm = a_s @ xs + xs @ a_s.T - xs @ r @ xs + q
        try:
            dx = sla.solve_continuous_lyapunov(a_s - xs @ r, -resm)
            x_new = xs + 0.5 * (dx + dx.T)
            if riccati_residual(a_s, b1_s, c1_s, c2_s, gamma, x_new) < res0:
                xs = x_new
        except (np.linalg.LinAlgError, ValueError):
            pass
    if np.min(np.linalg.eigvalsh(xs)) < -1e-9 * np.linalg.norm(xs):
        raise HinfNotSolvable('X is not positive semidefinite', gamma)
    x = dsc[:, None] * xs * dsc[None, :]
    r = r0
    if _hurwitz_margin(a - x @ r) >= 0.0:
        raise HinfNotSolvable('A - X (C2^T C2 - gamma^-2 C1^T C1) is not Hurwitz', gamma)
    if _hurwitz_margin(a - x @ c2.T @ c2) >= 0.0:
        raise HinfNotSolvable('filter matrix Af = A - X C2^T C2 is not Hurwitz', gamma)
    return x


def hinf_solvable(
    A: np.ndarray, B1: np.ndarray, C1: np.ndarray, C2: np.ndarray, gamma: float
) -> bool:
    """True if :func:`solve_hinf_riccati` admits a solution at ``gamma``."""
    try:
        solve_hinf_riccati(A, B1, C1, C2, gamma)
    except HinfNotSolvable:
        return False
    return True


def min_gamma(
    A: np.ndarray, B1: np.ndarray, C1: np.ndarray, C2: np.ndarray, rtol: float = 1e-4
) -> float:
    """Smallest solvable gamma by geometric bisection, to relative precision ``rtol``.

    Returns the upper end of the final bracket (solvable; ``gamma/(1 + rtol)`` is not).

    Raises:
        HinfError: not solvable even at gamma = 1e30 (plant not detectable/stabilisable).
    """
    hi = 1.0
    for _ in range(110):
        if hinf_solvable(A, B1, C1, C2, hi):
            break
        hi *= 2.0
    else:
        msg = 'H-infinity filter not solvable for any gamma up to 1e30 (check detectability)'
        raise HinfError(msg)
    lo = hi
    for _ in range(110):
        lo *= 0.5
        if not hinf_solvable(A, B1, C1, C2, lo):
            break
    else:
        return hi
    hi = min(hi, 2.0 * lo)
    while hi / lo > 1.0 + rtol:
        mid = math.sqrt(lo * hi)
        if hinf_solvable(A, B1, C1, C2, mid):
            hi = mid
        else:
            lo = mid
    return hi


def discretise(sys: StateSpace, cfg: HinfConfig) -> StateSpace:
    """Discrete filter for ``cfg.sample_dt_s`` by ``cfg.discretisation`` (module docstring).

    Prewarped Tustin: s = alpha (z - 1)/(z + 1), alpha = omega0 / tan(omega0 T / 2), i.e. the
    bilinear transform with the effective step 2/alpha.
    """
    if cfg.discretisation == 'tustin':
        dt_eff = 2.0 / _tustin_alpha(cfg)
        ad, bd, cd, dd, _ = signal.cont2discrete(tuple(sys), dt_eff, method='bilinear')
    else:
        ad, bd, cd, dd, _ = signal.cont2discrete(tuple(sys), cfg.sample_dt_s, method='zoh')
    return StateSpace(ad, bd, cd, dd)


def ss_response(sys: StateSpace, points: np.ndarray) -> np.ndarray:
    """SISO response ``C (pI - A)^-1 B + D`` at complex points p (s or z), shape (k,)."""
    p = np.atleast_1d(np.asarray(points, dtype=complex))
    n = sys.A.shape[0]
    m = p[:, None, None] * np.eye(n)[None] - sys.A[None]
    rhs = np.broadcast_to(sys.B.astype(complex), (p.size, n, 1))
    sol = np.linalg.solve(m, rhs)[:, :, 0]
    return (sol @ sys.C[0].astype(complex)) + sys.D[0, 0]


def discrete_group_delay(sys: StateSpace, dt_s: float, f_hz: np.ndarray) -> np.ndarray:
    """Group delay -d(arg H)/d(omega) [s] of a discrete SISO system at ``f_hz`` (analytic).

    H(z) = C (zI - A)^-1 B + D, z = exp(j omega T): dH/d omega = -j T z C (zI - A)^-2 B.
    """
    f = np.atleast_1d(np.asarray(f_hz, dtype=float))
    z = np.exp(2j * math.pi * f * dt_s)
    n = sys.A.shape[0]
    m = z[:, None, None] * np.eye(n)[None] - sys.A[None]
    rb = np.linalg.solve(m, np.broadcast_to(sys.B.astype(complex), (f.size, n, 1)))
    r2b = np.linalg.solve(m, rb)[:, :, 0]
    h = (rb[:, :, 0] @ sys.C[0]) + sys.D[0, 0]
    dh = -1j * dt_s * z * (r2b @ sys.C[0])
    return -np.imag(dh / h)


def _readonly(m: np.ndarray) -> np.ndarray:
    m = np.array(m, dtype=float)
    m.setflags(write=False)
    return m


@dataclass(frozen=True, eq=False)
class HinfDesign:
    """A designed filter: continuous (Eq. 9) and discrete matrices, gamma, checks, f0 metrics.

    Frequencies in Hz, phases in degrees (lag positive), delays in seconds.
    """

    cfg: HinfConfig
    plant: Plant
    gamma_min: float
    gamma: float
    X: np.ndarray  # (n, n) Riccati solution (Eq. 8)
    continuous: StateSpace  # (Af, Bf, Cf, Df) (Eq. 9), raw measurement units
    discrete: StateSpace  # (Ad, Bd, Cd, Dd) for cfg.sample_dt_s
    riccati_residual: float  # relative, see riccati_residual()
    gain_f0: float  # |F(e^{j w0 T})|
    phase_lag_deg_f0: float  # -arg F at f0 [deg]
    phase_delay_s: float  # -arg F / omega0 at f0 [s]
    group_delay_s: float  # -d arg F / d omega at f0 [s]
    bound_f0_error: float  # H-inf guarantee |1 - F(j w0)| <= gamma / |h(j w0)|
    bound_stop_gain: float  # H-inf guarantee max |F| for f >= STOP_BAND_HZ

    @property
    def order(self) -> int:
        """Number of filter states."""
        return int(self.continuous.A.shape[0])

    def response(self, f_hz: np.ndarray | float) -> np.ndarray:
        """Discrete frequency response F(e^{j 2 pi f T}) (complex, shape (k,))."""
        f = np.atleast_1d(np.asarray(f_hz, dtype=float))
        return ss_response(self.discrete, np.exp(2j * math.pi * f * self.cfg.sample_dt_s))

    def continuous_response(self, f_hz: np.ndarray | float) -> np.ndarray:
        """Continuous frequency response F(j 2 pi f) (complex, shape (k,))."""
        f = np.atleast_1d(np.asarray(f_hz, dtype=float))
        return ss_response(self.continuous, 2j * math.pi * f)

    def group_delay(self, f_hz: np.ndarray | float) -> np.ndarray:
        """Group delay of the discrete filter [s] at ``f_hz``."""
        return discrete_group_delay(self.discrete, self.cfg.sample_dt_s, f_hz)

    def summary(self) -> dict[str, float | int | str]:
        """Scalar facts of the design (for diagnostics and reports)."""
        return {
            'form': self.cfg.form,
            'order': self.order,
            'omega0_rad_s': self.cfg.omega0_rad_s,
            'gamma_min': self.gamma_min,
            'gamma': self.gamma,
            'riccati_residual': self.riccati_residual,
            'gain_f0_db': 20.0 * math.log10(self.gain_f0),
            'phase_lag_deg_f0': self.phase_lag_deg_f0,
            'phase_delay_s': self.phase_delay_s,
            'group_delay_s': self.group_delay_s,
            'delay_at_f0_s': max(0.0, self.phase_delay_s),
            'bound_f0_error': self.bound_f0_error,
            'bound_stop_gain': self.bound_stop_gain,
        }


def _stop_band_bound(cfg: HinfConfig, plant: Plant, gamma: float) -> float:
    """max over discrete f in [STOP_BAND_HZ, 0.999 Nyquist] of gamma / |noise weight| there.

    The H-infinity bound |F| sqrt(|W_v|^2 + |sigma_b/s|^2 + sigma_v^2) <= gamma, evaluated at the
    continuous images (prewarped Tustin) of the discrete stop-band frequencies.
    """
    nyq = 0.5 / cfg.sample_dt_s
    if STOP_BAND_HZ >= nyq:
        return 0.0
    fd = np.geomspace(STOP_BAND_HZ, 0.999 * nyq, 400)
    if cfg.discretisation == 'tustin':
        wc = _tustin_alpha(cfg) * np.tan(math.pi * fd * cfg.sample_dt_s)
    else:
        wc = 2.0 * math.pi * fd
    pw = np.full(fd.shape, plant.sigma_v**2)
    if plant.weight is not None:
        pw = pw + np.abs(ss_response(plant.weight, 1j * wc)) ** 2
    if cfg.form == 'weighted' and cfg.bias_sigma > 0.0:
        pw = pw + (cfg.bias_sigma / wc) ** 2
    return float(np.max(gamma / np.sqrt(pw)))


@functools.lru_cache(maxsize=64)
def design(cfg: HinfConfig) -> HinfDesign:
    """Design the H-infinity filter of ``cfg`` (Eq. 8-9) and discretise it (cached per config).

    Raises:
        HinfError: if the design fails (not solvable, residual above 1e-9, unstable discrete poles).
    """
    plant = plant_ss(cfg)
    plant = plant._replace(
        A=_readonly(plant.A),
        B1=_readonly(plant.B1),
        C1=_readonly(plant.C1),
        C2n=_readonly(plant.C2n),
        weight=None if plant.weight is None else StateSpace(*(_readonly(m) for m in plant.weight)),
    )
    gmin = min_gamma(plant.A, plant.B1, plant.C1, plant.C2n)
    gamma = (1.0 + cfg.gamma_margin) * gmin
    x = solve_hinf_riccati(plant.A, plant.B1, plant.C1, plant.C2n, gamma)
    res = riccati_residual(plant.A, plant.B1, plant.C1, plant.C2n, gamma, x)
    if res > 1e-9:
        msg = f'Riccati residual {res:.3g} exceeds 1e-9 (ill-conditioned design; check the weights)'
        raise HinfError(msg)
    af = plant.A - x @ plant.C2n.T @ plant.C2n
    bf = x @ plant.C2n.T / plant.sigma_v
    cont = StateSpace(af, bf, plant.C1.copy(), np.zeros((1, 1)))
    disc = discretise(cont, cfg)
    rho = float(np.max(np.abs(np.linalg.eigvals(disc.A))))
    if rho >= 1.0:
        msg = f'discrete filter unstable: spectral radius {rho:.6g} >= 1'
        raise HinfError(msg)
    f0 = cfg.f0_hz
    h0 = complex(ss_response(disc, np.exp(2j * math.pi * f0 * cfg.sample_dt_s))[0])
    lag = -math.degrees(math.atan2(h0.imag, h0.real))
    gd = float(discrete_group_delay(disc, cfg.sample_dt_s, f0)[0])
    return HinfDesign(
        cfg=cfg,
        plant=plant,
        gamma_min=gmin,
        gamma=gamma,
        X=_readonly(x),
        continuous=StateSpace(*(_readonly(m) for m in cont)),
        discrete=StateSpace(*(_readonly(m) for m in disc)),
        riccati_residual=res,
        gain_f0=abs(h0),
        phase_lag_deg_f0=lag,
        phase_delay_s=math.radians(lag) / cfg.omega0_rad_s,
        group_delay_s=gd,
        bound_f0_error=gamma / cfg.sigma_w,
        bound_stop_gain=_stop_band_bound(cfg, plant, gamma),
    )


#: Wave band over which the delay of the 'lines' form is fitted [Hz] (deck motion lives there).
BAND_HZ = (0.05, 0.5)


def pass_band_max_hz(cfg: HinfConfig) -> float:
    """Upper edge of the band the filter passes undistorted [Hz]: where a predictor should stop.

    ``form='lines'``: 0.8 x the lowest interference line (the notch shoulder starts above it),
    at most 1 Hz; without lines 1 Hz. Other forms: the design stop band ``STOP_BAND_HZ``.
    """
    if cfg.form != 'lines':
        return STOP_BAND_HZ
    return min([1.0] + [0.8 * f for f in cfg.lines_hz])


def band_delay_s(d: HinfDesign, band_hz: tuple[float, float] = BAND_HZ) -> float:
    """Least-squares delay of the discrete filter over the wave band [s].

    The tau that minimises ``sum_f W(f) (phi(f) - 2 pi f tau)^2`` with phi = -arg F(e^{j w T})
    (unwrapped) on 200 frequencies in ``band_hz`` (clipped to :func:`pass_band_max_hz`) and W the
    broad wave model's power |h_b(j w)|^2 at the design's omega0: the delay a broadband deck sees.
    For a filter that is a pure delay over the band it is exactly that delay.
    """
    cfg = d.cfg
    hi = min(band_hz[1], pass_band_max_hz(cfg))
    f = np.linspace(band_hz[0], hi, 200)
    h = d.response(f)
    phi = -np.unwrap(np.angle(h))
    w = 2.0 * math.pi * f
    w0 = cfg.omega0_rad_s
    xi = cfg.wave_xi if cfg.form == 'lines' else cfg.xi
    weight = w0**4 / np.abs(w0 * w0 - w * w + 2j * xi * w0 * w) ** 2
    return float(np.sum(weight * w * phi) / np.sum(weight * w * w))


def line_time_constants_s(d: HinfDesign) -> tuple[float, ...]:
    """Settling time constant of the notch at each interference line [s] (``cfg.lines_hz`` order).

    The filter's zero at a line is exact, but its internal model of the line starts from rest: the
    residual of a line present from t = 0 decays as e^(-t/tau) with the discrete pole nearest the
    line, z = e^((-1/tau + j 2 pi f) T). tau = -T / ln|z| of the pole whose frequency
    arg z / (2 pi T) is closest to the line. Empty without lines (other forms).
    """
    cfg = d.cfg
    if cfg.form != 'lines' or not cfg.lines_hz:
        return ()
    z = np.linalg.eigvals(d.discrete.A)
    z = z[z.imag > 0.0]
    f = np.angle(z) / (2.0 * math.pi * cfg.sample_dt_s)
    return tuple(
        float(-cfg.sample_dt_s / math.log(abs(z[int(np.argmin(np.abs(f - fl)))])))
        for fl in cfg.lines_hz
    )


def filter_delay_s(cfg: HinfConfig) -> float:
    """Delay the filter adds [s], for the controller's lead time (never negative).

    ``form='lines'``: :func:`band_delay_s`, the filter being close to a pure delay over the whole
    wave band. Other forms: the phase delay at f0, ``max(0, -arg F(e^{j w0 T}) / w0)``. For the
    band-pass forms the phase delay (about 0: the filter has ~0 deg lag at f0) and the group
    delay (about 3 s: the envelope delay) differ widely. The controller shifts the whole
    prediction in time, which for a narrow-band wave signal must match the carrier phase, i.e.
    the phase delay; adding the group delay would rotate the compensated carrier by w0 * tau_g
    (~200 deg). Negative values (a slight lead) are clipped to 0 (the controller's
    ``filter_delay_s`` range starts at 0). The group delay is :attr:`HinfDesign.group_delay_s`.
    """
    d = design(cfg)
    if cfg.form == 'lines':
        return max(0.0, band_delay_s(d))
    return max(0.0, d.phase_delay_s)


def with_omega0(cfg: HinfConfig, omega0_rad_s: float) -> HinfConfig:
    """Copy of ``cfg`` with another dominant frequency (validated)."""
    return dataclasses.replace(cfg, omega0_rad_s=float(omega0_rad_s))
