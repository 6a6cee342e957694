"""``wavecomp compare``: matrix parsing, the table (every cell, failures kept), and a real small matrix.

The fast tests run the matrix machinery (threads, scoring from the bag, reports, tables) with a
runner that synthesises each run's directory like test_report.make_run (a real MCAP bag); the
slow test runs 2 predictors × 1 sea state × 2 seeds through the real multi-process graph.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import math
import os
import shutil
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from wave_bringup.compare import (
    COLUMNS,
    CompareError,
    RunRecord,
    RunSpec,
    _pm,
    compare_main,
    matrix,
    parse_predictors,
    parse_sea_states,
    parse_seeds,
    run_matrix,
    summarise,
    write_tables,
)
from wave_bringup.landing import LandingLimits

_spec = importlib.util.spec_from_file_location(
    'wavecomp_test_report', Path(__file__).with_name('test_report.py')
)
test_report = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(test_report)


def test_parse_matrix_arguments() -> None:
    assert parse_seeds('1-5') == [1, 2, 3, 4, 5]
    assert parse_seeds('3,1, 2-3,8') == [1, 2, 3, 8]
    for bad in ('5-1', 'a', '', '1-x'):
        with pytest.raises(CompareError, match='seed'):
            parse_seeds(bad)
    with pytest.raises(CompareError, match='more than 10000 seeds'):  # refused before it is built
        parse_seeds('1-100000000')
    with pytest.raises(CompareError, match=r'outside the seeds allowed, \[0, 2147483647\]'):
        parse_seeds('2147483648')
    assert parse_seeds('2147483647') == [2147483647]
    assert parse_sea_states('3,4,5') == ['beaufort_3', 'beaufort_4', 'beaufort_5']
    assert parse_sea_states('b4, wmo_3,beaufort_4') == ['beaufort_4', 'wmo_3']
    with pytest.raises(CompareError, match='not a sea preset'):
        parse_sea_states('12')
    assert parse_predictors('oracle, ar,oracle') == ['oracle', 'ar']
    with pytest.raises(CompareError, match='not a predictor'):
        parse_predictors('kalman')
    specs = matrix(['a', 'b'], ['s1'], [1, 2])
    assert [s.run_id for s in specs] == ['a_s1_s1', 'b_s1_s1', 'a_s1_s2', 'b_s1_s2']


def _rec(pred: str, sea: str, seed: int, status: str = 'ok', **values: float) -> RunRecord:
    return RunRecord(
        pred,
        sea,
        seed,
        f'{pred}_{sea}_s{seed}',
        f'/x/{pred}_{sea}_s{seed}',
        status,
        '' if status == 'ok' else 'node hinf_filter died with exit code -9',
        dict(values),
    )


def test_cells_are_mean_and_sample_std_of_the_runs_that_ran() -> None:
    recs = [
        _rec('ar', 'b4', 1, heave_reduction_pct=80.0),
        _rec('ar', 'b4', 2, heave_reduction_pct=90.0),
        _rec('ar', 'b4', 3, 'failed'),
        _rec('oracle', 'b4', 1, heave_reduction_pct=95.0),
        _rec('oracle', 'b4', 2, 'failed'),
        _rec('persistence', 'b4', 1, 'failed'),
    ]
    cells = summarise(recs, ['ar', 'oracle', 'persistence'], ['b4'])
    by = {c.predictor: c for c in cells}
    assert (by['ar'].n_ok, by['ar'].n) == (2, 3)
    assert by['ar'].mean['heave_reduction_pct'] == 85.0
    assert by['ar'].std['heave_reduction_pct'] == pytest.approx(math.sqrt(50.0))  # ddof = 1
    assert math.isnan(by['oracle'].std['heave_reduction_pct'])  # one run: no std
    assert (by['persistence'].n_ok, by['persistence'].n) == (0, 1)
    assert math.isnan(by['persistence'].mean['heave_reduction_pct'])
    assert _pm(85.0, math.sqrt(50.0)) == '85.0 ± 7.1' and _pm(0.05123, 0.0031) == '0.0512 ± 0.0031'
    assert _pm(95.0, math.nan) == '95.0' and _pm(math.nan, math.nan) == '—'


@pytest.fixture(scope='module')
def synthetic_matrix(
    tmp_path_factory: pytest.TempPathFactory,
) -> tuple[Path, list[RunRecord], list[Any]]:
    """2 predictors × 1 sea state × 2 seeds through run_matrix (2 jobs), plus a failed and a crashing run."""
    from wave_bringup.config import build_config, config_hash
    from wave_bringup.provenance import code_version

    out = tmp_path_factory.mktemp('compare')

    def make_cfg(spec: RunSpec) -> Any:
        return build_config(
            {
                'run': {
                    'predictor': spec.predictor,
                    'seed': spec.seed,
                    'duration_s': 8.0,
                    'warmup_s': 2.0,
                },
                'sea': {'preset': spec.sea_state},
            }
        )

    def runner(
        cfg: Any, runs_dir: Path, run_id: str, progress: bool, quiet: bool
    ) -> dict[str, Any]:
        if cfg.run.predictor == 'ar' and cfg.run.seed == 2:
            return {
                'exit_code': 1,
                'fault': 'node hinf_filter died with exit code -9\nlast log lines ...',
            }
        if cfg.run.predictor == 'ar' and cfg.run.seed == 3:
            raise RuntimeError('graph not up after 60 s: missing node wave_sim')
        run_dir = test_report.make_run(
            runs_dir / run_id,
            duration_s=cfg.run.duration_s,
            warmup_s=cfg.run.warmup_s,
            seed=cfg.run.seed,
            predictor=cfg.run.predictor,
            sea=cfg.sea.preset,
        )
        metrics = json.loads((run_dir / 'metrics.json').read_text())
        # what run_experiment stamps on every run (what --resume compares)
        metrics.update({'config_hash': config_hash(cfg), 'code_version': code_version()})
        (run_dir / 'metrics.json').write_text(json.dumps(metrics))
        return metrics

    specs = matrix(['oracle', 'ar'], ['beaufort_5'], [1, 2, 3])
    records = run_matrix(
        specs,
        make_cfg,
        out,
        jobs=2,
        limits=LandingLimits(),
        report=True,
        frames=False,
        progress=False,
        runner=runner,
    )
    cells = summarise(records, ['oracle', 'ar'], ['beaufort_5'])
    meta = {
        'created': 'test',
        'predictors': ['oracle', 'ar'],
        'sea_states': ['beaufort_5'],
        'seeds': [1, 2, 3],
        'duration_s': 8.0,
        'warmup_s': 2.0,
        'landing_limits': asdict(LandingLimits()),
    }
    write_tables(cells, records, out, meta)
    return out, records, cells


def test_table_has_every_cell_and_keeps_failed_runs(
    synthetic_matrix: tuple[Path, list[RunRecord], list[Any]],
) -> None:
    out, records, cells = synthetic_matrix
    status = {r.run_id: r.status for r in records}
    assert status == {
        'oracle_beaufort_5_s1': 'ok',
        'ar_beaufort_5_s1': 'ok',
        'oracle_beaufort_5_s2': 'ok',
        'ar_beaufort_5_s2': 'failed',
        'oracle_beaufort_5_s3': 'ok',
        'ar_beaufort_5_s3': 'failed',
    }
    faults = {r.run_id: r.fault for r in records if r.status != 'ok'}
    assert faults['ar_beaufort_5_s2'] == 'node hinf_filter died with exit code -9'
    assert (
        faults['ar_beaufort_5_s3'] == 'RuntimeError: graph not up after 60 s: missing node wave_sim'
    )

    with (out / 'compare.csv').open() as fh:
        rows = list(csv.DictReader(fh))
    assert [(r['predictor'], r['sea_state'], r['n_ok'], r['n_runs']) for r in rows] == [
        ('oracle', 'beaufort_5', '3', '3'),
        ('ar', 'beaufort_5', '1', '3'),
    ]
    keys = [k for k, _h, _g in COLUMNS]
    ok = [r for r in records if r.predictor == 'oracle']
    for k in keys:  # every value of every successful run is finite, the cell is their mean ± std
        vals = np.array([r.values[k] for r in ok])
        assert np.all(np.isfinite(vals)), k
        assert float(rows[0][f'{k}_mean']) == pytest.approx(vals.mean(), rel=1e-5, abs=1e-9)
        assert float(rows[0][f'{k}_std']) == pytest.approx(vals.std(ddof=1), rel=1e-5, abs=1e-9)
    assert rows[1]['failed_seeds'] == '2 3' and rows[1]['heave_reduction_pct_std'] == 'nan'
    # the values are the run's own metrics and landing window
    r1 = next(r for r in records if r.run_id == 'oracle_beaufort_5_s1')
    saved = json.loads((Path(r1.run_dir) / 'metrics.json').read_text())
    assert r1.values['heave_reduction_pct'] == saved['reduction_pct']['heave']
    report_summary = json.loads((Path(r1.run_dir) / 'report' / 'summary.json').read_text())
    assert r1.values['landing_pad_pct'] == report_summary['landing']['pad']['inside_pct']

    md = (out / 'compare.md').read_text()
    html = (out / 'compare.html').read_text()
    for r in records:
        if r.status == 'ok':  # each cell links to its runs' reports
            link = f'runs/{r.run_id}/report/index.html'
            assert (out / link).exists()
            assert f'({link})' in md and f'href="{link}"' in html
        else:
            assert r.run_id in md and r.fault in md and r.run_id in html
    assert '| ar | beaufort_5 | 1/3 |' in md and '## Failed runs' in md
    runs_rows = list(csv.DictReader((out / 'runs.csv').open()))
    assert len(runs_rows) == 6 and sum(r['status'] == 'failed' for r in runs_rows) == 2
    assert len((out / 'runs.jsonl').read_text().splitlines()) == 6
    data = json.loads((out / 'compare.json').read_text())
    assert len(data['cells']) == 2 and len(data['runs']) == 6


def test_resume_reuses_finished_runs(
    synthetic_matrix: tuple[Path, list[RunRecord], list[Any]],
) -> None:
    from wave_bringup.compare import run_one
    from wave_bringup.config import build_config

    out, records, _cells = synthetic_matrix
    spec = RunSpec('oracle', 'beaufort_5', 1)
    cfg = build_config(
        {
            'run': {'predictor': 'oracle', 'seed': 1, 'duration_s': 8.0, 'warmup_s': 2.0},
            'sea': {'preset': 'beaufort_5'},
        }
    )

    def never(*_a: Any, **_k: Any) -> dict[str, Any]:
        raise AssertionError('a finished run must not run again')

    again = run_one(spec, cfg, out / 'runs', LandingLimits(), resume=True, runner=never)
    first = next(r for r in records if r.run_id == spec.run_id)
    assert again.reused and again.status == 'ok' and again.values == first.values
    clash = run_one(spec, cfg, out / 'runs', LandingLimits(), resume=False, runner=never)
    assert clash.status == 'failed' and 'exists' in clash.fault


def test_resume_runs_again_what_another_config_or_code_version_made(
    synthetic_matrix: tuple[Path, list[RunRecord], list[Any]], tmp_path: Path
) -> None:
    """--resume keeps a finished run only with the campaign's config hash and code version."""
    from wave_bringup.config import build_config
    from wave_bringup.matrix import reusable

    out, _records, _cells = synthetic_matrix
    run_dir = tmp_path / 'oracle_beaufort_5_s1'
    shutil.copytree(out / 'runs' / 'oracle_beaufort_5_s1', run_dir)
    same = {'predictor': 'oracle', 'seed': 1, 'duration_s': 8.0, 'warmup_s': 2.0}
    cfg = build_config({'run': same, 'sea': {'preset': 'beaufort_5'}})
    assert reusable(run_dir, cfg) is not None
    longer = build_config({'run': {**same, 'duration_s': 9.0}, 'sea': {'preset': 'beaufort_5'}})
    assert reusable(run_dir, longer) is None, 'another config was kept'
    metrics = json.loads((run_dir / 'metrics.json').read_text())
    metrics['code_version'] = {'git_commit': '0' * 40, 'git_dirty': False}
    (run_dir / 'metrics.json').write_text(json.dumps(metrics))
    assert reusable(run_dir, cfg) is None, 'another code version was kept'


def test_compare_cli_help_and_bad_arguments(capsys: pytest.CaptureFixture[str]) -> None:
    from wave_bringup.cli import main

    with pytest.raises(SystemExit) as e:
        main(['compare', '--help'])
    assert e.value.code == 0
    text = capsys.readouterr().out
    for flag in (
        '--predictors',
        '--sea-states',
        '--seeds',
        '--jobs',
        '--duration',
        '--warmup',
        '--out',
        '--config',
    ):
        assert flag in text
    assert main(['compare', '--predictors', 'kalman']) == 2
    assert 'not a predictor' in capsys.readouterr().err
    assert main(['compare', '--seeds', '9-1']) == 2


@pytest.mark.multiprocess
def test_small_real_matrix(tmp_path: Path) -> None:
    """2 predictors × 1 sea state × 2 swept actuator delays, 6 s each, through the real graph on
    the default engine (an embedded Dask LocalCluster of 2 workers; ~40 s): finite numbers in
    every column, a column for the swept key, every report, and every run's metrics.json saying
    which worker ran it and with which code (tests/test_campaign.py: the other engines)."""
    from wave_bringup.compare import compare_main

    out = tmp_path / 'cmp'
    code = compare_main(
        [
            *('--predictors', 'persistence,fft_kalman', '--sea-states', '4', '--seeds', '1'),
            *('--sweep', 'actuator.delay_s=0.1,0.2', '--duration', '6', '--warmup', '2'),
            *('--jobs', '2', '--out', str(out), '--no-frames', '--quiet'),
        ]
    )
    runs = list(csv.DictReader((out / 'runs.csv').open())) if (out / 'runs.csv').exists() else []
    assert code == 0, [
        (r['run_id'], r['fault']) for r in runs if r['status'] != 'ok'
    ] or f'exit code {code}'
    rows = list(csv.DictReader((out / 'compare.csv').open()))
    cells = [(r['predictor'], r['sea_state'], r['actuator.delay_s'], r['n_ok']) for r in rows]
    assert cells == [
        ('persistence', 'beaufort_4', '0.1', '1'),
        ('fft_kalman', 'beaufort_4', '0.1', '1'),
        ('persistence', 'beaufort_4', '0.2', '1'),
        ('fft_kalman', 'beaufort_4', '0.2', '1'),
    ]
    for row in rows:
        for k, _h, _g in COLUMNS:
            assert math.isfinite(float(row[f'{k}_mean'])), (row['predictor'], k)
    for r in runs:
        assert (out / r['report']).exists()
        run_dir = out / 'runs' / r['run_id']
        metrics = json.loads((run_dir / 'metrics.json').read_text())
        assert metrics['executor'] == {'engine': 'dask', 'worker': r['worker']}
        assert r['worker'].startswith('tcp://127.0.0.1:') and r['attempts'] == '1'
        assert set(metrics['code_version']) & {'git_commit', 'packages'}
        assert f'delay_s: {r["actuator.delay_s"]}' in (run_dir / 'config.yaml').read_text()
    meta = json.loads((out / 'compare.json').read_text())['meta']
    assert meta['executor']['engine'] == 'dask' and meta['executor']['local_cluster'] is True
    assert meta['sweeps'] == {'actuator.delay_s': [0.1, 0.2]}


def test_a_stop_signal_ends_the_campaign_after_the_runs_going(tmp_path: Path) -> None:
    """SIGTERM during `wavecomp compare`: the run going ends (its runner sees the request), no new
    run starts (each is recorded 'not run: interrupted by SIGTERM'), the tables are written and
    the exit code is 143."""
    import signal

    from wave_bringup import stop
    from wave_bringup.compare import compare_main

    started: list[str] = []

    def runner(
        cfg: Any, runs_dir: Path, run_id: str, progress: bool, quiet: bool
    ) -> dict[str, Any]:
        started.append(run_id)
        os.kill(os.getpid(), signal.SIGTERM)  # the signal arrives while this run is going
        end = time.monotonic() + 10.0  # as a real run would: it sees the request, then ends
        while stop.requested() is None and time.monotonic() < end:
            time.sleep(0.01)
        return {'exit_code': 143, 'fault': 'interrupted by SIGTERM'}

    before = signal.getsignal(signal.SIGTERM)  # whatever an earlier test left installed
    argv = ['--predictors', 'persistence', '--sea-states', '4', '--seeds', '1-3']
    argv += ['--duration', '8', '--warmup', '2', '--out', str(tmp_path), '--quiet', '--no-report']
    try:
        code = compare_main(argv, runner=runner)
    finally:
        stop.reset()
    assert code == 143
    assert started == ['persistence_beaufort_4_s1']
    with (tmp_path / 'runs.csv').open() as fh:
        faults = {r['run_id']: r['fault'] for r in csv.DictReader(fh)}
    assert faults == {
        'persistence_beaufort_4_s1': 'interrupted by SIGTERM',
        'persistence_beaufort_4_s2': 'not run: interrupted by SIGTERM',
        'persistence_beaufort_4_s3': 'not run: interrupted by SIGTERM',
    }
    assert signal.getsignal(signal.SIGTERM) is before  # the handlers are put back


@pytest.mark.parametrize(
    ('extra', 'message'),
    [
        (['--jobs', '0'], '--jobs must be in [1, 64], got 0'),
        (['--jobs', '1000'], '--jobs must be in [1, 64], got 1000'),
        (['--out', '{file}'], 'exists and is not a directory'),
        (['--scheduler', 'tcp://127.0.0.1:1', '--jobs', '2'], '--jobs sizes the embedded'),
    ],
)
def test_bad_campaign_arguments_exit_2_before_any_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    a_file = tmp_path / 'a_file'
    a_file.write_text('x')
    ran: list[object] = []
    argv = ['--predictors', 'persistence', '--sea-states', '4', '--seeds', '1']
    argv += [e.format(file=a_file) for e in extra]
    if '--out' not in extra:
        argv += ['--out', str(tmp_path / 'out')]
    code = compare_main(argv, runner=lambda *a, **k: ran.append(a))  # type: ignore[arg-type]
    assert code == 2 and not ran
    assert message in capsys.readouterr().err
