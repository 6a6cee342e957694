"""The runs of a campaign: the matrix (predictor × sea state × swept keys × seed), one run and its
scoring, and what ``--resume`` may keep. Used by ``wavecomp compare`` (:mod:`wave_bringup.compare`)
in process and by its Dask tasks (:mod:`wave_bringup.campaign`) on the workers.
"""

from __future__ import annotations

import itertools
import json
import os
import re
import shutil
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import yaml

from wave_bringup.cli import _sea_preset
from wave_bringup.config import PREDICTOR_NAMES, _merge, load_config
from wave_bringup.landing import LandingLimits
from wave_bringup.report import landing_summary, render_report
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


class CompareError(ValueError):
    """Invalid matrix arguments (predictor, sea state, seeds) or output directory."""


# ------------------------------------------------------------------------------------- matrix
#: the largest seed a run takes (run.seed) and the most seeds one campaign may ask for
MAX_SEED = 2**31 - 1
MAX_SEEDS = 10_000
#: the most runs at a time (each is five node processes)
MAX_JOBS = 64


def default_jobs() -> int:
    """Graphs at a time on this machine: one per two cores (a graph's five processes keep about
    1.5 cores busy in lockstep), at least one."""
    return max(1, min(MAX_JOBS, (os.cpu_count() or 2) // 2))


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


#: config keys that are the matrix's own axes (--predictors, --sea-states, --seeds), not sweeps
AXIS_KEYS = {'run.predictor': '--predictors', 'run.seed': '--seeds', 'sea.preset': '--sea-states'}
#: the most values one --sweep may list, and the most runs one campaign may ask for
MAX_SWEEP_VALUES = 100
MAX_RUNS = 100_000

Sweep = tuple[tuple[str, Any], ...]


def _value_text(value: Any) -> str:
    """A swept value as the tables and run ids show it: 0.1, 150, true, name."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return f'{value:g}'
    return str(value)


def _id_part(text: str) -> str:
    return re.sub(r'[^A-Za-z0-9._-]', '_', text)


def _nested(key: str, value: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    node = out
    parts = key.split('.')
    for part in parts[:-1]:
        node = node.setdefault(part, {})
    node[parts[-1]] = value
    return out


def parse_sweeps(
    items: Sequence[str], config: Path | None, base: Mapping[str, Any]
) -> list[tuple[str, list[Any]]]:
    """``--sweep KEY=V1,V2,...`` items → [(key, [values])], every value validated.

    Each value is parsed as YAML (as ``--set`` does) and checked by building the config it gives
    with ``base`` and ``config``: an unknown key or a value out of its range raises CompareError
    naming the key, the value and the allowed range, before any run is submitted. A key that is an
    axis of the matrix, a key swept twice or also given by ``--set`` is refused.
    """
    from wave_bringup.config import parse_yaml, yaml_problem  # lazy: as cli._parse_set

    out: list[tuple[str, list[Any]]] = []
    for item in items:
        key, sep, text = item.partition('=')
        key = key.strip()
        if not sep or not key or not text.strip():
            msg = f'--sweep expects section.key=value1,value2,..., got {item!r}'
            raise CompareError(msg)
        if key in AXIS_KEYS:
            msg = f'--sweep {key}: it is an axis of the matrix already; use {AXIS_KEYS[key]}'
            raise CompareError(msg)
        if any(key == k for k, _v in out):
            raise CompareError(f'--sweep {key}: swept twice; give all its values in one --sweep')
        node: Any = base
        for part in key.split('.'):
            node = node.get(part) if isinstance(node, Mapping) else None
        if node is not None:
            raise CompareError(f'--sweep {key}: also set by --set; sweep it or set it, not both')
        values: list[Any] = []
        for raw in text.split(','):
            try:
                value = parse_yaml(raw.strip())
            except yaml.YAMLError as exc:
                raise CompareError(f'--sweep {key}={raw.strip()!r}: {yaml_problem(exc)}') from None
            if value in values:
                raise CompareError(f'--sweep {key}: value {raw.strip()!r} given twice')
            try:
                load_config(config, _merge(base, _nested(key, value)))
            except ConfigError as exc:
                raise CompareError(f'--sweep {key}={raw.strip()}: {exc}') from None
            values.append(value)
        if len(values) > MAX_SWEEP_VALUES:
            msg = f'--sweep {key}: {len(values)} values, at most {MAX_SWEEP_VALUES}'
            raise CompareError(msg)
        ids = [_id_part(_value_text(v)) for v in values]
        if len(set(ids)) < len(ids):
            msg = (
                f'--sweep {key}: values {", ".join(map(str, values))} are not told apart in run ids'
            )
            raise CompareError(msg)
        out.append((key, values))
    return out


def sweep_overrides(sweep: Sweep) -> dict[str, Any]:
    """The config overrides of one point of the sweeps."""
    out: dict[str, Any] = {}
    for key, value in sweep:
        out = _merge(out, _nested(key, value))
    return out


@dataclass(frozen=True)
class RunSpec:
    """One run of the matrix: predictor, sea state, seed and the swept values ``(key, value)``."""

    predictor: str
    sea_state: str
    seed: int
    sweep: Sweep = ()

    @property
    def run_id(self) -> str:
        base = f'{self.predictor}_{self.sea_state}_s{self.seed}'
        return base + ''.join(
            '_' + _id_part(f'{k.rsplit(".", 1)[-1]}-{_value_text(v)}') for k, v in self.sweep
        )

    @property
    def cell(self) -> tuple[str, str, Sweep]:
        return self.predictor, self.sea_state, self.sweep


@dataclass
class RunRecord:
    """Outcome of one run: ``status`` 'ok' or 'failed' (``fault`` says why, in one line).

    ``attempts`` > 1: the run was started again after the worker running it died (the table says
    so); ``worker`` is where it ran (a Dask worker address, or '' in process).
    """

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
    sweep: dict[str, Any] = field(default_factory=dict)
    attempts: int = 1
    worker: str = ''
    #: a Dask task's scheduling: submitted_to_task_s (queue), task_to_run_s (task start → run start)
    timing: dict[str, float] = field(default_factory=dict)


def new_record(spec: RunSpec, run_dir: Path, fault: str = '') -> RunRecord:
    return RunRecord(
        spec.predictor,
        spec.sea_state,
        spec.seed,
        spec.run_id,
        str(run_dir),
        fault=fault,
        sweep=dict(spec.sweep),
    )


def sweep_points(sweeps: Sequence[tuple[str, Sequence[Any]]]) -> list[Sweep]:
    """Every point of the sweeps' product, in order: ``((key, value), ...)`` each (``[()]``
    without sweeps)."""
    keys = [k for k, _v in sweeps]
    return [
        tuple(zip(keys, combo, strict=True))
        for combo in itertools.product(*(v for _k, v in sweeps))
    ]


def matrix(
    predictors: Sequence[str],
    sea_states: Sequence[str],
    seeds: Sequence[int],
    sweeps: Sequence[tuple[str, Sequence[Any]]] = (),
) -> list[RunSpec]:
    """Every run, sea state-major, then the sweeps' points (so early results cover every predictor)."""
    points = sweep_points(sweeps)
    return [
        RunSpec(p, s, k, pt) for s in sea_states for pt in points for k in seeds for p in predictors
    ]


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


def reusable(run_dir: Path, cfg: Any) -> dict[str, Any] | None:
    """The metrics of a finished run in ``run_dir`` that ``--resume`` may keep, else None: it
    finished (exit 0) with the same config hash and the same code version as this campaign's."""
    from wave_bringup.config import config_hash  # lazy: as load_config's users
    from wave_bringup.provenance import code_version  # lazy: git is asked once, when resuming

    try:
        saved = json.loads((run_dir / 'metrics.json').read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(saved, dict) or saved.get('exit_code') != 0:
        return None
    if saved.get('config_hash') != config_hash(cfg) or saved.get('code_version') != code_version():
        return None
    return saved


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
    rec = new_record(spec, run_dir)
    t0 = time.monotonic()
    saved = reusable(run_dir, cfg) if resume else None
    if saved is not None:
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
