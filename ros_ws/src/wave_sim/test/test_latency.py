"""LatencyHistogram against numpy's exact percentiles (seeded lognormal samples)."""

from __future__ import annotations

import numpy as np
import pytest

from wave_sim.latency import LatencyHistogram


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_percentiles_within_the_bin_resolution(seed: int) -> None:
    rng = np.random.default_rng(seed)
    x = rng.lognormal(mean=np.log(7e-3), sigma=0.6, size=20_000)  # ~7 ms, a long right tail
    h = LatencyHistogram()
    for v in x:
        h.add(float(v))
    res = 10 ** (1 / 200) - 1  # relative bin width, 1.2 %
    for q in (1, 50, 90, 99, 99.9):
        exact = float(np.percentile(x, q))
        # the bin centre is within half a bin of the order statistic; numpy interpolates between two
        # neighbouring order statistics, which in the sparse tail may sit one bin apart: 2 bins
        assert h.percentile(q) == pytest.approx(exact, rel=2 * res)
    assert h.n == x.size and h.max_s == float(x.max()) and h.percentile(100) == h.max_s
    assert h.mean_s == pytest.approx(float(x.mean()), rel=1e-12)


def test_memory_is_constant_and_bad_values_are_ignored() -> None:
    h = LatencyHistogram()
    size = h.counts.nbytes
    for v in (0.0, -1.0, float('nan'), float('inf'), 1e-9, 1e3):
        h.add(v)
    assert h.counts.nbytes == size and h.n == 3  # 0, 1e-9 (first bin), 1e3 (last bin)
    assert h.max_s == 1e3 and h.percentile(0) <= 1e-6 * 1.02
    assert LatencyHistogram().percentile(50) == 0.0
    with pytest.raises(ValueError):
        LatencyHistogram(lo_s=1.0, hi_s=0.5)
