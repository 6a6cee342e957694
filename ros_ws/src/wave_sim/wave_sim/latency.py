"""Bounded-memory latency statistics (pure, numpy only).

A lockstep or realtime run can last hours at 50 Hz; keeping every per-tick latency in a list grows
memory without bound (seen: +7.6 MiB/h in wave_sim over a 30-minute run) and makes each
percentile call O(ticks). :class:`LatencyHistogram` keeps counts in log-spaced bins instead:
constant memory, O(1) per sample, percentiles to the bin resolution (relative width
``10**(1/bins_per_decade) - 1``, 1.2 % by default), exact count, mean and maximum.
"""

from __future__ import annotations

import math

import numpy as np


class LatencyHistogram:
    """Log-binned histogram of non-negative durations [s] from ``lo_s`` to ``hi_s``.

    Samples below ``lo_s`` go to the first bin, above ``hi_s`` to the last (the maximum stays exact).
    """

    def __init__(self, lo_s: float = 1e-6, hi_s: float = 100.0, bins_per_decade: int = 200) -> None:
        if not (0.0 < lo_s < hi_s and bins_per_decade >= 1):
            msg = (
                'LatencyHistogram: need 0 < lo_s < hi_s and bins_per_decade >= 1, '
                f'got {lo_s}, {hi_s}, {bins_per_decade}'
            )
            raise ValueError(msg)
        self._log_lo = math.log10(lo_s)
        self._k = float(bins_per_decade)
        self._n_bins = int(math.ceil((math.log10(hi_s) - self._log_lo) * self._k))
        self.counts = np.zeros(self._n_bins, dtype=np.int64)
        self.n = 0
        self.total_s = 0.0
        self.max_s = 0.0

    def add(self, x_s: float) -> None:
        """Count one duration [s] (non-finite or negative values are ignored)."""
        if not (x_s >= 0.0 and math.isfinite(x_s)):
            return
        i = int((math.log10(x_s) - self._log_lo) * self._k) if x_s > 0.0 else 0
        self.counts[min(max(i, 0), self._n_bins - 1)] += 1
        self.n += 1
        self.total_s += x_s
        self.max_s = max(self.max_s, x_s)

    def percentile(self, q: float) -> float:
        """The q-th percentile [s] (0 ≤ q ≤ 100): geometric centre of the bin holding it; 0 if empty."""
        if self.n == 0:
            return 0.0
        if q >= 100.0:
            return self.max_s
        rank = q / 100.0 * self.n
        i = int(np.searchsorted(np.cumsum(self.counts), max(rank, 1e-12)))
        centre = 10.0 ** (self._log_lo + (i + 0.5) / self._k)
        return min(centre, self.max_s)

    @property
    def mean_s(self) -> float:
        return self.total_s / self.n if self.n else 0.0
