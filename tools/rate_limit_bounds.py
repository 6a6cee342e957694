"""How much of the heave forecast error at τ the wave platform's speed limit causes (issue 13).

Open-loop, on `wavecomp chain-eval`'s record of the graph's chain (deck model → wave platform
limits → sensor → H∞ filter), heave NRMSE at the lead time τ of:

* ``ar_short``: the graph's default predictor, as its node builds it;
* ``latent oracle``: the deck model's own *unlimited* target over the next τ, read through the
  platform's rate limiter (x_n = x_{n-1} + clip(g_n − x_{n-1}, ±v_max·h), wave_sim.wave_platform)
  from the *filtered* current sample: what a predictor that knew the hidden target would reach;
* ``latent AR``: ar_short fed the true unlimited target (+2 mm noise) instead of the clipped deck,
  its forecast read through the rate limiter: what a causal AR would reach if it saw the target;
* ``const. velocity``: ar_short, but ± v_max·τ from the filtered sample while the deck is truly
  speed-limited (the limiter's state is read from the truth, so a bound for a clip detector).

It also prints the share of the squared error carried by the largest 5 % of ar_short's errors
(they sit at the turns of the near-triangle deck). Run with the project's venv:

    .venv/bin/python tools/rate_limit_bounds.py --sea-state 5 --seeds 1-3
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from wave_bringup.chain_eval import build_predictor, chain_record
from wave_bringup.config import load_config
from wave_bringup.graph import lead_time_parts
from wave_bringup.matrix import parse_sea_states, parse_seeds
from wave_sim.ship import DeckMotionModel


def rate_limited(x0: float, goals: np.ndarray, step: float) -> float:
    """The wave platform's limiter from ``x0`` toward each of ``goals`` in turn; the last value."""
    x = x0
    for g in goals.tolist():
        x += min(max(g - x, -step), step)
    return x


def bounds(sea: str, seed: int, duration_s: float, warmup_s: float) -> dict[str, float]:
    run = {'seed': seed, 'duration_s': duration_s, 'warmup_s': warmup_s}
    cfg = load_config(None, {'sea': {'preset': sea}, 'run': run})
    rec = chain_record(cfg)
    parts = lead_time_parts(cfg)
    act = parts['actuator_delay_s'] + parts['actuator_lag_s']
    tau = act + parts['sensor_delay_s'] + rec.filter_delay_s  # (n,) lead time per tick [s]
    h = 1.0 / cfg.world.physics_hz
    vmax = cfg.wave_platform.heave_speed_max_mps
    model = DeckMotionModel(cfg.sea, cfg.ship, seed)
    t, y = rec.t_s, rec.filtered[:, 0]
    n, dt = len(t), float(t[1] - t[0])
    truth = rec.truth_at(t + act)[:, 0]
    valid = (np.arange(n) >= math.ceil(warmup_s / dt)) & (t + act <= t[-1])
    t_eff = t - (tau - act)  # the instant the filtered sample stands for
    v_true = np.interp(t_eff, rec.truth_grid_t, np.gradient(rec.truth_grid[:, 0], rec.truth_grid_t))
    clipped = np.abs(v_true) > vmax - 1e-3
    latent_in = np.asarray(model.motion(t_eff))[:, 0]
    rng = np.random.default_rng(seed)
    fc = {
        k: np.full(n, np.nan) for k in ('ar_short', 'latent oracle', 'latent AR', 'const. velocity')
    }
    p, q = build_predictor(cfg, 'ar_short'), build_predictor(cfg, 'ar_short')
    for k in range(n):
        p.update(float(t[k]), rec.filtered[k])
        fc['ar_short'][k] = p.predict(np.array([tau[k]]))[0, 0]
        lat = rec.filtered[k].copy()
        lat[0] = latent_in[k] + 0.002 * rng.standard_normal()
        q.update(float(t[k]), lat)
        if not valid[k]:
            continue
        th = h * np.arange(1, int(round(tau[k] / h)) + 1)
        goals = np.asarray(model.motion(t_eff[k] + th))[:, 0]
        fc['latent oracle'][k] = rate_limited(float(y[k]), goals, vmax * h)
        fc['latent AR'][k] = rate_limited(float(y[k]), q.predict(th)[:, 0], vmax * h)
        fc['const. velocity'][k] = (
            y[k] + math.copysign(vmax * tau[k], v_true[k]) if clipped[k] else fc['ar_short'][k]
        )
    sd = float(truth[valid].std())
    out = {k: float(np.sqrt(np.mean((f[valid] - truth[valid]) ** 2)) / sd) for k, f in fc.items()}
    e2 = np.sort((fc['ar_short'][valid] - truth[valid]) ** 2)[::-1]
    out['top 5 % share'] = float(e2[: max(1, len(e2) // 20)].sum() / e2.sum())
    out['clipped'] = rec.clip_fraction
    return out


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument('--sea-state', default='5', help='Beaufort number or preset (default 5)')
    ap.add_argument('--seeds', default='1-3', help="e.g. '1-3' (default)")
    ap.add_argument('--duration', type=float, default=80.0, help='sim seconds per run (default 80)')
    ap.add_argument('--warmup', type=float, default=20.0, help='seconds not scored (default 20)')
    a = ap.parse_args()
    (sea,) = parse_sea_states(a.sea_state)
    rows = [bounds(sea, s, a.duration, a.warmup) for s in parse_seeds(a.seeds)]
    print(
        f'{sea}, seeds {a.seeds}, {a.duration:g} s scored after {a.warmup:g} s: heave NRMSE at tau'
    )
    for key in rows[0]:
        vals = [r[key] for r in rows]
        print(f'  {key:<16} ' + ' '.join(f'{v:.3f}' for v in vals) + f'   mean {np.mean(vals):.3f}')


if __name__ == '__main__':
    main()
