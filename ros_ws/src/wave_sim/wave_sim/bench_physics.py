"""Physics-only benchmark of :class:`wave_sim.world.SimWorld`: steps/s and real-time factor.

``python -m wave_sim.bench_physics`` times the default world (WorldConfig() defaults, default
StewartGeometry with the 1000 kg payload) in two scenarios:

* ``hold``:   legs and deck held still (pure physics step cost);
* ``driven``: Beaufort-4-like deck motion (0.2 m / 5.5 s heave, 2 deg / 6 s roll, 1.5 deg / 7 s pitch)
  with the legs commanded along the inverse kinematics of a compensating pose at 60 Hz, as the
  co-simulation does (targets precomputed, so only the world's own work is timed).

Real-time factor = simulated time / elapsed time. Wall-clock and process-CPU figures are both
printed (the CPU figure is less disturbed by other processes on a shared machine); the best of
``--repeats`` runs is reported. ``--sweep`` adds the fidelity/speed trade-off table: solver and
iteration count vs settled pose error (IK legs, payload, several poses) vs real-time factor.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable, Sequence

import numpy as np

from stewart_controller.geometry import StewartGeometry
from stewart_controller.kinematics import inverse_kinematics
from wave_sim.world import SimWorld, WorldConfig

CTRL_HZ = 60.0


def deck_reference(t: np.ndarray | float) -> np.ndarray:
    """Beaufort-4-like deck motion [heave m, roll rad, pitch rad] at time(s) t, shape (3,) or (3, N)."""
    t = np.asarray(t, dtype=float)
    return np.array(
        [
            0.2 * np.sin(2 * np.pi * t / 5.5),
            np.radians(2.0) * np.sin(2 * np.pi * t / 6.0),
            np.radians(1.5) * np.sin(2 * np.pi * t / 7.0 + 0.5),
        ]
    )


def compensating_pose(geom: StewartGeometry, t: float) -> np.ndarray:
    """Platform pose q (6,) in the deck frame that cancels deck_reference(t) plus small x/y/yaw motion."""
    h = deck_reference(t)
    return geom.neutral_pose + np.array(
        [
            0.05 * np.sin(2 * np.pi * t / 4.0),
            0.05 * np.cos(2 * np.pi * t / 5.0),
            -h[0],
            -h[1],
            -h[2],
            np.radians(3.0) * np.sin(2 * np.pi * t / 8.0),
        ]
    )


Timing = tuple[float, float, float]  # (wall s, process cpu s, simulated s)


def _timed(world: SimWorld, fn: Callable[[], None]) -> Timing:
    t0 = world.time_s
    w0, c0 = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w0, time.process_time() - c0, world.time_s - t0


def bench_hold(world: SimWorld, steps: int) -> Timing:
    """Timing of ``steps`` physics steps holding the neutral pose."""
    world.reset(np.zeros(3), world.geom.neutral_pose)
    world.step(10)
    return _timed(world, lambda: world.step(steps))


def bench_driven(world: SimWorld, steps: int) -> Timing:
    """Timing of about ``steps`` physics steps of the driven co-simulation pattern (60 Hz commands)."""
    g = world.geom
    per = max(1, int(round(world.cfg.physics_hz / CTRL_HZ)))
    ticks = max(1, steps // per)
    t = np.arange(ticks) * per * world.physics_dt
    eps = 1e-4
    deck = deck_reference(t).T
    deck_v = ((deck_reference(t + eps) - deck_reference(t - eps)) / (2 * eps)).T
    legs = np.array([inverse_kinematics(g, compensating_pose(g, ti)) for ti in t])
    legs_v = np.array(
        [
            (
                inverse_kinematics(g, compensating_pose(g, ti + eps))
                - inverse_kinematics(g, compensating_pose(g, ti - eps))
            )
            / (2 * eps)
            for ti in t
        ]
    )
    world.reset(deck[0], compensating_pose(g, 0.0))

    def run() -> None:
        for k in range(ticks):
            world.set_deck_target(deck[k], deck_v[k])
            world.set_leg_targets(legs[k], legs_v[k])
            world.step(per)

    return _timed(world, run)


def settled_error(world: SimWorld, settle_s: float = 1.0) -> tuple[float, float, float]:
    """Max settled errors over five poses with the legs held at their IK lengths: (pos m, angle rad, leg m).

    The platform starts at neutral and is driven to each pose by the leg servos, then settles.
    """
    g = world.geom
    d = np.radians
    poses = [
        g.neutral_pose,
        g.neutral_pose + [0, 0, 0.3, 0, 0, 0],
        g.neutral_pose + [0, 0, 0, d(10), 0, 0],
        g.neutral_pose + [0, 0, 0, 0, 0, d(15)],
        g.neutral_pose + [0.3, -0.2, 0.1, d(5), d(5), d(-10)],
    ]
    e_pos = e_ang = e_leg = 0.0
    for q in poses:
        world.reset(np.zeros(3), g.neutral_pose)
        lengths = inverse_kinematics(g, q)
        world.set_leg_targets(lengths, np.zeros(6))
        world.step(int(round(settle_s / world.physics_dt)))
        err = world.platform_pose_in_deck() - q
        e_pos = max(e_pos, float(np.abs(err[:3]).max()))
        e_ang = max(e_ang, float(np.abs(err[3:]).max()))
        e_leg = max(e_leg, float(np.abs(world.leg_states()[0] - lengths).max()))
    return e_pos, e_ang, e_leg


def best_of(
    world: SimWorld, fn: Callable[[SimWorld, int], Timing], steps: int, repeats: int
) -> Timing:
    """Best wall and CPU time of ``repeats`` runs of ``fn`` (and the sim time of one run)."""
    runs = [fn(world, steps) for _ in range(max(1, repeats))]
    return min(r[0] for r in runs), min(r[1] for r in runs), runs[0][2]


def main(argv: Sequence[str] | None = None) -> int:
    """Print steps/s and real-time factors of the default world; optionally the trade-off sweep."""
    ap = argparse.ArgumentParser(
        prog='python -m wave_sim.bench_physics', description=__doc__.split('\n')[0]
    )
    ap.add_argument(
        '--sim-seconds', type=float, default=10.0, help='simulated time per run [s] (default 10)'
    )
    ap.add_argument(
        '--repeats', type=int, default=3, help='runs per scenario; the best is reported (default 3)'
    )
    ap.add_argument(
        '--solver', choices=('dantzig', 'si'), default=None, help='override WorldConfig.solver'
    )
    ap.add_argument(
        '--iterations', type=int, default=None, help='override WorldConfig.solver_iterations'
    )
    ap.add_argument(
        '--physics-hz', type=float, default=None, help='override WorldConfig.physics_hz'
    )
    ap.add_argument(
        '--sweep', action='store_true', help='also print the solver/iterations trade-off table'
    )
    args = ap.parse_args(argv)

    overrides: dict[str, object] = {}
    if args.solver is not None:
        overrides['solver'] = args.solver
    if args.iterations is not None:
        overrides['solver_iterations'] = args.iterations
    if args.physics_hz is not None:
        overrides['physics_hz'] = args.physics_hz
    cfg = WorldConfig(**overrides)
    geom = StewartGeometry()
    steps = max(1, int(round(args.sim_seconds * cfg.physics_hz)))
    print(
        f'wave_sim physics benchmark: physics_hz={cfg.physics_hz:g} solver={cfg.solver} '
        f'solver_iterations={cfg.solver_iterations} erp={cfg.erp:g} payload={geom.payload_kg:g} kg, '
        f'{steps} steps x {args.repeats} runs (best reported)'
    )
    with SimWorld(cfg, geom) as world:
        for name, fn in (('hold', bench_hold), ('driven', bench_driven)):
            wall, cpu, sim = best_of(world, fn, steps, args.repeats)
            n = sim / world.physics_dt
            print(
                f'  {name:7s} {n / wall:8.0f} steps/s  {1e6 * wall / n:6.1f} us/step  '
                f'RTF wall {sim / wall:5.1f}x  RTF cpu {sim / cpu:5.1f}x'
            )
    if args.sweep:
        print(
            '\ntrade-off (settled error over 5 poses with payload; RTF = driven scenario, wall clock):'
        )
        print(
            f'  {"solver":8s} {"iter":>5s} {"pos err mm":>11s} {"ang err deg":>12s} {"leg err mm":>11s} '
            f'{"RTF wall":>9s} {"RTF cpu":>8s}'
        )
        cases = [
            ('si', 10),
            ('si', 20),
            ('si', 50),
            ('si', 100),
            ('si', 200),
            ('dantzig', cfg.solver_iterations),
        ]
        for solver, iters in cases:
            c = WorldConfig(**{**overrides, 'solver': solver, 'solver_iterations': iters})
            with SimWorld(c, geom) as world:
                e_pos, e_ang, e_leg = settled_error(world)
                wall, cpu, sim = best_of(world, bench_driven, steps, args.repeats)
            print(
                f'  {solver:8s} {iters:5d} {1e3 * e_pos:11.4f} {np.degrees(e_ang):12.5f} {1e3 * e_leg:11.4f} '
                f'{sim / wall:8.1f}x {sim / cpu:7.1f}x'
            )
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
