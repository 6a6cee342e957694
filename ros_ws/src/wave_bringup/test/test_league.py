"""`wavecomp predict-league`'s records and tables (the figures themselves are the script's)."""

from __future__ import annotations

import numpy as np
import pytest

from wave_bringup.league import SNR_DB, TOLERANCE, jonswap_record, run_record, summary, table


def test_jonswap_record_has_the_stated_noise_and_a_noise_free_truth() -> None:
    rec = jonswap_record(1.0, 4.0, 600.0, seed=2)
    noise = rec.y[:, 0] - rec.truth_y[:, 0]
    snr_db = 20.0 * np.log10(rec.truth_y[:, 0].std() / noise.std())
    assert snr_db == pytest.approx(SNR_DB, abs=0.3)  # 2400 seeded normal draws
    # Hs = 4σ = 2 m; 600 s hold ~75 waves of Tp 8 s, so σ of the record within 20 %
    assert rec.truth_y[:, 0].std() == pytest.approx(0.5, rel=0.2)
    again = jonswap_record(1.0, 4.0, 600.0, seed=2)
    np.testing.assert_array_equal(rec.y, again.y)  # seeded


def test_run_record_scores_each_predictor_and_the_table_shows_them() -> None:
    rec = jonswap_record(3.3, 4.0, 400.0, seed=1)
    res = run_record(rec, [0.25, 2.0, 5.0], 'interp', ['persistence', 'ls_ar_ref@input'])
    assert set(res['nrmse']) == {'persistence', 'ls_ar_ref@input'}
    p, ref = res['nrmse']['persistence'], res['nrmse']['ls_ar_ref@input']
    assert all(np.isfinite(p)) and all(np.isfinite(ref))
    assert ref[0] < p[0]  # an AR fitted on the sea beats "no change" a quarter second ahead
    text = table(res)
    assert 'persistence' in text and 'ls_ar_ref@input' in text and rec.source in text


def _res(seed: int, fk: list[float], ar: list[float], ref: list[float], pers: list[float]) -> dict:
    return {
        'record': f'JONSWAP γ=1 at 4 Hz, 30 dB SNR, seed {seed}',
        'horizons_s': [0.25, 5.0],
        'nrmse': {'fft_kalman': fk, 'ar': ar, 'persistence': pers, 'ls_ar_ref': ref},
        'cost_us': {},
    }


def test_summary_takes_the_worst_seed_and_flags_each_check() -> None:
    good = _res(1, [0.2, 0.9], [0.1, 0.6], [0.11, 0.61], [0.3, 1.5])
    # seed 2: the best causal (ar) behind the reference by more than the tolerance at 5 s
    behind = _res(2, [0.2, 0.9], [0.1, 0.6 + 2 * TOLERANCE], [0.11, 0.6], [0.3, 1.5])
    text, ok = summary([good])
    assert ok and 'MISSED' not in text and '(1 seed)' in text
    text, ok = summary([good, behind])
    assert not ok and '(2 seeds)' in text
    line5 = next(ln for ln in text.splitlines() if ln.strip().startswith('5 s'))
    assert 'MISSED' in line5 and f'{(0.6 + 2 * TOLERANCE) / 0.6:.3f}' in line5
    # within the tolerance behind: still met; fft_kalman above 1 or not below persistence: missed
    near = _res(3, [0.2, 0.9], [0.1, 0.6 + TOLERANCE / 2], [0.11, 0.6], [0.3, 1.5])
    assert summary([good, near])[1]
    assert not summary([_res(1, [0.2, 1.0 + 2 * TOLERANCE], [0.1, 0.6], [0.11, 0.61], [0.3, 1.5])])[
        1
    ]
    assert not summary([_res(1, [0.3, 0.9], [0.1, 0.6], [0.11, 0.61], [0.3, 1.5])])[1]


def test_summary_never_passes_a_nan_or_a_missing_score() -> None:
    """A NaN forecast score, or a reference scored on one seed and not on another, fails."""
    good = _res(1, [0.2, 0.9], [0.1, 0.6], [0.11, 0.61], [0.3, 1.5])
    assert not summary([_res(1, [float('nan'), 0.9], [0.1, 0.6], [0.11, 0.61], [0.3, 1.5])])[1]
    assert not summary([_res(1, [0.2, 0.9], [0.1, float('nan')], [0.11, 0.61], [0.3, 1.5])])[1]
    unscored = _res(2, [0.2, 0.9], [0.1, 0.6], [0.11, 0.61], [0.3, 1.5])
    del unscored['nrmse']['ls_ar_ref']
    text, ok = summary([good, unscored])
    assert not ok and 'nan MISSED' in text
