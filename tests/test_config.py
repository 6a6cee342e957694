"""Experiment config validation: every kind of bad value is refused before anything starts."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import yaml

from wave_bringup.cli import main as wavecomp
from wave_bringup.config import (
    ExperimentConfig,
    build_config,
    config_dict,
    default_config_path,
    defaults_yaml,
    load_config,
)
from wavecomp_common.config import ConfigError


def test_default_yaml_equals_dataclass_defaults() -> None:
    """default.yaml documents the defaults; it must not drift from the dataclasses."""
    assert config_dict(load_config()) == config_dict(ExperimentConfig())
    assert default_config_path().read_text() == defaults_yaml(), (
        'regenerate: wavecomp config --annotated > ros_ws/src/wave_bringup/config/default.yaml'
    )
    data = yaml.safe_load(default_config_path().read_text())
    assert set(data) == set(config_dict(ExperimentConfig()))


@pytest.mark.parametrize(
    ('data', 'words'),
    [
        ({'bogus': {}}, ["'bogus'", 'allowed keys']),
        ({'sea': {'hs_mm': 1.0}}, ["'sea.hs_mm'", 'hs_m']),
        ({'run': {'duration_s': 'long'}}, ['run.duration_s', "'long'", 'number']),
        ({'run': {'seed': 1.5}}, ['run.seed', 'integer']),
        ({'run': {'record': 'yes'}}, ['run.record', 'true/false']),
        ({'run': {'duration_s': -5.0}}, ['run.duration_s', '-5.0', 'allowed']),
        ({'actuator': {'delay_s': 1e9}}, ['actuator.delay_s', 'allowed']),
        ({'run': {'predictor': 'crystal_ball'}}, ['run.predictor', "'crystal_ball'", 'fft_kalman']),
        ({'run': {'mode': 'warp'}}, ['run.mode', 'lockstep']),
        ({'geometry': {'leg_min_m': 3.0, 'leg_max_m': 2.0}}, ['leg_min_m', 'leg_max_m']),
        ({'sea': 5}, ['sea', 'mapping']),
        ({'run': {'duration_s': float('nan')}}, ['run.duration_s', 'finite']),
    ],
)
def test_bad_values_name_the_key(data: dict, words: list[str]) -> None:
    with pytest.raises(ConfigError) as err:
        build_config(data)
    text = str(err.value)
    for w in words:
        assert w in text, f'{w!r} missing from {text!r}'


def test_unreachable_neutral_pose_is_refused() -> None:
    with pytest.raises(ConfigError, match='neutral pose unreachable'):
        build_config({'geometry': {'neutral_height_m': 4.0}})


def test_cross_section_checks() -> None:
    with pytest.raises(ConfigError, match='integer multiple'):
        build_config({'world': {'physics_hz': 260.0}})
    with pytest.raises(ConfigError, match='warmup_s'):
        build_config({'run': {'duration_s': 10.0, 'warmup_s': 20.0}})


def test_user_file_overrides_and_errors(tmp_path: Path) -> None:
    f = tmp_path / 'exp.yaml'
    f.write_text(
        yaml.safe_dump({'run': {'seed': 7, 'duration_s': 60.0}, 'sea': {'preset': 'beaufort_5'}})
    )
    cfg = load_config(f)
    assert (cfg.run.seed, cfg.run.duration_s, cfg.sea.preset) == (7, 60.0, 'beaufort_5')
    assert cfg.run.predictor == ExperimentConfig().run.predictor  # untouched keys keep defaults
    with pytest.raises(ConfigError, match='not found'):
        load_config(tmp_path / 'missing.yaml')
    (tmp_path / 'bad.yaml').write_text('run: [1, 2')
    with pytest.raises(ConfigError, match='not valid YAML'):
        load_config(tmp_path / 'bad.yaml')


def test_cli_reports_config_errors_before_starting(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code = wavecomp(['run', '--out', str(tmp_path), '--set', 'sea.hs_m=-1'])
    assert code == 2
    err = capsys.readouterr().err
    assert 'sea.hs_m' in err and '-1' in err
    assert not any(tmp_path.iterdir()), 'nothing may be started or written on a config error'


def test_cli_config_prints_resolved(capsys: pytest.CaptureFixture[str]) -> None:
    assert wavecomp(['config', '--set', 'run.seed=3']) == 0
    out = yaml.safe_load(capsys.readouterr().out)
    assert out['run']['seed'] == 3


def _leaves(cls: type, prefix: str = '') -> list[tuple[str, type, dict]]:
    """(dotted key, type, metadata) of every leaf parameter of a config dataclass."""
    import dataclasses
    import typing

    hints = typing.get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        if f.metadata.get('section'):
            out += _leaves(hints[f.name], prefix + f.name + '.')
        else:
            out.append((prefix + f.name, hints[f.name], dict(f.metadata)))
    return out


def _nest(key: str, value: object) -> dict:
    d: dict = {}
    node = d
    parts = key.split('.')
    for p in parts[:-1]:
        node = node.setdefault(p, {})
    node[parts[-1]] = value
    return d


LEAVES = _leaves(ExperimentConfig)


def _out_of_range_cases() -> list[tuple[str, object]]:
    cases = []
    for key, _kind, meta in LEAVES:
        if meta.get('choices'):
            cases.append((key, 'not_one_of_the_choices'))
        lo, hi = meta.get('lo'), meta.get('hi')
        is_int = _kind is int
        if lo is not None:
            v = lo - max(1.0, abs(lo))
            cases.append((key, int(v) if is_int else float(v)))
        if hi is not None:
            v = hi + max(1.0, abs(hi))
            cases.append((key, int(v) if is_int else float(v)))
    return cases


@pytest.mark.parametrize(('key', 'value'), _out_of_range_cases(), ids=lambda x: str(x))
def test_every_parameter_out_of_range_is_refused_by_name(key: str, value: object) -> None:
    """Every ranged or enumerated key of the experiment, one step outside its range: refused, named."""
    with pytest.raises(ConfigError) as err:
        build_config(_nest(key, value))
    assert key in str(err.value), str(err.value)


def _wrong_type(kind: object) -> object:
    if kind is bool:
        return 'yes'
    if kind in (int, float):
        return 'twelve'
    if kind is str:
        return 12.5
    return 'not_a_list'  # tuples (lists in YAML)


@pytest.mark.parametrize(('key', 'kind'), [(k, t) for k, t, _m in LEAVES], ids=lambda x: str(x))
def test_every_parameter_of_the_wrong_type_is_refused_by_name(key: str, kind: object) -> None:
    with pytest.raises(ConfigError) as err:
        build_config(_nest(key, _wrong_type(kind)))
    assert key in str(err.value), str(err.value)


def test_the_exhaustive_cases_cover_every_key() -> None:
    """The two tests above see every leaf key of every section (none silently skipped)."""
    keys = {k for k, _t, _m in LEAVES}
    assert keys == {k for k, _v in _out_of_range_cases()} | {
        k
        for k, t, m in LEAVES
        if not (m.get('choices') or m.get('lo') is not None or m.get('hi') is not None)
    }
    assert (
        len(keys) > 150
        and {'run.qos_reliability', 'filter.frozen_after_s', 'faults.kill_role'} <= keys
    )


def test_cli_refuses_a_bad_launch_prefix_before_starting(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    assert wavecomp(['run', '--out', str(tmp_path), '--launch-prefix', 'wave_simulator=nice']) == 2
    assert "unknown node role 'wave_simulator'" in capsys.readouterr().err
    assert wavecomp(['run', '--out', str(tmp_path), '--launch-prefix', 'wave_sim=']) == 2
    assert 'ROLE=COMMAND' in capsys.readouterr().err
    twice = ['--launch-prefix', 'wave_sim=nice', '--launch-prefix', 'wave_sim=taskset -c 1']
    assert wavecomp(['run', '--out', str(tmp_path), *twice]) == 2  # was: the last one silently won
    assert "role 'wave_sim' is given twice" in capsys.readouterr().err
    assert not any(tmp_path.iterdir()), 'nothing may be started or written on a bad launch prefix'


def test_a_run_longer_than_its_record_is_refused(tmp_path: Path) -> None:
    """A measured record must cover the run and its forecast horizon (past its end the deck
    would stand still); Froude scaling shortens the sim time a record covers by √λ."""
    p = tmp_path / 'deck.csv'
    p.write_text('t_s,heave_m\n' + ''.join(f'{0.5 * i},{0.01 * (i % 7)}\n' for i in range(201)))
    base = {'sea': {'record_csv': str(p), 'record_start_s': 10.0}, 'ship': {'mode': 'direct'}}
    horizon = ExperimentConfig().predictor.horizon_s
    ok = build_config({**base, 'run': {'duration_s': 90.0 - horizon, 'warmup_s': 10.0}})
    assert ok.run.duration_s == pytest.approx(90.0 - horizon)
    with pytest.raises(ConfigError, match=r'run\.duration_s.*past the end of sea\.record_csv'):
        build_config({**base, 'run': {'duration_s': 90.0, 'warmup_s': 10.0}})
    froude = {**base, 'sea': {**base['sea'], 'record_scale': 0.25, 'record_froude': True}}
    build_config({**froude, 'run': {'duration_s': 45.0 - horizon, 'warmup_s': 10.0}})
    fits = re.escape(f'(Froude-scaled); allowed run.duration_s (0, {45.0 - horizon:.1f}]')
    with pytest.raises(ConfigError, match=fits):
        build_config({**froude, 'run': {'duration_s': 60.0, 'warmup_s': 10.0}})
    with pytest.raises(ConfigError, match='sea.record_start_s'):
        build_config({**base, 'sea': {**base['sea'], 'record_start_s': 500.0}})
