"""Leg actuators: exact delay, first-order lag, stroke/speed/acceleration clipping and counts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stewart_controller.geometry import StewartGeometry
from wave_sim.actuator import SATURATION_KINDS, ActuatorConfig, ActuatorError, LegActuators
from wavecomp_common.config import ConfigError

GEOM = StewartGeometry()
FAST = StewartGeometry(leg_speed_max_mps=10.0, leg_accel_max_mps2=100.0)  # limits far away
L0 = np.full(6, 2.5)


def steps(act: LegActuators, n: int) -> tuple[np.ndarray, np.ndarray]:
    out = [act.step() for _ in range(n)]
    return np.array([o[0] for o in out]), np.array([o[1] for o in out])


@pytest.mark.parametrize(
    'delay,dt,d', [(0.15, 0.01, 15), (0.15, 1 / 240, 36), (0.0, 0.01, 0), (0.05, 0.02, 3)]
)
def test_delay_is_exact(delay, dt, d):
    # no lag: a step command given before step 1 is unchanged for d steps (t = d dt = delay
    # rounded half up to whole steps) and complete at the end of step d + 1
    act = LegActuators(ActuatorConfig(delay_s=delay, lag_s=0.0), FAST, dt, L0)
    assert act.delay_steps == d and act.effective_delay_s == pytest.approx(d * dt)
    act.command(L0 + 0.01, np.zeros(6))
    x, _ = steps(act, d + 5)
    np.testing.assert_array_equal(x[:d], np.tile(L0, (d, 1)))
    np.testing.assert_allclose(x[d:], np.tile(L0 + 0.01, (5, 1)), atol=1e-15)
    assert act.counts == dict.fromkeys(SATURATION_KINDS, 0)


def test_first_order_lag_time_constant():
    # exact continuous response after the delay: x = 1 - exp(-(t - delay)/tau) at every tick,
    # so 63.2% at t = delay + tau (tau/dt = 10 whole steps)
    dt, tau, delay = 0.005, 0.05, 0.15
    act = LegActuators(ActuatorConfig(delay_s=delay, lag_s=tau), FAST, dt, L0)
    act.command(L0 + 0.02, np.zeros(6))
    x, v = steps(act, 100)
    t = dt * np.arange(1, 101)
    ref = 0.02 * np.where(t > delay + 1e-12, 1 - np.exp(-(t - delay) / tau), 0.0)
    np.testing.assert_allclose(x[:, 0] - 2.5, ref, atol=1e-12)
    j = round((delay + tau) / dt) - 1
    assert (x[j, 0] - 2.5) / 0.02 == pytest.approx(1 - math.exp(-1.0), rel=1e-9)
    np.testing.assert_allclose(
        v[:, 0],
        np.where(t > delay + 1e-12, 0.02 / tau * np.exp(-(t - delay) / tau), 0.0),
        atol=1e-12,
    )


def test_ramp_commands_are_followed_between_commands():
    # commands every 4 steps with consistent velocity (first-order hold): with no lag the output
    # is the ramp delayed by exactly delay_s at every step, not a staircase
    dt, vel = 0.0025, 0.2
    act = LegActuators(ActuatorConfig(delay_s=0.05, lag_s=0.0), FAST, dt, L0)
    x = []
    for k in range(200):
        if k % 4 == 0:
            act.command(L0 + vel * k * dt, np.full(6, vel))
        x.append(act.step()[0][0])
    t_end = dt * np.arange(1, 201)
    expect = 2.5 + vel * np.clip(t_end - 0.05, 0.0, None)
    # from the second command on (the hold horizon is learnt from the interval between commands;
    # the first command is held after one step)
    np.testing.assert_allclose(np.array(x)[24:], expect[24:], atol=1e-12)
    np.testing.assert_allclose(np.array(x)[:21], expect[:21], atol=1e-12)


def test_missing_commands_are_held_not_extrapolated():
    act = LegActuators(ActuatorConfig(delay_s=0.0, lag_s=0.0), FAST, 0.01, L0)
    for k in range(3):
        act.command(L0 + 0.1 * k * 0.01, np.full(6, 0.1))
        act.step()
    x, _ = steps(act, 50)  # the controller went silent
    np.testing.assert_allclose(x[-1], L0 + 0.1 * 3 * 0.01, atol=1e-12)


def test_stroke_clipping_is_counted():
    act = LegActuators(ActuatorConfig(delay_s=0.0, lag_s=0.05), GEOM, 0.01, np.full(6, 3.2))
    act.command(np.full(6, GEOM.leg_max_m + 0.3), np.zeros(6))
    x, v = steps(act, 200)
    assert x.max() == GEOM.leg_max_m
    assert act.counts['stroke'] > 0 and act.saturated
    assert np.all(v[x[:, 0] == GEOM.leg_max_m] == 0.0)


def test_speed_clipping_is_counted():
    # a consistent ramp at twice the speed limit: output speed never exceeds leg_speed_max_mps
    dt, vel = 0.01, 2.0 * GEOM.leg_speed_max_mps
    act = LegActuators(
        ActuatorConfig(delay_s=0.0, lag_s=0.0),
        StewartGeometry(leg_accel_max_mps2=100.0),
        dt,
        np.full(6, 1.8),
    )
    v = []
    for k in range(60):
        act.command(np.full(6, 1.8) + vel * k * dt, np.full(6, vel))
        v.append(act.step()[1])
    v = np.array(v)
    assert np.max(np.abs(v)) == pytest.approx(GEOM.leg_speed_max_mps, rel=1e-12)
    assert act.counts['speed'] > 0 and act.counts['stroke'] == 0


def test_accel_clipping_is_counted():
    # a 0.1 m step with tau = 0.05: the lag asks for 2 m/s at once; with 8 m/s^2 the speed change
    # per step is capped at 8 * dt
    dt = 0.01
    act = LegActuators(ActuatorConfig(delay_s=0.0, lag_s=0.05), GEOM, dt, L0)
    act.command(L0 + 0.1, np.zeros(6))
    x, v = steps(act, 100)
    dv = np.diff(np.vstack([np.zeros(6), v]), axis=0)
    assert np.max(np.abs(dv)) <= GEOM.leg_accel_max_mps2 * dt + 1e-12
    assert act.counts['accel'] > 0 and np.max(np.abs(v)) <= GEOM.leg_speed_max_mps
    assert x[-1, 0] == pytest.approx(2.6, abs=1e-3)  # still converges to the command


def test_unsaturated_tracking_has_no_counts_and_reset():
    dt = 1 / 240
    act = LegActuators(ActuatorConfig(), GEOM, dt, L0)
    for k in range(480):
        t = k * dt  # 0.1 m at 1 rad/s: 0.1 m/s, 0.1 m/s^2
        act.command(L0 + 0.1 * math.sin(t), np.full(6, 0.1 * math.cos(t)))
        act.step()
    assert act.counts == dict.fromkeys(SATURATION_KINDS, 0) and not act.saturated
    act.reset(np.full(6, 2.0))
    np.testing.assert_array_equal(act.lengths, 2.0)
    np.testing.assert_array_equal(act.step()[0], 2.0)


def test_invalid_inputs():
    with pytest.raises(ActuatorError) as ei:
        ActuatorConfig(delay_s=3.0)
    assert (
        isinstance(ei.value, ConfigError)
        and 'delay_s' in str(ei.value)
        and '[0.0, 2.0] s' in str(ei.value)
    )
    with pytest.raises(ActuatorError, match='lag_s'):
        ActuatorConfig(lag_s=-0.1)
    with pytest.raises(ActuatorError, match='outside the stroke'):
        LegActuators(ActuatorConfig(), GEOM, 0.01, np.full(6, 1.0))
    with pytest.raises(ActuatorError, match='dt_s'):
        LegActuators(ActuatorConfig(), GEOM, 0.0, L0)
    act = LegActuators(ActuatorConfig(), GEOM, 0.01, L0)
    with pytest.raises(ActuatorError, match='6 finite'):
        act.command(np.zeros(5), np.zeros(6))
    with pytest.raises(ActuatorError, match='6 finite'):
        act.command(L0, np.full(6, np.inf))
