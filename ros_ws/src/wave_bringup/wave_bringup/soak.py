"""Long-run check (issue 9): bounded memory per node and no growth of the per-tick latency.

``python -m wave_bringup.soak --duration 1800`` runs the default multi-process graph for
``duration`` of sim time (recorded, lockstep) and then reads two things the run leaves behind:

* ``usage.csv`` (the orchestrator samples every node's RSS and CPU every 10 s of wall time):
  per node the peak RSS, the RSS after the first 10 % of the run and at the end, and the slope of a
  least-squares line through the RSS of the second half [MiB/h];
* the bag: the per-tick chain latency = DDS source time of the leg command of tick k minus that of
  the measurement of tick k (both stamped by their publishers on this host's wall clock), i.e.
  filter + predictor + controller + transport. Per minute of sim time: median and p99; the slope of
  the per-minute medians [ms/h] and the medians of the first and last five minutes.

It prints both tables, writes ``soak.json`` and ``soak.png`` into the run directory, and exits 1
if the run failed. It asserts nothing about wall time: it reports the figures.
"""

from __future__ import annotations

import argparse
import csv
import json
import struct
import sys
from pathlib import Path
from typing import Any

import numpy as np
from mcap.reader import make_reader

from wave_bringup.config import load_config
from wave_bringup.experiment import run_experiment
from wave_bringup.series import find_bag

MEASURED, COMMAND = '/deck/pose_measured', '/stewart/leg_command'


def tick_latencies(bag: Path) -> tuple[np.ndarray, np.ndarray]:
    """(tick stamp [s] (N,), latency [s] (N,)) of the ticks that have both messages, by stamp.

    The header stamp is read from the CDR payload directly (4-byte encapsulation header, then
    int32 sec, uint32 nanosec: every message here starts with a std_msgs/Header).
    """
    pub: dict[str, dict[int, int]] = {MEASURED: {}, COMMAND: {}}
    with open(bag, 'rb') as f:
        for _schema, channel, message in make_reader(f).iter_messages(topics=[MEASURED, COMMAND]):
            sec, nsec = struct.unpack_from('<iI', message.data, 4)
            pub[channel.topic].setdefault(sec * 1_000_000_000 + nsec, message.publish_time)
    both = sorted(set(pub[MEASURED]) & set(pub[COMMAND]))
    t = np.array(both, dtype=np.int64)
    lat = np.array([pub[COMMAND][k] - pub[MEASURED][k] for k in both], dtype=float) * 1e-9
    return t * 1e-9, lat


def latency_table(t_s: np.ndarray, lat_s: np.ndarray, bin_s: float = 60.0) -> dict[str, Any]:
    """Per-``bin_s`` median/p99 [ms], their trend [ms/h] and first/last 5-min medians [ms]."""
    bins = np.floor(t_s / bin_s).astype(int)
    rows = []
    for b in np.unique(bins):
        x = lat_s[bins == b] * 1e3
        rows.append(
            {
                't_min': float(b * bin_s / 60.0),
                'n': int(x.size),
                'median_ms': float(np.median(x)),
                'p99_ms': float(np.percentile(x, 99)),
                'max_ms': float(x.max()),
            }
        )
    # a partial bin (the last tick of the run alone, say) says nothing about a trend: drop bins
    # with less than half the typical count
    n_typ = float(np.median([r['n'] for r in rows]))
    rows = [r for r in rows if r['n'] >= 0.5 * n_typ]
    tm = np.array([r['t_min'] for r in rows])
    med = np.array([r['median_ms'] for r in rows])
    p99 = np.array([r['p99_ms'] for r in rows])
    slope = float(np.polyfit(tm / 60.0, med, 1)[0]) if len(rows) >= 3 else float('nan')
    slope99 = float(np.polyfit(tm / 60.0, p99, 1)[0]) if len(rows) >= 3 else float('nan')
    five = 300.0
    first = lat_s[t_s < t_s[0] + five] * 1e3
    last = lat_s[t_s >= t_s[-1] - five] * 1e3
    return {
        'per_bin': rows,
        'median_trend_ms_per_h': slope,
        'p99_trend_ms_per_h': slope99,
        'first_5min_median_ms': float(np.median(first)),
        'last_5min_median_ms': float(np.median(last)),
        'first_5min_p99_ms': float(np.percentile(first, 99)),
        'last_5min_p99_ms': float(np.percentile(last, 99)),
        'ticks': int(lat_s.size),
    }


def memory_table(usage_csv: Path) -> dict[str, dict[str, float]]:
    """Per node: peak RSS, RSS at 10 % and at the end [MiB], second-half RSS trend [MiB/h]."""
    rows: dict[str, list[tuple[float, float, float]]] = {}
    with open(usage_csv) as f:
        for r in csv.DictReader(f):
            rows.setdefault(r['role'], []).append(
                (float(r['wall_s']), float(r['rss_mib']), float(r['peak_rss_mib']))
            )
    out = {}
    for role, v in rows.items():
        a = np.array(v)
        t, rss = a[:, 0], a[:, 1]
        half = t >= t[-1] / 2
        slope = (
            float(np.polyfit(t[half] / 3600.0, rss[half], 1)[0])
            if half.sum() >= 3
            else float('nan')
        )
        i10 = int(np.searchsorted(t, 0.1 * t[-1]))
        out[role] = {
            'peak_rss_mib': float(a[:, 2].max()),
            'rss_at_10pct_mib': float(rss[min(i10, len(rss) - 1)]),
            'rss_end_mib': float(rss[-1]),
            'rss_trend_second_half_mib_per_h': slope,
            'samples': int(len(rss)),
        }
    return out


def plot(path: Path, usage_csv: Path, lat: dict[str, Any]) -> None:
    """RSS per node over wall time, and the per-minute latency median/p99 over sim time."""
    import matplotlib  # lazy: matplotlib only when plotting

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt  # lazy: matplotlib only when plotting

    fig, ax = plt.subplots(2, 1, figsize=(9, 7))
    data: dict[str, list[tuple[float, float]]] = {}
    with open(usage_csv) as f:
        for r in csv.DictReader(f):
            data.setdefault(r['role'], []).append((float(r['wall_s']) / 60.0, float(r['rss_mib'])))
    for role, v in sorted(data.items()):
        a = np.array(v)
        ax[0].plot(a[:, 0], a[:, 1], label=role)
    ax[0].set(xlabel='wall time [min]', ylabel='RSS [MiB]', title='memory per node')
    ax[0].legend(fontsize=8)
    tm = [r['t_min'] for r in lat['per_bin']]
    ax[1].plot(tm, [r['median_ms'] for r in lat['per_bin']], label='median')
    ax[1].plot(tm, [r['p99_ms'] for r in lat['per_bin']], label='p99')
    ax[1].set(
        xlabel='sim time [min]',
        ylabel='chain latency per tick [ms]',
        title='measurement → leg command (filter + predictor + controller + DDS)',
    )
    ax[1].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog='python -m wave_bringup.soak',
        description=__doc__.split('\n\n')[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument(
        '--duration', type=float, default=1800.0, help='sim time [s] (default 1800 = 30 min)'
    )
    ap.add_argument('--out', type=Path, default=Path('runs'), help='parent of the run directory')
    ap.add_argument('--run-id', default=None, help='run directory name (default: soak_<duration>s)')
    ap.add_argument(
        '--predictor',
        default=None,
        help="predictor of the run (default: the config's run.predictor)",
    )
    ap.add_argument('--seed', type=int, default=1, help='run seed (default 1)')
    ap.add_argument(
        '--analyse-only', type=Path, metavar='RUN_DIR', help='skip the run, analyse RUN_DIR'
    )
    args = ap.parse_args(argv)

    if args.analyse_only:
        run_dir = args.analyse_only
        metrics = json.loads((run_dir / 'metrics.json').read_text())
    else:
        run_over = {'duration_s': args.duration, 'seed': args.seed, 'report': False}
        if args.predictor:
            run_over['predictor'] = args.predictor
        cfg = load_config(overrides={'run': run_over})
        run_id = args.run_id or f'soak_{int(args.duration)}s'
        metrics = run_experiment(cfg, args.out, run_id=run_id, progress=True, quiet=True)
        run_dir = args.out / run_id
        if metrics.get('exit_code') != 0:
            print(f'soak: run failed: {metrics.get("fault")}', file=sys.stderr)
            return 1
    mem = memory_table(run_dir / 'usage.csv')
    lat = latency_table(*tick_latencies(find_bag(run_dir)))
    result = {
        'run_dir': str(run_dir),
        'duration_s': metrics.get('sim_stats', {}).get('sim_time_s'),
        'wall_time_s': metrics.get('wall_time_s'),
        'deadline_misses': metrics.get('deadline_misses'),
        'reduction_pct': metrics.get('reduction_pct'),
        'memory': mem,
        'latency': lat,
    }
    (run_dir / 'soak.json').write_text(json.dumps(result, indent=2))
    plot(run_dir / 'soak.png', run_dir / 'usage.csv', lat)
    print(
        f'run {run_dir}: {result["duration_s"]} s sim in {result["wall_time_s"]:.0f} s wall, '
        f'deadline misses {result["deadline_misses"]}'
    )
    print(f'{"node":<20}{"peak RSS":>10}{"RSS@10%":>10}{"RSS end":>10}{"trend 2nd half":>17}')
    for role, m in sorted(mem.items()):
        print(
            f'{role:<20}{m["peak_rss_mib"]:>8.1f} M{m["rss_at_10pct_mib"]:>8.1f} M{m["rss_end_mib"]:>8.1f} M'
            f'{m["rss_trend_second_half_mib_per_h"]:>11.2f} MiB/h'
        )
    print(
        f'chain latency per tick ({lat["ticks"]} ticks): first 5 min median {lat["first_5min_median_ms"]:.2f} ms '
        f'p99 {lat["first_5min_p99_ms"]:.2f} ms; last 5 min median {lat["last_5min_median_ms"]:.2f} ms '
        f'p99 {lat["last_5min_p99_ms"]:.2f} ms; trend of the per-minute medians '
        f'{lat["median_trend_ms_per_h"]:+.3f} ms/h, of the p99s {lat["p99_trend_ms_per_h"]:+.3f} ms/h'
    )
    print(f'wrote {run_dir / "soak.json"} and {run_dir / "soak.png"}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
