"""One experiment end to end: orchestrate the graph, score it from the bag, save metrics.json."""

from __future__ import annotations

import signal
import sys
import traceback
from pathlib import Path
from typing import Any

from wave_bringup import stop as stop_request
from wave_bringup.config import ExperimentConfig, config_hash
from wave_bringup.graph import LiveView, lead_time_parts
from wave_bringup.orchestrator import (
    Orchestrator,
    OrchestratorError,
    RunInterrupted,
    RunRefused,
    lead_time_budget,
    save_json,
)
from wave_bringup.provenance import LOCAL_EXECUTOR, code_version
from wave_bringup.report import compute_metrics, format_table, render_report
from wave_bringup.series import load_series
from wavecomp_common.contract import COMMANDS_OUT_OF_LIMITS


@stop_request.stop_on_signals()  # SIGINT/SIGTERM/SIGHUP: an orderly stop (main thread)
def run_experiment(
    cfg: ExperimentConfig,
    out_dir: Path,
    run_id: str | None = None,
    progress: bool = True,
    quiet: bool = False,
    extra_env: dict[str, str] | None = None,
    launch_prefix: dict[str, list[str]] | None = None,
    executor: dict[str, Any] | None = None,
    live: LiveView | None = None,
) -> dict[str, Any]:
    """Run ``cfg`` as a multi-process graph; returns the metrics dict with ``exit_code``.

    ``exit_code`` (``fault`` says why in one line, also the first line on stdout):

    - 0: the run finished and was safe;
    - 1: a node died or would not start, the graph was interfered with (a rogue publisher, a
      /clock jump), a node stopped answering, or sim time stalled;
    - 3: the run finished but the scoring failed;
    - 4: the run finished but was unsafe or degraded: leg commands out of limits reached the
      simulator (rejected there), deadline misses above ``run.max_miss_fraction``, or the
      predictor faulted (``metrics['predictor_faults']``);
    - 128 + N: stopped by signal N (SIGINT 130, SIGTERM 143, SIGHUP 129), in order.

    ``launch_prefix`` maps a node role to a command that execs the node (e.g.
    ``['ip', 'netns', 'exec', 'host_a']``). ``executor`` says where the run ran, recorded in
    metrics.json (default ``{'engine': 'local'}``; a campaign task gives its Dask worker), beside
    the code version and the config hash (what ``wavecomp compare --resume`` compares).
    ``live``: serve the run to Foxglove clients (wave_bringup.live_node); it changes nothing else.
    """
    orch = Orchestrator(
        cfg,
        out_dir,
        run_id=run_id,
        progress=progress,
        extra_env=extra_env,
        launch_prefix=launch_prefix,
        live=live,
    )
    say = (lambda *_a: None) if quiet else (lambda *a: print(*a, file=sys.stderr, flush=True))
    if orch.renamed_from:
        say(f'wavecomp: runs/{orch.renamed_from} exists: this run is {orch.run_id}')
    say(f'wavecomp: run {orch.run_id} on ROS_DOMAIN_ID {orch.domain.domain_id} -> {orch.run_dir}')
    disc = orch.discovery
    if disc['range'] != 'LOCALHOST' or disc['static_peers'] or 'environment_range_ignored' in disc:
        say(
            f'wavecomp: discovery range {disc["range"]}'
            + (f', static peers {disc["static_peers"]}' if disc['static_peers'] else '')
            + (
                f' (ROS_AUTOMATIC_DISCOVERY_RANGE={disc["environment_range_ignored"]} in the '
                'environment ignored: set run.discovery_range to widen it)'
                if 'environment_range_ignored' in disc
                else ''
            )
        )
    budget = lead_time_budget(cfg)
    say(
        f'wavecomp: lead time {budget["lead_time_s"] * 1e3:.4g} ms, the sum of the delays as applied:\n'
        + '\n'.join(f'  {line}' for line in budget['notes'])
    )
    metrics: dict[str, Any] = {
        'run_id': orch.run_id,
        'run_dir': str(orch.run_dir),
        'config_hash': config_hash(cfg),
        'code_version': code_version(),
        'executor': dict(executor or LOCAL_EXECUTOR),
        'lead_time': budget,
        'discovery': disc,
    }
    try:
        res = orch.run()
        metrics.update({'exit_code': 0, 'exit_codes': res.get('exit_codes', {})})
        signum = stop_request.requested()
        if signum is not None:  # arrived while the nodes were being stopped: still a stop
            raise RunInterrupted(signum)
    except RunInterrupted as exc:
        metrics.update(
            {
                'exit_code': stop_request.exit_code(exc.signum),
                'fault': str(exc),
                'interrupted': exc.signum,
                'sim_time_s': orch.result.get('sim_time_s'),
                'exit_codes': {r: p.returncode for r, p in orch.procs.items()},
            }
        )
        res = orch.result
    except (OrchestratorError, RuntimeError) as exc:
        metrics.update(
            {
                'exit_code': 2 if isinstance(exc, RunRefused) else 1,
                'fault': orch.fault or str(exc).splitlines()[0],
                'error': str(exc),
                'exit_codes': {r: p.returncode for r, p in orch.procs.items()},
            }
        )
        res = orch.result
        if 'fault_detected_monotonic' in res:
            metrics['fault_detected_monotonic'] = res['fault_detected_monotonic']
        print(f'wavecomp: run failed: {exc}', file=sys.stderr, flush=True)
    finally:
        orch.close()
    if 'fault_injected' in orch.result:  # issue 9: what the orchestrator injected, and when
        metrics['fault_injected'] = orch.result['fault_injected']
    if orch.result.get('rogue_publishers'):  # every stranger seen, not only the first
        metrics['rogue_publishers'] = orch.result['rogue_publishers']
    if orch.result.get('restarts'):  # nodes that died and were restarted (run.restart_dead_nodes)
        metrics['restarts'] = orch.result['restarts']
    for key in ('live_url', 'live_view_died'):  # --live: where it listened; if it went away
        if key in orch.result:
            metrics[key] = orch.result[key]
    metrics['process_usage'] = res.get('process_usage', {})
    if metrics['exit_code'] != 0:  # the simulator's counters say how far it got, and what it saw
        metrics['sim_stats'] = res.get('sim_stats')
    if res.get('recorder_killed'):
        metrics['bag_note'] = (
            f'recorder was killed: recover the bag with `wavecomp bag recover {orch.run_dir}`'
        )
        say(f'wavecomp: {metrics["bag_note"]}')
    said = False  # the verdict line printed (stdout, first)
    pst = res.get('predictor_status') or {}
    if int(
        pst.get('predictor_faults', 0) or 0
    ):  # issue 16: the predictor raised or returned garbage
        metrics['predictor_faults'] = {
            'count': int(pst['predictor_faults']),
            'first': pst.get('predictor_fault_first'),
            'last': pst.get('predictor_fault_last'),
        }
    if metrics['exit_code'] == 0:
        verdict = outcome_fault(cfg, res.get('sim_stats') or {}, pst)
        if verdict:
            metrics.update({'exit_code': 4, 'fault': verdict})
    if metrics['exit_code'] in (0, 4) and cfg.run.record:
        try:
            series = load_series(orch.run_dir, use_cache=False)
            metrics.update(
                compute_metrics(
                    series, cfg, lead_time_parts(cfg), res.get('sim_stats'), res.get('wall_time_s')
                )
            )
            metrics['startup_wall_s'] = res.get('startup_wall_s')
            if not quiet:
                print(verdict_line(metrics), flush=True)
                print(format_table(metrics), flush=True)
                said = True
        except Exception as exc:  # noqa: BLE001 - report, keep the run directory
            if metrics['exit_code'] == 0:  # an unsafe verdict (4) stands
                metrics.update({'exit_code': 3, 'fault': f'scoring failed: {exc}'})
            traceback.print_exc()
    elif metrics['exit_code'] in (0, 4):
        metrics['sim_stats'] = res.get('sim_stats')
        metrics['wall_time_s'] = res.get('wall_time_s')
    signum = stop_request.requested()
    if signum is not None and 'interrupted' not in metrics:  # came while scoring: still a stop
        metrics.update(
            {
                'exit_code': stop_request.exit_code(signum),
                'fault': f'interrupted by {signal.Signals(signum).name} (after the run had '
                'finished: its metrics are complete)',
                'interrupted': signum,
            }
        )
    if not said and (not quiet or metrics['exit_code'] != 0):
        print(verdict_line(metrics), flush=True)
    if not orch.owns_run_dir:  # refused before the run directory was made: nothing to write
        return metrics
    save_json(orch.run_dir / 'metrics.json', metrics)
    say(f'wavecomp: metrics {orch.run_dir / "metrics.json"}')
    if metrics['exit_code'] == 0 and cfg.run.record and cfg.run.report:
        try:
            page = render_report(orch.run_dir)
            metrics['report'] = str(page)
            save_json(orch.run_dir / 'metrics.json', metrics)
            say(f'wavecomp: report {page}')
        except Exception as exc:  # noqa: BLE001 - the run and its bag stand; say what failed
            metrics['report_error'] = str(exc)
            save_json(orch.run_dir / 'metrics.json', metrics)
            print(
                f'wavecomp: report failed: {exc} (render again with `wavecomp report {orch.run_dir}`)',
                file=sys.stderr,
                flush=True,
            )
    return metrics


def outcome_fault(
    cfg: ExperimentConfig, sim_stats: dict[str, Any], predictor_status: dict[str, Any] | None = None
) -> str | None:
    """Why a finished run is unsafe or degraded (exit 4), from wave_sim's final counters and the
    predictor node's last /diagnostics; or None.

    ``commands_out_of_limits``: leg commands outside the leg limits that reached the simulator
    (wave_sim rejected them and held the last good one; the controller never sends one, so
    somebody else did). Deadline misses above ``run.max_miss_fraction`` of the ticks: the loop
    ran on held commands too often to be a result. ``predictor_faults``: the predictor raised in
    update/predict or returned a malformed forecast (its node answered those ticks by coasting or
    with empty Paths), so the run does not measure that predictor.
    """
    bad = int(sim_stats.get(COMMANDS_OUT_OF_LIMITS, 0) or 0)
    if bad:
        return f'{bad} leg commands out of limits reached wave_sim (rejected there, last good held)'
    ticks = int(sim_stats.get('ticks', 0) or 0)
    misses = int(sim_stats.get('deadline_misses', 0) or 0)
    if ticks and misses / ticks > cfg.run.max_miss_fraction:
        return (
            f'{misses} deadline misses in {ticks} ticks ({100.0 * misses / ticks:.1f} %) exceed '
            f'run.max_miss_fraction {cfg.run.max_miss_fraction:g}'
        )
    faults = int((predictor_status or {}).get('predictor_faults', 0) or 0)
    if faults:
        return (
            f'the predictor faulted {faults} times (first: '
            f'{(predictor_status or {}).get("predictor_fault_first")}); those ticks were answered '
            'by coasting or with empty Paths, so the run does not measure it'
        )
    return None


def verdict_line(metrics: dict[str, Any]) -> str:
    """The first line a person reads: OK, or FAILED with the exit code and the one-line cause."""
    code = int(metrics.get('exit_code', 1))
    if code == 0:
        return f'wavecomp: run {metrics.get("run_id")} OK'
    return f'wavecomp: run {metrics.get("run_id")} FAILED (exit {code}): {metrics.get("fault")}'
