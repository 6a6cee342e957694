"""Run metrics from the recorded series: motion reduction, prediction error, leg limits.

All RMS values are taken after ``warmup_s`` (the convergence time). Deck heave RMS is about zero
(the calm-water deck height); platform heave RMS is about the pad set-point
``controller.pad_height_m``; roll and pitch RMS are reported in degrees. Reduction per DOF is
``100 · (1 − rms_platform / rms_deck)``. The prediction error is the error of the deck pose the
controller acted on: the Path pose at the lead time τ, compared with the true deck at
``t + τ − (sensor delay + filter delay)`` (a predictor forecasts its filtered input, which lags
the true deck by those delays).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

DOFS = (
    ('heave', 2, 1.0, 'm'),
    ('roll', 3, 180.0 / math.pi, 'deg'),
    ('pitch', 4, 180.0 / math.pi, 'deg'),
)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else float('nan')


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
    dt = float(s['pred_dt'][0])
    idx = lead_s / dt
    i0 = min(int(math.floor(idx)), s['pred'].shape[1] - 1)
    i1 = min(i0 + 1, s['pred'].shape[1] - 1)
    w = idx - i0 if i1 > i0 else 0.0
    at_lead = (1 - w) * s['pred'][:, i0, :] + w * s['pred'][:, i1, :]
    target_t = s['pred_t'] + lead_s - input_delay_s
    keep = (s['pred_t'] >= warmup_s) & (target_t <= s['true_t'][-1])
    out: dict[str, Any] = {'lead_time_s': lead_s, 'rmse': {}, 'nrmse': {}}
    for name, i, scale, unit in DOFS:
        truth = np.interp(target_t[keep], s['true_t'], s['true'][:, i])
        err = at_lead[keep, i] - truth
        out['rmse'][f'{name}_{unit}'] = _rms(err) * scale
        sd = float(np.std(truth))
        out['nrmse'][name] = _rms(err) / sd if sd > 0 else float('nan')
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
    margin = 1e-4
    at_limit = (pos <= geometry.leg_min_m + margin) | (pos >= geometry.leg_max_m - margin)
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
