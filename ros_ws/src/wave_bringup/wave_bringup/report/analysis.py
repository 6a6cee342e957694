"""The numbers of a run, from its recorded series: numpy and scipy only, no plotting.

Two layers, each quantity computed once:

* the run metrics, the content of ``metrics.json`` (:func:`compute_metrics`, printed at the end
  of a run by :func:`format_table`): motion reduction (:func:`motion_metrics`), prediction error
  (:func:`prediction_metrics`) and leg limits (:func:`leg_metrics`);
* the report's analyses, one per section of the page (:func:`spectrum_analysis` for Fig. 7,
  :func:`filter_analysis` Fig. 8, :func:`step_analysis` Fig. 10, :func:`motion_analysis`
  Figs. 11-13, :func:`prediction_analysis`, :func:`leg_analysis`, :func:`landing_analysis`),
  which return dicts of numbers and arrays and call the metrics' functions for what they share.

All RMS values are taken after ``warmup_s`` (the convergence time). Deck heave RMS is about zero
(the calm-water deck height); platform heave RMS is about the pad set-point
``controller.pad_height_m``; roll and pitch RMS are reported in degrees. Reduction per DOF is
``100 · (1 − rms_platform / rms_deck)``. The prediction error is the error of the deck pose the
controller acted on: the Path pose at the lead time τ, compared with the true deck at
``t + τ − (sensor delay + filter delay)`` (a predictor forecasts its filtered input, which lags
the true deck by those delays).

Units: heave in m, angles in deg in the results (rad in the series), times in s of sim time,
spectra in m²·s/rad over ω in rad/s (Fig. 7) or m²/Hz over f in Hz (Fig. 8).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy.signal import welch

from wave_bringup.landing import (
    LIMITS_SOURCE,
    LandingLimits,
    heave_rate,
    inside_limits,
    quiescent_mask,
    time_weights,
    window_stats,
)
from wave_sim.sea import resolved_hs_tp
from wave_sim.spectra import G, spectrum

from .run import RunData

DEG = 180.0 / math.pi
#: (name, index in the 6-vector pose [x, y, z, roll, pitch, yaw], scale to the unit, unit)
DOFS = (
    ('heave', 2, 1.0, 'm'),
    ('roll', 3, DEG, 'deg'),
    ('pitch', 4, DEG, 'deg'),
)
#: a leg command within this of a stroke end counts as at the limit [m]
STROKE_MARGIN_M = 1e-4


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if np.size(x) else float('nan')


def _pose_at_lead(pred: np.ndarray, dt: float, lead_s: float) -> np.ndarray:
    """Path poses at the lead time ``lead_s``, interpolated between the poses i·dt: shape (n, 6)."""
    idx = lead_s / dt
    i0 = min(int(math.floor(idx)), pred.shape[1] - 1)
    i1 = min(i0 + 1, pred.shape[1] - 1)
    w = idx - i0 if i1 > i0 else 0.0
    return (1 - w) * pred[:, i0, :] + w * pred[:, i1, :]


def _at_stroke_end(pos: np.ndarray, geometry: Any) -> np.ndarray:
    """Leg lengths within :data:`STROKE_MARGIN_M` of either stroke end (same shape, bool)."""
    return (pos <= geometry.leg_min_m + STROKE_MARGIN_M) | (
        pos >= geometry.leg_max_m - STROKE_MARGIN_M
    )


# --------------------------------------------------------------------------------- run metrics
def motion_metrics(
    s: Mapping[str, np.ndarray], warmup_s: float, pad_height_m: float
) -> dict[str, Any]:
    """RMS of deck and platform heave/roll/pitch after warm-up, and the reduction in %."""
    mt = s['true_t'] >= warmup_s
    mp = s['plat_t'] >= warmup_s
    deck = s['true'][mt]
    plat = s['plat'][mp]
    out: dict[str, Any] = {'deck_rms': {}, 'platform_rms': {}, 'reduction_pct': {}}
    for name, i, scale, unit in DOFS:
        ref = pad_height_m if name == 'heave' else 0.0
        d = _rms(deck[:, i]) * scale
        p = _rms(plat[:, i] - ref) * scale
        out['deck_rms'][f'{name}_{unit}'] = d
        out['platform_rms'][f'{name}_{unit}'] = p
        # undefined (NaN) for a deck that does not move in that DOF (e.g. roll in the step scenario:
        # its RMS is ~1e-20 deg of round-off, and the ratio would be -1e19 %); 1e-6 m / deg is far
        # below the motion sensor's noise
        out['reduction_pct'][name] = 100.0 * (1.0 - p / d) if d > 1e-6 else float('nan')
    return out


def prediction_metrics(
    s: Mapping[str, np.ndarray], warmup_s: float, lead_s: float, input_delay_s: float
) -> dict[str, Any]:
    """RMSE / NRMSE of the Path pose at the lead time τ against the true deck (see module doc)."""
    if s['pred'].size == 0 or s['pred_dt'].size == 0:
        return {'lead_time_s': lead_s, 'rmse': {}, 'nrmse': {}}
    at_lead = _pose_at_lead(s['pred'], float(s['pred_dt'][0]), lead_s)
    target_t = s['pred_t'] + lead_s - input_delay_s
    keep = (s['pred_t'] >= warmup_s) & (target_t <= s['true_t'][-1])
    out: dict[str, Any] = {'lead_time_s': lead_s, 'rmse': {}, 'nrmse': {}}
    for name, i, scale, unit in DOFS:
        truth = np.interp(target_t[keep], s['true_t'], s['true'][:, i])
        err = at_lead[keep, i] - truth
        out['rmse'][f'{name}_{unit}'] = _rms(err) * scale
        sd = float(np.std(truth))
        # undefined for a DOF the deck does not move in (a heave-only record: its roll and pitch
        # are exactly 0 and their NRMSE was 1e16), as for the reduction above
        out['nrmse'][name] = _rms(err) / sd if sd * scale > 1e-6 else float('nan')
    return out


def leg_metrics(
    s: Mapping[str, np.ndarray],
    geometry: Any,
    control_dt_s: float,
    sim_stats: Mapping[str, Any] | None = None,
    physics_dt_s: float | None = None,
) -> dict[str, Any]:
    """Leg commands against the limits (counted on every recorded command) and saturation time."""
    pos, t = s['cmd_pos'], s['cmd_t']
    out: dict[str, Any] = {'commands': int(len(t))}
    if len(t) == 0:
        out['commands_out_of_limits'] = 0
        return out
    tol = 1e-9
    stroke = (pos < geometry.leg_min_m - tol) | (pos > geometry.leg_max_m + tol)
    speed = np.zeros_like(stroke)
    accel = np.zeros_like(stroke)
    if len(t) > 1:
        v = np.diff(pos, axis=0) / control_dt_s
        speed[1:] = np.abs(v) > geometry.leg_speed_max_mps * (1 + 1e-9) + tol
        if len(t) > 2:
            a = np.diff(v, axis=0) / control_dt_s
            accel[2:] = np.abs(a) > geometry.leg_accel_max_mps2 * (1 + 1e-6) + 1e-6
    bad = stroke | speed | accel
    out['commands_out_of_limits'] = int(np.any(bad, axis=1).sum())
    out['out_of_limits_by_kind'] = {
        'stroke': int(stroke.any(axis=1).sum()),
        'speed': int(speed.any(axis=1).sum()),
        'accel': int(accel.any(axis=1).sum()),
    }
    at_limit = _at_stroke_end(pos, geometry)
    out['stroke_limit_time_pct'] = 100.0 * float(np.any(at_limit, axis=1).mean())
    if sim_stats and physics_dt_s:
        steps = sum(int(v) for k, v in sim_stats.items() if k.startswith('leg_saturation_'))
        out['actuator_saturation_steps'] = steps
        out['actuator_saturation_time_s'] = steps * physics_dt_s
    return out


def compute_metrics(
    s: Mapping[str, np.ndarray],
    cfg: Any,
    lead_parts: Mapping[str, float],
    sim_stats: Mapping[str, Any] | None = None,
    wall_time_s: float | None = None,
) -> dict[str, Any]:
    """Every metric of a run (the content of metrics.json)."""
    lead = float(sum(lead_parts.values()))
    input_delay = float(
        lead_parts.get('sensor_delay_s', 0.0) + lead_parts.get('filter_delay_s', 0.0)
    )
    m: dict[str, Any] = {
        'predictor': cfg.run.predictor,
        'sea_state': cfg.sea.preset,
        'seed': cfg.run.seed,
        'duration_s': cfg.run.duration_s,
        'warmup_s': cfg.run.warmup_s,
        'mode': cfg.run.mode,
    }
    m.update(motion_metrics(s, cfg.run.warmup_s, cfg.controller.pad_height_m))
    m['prediction'] = prediction_metrics(s, cfg.run.warmup_s, lead, input_delay)
    m['legs'] = leg_metrics(
        s, cfg.geometry, 1.0 / cfg.run.control_rate_hz, sim_stats, 1.0 / cfg.world.physics_hz
    )
    stats = dict(sim_stats or {})
    m['deadline_misses'] = int(stats.get('deadline_misses', 0))
    m['sim_stats'] = stats
    if wall_time_s:
        m['wall_time_s'] = wall_time_s
        m['real_time_factor'] = cfg.run.duration_s / wall_time_s
    return m


def format_table(m: Mapping[str, Any]) -> str:
    """The metrics table printed at the end of a run."""
    rows = [
        f"run: predictor={m['predictor']} sea={m['sea_state']} seed={m['seed']} "
        f"duration={m['duration_s']:g}s (metrics after {m['warmup_s']:g}s) mode={m['mode']}",
        f"{'DOF':<8}{'deck RMS':>14}{'platform RMS':>16}{'reduction':>12}{'pred. RMSE':>14}",
    ]
    for name, _i, _s, unit in DOFS:
        key = f'{name}_{unit}'
        pr = m['prediction']['rmse'].get(key, float('nan'))
        rows.append(
            f"{name:<8}{m['deck_rms'][key]:>10.4f} {unit:<3}{m['platform_rms'][key]:>12.4f} {unit:<3}"
            f"{m['reduction_pct'][name]:>10.1f} %{pr:>10.4f} {unit}"
        )
    legs = m['legs']
    rows.append(
        f"prediction horizon (controller lead time): {m['prediction']['lead_time_s'] * 1e3:.0f} ms"
    )
    rows.append(
        f"leg commands: {legs['commands']}, out of limits: {legs['commands_out_of_limits']}, "
        f"at stroke limit: {legs.get('stroke_limit_time_pct', 0.0):.2f} % of ticks, "
        f"actuator saturation: {legs.get('actuator_saturation_time_s', 0.0):.2f} s"
    )
    rows.append(f"deadline misses: {m['deadline_misses']}")
    if 'wall_time_s' in m:
        rows.append(
            f"wall time: {m['wall_time_s']:.1f} s, real-time factor: {m['real_time_factor']:.1f}x"
        )
    return '\n'.join(rows)


# ---------------------------------------------------------------------------- report analyses
def _welch(x: np.ndarray, fs: float, max_seg_s: float = 80.0) -> tuple[np.ndarray, np.ndarray]:
    """One-sided Welch PSD (Hann, 50 % overlap, mean removed): f [Hz], P [unit²/Hz].

    Segment: the largest power of two ≤ min(n/2, fs·max_seg_s) samples (≥ 4 segments' worth
    of averaging once the record is long), at least 64 samples (or the whole record).
    """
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
    for j, (name, _i, scale, unit) in enumerate(DOFS):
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
    for name, i, scale, unit in DOFS:
        out[f'deck_{name}'] = s['true'][:, i] * scale
        out[f'pad_{name}'] = (s['plat'][:, i] - (ref if name == 'heave' else 0.0)) * scale
        out[f'unit_{name}'] = unit
    return out


def prediction_analysis(run: RunData, window_s: float = 30.0) -> dict[str, Any] | None:
    """Predicted vs true deck motion at the lead time τ, and NRMSE for every Path pose index.

    The pose i of a Path stamped t forecasts the filtered input at t + i·dt, i.e. the true deck
    at t + i·dt − (sensor + filter delay) (as :func:`prediction_metrics`).
    NRMSE_i = RMSE_i / std(truth) after the warm-up. The reference "hold" curve is the error of
    holding the latest (delay-free) true value: x(t − d) used for x(t + i·dt − d).
    """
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
    for name, i, _scale, _unit in DOFS:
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
    at = _pose_at_lead(s['pred'], dt, run.lead_s)
    t_for = tp + run.lead_s - d  # the true-deck time each forecast is for
    sel = (tp >= cfg.run.warmup_s) & (t_for <= s['true_t'][-1])
    if not np.any(sel):
        sel = t_for <= s['true_t'][-1]
    t0 = float(t_for[sel][0]) if np.any(sel) else float(t_for[0])
    win = sel & (t_for <= t0 + window_s)
    out['t_for'] = t_for[win]
    for name, i, scale, _unit in DOFS:
        out[f'pred_{name}'] = at[win, i] * scale
        out[f'true_{name}'] = np.interp(t_for[win], s['true_t'], s['true'][:, i]) * scale
    return out


def leg_analysis(run: RunData) -> dict[str, Any] | None:
    """Leg lengths, speeds and forces (measured), commands, and time at the limits per leg."""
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
    if s['cmd_t'].size:
        pos = s['cmd_pos']
        out['stroke_limit_pct'] = 100.0 * np.mean(_at_stroke_end(pos, g), axis=0)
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
