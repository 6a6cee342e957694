"""Forecast fusion (wave_predictor.fusion): alpha = 1 is the wrapped predictor; fusing forecasts
that agree is a no-op; on forecasts with independent per-update errors the fused error is the
truncated exponential average the recursion gives (exactly, on the realised noise) and its
variance falls by the closed-form factor; an irregular step restarts; beyond H the wrapped
predictor answers; the wrapped predictor's own attributes stay reachable (the node's wrapping:
test_nodes.py). Seeded; no test depends on luck.

The recursion (module docstring), on the grid h_j = j·dt, j = 0..J (h_J = H)::

    S_k(h_j) = alpha R_k(h_j) + (1 - alpha) S_{k-1}(h_{j+1}),   S_{k-1}(h_{J+1}) := R_k(h_J)

With R_k(h) = f(t_k + h) + e_k (truth plus an error e_k common to all horizons of update k) and
regular steps (t_k + h_j = t_{k-1} + h_{j+1}), every term targets the same instant, so
S_k(h_j) = f(t_k + h_j) + E_k(j) with, after n = J - j fused ticks (beta = 1 - alpha)::

    E_k(j) = sum_{i<n} alpha beta^i e_{k-i} + beta^n e_{k-n}       (weights c_i, sum c_i = 1)

For i.i.d. e of variance s^2: Var E = s^2 sum c_i^2 -> s^2 alpha/(2 - alpha) (n -> inf), and the
tick-to-tick change E_k - E_{k-1} = sum (c_i - c_{i-1}) e_{k-i} has variance
s^2 sum (c_i - c_{i-1})^2 -> 2 s^2 alpha^2/(2 - alpha), against 2 s^2 raw: a ratio alpha^2/(2 - alpha).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from wave_predictor.base import Predictor, PredictorError
from wave_predictor.fusion import FusedPredictor

DT = 0.02
H = 1.0  # fused horizon: grid 0, DT, ..., H (51 points)
T0 = 3.0


def truth(t: np.ndarray) -> np.ndarray:
    """A known deck-like signal f(t): (k,) -> (k, 3) [heave_m, roll_rad, pitch_rad]."""
    t = np.asarray(t, dtype=float).reshape(-1)
    return np.column_stack(
        [
            0.4 * np.sin(2 * np.pi * 0.12 * t + 0.3) + 0.2 * np.cos(2 * np.pi * 0.21 * t),
            0.03 * np.sin(2 * np.pi * 0.17 * t - 1.1),
            0.02 * np.cos(2 * np.pi * 0.25 * t + 0.7) + 0.01,
        ]
    )


class KnownPredictor(Predictor):
    """Forecasts ``f(t_last + h) + e_k``: the truth plus, if ``sigma > 0``, an independent seeded
    error e_k (3,) drawn once per update and common to every horizon (a level jitter)."""

    name = 'known'

    def __init__(self, sample_dt_s: float, sigma: float = 0.0, seed: int = 0) -> None:
        super().__init__(sample_dt_s)
        self.sigma = float(sigma)
        self.seed = seed
        self._rng = np.random.default_rng(seed)
        self._e = np.zeros(3)
        self.errors: list[np.ndarray] = []  # e_k of every update, in order
        self.marker = 'inner'  # an attribute only the wrapped predictor has

    def _update(self, t_s: float, y: np.ndarray, dt_s: float | None) -> None:
        self._e = self._rng.normal(0.0, self.sigma, 3) if self.sigma > 0.0 else np.zeros(3)
        self.errors.append(self._e.copy())

    def _predict(self, horizons_s: np.ndarray) -> np.ndarray:
        assert self._t_last is not None
        return truth(self._t_last + horizons_s) + self._e

    def _reset(self) -> None:
        self._rng = np.random.default_rng(self.seed)
        self._e = np.zeros(3)

    @property
    def healthy(self) -> bool:
        return self._t_last is not None


def fused_weights(alpha: float, n: int) -> np.ndarray:
    """c_0..c_n of E_k(j) after n = J - j fused ticks (module docstring above)."""
    beta = 1.0 - alpha
    return np.concatenate([alpha * beta ** np.arange(n), [beta**n]])


def sample_variance_rel_std(coeffs: np.ndarray, n_samples: int) -> float:
    """Relative std of the sample variance of N values of x_k = sum_i coeffs_i e_{k-i}, e i.i.d.
    Gaussian (Bartlett): Var(s^2)/sigma_x^4 = (2/N) sum_tau rho(tau)^2, rho the autocorrelation."""
    acov = np.correlate(coeffs, coeffs, mode='full')
    rho = acov / acov[coeffs.size - 1]
    return math.sqrt(2.0 * float(np.sum(rho**2)) / n_samples)


GRID = np.arange(51) * DT
OFF_GRID = np.array([0.0, 0.013, 0.25, 0.3337, 0.99, 1.0])
BEYOND = np.array([1.0 + 1e-6, 1.02, 1.7, 4.0])


def stream_times(n: int, gaps: dict[int, float] | None = None) -> np.ndarray:
    """n sample times from T0 every DT (k·DT, no accumulated rounding), with ``gaps`` {k: extra s}."""
    extra = np.zeros(n)
    for k, g in (gaps or {}).items():
        extra[k:] += g
    return T0 + np.arange(n) * DT + extra


# ------------------------------------------------------------------------------------ (a)
def test_alpha_one_is_bit_identical_to_the_wrapped_predictor() -> None:
    # two independent instances fed the same stream: the wrapped one must forecast exactly like
    # the bare one at grid, off-grid and beyond-H horizons, through a gap and a reset
    bare, fused = KnownPredictor(DT, 0.01, 5), FusedPredictor(KnownPredictor(DT, 0.01, 5), 1.0, H)
    times = stream_times(120, {40: 0.05, 90: 1.0})
    for k, t in enumerate(times):
        if k == 100:
            bare.reset()
            fused.reset()
        bare.update(t, truth(np.array([t]))[0])
        fused.update(t, truth(np.array([t]))[0])
        for hs in (GRID, OFF_GRID, BEYOND):
            assert np.array_equal(fused.predict(hs), bare.predict(hs))
    assert fused.t_last == bare.t_last and fused.healthy == bare.healthy
    assert {k: v for k, v in fused.stats().items() if not k.startswith('fusion_')} == bare.stats()


# ------------------------------------------------------------------------------------ (b)
@pytest.mark.parametrize('alpha', [0.01, 0.05, 0.3, 0.7, 0.99, 1.0])
def test_fusing_forecasts_that_agree_is_a_no_op(alpha: float) -> None:
    # R_k(h) = f(t_k + h) exactly: every term of the average is f of the same instant; 1e-12 is
    # float64 rounding of t_{k-1} + h_{j+1} vs t_k + h_j (~1e-15 s at t ~ 10 s times |f'| < 1,
    # accumulated over <= 1/alpha = 100 effective terms), far below any fusion effect (~1e-3)
    fused = FusedPredictor(KnownPredictor(DT), alpha, H)
    for t in stream_times(400):
        fused.update(t, truth(np.array([t]))[0])
        for hs in (GRID, BEYOND):
            np.testing.assert_allclose(fused.predict(hs), truth(t + hs), rtol=0, atol=1e-12)
    # off the grid the fused forecast is linear between grid points: within the interpolation
    # bound dt^2/8 max|f''|, max|f''| <= the heave's 0.4 (2 pi 0.12)^2 + 0.2 (2 pi 0.21)^2 (the
    # largest channel; roll 0.03 (2 pi 0.17)^2, pitch 0.02 (2 pi 0.25)^2 are smaller). At
    # alpha = 1 the wrapped predictor answers off the grid too (exact).
    t = fused.t_last
    assert t is not None
    f2_max = 0.4 * (2 * np.pi * 0.12) ** 2 + 0.2 * (2 * np.pi * 0.21) ** 2
    np.testing.assert_allclose(
        fused.predict(OFF_GRID), truth(t + OFF_GRID), rtol=0, atol=DT**2 / 8 * f2_max + 1e-12
    )


# ------------------------------------------------------------------------------------ (c)
ALPHA = 0.2
H_FIX = 0.3  # the fixed horizon looked at (about the controller's lead time)
N_WARM, N_TICKS = 100, 20_000  # warm-up > J = 50 ticks: the average at H_FIX is complete


@pytest.fixture(scope='module')
def noisy_run() -> dict[str, np.ndarray]:
    """Truth + seeded per-update errors (sigma 1 cm / 1 cm-rad), fused with ALPHA: the fused and
    raw forecasts at H_FIX, the truth there and the realised errors, over N_TICKS ticks."""
    inner = KnownPredictor(DT, sigma=0.01, seed=2024)
    fused = FusedPredictor(inner, ALPHA, H)
    hs = np.array([H_FIX])
    times = stream_times(N_WARM + N_TICKS)
    got, raw = np.empty((times.size, 3)), np.empty((times.size, 3))
    for k, t in enumerate(times):
        fused.update(t, truth(np.array([t]))[0])
        got[k] = fused.predict(hs)[0]
        raw[k] = inner.predict(hs)[0]
    return {'fused': got, 'raw': raw, 'truth': truth(times + H_FIX), 'e': np.array(inner.errors)}


def test_fused_error_is_the_truncated_exponential_average_of_the_realised_errors(
    noisy_run: dict[str, np.ndarray],
) -> None:
    # exact, not statistical: E_k(j) = sum_i c_i e_{k-i} on this very noise realisation; 1e-12 is
    # float64 rounding on values ~1 (see the no-op test)
    n = int(round((H - H_FIX) / DT))  # J - j = 35 fused ticks at H_FIX
    c = fused_weights(ALPHA, n)
    e = noisy_run['e']
    want = np.array([c @ e[k - np.arange(n + 1)] for k in range(N_WARM, e.shape[0])])
    np.testing.assert_allclose(
        noisy_run['fused'][N_WARM:] - noisy_run['truth'][N_WARM:], want, rtol=0, atol=1e-12
    )
    np.testing.assert_allclose(noisy_run['raw'] - noisy_run['truth'], e, rtol=0, atol=1e-12)


def test_jitter_at_a_fixed_horizon_falls_by_the_closed_form_factor(
    noisy_run: dict[str, np.ndarray],
) -> None:
    n = int(round((H - H_FIX) / DT))
    c = fused_weights(ALPHA, n)
    dc = np.diff(np.concatenate([[0.0], c, [0.0]]))  # coefficients of E_k - E_{k-1}
    err_f = (noisy_run['fused'] - noisy_run['truth'])[N_WARM:]
    err_r = (noisy_run['raw'] - noisy_run['truth'])[N_WARM:]
    n_samples = err_f.size  # 3 independent channels x N_TICKS

    # level: Var(fused error) / Var(raw error) = sum c^2 -> alpha/(2 - alpha) = 1/9 at alpha = 0.2
    level_want = float(np.sum(c**2))
    b2n = (1 - ALPHA) ** (2 * n)  # the truncation: 0.8^70 = 1.6e-7
    assert level_want == pytest.approx(ALPHA / (2 - ALPHA) * (1 - b2n) + b2n, rel=1e-12)
    assert level_want == pytest.approx(ALPHA / (2 - ALPHA), rel=1e-5)
    level_got = float(np.mean(err_f**2) / np.mean(err_r**2))
    # tick-to-tick: Var(dE fused) / Var(dE raw) = sum dc^2 / 2 -> alpha^2/(2 - alpha) = 1/45
    jitter_want = float(np.sum(dc**2)) / 2.0
    assert jitter_want == pytest.approx(ALPHA**2 / (2 - ALPHA), rel=1e-5)
    jitter_got = float(np.mean(np.diff(err_f, axis=0) ** 2) / np.mean(np.diff(err_r, axis=0) ** 2))

    # tolerance: 5 standard deviations of the ratio of the two sample variances (zero-mean errors,
    # N = 60 000 values each). Each relative std is Bartlett's sqrt(2 sum rho^2 / N) for the
    # process's own autocorrelation rho (level: fused 0.012, raw 0.006; tick-to-tick: fused 0.006,
    # raw 0.007); the sum bounds the ratio's relative std (the two estimates are positively
    # correlated, which only narrows it). 5 sigma: any seed passes but with probability ~1e-6,
    # while the tolerances (~9 % and ~7 %) stay far from the nearest wrong answers (no fusion:
    # ratio 1; alpha itself: 0.2 vs 0.111; the level factor for the jitter: 0.111 vs 0.022).
    tol_level = 5 * (
        sample_variance_rel_std(c, n_samples) + sample_variance_rel_std(np.ones(1), n_samples)
    )
    tol_jitter = 5 * (
        sample_variance_rel_std(dc, n_samples)
        + sample_variance_rel_std(np.array([1.0, -1.0]), n_samples)
    )
    assert tol_level < 0.1 and tol_jitter < 0.1
    assert level_got == pytest.approx(level_want, rel=tol_level)
    assert jitter_got == pytest.approx(jitter_want, rel=tol_jitter)


# ------------------------------------------------------------------------------------ (d)
def test_an_irregular_step_restarts_the_average_and_beyond_h_the_wrapped_predictor_answers() -> (
    None
):
    fused = FusedPredictor(KnownPredictor(DT, 0.01, 9), 0.3, H)
    times = stream_times(80, {60: DT})  # tick 60 comes 2·DT after tick 59
    for k, t in enumerate(times):
        fused.update(t, truth(np.array([t]))[0])
        raw = fused.inner.predict(GRID)
        if k == 0 or k == 60:  # first sample, irregular step: raw
            assert np.array_equal(fused.predict(GRID), raw)
        elif k in (59, 61):  # regular steps: fused (the noise averaged)
            assert np.abs(fused.predict(GRID) - raw).max() > 1e-4
        assert np.array_equal(fused.predict(BEYOND), fused.inner.predict(BEYOND))
    assert fused.restarts == 1  # the first sample is not a restart
    assert fused.stats()['fusion_restarts'] == 1 and fused.stats()['fusion_alpha'] == 0.3
    # a reset forgets the average (the next sample starts afresh) and is not counted as a restart
    fused.reset()
    t = times[-1] + DT
    fused.update(t, truth(np.array([t]))[0])
    assert np.array_equal(fused.predict(GRID), fused.inner.predict(GRID)) and fused.restarts == 1
    assert fused.n_updates == 1 and fused.inner.n_updates == 1


def test_alpha_is_validated() -> None:
    for alpha in (0.0, -0.1, 1.0001, float('nan')):
        with pytest.raises(PredictorError, match='fusion_alpha'):
            FusedPredictor(KnownPredictor(DT), alpha, H)


# ------------------------------------------------------------------------------------ (e)
class _Sine:
    """A MotionModel for the oracle: motion(t) -> (k, 3)."""

    def motion(self, t: object) -> np.ndarray:
        return truth(np.asarray(t, dtype=float))


def test_the_wrapped_predictor_s_attributes_are_reachable() -> None:
    """On wave_sim's oracle (a plugin; skipped where wave_sim is not installed)."""
    oracle = pytest.importorskip('wave_sim.oracle').OraclePredictor(DT, _Sine(), input_delay_s=0.1)
    fused = FusedPredictor(oracle, 0.5, H)
    assert fused.name == 'oracle' and fused.input_delay_s == 0.1 and fused.model is oracle.model
    t = 10.0
    fused.update(t, np.zeros(3))
    fused.observe_truth(
        t, truth(np.array([t]))[0] + np.array([0.05, 0.0, 0.0])
    )  # the oracle's own method
    assert oracle.stats()['n_truth'] == 1 and fused.stats()['n_truth'] == 1
    assert fused.stats()['truth_offset'][0] == pytest.approx(0.05)
    assert fused.stats()['label'].startswith('ORACLE')
    # the offset observed after tick 0 enters the average at tick 1 with weight alpha:
    # S_1(h) = alpha (f(t_1 + h - d) + delta) + (1 - alpha) f(t_1 + h - d)   (h < H)
    fused.update(t + DT, np.zeros(3))
    f = truth(np.array([t + DT + 0.2 - 0.1]))[0, 0]
    assert oracle.predict(np.array([0.2]))[0, 0] == pytest.approx(f + 0.05, abs=1e-12)
    assert fused.predict(np.array([0.2]))[0, 0] == pytest.approx(f + 0.5 * 0.05, abs=1e-12)
    assert not hasattr(fused, 'no_such_attribute')  # missing stays an AttributeError
    assert FusedPredictor(KnownPredictor(DT), 0.5, H).marker == 'inner'
