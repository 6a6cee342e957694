"""The verification report runs end to end and its measured numbers meet the acceptance of each
form: the 'weighted' band-pass its stop band, the default 'lines' form its notches and pass band.
Here on the synthetic stand-in record (hinf_filter imports nothing of wave_sim); wave_bringup's
test_offline runs ``wavecomp filter-report`` on the simulator's record."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import pytest

from hinf_filter.design import HinfConfig
from hinf_filter.report import main


def test_cli_form_choices_and_default_are_the_config_s(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import hinf_filter.report as report

    seen: list[HinfConfig] = []
    monkeypatch.setattr(report, 'make_report', lambda cfg, *a, **k: seen.append(cfg) or {})
    form = {f.name: f for f in dataclasses.fields(HinfConfig)}['form']
    assert main(['--out', str(tmp_path)]) == 0
    assert seen[-1].form == form.default == HinfConfig().form == 'lines'
    for name in form.metadata['choices']:
        assert main(['--out', str(tmp_path), '--form', name]) == 0 and seen[-1].form == name
    assert set(form.metadata['choices']) == {'lines', 'weighted', 'paper'}
    with pytest.raises(SystemExit) as e:
        main(['--form', 'bandpass'])
    assert e.value.code == 2 and 'lines' in capsys.readouterr().err


def test_report_writes_fig8_and_meets_the_acceptance(tmp_path: Path) -> None:
    """The paper-form band-pass ('weighted'): the stop band above 0.5 Hz, on purpose."""
    assert (
        main(['--out', str(tmp_path), '--quick', '--duration-s', '150', '--form', 'weighted']) == 0
    )
    for name in ('fig8_deck_heave.png', 'frequency_response.png', 'report.json'):
        assert (tmp_path / name).stat().st_size > 1000, name
    rep = json.loads((tmp_path / 'report.json').read_text())
    m = rep['measured']
    assert m['hinf_stop_max'] <= 0.05 and m['butter_stop_max'] <= 0.05
    assert abs(m['hinf_gain_f0_db']) <= 1.0
    assert m['hinf_lag_deg_f0'] < m['butter_lag_deg_f0']
    assert rep['design']['riccati_residual'] <= 1e-9
    assert len(rep['record']['nrmse_hinf']) == 3


def test_default_lines_report_meets_the_lines_acceptance(tmp_path: Path) -> None:
    """The default form: DC passed and exact zeros at the lines (from the matrices), the wave band
    measured within 3.5 % of unit gain (the in-band bound of docs/hinf_filter.md, which bounds
    |F e^(j w tau) - 1| and so | |F| - 1 |), the lines measured below the 0.05 stop-band target after
    the quick sweep's 30 s settle: a unit line from rest leaves a residual A0 e^(-t/tau), A0 at
    most the filter's gain beside the notch (<= 1.1, the shoulder), i.e. 1.1 e^(-30/7.7) = 0.022 at
    the slowest line, 0.9 Hz, for the default f0 = 1/5.5 Hz; and the filtered record closer to
    the truth than the raw measurement on every channel."""
    assert main(['--out', str(tmp_path), '--quick', '--duration-s', '150']) == 0
    rep = json.loads((tmp_path / 'report.json').read_text())
    assert rep['design']['form'] == 'lines' and rep['design']['riccati_residual'] <= 1e-9
    lines = rep['lines']
    assert lines['gain_dc'] == pytest.approx(1.0, abs=1e-9) and max(lines['gain_at_lines']) <= 1e-9
    assert max(lines['time_constants_s']) < 30.0 / 3  # the settle covers 3 of them
    table = {round(r['f_hz'], 6): r for r in rep['measured']['table']}
    for f, r in table.items():
        if f <= 0.4:
            assert abs(r['hinf_gain'] - 1.0) <= 0.035, f
    for f, tau in zip(lines['lines_hz'], lines['time_constants_s']):
        assert table[f]['hinf_gain'] <= min(0.05, 1.1 * math.exp(-30.0 / tau)), f
    rec = rep['record']
    assert all(h < r for h, r in zip(rec['nrmse_hinf'], rec['nrmse_raw']))


def test_synthetic_fallback_record_is_seeded_and_filterable() -> None:
    import numpy as np

    from hinf_filter.design import HinfConfig
    from hinf_filter.filter import HinfFilterBank
    from hinf_filter.report import nrmse, run_bank, synthetic_record

    a, b = synthetic_record(60.0, 0.02, 5), synthetic_record(60.0, 0.02, 5)
    np.testing.assert_array_equal(a.measured, b.measured)
    assert a.true.shape == a.measured.shape == (3000, 3) and 'synthetic' in a.source
    y = run_bank(HinfFilterBank(HinfConfig()), a)
    assert np.all(np.isfinite(nrmse(y, a, 0.0, 20.0)))
