"""Wave platform reference: Table 1 limits, clipping and counting."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wave_sim.wave_platform import (
    CLIP_KINDS,
    WavePlatformError,
    WavePlatformLimits,
    WavePlatformReference,
)
from wavecomp_common.config import ConfigError

DT = 0.01


def test_defaults_are_table_1():
    lim = WavePlatformLimits()
    assert (
        lim.heave_max_m,
        lim.angle_max_deg,
        lim.heave_speed_max_mps,
        lim.angle_rate_max_dps,
        lim.wave_height_max_m,
    ) == (1.5, 20.0, 0.5, 20.0, 2.5)
    assert lim.admits_wave_height(2.5) and not lim.admits_wave_height(2.6)


@pytest.mark.parametrize(
    'kwargs,words',
    [
        ({'heave_max_m': 0.0}, ['heave_max_m', '0.0', '[0.01, 10.0] m']),
        ({'angle_rate_max_dps': -1.0}, ['angle_rate_max_dps', '-1.0', 'deg/s']),
    ],
)
def test_invalid_limits(kwargs, words):
    with pytest.raises(WavePlatformError) as ei:
        WavePlatformLimits(**kwargs)
    assert isinstance(ei.value, ConfigError)
    for w in words:
        assert w in str(ei.value)
    with pytest.raises(WavePlatformError, match='dt_s'):
        WavePlatformReference(WavePlatformLimits(), 0.0)


def test_motion_within_limits_is_reproduced_exactly():
    ref = WavePlatformReference(WavePlatformLimits(), DT)
    t = np.arange(0.0, 20.0, DT)
    # 0.5 m at 0.5 rad/s: speed 0.25 m/s; 10 deg at 1 rad/s: 10 deg/s; all inside Table 1
    target = np.column_stack(
        [
            0.5 * np.sin(0.5 * t),
            np.radians(10.0) * np.sin(t),
            np.radians(-8.0) * np.cos(t) + np.radians(8.0),
        ]
    )
    out = np.array([ref.step(x)[0] for x in target])
    np.testing.assert_allclose(out, target, atol=1e-12)
    assert ref.counts == dict.fromkeys(CLIP_KINDS, 0) and not ref.saturated


def test_heave_speed_and_position_clipping_counts():
    ref = WavePlatformReference(WavePlatformLimits(), DT)
    # step to 0.1025 m: 0.005 m per step allowed -> 20 clipped steps then a 0.0025 m step
    vel = []
    for _ in range(25):
        hrp, v = ref.step([0.1025, 0.0, 0.0])
        vel.append(v[0])
    assert hrp[0] == pytest.approx(0.1025, abs=1e-12)
    assert ref.counts['heave_speed'] == 20 and ref.counts['heave_position'] == 0
    np.testing.assert_allclose(vel[:20], 0.5, rtol=1e-12)
    assert vel[20] == pytest.approx(0.25, rel=1e-9) and vel[21] == 0.0
    # beyond the stroke: every step counts a position clip; it stops at 1.5 m
    ref.reset()
    for _ in range(400):
        hrp, _v = ref.step([2.0, 0.0, 0.0])
    assert hrp[0] == pytest.approx(1.5) and ref.counts['heave_position'] == 400
    assert ref.counts['heave_speed'] == 300 and ref.saturated  # 1.5 m / 0.005 m


def test_angle_rate_and_position_clipping_counts():
    ref = WavePlatformReference(WavePlatformLimits(angle_rate_max_dps=30.0), DT)
    hrp = None
    for _ in range(200):  # roll +25 deg, pitch -25 deg: both clipped at +-20 deg, 0.3 deg per step
        hrp, v = ref.step([0.0, math.radians(25.0), math.radians(-25.0)])
    np.testing.assert_allclose(hrp[1:], np.radians([20.0, -20.0]), rtol=1e-12)
    assert ref.counts['angle_position'] == 400  # two DOF x 200 steps
    assert ref.counts['angle_rate'] == 2 * 66  # 66 x 0.3 deg, then a 0.2 deg step
    assert ref.counts['heave_position'] == ref.counts['heave_speed'] == 0


def test_reset_and_invalid_inputs():
    ref = WavePlatformReference(WavePlatformLimits(), DT)
    ref.step([1.0, 0.0, 0.0])
    ref.reset([0.2, 0.1, -0.1])
    assert ref.counts == dict.fromkeys(CLIP_KINDS, 0)
    np.testing.assert_allclose(ref.hrp, [0.2, 0.1, -0.1])
    ref.reset([2.0, 0.0, math.radians(-30.0)])  # clipped into the limits and counted
    np.testing.assert_allclose(ref.hrp, [1.5, 0.0, math.radians(-20.0)])
    assert ref.counts['heave_position'] == 1 and ref.counts['angle_position'] == 1 and ref.saturated
    with pytest.raises(WavePlatformError, match='finite'):
        ref.reset([np.inf, 0.0, 0.0])
    with pytest.raises(WavePlatformError, match='finite'):
        ref.step([np.nan, 0.0, 0.0])


def test_run_is_step_after_step_bit_for_bit():
    lim = WavePlatformLimits(heave_speed_max_mps=0.3, angle_rate_max_dps=5.0, heave_max_m=0.4)
    rng = np.random.default_rng(7)
    targets = np.cumsum(rng.normal(0.0, 0.004, (2000, 3)), axis=0) * [
        40.0,
        4.0,
        4.0,
    ]  # clips every kind
    a, b = WavePlatformReference(lim, 0.004), WavePlatformReference(lim, 0.004)
    a.reset(targets[0])
    b.reset(targets[0])
    steps = [a.step(x) for x in targets]
    hrp, vel = b.run(targets[:700])
    hrp2, vel2 = b.run(targets[700:])  # in pieces: the state carries over
    assert np.array_equal(np.vstack([hrp, hrp2]), np.array([s[0] for s in steps]))
    assert np.array_equal(np.vstack([vel, vel2]), np.array([s[1] for s in steps]))
    assert a.counts == b.counts and a.saturated == b.saturated
    assert min(a.counts.values()) > 0
    assert b.run(np.zeros((0, 3)))[0].shape == (0, 3)
    with pytest.raises(WavePlatformError, match='finite'):
        b.run([[0.0, 0.0, 0.0], [np.nan, 0.0, 0.0]])


def test_heave_step_target():
    from wave_sim.wave_platform import HeaveStep

    step = HeaveStep(0.3, 2.0)
    np.testing.assert_array_equal(
        step.motion([1.98, 2.0, 5.0]), [[0, 0, 0], [0.3, 0, 0], [0.3, 0, 0]]
    )
    assert step.motion(1.0).shape == (3,)
    # through the platform: a ramp at the 0.5 m/s heave speed limit, 0.3 m in 0.6 s
    ref = WavePlatformReference(WavePlatformLimits(), DT)
    hrp, _ = ref.run(step.motion(DT * np.arange(1, 301)))
    t = DT * np.arange(1, 301)
    np.testing.assert_allclose(hrp[:, 0], np.clip(0.5 * (t - 2.0 + DT), 0.0, 0.3), atol=1e-12)
