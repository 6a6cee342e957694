"""Leg limits (C3): never exceeded, rate/accel-limited steps, hold and neutral return.

All limit assertions are exact (no tolerance): the controller keeps 1e-9 relative margin on
speed and acceleration precisely so that an observer's finite differences of the published
numbers (rounding ~1e-12 m/s² here) can never show a violation.
"""

from __future__ import annotations

import numpy as np
import pytest

from stewart_controller.compensation import (
    CompensationController,
    ControllerConfig,
    LegCommand,
    braking_distance,
    braking_speed,
)
from stewart_controller.geometry import StewartGeometry
from stewart_controller.kinematics import inverse_kinematics


def test_braking_speed_inverts_the_discrete_braking_distance() -> None:
    a, dt = 8.0, 0.02
    d = np.linspace(0.0, 3.0, 200001)
    s = braking_speed(d, a, dt)
    assert np.all(
        braking_distance(s, a, dt) <= d * (1 + 1e-14)
    )  # up to rounding of the closed forms
    np.testing.assert_allclose(braking_distance(s, a, dt), d, atol=1e-13)
    assert np.all(np.diff(s) >= 0)
    # direct sum for a few speeds
    for sp in (0.0, 0.05, 0.16, 0.17, 0.999):
        direct = dt * sum(max(sp - j * a * dt, 0.0) for j in range(1000))
        assert braking_distance(sp, a, dt) == pytest.approx(direct, abs=1e-15)


def test_huge_step_is_rate_and_accel_limited_without_overshoot(
    geom: StewartGeometry, limits_check
) -> None:
    dt = 0.02
    ctrl = CompensationController(geom, ControllerConfig(), dt)
    deck = np.array([0.0, 0.0, -0.6, 0.0, 0.0, 0.0])  # platform must rise 0.6 m at once
    target = inverse_kinematics(geom, ctrl.target_pose(deck))
    cmds = [ctrl.command(k * dt, deck) for k in range(100)]
    limits_check(geom, dt, cmds)
    lengths = np.array([c.lengths for c in cmds])
    # monotone, no overshoot (up to 1 ulp of rounding on arrival)
    assert np.all(np.diff(lengths, axis=0) >= -1e-14) and np.all(lengths <= target + 1e-14)
    reached = int(np.argmax(np.all(np.abs(lengths - target) <= 1e-12, axis=1)))
    dist = float(np.max(target - inverse_kinematics(geom, geom.neutral_pose)))
    t_opt = dist / geom.leg_speed_max_mps + geom.leg_speed_max_mps / geom.leg_accel_max_mps2
    assert reached * dt <= t_opt + 3 * dt  # near time-optimal
    assert np.all(np.abs(lengths[reached:] - target) <= 1e-12)  # and stays there
    assert np.max(np.abs(np.diff(lengths, axis=0))) / dt > 0.99 * geom.leg_speed_max_mps
    assert ctrl.counts['limit_speed'] > 0 and ctrl.counts['limit_accel'] > 0
    print(f'0.51 m step: settled in {reached * dt:.2f} s (time-optimal {t_opt:.3f} s)')


@pytest.mark.parametrize(
    'geom_kw,dt,seed',
    [
        ({}, 0.02, 21),
        ({'leg_speed_max_mps': 0.2, 'leg_accel_max_mps2': 1.0}, 0.05, 22),
        (
            {
                'leg_speed_max_mps': 5.0,
                'leg_accel_max_mps2': 50.0,
                'leg_min_m': 2.2,
                'leg_max_m': 3.0,
            },
            0.01,
            23,
        ),
    ],
)
def test_limits_are_never_exceeded_for_random_inputs(
    geom_kw: dict, dt: float, seed: int, limits_check
) -> None:
    """Property test: random walks, huge jumps, extreme (finite) poses and rates, NaN inputs
    and hold periods in seeded random order; every output satisfies (C3) exactly."""
    geom = StewartGeometry(**geom_kw)
    rng = np.random.default_rng(seed)
    cfg = ControllerConfig(
        neutral_return_after_s=0.3, neutral_return_speed_mps=min(0.1, geom.leg_speed_max_mps)
    )
    for _episode in range(4):
        ctrl = CompensationController(geom, cfg, dt)
        cmds: list[LegCommand] = []
        deck = np.zeros(6)
        for k in range(250):
            t = k * dt
            u = rng.uniform()
            if u < 0.55:
                deck = deck + rng.normal(size=6) * [0.01, 0.01, 0.03, 0.01, 0.01, 0.005]
            elif u < 0.7:
                deck = rng.uniform(-1, 1, 6) * [3.0, 3.0, 10.0, np.pi, np.pi / 2, np.pi]
            elif u < 0.75:
                deck = rng.choice([-1e3, 1e3], 6)
            if u > 0.9:
                cmds.append(ctrl.hold(t))
                continue
            vel = None if rng.uniform() < 0.3 else rng.normal(size=6) * rng.choice([0.1, 10.0, 1e3])
            bad = deck.copy()
            if rng.uniform() < 0.03:
                bad[rng.integers(6)] = np.nan
            cmds.append(ctrl.command(t, bad, vel))
        limits_check(geom, dt, cmds)
        assert ctrl.counts['limit_infeasible'] == 0
        assert ctrl.counts['projections'] > 0


def test_full_beaufort4_motion_stays_within_limits_and_recovers(
    geom: StewartGeometry, deck_motion, limits_check
) -> None:
    """At full scale the speed limit clips the motion's peaks; outside them tracking is exact."""
    deck_f, rate_f = deck_motion
    dt = 0.02
    ctrl = CompensationController(geom, ControllerConfig(), dt)
    t = np.arange(0.0, 60.0, dt)
    ramp = np.minimum(1.0, t / 10.0)[:, None]
    decks = deck_f(t + 0.15) * ramp
    rates = rate_f(t + 0.15) * ramp + deck_f(t + 0.15) * (t[:, None] < 10.0) / 10.0
    cmds = [ctrl.command(t[k], decks[k], rates[k]) for k in range(len(t))]
    limits_check(geom, dt, cmds)
    err = np.array([np.max(np.abs(c.lengths - inverse_kinematics(geom, c.q_target))) for c in cmds])
    limited = np.array([any(c.limited.values()) for c in cmds])
    exact = err <= 1e-12
    assert exact.mean() > 0.95  # limits act only around the peaks
    # every inexact tick is a limited one or part of the catch-up within 0.5 s after one
    recent = np.convolve(limited.astype(float), np.ones(25))[: len(t)] > 0
    assert np.all(exact | recent)
    print(
        f'Beaufort 4 full scale: limited ticks {limited.sum()} / {len(t)}, '
        f'max leg error while limited {err.max() * 1e3:.2f} mm, counts {dict(ctrl.counts)}'
    )


def test_hold_brakes_then_returns_to_neutral_within_limits(
    geom: StewartGeometry, limits_check
) -> None:
    dt = 0.02
    cfg = ControllerConfig(neutral_return_after_s=1.0, neutral_return_speed_mps=0.1)
    ctrl = CompensationController(geom, cfg, dt)
    cmds: list[LegCommand] = []
    # 2 s of fast heave so the legs are moving when the input is lost at t = 2 s
    for k in range(100):
        t = k * dt
        cmds.append(
            ctrl.command(
                t,
                np.array([0, 0, 0.3 * np.sin(2.0 * t), 0.05 * np.sin(1.3 * t), 0, 0]),
                np.array([0, 0, 0.6 * np.cos(2.0 * t), 0.065 * np.cos(1.3 * t), 0, 0]),
            )
        )
    moving = np.max(np.abs(cmds[-1].velocities))
    assert moving > 0.2
    t_lost = 99 * dt
    holds = [ctrl.hold(t_lost + (k + 1) * dt) for k in range(500)]
    cmds += holds
    limits_check(geom, dt, cmds)
    modes = [c.mode for c in holds]
    n_hold = modes.count('hold')
    assert modes[:n_hold] == ['hold'] * n_hold and set(modes[n_hold:]) == {'neutral_return'}
    assert n_hold == pytest.approx(cfg.neutral_return_after_s / dt, abs=1)
    hold_len = np.array([c.lengths for c in holds[:n_hold]])
    n_brake = int(np.ceil(moving / (geom.leg_accel_max_mps2 * dt))) + 1
    assert np.all(hold_len[n_brake:] == hold_len[n_brake])  # at rest after braking at a_max
    assert np.all(np.array([c.velocities for c in holds[n_brake:n_hold]]) == 0.0)
    ret = np.array([c.lengths for c in holds[n_hold:]])
    neutral = ctrl.neutral_lengths
    assert np.max(np.abs(np.diff(ret, axis=0))) / dt <= cfg.neutral_return_speed_mps
    side = np.sign(hold_len[-1] - neutral)
    assert np.all((ret - neutral) * side >= -1e-15)  # never overshoots neutral
    np.testing.assert_allclose(ret[-1], neutral, atol=1e-12)  # arrived and rests there
    assert ctrl.counts['holds'] == n_hold and ctrl.counts['neutral_returns'] == 500 - n_hold
    # valid input again: resumes tracking smoothly, within limits
    resume = [ctrl.command(12.0 + k * dt, np.array([0, 0, 0.2, 0, 0, 0])) for k in range(200)]
    limits_check(geom, dt, cmds + resume)
    np.testing.assert_allclose(
        resume[-1].lengths, inverse_kinematics(geom, resume[-1].q_target), atol=1e-12
    )


def test_invalid_input_is_counted_and_held(geom: StewartGeometry) -> None:
    ctrl = CompensationController(geom, ControllerConfig(), 0.02)
    ctrl.command(0.0, np.zeros(6))
    cmd = ctrl.command(0.02, np.array([0, 0, np.nan, 0, 0, 0]))
    assert cmd.mode == 'hold' and ctrl.counts['invalid_input'] == 1
    cmd = ctrl.command(0.04, np.zeros(6), np.array([np.inf, 0, 0, 0, 0, 0]))
    assert cmd.mode == 'hold' and ctrl.counts['invalid_input'] == 2
    with pytest.raises(ValueError, match='shape'):
        ctrl.command(0.06, np.zeros(3))


def test_hold_without_any_valid_input_returns_to_neutral(geom: StewartGeometry) -> None:
    ctrl = CompensationController(geom, ControllerConfig(neutral_return_after_s=0.5), 0.02)
    modes = [ctrl.hold(5.0 + k * 0.02).mode for k in range(40)]
    assert modes[:25] == ['hold'] * 25 and set(modes[25:]) == {'neutral_return'}
    np.testing.assert_array_equal(ctrl.last_lengths, ctrl.neutral_lengths)


def test_velocity_field_without_feedforward_is_the_position_step(geom: StewartGeometry) -> None:
    dt = 0.02
    ctrl = CompensationController(geom, ControllerConfig(velocity_feedforward=False), dt)
    prev = ctrl.last_lengths
    for k in range(200):
        t = k * dt
        cmd = ctrl.command(t, np.array([0, 0, 0.1 * np.sin(t), 0.02 * np.sin(0.7 * t), 0, 0]))
        np.testing.assert_allclose(cmd.velocities, (cmd.lengths - prev) / dt, atol=1e-12)
        prev = cmd.lengths
