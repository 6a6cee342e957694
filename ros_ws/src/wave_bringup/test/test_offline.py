"""The offline tools given the simulator's sea model (wave_bringup.offline): ``wavecomp
predict-eval --synthetic`` scores wave_sim's oracle on its own deck model, ``wavecomp
filter-report`` runs on the simulator's Fig. 8 record, ``wavecomp predict-bench`` prints its table."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from wave_bringup import offline
from wave_predictor import bench
from wave_sim.sea import SeaConfig
from wave_sim.ship import DeckMotionModel, ShipConfig


def test_deck_model_is_wave_sim_s_for_the_preset_seed_and_ship_mode() -> None:
    t = np.linspace(0.0, 30.0, 301)
    want = DeckMotionModel(SeaConfig(preset='beaufort_5'), ShipConfig(), 3).motion(t)
    np.testing.assert_array_equal(offline.deck_model('beaufort_5', 3).motion(t), want)
    assert not np.array_equal(offline.deck_model('beaufort_5', 4).motion(t), want)


def test_predict_eval_synthetic_scores_the_oracle_on_its_own_model(tmp_path: Path) -> None:
    """The oracle reads the very model the record is made of: its error is rounding (1e-9 of the
    std); persistence at 2 s on a Beaufort-4 deck (peak period ~5.5 s) is worse than the mean."""
    out = tmp_path / 'syn.json'
    args = ['--synthetic', 'beaufort_4', '--duration-s', '120', '--rate-hz', '10']
    args += ['--predictor', 'oracle,persistence', '--horizons', '0.5,2', '--json', str(out)]
    assert offline.predict_eval_main([*args, '--quiet']) == 0
    data = json.loads(out.read_text())
    assert data['oracle']['0.5'] < 1e-9 and data['oracle']['2'] < 1e-9
    assert data['persistence']['2'] > 0.5


def test_filter_report_runs_on_the_simulator_s_fig8_record(tmp_path: Path) -> None:
    """The record is wave_sim's (named in report.json); the default 'lines' filter brings it closer
    to the true deck than the raw measurement on every channel."""
    assert (
        offline.filter_report_main(['--out', str(tmp_path), '--quick', '--duration-s', '150']) == 0
    )
    rep = json.loads((tmp_path / 'report.json').read_text())
    assert rep['record']['source'].startswith('wave_sim: DeckMotionModel')
    rec = rep['record']
    assert all(h < r for h, r in zip(rec['nrmse_hinf'], rec['nrmse_raw']))


def test_predict_bench_prints_a_row_per_predictor(capsys: pytest.CaptureFixture[str]) -> None:
    """A short bench (the figures are timings: only their presence and sign are checked)."""
    args = ['--predictors', 'persistence,oracle', '--duration-s', '6', '--warmup-s', '2']
    rc = offline.predict_bench_main(args)
    out = capsys.readouterr().out
    rows = {ln.split()[0]: ln.split()[1:] for ln in out.splitlines()[2:]}
    assert set(rows) == {'persistence', 'oracle'}
    assert all(float(v) > 0.0 for v in rows['oracle'][:6])
    assert 'OK' in rows['persistence'] or 'MISSED' in rows['persistence']  # it has a target
    assert len(rows['oracle']) == 6  # and the oracle none
    assert rc == (1 if 'MISSED' in out else 0)  # the exit code follows the targets
    assert offline.predict_bench_main(['--predictors', 'nope']) == 2
    assert 'nope' in capsys.readouterr().err


def test_the_bench_times_a_record_without_the_simulator(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """--record: a CSV (here 2 channels at 10 Hz) resampled to --rate-hz; the oracle left out."""
    t = np.arange(0.0, 40.0, 0.1)
    f = tmp_path / 'rec.csv'
    np.savetxt(
        f,
        np.column_stack([t, np.sin(t), np.cos(0.7 * t)]),
        delimiter=',',
        header='t_s,heave_m,roll_deg',
        comments='',
    )
    args = ['--record', str(f), '--rate-hz', '20', '--warmup-s', '10', '--duration-s', '20']
    rc = bench.main([*args, '--predictors', 'persistence,oracle'])
    out = capsys.readouterr().out
    assert rc == (1 if 'MISSED' in out else 0)  # the exit code follows persistence's target
    assert '2 channels: heave_m, roll_deg, resampled from 10 Hz' in out
    assert '20 s timed after 10 s' in out
    assert 'left out, they need the simulator' in out and 'oracle' in out
    rows = [ln.split()[0] for ln in out.splitlines() if ln.startswith(('persistence', 'oracle'))]
    assert rows == ['persistence']
    assert bench.main(['--predictors', 'persistence']) == 2  # no record and no simulator model
    assert '--record' in capsys.readouterr().err
    assert bench.main([*args, '--predictors', 'oracle']) == 2  # nothing left to time
    assert 'nothing to time' in capsys.readouterr().err
