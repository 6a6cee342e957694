"""Shared helpers of the stewart_controller tests: seeded workspace poses and a deck trajectory."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from stewart_controller.compensation import LegCommand
from stewart_controller.geometry import StewartGeometry
from stewart_controller.kinematics import inverse_kinematics, is_reachable


@pytest.fixture
def geom() -> StewartGeometry:
    return StewartGeometry()


@pytest.fixture
def limits_check() -> Callable[[StewartGeometry, float, list[LegCommand]], None]:
    """The function :func:`assert_within_limits`."""
    return assert_within_limits


@pytest.fixture
def workspace_poses() -> Callable[[StewartGeometry, int, int], np.ndarray]:
    """The function :func:`random_workspace_poses` (fixtures avoid importing conftest by name)."""
    return random_workspace_poses


@pytest.fixture
def deck_motion() -> tuple[Callable[..., np.ndarray], Callable[..., np.ndarray]]:
    """(:func:`beaufort4_deck`, :func:`beaufort4_deck_rate`)."""
    return beaufort4_deck, beaufort4_deck_rate


def random_workspace_poses(geom: StewartGeometry, n: int, seed: int) -> np.ndarray:
    """n reachable poses (rejection sampling around neutral: ±0.6 m, ±25°), shape (n, 6)."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        q = (
            geom.neutral_pose
            + np.r_[rng.uniform(-0.6, 0.6, 3), np.radians(rng.uniform(-25.0, 25.0, 3))]
        )
        if is_reachable(geom, q).ok:
            out.append(q)
    return np.array(out)


def beaufort4_deck(t: np.ndarray, seed: int = 4) -> np.ndarray:
    """Deck pose [x, y, z, roll, pitch, yaw] (world) of a ship in a Beaufort-4-like sea, (len(t), 6).

    Heave/roll/pitch are sums of 30 seeded random-phase harmonics of a Pierson-Moskowitz
    spectrum (Hs = 1.25 m, Tp = 6 s); heave RMS ≈ 0.3 m, roll RMS 3°, pitch RMS 1.5° — the motion
    of a mid-size ship's deck in a moderate breeze. Exact rate: :func:`beaufort4_deck_rate`.
    """
    return _deck(t, seed, 0)


def beaufort4_deck_rate(t: np.ndarray, seed: int = 4) -> np.ndarray:
    """Exact time derivative of :func:`beaufort4_deck`, (len(t), 6)."""
    return _deck(t, seed, 1)


def _deck(t: np.ndarray, seed: int, deriv: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    w = np.linspace(0.6, 2.2, 30)  # rad/s
    wp = 2 * np.pi / 6.0
    hs = 1.25
    s = (5.0 / 16.0) * hs**2 * wp**4 / w**5 * np.exp(-1.25 * (wp / w) ** 4)
    amp = np.sqrt(2 * s * (w[1] - w[0]))
    amp /= np.sqrt(np.sum(amp**2) / 2)  # unit RMS
    t = np.atleast_1d(np.asarray(t, dtype=float))
    out = np.zeros((len(t), 6))
    for col, rms in ((2, 0.3), (3, np.radians(3.0)), (4, np.radians(1.5))):
        ph = rng.uniform(0, 2 * np.pi, w.size)
        arg = np.outer(t, w) + ph
        out[:, col] = rms * (
            (np.sin(arg) * amp).sum(axis=1) if deriv == 0 else (np.cos(arg) * amp * w).sum(axis=1)
        )
    return out


def assert_within_limits(geom: StewartGeometry, dt: float, cmds: list[LegCommand]) -> None:
    """(C3) over a command sequence that starts from rest at the neutral lengths."""
    n0 = inverse_kinematics(geom, geom.neutral_pose)
    lengths = np.vstack([n0, n0] + [c.lengths for c in cmds])  # two rest samples before
    vel = np.vstack([np.zeros(6)] + [c.velocities for c in cmds])
    assert np.all(np.isfinite(lengths)) and np.all(np.isfinite(vel))
    assert np.all(lengths >= geom.leg_min_m) and np.all(lengths <= geom.leg_max_m)
    step = np.diff(lengths, axis=0)[1:] / dt  # s_k, k = 0..N-1
    assert np.max(np.abs(step)) <= geom.leg_speed_max_mps
    accel = np.diff(lengths, n=2, axis=0) / dt**2  # (L_k - 2L_{k-1} + L_{k-2}) / dt²
    assert np.max(np.abs(accel)) <= geom.leg_accel_max_mps2
    assert np.max(np.abs(vel)) <= geom.leg_speed_max_mps
    assert np.max(np.abs(np.diff(vel, axis=0))) / dt <= geom.leg_accel_max_mps2
    assert np.max(np.abs(vel[1:] - step)) / dt <= geom.leg_accel_max_mps2
