"""Same seed, same bag, in every executor mode (issue 14): a short lockstep run on rclpy's
SingleThreadedExecutor and one on the EventsExecutor give byte-identical messages on every data
topic (``wavecomp bag diff``). 10 s of sim each: every node's start-up, the filter's and the
predictor's warm-up and 500 lockstep ticks, enough for any scheduling difference to show."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from wave_bringup.bag.diff import diff_bags, identical

pytestmark = pytest.mark.multiprocess


def _run(out: Path, run_id: str, executor: str) -> Path:
    cmd = [sys.executable, '-m', 'wave_bringup.cli', 'run', '--duration', '10', '--seed', '3']
    cmd += ['--set', 'run.warmup_s=2', '--set', f'run.executor={executor}', '--no-report']
    cmd += ['--quiet', '--out', str(out), '--run-id', run_id]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    return out / run_id


def test_the_events_executor_gives_the_same_bag_data_as_the_single_threaded_one(
    tmp_path: Path,
) -> None:
    single, events = _run(tmp_path, 'single', 'single'), _run(tmp_path, 'events', 'events')
    rows = diff_bags(single, events)
    assert identical(rows), rows
    counts = {r.topic: r.n_a for r in rows}
    assert counts['/stewart/leg_command'] == counts['/deck/pose_measured'] == 501  # 10 s at 50 Hz
    for d, executor in ((single, 'single'), (events, 'events')):
        m = json.loads((d / 'metrics.json').read_text())
        assert m['deadline_misses'] == 0 and m['legs']['commands_out_of_limits'] == 0
        assert yaml.safe_load((d / 'config.yaml').read_text())['run']['executor'] == executor
