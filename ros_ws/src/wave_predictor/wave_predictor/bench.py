"""Per-sample cost of each predictor at 100 Hz input: ``wavecomp predict-bench``.

What the node does per input, 3 channels (heave, roll, pitch) of a seeded Beaufort-4 vessel-mode
record: ``update()`` + ``predict()`` of the Path's horizons (default 1 s every 20 ms = 51
poses). Re-identification (fft_kalman's FFT, peak search, hand-over and DARE every
``update_period_s``) and the AR's RLS steps fall on some samples only; the mean over the run is
the amortised cost. The first ``--warmup-s`` (buffers filling) are not timed.

The record is made of a deck model passed in (``deck_model``, as for predict-eval's synthetic
records): ``wavecomp predict-bench`` passes the simulator's (wave_bringup.offline), which the
predictor package does not import; ``python -m wave_predictor.bench`` alone says so and exits 2.

Every node predictor is timed by default (the built-ins and installed plugins, e.g. the oracle);
each causal built-in has a target of 500 µs per sample on the mean (issue 18). The exit code is 1
when one is missed.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from wave_predictor.evaluate import DeckModelFactory
from wave_predictor.registry import make_predictor, predictor_names, predictor_spec
from wavecomp_common.config import ConfigError

#: per-sample target on the mean [µs] of the causal built-ins (issue 18: ≤ 0.5 ms at 100 Hz)
TARGET_US = {name: 500.0 for name in ('fft_kalman', 'ar', 'ar_short', 'ar_ls', 'persistence')}


def bench(
    names: list[str],
    deck_model: DeckModelFactory,
    rate_hz: float = 100.0,
    duration_s: float = 180.0,
    warmup_s: float = 60.0,
    horizon_s: float = 1.0,
    path_dt_s: float = 0.02,
    seed: int = 1,
) -> dict[str, dict[str, float]]:
    """{name: {mean_us, best_block_us, p50_us, p99_us, max_us, update_mean_us}} per sample.

    ``best_block_us`` is the lowest mean over six equal blocks of the timed span (each still
    amortises its re-identifications): the figure least disturbed by other load on a shared
    machine; ``mean_us`` is over the whole span. The record: ``deck_model('beaufort_4', seed,
    'vessel')`` (:data:`~wave_predictor.evaluate.DeckModelFactory`).
    """
    model = deck_model('beaufort_4', int(seed), 'vessel')
    dt = 1.0 / rate_hz
    t = np.arange(int(round((warmup_s + duration_s) * rate_hz))) * dt
    y = np.asarray(model.motion(t), dtype=float)
    hs = np.arange(int(round(horizon_s / path_dt_s)) + 1) * path_dt_s
    n_warm = int(round(warmup_s * rate_hz))
    out: dict[str, dict[str, float]] = {}
    for name in names:
        extra = {'model': model} if predictor_spec(name).needs_model else {}
        pred = make_predictor(name, dt, **extra)
        cost = np.empty(t.size - n_warm)
        upd = np.empty(t.size - n_warm)
        for i in range(t.size):
            w0 = time.perf_counter()
            pred.update(t[i], y[i])
            w1 = time.perf_counter()
            pred.predict(hs)
            w2 = time.perf_counter()
            if i >= n_warm:
                cost[i - n_warm] = w2 - w0
                upd[i - n_warm] = w1 - w0
        c = cost * 1e6
        blocks = np.array_split(c, 6)  # 30 s blocks at the defaults: each has ~15 identifications
        out[name] = {
            'mean_us': float(c.mean()),
            'best_block_us': float(min(b.mean() for b in blocks)),
            'p50_us': float(np.median(c)),
            'p99_us': float(np.percentile(c, 99)),
            'max_us': float(c.max()),
            'update_mean_us': float(upd.mean() * 1e6),
        }
    return out


def main(argv: list[str] | None = None, deck_model: DeckModelFactory | None = None) -> int:
    """``wavecomp predict-bench``: 0 when every target is met, 1 when one is missed, 2 on bad use."""
    p = argparse.ArgumentParser(
        prog='wavecomp predict-bench',
        description=__doc__.split('\n\n')[0],
        epilog='Exit code: 0 every target met, 1 a target missed, 2 bad use.',
    )
    p.add_argument(
        '--predictors',
        default=None,
        help='comma-separated names (default: every node predictor: '
        + ','.join(predictor_names())
        + ')',
    )
    p.add_argument('--rate-hz', type=float, default=100.0)
    p.add_argument('--duration-s', type=float, default=180.0, help='timed span (after the warm-up)')
    p.add_argument('--warmup-s', type=float, default=60.0)
    p.add_argument('--horizon-s', type=float, default=1.0)
    p.add_argument('--path-dt-s', type=float, default=0.02)
    p.add_argument('--seed', type=int, default=1, help='seed of the Beaufort-4 record (default 1)')
    args = p.parse_args(argv)
    if deck_model is None:
        print(
            "error: the benchmark record needs the simulator's sea and ship model: run it as "
            '`wavecomp predict-bench` (wave_bringup gives it wave_sim\'s)',
            file=sys.stderr,
        )
        return 2
    given = args.predictors if args.predictors is not None else ','.join(predictor_names())
    names = [n.strip() for n in given.split(',') if n.strip()]
    try:
        for name in names:
            predictor_spec(name)
    except ConfigError as exc:
        print(f'error: --predictors: {exc}', file=sys.stderr)
        return 2
    res = bench(
        names,
        deck_model,
        args.rate_hz,
        args.duration_s,
        args.warmup_s,
        args.horizon_s,
        args.path_dt_s,
        args.seed,
    )
    n_h = int(round(args.horizon_s / args.path_dt_s)) + 1
    print(
        f'per-sample cost, {args.rate_hz:g} Hz input, 3 channels, update + predict({n_h} horizons), '
        f'{args.duration_s:g} s timed after {args.warmup_s:g} s warm-up (amortised incl. re-identification)'
    )
    print(
        f'{"predictor":<12}{"mean us":>10}{"best blk":>10}{"p50 us":>10}{"p99 us":>10}{"max us":>10}'
        f'{"update us":>11}  target (on mean)'
    )
    ok = True
    for name, r in res.items():
        tgt = TARGET_US.get(name)
        flag = (
            '' if tgt is None else (f'<= {tgt:g} us ' + ('OK' if r['mean_us'] <= tgt else 'MISSED'))
        )
        ok &= tgt is None or r['mean_us'] <= tgt
        print(
            f'{name:<12}{r["mean_us"]:10.1f}{r["best_block_us"]:10.1f}{r["p50_us"]:10.1f}{r["p99_us"]:10.1f}'
            f'{r["max_us"]:10.1f}{r["update_mean_us"]:11.1f}  {flag}'
        )
    return 0 if ok else 1


if __name__ == '__main__':
    raise SystemExit(main())
