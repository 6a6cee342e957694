"""Open-loop chain evaluation: the deck as the graph's predictor sees it, without ROS.

``wavecomp chain-eval`` runs the measurement chain of one experiment config in one process, with
the simulator's and the chain's own classes, and scores the forecast the controller would sample:

    DeckMotionModel (sea, ship, seed) --> wave platform (WavePlatformReference at the physics
    rate, its stroke and speed limits) --> MotionSensor (delay applied exactly, white noise,
    interference lines, seed + 1 as wave_sim seeds it) --> H-infinity filter bank (the run's
    design, adaptive omega0, delay changes) --> predictor (+ forecast fusion) at the control rate

At tick t_k the forecast at the lead time tau_k (actuator delay + lag + sensor delay + the filter
delay in force, :func:`wave_bringup.graph.lead_time_parts`) is compared with the true deck at
t_k + actuator delay + lag, the instant the legs act on it (interpolated on the physics grid).
The true deck is the wave platform's reference; in the simulator the PyBullet deck follows it
kinematically. Per channel it prints NRMSE = RMS(error) / std(truth) over the scored window and
the forecast's jitter (RMS of its second difference over the truth's): closed loop, heave
reduction is about 1 - NRMSE less what the legs' own limits take. A run of 140 s takes seconds
instead of the graph's minutes, so filters and predictors can be compared over many seeds.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np
from tqdm import tqdm

from hinf_filter.design import filter_delay_s
from hinf_filter.filter import HinfFilterBank
from wave_bringup.cli import _parse_set
from wave_bringup.config import ExperimentConfig, _merge, load_config
from wave_bringup.graph import (
    band_limits,
    filter_design,
    lead_time_parts,
    predictor_params,
    predictor_sections,
    skill_horizon,
)
from wave_bringup.matrix import CompareError, parse_predictors, parse_sea_states, parse_seeds
from wave_predictor.registry import (
    PredictorNodeConfig,
    PredictorSettings,
    node_predictor,
)
from wave_sim.sensor import MotionSensor
from wave_sim.ship import DeckMotionModel
from wave_sim.wave_platform import HeaveStep, WavePlatformReference
from wavecomp_common.config import ConfigError, flatten_fields
from wavecomp_common.filter_delay import scheduled_delay_s


@dataclass(frozen=True)
class ChainRecord:
    """One run of the measurement chain at the control rate.

    Attributes:
        t_s: tick times (n,) [s].
        truth: true deck at the ticks (n, 3) [m, rad, rad].
        measured: sensor readings (n, 3).
        filtered: filter output (n, 3) (= measured with the filter bypassed).
        filter_delay_s: filter delay in force per tick, mean over the channels (n,) [s] (what
            the controller's lead time uses, wavecomp_common.filter_delay).
        truth_grid_t, truth_grid: the true deck on the physics grid (N,), (N, 3).
        clip_fraction: fraction of physics steps at which the wave platform limited heave speed.
    """

    t_s: np.ndarray
    truth: np.ndarray
    measured: np.ndarray
    filtered: np.ndarray
    filter_delay_s: np.ndarray
    truth_grid_t: np.ndarray
    truth_grid: np.ndarray
    clip_fraction: float

    def truth_at(self, t_s: np.ndarray) -> np.ndarray:
        """True deck at times ``t_s`` (k,) -> (k, 3), linear on the physics grid (held at the ends)."""
        return np.column_stack(
            [np.interp(t_s, self.truth_grid_t, self.truth_grid[:, j]) for j in range(3)]
        )


def chain_record(cfg: ExperimentConfig) -> ChainRecord:
    """Simulate deck, wave platform, sensor and filter for ``cfg`` (its duration, seed, sea)."""
    dt = 1.0 / cfg.run.control_rate_hz
    h = 1.0 / cfg.world.physics_hz
    per_tick = int(round(dt / h))
    n_ticks = int(math.floor(cfg.run.duration_s / dt + 1e-9)) + 1
    tg = np.arange((n_ticks - 1) * per_tick + 1) * h
    if cfg.run.scenario == 'step':
        target = HeaveStep(cfg.run.step_height_m, cfg.run.step_time_s).motion(tg)
    else:
        target = np.asarray(DeckMotionModel(cfg.sea, cfg.ship, cfg.run.seed).motion(tg))
    ref = WavePlatformReference(cfg.wave_platform, h)
    ref.reset(target[0])
    start = ref.hrp
    grid, _ = ref.run(target[1:])
    grid = np.vstack([start[None, :], grid])
    clip = ref.counts['heave_speed'] / max(1, len(tg) - 1)

    sensor = MotionSensor(cfg.sensor, dt, cfg.run.seed + 1, truth_dt_s=h)
    t = np.arange(n_ticks) * dt
    truth = grid[::per_tick]
    measured = np.empty((n_ticks, 3))
    for k in range(n_ticks):
        base = k * per_tick
        for i in range(1, per_tick) if k else ():
            ti = (base - per_tick + i) * h
            if sensor.wants(ti):
                sensor.record(ti, grid[base - per_tick + i])
        measured[k] = sensor.measure(t[k], truth[k])

    if cfg.filter.bypass:
        return ChainRecord(t, truth, measured, measured.copy(), np.zeros(n_ticks), tg, grid, clip)
    design = filter_design(cfg)
    bank = HinfFilterBank(design, gap_reset_s=cfg.filter.gap_reset_s)
    filtered = np.empty_like(measured)
    for k in range(n_ticks):
        filtered[k] = bank.update(t[k], measured[k])
    base_delay = float(filter_delay_s(design))
    events: dict[int, list[Any]] = {}
    for ev in bank.delay_events:
        events.setdefault(ev.channel, []).append(ev)
    if events:
        fd = np.array(
            [
                sum(scheduled_delay_s(base_delay, events.get(c, ()), tk) for c in range(3)) / 3.0
                for tk in t
            ]
        )
    else:
        fd = np.full(n_ticks, base_delay)
    return ChainRecord(t, truth, measured, filtered, fd, tg, grid, clip)


def build_predictor(cfg: ExperimentConfig, name: str) -> Any:
    """The predictor ``name`` as its node builds it, from the parameters the graph gives the node
    (:func:`wave_bringup.graph.node_specs`: its section, band limits, skill horizon, the oracle's
    input delay) through :func:`wave_predictor.registry.node_predictor`."""
    run_cfg = replace(cfg, run=replace(cfg.run, predictor=name))
    section = getattr(cfg.predictor, name)
    given = {**predictor_params(run_cfg), **band_limits(run_cfg), **skill_horizon(run_cfg)}
    own = {f.name for f in fields(section)}
    config = replace(section, **{k: v for k, v in given.items() if k in own})
    settings = PredictorNodeConfig(
        **flatten_fields(cfg.predictor, PredictorSettings),
        sample_dt_s=1.0 / cfg.run.control_rate_hz,
    )
    extra = predictor_sections(run_cfg)  # the oracle: what it mirrors of the simulator
    return node_predictor(name, settings, config, **extra)[0]


@dataclass(frozen=True)
class ChainScore:
    """Scores of one predictor on one chain record (per channel heave, roll, pitch)."""

    predictor: str
    nrmse: tuple[float, float, float]
    jitter: tuple[float, float, float]
    n_scored: int
    tau_s: float


def score(cfg: ExperimentConfig, rec: ChainRecord, name: str) -> ChainScore:
    """Feed ``rec.filtered`` to predictor ``name`` and score its forecast at the lead time.

    Every predictor, the oracle too, is asked at tau_k; the oracle reads the deck model itself and
    takes its input delay (sensor + the initial filter delay) off the horizon, as in the graph.
    """
    parts = lead_time_parts(cfg)
    act = parts['actuator_delay_s'] + parts['actuator_lag_s']
    fixed = act + parts['sensor_delay_s']
    p = build_predictor(cfg, name)
    n = len(rec.t_s)
    fc = np.full((n, 3), np.nan)
    for k in range(n):
        p.update(float(rec.t_s[k]), rec.filtered[k])
        tau = fixed + float(rec.filter_delay_s[k])
        fc[k] = p.predict(np.array([tau]))[0]
    t_target = rec.t_s + act
    truth = rec.truth_at(t_target)
    k0 = int(math.ceil(cfg.run.warmup_s * cfg.run.control_rate_hz))
    valid = np.arange(n) >= k0
    valid &= t_target <= rec.t_s[-1]
    err = fc[valid] - truth[valid]
    std = truth[valid].std(axis=0)
    nrmse = np.sqrt(np.mean(err**2, axis=0)) / np.where(std > 0, std, np.nan)
    d2f = np.diff(fc[valid], 2, axis=0)
    d2t = np.diff(truth[valid], 2, axis=0)
    jitter = np.sqrt(np.mean(d2f**2, axis=0)) / np.sqrt(np.mean(d2t**2, axis=0))
    return ChainScore(
        name,
        tuple(float(x) for x in nrmse),
        tuple(float(x) for x in jitter),
        int(valid.sum()),
        float(fixed + rec.filter_delay_s.mean()),
    )


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='wavecomp chain-eval',
        description=__doc__.split('\n\n')[0]
        + '\n\nScores each predictor at the controller lead time on the deck as the graph sees it '
        '(wave platform limits, sensor noise and lines, the H-infinity filter), one process, no '
        'ROS; prints NRMSE and forecast jitter per sea state, mean ± std over the seeds.',
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument('--config', help='experiment YAML (default: the package defaults)')
    p.add_argument(
        '--predictors',
        default='ar_short,fft_kalman',
        help='comma list (default ar_short,fft_kalman)',
    )
    p.add_argument('--sea-states', default='4', help='Beaufort numbers or presets (default 4)')
    p.add_argument('--seeds', default='1-3', help="e.g. '1-5' or '1,3' (default 1-3)")
    p.add_argument(
        '--duration', type=float, default=140.0, help='sim seconds per run (default 140)'
    )
    p.add_argument('--warmup', type=float, default=20.0, help='seconds not scored (default 20)')
    p.add_argument(
        '--set',
        action='append',
        default=[],
        metavar='KEY=VALUE',
        help='config override, as for wavecomp run (repeatable), e.g. filter.bypass=true',
    )
    return p


def evaluate_matrix(
    base: dict[str, Any],
    predictors: Sequence[str],
    seas: Sequence[str],
    seeds: Sequence[int],
    config: str | None = None,
    progress: bool = False,
) -> dict[tuple[str, str], list[ChainScore]]:
    """Every predictor on every (sea, seed) record; the record is built once per (sea, seed).

    ``base`` is a nested override mapping (``--set``); the sea preset and seed go on top of it.
    """
    out: dict[tuple[str, str], list[ChainScore]] = {}
    bar = tqdm(
        total=len(seas) * len(seeds) * len(predictors),
        desc='chain-eval',
        unit='run',
        file=sys.stderr,
        disable=not progress,
    )
    with bar:
        for sea in seas:
            for seed in seeds:
                cfg = load_config(
                    config, _merge(base, {'sea': {'preset': sea}, 'run': {'seed': seed}})
                )
                rec = chain_record(cfg)
                for name in predictors:
                    bar.set_postfix_str(f'{sea} seed {seed} {name}')
                    out.setdefault((sea, name), []).append(score(cfg, rec, name))
                    bar.update()
    return out


def _pm(values: Sequence[float]) -> str:
    a = np.asarray(values, dtype=float)
    if a.size < 2:
        return f'{a.mean():.3f}'
    return f'{a.mean():.3f} ± {a.std(ddof=1):.3f}'


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        predictors = parse_predictors(args.predictors)
        seas = parse_sea_states(args.sea_states)
        seeds = parse_seeds(args.seeds)
        base = _parse_set(args.set)
        base = _merge(base, {'run': {'duration_s': args.duration, 'warmup_s': args.warmup}})
        load_config(args.config, base)  # validate once before any run
    except (CompareError, ConfigError, ValueError) as exc:
        print(f'wavecomp chain-eval: {exc}', file=sys.stderr)
        return 2
    res = evaluate_matrix(base, predictors, seas, seeds, args.config, progress=sys.stderr.isatty())
    print(
        f'chain-eval: seeds {",".join(map(str, seeds))}, {args.duration:g} s, '
        f'scored after {args.warmup:g} s; NRMSE at tau (mean ± std over seeds)'
    )
    print(
        f'{"sea":<12} {"predictor":<12} {"heave":>15} {"roll":>15} {"pitch":>15} {"jitter h/r/p":>18}'
    )
    for (sea, name), scores in res.items():
        cols = [_pm([s.nrmse[j] for s in scores]) for j in range(3)]
        jit = '/'.join(f'{np.mean([s.jitter[j] for s in scores]):.2f}' for j in range(3))
        print(f'{sea:<12} {name:<12} {cols[0]:>15} {cols[1]:>15} {cols[2]:>15} {jit:>18}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
