"""``wavecomp bench``: real-time factor of the lockstep graph, realtime latency, CPU per node.

Measures, on the default configuration (Beaufort 4, fft_kalman, 50 Hz control, 240 Hz physics):

* multi-process lockstep with the recorder, and without it (recorder overhead);
* the same graph in-process (one Context, one SingleThreadedExecutor);
* realtime mode: sensor-stamp → command-received latency percentiles and deadline misses;
* per-node CPU time and peak RSS of the multi-process run.

Prints a table and writes the figures to ``--json`` (default bench.json).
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


def _with_run(cfg: ExperimentConfig, **changes: Any) -> ExperimentConfig:
    return dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, **changes))


def bench_multiprocess(cfg: ExperimentConfig, out: Path, record: bool) -> dict[str, Any]:
    from wave_bringup.experiment import run_experiment  # lazy: keeps the CLI's startup fast

    c = _with_run(cfg, record=record, report=False)
    m = run_experiment(
        c, out, run_id=f'bench_mp_{"rec" if record else "norec"}', progress=False, quiet=True
    )
    if m.get('exit_code') != 0:
        msg = f'multi-process bench run failed: {m.get("fault")}'
        raise RuntimeError(msg)
    return {
        'wall_time_s': m['wall_time_s'],
        'real_time_factor': c.run.duration_s / m['wall_time_s'],
        'deadline_misses': int((m.get('sim_stats') or {}).get('deadline_misses', 0)),
        'latency_p50_ms': (m.get('sim_stats') or {}).get('latency_p50_ms'),
        'process_usage': m.get('process_usage', {}),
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
    res: dict[str, Any] = {
        'duration_s': args.duration,
        'control_rate_hz': cfg.run.control_rate_hz,
        'physics_hz': cfg.world.physics_hz,
        'predictor': cfg.run.predictor,
    }
    with tempfile.TemporaryDirectory(prefix='wavecomp_bench_') as tmp:
        out = Path(tmp)
        if not args.skip_multiprocess:
            print('bench: multi-process lockstep with recorder ...', file=sys.stderr, flush=True)
            res['multiprocess_recorded'] = bench_multiprocess(cfg, out, record=True)
            print('bench: multi-process lockstep without recorder ...', file=sys.stderr, flush=True)
            res['multiprocess_unrecorded'] = bench_multiprocess(cfg, out, record=False)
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
    rows = [
        f"bench: {res['duration_s']:g} s sim, {res['control_rate_hz']:g} Hz control, "
        f"{res['physics_hz']:g} Hz physics, predictor {res['predictor']}",
        f"{'graph':<36}{'wall [s]':>10}{'RTF':>8}{'misses':>8}",
    ]
    for key, label in (
        ('multiprocess_recorded', 'multi-process lockstep + recorder'),
        ('multiprocess_unrecorded', 'multi-process lockstep, no recorder'),
        ('inprocess', 'in-process lockstep (1 executor)'),
    ):
        r = res.get(key)
        if r:
            rows.append(
                f"{label:<36}{r['wall_time_s']:>10.2f}{r['real_time_factor']:>7.1f}x{r['deadline_misses']:>8d}"
            )
    a, b = res.get('multiprocess_recorded'), res.get('multiprocess_unrecorded')
    if a and b:
        rows.append(
            f"recorder overhead: {100.0 * (a['wall_time_s'] / b['wall_time_s'] - 1.0):+.1f} % wall time"
        )
    rt = res.get('realtime')
    if rt:
        rows.append(
            f"realtime latency sensor->command: p50 {rt['latency_p50_ms']:.2f} ms, "
            f"p99 {rt['latency_p99_ms']:.2f} ms, max {rt['latency_max_ms']:.2f} ms, "
            f"misses {rt['deadline_misses']} of {rt['ticks']} ticks"
        )
    if a:
        rows.append(f"{'node':<22}{'CPU [s]':>10}{'peak RSS [MiB]':>16}")
        for role, u in sorted(a['process_usage'].items()):
            rows.append(f"{role:<22}{u['cpu_s']:>10.2f}{u['peak_rss_mib']:>16.1f}")
    return '\n'.join(rows)


if __name__ == '__main__':
    raise SystemExit(main())
