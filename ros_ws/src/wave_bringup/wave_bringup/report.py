"""HTML report of one run, drawn from the run's bag alone (plus its resolved ``config.yaml``).

``wavecomp report RUN_DIR`` (and the end of every ``wavecomp run``) writes ``RUN_DIR/report/``:

* ``index.html``: the page (figures, metrics table, landing window, run parameters);
* the paper's figures: ``fig07_spectrum.png`` (target vs realised sea spectrum),
  ``fig08_hinf_filter.png`` (raw vs H∞-filtered deck heave, and their spectra),
  ``fig10_step.png`` (heave step test, ``run.scenario == 'step'`` only), ``fig11_pitch.png``,
  ``fig12_roll.png``, ``fig13_heave.png`` (deck vs platform);
* ``prediction_vs_true.png``, ``prediction_error_vs_horizon.png``, ``legs.png``,
  ``landing_window.png``, ``frames.png`` + ``motion.gif`` (TinyRenderer views of the platform);
* ``summary.json``: every number the page shows; ``figures.npz``: every array the figures plot.

Every number is recomputed from the recorded series (:func:`wave_bringup.series.load_series`,
cached in ``series.npz``: delete it and the same report is rebuilt from the bag). The figures
use the object-oriented matplotlib API (no pyplot state), so reports of parallel runs
(``wavecomp compare --jobs N``) can be rendered from threads.

Units: heave in m, angles in deg on the figures (rad in the series), times in s of sim time,
spectra in m²·s/rad over ω in rad/s (Fig. 7) or m²/Hz over f in Hz (Fig. 8).
"""

from __future__ import annotations

import argparse
import dataclasses
import html
import json
import math
import sys
import time
import typing
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from wave_bringup.landing import (
    LIMITS_SOURCE,
    LandingLimits,
    heave_rate,
    inside_limits,
    quiescent_mask,
    time_weights,
    window_stats,
)

REPORT_DIR = 'report'
DEG = 180.0 / math.pi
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
_DOFS = (('heave', 2, 1.0, 'm'), ('roll', 3, DEG, 'deg'), ('pitch', 4, DEG, 'deg'))


class ReportError(RuntimeError):
    """The run directory cannot be reported (no bag, no config)."""


# ------------------------------------------------------------------------------------------ run
@dataclasses.dataclass
class RunData:
    """What a report is drawn from: the run's config, lead time, series and saved metrics."""

    run_dir: Path
    cfg: Any  # wave_bringup.config.ExperimentConfig
    lead_parts: dict[str, float]  # the controller lead time τ by cause [s]
    series: dict[str, np.ndarray]  # wave_bringup.series.load_series
    saved_metrics: dict[str, Any]  # metrics.json (sim stats, wall time), may be {}
    run_id: str
    notes: list[str]

    @property
    def lead_s(self) -> float:
        """Controller lead time τ [s]."""
        return float(sum(self.lead_parts.values()))

    @property
    def input_delay_s(self) -> float:
        """Delay of the predictor's input behind the true deck (sensor + filter) [s]."""
        return float(
            self.lead_parts.get('sensor_delay_s', 0.0) + self.lead_parts.get('filter_delay_s', 0.0)
        )


def _known_keys(
    cls: type, data: Mapping[str, Any], path: str, dropped: list[str]
) -> dict[str, Any]:
    """``data`` restricted to the fields of config dataclass ``cls`` (recursively); drops logged."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    out: dict[str, Any] = {}
    for k, v in data.items():
        if k not in fields:
            dropped.append(f'{path}{k}')
            continue
        f = fields[k]
        if f.metadata.get('section') and isinstance(v, Mapping):
            out[k] = _known_keys(typing.get_type_hints(cls)[k], v, f'{path}{k}.', dropped)
        else:
            out[k] = v
    return out


def run_config(run_dir: Path) -> tuple[Any, dict[str, Any], list[str]]:
    """(ExperimentConfig, the ``_resolved`` block, notes) of ``run_dir/config.yaml``.

    Keys this version of the code does not know (a run made by another version) are dropped
    and named in the notes; a missing ``config.yaml`` is an error (the report needs the sea,
    the limits and the warm-up).
    """
    from wave_bringup.config import ExperimentConfig, build_config
    from wavecomp_common.config import ConfigError

    if not Path(run_dir).is_dir():
        msg = f'{run_dir} is not a run directory'
        raise ReportError(msg)
    path = Path(run_dir) / 'config.yaml'
    try:
        raw = yaml.safe_load(path.read_text()) or {}
    except FileNotFoundError:
        msg = f'{path} not found: a report needs the run\'s resolved config'
        raise ReportError(msg) from None
    resolved = dict(raw.pop('_resolved', {}) or {})
    notes: list[str] = []
    try:
        cfg = build_config(raw)
    except ConfigError as exc:
        dropped: list[str] = []
        cfg = build_config(_known_keys(ExperimentConfig, raw, '', dropped))
        notes.append(f'config.yaml: {exc}; ignored unknown keys: {", ".join(dropped) or "none"}')
    return cfg, resolved, notes


def load_run(run_dir: Path, use_cache: bool = True) -> RunData:
    """Config, lead time, series (from the cache or the bag) and saved metrics of a run."""
    from wave_bringup.graph import lead_time_parts
    from wave_bringup.series import load_series

    run_dir = Path(run_dir)
    cfg, resolved, notes = run_config(run_dir)
    parts = resolved.get('lead_time_parts_s')
    lead = (
        {str(k): float(v) for k, v in parts.items()}
        if isinstance(parts, Mapping)
        else lead_time_parts(cfg)
    )
    try:
        series = load_series(run_dir, use_cache=use_cache)
    except Exception as exc:  # noqa: BLE001 - SeriesError, a damaged cache, a damaged bag
        msg = f'{run_dir}: cannot read the recorded series: {exc}'
        raise ReportError(msg) from exc
    try:
        saved = json.loads((run_dir / 'metrics.json').read_text())
    except (OSError, ValueError):
        saved = {}
    run_id = str(resolved.get('run_id') or saved.get('run_id') or run_dir.name)
    return RunData(run_dir, cfg, lead, series, saved, run_id, notes)


# ------------------------------------------------------------------------------------ analysis
def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if np.size(x) else float('nan')


def _welch(x: np.ndarray, fs: float, max_seg_s: float = 80.0) -> tuple[np.ndarray, np.ndarray]:
    """One-sided Welch PSD (Hann, 50 % overlap, mean removed): f [Hz], P [unit²/Hz].

    Segment: the largest power of two ≤ min(n/2, fs·max_seg_s) samples (≥ 4 segments' worth
    of averaging once the record is long), at least 64 samples (or the whole record).
    """
    from scipy.signal import welch

    n = x.size
    seg = 2 ** int(math.floor(math.log2(max(2.0, min(n / 2.0, fs * max_seg_s)))))
    seg = min(n, max(seg, 64))
    return welch(x, fs=fs, window='hann', nperseg=seg, detrend='constant')


def _fs(t: np.ndarray) -> float:
    return 1.0 / float(np.median(np.diff(t)))


def encounter_spectrum(
    omega: np.ndarray, s: np.ndarray, speed_mps: float, mu_rad: float, bins: np.ndarray
) -> np.ndarray:
    """Spectrum seen from a ship at speed U and wave heading μ: S_e(ω_e) [m²·s/rad] on ``bins``.

    ω_e = |ω − k U cos μ| (k = ω²/g). Energy S(ω)dω of a fine grid is collected in the bins of
    |ω_e| (exact for the non-monotonic following-sea map, Jacobian implicit); returned as the
    density in each bin, shape (len(bins) − 1,). ∫ S_e dω_e = ∫ S dω within the bins' range.
    """
    from wave_sim.spectra import G

    w = np.asarray(omega, dtype=float)
    we = np.abs(w - w**2 / G * speed_mps * math.cos(mu_rad))
    energy = s * np.gradient(w)
    hist, _ = np.histogram(we, bins=bins, weights=energy)
    return hist / np.diff(bins)


def spectrum_analysis(run: RunData) -> dict[str, Any] | None:
    """Fig. 7: target spectrum of the run's sea and the realised spectrum of /wave/elevation.

    The target is mapped to the encounter frequency with the mean wave direction (a short-crested
    sea, ``sea.spreading_s > 0``, spreads its components over directions, hence over ω_e).
    """
    from wave_sim.sea import resolved_hs_tp
    from wave_sim.spectra import spectrum

    s, cfg = run.series, run.cfg
    t, eta = s['elev_t'], s['elev']
    if cfg.run.scenario != 'sea' or eta.size < 64 or float(np.std(eta)) == 0.0:
        return None
    fs = _fs(t)
    f, p = _welch(eta, fs)
    omega_r, s_r = 2.0 * math.pi * f, p / (2.0 * math.pi)  # m²/Hz → m²·s/rad
    out: dict[str, Any] = {
        'omega_realised': omega_r,
        'S_realised': s_r,
        'hs_realised_m': 4.0 * float(np.std(eta)),
        'realised_peak_rad_s': float(omega_r[1:][np.argmax(s_r[1:])]),
        'record_s': float(t[-1] - t[0]),
        'welch_segment_s': float(2 * (f.size - 1) / fs),
        'welch_segments': 1 + (eta.size - 2 * (f.size - 1)) // (f.size - 1),
    }
    if cfg.sea.record_csv:
        out['target'] = 'none (measured record)'
        return out
    hs, tp = resolved_hs_tp(cfg.sea)
    wp = 2.0 * math.pi / tp
    omega = np.linspace(
        1e-3, max(6.0 * wp, float(omega_r.max()) if omega_r.size else 0.0, 3.0), 20001
    )
    target = spectrum(
        cfg.sea.spectrum, omega, hs, tp, cfg.sea.gamma, cfg.sea.sigma_a, cfg.sea.sigma_b
    )
    u = cfg.ship.speed_mps
    mu = math.radians(cfg.ship.heading_deg)
    edges = np.linspace(0.0, float(omega[-1]), 801)
    s_e = encounter_spectrum(omega, target, u, mu, edges)
    centres = 0.5 * (edges[1:] + edges[:-1])
    plot = omega[::20]
    out.update(
        {
            'omega_target': plot,
            'S_target': target[::20],
            'omega_encounter': centres,
            'S_encounter': s_e,
            'hs_target_m': float(hs),
            'tp_target_s': float(tp),
            'target_peak_rad_s': float(wp),
            'encounter_peak_rad_s': float(centres[np.argmax(s_e)]) if u > 0 else float(wp),
            'ship_speed_mps': float(u),
            'heading_deg': float(cfg.ship.heading_deg),
            'spectrum': cfg.sea.spectrum,
            'preset': cfg.sea.preset,
        }
    )
    return out


def filter_analysis(run: RunData, window_s: float = 30.0) -> dict[str, Any] | None:
    """Fig. 8: raw vs filtered deck motion against the truth; PSDs; attenuation at the tones."""
    s, cfg = run.series, run.cfg
    if s['meas_t'].size < 64 or s['filt_t'].size < 64:
        return None
    t = s['meas_t']
    true = np.column_stack([np.interp(t, s['true_t'], s['true'][:, i]) for i in (2, 3, 4)])
    meas = s['meas'][:, [2, 3, 4]]
    filt = np.column_stack([np.interp(t, s['filt_t'], s['filt'][:, i]) for i in (2, 3, 4)])
    warm = t >= cfg.run.warmup_s
    sel = warm if warm.sum() >= 256 else np.ones_like(warm)
    fs = _fs(t)
    f, p_meas = _welch(meas[sel, 0], fs)
    _, p_filt = _welch(filt[sel, 0], fs)
    _, p_true = _welch(true[sel, 0], fs)
    t0 = float(t[sel][0])
    win = (t >= t0) & (t <= t0 + window_s)
    tones = [float(x) for x in cfg.sensor.interference_freqs_hz if x < fs / 2]
    out: dict[str, Any] = {
        't': t[win],
        'true_heave': true[win, 0],
        'meas_heave': meas[win, 0],
        'filt_heave': filt[win, 0],
        'f_hz': f,
        'P_meas': p_meas,
        'P_filt': p_filt,
        'P_true': p_true,
        'tones_hz': np.array(tones),
        'bypass': bool(cfg.filter.bypass),
        'filter_delay_s': float(run.lead_parts.get('filter_delay_s', 0.0)),
        'dofs': {},
    }
    for j, (name, _i, scale, unit) in enumerate(_DOFS):
        fj, pm = _welch(meas[sel, j], fs)
        _, pf = _welch(filt[sel, j], fs)
        att = {
            f'{tone:g}_hz': float(10.0 * np.log10(pf[k] / pm[k]))
            if pm[k] > 0 and pf[k] > 0
            else float('nan')
            for tone in tones
            for k in [int(np.argmin(np.abs(fj - tone)))]
        }
        out['dofs'][name] = {
            f'raw_error_rms_{unit}': _rms(meas[sel, j] - true[sel, j]) * scale,
            f'filtered_error_rms_{unit}': _rms(filt[sel, j] - true[sel, j]) * scale,
            'attenuation_db': att,
        }
    return out


def step_analysis(run: RunData, band: float = 0.05) -> dict[str, Any] | None:
    """Fig. 10: deck and pad heave around the step (scenario 'step' only).

    Numbers: deck 10-90 % rise time; pad peak |deviation| from the set-point after the step and
    its time; settling time = last time the pad leaves the ±``band``·|step| band, after the step.
    """
    cfg, s = run.cfg, run.series
    if cfg.run.scenario != 'step':
        return None
    h, ts = cfg.run.step_height_m, cfg.run.step_time_s
    t_d, z_d = s['true_t'], s['true'][:, 2]
    t_p, z_p = s['plat_t'], s['plat'][:, 2] - cfg.controller.pad_height_m
    lo = ts - min(2.0, ts)
    md, mp = t_d >= lo, t_p >= lo
    after_d, after_p = t_d >= ts, t_p >= ts
    z0 = float(np.mean(z_d[(t_d < ts) & (t_d >= lo)])) if np.any((t_d < ts) & (t_d >= lo)) else 0.0

    def first(cond: np.ndarray, tt: np.ndarray) -> float:
        idx = np.flatnonzero(cond)
        return float(tt[idx[0]]) if idx.size else float('nan')

    rise = first(after_d & ((z_d - z0) * np.sign(h) >= 0.9 * abs(h)), t_d) - first(
        after_d & ((z_d - z0) * np.sign(h) >= 0.1 * abs(h)), t_d
    )
    dev = np.abs(z_p[after_p])
    k = int(np.argmax(dev)) if dev.size else 0
    outside = np.flatnonzero(after_p & (np.abs(z_p) > band * abs(h)))
    settle = float(t_p[outside[-1]] - ts) if outside.size else 0.0
    tail = t_p >= t_p[-1] - 1.0
    return {
        't_deck': t_d[md],
        'deck_heave': z_d[md],
        't_pad': t_p[mp],
        'pad_heave': z_p[mp],
        'step_height_m': float(h),
        'step_time_s': float(ts),
        'band_m': band * abs(h),
        'deck_rise_time_s': float(rise),
        'deck_final_m': float(np.mean(z_d[t_d >= t_d[-1] - 1.0])),
        'pad_peak_deviation_m': float(dev[k]) if dev.size else float('nan'),
        'pad_peak_time_s': float(t_p[after_p][k] - ts) if dev.size else float('nan'),
        'pad_settling_time_s': settle,
        'pad_final_deviation_m': float(np.mean(z_p[tail])),
        'peak_reduction_pct': 100.0 * (1.0 - float(dev[k]) / abs(h))
        if dev.size and h
        else float('nan'),
    }


def motion_analysis(run: RunData) -> dict[str, Any]:
    """Figs. 11-13: deck and pad pitch, roll [deg] and heave [m] (pad about its set-point)."""
    s, cfg = run.series, run.cfg
    ref = cfg.controller.pad_height_m
    out: dict[str, Any] = {
        't_deck': s['true_t'],
        't_pad': s['plat_t'],
        'warmup_s': float(cfg.run.warmup_s),
    }
    for name, i, scale, unit in _DOFS:
        out[f'deck_{name}'] = s['true'][:, i] * scale
        out[f'pad_{name}'] = (s['plat'][:, i] - (ref if name == 'heave' else 0.0)) * scale
        out[f'unit_{name}'] = unit
    return out


def prediction_analysis(run: RunData, window_s: float = 30.0) -> dict[str, Any] | None:
    """Predicted vs true deck motion at the lead time τ, and NRMSE for every Path pose index.

    The pose i of a Path stamped t forecasts the filtered input at t + i·dt, i.e. the true deck
    at t + i·dt − (sensor + filter delay) (as :func:`wave_bringup.metrics.prediction_metrics`).
    NRMSE_i = RMSE_i / std(truth) after the warm-up. The reference "hold" curve is the error of
    holding the latest (delay-free) true value: x(t − d) used for x(t + i·dt − d).
    """
    from wave_bringup.metrics import prediction_metrics

    s, cfg = run.series, run.cfg
    if s['pred'].size == 0 or s['pred_dt'].size == 0:
        return None
    dt = float(s['pred_dt'][0])
    n_h = s['pred'].shape[1]
    lead = np.arange(n_h) * dt
    d = run.input_delay_s
    tp = s['pred_t']
    target = tp[:, None] + lead[None, :] - d
    keep = (
        (tp[:, None] >= cfg.run.warmup_s) & (target <= s['true_t'][-1]) & (target >= s['true_t'][0])
    )
    out: dict[str, Any] = {
        'lead_s': lead,
        'controller_lead_s': run.lead_s,
        'path_dt_s': dt,
        'horizon_s': float(lead[-1]),
        'input_delay_s': d,
    }
    pm = prediction_metrics(s, cfg.run.warmup_s, run.lead_s, d)
    out['at_lead'] = {'rmse': pm['rmse'], 'nrmse': pm['nrmse']}
    for name, i, _scale, _unit in _DOFS:
        truth = np.interp(target, s['true_t'], s['true'][:, i])
        hold = np.interp(tp - d, s['true_t'], s['true'][:, i])[:, None]
        nr, nh = np.full(n_h, np.nan), np.full(n_h, np.nan)
        for j in range(n_h):
            k = keep[:, j]
            if k.sum() < 2:
                continue
            sd = float(np.std(truth[k, j]))
            if sd > 0:
                nr[j] = _rms(s['pred'][k, j, i] - truth[k, j]) / sd
                nh[j] = _rms(hold[k, 0] - truth[k, j]) / sd
        out[f'nrmse_{name}'] = nr
        out[f'nrmse_hold_{name}'] = nh
    # time series at τ (interpolated between Path poses, as the metrics do)
    idx = run.lead_s / dt
    i0 = min(int(math.floor(idx)), n_h - 1)
    i1 = min(i0 + 1, n_h - 1)
    w = idx - i0 if i1 > i0 else 0.0
    at = (1 - w) * s['pred'][:, i0, :] + w * s['pred'][:, i1, :]
    t_for = tp + run.lead_s - d  # the true-deck time each forecast is for
    sel = (tp >= cfg.run.warmup_s) & (t_for <= s['true_t'][-1])
    if not np.any(sel):
        sel = t_for <= s['true_t'][-1]
    t0 = float(t_for[sel][0]) if np.any(sel) else float(t_for[0])
    win = sel & (t_for <= t0 + window_s)
    out['t_for'] = t_for[win]
    for name, i, scale, _unit in _DOFS:
        out[f'pred_{name}'] = at[win, i] * scale
        out[f'true_{name}'] = np.interp(t_for[win], s['true_t'], s['true'][:, i]) * scale
    return out


def leg_analysis(run: RunData) -> dict[str, Any] | None:
    """Leg lengths, speeds and forces (measured), commands, and time at the limits per leg."""
    from wave_bringup.metrics import leg_metrics

    s, g = run.series, run.cfg.geometry
    if s['js_t'].size == 0 and s['cmd_t'].size == 0:
        return None
    dt = 1.0 / run.cfg.run.control_rate_hz
    stats = run.saved_metrics.get('sim_stats') or None
    summary = leg_metrics(s, g, dt, stats, 1.0 / run.cfg.world.physics_hz)
    out: dict[str, Any] = {
        't_js': s['js_t'],
        'js_pos': s['js_pos'],
        'js_vel': s['js_vel'],
        'js_eff': s['js_eff'],
        't_cmd': s['cmd_t'],
        'cmd_pos': s['cmd_pos'],
        'leg_min_m': g.leg_min_m,
        'leg_max_m': g.leg_max_m,
        'speed_max_mps': g.leg_speed_max_mps,
        'force_max_n': g.leg_force_max_n,
        'summary': summary,
    }
    margin = 1e-4
    if s['cmd_t'].size:
        pos = s['cmd_pos']
        out['stroke_limit_pct'] = 100.0 * np.mean(
            (pos <= g.leg_min_m + margin) | (pos >= g.leg_max_m - margin), axis=0
        )
        v = np.diff(pos, axis=0) / dt if pos.shape[0] > 1 else np.zeros((0, 6))
        out['speed_limit_pct'] = (
            100.0 * np.mean(np.abs(v) >= g.leg_speed_max_mps * (1 - 1e-3), axis=0)
            if v.size
            else np.zeros(6)
        )
    if s['js_t'].size:
        out['force_limit_pct'] = 100.0 * np.mean(
            np.abs(s['js_eff']) >= g.leg_force_max_n * (1 - 1e-3), axis=0
        )
        out['per_leg'] = {
            'min_length_m': s['js_pos'].min(axis=0).tolist(),
            'max_length_m': s['js_pos'].max(axis=0).tolist(),
            'max_speed_mps': np.abs(s['js_vel']).max(axis=0).tolist(),
            'max_force_n': np.abs(s['js_eff']).max(axis=0).tolist(),
        }
    return out


def landing_limits_of(cfg: Any, **overrides: float | None) -> LandingLimits:
    """The run's landing limits: ``cfg.landing`` if the config has that section, else the
    defaults; keyword overrides (not None) replace single fields."""
    base = getattr(cfg, 'landing', None)
    limits = base if isinstance(base, LandingLimits) else LandingLimits()
    changes = {k: float(v) for k, v in overrides.items() if v is not None}
    return dataclasses.replace(limits, **changes) if changes else limits


def _surface_flags(
    t: np.ndarray, pose: np.ndarray, limits: LandingLimits
) -> tuple[np.ndarray, ...]:
    w = time_weights(t)
    r, p, v = inside_limits(pose[:, 3], pose[:, 4], heave_rate(t, pose[:, 2]), limits)
    return r, p, v, w


def landing_summary(
    series: Mapping[str, np.ndarray], cfg: Any, limits: LandingLimits | None = None
) -> dict[str, Any]:
    """Landing window of the deck (/deck/pose_true) and the pad (/platform/pose) after warm-up.

    Returns ``{'limits': {...}, 'source': str, 'warmup_s': float, 'deck': {...}, 'pad': {...}}``
    where deck/pad are :meth:`LandingWindow.as_dict` (``inside_pct`` = % of time inside all
    limits in windows ≥ ``min_quiescent_s``; ``roll_pct``, ``pitch_pct``, ``heave_rate_pct`` per
    limit; ``n_windows``, ``longest_s``, ``mean_window_s``). ż by central differences.
    """
    limits = limits or landing_limits_of(cfg)
    warm = float(cfg.run.warmup_s)
    out: dict[str, Any] = {
        'limits': dataclasses.asdict(limits),
        'source': LIMITS_SOURCE,
        'warmup_s': warm,
    }
    for name, tk, pk in (('deck', 'true_t', 'true'), ('pad', 'plat_t', 'plat')):
        t, pose = np.asarray(series[tk]), np.asarray(series[pk])
        keep = t >= warm
        if keep.sum() < 2:
            out[name] = None
            continue
        r, p, v, w = _surface_flags(t[keep], pose[keep], limits)
        out[name] = window_stats(r, p, v, w, limits.min_quiescent_s).as_dict()
    return out


def landing_analysis(run: RunData, limits: LandingLimits) -> dict[str, Any]:
    """:func:`landing_summary` plus the per-sample inside flags for the landing figure."""
    out = landing_summary(run.series, run.cfg, limits)
    s, warm = run.series, float(run.cfg.run.warmup_s)
    for name, tk, pk in (('deck', 'true_t', 'true'), ('pad', 'plat_t', 'plat')):
        t, pose = s[tk], s[pk]
        keep = t >= warm
        if keep.sum() < 2:
            continue
        r, p, v, w = _surface_flags(t[keep], pose[keep], limits)
        out[f'{name}_t'] = t[keep]
        out[f'{name}_inside'] = quiescent_mask(r & p & v, w, limits.min_quiescent_s)
        out[f'{name}_heave_rate'] = heave_rate(t[keep], pose[keep, 2])
    return out


# ------------------------------------------------------------------------------------ figures
def _figure(
    rows: int = 1, cols: int = 1, size: tuple[float, float] = (9.0, 4.0), sharex: bool = False
) -> tuple[Any, Any]:
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout='constrained')
    axes = fig.subplots(rows, cols, sharex=sharex, squeeze=False)
    return fig, axes


def _save(fig: Any, path: Path) -> Path:
    fig.savefig(path, dpi=110)
    return path


def _shade_warmup(ax: Any, warmup_s: float, t0: float) -> None:
    if warmup_s > t0:
        ax.axvspan(
            t0, warmup_s, color='0.9', zorder=0, label=f'warm-up ({warmup_s:g} s, not scored)'
        )


def plot_spectrum(a: Mapping[str, Any], path: Path) -> Path:
    fig, ax = _figure(size=(8.0, 4.2))
    ax = ax[0, 0]
    if 'S_target' in a:
        ax.plot(
            a['omega_target'],
            a['S_target'],
            'k--',
            lw=1.2,
            label=f"target {a['spectrum']} S(ω), Hs = {a['hs_target_m']:.2f} m, Tp = {a['tp_target_s']:.2f} s",
        )
        if a['ship_speed_mps'] > 0:
            ax.plot(
                a['omega_encounter'],
                a['S_encounter'],
                'C0-',
                lw=1.5,
                label=f"target at encounter frequency S(ω_e) (U = {a['ship_speed_mps']:.2f} m/s, "
                f"heading {a['heading_deg']:g}°)",
            )
    ax.plot(
        a['omega_realised'],
        a['S_realised'],
        'C3-',
        lw=1.2,
        marker='.',
        ms=3,
        label=f"realised: Welch of /wave/elevation ({a['record_s']:.0f} s), Hs = {a['hs_realised_m']:.2f} m",
    )
    top = max(
        float(np.max(a['S_realised'])),
        float(np.max(a.get('S_encounter', [0.0]))),
        float(np.max(a.get('S_target', [0.0]))),
    )
    ax.set_xlim(
        0.0, min(float(a['omega_realised'][-1]), 4.0 * a.get('target_peak_rad_s', 1.5) + 1.0)
    )
    ax.set_ylim(0.0, 1.1 * top)
    ax.set_xlabel('frequency ω, ω_e [rad/s]')
    ax.set_ylabel('S [m²·s/rad]')
    ax.set_title(f"Fig. 7  Sea spectrum of the run ({a.get('preset', 'record')})")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_filter(a: Mapping[str, Any], path: Path) -> Path:
    fig, ax = _figure(1, 2, size=(12.0, 4.2))
    t = a['t']
    ax[0, 0].plot(
        t, a['meas_heave'], color='0.6', lw=0.8, label='raw measurement (/deck/pose_measured)'
    )
    ax[0, 0].plot(t, a['filt_heave'], 'C0-', lw=1.3, label='H∞ filtered (/deck/pose_filtered)')
    ax[0, 0].plot(t, a['true_heave'], 'k--', lw=1.0, label='true deck (/deck/pose_true)')
    ax[0, 0].set_xlabel('time t [s]')
    ax[0, 0].set_ylabel('deck heave [m]')
    ax[0, 0].set_title('raw vs filtered deck heave' + (' (filter bypassed)' if a['bypass'] else ''))
    ax[0, 0].legend(fontsize=8)
    ax[0, 0].grid(alpha=0.3)
    f = a['f_hz']
    ax[0, 1].semilogy(f[1:], a['P_meas'][1:], color='0.6', lw=1.0, label='raw')
    ax[0, 1].semilogy(f[1:], a['P_filt'][1:], 'C0-', lw=1.3, label='filtered')
    ax[0, 1].semilogy(f[1:], a['P_true'][1:], 'k--', lw=1.0, label='true')
    for k, tone in enumerate(a['tones_hz']):
        ax[0, 1].axvline(
            tone, color='C3', lw=0.8, ls=':', label='interference tones' if k == 0 else None
        )
    fmax = max(5.0, 1.5 * float(np.max(a['tones_hz']))) if len(a['tones_hz']) else 5.0
    vis = (f > 0) & (f <= fmax)
    lo = min(float(np.min(a[k][vis])) for k in ('P_meas', 'P_filt', 'P_true'))
    hi = max(float(np.max(a[k][vis])) for k in ('P_meas', 'P_filt', 'P_true'))
    ax[0, 1].set_xlim(0.0, fmax)
    if lo > 0 and hi > lo:
        ax[0, 1].set_ylim(lo / 3.0, hi * 3.0)
    ax[0, 1].set_xlabel('frequency f [Hz]')
    ax[0, 1].set_ylabel('PSD of heave [m²/Hz]')
    ax[0, 1].set_title('spectrum before / after the filter (Welch)')
    ax[0, 1].legend(fontsize=8)
    ax[0, 1].grid(alpha=0.3, which='both')
    fig.suptitle('Fig. 8  H∞ filter effect')
    return _save(fig, path)


def plot_step(a: Mapping[str, Any], path: Path) -> Path:
    fig, ax = _figure(size=(9.0, 4.2))
    ax = ax[0, 0]
    ax.plot(a['t_deck'], a['deck_heave'], 'C1-', lw=1.4, label='deck heave (wave platform)')
    ax.plot(a['t_pad'], a['pad_heave'], 'C0-', lw=1.4, label='platform (pad) heave − set-point')
    ax.axvline(
        a['step_time_s'], color='k', lw=0.8, ls=':', label=f"step of {a['step_height_m']:+.2f} m"
    )
    ax.axhspan(
        -a['band_m'], a['band_m'], color='C0', alpha=0.1, label=f"±{a['band_m'] * 100:.1f} cm band"
    )
    ax.set_xlabel('time t [s]')
    ax.set_ylabel('heave [m]')
    ax.set_title(
        f"Fig. 10  Heave step test: pad peak {a['pad_peak_deviation_m'] * 100:.1f} cm, "
        f"settles in {a['pad_settling_time_s']:.2f} s"
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_motion(
    a: Mapping[str, Any], name: str, fig_no: int, path: Path, rms: Mapping[str, Any] | None
) -> Path:
    fig, ax = _figure(size=(10.0, 3.8))
    ax = ax[0, 0]
    unit = a[f'unit_{name}']
    label_d, label_p = 'deck', 'platform (landing pad)'
    if rms:
        key = f'{name}_{unit}'
        label_d += f" (RMS {rms['deck_rms'][key]:.3g} {unit})"
        label_p += f" (RMS {rms['platform_rms'][key]:.3g} {unit}, reduction {rms['reduction_pct'][name]:.1f} %)"
    _shade_warmup(ax, a['warmup_s'], float(a['t_deck'][0]))
    ax.plot(a['t_deck'], a[f'deck_{name}'], 'C1-', lw=1.0, label=label_d)
    ax.plot(a['t_pad'], a[f'pad_{name}'], 'C0-', lw=1.0, label=label_p)
    ax.set_xlabel('time t [s]')
    what = f'{name} [{unit}]' if name != 'heave' else 'heave [m] (pad: about its set-point)'
    ax.set_ylabel(what)
    ax.set_title(f'Fig. {fig_no}  Deck vs platform {name}')
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc='upper right')
    return _save(fig, path)


def plot_prediction(a: Mapping[str, Any], path: Path) -> Path:
    fig, ax = _figure(3, 1, size=(10.0, 7.0), sharex=True)
    for k, (name, _i, _s, unit) in enumerate(_DOFS):
        axk = ax[k, 0]
        axk.plot(a['t_for'], a[f'true_{name}'], 'k-', lw=1.2, label='true deck')
        axk.plot(
            a['t_for'],
            a[f'pred_{name}'],
            'C2--',
            lw=1.2,
            label=f"predicted {a['controller_lead_s'] * 1e3:.0f} ms ahead "
            f"(NRMSE {a['at_lead']['nrmse'].get(name, float('nan')):.3f})",
        )
        axk.set_ylabel(f'{name} [{unit}]')
        axk.grid(alpha=0.3)
        axk.legend(fontsize=8, loc='upper right')
    ax[2, 0].set_xlabel('time the forecast is for [s]')
    ax[0, 0].set_title('Predicted vs true deck motion at the controller lead time τ')
    return _save(fig, path)


def plot_prediction_error(a: Mapping[str, Any], path: Path) -> Path:
    fig, ax = _figure(size=(8.0, 4.2))
    ax = ax[0, 0]
    for k, (name, _i, _s, _u) in enumerate(_DOFS):
        ax.plot(a['lead_s'], a[f'nrmse_{name}'], f'C{k}-', lw=1.5, label=f'{name}: predictor')
        ax.plot(
            a['lead_s'], a[f'nrmse_hold_{name}'], f'C{k}:', lw=1.0, label=f'{name}: hold last value'
        )
    ax.axvline(
        a['controller_lead_s'],
        color='k',
        lw=0.8,
        ls='--',
        label=f"controller lead τ = {a['controller_lead_s'] * 1e3:.0f} ms",
    )
    ax.set_xlabel('horizon (Path pose index × dt) [s]')
    ax.set_ylabel('NRMSE = RMSE / std(true) [-]')
    ax.set_title('Prediction error vs horizon (after warm-up)')
    ax.set_ylim(bottom=0.0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    return _save(fig, path)


def plot_legs(a: Mapping[str, Any], path: Path) -> Path:
    fig, ax = _figure(2, 2, size=(12.0, 7.0))
    t = a['t_js']
    if t.size:
        for i in range(6):
            ax[0, 0].plot(t, a['js_pos'][:, i], lw=0.9, label=f'leg_{i + 1}')
            ax[0, 1].plot(t, a['js_vel'][:, i], lw=0.8)
            ax[1, 0].plot(t, a['js_eff'][:, i] / 1e3, lw=0.8)
    for y in (a['leg_min_m'], a['leg_max_m']):
        ax[0, 0].axhline(y, color='k', ls='--', lw=0.8)
    for y in (-a['speed_max_mps'], a['speed_max_mps']):
        ax[0, 1].axhline(y, color='k', ls='--', lw=0.8)
    for y in (-a['force_max_n'] / 1e3, a['force_max_n'] / 1e3):
        ax[1, 0].axhline(y, color='k', ls='--', lw=0.8)
    ax[0, 0].set(
        xlabel='time t [s]', ylabel='leg length [m]', title='measured leg lengths (dashed: stroke)'
    )
    ax[0, 0].legend(fontsize=7, ncol=3)
    ax[0, 1].set(
        xlabel='time t [s]', ylabel='leg speed [m/s]', title='measured leg speeds (dashed: limit)'
    )
    ax[1, 0].set(
        xlabel='time t [s]', ylabel='leg force [kN]', title='actuator forces (dashed: limit)'
    )
    x = np.arange(1, 7)
    width = 0.27
    for k, (key, label) in enumerate(
        (
            ('stroke_limit_pct', 'at stroke end (command)'),
            ('speed_limit_pct', 'at speed limit (command)'),
            ('force_limit_pct', 'at force limit (measured)'),
        )
    ):
        if key in a:
            ax[1, 1].bar(x + (k - 1) * width, a[key], width, label=label)
    top = max(
        [
            float(np.max(a[k]))
            for k in ('stroke_limit_pct', 'speed_limit_pct', 'force_limit_pct')
            if k in a
        ]
        + [0.0]
    )
    ax[1, 1].set_ylim(0.0, max(1.0, 1.2 * top))
    ax[1, 1].set(xlabel='leg', ylabel='time at the limit [%]', title='saturation per leg')
    ax[1, 1].set_xticks(x)
    ax[1, 1].legend(fontsize=8)
    for axx in ax.ravel():
        axx.grid(alpha=0.3)
    return _save(fig, path)


def plot_landing(a: Mapping[str, Any], path: Path) -> Path:
    fig, ax = _figure(1, 2, size=(12.0, 3.8))
    lim = a['limits']
    for k, name in enumerate(('deck', 'pad')):
        if f'{name}_t' not in a:
            continue
        t, inside = a[f'{name}_t'], a[f'{name}_inside']
        ax[0, 0].fill_between(
            t,
            k + 0.1,
            k + 0.9,
            where=inside,
            step='mid',
            color='C2',
            lw=0,
            label='inside the limits' if k == 0 else None,
        )
        ax[0, 0].fill_between(
            t,
            k + 0.1,
            k + 0.9,
            where=~inside,
            step='mid',
            color='C3',
            alpha=0.35,
            lw=0,
            label='outside' if k == 0 else None,
        )
    ax[0, 0].set_yticks([0.5, 1.5], ['deck', 'pad'])
    ax[0, 0].set_ylim(0.0, 2.0)
    ax[0, 0].set_xlabel('time t [s]')
    ax[0, 0].set_title(
        f"landable time (roll ≤ {lim['roll_deg']:g}°, pitch ≤ {lim['pitch_deg']:g}°, "
        f"|ż| ≤ {lim['heave_rate_mps']:g} m/s, windows ≥ {lim['min_quiescent_s']:g} s)",
        fontsize=9,
    )
    ax[0, 0].legend(fontsize=8, loc='upper center', bbox_to_anchor=(0.5, -0.18), ncol=2)
    keys = (
        ('roll_pct', 'roll'),
        ('pitch_pct', 'pitch'),
        ('heave_rate_pct', '|ż|'),
        ('inside_pct', 'all (window)'),
    )
    x = np.arange(len(keys))
    for k, (name, color) in enumerate((('deck', 'C1'), ('pad', 'C0'))):
        if a.get(name):
            vals = [a[name][key] for key, _ in keys]
            bars = ax[0, 1].bar(x + (k - 0.5) * 0.38, vals, 0.38, color=color, label=name)
            ax[0, 1].bar_label(bars, fmt='%.1f', fontsize=7)
    ax[0, 1].set_xticks(x, [label for _, label in keys])
    ax[0, 1].set_ylim(0.0, 110.0)
    ax[0, 1].set_ylabel('time inside [%]')
    ax[0, 1].set_title('fraction of time inside each limit (after warm-up)')
    ax[0, 1].legend(fontsize=8)
    ax[0, 1].grid(alpha=0.3, axis='y')
    return _save(fig, path)


# ------------------------------------------------------------------------------------- frames
def frame_times(run: RunData, n_gif: int = 40, gif_s: float = 10.0) -> np.ndarray:
    """Times of the GIF frames: ``n_gif`` evenly over ``gif_s`` starting at the warm-up end
    (or where the recorded deck and pad both exist)."""
    s = run.series
    t0 = max(float(s['true_t'][0]), float(s['plat_t'][0]))
    t1 = min(float(s['true_t'][-1]), float(s['plat_t'][-1]))
    start = min(max(t0, float(run.cfg.run.warmup_s)), t1)
    end = min(t1, start + gif_s)
    if run.cfg.run.scenario == 'step':  # show the step itself
        start = max(t0, min(run.cfg.run.step_time_s - 1.0, t1))
        end = min(t1, start + gif_s)
    return np.linspace(start, end, n_gif)


def render_frames(
    run: RunData,
    out_dir: Path,
    n_gif: int = 40,
    n_sheet: int = 4,
    size: tuple[int, int] = (320, 240),
) -> dict[str, Any]:
    """TinyRenderer frames of the platform at recorded poses: ``motion.gif`` and ``frames.png``.

    A fresh :class:`wave_sim.world.SimWorld` is re-posed at each time with
    ``reset(deck_hrp, q)``: deck_hrp = the recorded true deck [heave, roll, pitch], q = the
    recorded pad pose in the deck frame (T_world_deck⁻¹ · T_world_pad). Frames whose pose the
    rig cannot take (outside the wave-platform range or the leg stroke) are skipped and counted.
    """
    from PIL import Image, ImageDraw

    from stewart_controller.compensation import platform_pose_in_deck
    from wave_sim.world import SimWorld, WorldError

    s, cfg = run.series, run.cfg
    times = frame_times(run, n_gif)
    deck = np.column_stack([np.interp(times, s['true_t'], s['true'][:, i]) for i in range(6)])
    pad = np.column_stack([np.interp(times, s['plat_t'], s['plat'][:, i]) for i in range(6)])
    images: list[np.ndarray] = []
    used: list[float] = []
    skipped = 0
    with SimWorld(dataclasses.replace(cfg.world, gui=False), cfg.geometry) as world:
        for k, t in enumerate(times):
            q = platform_pose_in_deck(deck[k], pad[k])
            try:
                world.reset(deck[k, [2, 3, 4]], q)
            except WorldError:
                skipped += 1
                continue
            img = Image.fromarray(world.render(*size))
            draw = ImageDraw.Draw(img)
            draw.text(
                (6, 4),
                f't = {t:6.2f} s   deck heave {deck[k, 2]:+.2f} m  roll {deck[k, 3] * DEG:+.1f}°  '
                f'pitch {deck[k, 4] * DEG:+.1f}°',
                fill=(0, 0, 0),
            )
            draw.text(
                (6, 16),
                f'pad heave {pad[k, 2] - cfg.controller.pad_height_m:+.3f} m  '
                f'roll {pad[k, 3] * DEG:+.2f}°  pitch {pad[k, 4] * DEG:+.2f}°',
                fill=(0, 0, 0),
            )
            images.append(np.asarray(img))
            used.append(float(t))
    out: dict[str, Any] = {'frame_times_s': np.array(used), 'skipped_frames': skipped, 'files': []}
    if not images:
        return out
    dt = float(times[1] - times[0]) if len(times) > 1 else 0.1
    gif = out_dir / 'motion.gif'
    pil = [Image.fromarray(im) for im in images]
    pil[0].save(
        gif, save_all=True, append_images=pil[1:], duration=max(20, int(round(dt * 1000))), loop=0
    )
    pick = np.unique(np.linspace(0, len(images) - 1, min(n_sheet, len(images))).round().astype(int))
    fig, ax = _figure(1, len(pick), size=(3.2 * len(pick), 2.9))
    for j, k in enumerate(pick):
        ax[0, j].imshow(images[k])
        ax[0, j].set_title(f't = {used[k]:.2f} s', fontsize=9)
        ax[0, j].axis('off')
    fig.suptitle('Platform re-posed from the bag (TinyRenderer); the camera follows the pad')
    _save(fig, out_dir / 'frames.png')
    out['files'] = ['frames.png', 'motion.gif']
    out['sheet_times_s'] = np.array([used[k] for k in pick])
    return out


# ---------------------------------------------------------------------------------------- HTML
def _fmt(v: Any, digits: int = 4) -> str:
    if isinstance(v, bool) or v is None:
        return html.escape(str(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return 'nan' if not math.isfinite(float(v)) else f'{float(v):.{digits}g}'
    return html.escape(str(v))


def _table(rows: list[list[Any]], header: list[str] | None = None) -> str:
    out = ['<table>']
    if header:
        out.append('<tr>' + ''.join(f'<th>{html.escape(h)}</th>' for h in header) + '</tr>')
    for r in rows:
        out.append('<tr>' + ''.join(f'<td>{_fmt(c)}</td>' for c in r) + '</tr>')
    out.append('</table>')
    return '\n'.join(out)


def _kv(mapping: Mapping[str, Any]) -> str:
    return _table([[k, v] for k, v in mapping.items()])


_CSS = """body{font-family:system-ui,sans-serif;max-width:1250px;margin:1em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:.5em 0 1em}td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}
th{background:#f0f0f0}td:first-child{text-align:left}img{max-width:100%;border:1px solid #ddd}
figure{margin:1em 0}figcaption{font-size:.9em;color:#555}.note{color:#a40;font-size:.9em}"""


def _metrics_rows(m: Mapping[str, Any]) -> list[list[Any]]:
    rows = []
    for name, _i, _s, unit in _DOFS:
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


def _page(title: str, sections: list[str]) -> str:
    return (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
        f'<style>{_CSS}</style></head><body>\n<h1>{html.escape(title)}</h1>\n'
        + '\n'.join(sections)
        + '\n</body></html>\n'
    )


def _fig_html(name: str, caption: str, text: str = '') -> str:
    return (
        f'<figure><img src="{name}" alt="{html.escape(caption)}"><figcaption>{html.escape(caption)}'
        f'{(" " + text) if text else ""}</figcaption></figure>'
    )


# ------------------------------------------------------------------------------------- report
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
    """Write ``run_dir/report/`` (see module doc) and return the path of ``index.html``.

    Args:
        run_dir: a run directory (config.yaml + bag; metrics.json optional).
        frames: render the TinyRenderer frames and GIF (needs pybullet; ~1 s).
        limits: landing limits (default: the config's ``landing`` section if any, else
            :class:`LandingLimits` defaults).
        use_cache: read ``series.npz`` if present (else decode the bag and rewrite the cache).

    A section whose analysis fails is replaced by its error on the page and in
    ``summary.json['errors']`` (the rest of the report is still written).
    """
    from wave_bringup.metrics import compute_metrics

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
    page.write_text(_html(run, summary, results, figs, metrics))
    return page


def _html(
    run: RunData,
    summary: Mapping[str, Any],
    results: Mapping[str, Any],
    figs: Mapping[str, str],
    metrics: Mapping[str, Any] | None,
) -> str:
    from wave_sim.sea import resolved_hs_tp

    cfg = run.cfg
    hs, tp = resolved_hs_tp(cfg.sea)
    sec: list[str] = []
    bag = next(iter(sorted(run.run_dir.glob('*.mcap'))), None)
    sec.append(
        '<p>Everything on this page is computed from the run\'s bag'
        + (f' (<a href="../{html.escape(bag.name)}">{html.escape(bag.name)}</a>)' if bag else '')
        + ' and its resolved <a href="../config.yaml">config.yaml</a>; numbers in '
        '<a href="summary.json">summary.json</a>, plotted arrays in <a href="figures.npz">figures.npz</a>.</p>'
    )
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
    sec.append('<h2>Run</h2>' + _kv(run_rows))
    for note in summary['notes']:
        sec.append(f'<p class="note">{html.escape(note)}</p>')
    if summary['errors']:
        sec.append(
            '<p class="note">sections that failed: '
            + '; '.join(f'{html.escape(k)}: {html.escape(v)}' for k, v in summary['errors'].items())
            + '</p>'
        )
    if metrics:
        sec.append(
            '<h2>Metrics (after the warm-up)</h2>'
            + _table(
                _metrics_rows(metrics),
                [
                    'DOF',
                    'deck RMS',
                    'platform RMS',
                    'reduction [%]',
                    'pred. RMSE at τ',
                    'pred. NRMSE at τ',
                    'unit',
                ],
            )
        )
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
        lim = land['limits']
        rows = [
            [name]
            + [
                land[name][k]
                for k in (
                    'inside_pct',
                    'roll_pct',
                    'pitch_pct',
                    'heave_rate_pct',
                    'n_windows',
                    'longest_s',
                    'mean_window_s',
                )
            ]
            for name in ('deck', 'pad')
            if land.get(name)
        ]
        sec.append(
            '<h2>Landing window</h2><p>Fraction of time (after the warm-up) inside roll ≤ '
            f'{lim["roll_deg"]:g}°, pitch ≤ {lim["pitch_deg"]:g}°, |heave velocity| ≤ '
            f'{lim["heave_rate_mps"]:g} m/s, in windows of at least {lim["min_quiescent_s"]:g} s '
            f'({html.escape(land["source"])}). Heave velocity by central differences of the recorded '
            'pose.</p>'
            + _table(
                rows,
                [
                    'surface',
                    'inside all [%]',
                    'roll ok [%]',
                    'pitch ok [%]',
                    '|ż| ok [%]',
                    'windows',
                    'longest [s]',
                    'mean window [s]',
                ],
            )
        )
    texts: dict[str, str] = {}
    sp = results.get('fig07')
    if sp and 'hs_target_m' in sp:
        texts['fig07_spectrum.png'] = (
            f"Target Hs {sp['hs_target_m']:.3f} m vs realised 4·std(η) "
            f"{sp['hs_realised_m']:.3f} m. The elevation is recorded at the moving "
            'ship, so the sea is realised at the encounter frequency ω_e. Welch: '
            f"{sp['welch_segments']} Hann segments of {sp['welch_segment_s']:.1f} s, "
            f"relative scatter ≈ 1/√{sp['welch_segments']} = "
            f"{100 / math.sqrt(sp['welch_segments']):.0f} % per frequency bin."
            + (
                ' Short-crested sea: the encounter map uses the mean direction.'
                if cfg.sea.spreading_s > 0
                else ''
            )
        )
    fa = results.get('fig08')
    if fa:
        d = fa['dofs']['heave']
        att = ', '.join(
            f'{k.replace("_hz", " Hz")}: {v:.1f} dB' for k, v in d['attenuation_db'].items()
        )
        texts['fig08_hinf_filter.png'] = (
            f"Heave error vs truth: raw {d['raw_error_rms_m'] * 100:.2f} cm RMS, "
            f"filtered {d['filtered_error_rms_m'] * 100:.2f} cm RMS; attenuation at the "
            f'interference tones {att}. The error against the truth also '
            "contains the filter's gain and phase error in the wave band and "
            'its start-up transient.'
        )
    st = results.get('fig10')
    if st:
        texts['fig10_step.png'] = (
            f"Deck 10-90 % rise {st['deck_rise_time_s']:.2f} s; pad peak deviation "
            f"{st['pad_peak_deviation_m'] * 100:.1f} cm at +{st['pad_peak_time_s']:.2f} s "
            f"({st['peak_reduction_pct']:.1f} % less than the step), settles within "
            f"±{st['band_m'] * 100:.1f} cm after {st['pad_settling_time_s']:.2f} s."
        )
    sec.append('<h2>Figures</h2>')
    for name, caption in FIGURES:
        if name in figs:
            sec.append(_fig_html(name, caption, texts.get(name, '')))
    if 'motion.gif' in figs:
        sec.append(
            _fig_html(
                'motion.gif', 'Animated: the platform over the first seconds after the warm-up'
            )
        )
    if results.get('fig07') is None and cfg.run.scenario == 'step':
        sec.append('<p class="note">Fig. 7 omitted: the step scenario has no sea.</p>')
    if results.get('fig10') is None and cfg.run.scenario == 'sea':
        sec.append(
            '<p class="note">Fig. 10 is drawn for step runs: <code>wavecomp run --scenario step</code>.</p>'
        )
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
        sec.append(
            '<h3>Legs</h3>'
            + _table(
                rows,
                [
                    'leg',
                    'min length [m]',
                    'max length [m]',
                    'max |speed| [m/s]',
                    'max |force| [kN]',
                    'at stroke end [%]',
                    'at speed limit [%]',
                ],
            )
        )
    fr = summary.get('frames')
    if fr and fr.get('skipped_frames'):
        sec.append(
            f'<p class="note">{fr["skipped_frames"]} frame(s) skipped: pose outside the rig\'s range.</p>'
        )
    return _page(f'wavecomp report: {run.run_id}', sec)


# ------------------------------------------------------------------------------------------ CLI
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='wavecomp report',
        description='Render RUN_DIR/report/index.html and its figures (the paper\'s Figs. 7, 8, 10-13, '
        'prediction, legs, landing window, platform frames) from the run\'s bag.',
    )
    p.add_argument(
        'run_dir',
        type=Path,
        metavar='RUN_DIR',
        help='run directory (config.yaml + <run_id>_0.mcap)',
    )
    p.add_argument('--no-frames', action='store_true', help='skip the TinyRenderer frames and GIF')
    p.add_argument(
        '--from-bag', action='store_true', help='ignore series.npz and decode the bag again'
    )
    p.add_argument('--roll-limit-deg', type=float, help='landing limit on |roll| (default 2.5)')
    p.add_argument('--pitch-limit-deg', type=float, help='landing limit on |pitch| (default 1.5)')
    p.add_argument(
        '--heave-rate-limit-mps', type=float, help='landing limit on |heave velocity| (default 1.0)'
    )
    p.add_argument(
        '--min-window-s', type=float, help='minimum quiescent window that counts (default 0)'
    )
    return p


def limits_from_args(args: argparse.Namespace, cfg: Any = None) -> LandingLimits:
    """Landing limits from the CLI flags over the config's (or the default) limits."""
    return landing_limits_of(
        cfg,
        roll_deg=args.roll_limit_deg,
        pitch_deg=args.pitch_limit_deg,
        heave_rate_mps=args.heave_rate_limit_mps,
        min_quiescent_s=args.min_window_s,
    )


def report_main(argv: list[str] | None = None) -> int:
    """``wavecomp report RUN_DIR [--no-frames] ...``: 0 = written, 1 = a section failed, 2 = no report."""
    from wavecomp_common.config import ConfigError

    args = build_parser().parse_args(argv)
    try:
        cfg, _resolved, _notes = run_config(args.run_dir)
        limits = limits_from_args(args, cfg)
        page = render_report(
            args.run_dir, frames=not args.no_frames, limits=limits, use_cache=not args.from_bag
        )
    except (ReportError, ConfigError) as exc:
        print(f'wavecomp report: {exc}', file=sys.stderr)
        return 2
    summary = json.loads((page.parent / 'summary.json').read_text())
    print(page)
    return 1 if summary['errors'] else 0


if __name__ == '__main__':
    raise SystemExit(report_main())
