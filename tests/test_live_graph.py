"""`wavecomp run --live` (issue 19): a Foxglove-protocol client watches a running graph, and the
run's bag is the same seed's bag without the live view.

The client (wave_bringup.live_client, written from the protocol spec) subscribes to
/platform/pose and the scene, decodes both with the schemas the server advertised, and sees the
sim-time stamps advance. Every data topic of the two bags is compared message by message
(wavecomp bag diff's DATA_PREFIXES; /diagnostics carries wall-clock values in any two runs).
"""

from __future__ import annotations

import json
import re
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from wave_bringup.bag.diff import diff_bags, format_diff, identical
from wave_bringup.config import load_config
from wave_bringup.experiment import run_experiment
from wave_bringup.graph import LiveView
from wave_bringup.live_client import Decoder, LiveClient
from wave_bringup.live_view import SCENE_TOPIC

pytestmark = pytest.mark.multiprocess

DURATION_S = 12.0


def _watch(run_dir: Path, out: dict[str, Any], done: threading.Event) -> None:
    """Connect as soon as the live view listens; collect what comes until the run ends."""
    try:
        port_file = run_dir / 'live.json'
        while not port_file.exists() and not done.is_set():
            time.sleep(0.05)
        if done.is_set():
            return
        client = LiveClient(json.loads(port_file.read_text())['url'])
        client.subscribe(['/platform/pose', SCENE_TOPIC])
        msgs = []
        while not done.is_set():
            msgs += client.messages(0.5)
        msgs += client.messages(0.5)
        client.close()
        out['messages'] = msgs
    except Exception as exc:  # noqa: BLE001 - reported by the test, not lost in the thread
        out['error'] = repr(exc)


def _kill_live(run_dir: Path, out: dict[str, Any], done: threading.Event) -> None:
    """SIGKILL the run's live view (found by its params file's path) 1 s into the run: after
    tick 0, once the orchestrator follows the run (it has written its first usage.csv row)."""
    import os
    import signal

    while not (run_dir / 'usage.csv').exists() and not done.is_set():
        time.sleep(0.05)
    if done.wait(1.0):
        return
    for proc in Path('/proc').iterdir():
        try:
            cmd = (proc / 'cmdline').read_bytes().decode(errors='replace')
        except OSError:
            continue
        if 'wave_bringup.live_node' in cmd and str(run_dir) in cmd:  # its params file
            out['pid'] = int(proc.name)
            os.kill(out['pid'], signal.SIGKILL)
            return


def test_live_view_streams_the_run_and_changes_nothing(tmp_path: Path) -> None:
    cfg = load_config(
        overrides={'run': {'duration_s': DURATION_S, 'warmup_s': 2.0, 'seed': 7, 'report': False}}
    )
    seen: dict[str, Any] = {}
    done = threading.Event()
    watcher = threading.Thread(target=_watch, args=(tmp_path / 'live', seen, done), daemon=True)
    watcher.start()
    try:
        m_live = run_experiment(
            cfg, tmp_path, run_id='live', progress=False, quiet=True, live=LiveView(port=0)
        )
    finally:
        done.set()
        watcher.join(10.0)
    assert m_live['exit_code'] == 0, m_live.get('error')
    assert m_live['exit_codes'].get('live_view') == 0, m_live['exit_codes']
    saved = json.loads((tmp_path / 'live' / 'metrics.json').read_text())
    assert saved['live_url'].startswith('ws://127.0.0.1:') and 'live_view_died' not in saved
    assert 'error' not in seen, seen.get('error')
    msgs = seen['messages']
    decoder = Decoder()
    poses = [decoder.decode(m) for m in msgs if m.channel.topic == '/platform/pose']
    scenes = [(m.log_time_ns, decoder.decode(m)) for m in msgs if m.channel.topic == SCENE_TOPIC]
    assert len(poses) > 20 and len(scenes) > 10, (len(poses), len(scenes))
    stamps = [p.header.stamp.sec + 1e-9 * p.header.stamp.nanosec for p in poses]
    assert stamps == sorted(stamps) and stamps[-1] - stamps[0] > 0.5 * DURATION_S
    assert all(p.header.frame_id == 'world' for p in poses)
    # the pad rides at its neutral height above the deck, as the run's metrics say it does
    assert all(1.0 < p.pose.position.z < 4.0 for p in poses)
    legs = [(t, e) for t, s in scenes for e in s.entities if e.id == 'legs']
    assert legs and [t for t, _ in legs] == sorted(t for t, _ in legs)
    assert legs[-1][0] > legs[0][0]  # scene stamps advance with sim time
    assert all(len(e.lines[0].points) == 12 for _, e in legs)

    m_plain = run_experiment(cfg, tmp_path, run_id='plain', progress=False, quiet=True)
    assert m_plain['exit_code'] == 0, m_plain.get('error')
    rows = diff_bags(tmp_path / 'live', tmp_path / 'plain')
    assert identical(rows), format_diff(rows, 'live', 'plain')
    assert {r.topic for r in rows} >= {'/platform/pose', '/stewart/leg_command', '/clock'}
    for key in ('deck_rms', 'platform_rms', 'reduction_pct', 'legs', 'deadline_misses'):
        assert m_live[key] == m_plain[key], key


def test_replay_live_serves_a_recorded_run_and_its_picture(tmp_path: Path) -> None:
    """`wavecomp replay BAG --live 0`: a client gets the recorded poses with advancing stamps;
    `python -m wave_bringup.live_view picture` draws the scene of the same bag."""
    import os
    import subprocess
    import sys

    from wavecomp_common.domain import lease_domain

    cfg = load_config(
        overrides={'run': {'duration_s': 8.0, 'warmup_s': 1.0, 'seed': 3, 'report': False}}
    )
    killed: dict[str, Any] = {}
    done = threading.Event()
    killer = threading.Thread(target=_kill_live, args=(tmp_path / 'rec', killed, done))
    killer.start()
    try:  # the recording's own live view is killed mid-run: the run goes on without it
        m = run_experiment(
            cfg, tmp_path, run_id='rec', progress=False, quiet=True, live=LiveView(port=0)
        )
    finally:
        done.set()
        killer.join(10.0)
    assert 'pid' in killed, killed
    assert m['exit_code'] == 0, m.get('error')
    saved = json.loads((tmp_path / 'rec' / 'metrics.json').read_text())
    assert saved['live_view_died']['exit_code'] == -9
    assert saved['exit_codes']['live_view'] == -9 and saved['exit_codes']['wave_sim'] == 0
    bag = tmp_path / 'rec'
    with lease_domain() as lease:
        proc = subprocess.Popen(
            [sys.executable, '-m', 'wave_bringup.cli', 'replay', str(bag), '--live', '0']
            + ['--delay', '3', '--domain-id', str(lease.domain_id), '--quiet'],
            stderr=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            text=True,
            env={**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'},
        )
        try:
            assert proc.stderr is not None
            line = proc.stderr.readline()  # the first line: where the live view listens
            found = re.search(r'live view on (ws://127\.0\.0\.1:\d+)', line)
            assert found, line
            with LiveClient(found.group(1)) as client:
                client.subscribe(['/platform/pose'])
                got = list(client.messages(8.0))
            assert proc.wait(30) == 0
        finally:
            if proc.poll() is None:
                proc.kill()
    stamps = [g.log_time_ns for g in got]
    assert len(stamps) > 20 and stamps == sorted(set(stamps))
    assert (stamps[-1] - stamps[0]) / 1e9 > 3.0  # most of the 6 s bag, at its own stamps
    png = tmp_path / 'scene.png'
    out = subprocess.run(
        [sys.executable, '-m', 'wave_bringup.live_view', 'picture', str(bag), '--at', '4']
        + ['--out', str(png)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    from PIL import Image

    with Image.open(png) as im:
        assert im.size[0] > 400 and len(set(im.convert('RGB').getdata())) > 50  # drawn, not blank
