"""``wavecomp bench-live``: what the live view costs a lockstep run (issue 19).

Runs the default graph (recorder on) back to back, ``--repeats`` rounds of three variants in turn
(so a drift of the machine spreads over all of them):

* ``plain``: no live view;
* ``live, idle``: ``--live`` with no client (the view takes no message: it subscribes only to
  what a client watches);
* ``live, watched``: ``--live`` with a client (wave_bringup.live_client, its own process)
  subscribed to every channel, the scene and the transforms included.

Prints, per variant, the real-time factor (median over the rounds) and its change against
``plain``, the live view's CPU per second of sim time (from the run's usage.csv: CPU at tick 0
to CPU at the end, so the start-up is not counted), and the client's messages. Timings depend on
the machine and on anything else it runs: measure on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from wave_bringup.config import load_config
from wave_bringup.experiment import run_experiment
from wave_bringup.graph import LIVE_ROLE, LiveView

VARIANTS = ('plain', 'live, idle', 'live, watched')


def _live_cpu_per_sim_s(run_dir: Path, metrics: dict[str, Any], duration_s: float) -> float:
    """The live view's CPU [s] per second of sim time, tick 0 to the end."""
    with open(run_dir / 'usage.csv') as f:
        rows = [r for r in csv.DictReader(f) if r['role'] == LIVE_ROLE]
    start = float(rows[0]['cpu_s']) if rows else 0.0
    end = float(metrics['process_usage'][LIVE_ROLE]['cpu_s'])
    return (end - start) / duration_s


def _watch(run_dir: Path, done: threading.Event, out: dict[str, Any]) -> None:
    """Start a client process once the live view listens; let it watch until ``done``."""
    port_file = run_dir / 'live.json'
    while not port_file.exists() and not done.is_set():
        time.sleep(0.05)
    if done.is_set():
        return
    url = json.loads(port_file.read_text())['url']
    proc = subprocess.Popen(
        [
            sys.executable,
            '-m',
            'wave_bringup.live_client',
            url,
            '--all',
            '--count',
            '--seconds',
            '3600',
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    done.wait()
    proc.terminate()
    text, _ = proc.communicate(timeout=30)
    out['client'] = text.strip().splitlines()[-1] if text.strip() else ''


def run_variant(variant: str, out: Path, duration_s: float, seed: int, k: int) -> dict[str, Any]:
    run = {'duration_s': duration_s, 'warmup_s': min(2.0, duration_s / 2), 'seed': seed}
    cfg = load_config(overrides={'run': {**run, 'report': False}})
    run_id = f'{variant.replace(", ", "_")}_{k}'
    live = None if variant == 'plain' else LiveView(port=0)
    done = threading.Event()
    seen: dict[str, Any] = {}
    watcher = None
    if variant == 'live, watched':
        watcher = threading.Thread(target=_watch, args=(out / run_id, done, seen), daemon=True)
        watcher.start()
    try:
        m = run_experiment(cfg, out, run_id=run_id, progress=False, quiet=True, live=live)
    finally:
        done.set()
        if watcher is not None:
            watcher.join(60)
    if m.get('exit_code') != 0:
        msg = f'{variant}: the run failed: {m.get("fault")}'
        raise RuntimeError(msg)
    row = {
        'variant': variant,
        'rtf': duration_s / m['wall_time_s'],
        'client': seen.get('client', ''),
    }
    if live is not None:
        row['live_cpu_per_sim_s'] = _live_cpu_per_sim_s(out / run_id, m, duration_s)
    return row


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog='wavecomp bench-live',
        description='What the live view (--live) costs a lockstep run: real-time factor without '
        'it, with it idle, and with a client watching every channel; the live view\'s CPU per '
        'second of sim time.',
    )
    p.add_argument('--duration', type=float, default=60.0, help='sim time per run [s] (default 60)')
    p.add_argument(
        '--repeats', type=int, default=2, help='rounds of the three variants (default 2)'
    )
    p.add_argument('--seed', type=int, default=1, help='seed of every run (default 1)')
    p.add_argument('--out', type=Path, help='keep the runs here (default: a temporary directory)')
    args = p.parse_args(argv)
    if args.duration < 5.0 or args.repeats < 1:
        p.error('--duration must be >= 5 s and --repeats >= 1')
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory(prefix='wavecomp_bench_live_') as tmp:
        out = args.out or Path(tmp)
        out.mkdir(parents=True, exist_ok=True)
        total = args.repeats * len(VARIANTS)
        for k in range(args.repeats):
            for variant in VARIANTS:
                print(f'[{len(rows) + 1}/{total}] {variant} ...', file=sys.stderr, flush=True)
                rows.append(run_variant(variant, out, args.duration, args.seed, k))
    base = statistics.median(r['rtf'] for r in rows if r['variant'] == 'plain')
    print(f'live view cost, {args.repeats} round(s) of {args.duration:g} s of sim (median RTF)')
    print(f'{"variant":<15} {"RTF":>6} {"vs plain":>9} {"live CPU / sim s":>17}  client')
    for variant in VARIANTS:
        sel = [r for r in rows if r['variant'] == variant]
        rtf = statistics.median(r['rtf'] for r in sel)
        cpu = [r['live_cpu_per_sim_s'] for r in sel if 'live_cpu_per_sim_s' in r]
        cpu_text = f'{1e3 * statistics.median(cpu):.1f} ms' if cpu else '-'
        client = sel[-1]['client']
        print(
            f'{variant:<15} {rtf:5.2f}x {100.0 * (rtf / base - 1.0):+8.1f}% {cpu_text:>17}  {client}'
        )
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
