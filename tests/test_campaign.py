"""``wavecomp compare`` on Dask distributed (issue 15): a `dask scheduler` with `dask worker`
processes on loopback (runs streamed back) and a worker killed mid-run (the run started again, no
graph left behind), workers on two hosts (network namespaces) in their own directories, Ctrl-C of
the client on the embedded LocalCluster (tasks cancelled, no graph left) and ``--resume``
finishing only what was not done, and a bad ``--sweep`` refused before any task. The
LocalCluster path with a sweep and real numbers is ros_ws/src/wave_bringup/test/test_compare.py's
``test_small_real_matrix``.

Every run is short (5 s of sim, scored after 1 s, no report): the tests prove the engine, not the
physics (test_compare.py's real matrix scores the numbers).
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

from wave_bringup.compare import compare_main

pytestmark = pytest.mark.multiprocess

SHORT = ['--sea-states', '4', '--duration', '5', '--warmup', '1', '--no-report', '--quiet']
BIN = Path(sys.executable).parent


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


def _processes_under(path: Path) -> list[str]:
    """Command lines of live processes that name ``path`` (a run's nodes carry their params file
    under the run directory; a task's run process its job file)."""
    out = []
    for proc in Path('/proc').iterdir():
        if not proc.name.isdigit() or int(proc.name) == os.getpid():
            continue
        try:
            cmd = (proc / 'cmdline').read_bytes().replace(b'\0', b' ').decode(errors='replace')
        except OSError:
            continue
        if str(path) in cmd and 'bin/dask ' not in cmd:  # not a Dask worker named by its directory
            out.append(f'{proc.name}: {cmd.strip()}')
    return out


def _wait_no_processes(path: Path, timeout_s: float = 30.0) -> list[str]:
    end = time.monotonic() + timeout_s
    while True:
        left = _processes_under(path)
        if not left or time.monotonic() > end:
            return left
        time.sleep(0.2)


def test_a_bad_sweep_exits_2_before_any_task(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import wave_bringup.campaign as campaign

    def no_cluster(*_a: object, **_k: object) -> None:
        raise AssertionError('a cluster was started for a campaign with a bad --sweep')

    monkeypatch.setattr(campaign, 'run_campaign', no_cluster)
    argv = ['--predictors', 'persistence', '--seeds', '1', '--out', str(tmp_path / 'o'), *SHORT]
    for sweep, said in (
        ('actuator.nope=1,2', "unknown key 'actuator.nope'"),
        ('actuator.delay_s=0.1,9', 'actuator.delay_s: 9.0 is out of range'),
        ('run.seed=1,2', 'use --seeds'),
        ('actuator.delay_s', 'expects section.key=value1,value2'),
    ):
        assert compare_main([*argv, '--sweep', sweep]) == 2, sweep
        err = capsys.readouterr().err
        assert said in err, err
    assert not (tmp_path / 'o' / 'runs').exists()


@contextmanager
def dask_cluster(
    tmp_path: Path, scheduler: tuple[list[str], str], workers: list[tuple[list[str], str]]
) -> Iterator[dict[str, Any]]:
    """A `dask scheduler` and `dask worker` processes (a nanny each), every worker in a directory
    of its own (not the client's --out). A host is (command prefix, address): ([], '127.0.0.1') on
    loopback, (['ip', 'netns', 'exec', NS], its address) in a network namespace."""
    sched_file = tmp_path / 'scheduler.json'
    procs: list[subprocess.Popen[bytes]] = []
    logs = tmp_path / 'dask_logs'
    logs.mkdir()

    def start(name: str, prefix: list[str], *args: str) -> None:
        with (logs / f'{name}.log').open('wb') as log:
            procs.append(
                subprocess.Popen(
                    [*prefix, str(BIN / 'dask'), *args],
                    stdout=log,
                    stderr=subprocess.STDOUT,
                    start_new_session=True,
                )
            )

    prefix, host = scheduler
    start(
        'scheduler',
        prefix,
        'scheduler',
        '--host',
        host,
        '--port',
        '0',
        '--no-dashboard',
        '--scheduler-file',
        str(sched_file),
    )
    dirs = []
    try:
        end = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < end:
            time.sleep(0.2)
        assert sched_file.exists(), (logs / 'scheduler.log').read_text()
        address = json.loads(sched_file.read_text())['address']
        for i, (prefix, host) in enumerate(workers):
            d = tmp_path / f'worker{i}'
            d.mkdir()
            dirs.append(d)
            start(
                f'worker{i}',
                prefix,
                'worker',
                address,
                *('--host', host, '--nthreads', '1', '--resources', 'graph=1'),
                *('--local-directory', str(d), '--name', f'w{i}', '--no-dashboard'),
            )
        yield {'address': address, 'dirs': dirs, 'logs': logs}
    finally:
        for p in reversed(procs):
            try:
                os.killpg(p.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        for p in procs:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


def _worker_of_running_task(dirs: list[Path], timeout_s: float = 90.0) -> int:
    """The pid of the worker process whose task's run process is up (its job file is under the
    worker's own directory)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        for d in dirs:
            for line in _processes_under(d):
                if 'wave_bringup.campaign task' in line:
                    pid = int(line.split(':', 1)[0])
                    stat = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
                    return int(stat[1])  # its parent: the Dask worker process
        time.sleep(0.2)
    raise AssertionError('no task started its run')


def _check_streamed_back(out: Path, dirs: list[Path], runs: list[dict[str, str]]) -> None:
    for r in runs:
        run_dir = out / 'runs' / r['run_id']
        assert (run_dir / 'metrics.json').exists() and list(run_dir.glob('*.mcap')), r['run_id']
        executor = json.loads((run_dir / 'metrics.json').read_text())['executor']
        assert executor == {'engine': 'dask', 'worker': r['worker']}
    for d in dirs:
        assert not list(d.rglob('metrics.json')), f'{d} kept a copy of a run'
        assert _wait_no_processes(d) == []


def test_a_scheduler_and_workers_on_loopback_stream_runs_back_and_retry_a_killed_workers_run(
    tmp_path: Path,
) -> None:
    """`--scheduler` with two workers in their own directories: the run directory arrives in
    the client's --out (streamed back, the workers keep no copy); SIGKILL of the worker running
    it: the run is started again (attempts 2 in runs.csv, said in compare.md), and no process of
    the killed attempt is left."""
    out = tmp_path / 'out'
    loopback: tuple[list[str], str] = ([], '127.0.0.1')
    with dask_cluster(tmp_path, loopback, [loopback, loopback]) as cluster:
        argv = ['compare', '--predictors', 'persistence', '--seeds', '1', '--out', str(out)]
        argv += [*SHORT, '--scheduler', cluster['address']]
        client = subprocess.Popen(
            [str(BIN / 'wavecomp'), *argv], stdout=subprocess.PIPE, stderr=subprocess.STDOUT
        )
        try:
            os.kill(_worker_of_running_task(cluster['dirs']), signal.SIGKILL)
            text, _ = client.communicate(timeout=300)
        finally:
            if client.poll() is None:
                client.kill()
        runs = _rows(out / 'runs.csv')
        assert client.returncode == 0, text.decode(errors='replace')[-3000:]
        assert [(r['status'], r['attempts']) for r in runs] == [('ok', '2')], runs
        assert 'Runs started again' in (out / 'compare.md').read_text()
        _check_streamed_back(out, cluster['dirs'], runs)


def test_workers_on_two_hosts_send_every_run_back_to_the_client(
    two_hosts: dict[str, str], tmp_path: Path
) -> None:
    """Two workers in two network namespaces (the scheduler and the client on the first), each
    in its own directory: both runs go, one per worker, and arrive in the client's --out."""
    h = two_hosts
    a = (['ip', 'netns', 'exec', h['sim']], h['sim_ip'])
    b = (['ip', 'netns', 'exec', h['chain']], h['chain_ip'])
    out = tmp_path / 'out'
    with dask_cluster(tmp_path, a, [a, b]) as cluster:
        argv = ['compare', '--predictors', 'persistence', '--seeds', '1-2', '--out', str(out)]
        argv += [*SHORT, '--scheduler', cluster['address']]
        res = subprocess.run(
            [*a[0], str(BIN / 'wavecomp'), *argv], capture_output=True, text=True, timeout=300
        )
        runs = _rows(out / 'runs.csv') if (out / 'runs.csv').exists() else []
        assert res.returncode == 0, (res.stderr[-3000:], runs)
        assert {r['worker'].split('//')[1].rsplit(':', 1)[0] for r in runs} == {
            h['sim_ip'],
            h['chain_ip'],
        }
        _check_streamed_back(out, cluster['dirs'], runs)


def test_ctrl_c_cancels_the_campaign_and_resume_finishes_only_the_rest(tmp_path: Path) -> None:
    """SIGINT to `wavecomp compare` (embedded cluster, one graph at a time) once its first run
    has finished: exit 130, the run going stopped and no graph left; the same command with
    --resume keeps the finished run (its files untouched) and runs the other."""
    out = tmp_path / 'out'
    argv = ['compare', '--predictors', 'persistence', '--seeds', '1-2', '--jobs', '1']
    argv += ['--out', str(out), *SHORT]
    client = subprocess.Popen(
        [str(BIN / 'wavecomp'), *argv], stdout=subprocess.PIPE, stderr=subprocess.STDOUT
    )
    try:
        log = out / 'runs.jsonl'
        end = time.monotonic() + 180
        while time.monotonic() < end and not (log.exists() and log.read_text().strip()):
            time.sleep(0.2)
        assert log.exists(), 'no run finished'
        client.send_signal(signal.SIGINT)
        text, _ = client.communicate(timeout=120)
    finally:
        if client.poll() is None:
            client.kill()
    assert client.returncode == 130, text.decode(errors='replace')[-3000:]
    assert _wait_no_processes(out) == []
    after_stop = _rows(out / 'runs.csv')
    first = [r for r in after_stop if r['status'] == 'ok']
    assert 1 <= len(first) < len(after_stop), after_stop  # the run going was stopped
    kept = {
        r['run_id']: (out / 'runs' / r['run_id'] / 'metrics.json').stat().st_mtime_ns for r in first
    }
    again = subprocess.run(
        [str(BIN / 'wavecomp'), *argv, '--resume'], capture_output=True, text=True, timeout=300
    )
    assert again.returncode == 0, again.stderr[-3000:]
    runs = _rows(out / 'runs.csv')
    assert all(r['status'] == 'ok' for r in runs) and len(runs) == 2
    assert {r['run_id'] for r in runs if r['reused'] == 'True'} == set(kept)
    for run_id, mtime in kept.items():
        assert (out / 'runs' / run_id / 'metrics.json').stat().st_mtime_ns == mtime
