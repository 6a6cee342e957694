"""``render_report``: a run's analyses, figures, frames and page written to ``RUN_DIR/report/``.

Each section is analysed (:mod:`.analysis`), then drawn (:mod:`.figures`, :mod:`.frames`); a
section that fails is named on the page and in ``summary.json['errors']``, and the rest of the
report is still written. ``summary.json`` holds every number the page shows (the analyses
without their arrays), ``figures.npz`` every array the figures plot (``<section>.<key>``).
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from wave_bringup.landing import LandingLimits

from .analysis import (
    compute_metrics,
    filter_analysis,
    landing_analysis,
    landing_limits_of,
    leg_analysis,
    motion_analysis,
    prediction_analysis,
    spectrum_analysis,
    step_analysis,
)
from .figures import (
    plot_filter,
    plot_landing,
    plot_legs,
    plot_motion,
    plot_prediction,
    plot_prediction_error,
    plot_spectrum,
    plot_step,
)
from .frames import render_frames
from .page import render_page
from .run import load_run

REPORT_DIR = 'report'


def _jsonable(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items() if not isinstance(v, np.ndarray)}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _arrays(prefix: str, x: Mapping[str, Any], out: dict[str, np.ndarray]) -> None:
    for k, v in x.items():
        if isinstance(v, np.ndarray):
            out[f'{prefix}.{k}'] = v
        elif isinstance(v, Mapping):
            _arrays(f'{prefix}.{k}', v, out)


def render_report(
    run_dir: Path, frames: bool = True, limits: LandingLimits | None = None, use_cache: bool = True
) -> Path:
    """Write ``run_dir/report/`` (see the package doc) and return the path of ``index.html``.

    Args:
        run_dir: a run directory (config.yaml + bag; metrics.json optional).
        frames: render the TinyRenderer frames and GIF (needs pybullet; ~1 s).
        limits: landing limits (default: the config's ``landing`` section if any, else
            :class:`LandingLimits` defaults).
        use_cache: read ``series.npz`` if present (else decode the bag and rewrite the cache).

    A section whose analysis fails is replaced by its error on the page and in
    ``summary.json['errors']`` (the rest of the report is still written).
    """
    t_start = time.monotonic()
    run = load_run(Path(run_dir), use_cache=use_cache)
    out_dir = run.run_dir / REPORT_DIR
    out_dir.mkdir(exist_ok=True)
    for old in list(out_dir.glob('*.png')) + list(out_dir.glob('*.gif')):
        old.unlink()
    cfg = run.cfg
    limits = limits or landing_limits_of(cfg)
    summary: dict[str, Any] = {
        'run_id': run.run_id,
        'errors': {},
        'notes': list(run.notes),
        'figures': [],
    }
    arrays: dict[str, np.ndarray] = {}
    figs: dict[str, str] = {}

    def section(key: str, fn: Callable[[], Any]) -> Any:
        try:
            return fn()
        except Exception as exc:  # noqa: BLE001 - one broken section must not lose the report
            summary['errors'][key] = f'{type(exc).__name__}: {exc}'
            print(f'wavecomp report: {key} failed: {exc}', file=sys.stderr)
            return None

    metrics = section(
        'metrics',
        lambda: compute_metrics(
            run.series,
            cfg,
            run.lead_parts,
            run.saved_metrics.get('sim_stats'),
            run.saved_metrics.get('wall_time_s'),
        ),
    )
    if metrics:
        summary['metrics'] = metrics

    analyses: list[tuple[str, str, Callable[[], Any], Callable[[Any, Path], Path]]] = [
        ('fig07', 'fig07_spectrum.png', lambda: spectrum_analysis(run), plot_spectrum),
        ('fig08', 'fig08_hinf_filter.png', lambda: filter_analysis(run), plot_filter),
        ('fig10', 'fig10_step.png', lambda: step_analysis(run), plot_step),
        ('motion', '', lambda: motion_analysis(run), lambda a, p: p),
        ('prediction', 'prediction_vs_true.png', lambda: prediction_analysis(run), plot_prediction),
        ('legs', 'legs.png', lambda: leg_analysis(run), plot_legs),
        ('landing', 'landing_window.png', lambda: landing_analysis(run, limits), plot_landing),
    ]
    results: dict[str, Any] = {}
    for key, fname, analyse, plot in analyses:
        a = section(key, analyse)
        results[key] = a
        if a is None:
            continue
        _arrays(key, a, arrays)
        summary[key] = _jsonable(a)
        if (
            fname
            and section(
                f'{key} figure', lambda plot=plot, a=a, fname=fname: plot(a, out_dir / fname)
            )
            is not None
        ):
            figs[fname] = key
    if results.get('motion'):
        for fig_no, name in ((11, 'pitch'), (12, 'roll'), (13, 'heave')):
            fname = f'fig{fig_no}_{name}.png'
            if (
                section(
                    f'fig{fig_no} figure',
                    lambda name=name, fig_no=fig_no, fname=fname: plot_motion(
                        results['motion'], name, fig_no, out_dir / fname, metrics
                    ),
                )
                is not None
            ):
                figs[fname] = f'fig{fig_no}'
    if results.get('prediction') and section(
        'prediction error figure',
        lambda: plot_prediction_error(
            results['prediction'], out_dir / 'prediction_error_vs_horizon.png'
        ),
    ):
        figs['prediction_error_vs_horizon.png'] = 'prediction'
    if frames:
        fr = section('frames', lambda: render_frames(run, out_dir))
        if fr is not None:
            _arrays('frames', fr, arrays)
            summary['frames'] = _jsonable(fr)
            for f in fr['files']:
                figs[f] = 'frames'
    summary['figures'] = sorted(figs)
    summary['landing_limits'] = dataclasses.asdict(limits)
    np.savez_compressed(out_dir / 'figures.npz', **arrays)
    summary['render_wall_s'] = time.monotonic() - t_start
    (out_dir / 'summary.json').write_text(
        json.dumps(summary, indent=2, sort_keys=True, default=float)
    )
    page = out_dir / 'index.html'
    page.write_text(render_page(run, summary, results, figs, metrics))
    return page
