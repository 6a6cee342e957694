"""wavecomp chain-eval: the open-loop chain is aligned in time and its parts are the simulator's.

Checked against independent computations, not against numbers from a run: the true deck against
DeckMotionModel evaluated directly; the oracle (which reads the same model) at ~0 error; the
persistence error against the closed form x(t + act) - x(t - sensor delay) of the model; the
sensor residual against its configured noise and lines.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from wave_bringup.chain_eval import chain_record, main, score
from wave_bringup.config import load_config
from wave_bringup.graph import lead_time_parts
from wave_sim.ship import DeckMotionModel

QUIET = {
    'noise_heave_m': 0.0,
    'noise_angle_deg': 0.0,
    'interference_amp_heave_m': 0.0,
    'interference_amp_angle_deg': 0.0,
}


def _cfg(seed: int, **sections: dict) -> object:
    over = {
        'run': {'seed': seed, 'duration_s': 40.0, 'warmup_s': 10.0},
        'sea': {'preset': 'beaufort_3'},
    }
    over.update(sections)
    return load_config(None, over)


@pytest.mark.parametrize('seed', [11, 23])
def test_truth_is_the_deck_model_where_the_platform_does_not_clip(seed: int) -> None:
    cfg = _cfg(seed)
    rec = chain_record(cfg)
    assert rec.clip_fraction == 0.0  # Beaufort 3 stays inside 0.5 m/s
    model = DeckMotionModel(cfg.sea, cfg.ship, seed)
    # the platform starts at the first target and then follows it exactly
    np.testing.assert_allclose(rec.truth, model.motion(rec.t_s), atol=1e-12)
    assert rec.truth.shape == rec.measured.shape == rec.filtered.shape == (len(rec.t_s), 3)


def test_oracle_and_persistence_scores_match_the_model_in_closed_form() -> None:
    cfg = _cfg(7, sensor=QUIET, filter={'bypass': True}, predictor={'fusion_alpha': 1.0})
    rec = chain_record(cfg)
    oracle = score(cfg, rec, 'oracle')
    # the oracle reads the same model through the same platform: only the 4 ms grid interpolation
    # of the truth (error <= A (w h)^2 / 8, ~1e-5 of the deck) separates it from the truth
    assert max(oracle.nrmse) < 1e-3, oracle
    pers = score(cfg, rec, 'persistence')
    parts = lead_time_parts(cfg)
    act = parts['actuator_delay_s'] + parts['actuator_lag_s']
    model = DeckMotionModel(cfg.sea, cfg.ship, 7)
    k0 = int(math.ceil(cfg.run.warmup_s * cfg.run.control_rate_hz))
    t = rec.t_s[k0:][rec.t_s[k0:] + act <= rec.t_s[-1]]
    ahead, seen = model.motion(t + act), model.motion(t - parts['sensor_delay_s'])
    expected = np.sqrt(np.mean((seen - ahead) ** 2, axis=0)) / ahead.std(axis=0)
    # persistence forecasts the newest reading: the deck one sensor delay ago; the truth side is
    # interpolated on the 4 ms grid (relative error < 1e-4)
    np.testing.assert_allclose(pers.nrmse, expected, rtol=1e-3)
    assert pers.n_scored == len(t)


def test_the_sensor_residual_is_its_noise_and_lines() -> None:
    cfg = _cfg(3, filter={'bypass': True})
    rec = chain_record(cfg)
    parts = lead_time_parts(cfg)
    res = rec.measured[:, 0] - rec.truth_at(rec.t_s - parts['sensor_delay_s'])[:, 0]
    s = cfg.sensor
    expected = math.sqrt(
        s.noise_heave_m**2 + len(s.interference_freqs_hz) * s.interference_amp_heave_m**2 / 2
    )
    # 2000 samples: the noise variance estimate scatters by sqrt(2/2000) ~ 3 %, the lines'
    # mean-square by their incomplete cycles (< 1 %)
    assert abs(res[1:].std() / expected - 1.0) < 0.06


def test_the_filter_in_takes_the_lines_out_of_the_forecast_input() -> None:
    cfg = _cfg(5, sensor={'noise_heave_m': 0.0, 'noise_angle_deg': 0.0})
    rec = chain_record(cfg)
    d = float(rec.filter_delay_s.mean())
    assert 0.005 < d < 0.05  # the 'lines' design's band delay
    parts = lead_time_parts(cfg)
    late = rec.t_s > 30.0  # the slowest notch (0.9 Hz) has settled
    raw = rec.measured[late, 0] - rec.truth_at(rec.t_s[late] - parts['sensor_delay_s'])[:, 0]
    filt = rec.filtered[late, 0] - rec.truth_at(rec.t_s[late] - parts['sensor_delay_s'] - d)[:, 0]
    assert filt.std() < 0.3 * raw.std()


def test_cli_prints_a_table_and_refuses_a_bad_predictor(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(['--predictors', 'nope']) == 2
    assert "'nope'" in capsys.readouterr().err
    assert main(['--set', 'filter.design.noise_sigma=-1']) == 2
    assert 'noise_sigma' in capsys.readouterr().err
    rc = main(
        [
            '--predictors',
            'persistence',
            '--sea-states',
            '3',
            '--seeds',
            '1',
            '--duration',
            '30',
            '--warmup',
            '10',
        ]
    )
    assert rc == 0
    out = capsys.readouterr().out.splitlines()
    row = [line for line in out if line.startswith('beaufort_3')]
    assert len(row) == 1 and 'persistence' in row[0]
