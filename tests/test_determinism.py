"""Same seed, same bag, in every executor mode (issue 14): a short lockstep run on rclpy's
SingleThreadedExecutor and one on the EventsExecutor give byte-identical messages on every data
topic (``wavecomp bag diff``). 10 s of sim each: every node's start-up, the filter's and the
predictor's warm-up and 500 lockstep ticks, enough for any scheduling difference to show.

A run that lost its tick-0 command to the start-up race (issue 14, open: the handshake does not
yet prove every writer of the chain matched; seen once in a clean-clone suite, on the events run)
holds that tick, so its bag differs for a reason that is not the executor: it is run again once,
and said. Every compared run then had no deadline miss at all (asserted)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from wave_bringup.bag.diff import diff_bags, identical

pytestmark = pytest.mark.multiprocess


def _run_once(out: Path, run_id: str, executor: str) -> Path:
    cmd = [sys.executable, '-m', 'wave_bringup.cli', 'run', '--duration', '10', '--seed', '3']
    cmd += ['--set', 'run.warmup_s=2', '--set', f'run.executor={executor}', '--no-report']
    cmd += ['--quiet', '--out', str(out), '--run-id', run_id]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    return out / run_id


def _lost_tick_0(run: Path) -> bool:
    """The known start-up race of issue 14 (open): the tick-0 command lost before every link of
    the chain had matched, the simulator holding after its 10 s first-tick timeout."""
    return 'deadline miss #1 at t=0.000 s' in (run / 'logs' / 'wave_sim.log').read_text()


def _run(out: Path, run_id: str, executor: str) -> Path:
    """One run; run again once if it lost tick 0 to the start-up race (said on stdout), since
    its data then differ by the held command, whatever the executor. Any other deadline miss,
    or a second loss, fails the test."""
    run = _run_once(out, run_id, executor)
    if _lost_tick_0(run):
        print(f'{run_id}: tick 0 lost at start-up (issue 14 race); running it again')
        run = _run_once(out, f'{run_id}_again', executor)
        assert not _lost_tick_0(run), f'{run_id}: tick 0 lost twice in a row'
    return run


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
