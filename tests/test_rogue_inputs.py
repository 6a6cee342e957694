"""wave_sim's leg-command screen (issue 20), pure: what it refuses, and that it never refuses the
real controller.

:func:`wave_sim.actuator.command_violation` stands between any publisher of
/stewart/leg_command and the actuator model. Closed-form cases pin its boundaries (the stroke
exactly, the speed limit over the time since the last accepted command with its stated tolerance);
the invariant is that every command :class:`stewart_controller.compensation.CompensationController`
can produce passes it, whatever the input (steps far outside the workspace, NaN, holds, neutral
returns) and whichever of its commands the simulator did not accept (missed ticks), at control
rates whose period is not a whole number of nanoseconds. The node-level behaviour (refused,
counted, held; the tick still answered by the controller) is in ros_ws/src/wave_sim/test/test_node.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from stewart_controller.compensation import CompensationController, ControllerConfig
from stewart_controller.geometry import StewartGeometry
from stewart_controller.kinematics import inverse_kinematics
from wave_sim.actuator import SPEED_TOLERANCE, command_violation
from wavecomp_common.time_utils import NS

GEOM = StewartGeometry()
NEUTRAL = inverse_kinematics(GEOM, GEOM.neutral_pose)
DT = 0.02
ZERO = np.zeros(6)


def test_the_stroke_is_checked_exactly_both_ends_included() -> None:
    lo, hi = GEOM.leg_min_m, GEOM.leg_max_m
    at_ends = np.array([lo, hi, lo, hi, lo, hi])
    assert command_violation(GEOM, at_ends, ZERO, at_ends, DT) == ''
    for i, beyond in ((0, np.nextafter(lo, 0.0)), (1, np.nextafter(hi, 10.0))):
        p = at_ends.copy()
        p[i] = beyond
        why = command_violation(GEOM, p, ZERO, at_ends, DT)
        assert f'leg_{i + 1} length' in why and 'outside the stroke' in why


@pytest.mark.parametrize('length', [50.0, 1e6, -1.0, 0.0])
def test_absurd_lengths_are_refused(length: float) -> None:
    assert 'outside the stroke' in command_violation(GEOM, np.full(6, length), ZERO, NEUTRAL, DT)


@pytest.mark.parametrize(
    ('lengths', 'velocities'),
    [
        (np.r_[NEUTRAL[:5], np.nan], ZERO),
        (np.r_[NEUTRAL[:5], np.inf], ZERO),
        (NEUTRAL, np.r_[ZERO[:5], np.nan]),
        (NEUTRAL[:5], ZERO[:5]),
    ],
)
def test_non_finite_or_short_commands_are_refused(
    lengths: np.ndarray, velocities: np.ndarray
) -> None:
    assert 'not 6 finite' in command_violation(GEOM, lengths, velocities, NEUTRAL, DT)


def test_the_change_is_limited_by_the_speed_limit_over_the_time_since_the_last_accepted() -> None:
    v = GEOM.leg_speed_max_mps
    one = np.zeros(6)
    one[3] = 1.0
    assert command_violation(GEOM, NEUTRAL + v * DT * one, ZERO, NEUTRAL, DT) == ''
    assert command_violation(GEOM, NEUTRAL - v * DT * one, ZERO, NEUTRAL, DT) == ''
    too_fast = NEUTRAL + v * DT * (1.0 + 2.0 * SPEED_TOLERANCE) * one
    why = command_violation(GEOM, too_fast, ZERO, NEUTRAL, DT)
    assert why.startswith('leg_4 moves') and 'speed limit' in why
    # two ticks since the last accepted command (one missed): twice the change is allowed
    assert command_violation(GEOM, NEUTRAL + 2 * v * DT * one, ZERO, NEUTRAL, 2 * DT) == ''
    # no time since the last accepted command: only the same lengths pass
    assert command_violation(GEOM, NEUTRAL, ZERO, NEUTRAL, 0.0) == ''
    assert command_violation(GEOM, NEUTRAL + 1e-6 * one, ZERO, NEUTRAL, 0.0) != ''
    assert command_violation(GEOM, NEUTRAL + 1e-6 * one, ZERO, NEUTRAL, -DT) != ''


def test_the_commanded_velocity_is_limited_too() -> None:
    v = GEOM.leg_speed_max_mps
    assert command_violation(GEOM, NEUTRAL, np.full(6, -v), NEUTRAL, DT) == ''
    vel = np.zeros(6)
    vel[5] = v * (1.0 + 2.0 * SPEED_TOLERANCE)
    why = command_violation(GEOM, NEUTRAL, vel, NEUTRAL, DT)
    assert why.startswith('leg_6 velocity') and 'speed limit' in why
    assert command_violation(GEOM, NEUTRAL, np.full(6, 1e6), NEUTRAL, DT) != ''


def _aggressive_inputs(n: int, seed: int) -> list[np.ndarray | None]:
    """Deck forecasts that drive the limiter hard: seeded random steps (often unreachable, so
    projected), NaN (counted, held), None (hold) and a long hold (neutral return)."""
    rng = np.random.default_rng(seed)
    out: list[np.ndarray | None] = []
    deck = np.zeros(6)
    for k in range(n):
        if k % 7 == 0:
            deck = np.r_[
                rng.uniform(-0.5, 0.5, 2), rng.uniform(-2.5, 2.5), rng.uniform(-0.5, 0.5, 3)
            ]
        r = rng.uniform()
        if 200 <= k < 200 + 150:
            out.append(None)  # input lost for > neutral_return_after_s at every rate here
        elif r < 0.05:
            out.append(np.full(6, np.nan))
        elif r < 0.1:
            out.append(None)
        else:
            out.append(deck + rng.normal(0.0, 0.05, 6))
    return out


@pytest.mark.parametrize('feedforward', [True, False])
@pytest.mark.parametrize('rate_hz', [50.0, 30.0, 3.0])
def test_no_command_of_the_real_controller_is_ever_refused(
    rate_hz: float, feedforward: bool
) -> None:
    # The controller runs at control_dt_s = 1/rate (as the graph sets it); the sim's stamps are
    # whole nanoseconds, round(1e9/rate) per tick. A seeded fifth of the commands is not accepted
    # by the sim (missed or late): the next one is checked against the last accepted.
    dt = 1.0 / rate_hz
    dt_ns = int(round(NS / rate_hz))
    cfg = ControllerConfig(velocity_feedforward=feedforward, neutral_return_after_s=2.0)
    ctrl = CompensationController(GEOM, cfg, dt)
    rng = np.random.default_rng(20)
    ref, ref_ns = NEUTRAL.copy(), -dt_ns  # the legs at rest before tick 0
    checked = refused = 0
    modes: set[str] = set()
    limited = 0
    for k, deck in enumerate(_aggressive_inputs(400 + int(3 * rate_hz), seed=int(rate_hz))):
        t_s = k * dt
        cmd = ctrl.hold(t_s) if deck is None else ctrl.command(t_s, deck)
        modes.add(cmd.mode)
        limited += any(n for kind, n in cmd.limited.items() if kind in ('speed', 'accel'))
        why = command_violation(GEOM, cmd.lengths, cmd.velocities, ref, (k * dt_ns - ref_ns) / NS)
        checked += 1
        refused += bool(why)
        assert why == '', f'tick {k} ({cmd.mode}): {why}'
        if rng.uniform() < 0.8:
            ref, ref_ns = cmd.lengths, k * dt_ns
    assert checked > 400 and refused == 0
    # the sequence did exercise every mode of the controller and its speed/acceleration limits
    assert modes == {'track', 'hold', 'neutral_return'} and limited > 10
