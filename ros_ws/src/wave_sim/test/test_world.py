"""Tests of the PyBullet world: closed-chain fidelity, deck tracking, dynamics, limits, lifecycle.

Tolerances (measured values in docs/physics.md):
  static fidelity   legs at IK lengths, settled: pose 1 mm / 0.01 deg, legs 1 mm (spec of issue 3)
  deck tracking     Beaufort-4-like sinusoids:   heave 1 mm, roll/pitch 0.01 deg
  dynamic following moving pose + moving deck: pose 1 mm / 0.01 deg
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pybullet as p
import pytest
from scipy.spatial.transform import Rotation

from stewart_controller.geometry import StewartGeometry
from stewart_controller.kinematics import inverse_kinematics, top_points_in_deck
from wave_sim.bench_physics import compensating_pose, deck_reference
from wave_sim.world import SimWorld, WorldConfig, WorldConfigError, WorldError
from wavecomp_common.config import ConfigError, from_mapping

GEOM = StewartGeometry()
D = np.radians
POS_TOL_M, ANG_TOL_RAD, LEG_TOL_M = 1e-3, D(0.01), 1e-3

N = GEOM.neutral_pose
POSES = {
    'neutral': N,
    'heave+0.3': N + [0, 0, 0.3, 0, 0, 0],
    'heave-0.3': N + [0, 0, -0.3, 0, 0, 0],
    'roll10': N + [0, 0, 0, D(10), 0, 0],
    'pitch-10': N + [0, 0, 0, 0, D(-10), 0],
    'yaw15': N + [0, 0, 0, 0, 0, D(15)],
    'combined': N + [0.3, -0.2, 0.1, D(5), D(5), D(-10)],
}


@pytest.fixture(scope='module')
def world() -> Iterator[SimWorld]:
    w = SimWorld(WorldConfig(), GEOM)
    yield w
    w.close()


def _pose_error(w: SimWorld, q: np.ndarray) -> tuple[float, float]:
    err = w.platform_pose_in_deck() - q
    return float(np.abs(err[:3]).max()), float(np.abs(err[3:]).max())


def _rates(fn, t: float, eps: float = 1e-4) -> np.ndarray:  # noqa: ANN001 - f(t) -> ndarray
    return (fn(t + eps) - fn(t - eps)) / (2 * eps)


# ---------------------------------------------------------------------------- configuration
def test_defaults_and_validation() -> None:
    cfg = WorldConfig()
    assert cfg.physics_hz == 250.0 and cfg.physics_dt <= 1 / 240 and cfg.gui is False
    assert cfg.physics_hz % 50.0 == 0.0  # an integer number of physics steps per 50 Hz control tick
    for bad in (
        {'physics_hz': 100.0},
        {'physics_hz': 5000.0},
        {'solver': 'magic'},
        {'erp': 1.5},
        {'leg_servo_bandwidth_rad_s': 500.0},
        {'solver_iterations': 0},
    ):
        with pytest.raises(WorldConfigError):
            WorldConfig(**bad)
    assert issubclass(WorldConfigError, ConfigError) and issubclass(WorldConfigError, WorldError)
    assert from_mapping(WorldConfig, {'physics_hz': 480.0}).physics_dt == pytest.approx(1 / 480)
    with pytest.raises(ConfigError, match='physics_hz'):
        from_mapping(WorldConfig, {'physics_hz': 10.0})


def test_every_massive_link_has_inertia(world: SimWorld) -> None:
    c = world.client_id
    bodies = [(world._rig, k) for k in range(p.getNumJoints(world._rig, physicsClientId=c))]
    for body, link in bodies + [(world._platform, -1)]:
        mass, _, inertia = p.getDynamicsInfo(body, link, physicsClientId=c)[:3]
        assert mass > 0 and min(inertia) > 0, (body, link)
    # the payload is on the platform: pad + payload
    assert (
        p.getDynamicsInfo(world._platform, -1, physicsClientId=c)[0]
        == GEOM.top_mass_kg + GEOM.payload_kg
    )


# ---------------------------------------------------------------------------- reset / frames
def test_reset_is_consistent_and_frames_follow_the_contract(world: SimWorld) -> None:
    hrp = np.array([0.4, D(5), D(-3)])
    q = POSES['combined']
    world.reset(hrp, q)
    pos, quat = world.deck_pose()
    np.testing.assert_allclose(pos, [0, 0, 0.4], atol=1e-9)  # world z = PyBullet z - deck_height_m
    want = Rotation.from_euler('xyz', [hrp[1], hrp[2], 0.0])
    assert (Rotation.from_quat(quat).inv() * want).magnitude() < 1e-9
    np.testing.assert_allclose(world.platform_pose_in_deck(), q, atol=1e-9)
    ppos, pquat = world.platform_pose()
    np.testing.assert_allclose(ppos, pos + want.apply(q[:3]), atol=1e-9)
    assert (
        Rotation.from_quat(pquat).inv() * want * Rotation.from_euler('xyz', q[3:])
    ).magnitude() < 1e-9
    lengths, rates, _ = world.leg_states()
    np.testing.assert_allclose(lengths, inverse_kinematics(GEOM, q), atol=1e-12)
    np.testing.assert_array_equal(rates, 0.0)
    assert world.closure_error().max() < 1e-9


def test_reset_rejects_bad_input(world: SimWorld) -> None:
    with pytest.raises(WorldError, match='stroke'):
        world.reset(np.zeros(3), N + [0, 0, 2.0, 0, 0, 0])
    with pytest.raises(WorldError, match='range'):
        world.reset(np.array([0.0, D(25), 0.0]), N)
    with pytest.raises(WorldError):
        world.reset(np.zeros(2), N)
    with pytest.raises(WorldError):
        world.set_leg_targets(np.full(6, np.nan), np.zeros(6))
    with pytest.raises(WorldError):
        world.step(0)


# ---------------------------------------------------------------------------- (1) static fidelity
@pytest.mark.parametrize('name', list(POSES))
def test_fidelity_legs_at_ik_lengths_driven_from_neutral(world: SimWorld, name: str) -> None:
    """Start at neutral, command the IK lengths of the pose, settle: the pad sits at the pose."""
    q = POSES[name]
    world.reset(np.zeros(3), N)
    lengths = inverse_kinematics(GEOM, q)
    world.set_leg_targets(lengths, np.zeros(6))
    world.step(int(1.5 / world.physics_dt))
    e_pos, e_ang = _pose_error(world, q)
    assert e_pos < POS_TOL_M and e_ang < ANG_TOL_RAD, (name, e_pos, np.degrees(e_ang))
    assert np.abs(world.leg_states()[0] - lengths).max() < LEG_TOL_M
    assert world.closure_error().max() < 1e-4


@pytest.mark.parametrize('hrp', [(0.5, D(10), D(-8)), (-0.6, D(-15), D(12))])
def test_fidelity_on_a_tilted_deck(world: SimWorld, hrp: tuple[float, float, float]) -> None:
    """Same with the deck tilted (gravity loads the legs unevenly, with lateral components)."""
    for q in (POSES['combined'], POSES['roll10']):
        world.reset(np.array(hrp), N)
        world.set_leg_targets(inverse_kinematics(GEOM, q), np.zeros(6))
        world.step(int(1.5 / world.physics_dt))
        e_pos, e_ang = _pose_error(world, q)
        assert e_pos < POS_TOL_M and e_ang < ANG_TOL_RAD, (hrp, e_pos, np.degrees(e_ang))
        assert np.abs(world.leg_states()[0] - inverse_kinematics(GEOM, q)).max() < LEG_TOL_M


def test_fidelity_after_reset_at_pose(world: SimWorld) -> None:
    for name, q in POSES.items():
        world.reset(np.zeros(3), q)
        world.step(int(1.0 / world.physics_dt))
        e_pos, e_ang = _pose_error(world, q)
        assert e_pos < POS_TOL_M and e_ang < ANG_TOL_RAD, (name, e_pos, np.degrees(e_ang))


def test_static_leg_forces_match_closed_form_statics() -> None:
    """Near-massless legs: actuator forces solve  sum f_i u_i = m g z,  sum (A_i - t) x f_i u_i = c x m g z."""
    geom = StewartGeometry(leg_mass_kg=0.1)
    cfg = WorldConfig()
    with SimWorld(cfg, geom) as w:
        q = POSES['combined']
        w.reset(np.zeros(3), q)
        w.step(240)
        forces = w.leg_states()[2]
    tops = top_points_in_deck(geom, q)
    u = (tops - geom.base_points()) / inverse_kinematics(geom, q)[:, None]
    m = geom.top_mass_kg + geom.payload_kg
    z_c = (
        geom.top_mass_kg * geom.pad_thickness_m / 2 - geom.payload_kg * cfg.payload_height_m / 2
    ) / m
    com = Rotation.from_euler('xyz', q[3:]).apply([0, 0, z_c])
    weight = np.array([0, 0, -m * cfg.gravity_mps2])
    a = np.vstack([u.T, np.cross(tops - q[:3], u).T])  # (6, 6) wrench of unit leg forces
    f_ref = np.linalg.solve(a, -np.concatenate([weight, np.cross(com, weight)]))
    np.testing.assert_allclose(forces, f_ref, rtol=2e-3)


def test_payload_is_carried_by_the_legs() -> None:
    """Axial leg forces (vertical sum) grow by exactly the payload weight."""
    sums = []
    for payload in (0.0, 1000.0):
        geom = StewartGeometry(payload_kg=payload)
        with SimWorld(WorldConfig(), geom) as w:
            w.step(240)
            lengths, _, forces = w.leg_states()
            u = (top_points_in_deck(geom, geom.neutral_pose) - geom.base_points()) / lengths[
                :, None
            ]
            sums.append(float(forces @ u[:, 2]))
    assert sums[1] - sums[0] == pytest.approx(1000.0 * 9.81, rel=1e-3)


# ---------------------------------------------------------------------------- (2) deck tracking
def test_deck_tracks_beaufort4_motion_under_load(world: SimWorld) -> None:
    world.reset(deck_reference(0.0), N)
    per = 4  # 60 Hz commands at 240 Hz physics
    errs, xy = [], []
    for k in range(int(12.0 * 60)):
        t = k * per * world.physics_dt
        if t > 0.5:
            pos, quat = world.deck_pose()
            ref = deck_reference(t)
            roll, pitch, yaw = Rotation.from_quat(quat).as_euler('xyz')
            errs.append(np.abs([pos[2] - ref[0], roll - ref[1], pitch - ref[2]]))
            xy.append(max(abs(pos[0]), abs(pos[1]), abs(yaw)))
        world.set_deck_target(deck_reference(t), _rates(deck_reference, t))
        world.step(per)
    errs = np.max(errs, axis=0)
    assert errs[0] < 1e-3 and errs[1] < D(0.01) and errs[2] < D(0.01), (
        errs[0],
        np.degrees(errs[1:]),
    )
    assert max(xy) < 1e-9  # rotation axes through the deck origin: it moves only in z
    assert world.saturation_counts['deck_range'] == 0 and world.saturation_counts['deck_speed'] == 0


def test_deck_limits_are_clipped_and_counted(world: SimWorld) -> None:
    world.reset(np.zeros(3), N)
    before = dict(world.saturation_counts)
    world.set_deck_target(np.array([3.0, D(30), 0.0]), np.array([2.0, 0.0, 0.0]))
    assert world.saturation_counts['deck_range'] == before['deck_range'] + 1
    assert world.saturation_counts['deck_speed'] == before['deck_speed'] + 1
    speeds = []
    for _ in range(6 * 60):
        world.step(4)
        speeds.append(world.deck_state()[1])
    hrp, _ = world.deck_state()
    assert hrp[0] == pytest.approx(1.5, abs=1e-3) and hrp[1] == pytest.approx(D(20), abs=D(0.01))
    speeds = np.abs(speeds).max(axis=0)
    assert speeds[0] <= 0.5 + 1e-9 and speeds[1] <= D(20) + 1e-9


# ---------------------------------------------------------------------------- (3) dynamic case
def test_platform_follows_moving_pose_on_moving_deck(world: SimWorld) -> None:
    """Legs along the IK of a compensating pose (60 Hz commands with rate feed-forward), deck moving."""
    world.reset(deck_reference(0.0), compensating_pose(GEOM, 0.0))
    legs = lambda s: inverse_kinematics(GEOM, compensating_pose(GEOM, s))  # noqa: E731
    per = 4
    e_pos = e_ang = 0.0
    world_z = []
    for k in range(int(12.0 * 60)):
        t = k * per * world.physics_dt
        q = compensating_pose(GEOM, t)
        if t > 0.5:
            ep, ea = _pose_error(world, q)
            e_pos, e_ang = max(e_pos, ep), max(e_ang, ea)
            world_z.append(world.platform_pose()[0][2])
        world.set_deck_target(deck_reference(t), _rates(deck_reference, t))
        world.set_leg_targets(legs(t), _rates(legs, t))
        world.step(per)
    assert e_pos < POS_TOL_M and e_ang < ANG_TOL_RAD, (e_pos, np.degrees(e_ang))
    # the pose cancels the deck heave/roll/pitch: the pad height in world stays near neutral (x/y motion aside)
    assert np.ptp(world_z) < 0.03


def test_leg_servo_step_response_is_speed_and_stroke_limited(world: SimWorld) -> None:
    world.reset(np.zeros(3), N)
    l0 = world.leg_states()[0]
    n_stroke = world.saturation_counts['leg_stroke']
    n_speed = world.saturation_counts['leg_speed']
    world.set_leg_targets(l0 + 0.3, np.full(6, 5.0))  # too fast a feed-forward: clipped + counted
    assert world.saturation_counts['leg_speed'] == n_speed + 1
    rates = []
    for _ in range(120):
        world.step(1)
        rates.append(world.leg_states()[1])
    assert np.abs(rates).max() <= GEOM.leg_speed_max_mps + 1e-9
    world.set_leg_targets(l0 + 0.3, np.zeros(6))
    world.step(240)
    np.testing.assert_allclose(world.leg_states()[0], l0 + 0.3, atol=1e-4)
    world.set_leg_targets(np.full(6, GEOM.leg_max_m + 0.5), np.zeros(6))  # beyond the stroke
    assert world.saturation_counts['leg_stroke'] == n_stroke + 1
    world.step(480)
    assert np.abs(world.leg_states()[0] - GEOM.leg_max_m).max() < 1e-3


def test_leg_force_limit_and_end_stop() -> None:
    """With 2 kN actuators the 1600 kg top cannot be held: forces saturate, legs sink onto the end stop."""
    geom = StewartGeometry(leg_force_max_n=2000.0)
    with SimWorld(WorldConfig(), geom) as w:
        w.step(int(2.0 / w.physics_dt))
        lengths, _, forces = w.leg_states()
    np.testing.assert_allclose(forces, 2000.0, rtol=1e-6)
    assert np.abs(lengths - geom.leg_min_m).max() < 2e-3


def test_dantzig_matches_sequential_impulse_solver() -> None:
    """Cross-check against the independent iterative solver (many iterations): same step response."""
    traj = {}
    for solver, iters in (('dantzig', 50), ('si', 400)):
        with SimWorld(WorldConfig(solver=solver, solver_iterations=iters), GEOM) as w:
            w.reset(np.zeros(3), N)
            w.set_leg_targets(inverse_kinematics(GEOM, POSES['combined']), np.zeros(6))
            w.set_deck_target(np.array([0.2, D(3), 0.0]), np.zeros(3))
            poses = []
            for _ in range(120):
                w.step(4)
                poses.append(w.platform_pose_in_deck())
            traj[solver] = np.array(poses)
    diff = np.abs(traj['dantzig'] - traj['si'])
    assert diff[:, :3].max() < 1e-3 and diff[:, 3:].max() < D(0.01)


# ---------------------------------------------------------------------------- (4) robustness, lifecycle
def test_no_nan_over_a_long_run(world: SimWorld) -> None:
    world.reset(deck_reference(0.0), compensating_pose(GEOM, 0.0))
    t0 = world.time_s
    per_tick = 5  # 50 Hz ticks at the default 250 Hz physics
    for k in range(int(60.0 * world.cfg.physics_hz / per_tick)):
        t = k * per_tick * world.physics_dt
        world.set_deck_target(deck_reference(t), _rates(deck_reference, t))
        world.set_leg_targets(inverse_kinematics(GEOM, compensating_pose(GEOM, t)), np.zeros(6))
        world.step(per_tick)
    assert world.time_s - t0 == pytest.approx(60.0)
    for v in (
        world.platform_pose_in_deck(),
        *world.leg_states(),
        *world.deck_pose(),
        *world.platform_pose(),
    ):
        assert np.all(np.isfinite(v))
    assert world.closure_error().max() < 1e-4


@pytest.mark.slow
def test_no_nan_over_a_ten_minute_run() -> None:
    with SimWorld(WorldConfig(), GEOM) as w:
        w.reset(deck_reference(0.0), compensating_pose(GEOM, 0.0))
        legs = lambda s: inverse_kinematics(GEOM, compensating_pose(GEOM, s))  # noqa: E731
        for k in range(int(600.0 * 60)):
            t = k * 4 * w.physics_dt
            w.set_deck_target(deck_reference(t), _rates(deck_reference, t))
            w.set_leg_targets(legs(t), _rates(legs, t))
            w.step(4)
        e_pos, e_ang = _pose_error(w, compensating_pose(GEOM, w.time_s))
        assert e_pos < POS_TOL_M and e_ang < ANG_TOL_RAD and w.closure_error().max() < 1e-4


def test_two_worlds_are_independent_and_close_cleanly() -> None:
    a = SimWorld(WorldConfig(physics_hz=240.0), GEOM)
    b = SimWorld(WorldConfig(physics_hz=480.0), GEOM)
    assert a.client_id != b.client_id
    a.set_deck_target(np.array([0.3, 0.0, 0.0]), np.zeros(3))
    a.step(480)
    b.step(480)
    assert a.deck_pose()[0][2] == pytest.approx(0.3, abs=1e-3)
    assert abs(b.deck_pose()[0][2]) < 1e-9
    assert a.time_s == pytest.approx(2.0) and b.time_s == pytest.approx(1.0)
    a.close()
    a.close()  # idempotent
    assert a.closed
    with pytest.raises(WorldError, match='closed'):
        a.step()
    b.step(10)  # b unaffected by a's disconnect
    np.testing.assert_allclose(b.platform_pose_in_deck(), N, atol=1e-6)
    b.close()


def test_runs_are_deterministic() -> None:
    """Two worlds fed the same commands end in bit-identical states (lockstep runs are reproducible)."""
    states = []
    for _ in range(2):
        with SimWorld(WorldConfig(), GEOM) as w:
            for k in range(60):
                t = k * 4 * w.physics_dt
                w.set_deck_target(deck_reference(t), _rates(deck_reference, t))
                w.set_leg_targets(inverse_kinematics(GEOM, compensating_pose(GEOM, t)), np.zeros(6))
                w.step(4)
            states.append(
                np.concatenate([w.platform_pose_in_deck(), *w.leg_states(), *w.deck_pose()])
            )
    np.testing.assert_array_equal(states[0], states[1])


# ---------------------------------------------------------------------------- (5) leg length definition
def test_leg_lengths_are_joint_centre_to_joint_centre(world: SimWorld) -> None:
    """leg_states lengths == |A_i - B_i| from the measured poses == distance of the measured joint centres."""
    world.reset(deck_reference(0.0), compensating_pose(GEOM, 0.0))
    for k in range(30):
        t = k * 4 * world.physics_dt
        world.set_deck_target(deck_reference(t), _rates(deck_reference, t))
        world.set_leg_targets(inverse_kinematics(GEOM, compensating_pose(GEOM, t)), np.zeros(6))
        world.step(4)
    lengths = world.leg_states()[0]
    dpos, dquat = world.deck_pose()
    ppos, pquat = world.platform_pose()
    b_world = dpos + Rotation.from_quat(dquat).apply(GEOM.base_points())
    a_world = ppos + Rotation.from_quat(pquat).apply(GEOM.top_points())
    np.testing.assert_allclose(world.base_joint_positions(), b_world, atol=1e-9)
    np.testing.assert_allclose(lengths, np.linalg.norm(a_world - b_world, axis=1), atol=1e-5)
    np.testing.assert_allclose(
        lengths, inverse_kinematics(GEOM, world.platform_pose_in_deck()), atol=1e-5
    )


# ---------------------------------------------------------------------------- rendering
def test_render_shows_the_landing_pad(world: SimWorld) -> None:
    world.reset(np.zeros(3), N)
    img = world.render(160, 120)
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    yellow = (img[:, :, 0] > 150) & (img[:, :, 1] > 120) & (img[:, :, 2] < 80)
    assert yellow.sum() > 20  # the marker ring is in view
    assert img.std() > 10
