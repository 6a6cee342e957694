"""Per-sample cost of each predictor at 100 Hz input: ``wavecomp predict-bench``.

What the node does per input, 3 channels (heave, roll, pitch) of a seeded Beaufort-4 vessel-mode
record: ``update()`` + ``predict()`` of the Path's horizons (default 1 s every 20 ms = 51
poses). Re-identification (fft_kalman's FFT, peak search, hand-over and DARE every
``update_period_s``) and the AR's RLS steps fall on some samples only; the mean over the run is
the amortised cost. The first ``--warmup-s`` (buffers filling) are not timed.

The record is made of a deck model passed in (``deck_model``, as for predict-eval's synthetic
records): ``wavecomp predict-bench`` passes the simulator's (wave_bringup.offline), which the
predictor package does not import. ``--record FILE`` times on a CSV or bag record instead, which
needs no simulator: ``python -m wave_predictor.bench --record heave.csv``.

Every node predictor is timed by default (the built-ins and installed plugins, e.g. the oracle);
each causal built-in has a target of 500 µs per sample on the mean (issue 18). The exit code is 1
when one is missed.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

import numpy as np

from wave_predictor.evaluate import (
    DeckModelFactory,
    EvalError,
    load_input,
    resample,
    truncate,
)
from wave_predictor.registry import make_predictor, predictor_names, predictor_spec
from wavecomp_common.config import ConfigError

#: per-sample target on the mean [µs] of the causal built-ins (issue 18: ≤ 0.5 ms at 100 Hz)
TARGET_US = {name: 500.0 for name in ('fft_kalman', 'ar', 'ar_short', 'ar_ls', 'persistence')}


def time_predictors(
    names: list[str],
    t: np.ndarray,
    y: np.ndarray,
    warmup_s: float,
    horizon_s: float = 1.0,
    path_dt_s: float = 0.02,
    model: Any = None,
) -> dict[str, dict[str, float]]:
    """{name: {mean_us, best_block_us, p50_us, p99_us, max_us, update_mean_us}} per sample.

    Streams the record (t (n,) uniform [s], y (n, m)) through each predictor: ``update()`` then
    ``predict()`` of the Path's horizons, timing samples after ``warmup_s``. ``best_block_us``
    is the lowest mean over six equal blocks of the timed span (each still amortises its
    re-identifications): the figure least disturbed by other load on a shared machine;
    ``mean_us`` is over the whole span. ``model`` is given to predictors that read it (the
    oracle); without one they are left out.
    """
    dt = float(np.median(np.diff(t)))
    hs = np.arange(int(round(horizon_s / path_dt_s)) + 1) * path_dt_s
    n_warm = int(round(warmup_s / dt))
    if t.size - n_warm < 6:
        msg = f'the record has {t.size} samples: too few to time after a {warmup_s:g} s warm-up'
        raise ConfigError(msg)
    out: dict[str, dict[str, float]] = {}
    for name in names:
        if predictor_spec(name).needs_model and model is None:
            continue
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
    """:func:`time_predictors` on ``deck_model('beaufort_4', seed, 'vessel')`` sampled at
    ``rate_hz`` for ``warmup_s + duration_s`` (:data:`~wave_predictor.evaluate.DeckModelFactory`)."""
    model = deck_model('beaufort_4', int(seed), 'vessel')
    t = np.arange(int(round((warmup_s + duration_s) * rate_hz))) / rate_hz
    y = np.asarray(model.motion(t), dtype=float)
    return time_predictors(names, t, y, warmup_s, horizon_s, path_dt_s, model=model)


def record_samples(
    path: str, rate_hz: float, duration_s: float
) -> tuple[np.ndarray, np.ndarray, str]:
    """(t, y, description) of a CSV or bag record, linearly resampled to ``rate_hz`` when its own
    rate differs by more than 1 %, cut to ``duration_s`` from its start."""
    rec = load_input(path)
    own = 1.0 / rec.sample_dt_s
    rec = truncate(rec, int(duration_s * own) + 2)  # before resampling: a day at 100 Hz is 8.6 M
    what = f'{path} ({len(rec.names)} channel{"s" if len(rec.names) > 1 else ""}: {", ".join(rec.names)}'
    if abs(own - rate_hz) > 0.01 * rate_hz:
        rec = resample(rec, rate_hz)
        what += f', resampled from {own:.4g} Hz'
    n = min(rec.t_s.size, int(round(duration_s * rate_hz)))
    return rec.t_s[:n] - rec.t_s[0], rec.y[:n], what + ')'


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
    p.add_argument(
        '--record',
        metavar='CSV_OR_BAG',
        help="time on this record instead of the simulator's Beaufort-4 deck (a CSV as predict-eval "
        'reads it, or a bag): resampled to --rate-hz, its own channels; the oracle, which needs '
        "the simulator's model, is left out. Works without the simulator (python -m "
        'wave_predictor.bench --record F)',
    )
    args = p.parse_args(argv)
    given = args.predictors if args.predictors is not None else ','.join(predictor_names())
    names = [n.strip() for n in given.split(',') if n.strip()]
    try:
        for name in names:
            predictor_spec(name)
    except ConfigError as exc:
        print(f'error: --predictors: {exc}', file=sys.stderr)
        return 2
    if args.record is None and deck_model is None:
        print(
            "error: the default benchmark record needs the simulator's sea and ship model: run "
            "`wavecomp predict-bench` (wave_bringup gives it wave_sim's), or give --record CSV",
            file=sys.stderr,
        )
        return 2
    try:
        if args.record is not None:
            t, y, what = record_samples(args.record, args.rate_hz, args.warmup_s + args.duration_s)
            res = time_predictors(names, t, y, args.warmup_s, args.horizon_s, args.path_dt_s)
            left = [n for n in names if n not in res]
        else:
            assert deck_model is not None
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
            what, left = f'the Beaufort-4 deck, seed {args.seed} (3 channels)', []
    except (ConfigError, EvalError) as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    if not res:
        print(
            f'error: nothing to time: {", ".join(left)} need the simulator\'s model',
            file=sys.stderr,
        )
        return 2
    n_h = int(round(args.horizon_s / args.path_dt_s)) + 1
    timed = (t.size / args.rate_hz - args.warmup_s) if args.record is not None else args.duration_s
    print(
        f'per-sample cost, {args.rate_hz:g} Hz input, {what}, update + predict({n_h} horizons), '
        f'{timed:g} s timed after {args.warmup_s:g} s warm-up (amortised incl. re-identification)'
    )
    if left:
        print(f'(left out, they need the simulator\'s model: {", ".join(left)})')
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
