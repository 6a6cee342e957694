"""``wavecomp compare``: a predictor × sea-state × seed campaign and its table.

::

    wavecomp compare --predictors oracle,fft_kalman,ar,persistence --sea-states 3,4,5 --seeds 1-5 \\
                     [--jobs N] [--duration S] [--warmup S] [--out DIR] [--config FILE] [--set K=V ...]

Every (predictor, sea state, seed) is one :func:`wave_bringup.experiment.run_experiment` run
(its own processes and its own leased ROS_DOMAIN_ID), ``--jobs`` of them at a time in threads
(each run is a set of OS processes; the threads only wait on them). A tqdm bar counts the runs.
``OUT/runs/<predictor>_<sea>_s<seed>/`` holds each run with its report; ``OUT`` gets

* ``compare.csv``, ``compare.md``, ``compare.html``: one row per cell (predictor × sea state),
  mean ± sample std (ddof = 1) over the seeds that ran, of the columns in :data:`COLUMNS`,
  the number of runs that ran / were asked for, and links to every run's report;
* ``runs.csv``: one row per run (failed runs with their one-line fault); ``compare.json``: all.

A failed run is never dropped: its cell shows ``n_ok/n`` and the run appears, with its fault,
in the failed-runs table. Landing windows use :class:`wave_bringup.landing.LandingLimits`
(defaults, or the ``--*-limit`` flags), computed from each run's recorded series.
"""

from __future__ import annotations

import argparse
import csv
import datetime as _dt
import html
import json
import math
import os
import shutil
import signal
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from wave_bringup import stop as stop_request
from wave_bringup.cli import _parse_set, _sea_preset
from wave_bringup.config import PREDICTOR_NAMES, load_config
from wave_bringup.landing import LIMITS_SOURCE, LandingLimits
from wave_bringup.report import landing_summary, limits_from_args, render_report
from wave_bringup.report.cli import add_landing_limit_args
from wave_bringup.series import load_series
from wave_sim.sea import PRESETS
from wavecomp_common.config import ConfigError

#: table columns: key, header, unit, extractor from (metrics, landing summary, duration_s)
COLUMNS: tuple[tuple[str, str, Callable[[Mapping[str, Any], Mapping[str, Any]], float]], ...] = (
    ('heave_reduction_pct', 'heave reduction [%]', lambda m, _l: m['reduction_pct']['heave']),
    ('roll_rms_deg', 'pad roll RMS [deg]', lambda m, _l: m['platform_rms']['roll_deg']),
    ('pitch_rms_deg', 'pad pitch RMS [deg]', lambda m, _l: m['platform_rms']['pitch_deg']),
    ('pred_nrmse_heave', 'pred. NRMSE heave @τ', lambda m, _l: m['prediction']['nrmse']['heave']),
    ('pred_nrmse_roll', 'pred. NRMSE roll @τ', lambda m, _l: m['prediction']['nrmse']['roll']),
    ('pred_nrmse_pitch', 'pred. NRMSE pitch @τ', lambda m, _l: m['prediction']['nrmse']['pitch']),
    (
        'stroke_limit_pct',
        'legs at stroke end [% ticks]',
        lambda m, _l: m['legs']['stroke_limit_time_pct'],
    ),
    (
        'actuator_saturation_pct',
        'actuator saturation [% leg-time]',
        lambda m, _lm: 100.0 * m['legs']['actuator_saturation_time_s'] / (6.0 * m['duration_s']),
    ),
    ('landing_deck_pct', 'landing window deck [%]', lambda _m, lm: lm['deck']['inside_pct']),
    ('landing_pad_pct', 'landing window pad [%]', lambda _m, lm: lm['pad']['inside_pct']),
)
#: the metrics shown again as predictor × sea-state pivot tables
PIVOTS = ('heave_reduction_pct', 'pred_nrmse_heave', 'landing_pad_pct')


class CompareError(ValueError):
    """Invalid matrix arguments (predictor, sea state, seeds) or output directory."""


# ------------------------------------------------------------------------------------- matrix
#: the largest seed a run takes (run.seed) and the most seeds one campaign may ask for
MAX_SEED = 2**31 - 1
MAX_SEEDS = 10_000
#: the most runs at a time (each is five node processes)
MAX_JOBS = 64


def parse_seeds(text: str) -> list[int]:
    """``'1-5'``, ``'1,3,8'``, ``'1-3,8'`` → sorted distinct seeds."""
    out: set[int] = set()
    for part in text.split(','):
        part = part.strip()
        if not part:
            continue
        try:
            if '-' in part:
                a, b = part.split('-', 1)
                lo, hi = int(a), int(b)
                if hi < lo:
                    raise ValueError
            else:
                lo = hi = int(part)
        except ValueError:
            msg = f'--seeds: {part!r} is not a seed or a range a-b (e.g. 1-5 or 1,2,7)'
            raise CompareError(msg) from None
        if lo < 0 or hi > MAX_SEED:
            msg = f'--seeds: {part!r} is outside the seeds allowed, [0, {MAX_SEED}]'
            raise CompareError(msg)
        if hi - lo + 1 + len(out) > MAX_SEEDS:  # checked before the range is built
            msg = f'--seeds: {text!r} asks for more than {MAX_SEEDS} seeds'
            raise CompareError(msg)
        out.update(range(lo, hi + 1))
    if not out:
        msg = f'--seeds: {text!r} gives no seed'
        raise CompareError(msg)
    return sorted(out)


def parse_sea_states(text: str) -> list[str]:
    """``'3,4,5'`` (Beaufort numbers), ``'b4'``, ``'wmo_3'`` or preset names → preset names."""
    out: list[str] = []
    for part in text.split(','):
        if not part.strip():
            continue
        name = _sea_preset(part)
        if name not in PRESETS:
            msg = (
                f'--sea-states: {part.strip()!r} is not a sea preset; '
                f'allowed Beaufort 0-8, wmo_0-6 or {", ".join(PRESETS)}'
            )
            raise CompareError(msg)
        if name not in out:
            out.append(name)
    if not out:
        raise CompareError('--sea-states: no sea state given')
    return out


def parse_predictors(text: str) -> list[str]:
    out = []
    for p in (x.strip() for x in text.split(',')):
        if not p:
            continue
        if p not in PREDICTOR_NAMES:
            msg = f'--predictors: {p!r} is not a predictor; allowed {", ".join(PREDICTOR_NAMES)}'
            raise CompareError(msg)
        if p not in out:
            out.append(p)
    if not out:
        raise CompareError('--predictors: no predictor given')
    return out


@dataclass(frozen=True)
class RunSpec:
    """One run of the matrix."""

    predictor: str
    sea_state: str
    seed: int

    @property
    def run_id(self) -> str:
        return f'{self.predictor}_{self.sea_state}_s{self.seed}'

    @property
    def cell(self) -> tuple[str, str]:
        return self.predictor, self.sea_state


@dataclass
class RunRecord:
    """Outcome of one run: ``status`` 'ok' or 'failed' (``fault`` says why, in one line)."""

    predictor: str
    sea_state: str
    seed: int
    run_id: str
    run_dir: str
    status: str = 'failed'
    fault: str = ''
    values: dict[str, float] = field(default_factory=dict)
    landing: dict[str, Any] = field(default_factory=dict)
    report: str = ''  # path of the run's report/index.html ('' if none)
    wall_s: float = float('nan')
    reused: bool = False


def matrix(
    predictors: Sequence[str], sea_states: Sequence[str], seeds: Sequence[int]
) -> list[RunSpec]:
    """Every run, sea state-major (so early results cover every predictor)."""
    return [RunSpec(p, s, k) for s in sea_states for k in seeds for p in predictors]


# ----------------------------------------------------------------------------------- running
Runner = Callable[..., Mapping[str, Any]]


def _one_line(text: str) -> str:
    lines = [ln.strip() for ln in str(text).splitlines() if ln.strip()]
    return lines[0] if lines else 'unknown failure'


def _values(metrics: Mapping[str, Any], landing: Mapping[str, Any]) -> dict[str, float]:
    out: dict[str, float] = {}
    for key, _h, get in COLUMNS:
        try:
            v = float(get(metrics, landing))
        except (KeyError, TypeError, ValueError, ZeroDivisionError):
            v = float('nan')
        out[key] = v
    return out


def score_run(
    rec: RunRecord,
    metrics: Mapping[str, Any],
    cfg: Any,
    limits: LandingLimits,
    report: bool,
    frames: bool,
) -> RunRecord:
    """Landing window from the run's series, the table values, and (optionally) its report."""
    run_dir = Path(rec.run_dir)
    try:
        rec.landing = landing_summary(load_series(run_dir), cfg, limits)
    except Exception as exc:  # noqa: BLE001 - a run without a usable bag is a failed run
        rec.status, rec.fault = 'failed', f'landing window: {_one_line(exc)}'
        return rec
    rec.values = _values(metrics, rec.landing)
    rec.status = 'ok'
    if report:
        try:
            rec.report = str(render_report(run_dir, frames=frames, limits=limits))
        except Exception as exc:  # noqa: BLE001 - the numbers stand without the page
            rec.fault = f'report: {_one_line(exc)}'
    return rec


def run_one(
    spec: RunSpec,
    cfg: Any,
    runs_dir: Path,
    limits: LandingLimits,
    *,
    report: bool = True,
    frames: bool = True,
    resume: bool = False,
    runner: Runner | None = None,
) -> RunRecord:
    """Run (or, with ``resume``, reuse) one matrix run and score it; never raises."""
    run_dir = runs_dir / spec.run_id
    rec = RunRecord(spec.predictor, spec.sea_state, spec.seed, spec.run_id, str(run_dir))
    t0 = time.monotonic()
    try:
        saved = json.loads((run_dir / 'metrics.json').read_text()) if resume else None
    except (OSError, ValueError):
        saved = None
    if saved is not None and saved.get('exit_code') == 0:
        rec.reused = True
        metrics: Mapping[str, Any] = saved
        page = run_dir / 'report' / 'index.html'
        try:  # re-render a missing report, or one drawn with other landing limits
            drawn = json.loads((page.parent / 'summary.json').read_text()).get('landing_limits')
        except (OSError, ValueError):
            drawn = None
        report_now = report and (not page.exists() or drawn != asdict(limits))
        rec = score_run(rec, metrics, cfg, limits, report_now, frames)
        if report and page.exists():
            rec.report = str(page)
        rec.wall_s = float(saved.get('wall_time_s', float('nan')))
        return rec
    if run_dir.exists() and any(run_dir.iterdir()):
        if not resume:
            rec.fault = (
                f'{run_dir} exists (use a new --out, or --resume to re-run failed runs only)'
            )
            return rec
        shutil.rmtree(run_dir)  # a failed or interrupted run: run it again
    if runner is None:
        from wave_bringup.experiment import (  # lazy: rclpy only for runs; chain-eval has no ROS
            run_experiment as runner,
        )
    try:
        metrics = runner(cfg, runs_dir, run_id=spec.run_id, progress=False, quiet=True)
    except Exception as exc:  # noqa: BLE001 - a run that cannot start is a failed run, not a crash
        rec.fault = f'{type(exc).__name__}: {_one_line(exc)}'
        rec.wall_s = time.monotonic() - t0
        return rec
    rec.wall_s = time.monotonic() - t0
    if metrics.get('exit_code') != 0:
        rec.fault = _one_line(
            metrics.get('fault') or metrics.get('error') or f'exit code {metrics.get("exit_code")}'
        )
        return rec
    return score_run(rec, metrics, cfg, limits, report, frames)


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
            return RunRecord(
                spec.predictor,
                spec.sea_state,
                spec.seed,
                spec.run_id,
                str(runs_dir / spec.run_id),
                fault=f'not run: interrupted by {signal.Signals(signum).name}',
            )
        try:
            cfg = make_cfg(spec)
        except Exception as exc:  # noqa: BLE001 - e.g. ConfigError for this predictor/sea
            rec = RunRecord(
                spec.predictor,
                spec.sea_state,
                spec.seed,
                spec.run_id,
                str(runs_dir / spec.run_id),
                fault=f'configuration: {_one_line(exc)}',
            )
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

    @property
    def n(self) -> int:
        return len(self.runs)

    @property
    def n_ok(self) -> int:
        return sum(r.status == 'ok' for r in self.runs)


def summarise(
    records: Sequence[RunRecord], predictors: Sequence[str], sea_states: Sequence[str]
) -> list[Cell]:
    """One :class:`Cell` per (predictor, sea state), sea-state-major, failed runs counted."""
    cells = []
    for sea in sea_states:
        for pred in predictors:
            runs = sorted(
                (r for r in records if r.predictor == pred and r.sea_state == sea),
                key=lambda r: r.seed,
            )
            ok = [r for r in runs if r.status == 'ok']
            mean, std = {}, {}
            for key, _h, _g in COLUMNS:
                v = np.array([r.values.get(key, math.nan) for r in ok], dtype=float)
                v = v[np.isfinite(v)]
                mean[key] = float(v.mean()) if v.size else math.nan
                std[key] = float(v.std(ddof=1)) if v.size > 1 else math.nan
            cells.append(Cell(pred, sea, runs, mean, std))
    return cells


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
    with paths['csv'].open('w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(
            ['predictor', 'sea_state', 'n_ok', 'n_runs']
            + [f'{k}_{s}' for k in keys for s in ('mean', 'std')]
            + ['failed_seeds', 'reports']
        )
        for c in cells:
            w.writerow(
                [c.predictor, c.sea_state, c.n_ok, c.n]
                + [f'{v:.6g}' for k in keys for v in (c.mean[k], c.std[k])]
                + [
                    ' '.join(str(r.seed) for r in c.runs if r.status != 'ok'),
                    ' '.join(_rel(r.report, out) for r in c.runs if r.report),
                ]
            )
    with paths['runs'].open('w', newline='') as fh:
        w = csv.writer(fh)
        w.writerow(
            ['predictor', 'sea_state', 'seed', 'run_id', 'status', 'fault', 'wall_s', 'reused']
            + keys
            + ['report']
        )
        for r in records:
            w.writerow(
                [
                    r.predictor,
                    r.sea_state,
                    r.seed,
                    r.run_id,
                    r.status,
                    r.fault,
                    f'{r.wall_s:.1f}',
                    r.reused,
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
    return (
        f"{len(meta['predictors'])} predictors × {len(meta['sea_states'])} sea states × "
        f"{len(meta['seeds'])} seeds, {meta['duration_s']:g} s per run (metrics after {meta['warmup_s']:g} s). "
        f"Mean ± sample std over the seeds that ran; n = runs that ran / runs asked for. "
        f"Landing window: % of time (after the warm-up) with |roll| ≤ {lim['roll_deg']:g}°, "
        f"|pitch| ≤ {lim['pitch_deg']:g}°, |heave velocity| ≤ {lim['heave_rate_mps']:g} m/s "
        f"in windows ≥ {lim['min_quiescent_s']:g} s ({LIMITS_SOURCE}). NRMSE at the controller lead time τ."
    )


def _markdown(
    cells: Sequence[Cell], records: Sequence[RunRecord], out: Path, meta: Mapping[str, Any]
) -> str:
    header = ['predictor', 'sea state', 'n'] + [h for _k, h, _g in COLUMNS] + ['runs (reports)']
    rows = [
        [c.predictor, c.sea_state, f'{c.n_ok}/{c.n}']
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
        preds = list(dict.fromkeys(c.predictor for c in cells))
        by = {(c.predictor, c.sea_state): c for c in cells}
        text += [
            f'## {title}',
            '',
            _md_table(
                ['predictor'] + seas,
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
    return '\n'.join(text) + '\n'


_CSS = """body{font-family:system-ui,sans-serif;margin:1em;color:#222}
table{border-collapse:collapse;margin:.5em 0 1.5em}
td,th{border:1px solid #ccc;padding:3px 7px;text-align:right;white-space:nowrap}th{background:#f0f0f0}
td:first-child,td:nth-child(2){text-align:left}.bad{color:#b00}.note{color:#555;max-width:70em}"""


def _html(
    cells: Sequence[Cell], records: Sequence[RunRecord], out: Path, meta: Mapping[str, Any]
) -> str:
    esc = html.escape
    head = ''.join(
        f'<th>{esc(h)}</th>'
        for h in ['predictor', 'sea state', 'n'] + [h for _k, h, _g in COLUMNS] + ['runs (reports)']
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
            f'<tr><td>{esc(c.predictor)}</td><td>{esc(c.sea_state)}</td><td{n_cls}>{c.n_ok}/{c.n}</td>'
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
    preds = list(dict.fromkeys(c.predictor for c in cells))
    by = {(c.predictor, c.sea_state): c for c in cells}
    for key in PIVOTS:
        title = dict((k, h) for k, h, _g in COLUMNS)[key]
        rows = ''.join(
            f'<tr><td>{esc(p)}</td>'
            + ''.join(f'<td>{esc(_pm(by[p, s].mean[key], by[p, s].std[key]))}</td>' for s in seas)
            + '</tr>'
            for p in preds
        )
        parts.append(
            f'<h2>{esc(title)}</h2><table><tr><th>predictor</th>'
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
    parts.append(
        '<p class="note">Also: <a href="compare.csv">compare.csv</a>, <a href="runs.csv">runs.csv</a>, '
        '<a href="compare.json">compare.json</a>.</p></body></html>'
    )
    return '\n'.join(parts) + '\n'


# ------------------------------------------------------------------------------------------ CLI
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='wavecomp compare',
        description='Run a predictor × sea-state × seed matrix of closed-loop experiments (each on its own '
        'ROS domain) and write the table of mean ± std per cell (CSV, Markdown, HTML).',
        epilog='full matrix: wavecomp compare --predictors oracle,fft_kalman,ar,persistence '
        '--sea-states 3,4,5 --seeds 1-5 --jobs 2',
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
        default=1,
        help=f'runs at a time, 1-{MAX_JOBS} (each is 5 node processes; default 1)',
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
        help='reuse the finished runs in --out, re-run the failed ones',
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
        if not 1 <= args.jobs <= MAX_JOBS:
            raise CompareError(f'--jobs must be in [1, {MAX_JOBS}], got {args.jobs}')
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
        over = json.loads(json.dumps(base))
        over.setdefault('run', {}).update({'predictor': spec.predictor, 'seed': spec.seed})
        over.setdefault('sea', {})['preset'] = spec.sea_state
        return load_config(args.config, over)

    specs = matrix(predictors, seas, seeds)
    t0 = time.monotonic()
    with stop_request.stop_on_signals():
        records = run_matrix(
            specs,
            make_cfg,
            out,
            jobs=args.jobs,
            limits=limits,
            report=not args.no_report,
            frames=not args.no_frames,
            resume=args.resume,
            progress=not args.quiet,
            runner=runner,
        )
    meta = {
        'created': _dt.datetime.now().isoformat(timespec='seconds'),
        'predictors': predictors,
        'sea_states': seas,
        'seeds': seeds,
        'jobs': args.jobs,
        'duration_s': probe.run.duration_s,
        'warmup_s': probe.run.warmup_s,
        'config': str(args.config) if args.config else None,
        'set': args.set or [],
        'landing_limits': asdict(limits),
        'wall_s': time.monotonic() - t0,
        'argv': list(argv) if argv is not None else sys.argv[1:],
    }
    cells = summarise(records, predictors, seas)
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
