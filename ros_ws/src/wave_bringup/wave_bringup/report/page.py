"""The report's HTML page, from the template ``page.html`` filled with the analysis results.

``page.html`` holds the page and its prose as named fragments (:func:`fragments`); this module
decides which fragments a run's page shows, fills them (numbers formatted by the template's
fields, text escaped here) and lays out the tables.
"""

from __future__ import annotations

import functools
import html
import importlib.resources
import math
import re
from collections.abc import Mapping
from typing import Any

import numpy as np

from wave_sim.sea import resolved_hs_tp

from .analysis import DOFS
from .run import RunData

#: (name of the figure file, caption) in page order
FIGURES: tuple[tuple[str, str], ...] = (
    (
        'fig07_spectrum.png',
        "Fig. 7: the run's sea: target spectrum vs the spectrum realised in the recorded "
        "/wave/elevation (Welch)",
    ),
    (
        'fig08_hinf_filter.png',
        'Fig. 8: H∞ filter effect on the deck heave: raw measurement vs filtered, '
        'and their spectra',
    ),
    ('fig10_step.png', "Fig. 10: the heave step test: deck and platform (pad) heave"),
    ('fig11_pitch.png', 'Fig. 11: deck vs platform pitch'),
    ('fig12_roll.png', 'Fig. 12: deck vs platform roll'),
    ('fig13_heave.png', 'Fig. 13: deck vs platform heave'),
    (
        'prediction_vs_true.png',
        'Predicted deck motion at the controller lead time vs the true deck motion',
    ),
    (
        'prediction_error_vs_horizon.png',
        'Prediction error (NRMSE) vs horizon, for every pose of the Path',
    ),
    ('legs.png', 'Legs: lengths, speeds, forces and time at the limits'),
    ('landing_window.png', 'Landing window: time inside the landing limits, deck vs pad'),
    (
        'frames.png',
        'TinyRenderer frames of the platform, re-posed from the recorded deck and pad poses',
    ),
)
GIF_CAPTION = 'Animated: the platform over the first seconds after the warm-up'

METRICS_HEADER = (
    'DOF',
    'deck RMS',
    'platform RMS',
    'reduction [%]',
    'pred. RMSE at τ',
    'pred. NRMSE at τ',
    'unit',
)
#: (column of the landing table, key of :meth:`wave_bringup.landing.LandingWindow.as_dict`)
LANDING_COLUMNS = (
    ('inside all [%]', 'inside_pct'),
    ('roll ok [%]', 'roll_pct'),
    ('pitch ok [%]', 'pitch_pct'),
    ('|ż| ok [%]', 'heave_rate_pct'),
    ('windows', 'n_windows'),
    ('longest [s]', 'longest_s'),
    ('mean window [s]', 'mean_window_s'),
)
LEGS_HEADER = (
    'leg',
    'min length [m]',
    'max length [m]',
    'max |speed| [m/s]',
    'max |force| [kN]',
    'at stroke end [%]',
    'at speed limit [%]',
)

_MARKER = re.compile(r'^<!-- fragment: (\w+) -->\n', re.MULTILINE)


@functools.cache
def fragments() -> dict[str, str]:
    """The fragments of ``page.html`` by name (see the comment at the top of the file)."""
    text = importlib.resources.files(__package__).joinpath('page.html').read_text('utf-8')
    parts = _MARKER.split(text)[1:]  # [name, body, name, body, ...]; the file's comment dropped
    return {name: body.removesuffix('\n') for name, body in zip(parts[::2], parts[1::2])}


def fill(fragment: str, /, **fields: Any) -> str:
    """Fragment ``fragment`` with its fields filled (values inserted as given: escape text first)."""
    return fragments()[fragment].format(**fields)


def _fmt(v: Any, digits: int = 4) -> str:
    if isinstance(v, bool) or v is None:
        return html.escape(str(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return 'nan' if not math.isfinite(float(v)) else f'{float(v):.{digits}g}'
    return html.escape(str(v))


def _table(rows: list[list[Any]], header: tuple[str, ...] | list[str] | None = None) -> str:
    out = ['<table>']
    if header:
        out.append('<tr>' + ''.join(f'<th>{html.escape(h)}</th>' for h in header) + '</tr>')
    for r in rows:
        out.append('<tr>' + ''.join(f'<td>{_fmt(c)}</td>' for c in r) + '</tr>')
    out.append('</table>')
    return '\n'.join(out)


def _kv(mapping: Mapping[str, Any]) -> str:
    return _table([[k, v] for k, v in mapping.items()])


def _metrics_rows(m: Mapping[str, Any]) -> list[list[Any]]:
    rows = []
    for name, _i, _s, unit in DOFS:
        key = f'{name}_{unit}'
        rows.append(
            [
                name,
                m['deck_rms'][key],
                m['platform_rms'][key],
                m['reduction_pct'][name],
                m['prediction']['rmse'].get(key, float('nan')),
                m['prediction']['nrmse'].get(name, float('nan')),
                unit,
            ]
        )
    return rows


def _fig_html(name: str, caption: str, text: str = '') -> str:
    return fill(
        'figure', name=name, caption=html.escape(caption), text=(' ' + text) if text else ''
    )


def _figure_texts(results: Mapping[str, Any], cfg: Any) -> dict[str, str]:
    """The sentences after the captions of Figs. 7, 8 and 10 (their numbers), by figure file."""
    texts: dict[str, str] = {}
    sp = results.get('fig07')
    if sp and 'hs_target_m' in sp:
        texts['fig07_spectrum.png'] = fill(
            'fig07_text',
            **sp,
            scatter_pct=100 / math.sqrt(sp['welch_segments']),
            short_crested=fill('fig07_short_crested') if cfg.sea.spreading_s > 0 else '',
        )
    fa = results.get('fig08')
    if fa:
        d = fa['dofs']['heave']
        att = ', '.join(
            fill('fig08_tone', tone_hz=k.removesuffix('_hz'), db=v)
            for k, v in d['attenuation_db'].items()
        )
        texts['fig08_hinf_filter.png'] = fill(
            'fig08_text',
            raw_cm=d['raw_error_rms_m'] * 100,
            filtered_cm=d['filtered_error_rms_m'] * 100,
            attenuation=att,
        )
    st = results.get('fig10')
    if st:
        texts['fig10_step.png'] = fill(
            'fig10_text',
            **st,
            peak_cm=st['pad_peak_deviation_m'] * 100,
            band_cm=st['band_m'] * 100,
        )
    return texts


def render_page(
    run: RunData,
    summary: Mapping[str, Any],
    results: Mapping[str, Any],
    figs: Mapping[str, str],
    metrics: Mapping[str, Any] | None,
) -> str:
    """The page ``index.html`` of a report.

    Args:
        run: the run the report is of.
        summary: what ``summary.json`` holds (notes, errors, frames).
        results: the analyses by section key (``fig07``, ``fig08``, ``fig10``, ``motion``,
            ``prediction``, ``legs``, ``landing``), None where a section has none.
        figs: the figure files written (file name → section key).
        metrics: :func:`wave_bringup.report.analysis.compute_metrics` of the run, or None.
    """
    cfg = run.cfg
    hs, tp = resolved_hs_tp(cfg.sea)
    sec: list[str] = []
    bag = next(iter(sorted(run.run_dir.glob('*.mcap'))), None)
    sec.append(fill('intro', bag_link=fill('bag_link', bag=html.escape(bag.name)) if bag else ''))
    run_rows = {
        'predictor': cfg.run.predictor,
        'scenario': cfg.run.scenario,
        'sea preset': cfg.sea.preset,
        'spectrum': cfg.sea.spectrum,
        'Hs [m]': hs,
        'Tp [s]': tp,
        'seed': cfg.run.seed,
        'duration [s]': cfg.run.duration_s,
        'warm-up (not scored) [s]': cfg.run.warmup_s,
        'time model': cfg.run.mode,
        'ship': f'{cfg.ship.mode}, {cfg.ship.speed_kn:g} kn, heading {cfg.ship.heading_deg:g}°',
        'controller lead τ [ms]': run.lead_s * 1e3,
    }
    run_rows.update({f'  {k} [ms]': v * 1e3 for k, v in run.lead_parts.items()})
    sec.append(fill('run', table=_kv(run_rows)))
    for note in summary['notes']:
        sec.append(fill('note', note=html.escape(note)))
    if summary['errors']:
        failures = '; '.join(
            fill('failure', section=html.escape(k), error=html.escape(v))
            for k, v in summary['errors'].items()
        )
        sec.append(fill('failed', failures=failures))
    if metrics:
        sec.append(fill('metrics', table=_table(_metrics_rows(metrics), METRICS_HEADER)))
        legs = metrics['legs']
        extra = {
            'leg commands': legs.get('commands'),
            'commands out of limits': legs.get('commands_out_of_limits'),
            'ticks at a stroke end [%]': legs.get('stroke_limit_time_pct', 0.0),
            'actuator saturation [s]': legs.get('actuator_saturation_time_s', float('nan')),
            'deadline misses': metrics.get('deadline_misses'),
            'wall time [s]': metrics.get('wall_time_s', float('nan')),
            'real-time factor': metrics.get('real_time_factor', float('nan')),
        }
        sec.append(_kv(extra))
    land = results.get('landing')
    if land:
        rows = [
            [name] + [land[name][key] for _col, key in LANDING_COLUMNS]
            for name in ('deck', 'pad')
            if land.get(name)
        ]
        header = ('surface', *(col for col, _key in LANDING_COLUMNS))
        sec.append(
            fill(
                'landing',
                **land['limits'],
                source=html.escape(land['source']),
                table=_table(rows, header),
            )
        )
    texts = _figure_texts(results, cfg)
    sec.append(fill('figures'))
    for name, caption in FIGURES:
        if name in figs:
            sec.append(_fig_html(name, caption, texts.get(name, '')))
    if 'motion.gif' in figs:
        sec.append(_fig_html('motion.gif', GIF_CAPTION))
    if results.get('fig07') is None and cfg.run.scenario == 'step':
        sec.append(fill('no_fig07'))
    if results.get('fig10') is None and cfg.run.scenario == 'sea':
        sec.append(fill('no_fig10'))
    legs = results.get('legs')
    if legs and 'per_leg' in legs:
        pl = legs['per_leg']
        rows = [
            [
                f'leg_{i + 1}',
                pl['min_length_m'][i],
                pl['max_length_m'][i],
                pl['max_speed_mps'][i],
                pl['max_force_n'][i] / 1e3,
                float(legs.get('stroke_limit_pct', np.zeros(6))[i]),
                float(legs.get('speed_limit_pct', np.zeros(6))[i]),
            ]
            for i in range(6)
        ]
        sec.append(fill('legs', table=_table(rows, LEGS_HEADER)))
    fr = summary.get('frames')
    if fr and fr.get('skipped_frames'):
        sec.append(fill('skipped_frames', skipped=fr['skipped_frames']))
    title = html.escape(fill('title', run_id=run.run_id))
    return fill('page', title=title, css=fragments()['css'], sections='\n'.join(sec))
