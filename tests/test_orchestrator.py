"""Multi-process runs: every node its own process; determinism; loud failure of a dead node."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

from wave_bringup.bag.diff import DATA_PREFIXES
from wave_bringup.config import load_config
from wave_bringup.experiment import run_experiment

pytestmark = pytest.mark.multiprocess


#: log topics: their message counts follow what the nodes log (discovery order, wall-time notes)
LOG_TOPICS = {'/rosout', '/parameter_events'}


def _counts(bag_dir: Path) -> dict[str, int]:
    with AnyReader([bag_dir]) as r:
        return {c.topic: c.msgcount for c in r.connections if c.topic not in LOG_TOPICS}


def test_same_seed_same_numbers(tmp_path: Path) -> None:
    """Two lockstep runs of one seed give identical metrics and bag message counts."""
    cfg = load_config(
        overrides={'run': {'duration_s': 12.0, 'warmup_s': 4.0, 'seed': 11, 'report': False}}
    )
    results = []
    for k in range(2):
        m = run_experiment(cfg, tmp_path, run_id=f'det{k}', progress=False, quiet=True)
        assert m['exit_code'] == 0, m.get('error')
        assert set(m['exit_codes']) == {
            'recorder',
            'wave_sim',
            'hinf_filter',
            'predictor',
            'stewart_controller',
        }
        assert all(code == 0 for code in m['exit_codes'].values()), m['exit_codes']
        for role in m['exit_codes']:
            assert (tmp_path / f'det{k}' / 'logs' / f'{role}.log').exists()
        results.append(m)
    keys = ('deck_rms', 'platform_rms', 'reduction_pct', 'prediction', 'legs', 'deadline_misses')
    for key in keys:
        assert results[0][key] == results[1][key], key
    # the data topics (wavecomp bag diff's); /diagnostics also carries the wall-clock reports of
    # the chain's writers while they wait for tick 0 (QosWatch.watch_matches): not data
    c0, c1 = (
        {t: n for t, n in _counts(tmp_path / d).items() if t.startswith(DATA_PREFIXES)}
        for d in ('det0', 'det1')
    )
    assert c0 == c1 and '/deck/pose_filtered' in c0
    ticks = int(round(12.0 * cfg.run.control_rate_hz)) + 1
    assert c0['/deck/pose_true'] == ticks and c0['/stewart/leg_command'] == ticks
    saved = json.loads((tmp_path / 'det0' / 'metrics.json').read_text())
    assert saved['reduction_pct'] == results[0]['reduction_pct']


def test_dead_node_fails_the_run_loudly(tmp_path: Path) -> None:
    """kill -9 of the filter mid-run: detected, run stopped, non-zero exit with a one-line cause."""
    cfg = load_config(overrides={'run': {'duration_s': 300.0, 'warmup_s': 1.0, 'report': False}})
    from wave_bringup import orchestrator as orch_mod

    killed: dict[str, float] = {}

    def killer(orch: orch_mod.Orchestrator) -> None:
        time.sleep(1.0)  # the simulator is running: _follow starts after /wave_sim/start answered
        killed['t'] = time.monotonic()
        os.kill(orch.procs['hinf_filter'].proc.pid, signal.SIGKILL)

    orig_follow = orch_mod.Orchestrator._follow

    def follow(self: orch_mod.Orchestrator, monitor: object) -> None:
        threading.Thread(target=killer, args=(self,), daemon=True).start()
        orig_follow(self, monitor)

    mp = pytest.MonkeyPatch()
    mp.setattr(orch_mod.Orchestrator, '_follow', follow)
    try:
        m = run_experiment(cfg, tmp_path, run_id='dead', progress=False, quiet=True)
    finally:
        mp.undo()
    assert m['exit_code'] == 1
    assert m['fault'] == 'node hinf_filter died with exit code -9'
    assert '\n' not in m['fault']
    detected = m['fault_detected_monotonic'] - killed['t']
    assert 0.0 <= detected <= 1.0, f'dead node detected after {detected:.2f} s (must be within 1 s)'
    saved = json.loads((tmp_path / 'dead' / 'metrics.json').read_text())
    assert saved['fault'] == m['fault']
    # the other nodes were stopped, the bag was closed and is readable
    assert all(code is not None for code in m['exit_codes'].values())
    counts = _counts(tmp_path / 'dead')
    assert counts.get('/deck/pose_true', 0) > 0
