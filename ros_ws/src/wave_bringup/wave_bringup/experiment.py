"""One experiment end to end: orchestrate the graph, score it from the bag, save metrics.json."""

from __future__ import annotations

import sys
import traceback
from pathlib import Path
from typing import Any

from wave_bringup.config import ExperimentConfig
from wave_bringup.graph import lead_time_parts
from wave_bringup.metrics import compute_metrics, format_table
from wave_bringup.orchestrator import Orchestrator, OrchestratorError, lead_time_budget, save_json
from wave_bringup.series import load_series


def run_experiment(
    cfg: ExperimentConfig,
    out_dir: Path,
    run_id: str | None = None,
    progress: bool = True,
    quiet: bool = False,
    extra_env: dict[str, str] | None = None,
    launch_prefix: dict[str, list[str]] | None = None,
) -> dict[str, Any]:
    """Run ``cfg`` as a multi-process graph; returns the metrics dict with ``exit_code``.

    ``exit_code`` is 0 on success, 1 if a node died or would not start (``fault`` says which,
    in one line), 3 if the run finished but the scoring failed. ``launch_prefix`` maps a node role
    to a command that execs the node (e.g. ``['ip', 'netns', 'exec', 'host_a']``).
    """
    orch = Orchestrator(
        cfg,
        out_dir,
        run_id=run_id,
        progress=progress,
        extra_env=extra_env,
        launch_prefix=launch_prefix,
    )
    say = (lambda *_a: None) if quiet else (lambda *a: print(*a, file=sys.stderr, flush=True))
    say(f'wavecomp: run {orch.run_id} on ROS_DOMAIN_ID {orch.domain.domain_id} -> {orch.run_dir}')
    budget = lead_time_budget(cfg)
    say(
        f'wavecomp: lead time {budget["lead_time_s"] * 1e3:.4g} ms, the sum of the delays as applied:\n'
        + '\n'.join(f'  {line}' for line in budget['notes'])
    )
    metrics: dict[str, Any] = {
        'run_id': orch.run_id,
        'run_dir': str(orch.run_dir),
        'lead_time': budget,
    }
    try:
        res = orch.run()
        metrics.update({'exit_code': 0, 'exit_codes': res.get('exit_codes', {})})
    except (OrchestratorError, RuntimeError) as exc:
        metrics.update(
            {
                'exit_code': 1,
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
    if orch.result.get('restarts'):  # nodes that died and were restarted (run.restart_dead_nodes)
        metrics['restarts'] = orch.result['restarts']
    metrics['process_usage'] = res.get('process_usage', {})
    if res.get('recorder_killed'):
        metrics['bag_note'] = (
            f'recorder was killed: recover the bag with `wavecomp bag recover {orch.run_dir}`'
        )
        say(f'wavecomp: {metrics["bag_note"]}')
    if metrics['exit_code'] == 0 and cfg.run.record:
        try:
            series = load_series(orch.run_dir, use_cache=False)
            metrics.update(
                compute_metrics(
                    series, cfg, lead_time_parts(cfg), res.get('sim_stats'), res.get('wall_time_s')
                )
            )
            metrics['startup_wall_s'] = res.get('startup_wall_s')
            if not quiet:
                print(format_table(metrics), flush=True)
        except Exception as exc:  # noqa: BLE001 - report, keep the run directory
            metrics.update({'exit_code': 3, 'fault': f'scoring failed: {exc}'})
            traceback.print_exc()
    elif metrics['exit_code'] == 0:
        metrics['sim_stats'] = res.get('sim_stats')
        metrics['wall_time_s'] = res.get('wall_time_s')
    save_json(orch.run_dir / 'metrics.json', metrics)
    say(f'wavecomp: metrics {orch.run_dir / "metrics.json"}')
    if metrics['exit_code'] == 0 and cfg.run.record and cfg.run.report:
        try:
            from wave_bringup.report import render_report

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
