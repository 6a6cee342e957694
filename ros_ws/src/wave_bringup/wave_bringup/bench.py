"""``wavecomp bench``: real-time factor of the lockstep graph, realtime latency, CPU per node.

Measures, on the default configuration (the main job's: Beaufort 4, the default predictor, the
filter in the loop, 50 Hz control, 250 Hz physics), back to back:

* physics alone (wave_sim.bench_physics's driven scenario: the PyBullet world stepped as the
  co-simulation steps it), the ceiling of any graph; the graph's real-time factor is also given as
  a ratio to it (issue 14's measure: ratio ≥ 0.13 is 6x here, ≥ 0.2 the 10x goal);
* multi-process lockstep with the recorder, and without it (recorder overhead), on each executor
  of ``--executors`` (``run.executor``: rclpy's SingleThreadedExecutor, the EventsExecutor);
* the same graph in-process (one Context, one SingleThreadedExecutor);
* realtime mode: sensor-stamp → command-received latency percentiles and deadline misses;
* per-node CPU per tick [ms] and peak RSS of the multi-process runs with the recorder.

Prints a table and writes the figures to ``--json`` (default bench.json). Timings depend on the
machine and on anything else it runs: measure on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import tempfile
from pathlib import Path
from typing import Any

from wave_bringup.config import ExperimentConfig, load_config
from wave_bringup.graph import InProcessGraph
from wavecomp_common.domain import lease_domain
from wavecomp_common.spin import EXECUTORS


def _with_run(cfg: ExperimentConfig, **changes: Any) -> ExperimentConfig:
    return dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, **changes))


def bench_physics(cfg: ExperimentConfig, repeats: int = 3) -> dict[str, Any]:
    """Physics alone for ``cfg.run.duration_s`` of sim: best wall and CPU real-time factor."""
    from stewart_controller.geometry import StewartGeometry  # lazy: pybullet for this part only
    from wave_sim.bench_physics import bench_driven, best_of  # lazy: pybullet (as above)
    from wave_sim.world import SimWorld  # lazy: pybullet (as above)

    steps = max(1, int(round(cfg.run.duration_s * cfg.world.physics_hz)))
    with SimWorld(cfg.world, StewartGeometry()) as world:
        wall, cpu, sim = best_of(world, bench_driven, steps, max(1, repeats))
    return {'wall_time_s': wall, 'real_time_factor': sim / wall, 'cpu_real_time_factor': sim / cpu}


def bench_multiprocess(
    cfg: ExperimentConfig, out: Path, record: bool, executor: str = 'single'
) -> dict[str, Any]:
    from wave_bringup.experiment import run_experiment  # lazy: keeps the CLI's startup fast

    c = _with_run(cfg, record=record, report=False, executor=executor)
    run_id = f'bench_mp_{executor}_{"rec" if record else "norec"}'
    m = run_experiment(c, out, run_id=run_id, progress=False, quiet=True)
    if m.get('exit_code') != 0:
        msg = f'multi-process bench run failed: {m.get("fault")}'
        raise RuntimeError(msg)
    ticks = max(1, int((m.get('sim_stats') or {}).get('ticks') or 0))
    usage = m.get('process_usage', {})
    return {
        'wall_time_s': m['wall_time_s'],
        'real_time_factor': c.run.duration_s / m['wall_time_s'],
        'deadline_misses': int((m.get('sim_stats') or {}).get('deadline_misses', 0)),
        'latency_p50_ms': (m.get('sim_stats') or {}).get('latency_p50_ms'),
        'ticks': ticks,
        'process_usage': usage,
        # CPU of the whole process life (start-up included) over the ticks: an upper bound
        'cpu_ms_per_tick': {r: 1e3 * float(u['cpu_s']) / ticks for r, u in usage.items()},
    }


def bench_inprocess(cfg: ExperimentConfig, out: Path) -> dict[str, Any]:
    c = _with_run(cfg, record=False, report=False)
    with lease_domain() as lease, InProcessGraph(c, lease.domain_id, run_dir=out) as g:
        wall = g.run()
        stats = g.nodes['wave_sim'].stats()
    return {
        'wall_time_s': wall,
        'real_time_factor': c.run.duration_s / wall,
        'deadline_misses': int(stats['deadline_misses']),
    }


def bench_realtime(cfg: ExperimentConfig, out: Path) -> dict[str, Any]:
    from wave_bringup.experiment import run_experiment  # lazy: keeps the CLI's startup fast

    c = _with_run(cfg, mode='realtime', record=False, report=False)
    m = run_experiment(c, out, run_id='bench_realtime', progress=False, quiet=True)
    st = m.get('sim_stats') or {}
    return {
        k: st.get(k)
        for k in ('latency_p50_ms', 'latency_p99_ms', 'latency_max_ms', 'deadline_misses', 'ticks')
    }


def add_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The options of ``wavecomp bench`` (and ``python -m wave_bringup.bench``)."""
    p.add_argument('--duration', type=float, default=30.0, help='sim time per measurement [s]')
    p.add_argument('--json', type=Path, default=Path('bench.json'), help='write the figures here')
    p.add_argument(
        '--executors',
        default=','.join(EXECUTORS),
        help='executors of the multi-process runs, comma-separated (default %(default)s)',
    )
    p.add_argument('--skip-physics', action='store_true')
    p.add_argument('--skip-multiprocess', action='store_true')
    p.add_argument('--skip-inprocess', action='store_true')
    p.add_argument('--skip-realtime', action='store_true')
    return p


def main(args: argparse.Namespace | None = None) -> int:
    if args is None:
        parser = argparse.ArgumentParser(
            prog='python -m wave_bringup.bench',
            description='Real-time factor of the graph (multi-process and in-process).',
        )
        args = add_arguments(parser).parse_args(sys.argv[1:])
    cfg = _with_run(load_config(), duration_s=args.duration, warmup_s=min(20.0, args.duration / 2))
    executors = [e.strip() for e in args.executors.split(',') if e.strip()]
    bad = [e for e in executors if e not in EXECUTORS]
    if bad or not executors:
        print(
            f'wavecomp bench: error: --executors: {", ".join(bad) or "(none)"} not allowed; '
            f'allowed {", ".join(EXECUTORS)}',
            file=sys.stderr,
        )
        return 2
    res: dict[str, Any] = {
        'duration_s': args.duration,
        'control_rate_hz': cfg.run.control_rate_hz,
        'physics_hz': cfg.world.physics_hz,
        'predictor': cfg.run.predictor,
        'filter_bypass': cfg.filter.bypass,
    }
    with tempfile.TemporaryDirectory(prefix='wavecomp_bench_') as tmp:
        out = Path(tmp)
        if not args.skip_physics:
            print('bench: physics alone ...', file=sys.stderr, flush=True)
            res['physics'] = bench_physics(cfg)
        if not args.skip_multiprocess:
            res['multiprocess'] = {}
            for ex in executors:
                print(f'bench: multi-process lockstep ({ex}) + recorder ...', file=sys.stderr)
                rec = bench_multiprocess(cfg, out, record=True, executor=ex)
                print(f'bench: multi-process lockstep ({ex}), no recorder ...', file=sys.stderr)
                norec = bench_multiprocess(cfg, out, record=False, executor=ex)
                res['multiprocess'][ex] = {'recorded': rec, 'unrecorded': norec}
        if not args.skip_inprocess:
            print('bench: in-process lockstep ...', file=sys.stderr, flush=True)
            res['inprocess'] = bench_inprocess(cfg, out)
        if not args.skip_realtime:
            print('bench: realtime mode ...', file=sys.stderr, flush=True)
            res['realtime'] = bench_realtime(cfg, out)
    print(format_bench(res))
    args.json.write_text(json.dumps(res, indent=2, default=float))
    print(f'bench: figures written to {args.json}', file=sys.stderr)
    return 0


def format_bench(res: dict[str, Any]) -> str:
    """The table ``wavecomp bench`` prints (``res`` as written to its JSON)."""
    rows = [
        f"bench: {res['duration_s']:g} s sim, {res['control_rate_hz']:g} Hz control, "
        f"{res['physics_hz']:g} Hz physics, predictor {res['predictor']}"
        + ('' if res.get('filter_bypass', True) else ', filter in the loop'),
        f"{'graph':<44}{'wall [s]':>10}{'RTF':>8}{'/physics':>10}{'misses':>8}",
    ]
    phys = (res.get('physics') or {}).get('real_time_factor')

    def row(label: str, r: dict[str, Any], misses: bool = True) -> str:
        ratio = f"{r['real_time_factor'] / phys:>10.3f}" if phys else f"{'-':>10}"
        m = f"{r['deadline_misses']:>8d}" if misses else f"{'-':>8}"
        return f"{label:<44}{r['wall_time_s']:>10.2f}{r['real_time_factor']:>7.1f}x{ratio}{m}"

    if res.get('physics'):
        rows.append(row('physics alone (wave_sim.bench_physics, driven)', res['physics'], False))
    for ex, pair in (res.get('multiprocess') or {}).items():
        rows.append(row(f'multi-process lockstep + recorder [{ex}]', pair['recorded']))
        rows.append(row(f'multi-process lockstep, no recorder [{ex}]', pair['unrecorded']))
    if res.get('inprocess'):
        rows.append(row('in-process lockstep (1 executor)', res['inprocess']))
    for ex, pair in (res.get('multiprocess') or {}).items():
        a, b = pair['recorded'], pair['unrecorded']
        rows.append(
            f'recorder overhead [{ex}]: {100.0 * (a["wall_time_s"] / b["wall_time_s"] - 1.0):+.1f} % '
            'wall time'
        )
    rt = res.get('realtime')
    if rt:
        rows.append(
            f"realtime latency sensor->command: p50 {rt['latency_p50_ms']:.2f} ms, "
            f"p99 {rt['latency_p99_ms']:.2f} ms, max {rt['latency_max_ms']:.2f} ms, "
            f"misses {rt['deadline_misses']} of {rt['ticks']} ticks"
        )
    mp = res.get('multiprocess') or {}
    if mp:
        exs = list(mp)
        rows.append(
            f"{'node (with recorder)':<22}"
            + ''.join(f'{f"CPU ms/tick [{e}]":>22}' for e in exs)
            + f"{'peak RSS [MiB]':>16}"
        )
        first = mp[exs[0]]['recorded']
        for role in sorted(first['process_usage']):
            cells = ''.join(
                f"{mp[e]['recorded']['cpu_ms_per_tick'].get(role, float('nan')):>22.2f}"
                for e in exs
            )
            rss = first['process_usage'][role]['peak_rss_mib']
            rows.append(f'{role:<22}{cells}{rss:>16.1f}')
        totals = ''.join(
            f"{sum(mp[e]['recorded']['cpu_ms_per_tick'].values()):>22.2f}" for e in exs
        )
        rows.append(f"{'all nodes':<22}{totals}")
    return '\n'.join(rows)


if __name__ == '__main__':
    raise SystemExit(main())
