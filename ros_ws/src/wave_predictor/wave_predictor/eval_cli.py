"""``wavecomp predict-eval``: stream a record through predictors and print a league table.

Examples::

    wavecomp predict-eval --input ../shared/data/datawell_dwr_2005/heave.csv \\
        --predictor fft_kalman,ar,persistence,ls_ar_ref --json buoy.json --plot buoy.png
    wavecomp predict-eval --synthetic beaufort_4 --duration-s 1800 --rate-hz 50 \\
        --predictor oracle,fft_kalman,ar,persistence --column heave
    python -m wave_predictor.eval_cli --input runs/<id>/ --predictor fft_kalman,ar --column roll

``--synthetic`` records are made of the simulator's sea and ship model, which wave_predictor does
not import: ``wavecomp predict-eval`` passes it (:func:`main`'s ``deck_model``, from
wave_bringup.offline); ``python -m wave_predictor.eval_cli`` takes files and bags.

See :mod:`wave_predictor.evaluate` for the protocol (causal streaming, NRMSE = RMSE/std after the
warm-up, spline truth at t + h) and :mod:`wave_predictor.scoring` for the scores, table and JSON.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from wave_predictor.base import PredictorError
from wave_predictor.evaluate import (
    DEFAULT_HORIZONS_S,
    DeckModelFactory,
    EvalError,
    EvalResult,
    evaluate,
    join_artefacts,
    league_table,
    load_input,
    plot_results,
    resample,
    results_json,
    retime,
    truncate,
)
from wave_predictor.registry import predictor_names
from wave_predictor.scoring import write_json
from wavecomp_common.config import ConfigError


def _floats(text: str) -> list[float]:
    try:
        return [float(v) for v in text.split(',') if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f'expected comma-separated numbers, got {text!r}'
        ) from None


_FLOAT = re.compile(r'[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)(?:[eE][-+]?[0-9]+)?')


def _value(item: str, text: str) -> Any:
    """A ``--set`` value as YAML, with YAML 1.2 floats ('1e3' is 1000.0, not a string)."""
    if _FLOAT.fullmatch(text.strip()) and not text.strip().lstrip('+-').isdigit():
        return float(text.strip().replace('_', ''))
    shown = item if len(item) <= 60 else f'{item[:57]}... ({len(item)} characters)'
    digits = len(text.strip().lstrip('+-').replace('_', ''))
    if text.strip().lstrip('+-').replace('_', '').isdigit() and digits > 100:
        raise EvalError(f'--set {shown!r}: an integer of {digits} digits (at most 100)')
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        why = getattr(exc, 'problem', None) or type(exc).__name__
        raise EvalError(f'--set {shown!r}: not valid YAML: {why}') from None


def _overrides(items: list[str]) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for item in items:
        key, sep, value = item.partition('=')
        name, dot, field = key.partition('.')
        if not sep or not dot or not field:
            raise EvalError(f'--set expects PREDICTOR.FIELD=VALUE, got {item!r}')
        out.setdefault(name, {})[field] = _value(item, value)
    return out


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='wavecomp predict-eval',
        description='Causal offline evaluation of deck-motion predictors: NRMSE per horizon after a warm-up.',
        epilog='Exit status: 0 every horizon scored; 1 a horizon could not be scored for some '
        'predictor (its column is nan; stderr says which and why); 2 bad input.',
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument('--input', help='CSV (t_s + columns) or MCAP rosbag2 (directory or .mcap)')
    src.add_argument(
        '--synthetic',
        metavar='PRESET',
        help="seeded deck-motion record of the simulator's sea and ship model (vessel mode), "
        "e.g. 'beaufort_4' (wavecomp predict-eval only)",
    )
    p.add_argument(
        '--predictor',
        default='fft_kalman,ar,persistence',
        help='comma-separated names from: '
        + ', '.join(predictor_names(node_only=False))
        + ' (installed plugins too; `wavecomp predictors`) (default %(default)s)',
    )
    p.add_argument(
        '--horizons',
        type=_floats,
        default=list(DEFAULT_HORIZONS_S),
        help='comma-separated horizons [s] (default 0.25,0.5,1,2,3,5)',
    )
    p.add_argument(
        '--column', help="column to predict (CSV name, or heave/roll/pitch; default: the first)"
    )
    p.add_argument(
        '--warmup-fraction',
        type=float,
        default=0.5,
        help='leading fraction of the samples not scored (default 0.5: score the second half)',
    )
    p.add_argument(
        '--protocol',
        choices=('interp', 'steps'),
        default='interp',
        help="'interp': spline truth at t+h (default); 'steps': h rounded to whole samples",
    )
    p.add_argument('--json', metavar='OUT', help='write {"<predictor>": {"<horizon_s>": nrmse}}')
    p.add_argument('--plot', metavar='OUT.png', help='predicted vs actual and error vs horizon')
    p.add_argument('--max-samples', type=int, default=0, help='stream only the first N samples')
    p.add_argument(
        '--resample-hz', type=float, default=0.0, help='resample the input to this rate first'
    )
    p.add_argument(
        '--retime',
        choices=('auto', 'on', 'off'),
        default='auto',
        help='CSV: treat samples as a contiguous uniform stream (auto: if the irregular '
        'steps are only file-join artefacts, as in the buoy record)',
    )
    p.add_argument(
        '--gap-reset-s',
        type=float,
        default=float('inf'),
        help='input steps longer than this reset the predictor (default: never)',
    )
    p.add_argument(
        '--set',
        action='append',
        default=[],
        metavar='PRED.FIELD=VALUE',
        help='config override, e.g. fft_kalman.window_s=120 (repeatable)',
    )
    p.add_argument(
        '--duration-s', type=float, default=1800.0, help='synthetic: duration (default 1800)'
    )
    p.add_argument(
        '--rate-hz', type=float, default=50.0, help='synthetic: sample rate (default 50)'
    )
    p.add_argument('--seed', type=int, default=1, help='synthetic: seed (default 1)')
    p.add_argument(
        '--noise-rel',
        type=float,
        default=0.0,
        help='synthetic: white noise std relative to each channel std (0.1 = SNR 20 dB)',
    )
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    return p


def timing_line(results: Sequence[EvalResult], wall_s: float) -> str:
    """Where predict-eval's wall time went: each predictor's own time (building, fitting, every
    update and predict) and the rest (reading the record, the loop around the predictors, the
    scoring), as a share of ``wall_s`` (issue 18: under 10 %)."""
    inside = sum(r.predictor_s for r in results)
    rest = max(0.0, wall_s - inside)
    parts = ', '.join(
        f'{r.predictor} {r.predictor_s:.3f} s ({r.cost_us:.1f} µs/sample)' for r in results
    )
    return (
        f'predict-eval: time in the predictors: {parts}; predict-eval itself {rest:.3f} s '
        f'({100.0 * rest / wall_s if wall_s > 0 else 0.0:.1f} % of {wall_s:.3f} s)'
    )


def main(argv: list[str] | None = None, deck_model: DeckModelFactory | None = None) -> int:
    """Entry point of ``wavecomp predict-eval``; returns the process exit code: 0 ok, 1 a horizon
    could not be scored for some predictor (said on stderr; its column is nan), 2 bad input.

    ``deck_model`` makes ``--synthetic`` records (:func:`wave_predictor.evaluate.synthetic_record`).
    """
    args = build_parser().parse_args(argv)
    t_main = time.perf_counter()
    names = [n.strip() for n in args.predictor.split(',') if n.strip()]
    try:
        known = predictor_names(node_only=False)
        unknown = [n for n in names if n not in known]
        if unknown or not names:
            raise EvalError(
                f'unknown predictor(s) {", ".join(unknown) or "(none)"}; known: {", ".join(known)}'
            )
        overrides = _overrides(args.set)
        record = load_input(
            args.input or '',
            synthetic=args.synthetic,
            duration_s=args.duration_s,
            rate_hz=args.rate_hz,
            seed=args.seed,
            noise_rel=args.noise_rel,
            deck_model=deck_model,
        )
        is_csv = record.source.startswith('csv:')
        if is_csv and (args.retime == 'on' or (args.retime == 'auto' and join_artefacts(record))):
            record = retime(record)
            print(
                'note: irregular steps are file-join artefacts; samples treated as a contiguous '
                f'stream at {1.0 / record.sample_dt_s:.4g} Hz (--retime off to keep the stamps)',
                file=sys.stderr,
            )
        if args.resample_hz > 0.0:
            record = resample(record, args.resample_hz)
        record = truncate(record, args.max_samples)
        col = record.column(args.column)
        truth = np.asarray(record.truth_y)[:, col]
        if not np.ptp(truth) > 0.0:
            msg = (
                f'column {record.names[col]}: the record is constant ({float(truth[0])!r}): '
                'NRMSE = RMSE / std is undefined'
            )
            raise EvalError(msg)
        results = []
        for name in names:
            results.append(
                evaluate(
                    record,
                    name,
                    args.horizons,
                    column=args.column,
                    warmup_fraction=args.warmup_fraction,
                    protocol=args.protocol,
                    overrides=overrides.get(name),
                    gap_reset_s=args.gap_reset_s,
                    progress=not args.quiet and sys.stderr.isatty(),
                )
            )
    except (EvalError, ConfigError, PredictorError) as exc:
        print(f'predict-eval: error: {exc}', file=sys.stderr)
        return 2
    title = (
        f'{record.source} | column {record.names[col]} | {record.t_s.size} samples at '
        f'{1.0 / record.sample_dt_s:.4g} Hz | scored after warm-up {args.warmup_fraction:g} | '
        f'protocol {args.protocol} | NRMSE = RMSE/std'
    )
    # a horizon no forecast could be scored at is said, never left as a silent nan (issue 18)
    unscored = [(r.predictor, h) for r in results for h in r.horizons_s if not r.n_scored.get(h, 0)]
    if unscored:
        hs = sorted({h for _p, h in unscored})
        span = float(record.t_s[-1] - record.t_s[int(args.warmup_fraction * record.t_s.size)])
        print(
            f'predict-eval: not scored (nan): horizon(s) {", ".join(f"{h:g}" for h in hs)} s for '
            f'{", ".join(sorted({p for p, _h in unscored}))}: no target in the scored part '
            f'({span:.6g} s after the warm-up; protocol {args.protocol}: '
            + (
                'each target is sample i + round(h/dt), which must lie whole steps on'
                if args.protocol == 'steps'
                else 'a target inside a truth gap or past the end is skipped'
            )
            + ')',
            file=sys.stderr,
        )
    print(league_table(results, title))
    print(timing_line(results, time.perf_counter() - t_main), file=sys.stderr)
    if args.json:
        write_json(args.json, results_json(results))
    if args.plot:
        kind, _, where = record.source.partition(':')
        label = (
            where
            if kind == 'synthetic'
            else Path(where.split('/retimed')[0].split('/resampled')[0]).name
        )
        plot_results(results, args.plot, title=f'{label} {record.names[col]}')
    return 1 if unscored else 0


if __name__ == '__main__':
    raise SystemExit(main())
