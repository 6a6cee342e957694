"""Multi-host (issue 9): the simulator on one "host", the controller chain on another.

The two hosts are Linux network namespaces joined by a veth pair, each with its own address
(10.77.N.1 = sim host, 10.77.N.2 = chain host). DDS runs over UDP only (no shared memory, which
would bypass the link: ``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``) with discovery limited to localhost
plus the two peers (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, ``ROS_STATIC_PEERS``). The
orchestrator, recorder, filter, predictor and controller run on the chain host; the simulator is
started on the sim host with ``--launch-prefix wave_sim="ip netns exec <sim host>"``.

Asserted: the closed loop completes with 0 deadline misses, and because lockstep makes a run a
function of its seed, every recorded command, forecast and pad pose is bit-identical to the same
run on one host (the metrics agree to 1e-12: summation order); the veth carried the traffic (its
byte counters grew by at least the commands and poses exchanged).
Skipped, with the reason, where namespaces cannot be made (not root, no ``ip``, no CAP_SYS_ADMIN).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wave_bringup.config import load_config
from wave_bringup.experiment import run_experiment
from wave_bringup.series import load_series

pytestmark = pytest.mark.multiprocess

DURATION_S = 10.0
SEED = 7
COMPARED = ('deck_rms', 'platform_rms', 'reduction_pct', 'prediction', 'legs', 'deadline_misses')


def _close(a: object, b: object) -> bool:
    """Nested dict/number equality within 1e-12 relative (floats), exact otherwise."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, float) or isinstance(b, float):
        return math.isclose(float(a), float(b), rel_tol=1e-12, abs_tol=1e-15)  # type: ignore[arg-type]
    return a == b


def _rx_tx_bytes(ns: str, dev: str) -> tuple[int, int]:
    stats = Path('/sys/class/net') / dev / 'statistics'
    out = subprocess.run(
        ['ip', 'netns', 'exec', ns, 'cat', str(stats / 'rx_bytes'), str(stats / 'tx_bytes')],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    return int(out[0]), int(out[1])


def test_sim_and_chain_on_two_hosts_match_the_single_host_run(
    two_hosts: dict[str, str], tmp_path: Path
) -> None:
    cfg = load_config(
        overrides={
            'run': {'duration_s': DURATION_S, 'warmup_s': 2.0, 'seed': SEED, 'report': False}
        }
    )
    single = run_experiment(cfg, tmp_path, run_id='single_host', progress=False, quiet=True)
    assert single['exit_code'] == 0, single.get('error')

    h = two_hosts
    env = dict(os.environ)
    env.update(
        {
            'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
            'ROS_STATIC_PEERS': f'{h["sim_ip"]};{h["chain_ip"]}',
            'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4',
        }
    )
    before = _rx_tx_bytes(h['sim'], h['sim_dev'])
    cmd = [
        'ip',
        'netns',
        'exec',
        h['chain'],
        sys.executable,
        '-m',
        'wave_bringup.cli',
        'run',
        '--duration',
        str(DURATION_S),
        '--seed',
        str(SEED),
        '--set',
        'run.warmup_s=2.0',
        '--no-report',
        '--quiet',
        '--out',
        str(tmp_path),
        '--run-id',
        'two_hosts',
        '--launch-prefix',
        f'wave_sim=ip netns exec {h["sim"]}',
    ]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    after = _rx_tx_bytes(h['sim'], h['sim_dev'])
    multi = json.loads((tmp_path / 'two_hosts' / 'metrics.json').read_text())
    assert multi['exit_code'] == 0 and multi['deadline_misses'] == 0
    # every recorded command and pad pose bit-identical: the same run, only the transport differs
    a, b = load_series(tmp_path / 'single_host'), load_series(tmp_path / 'two_hosts')
    for key in ('cmd_t', 'cmd_pos', 'plat_t', 'plat', 'pred', 'meas'):
        assert np.array_equal(a[key], b[key]), key
    # the metrics agree to summation rounding: numpy's pairwise sums may take a different order
    # in another process (array alignment), so exact equality is asserted on the data, not here
    for key in COMPARED:
        assert _close(multi[key], single[key]), key
    # the sim host received every leg command and sent every pose over the veth
    ticks = int(round(DURATION_S * cfg.run.control_rate_hz)) + 1
    rx, tx = after[0] - before[0], after[1] - before[1]
    assert rx > ticks * 100, f'sim host received only {rx} bytes over the veth'
    assert tx > ticks * 5 * 60, f'sim host sent only {tx} bytes over the veth'
