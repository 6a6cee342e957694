"""``wavecomp compare`` on Dask distributed: every run of a campaign is a task.

The client (``wavecomp compare``) builds every run's resolved config, submits one task per run to a
Dask scheduler (an embedded :class:`distributed.LocalCluster` by default, or ``--scheduler
ADDRESS``), and gathers the results as they finish. A task (:func:`run_task`, on a worker):

1. refuses to start a run the third time (the worker running it died twice: Dask would go on
   rescheduling it on the next worker), otherwise logs a ``start`` event (the client counts them:
   ``attempts`` in runs.csv);
2. starts ``python -m wave_bringup.campaign task JOB RESULT`` in a session of its own (the run: an
   orchestrator and its five node processes, each in its own session) beside a
   :mod:`wavecomp_common.guard` that holds the read end of a pipe whose write end only the worker
   holds: if the worker dies, even by SIGKILL, the guard stops the run in order (SIGINT, then
   SIGTERM, then SIGKILL), and the nodes follow their orchestrator's lifeline;
3. waits for it, polling the campaign's cancel :class:`distributed.Event` every
   :data:`POLL_S` (Dask's ``cancel()`` does not stop a running task): set, it stops the run as the
   guard would;
4. returns the run's record and, unless the workers write into the client's ``--out`` themselves
   (``shared``), the run directory as an uncompressed tar (the bag is compressed already), which
   the client unpacks under ``--out/runs/``. The worker's copy (under its ``local_directory``) is
   removed.

A run that fails for its own reasons returns a failed record (its one-line fault) and is never
retried; only a worker's death makes Dask start the task again elsewhere.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import importlib.util
import io
import json
import logging
import os
import shutil
import signal
import subprocess
import sys
import tarfile
import time
import uuid
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from wave_bringup import stop as stop_request
from wave_bringup.landing import LandingLimits
from wave_bringup.matrix import (
    RunRecord,
    RunSpec,
    _one_line,
    new_record,
    reusable,
    run_one,
)
from wavecomp_common.guard import start_guard

#: the worker resource one run holds: a worker advertising ``graph=1`` runs one graph at a time
RESOURCE = 'graph'
#: the scheduler event topic of task starts and ends (``client.get_events``)
TOPIC = 'wavecomp-run'
#: how often a running task looks at the cancel event, and the client at its futures [s]
POLL_S = 0.5
#: the most times one run is started (a first start and one retry after a worker's death)
MAX_ATTEMPTS = 2
#: wall time a cancelled run gets for its orderly stop after SIGINT, then after SIGTERM [s]
CANCEL_WAIT_S = (30.0, 5.0)
#: wall time the client waits, after a Ctrl-C, for the cancelled tasks to stop their runs [s]
CANCEL_GRACE_S = 45.0


class CampaignError(RuntimeError):
    """The cluster cannot run the campaign (no scheduler at the address, no worker with the
    ``graph`` resource)."""


@dataclass(frozen=True)
class Job:
    """What one task gets: plain, picklable data (the worker may be on another machine)."""

    spec: RunSpec
    config: dict[str, Any]  # the run's resolved config (config_dict), rebuilt on the worker
    campaign: str  # the campaign's id: its cancel event, its scratch directory on a worker
    runs_dir: str | None  # shared: the client's --out/runs (absolute); None: the worker's scratch
    limits: dict[str, Any]
    report: bool
    frames: bool
    submitted: float  # wall clock (time.time) at submission


def cancel_event_name(campaign: str) -> str:
    return f'wavecomp-cancel-{campaign}'


# ----------------------------------------------------------------------------- worker side
def _starts(client: Any, campaign: str, run_id: str) -> int:
    events = client.get_events(TOPIC)
    return sum(
        1
        for _t, msg in events
        if msg.get('campaign') == campaign
        and msg.get('run_id') == run_id
        and msg.get('what') == 'start'
    )


def _stop_group(proc: subprocess.Popen[bytes], waits: Sequence[float]) -> str:
    """Stop the run's session as an orderly stop would: SIGINT, SIGTERM, then SIGKILL."""
    for sig, wait_s in zip((signal.SIGINT, signal.SIGTERM), waits, strict=False):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return 'already gone'
        try:
            proc.wait(timeout=wait_s)
            return f'stopped by {sig.name}'
        except subprocess.TimeoutExpired:
            pass
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()
    return 'killed (SIGKILL)'


def _tar(run_dir: Path) -> bytes:
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode='w') as tar:
        tar.add(run_dir, arcname=run_dir.name)
    return buf.getvalue()


def run_task(job: Job) -> tuple[dict[str, Any], bytes | None]:
    """Run one campaign run on this Dask worker (see the module docstring); never raises for a
    run's own failure."""
    from distributed import Event, get_client, get_worker  # lazy: only inside a Dask worker

    t_task = time.time()
    worker = get_worker()
    client = get_client()
    spec = job.spec
    done = _starts(client, job.campaign, spec.run_id)
    local = Path(worker.local_directory) / 'wavecomp' / job.campaign  # the task's files
    runs_dir = Path(job.runs_dir) if job.runs_dir else local / 'runs'
    rec = new_record(spec, runs_dir / spec.run_id)
    rec.worker = worker.address
    if done >= MAX_ATTEMPTS:
        rec.fault = f'not started again: the worker running it died {done} times'
        rec.attempts = done
        return asdict(rec), None
    worker.log_event(
        TOPIC,
        {
            'campaign': job.campaign,
            'run_id': spec.run_id,
            'what': 'start',
            'worker': worker.address,
        },
    )
    runs_dir.mkdir(parents=True, exist_ok=True)
    run_dir = runs_dir / spec.run_id
    if run_dir.exists():  # what a run whose worker died left: the client asked for it again
        shutil.rmtree(run_dir)
    scratch = local / 'tasks'
    scratch.mkdir(parents=True, exist_ok=True)
    job_file = scratch / f'{spec.run_id}.job.json'
    result_file = scratch / f'{spec.run_id}.result.json'
    log_file = scratch / f'{spec.run_id}.log'
    result_file.unlink(missing_ok=True)
    payload = {
        'spec': asdict(spec),
        'config': job.config,
        'runs_dir': str(runs_dir),
        'limits': job.limits,
        'report': job.report,
        'frames': job.frames,
        'executor': {'engine': 'dask', 'worker': worker.address},
        'task_started': t_task,
        'submitted': job.submitted,
    }
    job_file.write_text(json.dumps(payload, default=float))
    read_end, write_end = os.pipe()
    cancel = Event(cancel_event_name(job.campaign), client=client)
    cancelled = ''
    try:
        with log_file.open('ab') as log:
            proc = subprocess.Popen(
                [
                    sys.executable,
                    '-m',
                    'wave_bringup.campaign',
                    'task',
                    str(job_file),
                    str(result_file),
                ],
                stdout=log,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                start_new_session=True,
            )
        guard = start_guard(proc.pid, read_end, f'campaign task {spec.run_id}', dict(os.environ))
        os.close(read_end)
        read_end = -1
        while True:
            try:
                proc.wait(timeout=POLL_S)
                break
            except subprocess.TimeoutExpired:
                pass
            if cancel.is_set():
                cancelled = _stop_group(proc, CANCEL_WAIT_S)
                break
        try:
            guard.wait(timeout=10.0)  # it sees the run's exit at once
        except subprocess.TimeoutExpired:
            guard.kill()
    finally:
        if read_end >= 0:
            os.close(read_end)
        os.close(write_end)
        worker.log_event(TOPIC, {'campaign': job.campaign, 'run_id': spec.run_id, 'what': 'end'})
    try:
        out = json.loads(result_file.read_text())
    except (OSError, ValueError):
        tail = (
            log_file.read_text(errors='replace').strip().splitlines()[-3:]
            if log_file.exists()
            else []
        )
        out = asdict(rec)
        out['fault'] = (
            f'cancelled: the run was {cancelled}'
            if cancelled
            else f'the run process exited with code {proc.returncode} without a result'
            + (f': {" / ".join(tail)}' if tail else '')
        )
    out['worker'] = worker.address
    if cancelled:
        out['status'], out['fault'] = 'failed', f'cancelled: the run was {cancelled}'
    blob = None
    if not job.runs_dir and run_dir.exists():
        blob = _tar(run_dir)
        shutil.rmtree(run_dir, ignore_errors=True)
    for f in (job_file, result_file):
        f.unlink(missing_ok=True)
    if out.get('status') == 'ok':
        log_file.unlink(missing_ok=True)  # a failed run's task log stays, for whoever looks
    for d in (scratch, runs_dir if not job.runs_dir else None, local):
        if d is not None:
            try:
                d.rmdir()  # only if empty: another task of the campaign may be using it
            except OSError:
                pass
    return out, blob


def task_main(job_file: Path, result_file: Path) -> int:
    """The run process of a task: one :func:`run_one` (run, score, report), its record written to
    ``result_file`` (SIGINT/SIGTERM: the orderly stop of ``wavecomp run``)."""
    from wave_bringup.config import build_config  # lazy: the task's own process
    from wave_bringup.experiment import run_experiment  # lazy: rclpy only in the run process

    job = json.loads(job_file.read_text())
    t_run = time.time()
    spec_d = job['spec']
    spec = RunSpec(
        spec_d['predictor'],
        spec_d['sea_state'],
        int(spec_d['seed']),
        tuple((k, v) for k, v in spec_d['sweep']),
    )
    cfg = build_config(job['config'])
    runner = functools.partial(run_experiment, executor=job['executor'])
    rec = run_one(
        spec,
        cfg,
        Path(job['runs_dir']),
        LandingLimits(**job['limits']),
        report=job['report'],
        frames=job['frames'],
        runner=runner,
    )
    out = asdict(rec)
    out['timing'] = {
        'submitted_to_task_s': job['task_started'] - job['submitted'],
        'task_to_run_s': t_run - job['task_started'],
    }
    tmp = result_file.with_suffix('.tmp')
    tmp.write_text(json.dumps(out, default=float))
    tmp.replace(result_file)
    return 0


# ----------------------------------------------------------------------------- client side
def _graph_workers(client: Any) -> list[str]:
    info = client.scheduler_info(n_workers=-1)
    return [a for a, w in info.get('workers', {}).items() if w.get('resources', {}).get(RESOURCE)]


def _record_from(out: Mapping[str, Any]) -> RunRecord:
    fields = set(RunRecord.__dataclass_fields__)
    rec = RunRecord(**{k: v for k, v in out.items() if k in fields})
    return rec


def _unpack(blob: bytes, runs_dir: Path) -> None:
    with tarfile.open(fileobj=io.BytesIO(blob), mode='r') as tar:
        tar.extractall(runs_dir, filter='data')


@dataclass
class ClusterInfo:
    """How the campaign ran: for the table's notes and metrics."""

    engine: str  # 'dask'
    scheduler: str
    local: bool
    workers: list[str]
    dashboard: str | None
    shared: bool


def _open_cluster(scheduler: str | None, jobs: int) -> tuple[Any, Any | None]:
    """A Client, and the LocalCluster it owns (None for ``--scheduler``)."""
    import dask  # lazy: the campaign engine only
    from distributed import Client, LocalCluster  # lazy: as above

    if scheduler:
        try:
            client = Client(scheduler, timeout=20)
        except (OSError, TimeoutError) as exc:
            raise CampaignError(
                f'--scheduler {scheduler}: no Dask scheduler answers ({exc})'
            ) from None
        return client, None
    dashboard = '127.0.0.1:0' if importlib.util.find_spec('bokeh') else None
    with dask.config.set({'distributed.scheduler.allowed-failures': MAX_ATTEMPTS - 1}):
        cluster = LocalCluster(
            n_workers=jobs,
            threads_per_worker=1,
            processes=True,
            resources={RESOURCE: 1},
            host='127.0.0.1',
            dashboard_address=dashboard,
            silence_logs=logging.ERROR,
        )
    return Client(cluster), cluster


def run_campaign(
    specs: Sequence[RunSpec],
    make_cfg: Callable[[RunSpec], Any],
    out: Path,
    *,
    scheduler: str | None = None,
    jobs: int = 1,
    shared: bool | None = None,
    limits: LandingLimits | None = None,
    report: bool = True,
    frames: bool = True,
    resume: bool = False,
    progress: bool = True,
    say: Callable[[str], None] = lambda _m: None,
) -> tuple[list[RunRecord], ClusterInfo]:
    """Run every spec as a Dask task; the records in spec order, and how the campaign ran.

    ``shared`` (default: True on the embedded LocalCluster, False with ``scheduler``): the
    workers write each run straight into ``out/runs`` (the same path must be theirs); else each
    run is written under the worker's local directory and streamed back. Raises CampaignError
    when the cluster cannot run graphs.
    """
    from distributed import Event  # lazy: the campaign engine only
    from distributed.scheduler import KilledWorker  # lazy: as above

    from wave_bringup.config import config_dict  # lazy: as load_config's users

    limits = limits or LandingLimits()
    out = out.resolve()
    runs_dir = out / 'runs'
    runs_dir.mkdir(parents=True, exist_ok=True)
    shared = scheduler is None if shared is None else shared
    campaign = uuid.uuid4().hex[:12]
    log = out / 'runs.jsonl'
    results: dict[RunSpec, RunRecord] = {}

    def keep(spec: RunSpec, rec: RunRecord) -> None:
        results[spec] = rec
        with log.open('a') as fh:
            fh.write(json.dumps(asdict(rec), default=float) + '\n')

    jobs_to_run: list[tuple[RunSpec, Job]] = []
    for spec in specs:
        try:
            cfg = make_cfg(spec)
        except Exception as exc:  # noqa: BLE001 - e.g. ConfigError for this predictor/sea
            keep(spec, new_record(spec, runs_dir / spec.run_id, f'configuration: {_one_line(exc)}'))
            continue
        run_dir = runs_dir / spec.run_id
        if resume and reusable(run_dir, cfg) is not None:
            keep(
                spec,
                run_one(spec, cfg, runs_dir, limits, report=report, frames=frames, resume=True),
            )
            continue
        if run_dir.exists():
            shutil.rmtree(run_dir)  # resume: failed, interrupted, or of another config or code
        job = Job(
            spec,
            config_dict(cfg),
            campaign,
            str(runs_dir) if shared else None,
            asdict(limits),
            report,
            frames,
            0.0,
        )
        jobs_to_run.append((spec, job))

    client, cluster = _open_cluster(scheduler, jobs)
    bar = None
    try:
        workers = _graph_workers(client)
        if not workers:
            if scheduler:
                try:
                    client.wait_for_workers(1, timeout=30)
                except (TimeoutError, OSError):
                    pass  # said below
                workers = _graph_workers(client)
            if not workers:
                raise CampaignError(
                    f'no worker of {client.scheduler.address} offers the resource {RESOURCE}=1: '
                    f'start workers with `dask worker {client.scheduler.address} --nthreads 1 '
                    f'--resources {RESOURCE}=1`'
                )
        info = ClusterInfo(
            'dask',
            client.scheduler.address,
            cluster is not None,
            workers,
            _dashboard(client, cluster is not None),
            shared,
        )
        if info.dashboard:
            say(f'wavecomp compare: Dask dashboard {info.dashboard}')
        say(
            f'wavecomp compare: {len(jobs_to_run)} runs on {len(workers)} Dask workers '
            f'({"an embedded LocalCluster" if cluster is not None else info.scheduler}); '
            + ('workers write into --out' if shared else 'run directories streamed back to --out')
        )
        if progress:
            bar = tqdm(total=len(specs), unit='run', desc='compare', file=sys.stderr)
            bar.update(len(results))
        cancel = Event(cancel_event_name(campaign), client=client)
        futures = {}
        for i, (spec, job) in enumerate(jobs_to_run):
            fut = client.submit(
                run_task,
                dataclasses.replace(job, submitted=time.time()),
                key=f'wavecomp-{campaign}-{spec.run_id}',
                resources={RESOURCE: 1},
                pure=False,
                priority=len(jobs_to_run)
                - i,  # in matrix order: early results cover every predictor
            )
            futures[fut] = spec
        pending = set(futures)
        failed = sum(r.status != 'ok' for r in results.values())
        while pending:
            if stop_request.requested() is not None:
                _cancel(client, cancel, campaign, futures, pending, results, runs_dir, say)
                break
            done = [f for f in pending if f.done()]
            if not done:
                time.sleep(POLL_S)
                continue
            pending.difference_update(done)
            for fut in done:
                spec = futures[fut]
                try:
                    got, blob = fut.result()
                    rec = _record_from(got)
                    if blob is not None:
                        if (runs_dir / spec.run_id).exists():
                            shutil.rmtree(runs_dir / spec.run_id)
                        _unpack(blob, runs_dir)
                    rec.run_dir = str(runs_dir / spec.run_id)
                    if rec.report:
                        rec.report = str(runs_dir / spec.run_id / 'report' / 'index.html')
                except KilledWorker as exc:
                    rec = new_record(
                        spec,
                        runs_dir / spec.run_id,
                        f'every worker that ran it died ({_one_line(exc)})',
                    )
                except Exception as exc:  # noqa: BLE001 - a task that raised: a failed run
                    rec = new_record(
                        spec,
                        runs_dir / spec.run_id,
                        f'task: {type(exc).__name__}: {_one_line(exc)}',
                    )
                rec.attempts = max(rec.attempts, _starts(client, campaign, spec.run_id), 1)
                keep(spec, rec)
                failed += rec.status != 'ok'
                if bar is not None:
                    bar.set_postfix_str(
                        f'{rec.run_id} {rec.status}, {failed} failed', refresh=False
                    )
                    bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        client.close()
        if cluster is not None:
            cluster.close()
    for spec in specs:
        if spec not in results:
            signum = stop_request.requested()
            why = f'interrupted by {signal.Signals(signum).name}' if signum else 'lost'
            results[spec] = new_record(spec, runs_dir / spec.run_id, f'not run: {why}')
    return [results[s] for s in specs], info


def _dashboard(client: Any, local: bool) -> str | None:
    """The Dask dashboard's address where there is one: it needs bokeh, which the embedded
    cluster has only if this environment has it (not a requirement here); a remote scheduler's is
    given as its own (it may have bokeh)."""
    if 'dashboard' not in client.scheduler_info(n_workers=0).get('services', {}):
        return None
    if local and importlib.util.find_spec('bokeh') is None:
        return None
    return str(client.dashboard_link)


def _cancel(
    client: Any,
    cancel: Any,
    campaign: str,
    futures: Mapping[Any, RunSpec],
    pending: set[Any],
    results: dict[RunSpec, RunRecord],
    runs_dir: Path,
    say: Callable[[str], None],
) -> None:
    """Ctrl-C: cancel every task, tell the running ones to stop their runs, and wait until every
    run that started has ended (no graph left on any worker)."""
    signum = stop_request.requested() or signal.SIGINT
    say(
        f'wavecomp compare: {signal.Signals(signum).name}: cancelling the tasks, stopping the runs going'
    )
    cancel.set()
    client.cancel(list(pending), force=True)
    end = time.monotonic() + CANCEL_GRACE_S
    while time.monotonic() < end:
        ours = [m for _t, m in client.get_events(TOPIC) if m.get('campaign') == campaign]
        starts = Counter(m['run_id'] for m in ours if m.get('what') == 'start')
        ends = Counter(m['run_id'] for m in ours if m.get('what') == 'end')
        if all(ends[r] >= n for r, n in starts.items()):
            break
        time.sleep(POLL_S)
    else:
        say(
            f'wavecomp compare: runs still stopping after {CANCEL_GRACE_S:g} s; their guards finish it'
        )
    name = signal.Signals(signum).name
    for fut in pending:
        spec = futures[fut]
        results[spec] = new_record(spec, runs_dir / spec.run_id, f'interrupted by {name}')


# ----------------------------------------------------------------------------------- CLI
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog='python -m wave_bringup.campaign',
        description='The run process of one campaign task (started by a Dask worker; not for people).',
    )
    sub = ap.add_subparsers(dest='cmd', required=True)
    t = sub.add_parser('task', help='run one job file, write its record')
    t.add_argument('job', type=Path)
    t.add_argument('result', type=Path)
    args = ap.parse_args(argv)
    return task_main(args.job, args.result)


if __name__ == '__main__':
    sys.exit(main())
