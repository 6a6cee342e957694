"""``wavecomp compare``: a predictor × sea-state × sweep × seed campaign and its table.

::

    wavecomp compare --predictors oracle,fft_kalman,ar,persistence --sea-states 3,4,5 --seeds 1-5 \\
                     [--sweep SECTION.KEY=V1,V2 ...] [--jobs N | --scheduler ADDRESS [--shared-out]] \\
                     [--duration S] [--warmup S] [--out DIR] [--config FILE] [--set K=V ...] [--resume]

Every (predictor, sea state, point of the sweeps, seed) is one
:func:`wave_bringup.experiment.run_experiment` run (its own processes and its own leased
ROS_DOMAIN_ID), run as a task on Dask distributed (:mod:`wave_bringup.campaign`: an embedded
LocalCluster of ``--jobs`` single-graph workers, or the cluster at ``--scheduler``). A tqdm bar
counts the finished runs. ``OUT/runs/<run id>/`` holds each run with its report; ``OUT`` gets

* ``compare.csv``, ``compare.md``, ``compare.html``: one row per cell (predictor × sea state ×
  swept values), mean ± sample std (ddof = 1) over the seeds that ran, of the columns in
  :data:`COLUMNS`, the number of runs that ran / were asked for, and links to every run's report;
* ``runs.csv``: one row per run (failed runs with their one-line fault, runs started again after
  their worker died with their attempts); ``compare.json``: all.

A failed run is never dropped: its cell shows ``n_ok/n`` and the run appears, with its fault,
in the failed-runs table. Landing windows use :class:`wave_bringup.landing.LandingLimits`
(defaults, or the ``--*-limit`` flags), computed from each run's recorded series.
:func:`run_matrix` runs the same matrix in this process's threads with a given runner
(embedding, tests).
"""

from __future__ import annotations

import argparse
import csv
import datetime as _dt
import html
import json
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from wave_bringup import stop as stop_request
from wave_bringup.cli import _parse_set
from wave_bringup.config import _merge, load_config
from wave_bringup.landing import LIMITS_SOURCE, LandingLimits
from wave_bringup.matrix import (
    COLUMNS,
    MAX_JOBS,
    MAX_RUNS,
    MAX_SEED,
    MAX_SEEDS,
    CompareError,
    Runner,
    RunRecord,
    RunSpec,
    Sweep,
    _one_line,
    _value_text,
    default_jobs,
    matrix,
    new_record,
    parse_predictors,
    parse_sea_states,
    parse_seeds,
    parse_sweeps,
    run_one,
    sweep_overrides,
    sweep_points,
)
from wave_bringup.report import limits_from_args
from wave_bringup.report.cli import add_landing_limit_args
from wavecomp_common.config import ConfigError

#: the metrics shown again as predictor × sea-state pivot tables
PIVOTS = ('heave_reduction_pct', 'pred_nrmse_heave', 'landing_pad_pct')


def run_matrix(
    specs: Sequence[RunSpec],
    make_cfg: Callable[[RunSpec], Any],
    out: Path,
    *,
    jobs: int = 1,
    limits: LandingLimits | None = None,
    report: bool = True,
    frames: bool = True,
    resume: bool = False,
    progress: bool = True,
    runner: Runner | None = None,
) -> list[RunRecord]:
    """Run every spec (``jobs`` at a time) and return the records in spec order.

    ``make_cfg(spec)`` builds the run's ExperimentConfig; a config error fails that run only.
    Each record is also appended to ``out/runs.jsonl`` when its run finishes.
    """
    limits = limits or LandingLimits()
    runs_dir = out / 'runs'
    runs_dir.mkdir(parents=True, exist_ok=True)
    log_lock = threading.Lock()
    log = out / 'runs.jsonl'

    def work(spec: RunSpec) -> RunRecord:
        signum = stop_request.requested()
        if signum is not None:  # SIGINT/SIGTERM/SIGHUP: the runs going stop in order, no new one
            return new_record(
                spec,
                runs_dir / spec.run_id,
                f'not run: interrupted by {signal.Signals(signum).name}',
            )
        try:
            cfg = make_cfg(spec)
        except Exception as exc:  # noqa: BLE001 - e.g. ConfigError for this predictor/sea
            rec = new_record(spec, runs_dir / spec.run_id, f'configuration: {_one_line(exc)}')
        else:
            rec = run_one(
                spec,
                cfg,
                runs_dir,
                limits,
                report=report,
                frames=frames,
                resume=resume,
                runner=runner,
            )
        with log_lock, log.open('a') as fh:
            fh.write(json.dumps(asdict(rec), default=float) + '\n')
        return rec

    bar = None
    if progress:
        bar = tqdm(total=len(specs), unit='run', desc='compare', file=sys.stderr)
    results: dict[RunSpec, RunRecord] = {}
    failed = 0
    pool = ThreadPoolExecutor(max_workers=max(1, jobs), thread_name_prefix='compare')
    try:
        futures = {pool.submit(work, s): s for s in specs}
        pending = set(futures)
        while pending:
            # wake every 0.2 s: a signal the kernel gave a worker thread is handled only when the
            # main thread runs (wave_bringup.stop), and must reach the runs going promptly
            done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            for fut in done:
                rec = fut.result()
                results[futures[fut]] = rec
                failed += rec.status != 'ok'
                if bar is not None:
                    bar.set_postfix_str(
                        f'{rec.run_id} {rec.status}, {failed} failed', refresh=False
                    )
                    bar.update(1)
    except KeyboardInterrupt:
        print(
            '\nwavecomp compare: interrupted; waiting for the running runs to stop', file=sys.stderr
        )
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    finally:
        pool.shutdown(wait=True)
        if bar is not None:
            bar.close()
    return [results[s] for s in specs]


# ----------------------------------------------------------------------------------- the table
@dataclass
class Cell:
    """Mean ± std (ddof = 1) of every column over the seeds of one (predictor, sea state) that ran."""

    predictor: str
    sea_state: str
    runs: list[RunRecord]
    mean: dict[str, float]
    std: dict[str, float]
    sweep: Sweep = ()

    @property
    def label(self) -> str:
        """The predictor and the swept values: 'ar' or 'ar, delay_s=0.15'."""
        return ', '.join(
            [self.predictor] + [f'{k.rsplit(".", 1)[-1]}={_value_text(v)}' for k, v in self.sweep]
        )

    @property
    def n(self) -> int:
        return len(self.runs)

    @property
    def n_ok(self) -> int:
        return sum(r.status == 'ok' for r in self.runs)


def summarise(
    records: Sequence[RunRecord],
    predictors: Sequence[str],
    sea_states: Sequence[str],
    sweeps: Sequence[tuple[str, Sequence[Any]]] = (),
) -> list[Cell]:
    """One :class:`Cell` per (predictor, sea state, point of the sweeps), sea-state-major, failed
    runs counted."""
    points = sweep_points(sweeps)
    cells = []
    for sea in sea_states:
        for point in points:
            for pred in predictors:
                runs = sorted(
                    (
                        r
                        for r in records
                        if r.predictor == pred
                        and r.sea_state == sea
                        and tuple(r.sweep.get(k) for k, _v in point) == tuple(v for _k, v in point)
                    ),
                    key=lambda r: r.seed,
                )
                ok = [r for r in runs if r.status == 'ok']
                mean, std = {}, {}
                for key, _h, _g in COLUMNS:
                    v = np.array([r.values.get(key, math.nan) for r in ok], dtype=float)
                    v = v[np.isfinite(v)]
                    mean[key] = float(v.mean()) if v.size else math.nan
                    std[key] = float(v.std(ddof=1)) if v.size > 1 else math.nan
                cells.append(Cell(pred, sea, runs, mean, std, point))
    return cells


def _sweep_keys(cells: Sequence[Cell]) -> list[str]:
    return [k for k, _v in cells[0].sweep] if cells else []


def _pm(mean: float, std: float) -> str:
    """'87.3 ± 1.2' (|mean| ≥ 10: one decimal), '0.0512 ± 0.0031' (else 3 significant digits)."""
    if not math.isfinite(mean):
        return '—'
    big = abs(mean) >= 10.0
    s = f'{mean:.1f}' if big else f'{mean:.3g}'
    if math.isfinite(std):
        s += ' ± ' + (f'{std:.1f}' if big else f'{std:.2g}')
    return s


def _rel(path: str, base: Path) -> str:
    try:
        return os.path.relpath(path, base)
    except ValueError:
        return path


def write_tables(
    cells: Sequence[Cell], records: Sequence[RunRecord], out: Path, meta: Mapping[str, Any]
) -> dict[str, Path]:
    """``compare.csv``/``.md``/``.html``, ``runs.csv`` and ``compare.json`` in ``out``."""
    paths = {
        k: out / f
        for k, f in (
            ('csv', 'compare.csv'),
            ('md', 'compare.md'),
            ('html', 'compare.html'),
            ('runs', 'runs.csv'),
            ('json', 'compare.json'),
        )
    }
    keys = [k for k, _h, _g in COLUMNS]
    swept = _sweep_keys(cells)
    with paths['csv'].open('w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(
            ['predictor', 'sea_state', *swept, 'n_ok', 'n_runs']
            + [f'{k}_{s}' for k in keys for s in ('mean', 'std')]
            + ['failed_seeds', 'reports']
        )
        for c in cells:
            w.writerow(
                [c.predictor, c.sea_state, *(_value_text(v) for _k, v in c.sweep), c.n_ok, c.n]
                + [f'{v:.6g}' for k in keys for v in (c.mean[k], c.std[k])]
                + [
                    ' '.join(str(r.seed) for r in c.runs if r.status != 'ok'),
                    ' '.join(_rel(r.report, out) for r in c.runs if r.report),
                ]
            )
    with paths['runs'].open('w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(
            ['predictor', 'sea_state', *swept, 'seed', 'run_id', 'status', 'fault', 'wall_s']
            + ['reused', 'attempts', 'worker']
            + keys
            + ['report']
        )
        for r in records:
            w.writerow(
                [
                    r.predictor,
                    r.sea_state,
                    *(_value_text(r.sweep.get(k)) for k in swept),
                    r.seed,
                    r.run_id,
                    r.status,
                    r.fault,
                    f'{r.wall_s:.1f}',
                    r.reused,
                    r.attempts,
                    r.worker,
                ]
                + [f'{r.values.get(k, math.nan):.6g}' for k in keys]
                + [_rel(r.report, out) if r.report else '']
            )
    paths['md'].write_text(_markdown(cells, records, out, meta))
    paths['html'].write_text(_html(cells, records, out, meta))
    paths['json'].write_text(
        json.dumps(
            {
                'meta': dict(meta),
                'columns': {k: h for k, h, _g in COLUMNS},
                'cells': [
                    {
                        'predictor': c.predictor,
                        'sea_state': c.sea_state,
                        'sweep': dict(c.sweep),
                        'n_ok': c.n_ok,
                        'n_runs': c.n,
                        'mean': c.mean,
                        'std': c.std,
                        'runs': [r.run_id for r in c.runs],
                    }
                    for c in cells
                ],
                'runs': [asdict(r) for r in records],
            },
            indent=2,
            default=float,
        )
    )
    return paths


def _seed_links_md(c: Cell, out: Path) -> str:
    parts = []
    for r in c.runs:
        label = f's{r.seed}' + ('' if r.status == 'ok' else ' ✗')
        parts.append(f'[{label}]({_rel(r.report, out)})' if r.report else label)
    return ' '.join(parts)


def _md_table(header: list[str], rows: list[list[str]]) -> str:
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '|'.join('---' for _ in header) + '|']
    lines += ['| ' + ' | '.join(r) + ' |' for r in rows]
    return '\n'.join(lines)


def _header_text(meta: Mapping[str, Any]) -> str:
    lim = meta['landing_limits']
    sweeps = ''.join(
        f' × {k} ({", ".join(_value_text(x) for x in v)})'
        for k, v in meta.get('sweeps', {}).items()
    )
    return (
        f"{len(meta['predictors'])} predictors × {len(meta['sea_states'])} sea states{sweeps} × "
        f"{len(meta['seeds'])} seeds, {meta['duration_s']:g} s per run (metrics after {meta['warmup_s']:g} s). "
        f"Mean ± sample std over the seeds that ran; n = runs that ran / runs asked for. "
        f"Landing window: % of time (after the warm-up) with |roll| ≤ {lim['roll_deg']:g}°, "
        f"|pitch| ≤ {lim['pitch_deg']:g}°, |heave velocity| ≤ {lim['heave_rate_mps']:g} m/s "
        f"in windows ≥ {lim['min_quiescent_s']:g} s ({LIMITS_SOURCE}). NRMSE at the controller lead time τ."
    )


def _markdown(
    cells: Sequence[Cell], records: Sequence[RunRecord], out: Path, meta: Mapping[str, Any]
) -> str:
    swept = _sweep_keys(cells)
    header = ['predictor', 'sea state', *swept, 'n'] + [h for _k, h, _g in COLUMNS]
    header.append('runs (reports)')
    rows = [
        [c.predictor, c.sea_state, *(_value_text(v) for _k, v in c.sweep), f'{c.n_ok}/{c.n}']
        + [_pm(c.mean[k], c.std[k]) for k, _h, _g in COLUMNS]
        + [_seed_links_md(c, out)]
        for c in cells
    ]
    text = [
        f"# wavecomp compare ({meta['created']})",
        '',
        _header_text(meta),
        '',
        _md_table(header, rows),
        '',
    ]
    for key in PIVOTS:
        title = dict((k, h) for k, h, _g in COLUMNS)[key]
        seas = list(dict.fromkeys(c.sea_state for c in cells))
        preds = list(dict.fromkeys(c.label for c in cells))
        by = {(c.label, c.sea_state): c for c in cells}
        text += [
            f'## {title}',
            '',
            _md_table(
                [', '.join(['predictor', *swept])] + seas,
                [[p] + [_pm(by[p, s].mean[key], by[p, s].std[key]) for s in seas] for p in preds],
            ),
            '',
        ]
    failed = [r for r in records if r.status != 'ok']
    text += ['## Failed runs', '']
    text += (
        [_md_table(['run', 'fault'], [[r.run_id, r.fault.replace('|', '\\|')] for r in failed])]
        if failed
        else ['none']
    )
    retried = [r for r in records if r.attempts > 1]
    if retried:
        text += ['', '## Runs started again (the worker running them died)', '']
        text += [
            _md_table(
                ['run', 'starts', 'last worker', 'status'],
                [[r.run_id, str(r.attempts), r.worker, r.status] for r in retried],
            )
        ]
    return '\n'.join(text) + '\n'


_CSS = """body{font-family:system-ui,sans-serif;margin:1em;color:#222}
table{border-collapse:collapse;margin:.5em 0 1.5em}
td,th{border:1px solid #ccc;padding:3px 7px;text-align:right;white-space:nowrap}th{background:#f0f0f0}
td:first-child,td:nth-child(2){text-align:left}.bad{color:#b00}.note{color:#555;max-width:70em}"""


def _html(
    cells: Sequence[Cell], records: Sequence[RunRecord], out: Path, meta: Mapping[str, Any]
) -> str:
    esc = html.escape
    swept = _sweep_keys(cells)
    head = ''.join(
        f'<th>{esc(h)}</th>'
        for h in ['predictor', 'sea state', *swept, 'n']
        + [h for _k, h, _g in COLUMNS]
        + ['runs (reports)']
    )
    body = []
    for c in cells:
        links = []
        for r in c.runs:
            cls = '' if r.status == 'ok' else ' class="bad"'
            title = f' title="{esc(r.fault)}"' if r.fault else ''
            label = f's{r.seed}' + ('' if r.status == 'ok' else ' ✗')
            links.append(
                f'<a href="{esc(_rel(r.report, out))}"{cls}{title}>{label}</a>'
                if r.report
                else f'<span{cls}{title}>{label}</span>'
            )
        n_cls = '' if c.n_ok == c.n else ' class="bad"'
        body.append(
            f'<tr><td>{esc(c.predictor)}</td><td>{esc(c.sea_state)}</td>'
            + ''.join(f'<td>{esc(_value_text(v))}</td>' for _k, v in c.sweep)
            + f'<td{n_cls}>{c.n_ok}/{c.n}</td>'
            + ''.join(f'<td>{esc(_pm(c.mean[k], c.std[k]))}</td>' for k, _h, _g in COLUMNS)
            + f'<td>{" ".join(links)}</td></tr>'
        )
    parts = [
        f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>wavecomp compare</title>'
        f'<style>{_CSS}</style></head><body><h1>wavecomp compare ({esc(meta["created"])})</h1>',
        f'<p class="note">{esc(_header_text(meta))}</p>',
        f'<table><tr>{head}</tr>{"".join(body)}</table>',
    ]
    seas = list(dict.fromkeys(c.sea_state for c in cells))
    preds = list(dict.fromkeys(c.label for c in cells))
    by = {(c.label, c.sea_state): c for c in cells}
    for key in PIVOTS:
        title = dict((k, h) for k, h, _g in COLUMNS)[key]
        rows = ''.join(
            f'<tr><td>{esc(p)}</td>'
            + ''.join(f'<td>{esc(_pm(by[p, s].mean[key], by[p, s].std[key]))}</td>' for s in seas)
            + '</tr>'
            for p in preds
        )
        parts.append(
            f'<h2>{esc(title)}</h2><table><tr><th>{esc(", ".join(["predictor", *swept]))}</th>'
            + ''.join(f'<th>{esc(s)}</th>' for s in seas)
            + f'</tr>{rows}</table>'
        )
    failed = [r for r in records if r.status != 'ok']
    parts.append('<h2>Failed runs</h2>')
    parts.append(
        '<table><tr><th>run</th><th>fault</th></tr>'
        + ''.join(
            f'<tr><td>{esc(r.run_id)}</td><td style="text-align:left">{esc(r.fault)}</td></tr>'
            for r in failed
        )
        + '</table>'
        if failed
        else '<p>none</p>'
    )
    retried = [r for r in records if r.attempts > 1]
    if retried:
        parts.append('<h2>Runs started again (the worker running them died)</h2>')
        parts.append(
            '<table><tr><th>run</th><th>starts</th><th>last worker</th><th>status</th></tr>'
            + ''.join(
                f'<tr><td>{esc(r.run_id)}</td><td>{r.attempts}</td><td>{esc(r.worker)}</td>'
                f'<td>{esc(r.status)}</td></tr>'
                for r in retried
            )
            + '</table>'
        )
    parts.append(
        '<p class="note">Also: <a href="compare.csv">compare.csv</a>, <a href="runs.csv">runs.csv</a>, '
        '<a href="compare.json">compare.json</a>.</p></body></html>'
    )
    return '\n'.join(parts) + '\n'


# ------------------------------------------------------------------------------------------ CLI
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='wavecomp compare',
        description='Run a predictor × sea-state × seed matrix of closed-loop experiments, times any '
        'config keys you --sweep, each run on its own ROS domain as a task on Dask distributed (an '
        'embedded LocalCluster, or --scheduler), and write the table of mean ± std per cell (CSV, '
        'Markdown, HTML). Exit 0: every run ok; 1: some failed (table written); 2: bad arguments; '
        '128+N: stopped by signal N (--resume finishes it).',
        epilog='full matrix: wavecomp compare --predictors oracle,fft_kalman,ar,persistence '
        '--sea-states 3,4,5 --seeds 1-5 --jobs 2; a sweep on a cluster: --sweep actuator.delay_s=0.1,0.2 '
        '--scheduler tcp://HOST:8786 (docs/campaigns.md)',
    )
    p.add_argument(
        '--predictors',
        default='oracle,fft_kalman,ar,persistence',
        help='comma list of predictors (default: all four)',
    )
    p.add_argument(
        '--sea-states',
        default='3,4,5',
        help="Beaufort numbers or presets, e.g. 3,4,5 or wmo_3 (default 3,4,5)",
    )
    p.add_argument(
        '--seeds',
        default='1-5',
        help=f'seeds: 1-5, 1,2,7 or 1-3,8 (default 1-5; at most {MAX_SEEDS}, each in [0, {MAX_SEED}])',
    )
    p.add_argument(
        '--jobs',
        type=int,
        help=f'graphs at a time on the embedded Dask LocalCluster, 1-{MAX_JOBS} (each is 5 node '
        f'processes; default: one per two cores, here {default_jobs()})',
    )
    p.add_argument(
        '--scheduler',
        metavar='ADDRESS',
        help='submit the runs to this Dask scheduler (e.g. tcp://10.0.0.5:8786) instead of an '
        'embedded LocalCluster; its workers need the resource graph=1 (docs/campaigns.md)',
    )
    p.add_argument(
        '--shared-out',
        action='store_true',
        help='the workers write every run straight into --out (the same path on every worker: a '
        'shared filesystem); default with --scheduler: each run is written on its worker and '
        'streamed back into --out',
    )
    p.add_argument(
        '--sweep',
        action='append',
        metavar='SECTION.KEY=V1,V2,...',
        help='sweep a config key over these values, an axis beside predictor, sea state and seed '
        '(repeatable; e.g. --sweep actuator.delay_s=0.1,0.15,0.2); every value is checked first',
    )
    p.add_argument('--duration', type=float, help='sim time per run [s] (default: the config, 120)')
    p.add_argument(
        '--warmup',
        type=float,
        help='warm-up excluded from the metrics [s] (default: the config, 20)',
    )
    p.add_argument('--out', type=Path, help='output directory (default: runs/compare_<date-time>)')
    p.add_argument('--config', type=Path, help='experiment YAML applied to every run')
    p.add_argument(
        '--set',
        action='append',
        metavar='SECTION.KEY=VALUE',
        help='override a config key in every run',
    )
    p.add_argument(
        '--resume',
        action='store_true',
        help='reuse the runs in --out that finished with the same config and code version; run '
        'the rest (failed, interrupted, never started, or of another config or commit)',
    )
    p.add_argument('--no-report', action='store_true', help='do not render each run\'s report')
    p.add_argument(
        '--no-frames', action='store_true', help='reports without the TinyRenderer frames'
    )
    add_landing_limit_args(p)
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    return p


def compare_main(argv: list[str] | None = None, runner: Runner | None = None) -> int:
    """``wavecomp compare ...``: 0 = every run ok, 1 = some runs failed (table written), 2 = bad arguments."""
    args = build_parser().parse_args(argv)
    try:
        predictors = parse_predictors(args.predictors)
        seas = parse_sea_states(args.sea_states)
        seeds = parse_seeds(args.seeds)
        jobs = default_jobs() if args.jobs is None else args.jobs
        if not 1 <= jobs <= MAX_JOBS:
            raise CompareError(f'--jobs must be in [1, {MAX_JOBS}], got {jobs}')
        if args.scheduler and args.jobs is not None:
            raise CompareError(
                '--jobs sizes the embedded LocalCluster; with --scheduler the workers decide'
            )
        base = _parse_set(args.set or [])
        run = base.setdefault('run', {})
        if args.duration is not None:
            run['duration_s'] = args.duration
        if args.warmup is not None:
            run['warmup_s'] = args.warmup
        run['report'] = False  # compare renders the reports itself (its limits, --no-frames)
        probe = load_config(
            args.config, base
        )  # validates the shared settings before any run starts
        limits = limits_from_args(args, probe)
        sweeps = parse_sweeps(args.sweep or [], args.config, base)
        n_runs = len(predictors) * len(seas) * len(seeds) * math.prod(len(v) for _k, v in sweeps)
        if n_runs > MAX_RUNS:
            raise CompareError(f'the campaign asks for {n_runs} runs, at most {MAX_RUNS}')
    except (CompareError, ConfigError) as exc:
        print(f'wavecomp compare: {exc}', file=sys.stderr)
        return 2
    except SystemExit as exc:  # _parse_set on a malformed --set
        print(f'wavecomp compare: {exc}', file=sys.stderr)
        return 2
    out = args.out or Path('runs') / f'compare_{_dt.datetime.now().strftime("%Y%m%d-%H%M%S")}'
    if (out / 'runs').exists() and any((out / 'runs').iterdir()) and not args.resume:
        print(
            f'wavecomp compare: {out}/runs already holds runs; use another --out or --resume',
            file=sys.stderr,
        )
        return 2
    try:
        if out.exists() and not out.is_dir():
            raise NotADirectoryError(f'{out} exists and is not a directory')
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f'wavecomp compare: --out {out}: {exc.strerror or exc}', file=sys.stderr)
        return 2

    def make_cfg(spec: RunSpec) -> Any:
        over = _merge(base, sweep_overrides(spec.sweep))
        over.setdefault('run', {}).update({'predictor': spec.predictor, 'seed': spec.seed})
        over.setdefault('sea', {})['preset'] = spec.sea_state
        return load_config(args.config, over)

    specs = matrix(predictors, seas, seeds, sweeps)
    t0 = time.monotonic()
    engine: dict[str, Any] = {'engine': 'in-process threads', 'jobs': jobs}
    with stop_request.stop_on_signals():
        if runner is not None:  # embedding and tests: the runs in this process's threads
            records = run_matrix(
                specs,
                make_cfg,
                out,
                jobs=jobs,
                limits=limits,
                report=not args.no_report,
                frames=not args.no_frames,
                resume=args.resume,
                progress=not args.quiet,
                runner=runner,
            )
        else:
            from wave_bringup.campaign import (  # lazy: Dask only for a campaign of real runs
                CampaignError,
                run_campaign,
            )

            try:
                records, info = run_campaign(
                    specs,
                    make_cfg,
                    out,
                    scheduler=args.scheduler,
                    jobs=jobs,
                    shared=True if args.shared_out else None,
                    limits=limits,
                    report=not args.no_report,
                    frames=not args.no_frames,
                    resume=args.resume,
                    progress=not args.quiet,
                    say=lambda m: print(m, file=sys.stderr, flush=True),
                )
            except CampaignError as exc:
                print(f'wavecomp compare: {exc}', file=sys.stderr)
                return 2
            engine = {
                'engine': 'dask',
                'scheduler': info.scheduler,
                'local_cluster': info.local,
                'workers': info.workers,
                'shared_out': info.shared,
            }
    meta = {
        'created': _dt.datetime.now().isoformat(timespec='seconds'),
        'predictors': predictors,
        'sea_states': seas,
        'seeds': seeds,
        'sweeps': {k: v for k, v in sweeps},
        'executor': engine,
        'duration_s': probe.run.duration_s,
        'warmup_s': probe.run.warmup_s,
        'config': str(args.config) if args.config else None,
        'set': args.set or [],
        'landing_limits': asdict(limits),
        'wall_s': time.monotonic() - t0,
        'argv': list(argv) if argv is not None else sys.argv[1:],
    }
    cells = summarise(records, predictors, seas, sweeps)
    paths = write_tables(cells, records, out, meta)
    failed = [r for r in records if r.status != 'ok']
    print(paths['md'].read_text().split('\n## ')[0])
    print(
        f'wavecomp compare: {len(records) - len(failed)}/{len(records)} runs ok in {meta["wall_s"]:.0f} s; '
        f'table {paths["html"]}',
        file=sys.stderr,
    )
    for r in failed:
        print(f'wavecomp compare: FAILED {r.run_id}: {r.fault}', file=sys.stderr)
    signum = stop_request.requested()
    if signum is not None:
        print(
            f'wavecomp compare: interrupted by {signal.Signals(signum).name}: the tables hold the '
            'runs that finished; --resume runs the rest',
            file=sys.stderr,
        )
        return stop_request.exit_code(signum)
    return 1 if failed else 0


if __name__ == '__main__':
    raise SystemExit(compare_main())
