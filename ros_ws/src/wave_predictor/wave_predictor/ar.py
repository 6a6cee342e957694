"""Autoregressive baselines: recursive least-squares AR(p) and a batch least-squares reference.

Model, per channel, on a grid of step ``Δ = D·dt`` (``D`` = decimation)::

    y_n − μ = Σ_{j=1..p} a_j (y_{n−jD} − μ) + e_n

* **Decimation.** A 30-45 s memory at 50-100 Hz would need p = 1500-4500 lags; the deck motion has
  no energy above ~1 Hz, so the model runs on the stride-D grid (``D = round(1/(dt·fit_rate_hz))``,
  D = 1 for the 1.28 Hz buoy). No anti-alias filter is applied: it would delay the signal, and
  the input (H∞-filtered deck motion, or a buoy record) is already band-limited. The regressor is
  always the newest sample and its stride-D predecessors from the full-rate history, so every
  new sample is used for the forecast at once; the coefficients are updated every D samples.
* **RLS with forgetting** (λ = exp(−Δ/memory_s) per update): ``k = Pφ/(λ + φᵀPφ)``,
  ``a += k e``, ``P = (P − k φᵀP)/λ`` (symmetrised), with a trace cap against wind-up in calm
  stretches. μ is tracked by an exponential mean with the same memory.
* **Multi-step by iteration.** The forecast at ``kΔ``, k = 1..K, is the AR recursion run on its own
  outputs, written once per coefficient update as a (K, p) matrix ``F`` (rows of the companion
  matrix powers): ``ŷ = F φ``. Any horizon h is read off the not-a-knot cubic spline through the
  past grid samples and the K forecasts (weights cached per horizon set, so ``h`` need not be a
  multiple of Δ: the Path's 20 ms steps and the buoy's 0.78 s samples both work).
* Forecasts are clipped to ``μ ± clip_sigma·σ`` (σ the tracked std) as a safety net against an
  explosive fitted model; ``healthy`` is False while that happens or the history is too short.

:class:`LsArReference` is the independent check of the issue: ordinary least squares fitted once
on a training record (the first half) and then frozen.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from scipy.linalg import blas, cho_factor, cho_solve
from scipy.signal import lfilter

from wave_predictor.base import GridInterpolator, Predictor, PredictorError, RingBuffer
from wave_predictor.shrink import ShrinkSettings
from wavecomp_common.config import ConfigError, param, validate


@dataclasses.dataclass(frozen=True)
class ArConfig(ShrinkSettings):
    """Tunables of :class:`ArPredictor`."""

    order_s: float = param(
        45.0, 0.1, 600.0, 's', 'AR memory: p = round(order_s / Δ) lags (ignored if order > 0)'
    )
    order: int = param(0, 0, 512, '', 'AR order p on the decimated grid; 0 = from order_s')
    fit_rate_hz: float = param(
        2.0, 0.05, 1000.0, 'Hz', 'rate of the decimated AR grid (D = round(1/(dt·rate)), >= 1)'
    )
    memory_s: float = param(
        1800.0, 1.0, 1e6, 's', 'RLS forgetting time constant: λ = exp(−Δ/memory_s)'
    )
    p0: float = param(100.0, 1e-6, 1e9, '', 'initial RLS covariance, relative to 1/variance')
    max_horizon_s: float = param(
        10.0, 0.1, 600.0, 's', 'longest horizon the forecast matrix covers'
    )
    clip_sigma: float = param(6.0, 1.0, 1e3, '', 'forecasts clipped to mean ± clip_sigma·std')
    n_interp_past: int = param(4, 1, 64, '', 'past grid samples the interpolating spline uses')

    def __post_init__(self) -> None:
        validate(self)


@dataclasses.dataclass(frozen=True)
class LsArConfig(ArConfig):
    """Config of the batch LS reference: the issue's AR(30 s) (forgetting fields unused)."""

    order_s: float = param(
        30.0, 0.1, 600.0, 's', 'AR memory: p = round(order_s / Δ) lags (ignored if order > 0)'
    )
    shrink: bool = param(
        False, doc='shrink toward the mean by causal skill (off: the reference is the plain fit)'
    )


@dataclasses.dataclass(frozen=True)
class ArLsConfig(ShrinkSettings):
    """Tunables of :class:`ArLsPredictor` (``ar_ls``): the AR on the input's own grid (issue 18)."""

    order_s: float = param(
        30.0, 0.1, 600.0, 's', 'AR memory: p = round(order_s / Δ) lags (ignored if order > 0)'
    )
    order: int = param(0, 0, 2048, '', 'AR order p on the fit grid; 0 = from order_s')
    fit_rate_hz: float = param(
        20.0,
        0.05,
        1000.0,
        'Hz',
        'fit-grid rate cap: the input rate up to this (D = round(1/(dt·rate)), >= 1)',
    )
    memory_s: float = param(
        1800.0, 1.0, 1e6, 's', 'forgetting time constant of the weighted normal equations'
    )
    refit_period_s: float = param(
        10.0, 0.01, 3600.0, 's', 'the normal equations are solved again this often'
    )
    ridge_rel: float = param(
        1e-8, 0.0, 1.0, '', 'ridge added to the normal matrix, relative to its mean diagonal'
    )
    pairs_per_lag: float = param(
        10.0,
        0.0,
        1e4,
        '',
        'fit only the lags the data support: the order is the largest of p, p/2, p/4, ... (>= 2) '
        'with this many effective regression pairs per lag (0: always p, fitted once p pairs have '
        'come; 0 or >= 1). The forgetting caps the effective pairs near 2 memory_s / grid step',
    )
    max_horizon_s: float = param(5.0, 0.1, 600.0, 's', 'longest horizon the forecast matrix covers')
    clip_sigma: float = param(6.0, 1.0, 1e3, '', 'forecasts clipped to mean ± clip_sigma·std')
    n_interp_past: int = param(4, 1, 64, '', 'past grid samples the interpolating spline uses')

    def __post_init__(self) -> None:
        validate(self)
        if 0.0 < self.pairs_per_lag < 1.0:
            msg = (
                f'pairs_per_lag: {self.pairs_per_lag!r} would fit more lags than pairs; allowed 0 '
                f'(always p) or [1, 10000]'
            )
            raise ConfigError(msg)


@dataclasses.dataclass(frozen=True)
class ArShortConfig(ArConfig):
    """``ar_short``: the AR tuned for the control lead time (τ ≈ 0.23 s) rather than long horizons.

    A 10 s memory on a 10 Hz grid (p = 100 lags), regressed on the newest 50 Hz sample and its
    stride-5 predecessors, mixed (issue 13) with the same AR of each ``mix_orders_s`` memory
    (default one of 4 s) by their recent skill at the lead time (:class:`wave_predictor.mix.SkillMix`;
    the graph sets ``skill_horizon_s`` to the controller's lead time). Offline on the deck as the
    graph sees it (``wavecomp chain-eval``, docs/predictors.md §2b) the mixture's heave NRMSE at τ
    is 0.130 / 0.059 / 0.144 at Beaufort 3 / 4 / 5 against 0.135 / 0.069 / 0.173 for the 10 s AR
    alone.
    """

    order_s: float = param(
        10.0, 0.1, 600.0, 's', 'AR memory: p = round(order_s / Δ) lags (ignored if order > 0)'
    )
    fit_rate_hz: float = param(
        10.0, 0.05, 1000.0, 'Hz', 'rate of the decimated AR grid (D = round(1/(dt·rate)), >= 1)'
    )
    mix_orders_s: tuple[float, ...] = param(
        (4.0,),
        0.1,
        600.0,
        's',
        'memories of further ARs mixed with the order_s one by their recent skill '
        '(empty = the order_s AR alone)',
    )
    skill_horizon_s: float = param(
        0.23,
        0.001,
        10.0,
        's',
        "horizon at which the mixed ARs are scored: the controller's lead time (the graph sets it)",
    )
    skill_memory_s: float = param(
        10.0, 0.1, 3600.0, 's', "time constant of each mixed AR's running squared error"
    )


def ar_grid(sample_dt_s: float, cfg: ArConfig) -> tuple[int, int]:
    """(D, p): decimation factor and order on the decimated grid for an input period."""
    d = max(1, int(round(1.0 / (sample_dt_s * cfg.fit_rate_hz))))
    p = cfg.order if cfg.order > 0 else max(2, int(round(cfg.order_s / (d * sample_dt_s))))
    return d, p


def forecast_matrix(a: np.ndarray, n_steps: int) -> np.ndarray:
    """Iterated AR forecasts as a linear map of the regressor (newest first).

    ``ŷ_{n+k} = F[k−1] @ φ_n`` (φ_n = [y_n, y_{n−1}, ..., y_{n−p+1}]) for k = 1..K, the AR
    recursion run on its own outputs. In closed form ``F[k−1, l−1] = Σ_{i=0}^{k−1} ψ_i a_{k−1−i+l}``
    (a_j = 0 for j > p), ψ the AR's impulse response (ψ_0 = 1, ψ_i = Σ_j a_j ψ_{i−j}): F = L H
    with L the (K, K) lower-triangular Toeplitz matrix of ψ and H the (K, p) Hankel matrix
    H[r, l] = a_{r+l+1}; one batched matmul, O(K²p), instead of K sequential (p, p) steps
    (K p² in K calls: 1.3 ms against 0.34 ms at p = 100, K = 101; 27 against 1.1 ms at p = 600).
    ψ comes from :func:`scipy.signal.lfilter`.

    Args:
        a: (m, p) coefficients; n_steps: K. Returns: (m, K, p).
    """
    m, p = a.shape
    k = n_steps
    impulse = np.zeros(k)
    impulse[0] = 1.0
    psi = np.stack([lfilter([1.0], np.concatenate([[1.0], -a[c]]), impulse) for c in range(m)])
    windows = np.lib.stride_tricks.sliding_window_view
    # L[c, i, r] = ψ_{i−r} (0 for r > i): the length-K windows of [0]*(K−1) + ψ, each reversed
    low = windows(np.concatenate([np.zeros((m, k - 1)), psi], axis=1), k, axis=1)[:, :k, ::-1]
    hankel = windows(np.concatenate([a, np.zeros((m, k))], axis=1), p, axis=1)[:, :k]
    return np.matmul(low, hankel)


def fit_ls_ar(y: np.ndarray, p: int, stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Ordinary least-squares AR(p) on the stride grid of a record, all phases used.

    Args:
        y: (n, m) uniformly sampled training record; p: order; stride: D.
    Returns:
        a: (m, p) coefficients (newest lag first); mu: (m,) means removed before fitting.
    """
    y = np.asarray(y, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    n, m = y.shape
    if n <= (p + 1) * stride + p:
        msg = f'training record too short for AR({p}) with stride {stride}: {n} samples'
        raise PredictorError(msg)
    mu = y.mean(axis=0)
    yc = y - mu
    a = np.zeros((m, p))
    idx = np.arange(p * stride, n)
    for ch in range(m):
        x = np.stack([yc[idx - j * stride, ch] for j in range(1, p + 1)], axis=1)
        a[ch], *_ = np.linalg.lstsq(x, yc[idx, ch], rcond=None)
    return a, mu


class _ArForecaster(Predictor):
    """Shared history, regressor, forecast-matrix and spline machinery of the AR predictors."""

    def __init__(self, sample_dt_s: float, config: ArConfig | None) -> None:
        super().__init__(sample_dt_s)
        self.config = config or ArConfig()
        self.decimation, self.order = ar_grid(self.sample_dt_s, self.config)
        self.step_s = self.decimation * self.sample_dt_s
        self._n_steps = int(np.ceil(self.config.max_horizon_s / self.step_s)) + 1
        self._cap = (self.order + self.config.n_interp_past) * self.decimation + 1
        self._interp = GridInterpolator(self.step_s, self.config.n_interp_past, self._n_steps)
        self._clear(0)

    def _clear(self, m: int) -> None:
        self._m = m
        self._buf = RingBuffer(self._cap, m) if m else None
        self._a = np.zeros((m, self.order))
        self._mu = np.zeros(m)
        self._var = np.ones(m)
        self._f: np.ndarray | None = None
        self._grid: np.ndarray | None = None  # the grid forecasts of the current state (cache)
        self._n_seen = 0
        self._clipped = False

    def _reset(self) -> None:
        self._clear(0)

    def _append(self, y: np.ndarray, dt_s: float | None) -> None:
        if self._m != y.size:
            self._clear(y.size)
        assert self._buf is not None
        self._grid = None  # a new sample: the forecasts move
        miss = self._missing_steps(dt_s)
        if miss:
            assert self._y_last is not None
            for j in range(1, min(miss, self._cap) + 1):
                a = j / (miss + 1)
                self._buf.append((1.0 - a) * self._y_last + a * y)
                self._n_seen += 1
        self._buf.append(y)
        self._n_seen += 1

    @property
    def _ready(self) -> bool:
        return self._n_seen >= self._cap

    def _grid_step(
        self, y: np.ndarray, dt_s: float | None, start: bool
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Append ``y``; on a grid step (every D samples, history full) the regression pair
        (target (m,), regressor (m, p), mean removed, newest lag first), else None. ``start``:
        the fit's first step, whose mean and variance are those of the history."""
        first = self._m != y.size
        self._append(y, dt_s)
        if first:
            self._mu = y.copy()
        self._since += 1
        if self._since < self.decimation or not self._ready:
            return None
        self._since = 0
        assert self._buf is not None
        if start:
            hist = self._buf.last(self._cap)
            self._mu = hist.mean(axis=0)
            self._var = np.maximum(hist.var(axis=0), 1e-12)
        reg = self._buf.strided(self.order + 1, self.decimation) - self._mu  # newest first
        return reg[0], reg[1:].T

    def _forecast_grid(self) -> np.ndarray:
        """(npast+K, m) the last ``n_interp_past`` grid samples and the K iterated forecasts,
        mean removed: what every horizon is interpolated from. Computed once per state (the
        node, the skill mixture and the shrink ask the same state at different horizons) and
        dropped at the next sample or coefficient update."""
        if self._grid is not None:
            return self._grid
        assert self._buf is not None
        if self._f is None:
            self._f = forecast_matrix(self._a, self._n_steps)
        npast = self.config.n_interp_past
        past = self._buf.strided(self.order + npast - 1, self.decimation) - self._mu  # newest first
        phi = past[: self.order]  # (p, m)
        fc = np.einsum('mkp,pm->km', self._f, phi)  # (K, m)
        sd = np.sqrt(self._var)
        lim = self.config.clip_sigma * sd
        self._clipped = bool(np.any(np.abs(fc) > lim))
        fc = np.clip(fc, -lim, lim)
        self._grid = np.concatenate([past[:npast][::-1], fc], axis=0)
        return self._grid

    def _predict(self, horizons_s: np.ndarray) -> np.ndarray:
        if not self._ready:
            return self._persistence(horizons_s)
        out = self._interp.weights(horizons_s) @ self._forecast_grid() + self._mu
        out[horizons_s == 0.0] = self._y_last
        return out

    @property
    def coefficients(self) -> np.ndarray:
        """(m, p) current AR coefficients a_1..a_p (lag 1 first)."""
        return self._a.copy()

    def stats(self) -> dict[str, Any]:
        out = super().stats()
        out.update(order=self.order, decimation=self.decimation, step_s=self.step_s)
        return out


class ArPredictor(_ArForecaster):
    """Recursive least-squares AR(p) with forgetting on a decimated grid, iterated multi-step."""

    name = 'ar'

    def __init__(
        self, sample_dt_s: float, config: ArConfig | None = None, name: str = 'ar'
    ) -> None:
        super().__init__(sample_dt_s, config)
        self.name = name  # 'ar' or a tuned variant's registry name ('ar_short')
        self._lam = float(np.exp(-self.step_s / self.config.memory_s))
        self._alpha = 1.0 - self._lam  # exponential mean/variance weight per update
        self._n_rls = 0

    def _clear(self, m: int) -> None:
        super()._clear(m)
        self._p = np.zeros((m, self.order, self.order))
        self._n_rls = 0
        self._since = 0

    def _update(self, t_s: float, y: np.ndarray, dt_s: float | None) -> None:
        step = self._grid_step(y, dt_s, self._n_rls == 0)
        if step is None:
            return
        target, phi = step
        if self._n_rls == 0:  # start: P = p0/var·I (var of the history, _grid_step)
            self._p = (self.config.p0 / self._var)[:, None, None] * np.eye(self.order)[None]
        lam = self._lam
        pphi = np.einsum('mpq,mq->mp', self._p, phi)
        den = lam + np.einsum('mp,mp->m', phi, pphi)
        k = pphi / den[:, None]
        e = target - np.einsum('mp,mp->m', self._a, phi)
        self._a += k * e[:, None]
        self._p = (self._p - k[:, :, None] * pphi[:, None, :]) / lam
        self._n_rls += 1
        if self._n_rls % 64 == 0:
            self._p = 0.5 * (self._p + np.transpose(self._p, (0, 2, 1)))
            cap = 1e3 * self.config.p0 * self.order / self._var
            tr = np.trace(self._p, axis1=1, axis2=2)
            scale = np.where(tr > cap, cap / np.maximum(tr, 1e-300), 1.0)
            self._p *= scale[:, None, None]
        d = y - self._mu
        self._mu += self._alpha * d
        self._var += self._alpha * (d * d - self._var)
        self._var = np.maximum(self._var, 1e-12)
        self._f = None
        self._grid = None
        if not (np.all(np.isfinite(self._a)) and np.all(np.isfinite(self._p))):
            self._clear(self._m)

    @property
    def healthy(self) -> bool:
        return bool(self._m > 0 and self._n_rls >= 2 * self.order and not self._clipped)

    def stats(self) -> dict[str, Any]:
        out = super().stats()
        out.update(n_rls=self._n_rls, forgetting=self._lam)
        return out


class ArLsPredictor(_ArForecaster):
    """Exponentially weighted least-squares AR(p) on the input's own grid, iterated multi-step.

    The model of :class:`ArPredictor` fitted on a grid as fine as the input (up to
    ``fit_rate_hz``, 20 Hz) with a 30 s memory: p = 600 lags at 20 Hz, where RLS costs O(p²) in
    three p × p products per step (1.7 ms per sample at p = 450). Here each grid step adds its
    regressor to the weighted normal equations, ``R ← λR + φφᵀ``, ``r ← λr + φ e`` (one BLAS
    ``syr`` rank-1 update of R's upper triangle; the forgetting is carried as a growing weight
    λ⁻ⁿ on the newest term, renormalised now and then, so R is never rescaled per step), and
    every ``refit_period_s`` the coefficients are solved from them by Cholesky, ``(R + εI) a =
    r`` (ε = ``ridge_rel`` · mean diagonal). Causal and streaming: the fit at t uses samples up to t
    only. The mean and variance are the plain ones of the samples so far until ``memory_s`` of
    them have come, then exponential with that memory. The order grows with the data: each refit
    uses the largest of p, p/2, p/4, ... lags with ``pairs_per_lag`` (10) regression pairs per
    lag, so a short record gets a model it can support (:meth:`_solve`).
    """

    name = 'ar_ls'

    def __init__(self, sample_dt_s: float, config: ArLsConfig | None = None) -> None:
        super().__init__(sample_dt_s, config or ArLsConfig())  # type: ignore[arg-type]
        cfg: Any = self.config
        self._lam = float(np.exp(-self.step_s / cfg.memory_s))
        self._alpha = 1.0 - self._lam
        self._refit_steps = max(1, int(round(cfg.refit_period_s / self.step_s)))
        #: orders the fit may use, largest first: p, p/2, p/4, ... down to 2 lags (p alone with
        #: ``pairs_per_lag`` 0)
        self.candidate_orders = [self.order]
        while cfg.pairs_per_lag > 0.0 and self.candidate_orders[-1] // 2 >= 2:
            self.candidate_orders.append(self.candidate_orders[-1] // 2)
        # regression pairs before the first solve: enough for the smallest order (p without growth)
        ppl = cfg.pairs_per_lag
        self._first_fit = int(np.ceil(ppl * self.candidate_orders[-1])) if ppl > 0.0 else self.order

    def _clear(self, m: int) -> None:
        super()._clear(m)
        p = self.order
        self._rmat = [np.zeros((p, p), order='F') for _ in range(m)]
        self._rvec = np.zeros((m, p))
        self._wsum = 0.0  # Σ w and Σ w² (the effective number of pairs, Kish)
        self._w2sum = 0.0
        self._w = 1.0  # weight of the newest term, relative to the oldest kept scale
        self._n_ls = 0
        self.selected_order = 0  # the order of the current fit (0: none yet)
        self._since = 0
        self._since_fit = 0
        self._solved = False

    def _update(self, t_s: float, y: np.ndarray, dt_s: float | None) -> None:
        step = self._grid_step(y, dt_s, self._n_ls == 0)
        if step is None:
            return
        target, phi = step
        self._w /= self._lam
        for c in range(self._m):
            self._rmat[c] = _syr(self._w, phi[c], self._rmat[c])
        self._rvec += self._w * phi * target[:, None]
        self._wsum += self._w
        self._w2sum += self._w * self._w
        self._n_ls += 1
        if self._w > 1e8:  # renormalise: the same equations, the scale brought back to 1
            for c in range(self._m):
                self._rmat[c] /= self._w
            self._rvec /= self._w
            self._wsum /= self._w
            self._w2sum /= self._w * self._w
            self._w = 1.0
        # the plain mean and variance of what came until the memory is full, then exponential
        # (a mean frozen at the first few samples would bias every regressor after them)
        alpha = max(1.0 / (self._n_ls + self._cap), self._alpha)
        d = y - self._mu
        self._mu += alpha * d
        self._var = np.maximum(self._var + alpha * (d * d - self._var), 1e-12)
        self._since_fit += 1
        if self._n_ls >= self._first_fit and (
            not self._solved or self._since_fit >= self._refit_steps
        ):
            self._solve()

    def _solve(self) -> None:
        """Refit every channel: AR(q) from the leading q × q block of the normal equations (the
        lags are newest first, so that block is exactly AR(q)'s), q the largest candidate order
        with ``pairs_per_lag`` effective pairs per lag ((Σw)²/Σw², Kish's effective number).

        A 30 s memory on a 20-25 Hz grid is 600-750 lags: fitted on its first 750 pairs (30 s of
        data) it interpolated the noise (measured in a 140 s closed loop at Beaufort 4: heave
        NRMSE at the lead time 0.36 with always-p, 0.11 with this rule). One-step criteria (FPE,
        BIC) were tried and pick 5-23 lags for the heave, which the lead time's six steps punish.
        """
        self._since_fit = 0
        cfg: Any = self.config
        n_eff = self.n_effective
        q = next(
            (q for q in self.candidate_orders if cfg.pairs_per_lag * q <= n_eff),
            self.candidate_orders[-1],
        )
        a = np.zeros_like(self._a)
        for c in range(self._m):
            rm = self._rmat[c][:q, :q]
            ridge = cfg.ridge_rel * float(np.trace(rm)) / max(1, q) + 1e-300
            try:
                factor = cho_factor(rm + ridge * np.eye(q), lower=False, check_finite=False)
                a[c, :q] = cho_solve(factor, self._rvec[c, :q], check_finite=False)
            except np.linalg.LinAlgError:
                return  # not positive definite yet (a flat stretch): keep the last fit
        if np.all(np.isfinite(a)):
            self._a = a
            self._f = None
            self._grid = None
            self._solved = True
            self.selected_order = q

    @property
    def model_epoch(self) -> int:
        """Changes when the model changes in kind (here: its order), so a wrapper that learns the
        model's skill (:class:`~wave_predictor.shrink.SkillShrink`) starts over."""
        return self.selected_order

    @property
    def n_effective(self) -> float:
        """Effective number of regression pairs under the forgetting, (Σw)²/Σw² (Kish)."""
        return self._wsum**2 / max(self._w2sum, 1e-300)

    @property
    def healthy(self) -> bool:
        return bool(
            self._m > 0
            and self._solved
            and self._n_ls >= 2 * self.selected_order
            and not self._clipped
        )

    def stats(self) -> dict[str, Any]:
        out = super().stats()
        out.update(
            n_ls=self._n_ls,
            forgetting=self._lam,
            solved=self._solved,
            selected_order=self.selected_order,
            n_effective=round(self.n_effective, 1),
        )
        return out


def _syr(alpha: float, x: np.ndarray, a: np.ndarray) -> np.ndarray:
    """``a + alpha·x xᵀ`` on the upper triangle of the Fortran-ordered ``a``, in place (BLAS)."""
    return blas.dsyr(alpha, x, a=a, lower=0, overwrite_a=1)


class LsArReference(_ArForecaster):
    """Batch least-squares AR(order_s) fitted once on a training record, then frozen.

    The independent reference of issue 5 (first half fits, second half scores); same forecast
    machinery as :class:`ArPredictor`. Offline evaluation only (needs the training data).
    """

    name = 'ls_ar_ref'

    def __init__(
        self, sample_dt_s: float, training: np.ndarray, config: ArConfig | None = None
    ) -> None:
        super().__init__(sample_dt_s, config or LsArConfig())
        tr = np.asarray(training, dtype=float)
        tr = tr[:, None] if tr.ndim == 1 else tr
        self._train_a, self._train_mu = fit_ls_ar(tr, self.order, self.decimation)
        self._train_var = np.maximum(tr.var(axis=0), 1e-12)
        self._clear(0)

    def _clear(self, m: int) -> None:
        super()._clear(m)
        if m and hasattr(self, '_train_a'):
            if m != self._train_a.shape[0]:
                msg = f'ls_ar_ref was trained on {self._train_a.shape[0]} channels, got {m}'
                raise PredictorError(msg)
            self._a, self._mu, self._var = (
                self._train_a.copy(),
                self._train_mu.copy(),
                self._train_var.copy(),
            )

    def _update(self, t_s: float, y: np.ndarray, dt_s: float | None) -> None:
        self._append(y, dt_s)

    @property
    def healthy(self) -> bool:
        return bool(self._m > 0 and self._ready and not self._clipped)
