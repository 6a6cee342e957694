"""The oracle (wave_sim.oracle, a predictor plugin of the simulator's): the model read ahead, and
the deck read through the wave platform's limits exactly as wave_sim applies them.

The reference here is wave_sim's own WavePlatformReference, run the simulator's way (reset to the
deck target at t = 0, one ``step`` per physics step through the targets of each control tick), so
the oracle is an upper bound of the deck the simulator realises (issue 13 item 4).
"""

from __future__ import annotations

import dataclasses
import math
import typing

import numpy as np
import pytest

from wave_predictor.registry import make_predictor, predictor_spec
from wave_sim.oracle import (
    ORACLE,
    OraclePredictor,
    OracleScenario,
    OracleWorld,
    PlatformReplica,
)
from wave_sim.sea import SeaConfig
from wave_sim.ship import DeckMotionModel, ShipConfig
from wave_sim.wave_platform import HeaveStep, WavePlatformLimits, WavePlatformReference
from wavecomp_common.config import ConfigError

NS = 1_000_000_000
CONTROL_HZ, PHYSICS_HZ = 50.0, 250.0
DT, H = 1.0 / CONTROL_HZ, 1.0 / PHYSICS_HZ
GENEROUS = WavePlatformLimits(
    heave_max_m=10.0, angle_max_deg=60.0, heave_speed_max_mps=10.0, angle_rate_max_dps=360.0
)


def sim_reference(
    target: object, limits: WavePlatformLimits, t_end_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """wave_sim_node's way: reset at t = 0 to the target, then per tick k the substep targets at
    t0 + h·(1..S), t0 = k·dt from integer nanoseconds, each through one ``step`` of the reference."""
    ref = WavePlatformReference(limits, H)
    ref.reset(target.motion(0.0))  # type: ignore[attr-defined]
    substeps = int(round(PHYSICS_HZ / CONTROL_HZ))
    dt_ns = int(round(NS / CONTROL_HZ))
    times, out = [0.0], [ref.hrp]
    for k in range(int(round(t_end_s * CONTROL_HZ))):
        t0 = k * dt_ns / NS
        tt = t0 + H * np.arange(1, substeps + 1)
        for t, g in zip(tt, target.motion(tt)):  # type: ignore[attr-defined]
            times.append(float(t))
            out.append(ref.step(g)[0])
    return np.array(times), np.array(out)


def interp(times: np.ndarray, hrp: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.column_stack([np.interp(t, times, hrp[:, i]) for i in range(3)])


def stream(
    oracle: object, t_end_s: float, horizons: np.ndarray, every: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """Feed the oracle at 50 Hz from t = 0 and forecast at every ``every``-th tick: (times, forecasts)."""
    ts, fc = [], []
    for k in range(int(round(t_end_s * CONTROL_HZ))):
        t = k * DT
        oracle.update(t, np.zeros(3))  # type: ignore[attr-defined]
        if k % every == 0:
            ts.append(t)
            fc.append(oracle.predict(horizons))  # type: ignore[attr-defined]
    return np.array(ts), np.array(fc)


def test_where_the_limits_bind_the_forecast_is_the_simulator_s_limited_reference() -> None:
    # Beaufort 5: the 0.5 m/s heave speed limit of Table 1 binds; the input lags by a fractional delay
    model = DeckMotionModel(SeaConfig(preset='beaufort_5'), ShipConfig(), 2)
    delay = 0.0327
    oracle = make_predictor(
        'oracle',
        DT,
        model=model,
        platform=WavePlatformLimits(),
        physics_hz=PHYSICS_HZ,
        input_delay_s=delay,
    )
    hs = np.arange(51) * 0.02
    ts, fc = stream(oracle, 40.0, hs, every=7)
    times, hrp = sim_reference(model, WavePlatformLimits(), 41.5)
    want = np.array([interp(times, hrp, t + hs - delay) for t in ts])
    np.testing.assert_allclose(fc, want, rtol=0, atol=1e-12)
    # and the limits matter: the unlimited model is centimetres away where the platform clips
    unlimited = np.array([model.motion(np.maximum(t + hs - delay, 0.0)) for t in ts])
    assert np.abs(unlimited[..., 0] - want[..., 0]).max() > 0.02
    assert (
        oracle.stats()['platform_clips']['heave_speed'] > 0 and oracle.stats()['platform_limited']
    )


def test_a_tight_heave_speed_limit_and_the_truth_offset() -> None:
    lim = WavePlatformLimits(heave_speed_max_mps=0.05, angle_rate_max_dps=1.0)
    model = DeckMotionModel(SeaConfig(), ShipConfig(), 5)
    oracle = make_predictor(
        'oracle', DT, model=model, platform=lim, physics_hz=PHYSICS_HZ, input_delay_s=0.0
    )
    times, hrp = sim_reference(model, lim, 21.5)
    hs = np.array([0.0, 0.013, 0.5, 1.0])
    oracle.update(20.0, np.zeros(3))
    # δ = truth − r(t): the PyBullet deck's tracking error (here a made-up 1 mm / 1 mrad)
    offset = np.array([0.001, -0.001, 0.0005])
    oracle.observe_truth(20.0, interp(times, hrp, np.array([20.0]))[0] + offset)
    np.testing.assert_allclose(
        oracle.predict(hs), interp(times, hrp, 20.0 + hs) + offset, rtol=0, atol=1e-12
    )
    assert (
        np.abs(hrp[:, 0]).max() < 0.5 * np.abs(model.motion(times)[:, 0]).max()
    )  # the limit binds hard


def test_with_generous_limits_the_forecast_is_the_unlimited_one() -> None:
    model = DeckMotionModel(SeaConfig(), ShipConfig(), 3)
    hs = np.arange(51) * 0.02
    limited = make_predictor(
        'oracle', DT, model=model, platform=GENEROUS, physics_hz=PHYSICS_HZ, input_delay_s=0.04
    )
    old = make_predictor('oracle', DT, seed=3, input_delay_s=0.04)  # no platform: the model itself
    ts, a = stream(limited, 12.0, hs, every=9)
    _, b = stream(old, 12.0, hs, every=9)
    # every forecast time t + h − 0.04 lies on the 4 ms grid, where r = g to rounding (from t = 0 on:
    # before it the simulator's deck stood at its start pose, the model's formula does not)
    assert ts[0] == 0.0
    np.testing.assert_allclose(a[1:], b[1:], rtol=0, atol=1e-12)
    np.testing.assert_allclose(a[0, 0], model.motion(0.0), rtol=0, atol=1e-12)
    assert limited.stats()['platform_clips'] == dict.fromkeys(limited.platform.counts, 0)
    # between grid points r is linear: within the interpolation bound of the wave motion
    limited.update(12.0, np.zeros(3))
    old.update(12.0, np.zeros(3))
    off = np.array([0.001, 0.0023, 0.5011])
    err = np.abs(limited.predict(off) - old.predict(off))
    assert err.max() < 1e-5 and err.max() > 0.0


def test_step_scenario_forecasts_the_rate_limited_ramp() -> None:
    # wave_sim: HeaveStep(0.3 m at 2 s) through Table 1's 0.5 m/s: the first grid point at the step
    # moves 2 mm, so on and between grid points r(t) = clip(0.5 (t − 2 + h), 0, 0.3)
    oracle = make_predictor(
        'oracle',
        DT,
        scenario=OracleScenario('step', 0.3, 2.0),
        platform=WavePlatformLimits(),
        physics_hz=PHYSICS_HZ,
        input_delay_s=0.01,
    )
    oracle.update(1.5, np.zeros(3))
    hs = np.linspace(0.0, 1.5, 151)
    got = oracle.predict(hs)
    t = 1.5 + hs - 0.01
    np.testing.assert_allclose(
        got[:, 0], np.clip(0.5 * (t - 2.0 + H), 0.0, 0.3), rtol=0, atol=1e-12
    )
    np.testing.assert_array_equal(got[:, 1:], 0.0)
    times, hrp = sim_reference(HeaveStep(0.3, 2.0), WavePlatformLimits(), 3.5)
    np.testing.assert_allclose(got, interp(times, hrp, t), rtol=0, atol=1e-12)


def test_the_replica_keeps_a_short_history_and_re_runs_when_asked_older() -> None:
    model = DeckMotionModel(SeaConfig(preset='beaufort_5'), ShipConfig(), 1)
    rep = PlatformReplica(model, WavePlatformReference(WavePlatformLimits(), H), keep_s=1.0)
    times, hrp = sim_reference(model, WavePlatformLimits(), 10.0)
    q = np.array([9.0, 9.5, 9.9])
    np.testing.assert_allclose(rep.at(q), interp(times, hrp, q), rtol=0, atol=1e-12)
    rep.forget_before(9.9)
    assert rep.newest_index * H >= 9.9 and rep.restarts == 0
    np.testing.assert_allclose(
        rep.at(np.array([9.2])), interp(times, hrp, np.array([9.2])), rtol=0, atol=1e-12
    )
    np.testing.assert_allclose(
        rep.at(np.array([3.0])), interp(times, hrp, np.array([3.0])), rtol=0, atol=1e-12
    )
    assert rep.restarts == 1  # 3.0 s was older than the 1 s history
    np.testing.assert_allclose(
        rep.at(np.array([-1.0])), hrp[:1], rtol=0, atol=0
    )  # before t = 0: r_0


def test_oracle_options_are_checked() -> None:
    model = DeckMotionModel(SeaConfig(), ShipConfig(), 1)
    with pytest.raises(ConfigError, match='step'):
        make_predictor('oracle', DT, model=model, scenario=OracleScenario('step'))
    with pytest.raises(ConfigError, match='physics_hz'):
        make_predictor('oracle', DT, model=model, physics_hz=500.0)
    with pytest.raises(ConfigError, match='physics_hz'):
        OracleWorld(physics_hz=100.0)


def test_the_oracle_s_simulator_parameters_are_wave_sim_s_own_declarations() -> None:
    """OracleWorld / OracleScenario / OracleSeed are subsets of the simulator's config classes:
    same type, default, range, unit and doc (one declaration), validated on construction."""
    from wave_sim.oracle import OracleSeed
    from wave_sim.run_config import SimRunConfig
    from wave_sim.world import WorldConfig

    def meta(cls: type, name: str) -> tuple:
        f = {f.name: f for f in dataclasses.fields(cls)}[name]
        return typing.get_type_hints(cls)[name], f.default, dict(f.metadata)

    pairs = [(OracleWorld, WorldConfig, 'physics_hz'), (OracleSeed, SimRunConfig, 'seed')]
    pairs += [
        (OracleScenario, SimRunConfig, n) for n in ('scenario', 'step_height_m', 'step_time_s')
    ]
    for mirror, source, name in pairs:
        assert meta(mirror, name) == meta(source, name), (mirror, name)
    assert [f.name for f in dataclasses.fields(OracleScenario)] == [
        'scenario',
        'step_height_m',
        'step_time_s',
    ]
    assert math.isclose(1.0 / OracleWorld().physics_hz, H)
    with pytest.raises(ConfigError, match='scenario'):
        OracleScenario(scenario='storm')
    with pytest.raises(ConfigError, match='seed'):
        OracleSeed(seed=-1)


class _Model:
    """A deterministic stand-in with the DeckMotionModel.motion API."""

    @staticmethod
    def motion(t: object) -> np.ndarray:
        tt = np.asarray(t, dtype=float)
        return np.stack([np.sin(tt), 0.1 * np.cos(tt), 0.01 * tt], axis=-1)


def test_oracle_is_the_model_shifted_by_the_input_delay_plus_the_truth_offset() -> None:
    o = OraclePredictor(0.02, _Model(), input_delay_s=0.3)
    o.update(5.0, np.zeros(3))
    hs = np.array([0.0, 0.5, 1.0])
    assert np.allclose(o.predict(hs), _Model.motion(5.0 + hs - 0.3))
    o.observe_truth(5.0, _Model.motion(5.0) + np.array([0.2, 0.0, -0.1]))
    assert np.allclose(o.predict(hs), _Model.motion(5.0 + hs - 0.3) + np.array([0.2, 0.0, -0.1]))
    one = OraclePredictor(0.02, _Model(), channels=(1,))
    one.update(2.0, np.zeros(1))
    assert np.allclose(one.predict(hs), _Model.motion(2.0 + hs)[:, 1:2])
    assert 'ORACLE' in one.stats()['label']


def test_oracle_equals_wave_sim_deck_model() -> None:
    model = DeckMotionModel(SeaConfig(), ShipConfig(), 3)
    o = make_predictor('oracle', 0.02, seed=3, input_delay_s=0.0)
    o.update(12.34, np.zeros(3))
    hs = np.linspace(0.0, 5.0, 11)
    assert np.allclose(o.predict(hs), model.motion(12.34 + hs), atol=1e-12)


def test_the_oracle_is_registered_by_its_entry_point() -> None:
    """The registry finds the oracle through wave_sim's entry point, with its ready spec."""
    spec = predictor_spec('oracle')
    assert spec.origin.startswith('plugin: wave_sim') and 'wave_sim.oracle:ORACLE' in spec.origin
    assert spec._replace(origin=ORACLE.origin) == ORACLE
    assert spec.observes_truth and spec.needs_model and spec.label.startswith('ORACLE')
    o = make_predictor('oracle', 0.02, seed=3, channels=(1,))
    assert isinstance(o, OraclePredictor) and o.channels == (1,)
