"""Recorder benchmark: ``python -m wave_bringup.bag.bench [--seconds S] [--burst-hz F] [--json]``.

Three measurements (the lead's ``wavecomp bench`` combines them with the run's real-time factor
with and without the recorder):

* ``writer``: :class:`BagWriter` alone (no ROS): messages/s and MB/s of contract traffic into a
  zstd-chunked MCAP.
* ``default``: the recorder as its own process (as the orchestrator runs it) recording the
  contract topics at the run's default rates (10 topics x 50 Hz = 500 messages/s) for
  ``seconds``: messages sent and recorded (lost = the difference), recorder CPU [% of one core].
* ``burst``: the same at ``burst_hz`` ticks (10 messages per tick): the recorded throughput and
  losses when the recorder is pushed past its rate.

CPU is the recorder process's user+system time (all its threads: DDS, executor, zstd) over the
publishing window, from ``/proc/<pid>/stat``.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray

from wavecomp_common.domain import lease_domain

from .msgdefs import message_class
from .reader import bag_info
from .samples import CONTRACT_TOPICS, SpinThread, cdr, contract_samples, wait_for
from .writer import BagWriter


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` (all threads)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def bench_writer(n_ticks: int = 2000, directory: Path | None = None) -> dict[str, float]:
    """Messages/s and MB/s of BagWriter.write() for contract traffic (no ROS graph)."""
    samples = contract_samples(200, seed=0)
    payload = [(s.topic, s.type, cdr(s)) for s in samples]
    with tempfile.TemporaryDirectory(dir=directory) as tmp:
        w = BagWriter(Path(tmp) / 'bench')
        for topic, type_name in CONTRACT_TOPICS.items():
            w.add_topic(topic, type_name)
        t0 = time.perf_counter()
        n = size = 0
        for k in range(n_ticks):
            for topic, _, data in payload[(k % 200) * 10 : (k % 200) * 10 + 10]:
                w.write(topic, data, k * 20_000_000)
                n += 1
                size += len(data)
        w.close()
        wall = time.perf_counter() - t0
        on_disk = w.path.stat().st_size
    return {
        'messages': n,
        'wall_s': wall,
        'msgs_per_s': n / wall,
        'mb_per_s': size / wall / 1e6,
        'compression_ratio': size / on_disk,
    }


def _recorded_contract_messages(bag: Path) -> int:
    counts = bag_info(bag).counts
    return sum(counts.get(t, 0) for t in CONTRACT_TOPICS)


def bench_recorder(seconds: float, tick_hz: float, workdir: Path) -> dict[str, float]:
    """Run a recorder process, publish contract ticks at ``tick_hz`` for ``seconds``, measure."""
    import rclpy  # lazy: rclpy only for the recorder runs; bench_writer needs no ROS
    from rclpy.context import Context  # lazy: rclpy (as above)
    from rclpy.node import Node  # lazy: rclpy (as above)

    from wavecomp_common.contract import DATA_QOS  # lazy: imports rclpy (as above)

    bag = workdir / f'bench_{int(tick_hz)}hz'
    with lease_domain() as lease:
        env = dict(os.environ, ROS_DOMAIN_ID=str(lease.domain_id))
        env.setdefault('AMENT_PREFIX_PATH', sys.prefix)
        proc = subprocess.Popen(
            [
                sys.executable,
                '-m',
                'wave_bringup.recorder_node',
                '--ros-args',
                '-p',
                f'output_dir:={bag}',
                '-p',
                'discovery_period_s:=0.05',
                '-p',
                'diagnostics_period_s:=0.5',
                '--log-level',
                'warn',
            ],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        ctx = Context()
        rclpy.init(context=ctx, domain_id=lease.domain_id)
        node = Node('bench_pub', context=ctx)
        matched: set[str] = set()

        def on_diag(msg: Any) -> None:
            for st in msg.status:
                if st.name == '/recorder':
                    kv = {k.key: k.value for k in st.values}
                    matched.update(filter(None, kv.get('matched', '').split(',')))

        node.create_subscription(DiagnosticArray, '/diagnostics', on_diag, 10)
        pubs = {
            t: node.create_publisher(message_class(ty), t, DATA_QOS)
            for t, ty in CONTRACT_TOPICS.items()
        }
        samples = contract_samples(100, seed=1)
        try:
            with SpinThread(ctx, node):
                if not wait_for(lambda: set(CONTRACT_TOPICS) <= matched, 60.0):
                    msg = 'bench: the recorder did not subscribe within 60 s'
                    raise RuntimeError(msg)
                cpu0, t0 = _cpu_s(proc.pid), time.perf_counter()
                sent = k = 0
                period = 1.0 / tick_hz
                while (now := time.perf_counter()) < t0 + seconds:
                    target = t0 + k * period
                    if now < target:
                        time.sleep(min(target - now, 0.001))
                        continue
                    for s in samples[(k % 100) * 10 : (k % 100) * 10 + 10]:
                        pubs[s.topic].publish(s.msg)
                        sent += 1
                    k += 1
                wall = time.perf_counter() - t0
                time.sleep(0.5)  # let the recorder drain
                cpu = _cpu_s(proc.pid) - cpu0
                proc.send_signal(signal.SIGINT)
                proc.wait(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
            rclpy.try_shutdown(context=ctx)
    recorded = _recorded_contract_messages(bag)
    return {
        'tick_hz': tick_hz,
        'seconds': wall,
        'sent': sent,
        'recorded': recorded,
        'lost': sent - recorded,
        'sent_per_s': sent / wall,
        'recorded_per_s': recorded / wall,
        'cpu_percent': 100.0 * cpu / (wall + 0.5),
        'cpu_ms_per_1k_msgs': 1e6 * cpu / max(recorded, 1),
    }


def run_bench(
    seconds: float = 3.0, burst_hz: float = 500.0, workdir: str | os.PathLike[str] | None = None
) -> dict[str, Any]:
    """All three measurements as a JSON-able dict (see the module docstring)."""
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        return {
            'writer': bench_writer(),
            'default': bench_recorder(seconds, 50.0, Path(tmp)),
            'burst': bench_recorder(min(seconds, 2.0), burst_hz, Path(tmp)),
        }


def format_bench(result: dict[str, Any]) -> str:
    """Human-readable table of :func:`run_bench`."""
    w, d, b = result['writer'], result['default'], result['burst']
    rows = [
        f"{'bag writer alone:':<40}{w['msgs_per_s']:9.0f} msg/s  {w['mb_per_s']:6.1f} MB/s  "
        f"zstd ratio {w['compression_ratio']:.1f}",
    ]
    for label, r in (('recorder @ default rates', d), ('recorder @ burst', b)):
        head = f"{label} ({r['tick_hz']:.0f} Hz x 10):"
        rows.append(
            f"{head:<40}{r['recorded_per_s']:9.0f} msg/s  "
            f"sent {r['sent']}, recorded {r['recorded']}, lost {r['lost']}  "
            f"CPU {r['cpu_percent']:5.1f} % of a core ({r['cpu_ms_per_1k_msgs']:.0f} ms per 1000 msgs)"
        )
    return '\n'.join(rows)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m wave_bringup.bag.bench``: print the recorder benchmark."""
    parser = argparse.ArgumentParser(
        prog='python -m wave_bringup.bag.bench', description='Recorder throughput and CPU.'
    )
    parser.add_argument('--seconds', type=float, default=3.0, help='publishing time per run')
    parser.add_argument(
        '--burst-hz',
        type=float,
        default=500.0,
        help='tick rate of the burst run (10 messages per tick)',
    )
    parser.add_argument('--json', action='store_true', help='print JSON instead of a table')
    args = parser.parse_args(argv)
    result = run_bench(args.seconds, args.burst_hz)
    print(json.dumps(result, indent=2) if args.json else format_bench(result))
    return 0


if __name__ == '__main__':
    sys.exit(main())
