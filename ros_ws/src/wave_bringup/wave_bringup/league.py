"""``wavecomp predict-league``: the predictors' league tables on measured and synthetic seas.

The records (issue 18's acceptance set):

* the Datawell buoy record (``../shared/data/datawell_dwr_2005/heave.csv``, 1.28 Hz), if present,
  scored with ``--protocol steps`` (horizons in whole samples: one sample, 0.78 s, to 5 s);
* synthetic long-crested seas: JONSWAP γ = 1 (broadband) and γ = 3.3 (narrowband), Hs 2 m,
  Tp 8 s, 2048 components with jittered frequencies (no finite AR predicts them exactly), at 1,
  4 and 20 Hz, with white measurement noise at 30 dB SNR (std 3.2 % of the sea's); scored against
  the noise-free sea at 0.25 s (one sample at 1 Hz) to 5 s.

Every predictor streams the record causally and is scored on the second half (the first is its
warm-up, and the training record of ``ls_ar_ref``, the frozen least-squares AR(30 s) reference).
``ls_ar_ref@input`` is the same reference fitted on the record's own grid (up to 20 Hz) instead
of the 2 Hz grid the project's ARs use: the stronger bar. Prints one table per record (NRMSE =
RMSE / std of the truth; 1.0 is forecasting the mean) and ``--json`` writes them.

With several ``--seeds`` every synthetic record is drawn once per seed, and a closing summary
gives, per record and horizon, the worst over the seeds of issue 18's acceptance figures: the
best causal predictor over each reference, fft_kalman over persistence, and fft_kalman's NRMSE.
The exit code is 1 when one of them misses (best causal > ``ls_ar_ref``, fft_kalman ≥
persistence or fft_kalman > 1.0 beyond the stated tolerance), so a campaign script can gate on it.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from wave_bringup.matrix import parse_seeds
from wave_predictor.evaluate import (
    EvalError,
    Record,
    evaluate,
    join_artefacts,
    load_input,
    retime,
    truncate,
)
from wave_sim.sea import SeaConfig, WaveField

BUOY = Path(__file__).resolve().parents[5] / 'shared' / 'data' / 'datawell_dwr_2005' / 'heave.csv'
PREDICTORS = (
    'fft_kalman',
    'ar',
    'ar_ls',
    'ar_short',
    'persistence',
    'ls_ar_ref',
    'ls_ar_ref@input',
)
SNR_DB = 30.0
REFERENCES = ('ls_ar_ref', 'ls_ar_ref@input')
#: NRMSE tolerance of the acceptance checks: the scores of a second half of 900 s (or 8.7 h of
#: buoy) move by about this much between seeds of the same sea at the long horizons
TOLERANCE = 0.005


def jonswap_record(gamma: float, rate_hz: float, duration_s: float, seed: int) -> Record:
    """A seeded JONSWAP sea at one point with 30 dB white noise (truth: the noise-free sea)."""
    cfg = SeaConfig(
        preset='custom', spectrum='jonswap', hs_m=2.0, tp_s=8.0, gamma=gamma, n_components=2048
    )
    field = WaveField.from_config(cfg, seed)
    t = np.arange(int(round(duration_s * rate_hz))) / rate_hz
    eta = np.asarray(field.elevation(t), dtype=float)
    rng = np.random.default_rng(seed + 1000)
    y = eta + rng.normal(size=eta.shape) * eta.std() * 10.0 ** (-SNR_DB / 20.0)
    name = f'JONSWAP γ={gamma:g} at {rate_hz:g} Hz, {SNR_DB:g} dB SNR, seed {seed}'
    return Record(t, y[:, None], ('heave_m',), t, eta[:, None], name)


def run_record(
    record: Record, horizons: list[float], protocol: str, predictors: list[str]
) -> dict[str, Any]:
    rate = 1.0 / record.sample_dt_s
    rows: dict[str, list[float]] = {}
    cost: dict[str, float] = {}
    for label in predictors:
        name, _, variant = label.partition('@')
        overrides = {'fit_rate_hz': min(rate, 20.0)} if variant == 'input' else {}
        if name == 'ar_short' and horizons[0] < 0.5 * record.sample_dt_s:
            continue
        if name == 'ar_short':  # scored at the shortest horizon (its lead time in the graph)
            overrides['skill_horizon_s'] = max(horizons[0], record.sample_dt_s)
        try:
            r = evaluate(record, name, horizons, protocol=protocol, overrides=overrides)
        except EvalError as exc:
            print(f'  {label}: not scored ({exc})', file=sys.stderr)
            continue
        rows[label] = [float(r.nrmse[h]) for h in horizons]
        cost[label] = float(r.cost_us)
    return {'record': record.source, 'horizons_s': horizons, 'nrmse': rows, 'cost_us': cost}


def table(res: dict[str, Any]) -> str:
    hs = res['horizons_s']
    head = f'{"predictor":<16}' + ''.join(f'{h:>8.3g} s' for h in hs) + '   µs/sample'
    lines = [res['record'], head, '-' * len(head)]
    for name, vals in res['nrmse'].items():
        cells = ''.join(f'{v:>10.3f}' for v in vals)
        lines.append(f'{name:<16}{cells}   {res["cost_us"][name]:9.1f}')
    return '\n'.join(lines)


def _worse(worst: dict[str, float], key: str, value: float, start: float) -> None:
    """worst[key] = max(worst[key], value), NaN propagating (so a NaN score fails its check)."""
    worst[key] = float(np.maximum(worst.get(key, start), value))


def summary(results: list[dict[str, Any]]) -> tuple[str, bool]:
    """The acceptance figures per record kind and horizon, worst over the seeds; (text, all met).

    Columns: best causal / ls_ar_ref, best causal / ls_ar_ref@input (when scored), fft_kalman /
    persistence, fft_kalman's NRMSE. A record kind is the record's name without its seed.
    """
    kinds: dict[str, list[dict[str, Any]]] = {}
    for res in results:
        kinds.setdefault(str(res['record']).split(', seed')[0], []).append(res)
    lines = [
        'acceptance (issue 18), worst over the seeds: best causal / ls_ar_ref [/ @input], '
        'fft_kalman / persistence, fft_kalman NRMSE',
    ]
    ok = True
    nan = float('nan')
    for kind, group in kinds.items():
        hs = group[0]['horizons_s']
        lines.append(f'{kind} ({len(group)} seed{"s" if len(group) > 1 else ""})')
        # a predictor scored on some seeds of a record kind and not on others fails its checks
        names = {k for res in group for k in res['nrmse']}
        for j, h in enumerate(hs):
            worst: dict[str, float] = {}

            for res in group:
                nr = res['nrmse']
                causal = [v[j] for k, v in nr.items() if k not in REFERENCES]
                best = float(np.min(causal)) if causal else nan  # np.min: a NaN stays NaN
                for ref in REFERENCES:
                    if ref in names:
                        r = nr[ref][j] if ref in nr else nan
                        _worse(worst, ref, best - r, -np.inf)
                        _worse(worst, ref + ' ratio', best / r, 0.0)
                if 'fft_kalman' in names:
                    fk = nr['fft_kalman'][j] if 'fft_kalman' in nr else nan
                    _worse(worst, 'fk', fk, -np.inf)
                    if 'persistence' in names:
                        pers = nr['persistence'][j] if 'persistence' in nr else nan
                        _worse(worst, 'fk/p', fk / pers, 0.0)
            cells = [f'  {h:>6.3g} s']
            if 'ls_ar_ref' in worst:
                miss = not worst['ls_ar_ref'] <= TOLERANCE
                ok &= not miss
                cells.append(f'{worst["ls_ar_ref ratio"]:.3f}{" MISSED" if miss else ""}')
            if 'ls_ar_ref@input' in worst:
                cells.append(f'/ {worst["ls_ar_ref@input ratio"]:.3f}')
            if 'fk/p' in worst:
                miss = not worst['fk/p'] < 1.0
                ok &= not miss
                cells.append(f'fk/p {worst["fk/p"]:.3f}{" MISSED" if miss else ""}')
            if 'fk' in worst:
                miss = not worst['fk'] <= 1.0 + TOLERANCE
                ok &= not miss
                cells.append(f'fk {worst["fk"]:.3f}{" MISSED" if miss else ""}')
            lines.append('  '.join(cells))
    lines.append(
        f'missed: best causal more than {TOLERANCE} NRMSE above ls_ar_ref, fft_kalman not below '
        f'persistence, fft_kalman above {1.0 + TOLERANCE}, or a score missing or NaN; '
        + ('every check met' if ok else 'a check MISSED')
    )
    return '\n'.join(lines), ok


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog='wavecomp predict-league',
        description='League tables of the predictors on the buoy record and on seeded JONSWAP '
        'seas (gamma 1 and 3.3, at 1, 4 and 20 Hz, 30 dB SNR): NRMSE per horizon, scored on the '
        'second half of each record.',
    )
    p.add_argument('--duration', type=float, default=1800.0, help='synthetic records [s]')
    p.add_argument(
        '--seeds',
        '--seed',
        default='1',
        help='seeds of the synthetic seas: 1, 1-3 or 1,4,7 (default 1); with more than one, a '
        'closing summary takes the worst over them',
    )
    p.add_argument('--rates', default='1,4,20', help='synthetic sample rates [Hz]')
    p.add_argument('--gammas', default='1,3.3', help='JONSWAP peak enhancement factors')
    p.add_argument('--buoy', type=Path, default=BUOY, help='the buoy CSV (default %(default)s)')
    p.add_argument('--buoy-samples', type=int, default=40000, help='buoy samples used (0: all)')
    p.add_argument('--predictors', default=','.join(PREDICTORS), help='comma-separated')
    p.add_argument('--json', type=Path, help='write every table here')
    p.epilog = 'Exit code: 0 every acceptance check met, 1 one missed, 2 bad arguments.'
    args = p.parse_args(argv)
    predictors = [s for s in args.predictors.split(',') if s]
    try:
        seeds = parse_seeds(args.seeds)
    except ValueError as exc:
        p.error(str(exc))
    results = []
    t0 = time.monotonic()
    if args.buoy.exists():
        rec = load_input(str(args.buoy))
        if join_artefacts(rec):  # the file's irregular steps are join artefacts (predict-eval's)
            rec = retime(rec)
        if args.buoy_samples:
            rec = truncate(rec, args.buoy_samples)
        dt = rec.sample_dt_s
        hs = [dt, 2 * dt, 3 * dt, 4 * dt, 5.0]  # whole samples (protocol steps): 1-4, and 5 s
        results.append(run_record(rec, hs, 'steps', predictors))
        print(table(results[-1]) + '\n', flush=True)
    else:
        print(f'(no buoy record at {args.buoy}: skipped)', file=sys.stderr)
    for gamma in (float(g) for g in args.gammas.split(',')):
        for rate in (float(r) for r in args.rates.split(',')):
            for seed in seeds:
                rec = jonswap_record(gamma, rate, args.duration, seed)
                first = 0.25 if rate >= 4.0 else 1.0 / rate  # one sample below 4 Hz
                hs = sorted({first, *(h for h in (0.5, 1.0, 2.0, 3.0, 5.0) if h > first)})
                results.append(run_record(rec, hs, 'interp', predictors))
                print(table(results[-1]) + '\n', flush=True)
    text, ok = summary(results)
    print(text)
    print(f'({time.monotonic() - t0:.0f} s)')
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    return 0 if ok else 1


if __name__ == '__main__':
    raise SystemExit(main())
