"""PyBullet world: the 3-DOF RRP wave platform (the ship deck) carrying the 6-DOF Stewart platform.

Construction (see ``docs/physics.md`` for the reasoning and the measured numbers)
--------------------------------------------------------------------------------
Two Featherstone multibodies per world:

* ``rig`` (fixed base on the ground): link 0 heave carriage (prismatic along world z), link 1
  pitch cradle (revolute about y), link 2 deck (revolute about x; a ``deck_size_m`` square box
  under the deck plane). Both rotation axes pass through the deck origin, so the deck origin only
  moves in z and the deck orientation is ``R = Ry(pitch) Rx(roll)`` (scipy ``'xyz'`` =
  ``[roll, pitch, 0]``). Then, per leg ``i`` (links ``3 + 3i`` .. ``5 + 3i``): the universal joint
  at ``B_i`` (two revolute joints about axes normal to the neutral leg direction, with a light
  cross link between them), the cylinder link, the prismatic actuator joint, and the rod link
  whose frame origin is the top joint centre (``leg length = leg_min_m + joint position``).
* ``top`` (floating base): the landing pad plate, the payload box hanging under it (one rigid
  body; combined mass, centre of mass and inertia) and the landing-pad marker (visual only).

The six loops are closed by ``JOINT_POINT2POINT`` constraints (= spherical joints) between each
rod tip and the top joint ``a_i``. A point-to-point constraint *inside* one multibody diverges
in PyBullet (its effective mass misses the cross terms), hence the separate ``top`` body.
No link has a collision shape (nothing collides, the broadphase is empty): every massive link
gets its inertia set explicitly and checked. The default constraint solver is PyBullet's
MLCP/Dantzig solver: it solves the 27 constraint rows (18 loop closures, 6 leg motors, 3 deck
motors) exactly each step, so the closed chain does not sag under the payload and is faster than
the sequential-impulse solver at a usable iteration count.

Servos: the legs and the deck joints are PyBullet position motors used as a velocity servo with
position feedback and velocity feed-forward, ``v_cmd = clip(v_ref + w (x_ref - x), +-v_max)``, held
by a constraint whose force is bounded by the force limit (``w`` = servo bandwidth [rad/s]).
Between two ``set_*`` calls the reference is extrapolated with the commanded velocity (first-order
hold, at most ``max_extrapolation_s``). Passive joints have their motors switched off.

Frames: PyBullet world z is the ground; the contract frame ``world`` is the same with
``z_world = z_pybullet - deck_height_m`` (deck calm-water height at z = 0).
"""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from stewart_controller.geometry import StewartGeometry
from stewart_controller.kinematics import inverse_kinematics, top_points_in_deck
from wavecomp_common.config import ConfigError, param, validate


class _LazyModule:
    """Imports ``pybullet`` on first use, so config-only imports (``wavecomp config``) stay light
    and their stdout clean: pybullet prints its build time on C stdout when imported."""

    def __init__(self, name: str) -> None:
        self._name = name

    def __getattr__(self, attr: str) -> Any:
        mod = importlib.import_module(self._name)
        globals()['p'] = mod
        return getattr(mod, attr)


p: Any = _LazyModule('pybullet')


class WorldError(RuntimeError):
    """The PyBullet world is misconfigured, was used after close(), or its physics diverged."""


class WorldConfigError(ConfigError, WorldError):
    """A WorldConfig value is out of range or inconsistent (both a ConfigError and a WorldError)."""


@dataclass(frozen=True)
class WorldConfig:
    """Physics, solver, wave-platform and servo settings of :class:`SimWorld` (SI units)."""

    physics_hz: float = param(
        250.0, 240.0, 2000.0, 'Hz', 'physics rate; the step 1/physics_hz is <= 1/240 s'
    )
    solver: str = param(
        'dantzig',
        doc='constraint solver: dantzig = exact MLCP (default), si = sequential impulse',
        choices=('dantzig', 'si'),
    )
    solver_iterations: int = param(
        50, 1, 2000, '', 'sequential-impulse iterations (si solver; dantzig fallback)'
    )
    erp: float = param(
        0.2,
        0.0,
        1.0,
        '',
        'error reduction per step of the loop-closure constraints (drift correction)',
    )
    constraint_max_force_n: float = param(
        1.0e7, 1.0e4, 1.0e9, 'N', 'force bound of each loop-closure row'
    )
    gravity_mps2: float = param(9.81, 0.0, 20.0, 'm/s^2', 'gravity (along -z)')
    gui: bool = param(False, doc='open the PyBullet GUI instead of headless DIRECT')
    deck_height_m: float = param(
        4.0, 0.5, 50.0, 'm', 'deck height above the ground plane at heave 0'
    )
    deck_size_m: float = param(8.0, 1.0, 50.0, 'm', 'side of the square deck box')
    deck_thickness_m: float = param(
        0.3, 0.05, 5.0, 'm', 'deck box thickness (below the deck plane z = 0)'
    )
    deck_mass_kg: float = param(12000.0, 10.0, 1.0e6, 'kg', 'mass of the deck (roll link)')
    carriage_mass_kg: float = param(4000.0, 10.0, 1.0e6, 'kg', 'mass of the heave carriage')
    cradle_mass_kg: float = param(
        1000.0, 10.0, 1.0e6, 'kg', 'mass of the pitch cradle (gimbal between pitch and roll)'
    )
    heave_max_m: float = param(1.5, 0.01, 10.0, 'm', 'wave platform heave range +- (Table 1)')
    tilt_max_deg: float = param(
        20.0, 0.1, 45.0, 'deg', 'wave platform roll and pitch range +- (Table 1)'
    )
    heave_speed_max_mps: float = param(
        0.5, 0.01, 10.0, 'm/s', 'wave platform heave speed limit (Table 1)'
    )
    tilt_rate_max_dps: float = param(
        20.0, 0.1, 360.0, 'deg/s', 'wave platform roll/pitch rate limit (Table 1)'
    )
    heave_force_max_n: float = param(2.0e6, 1.0e3, 1.0e9, 'N', 'heave actuator force limit')
    tilt_torque_max_nm: float = param(
        5.0e6, 1.0e3, 1.0e9, 'N*m', 'roll and pitch actuator torque limit'
    )
    deck_servo_bandwidth_rad_s: float = param(
        60.0, 1.0, 2000.0, 'rad/s', 'wave platform position-loop bandwidth'
    )
    leg_servo_bandwidth_rad_s: float = param(
        50.0, 1.0, 2000.0, 'rad/s', 'leg position-loop bandwidth'
    )
    max_extrapolation_s: float = param(
        0.1, 0.0, 10.0, 's', 'hold targets after this long without a new command'
    )
    payload_size_m: float = param(
        1.6, 0.1, 20.0, 'm', 'side of the square payload box under the pad'
    )
    payload_height_m: float = param(0.4, 0.01, 5.0, 'm', 'height of the payload box under the pad')

    def __post_init__(self) -> None:
        try:
            validate(self)
        except ConfigError as exc:
            raise WorldConfigError(f'invalid WorldConfig: {exc}') from None
        for name in ('deck_servo_bandwidth_rad_s', 'leg_servo_bandwidth_rad_s'):
            if getattr(self, name) / self.physics_hz > 1.0:
                msg = (
                    f'invalid WorldConfig: {name} ({getattr(self, name)}) must be <= physics_hz '
                    f'({self.physics_hz}); the discrete servo gain is bandwidth / physics_hz <= 1'
                )
                raise WorldConfigError(msg)

    @property
    def physics_dt(self) -> float:
        """Physics step 1/physics_hz [s]."""
        return 1.0 / self.physics_hz


def _box_inertia(m: float, size: tuple[float, float, float]) -> np.ndarray:
    x, y, z = size
    return m / 12.0 * np.array([y * y + z * z, x * x + z * z, x * x + y * y])


def _cylinder_inertia(m: float, r: float, h: float) -> np.ndarray:
    t = m * (3.0 * r * r + h * h) / 12.0
    return np.array([t, t, 0.5 * m * r * r])


def _frame_with_z(n: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) whose z column is the unit vector n, x column horizontal if possible."""
    n = n / np.linalg.norm(n)
    x = np.cross([0.0, 1.0, 0.0], n)
    if np.linalg.norm(x) < 1e-6:
        x = np.cross(n, [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(n, x), n])


def _as_list(name: str, value: np.ndarray, size: int) -> list[float]:
    """``size`` finite floats from an array-like (plain list: cheap to clip and to pass to PyBullet)."""
    try:
        out = np.asarray(value, dtype=float).ravel().tolist()
    except (TypeError, ValueError):
        out = []
    if len(out) != size or not all(map(math.isfinite, out)):
        msg = f'{name} must be {size} finite numbers, got {value!r}'
        raise WorldError(msg)
    return out


class SimWorld:
    """One PyBullet physics client with the wave platform and the Stewart platform.

    Several worlds may exist in one process (each owns its ``physicsClientId``); only one can use
    the GUI. All poses are returned in the contract ``world`` frame (z offset by
    ``-deck_height_m``) or in the ``deck`` frame as stated.
    """

    # rig link indices
    _HEAVE, _PITCH, _ROLL = 0, 1, 2
    _DECK = 2

    def __init__(self, cfg: WorldConfig, geom: StewartGeometry) -> None:
        self.cfg = cfg
        self.geom = geom
        self._dt = cfg.physics_dt
        self._closed = True
        self._cid = p.connect(p.GUI if cfg.gui else p.DIRECT)
        if self._cid < 0:
            msg = 'could not connect to PyBullet (only one GUI per process is possible)'
            raise WorldError(msg)
        self._closed = False
        self._steps = 0
        self._base = geom.base_points()
        self._top = geom.top_points()
        self._sat = {'leg_stroke': 0, 'leg_speed': 0, 'deck_range': 0, 'deck_speed': 0}
        try:
            self._setup_engine()
            self._build()
        except Exception:
            self.close()
            raise
        self.reset(np.zeros(3), geom.neutral_pose)

    # ------------------------------------------------------------------ construction
    def _setup_engine(self) -> None:
        cfg, c = self.cfg, self._cid
        p.resetSimulation(physicsClientId=c)
        p.setGravity(0.0, 0.0, -cfg.gravity_mps2, physicsClientId=c)
        solver = (
            p.CONSTRAINT_SOLVER_LCP_DANTZIG
            if cfg.solver == 'dantzig'
            else p.CONSTRAINT_SOLVER_LCP_SI
        )
        p.setPhysicsEngineParameter(
            fixedTimeStep=self._dt,
            numSubSteps=0,
            numSolverIterations=cfg.solver_iterations,
            erp=cfg.erp,
            constraintSolverType=solver,
            physicsClientId=c,
        )
        if cfg.gui:
            p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=c)
            p.resetDebugVisualizerCamera(
                12.0, 35.0, -28.0, [0.0, 0.0, cfg.deck_height_m + 1.5], physicsClientId=c
            )

    def _visual(
        self,
        shape: int,
        rgba: tuple[float, ...],
        pos: tuple[float, float, float] = (0.0, 0.0, 0.0),
        **kw: object,
    ) -> int:
        return p.createVisualShape(
            shape,
            rgbaColor=list(rgba),
            visualFramePosition=list(pos),
            physicsClientId=self._cid,
            **kw,
        )

    def _build(self) -> None:
        cfg, g, c = self.cfg, self.geom, self._cid
        # ground (visual only) and the pedestal column of the wave platform (visual of the rig base)
        ground = self._visual(p.GEOM_BOX, (0.45, 0.55, 0.65, 1.0), halfExtents=[40.0, 40.0, 0.01])
        self._ground = p.createMultiBody(0.0, -1, ground, [0.0, 0.0, -0.01], physicsClientId=c)
        column_h = max(cfg.deck_height_m - cfg.deck_thickness_m - 0.6, 0.1)
        column = self._visual(
            p.GEOM_BOX,
            (0.35, 0.35, 0.38, 1.0),
            (0.0, 0.0, column_h / 2),
            halfExtents=[0.9, 0.9, column_h / 2],
        )

        # rig links
        masses: list[float] = []
        inertias: list[np.ndarray] = []
        coms: list[list[float]] = []
        positions: list[list[float]] = []
        orientations: list[list[float]] = []
        parents: list[int] = []
        types: list[int] = []
        axes: list[list[float]] = []
        visuals: list[int] = []

        def add(
            mass: float,
            inertia: np.ndarray,
            com: np.ndarray | list[float],
            pos: np.ndarray | list[float],
            orn: np.ndarray | list[float],
            parent: int,
            jtype: int,
            axis: list[float],
            vis: int = -1,
        ) -> int:
            masses.append(float(mass))
            inertias.append(np.asarray(inertia, dtype=float))
            coms.append([float(v) for v in com])
            positions.append([float(v) for v in pos])
            orientations.append([float(v) for v in orn])
            parents.append(parent + 1)  # PyBullet: 0 = base, k = link k-1
            types.append(jtype)
            axes.append(axis)
            visuals.append(vis)
            return len(masses) - 1

        ident = [0.0, 0.0, 0.0, 1.0]
        t_d, s_d = cfg.deck_thickness_m, cfg.deck_size_m
        carriage_vis = self._visual(
            p.GEOM_BOX, (0.3, 0.3, 0.33, 1.0), (0.0, 0.0, -t_d - 0.3), halfExtents=[1.0, 1.0, 0.3]
        )
        deck_vis = self._visual(
            p.GEOM_BOX,
            (0.55, 0.55, 0.6, 1.0),
            (0.0, 0.0, -t_d / 2),
            halfExtents=[s_d / 2, s_d / 2, t_d / 2],
        )
        heave = add(
            cfg.carriage_mass_kg,
            _box_inertia(cfg.carriage_mass_kg, (2.0, 2.0, 0.6)),
            [0, 0, -t_d - 0.3],
            [0, 0, cfg.deck_height_m],
            ident,
            -1,
            p.JOINT_PRISMATIC,
            [0, 0, 1],
            carriage_vis,
        )
        pitch = add(
            cfg.cradle_mass_kg,
            _box_inertia(cfg.cradle_mass_kg, (1.0, 1.0, 1.0)),
            [0, 0, 0],
            [0, 0, 0],
            ident,
            heave,
            p.JOINT_REVOLUTE,
            [0, 1, 0],
        )
        deck = add(
            cfg.deck_mass_kg,
            _box_inertia(cfg.deck_mass_kg, (s_d, s_d, t_d)),
            [0, 0, -t_d / 2],
            [0, 0, 0],
            ident,
            pitch,
            p.JOINT_REVOLUTE,
            [1, 0, 0],
            deck_vis,
        )

        # legs: cylinder from the base joint up, rod from the top joint down; they overlap at full stroke
        lr = 0.95 * g.leg_min_m
        lc = max(g.leg_max_m - lr + 0.1 * g.leg_min_m, 0.5 * g.leg_min_m)
        rc, rr = 0.12, 0.07
        m_cross, m_cyl, m_rod = 0.02 * g.leg_mass_kg, 0.58 * g.leg_mass_kg, 0.40 * g.leg_mass_kg
        self._rod_com = np.array([0.0, 0.0, -lr / 2])
        cyl_vis = self._visual(
            p.GEOM_CYLINDER, (0.85, 0.35, 0.1, 1.0), (0.0, 0.0, lc / 2), radius=rc, length=lc
        )
        rod_vis = self._visual(
            p.GEOM_CYLINDER, (0.85, 0.85, 0.85, 1.0), (0.0, 0.0, -lr / 2), radius=rr, length=lr
        )
        joint_vis = self._visual(p.GEOM_SPHERE, (0.2, 0.2, 0.2, 1.0), radius=0.16)
        neutral_top = top_points_in_deck(g, g.neutral_pose)
        self._leg_frames: list[np.ndarray] = []
        self._u1: list[int] = []
        self._u2: list[int] = []
        self._legs: list[int] = []
        for i in range(6):
            frame = _frame_with_z(neutral_top[i] - self._base[i])
            self._leg_frames.append(frame)
            u1 = add(
                m_cross,
                np.full(3, m_cross * 0.1**2),
                [0, 0, 0],
                self._base[i],
                Rotation.from_matrix(frame).as_quat(),
                deck,
                p.JOINT_REVOLUTE,
                [1, 0, 0],
                joint_vis,
            )
            u2 = add(
                m_cyl,
                _cylinder_inertia(m_cyl, rc, lc),
                [0, 0, lc / 2],
                [0, 0, 0],
                ident,
                u1,
                p.JOINT_REVOLUTE,
                [0, 1, 0],
                cyl_vis,
            )
            rod = add(
                m_rod,
                _cylinder_inertia(m_rod, rr, lr),
                self._rod_com,
                [0, 0, g.leg_min_m],
                ident,
                u2,
                p.JOINT_PRISMATIC,
                [0, 0, 1],
                rod_vis,
            )
            self._u1.append(u1)
            self._u2.append(u2)
            self._legs.append(rod)

        n = len(masses)
        self._link_com = np.array(
            coms
        )  # COM offsets in the link frames (inertial frames unrotated)
        self._rig = p.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=-1,
            baseVisualShapeIndex=column,
            basePosition=[0, 0, 0],
            linkMasses=masses,
            linkCollisionShapeIndices=[-1] * n,
            linkVisualShapeIndices=visuals,
            linkPositions=positions,
            linkOrientations=orientations,
            linkInertialFramePositions=coms,
            linkInertialFrameOrientations=[ident] * n,
            linkParentIndices=parents,
            linkJointTypes=types,
            linkJointAxis=axes,
            useMaximalCoordinates=0,
            physicsClientId=c,
        )
        for k in range(n):
            self._set_inertia(self._rig, k, inertias[k])

        # top platform: pad plate (z in [0, t]) + payload box under it (z in [-h, 0]), one rigid body
        t_p, s_p = g.pad_thickness_m, g.pad_size_m
        s_l, h_l = cfg.payload_size_m, cfg.payload_height_m
        m_p, m_l = g.top_mass_kg, g.payload_kg
        m_top = m_p + m_l
        z_c = (m_p * t_p / 2 - m_l * h_l / 2) / m_top
        inertia_top = (
            _box_inertia(m_p, (s_p, s_p, t_p))
            + _box_inertia(m_l, (s_l, s_l, h_l))
            + np.array([1.0, 1.0, 0.0]) * (m_p * (t_p / 2 - z_c) ** 2 + m_l * (h_l / 2 + z_c) ** 2)
        )
        self._top_com = np.array([0.0, 0.0, z_c])
        top_vis = self._pad_visual()
        self._platform = p.createMultiBody(
            baseMass=m_top,
            baseCollisionShapeIndex=-1,
            baseVisualShapeIndex=top_vis,
            basePosition=[0, 0, cfg.deck_height_m + g.neutral_height_m],
            baseInertialFramePosition=list(self._top_com),
            physicsClientId=c,
        )
        self._set_inertia(self._platform, -1, inertia_top)
        self._color_pad()

        # motors: passive joints off (no solver rows at zero force); actuated joints get their limits
        passive = self._u1 + self._u2
        p.setJointMotorControlArray(
            self._rig,
            passive,
            p.VELOCITY_CONTROL,
            targetVelocities=[0.0] * 12,
            forces=[0.0] * 12,
            physicsClientId=c,
        )
        self._deck_joints = [self._HEAVE, self._ROLL, self._PITCH]  # order of hrp
        tilt_rate = np.radians(cfg.tilt_rate_max_dps)
        self._deck_vmax = np.array([cfg.heave_speed_max_mps, tilt_rate, tilt_rate])
        tilt = np.radians(cfg.tilt_max_deg)
        self._deck_range = np.array([cfg.heave_max_m, tilt, tilt])
        self._deck_force = [cfg.heave_force_max_n, cfg.tilt_torque_max_nm, cfg.tilt_torque_max_nm]
        # rigid mechanical end stops at the stroke / range ends (PyBullet adds their rows only when engaged)
        for j, lo, hi in zip(
            self._deck_joints + self._legs,
            (-self._deck_range).tolist() + [0.0] * 6,
            self._deck_range.tolist() + [g.stroke_m] * 6,
        ):
            p.changeDynamics(
                self._rig,
                j,
                jointLowerLimit=lo,
                jointUpperLimit=hi,
                jointLimitForce=cfg.constraint_max_force_n,
                physicsClientId=c,
            )
        # the nine servo joints (deck heave, roll, pitch; legs 1-6) in servo joint coordinates
        self._servo_joints = self._deck_joints + self._legs
        self._servo_kp = [cfg.deck_servo_bandwidth_rad_s * self._dt] * 3 + [
            cfg.leg_servo_bandwidth_rad_s * self._dt
        ] * 6
        self._servo_kd = [1.0] * 9
        self._servo_force = [float(f) for f in self._deck_force] + [g.leg_force_max_n] * 6
        self._servo_lo = (-self._deck_range).tolist() + [0.0] * 6
        self._servo_hi = self._deck_range.tolist() + [g.stroke_m] * 6
        self._servo_vmax = self._deck_vmax.tolist() + [g.leg_speed_max_mps] * 6
        for j, kp, f, vm in zip(
            self._servo_joints, self._servo_kp, self._servo_force, self._servo_vmax
        ):
            # maxVelocity clamps the servo's velocity target (PyBullet "rhs clamp"); it persists across calls
            p.setJointMotorControl2(
                self._rig,
                j,
                p.POSITION_CONTROL,
                targetPosition=0.0,
                targetVelocity=0.0,
                positionGain=kp,
                velocityGain=1.0,
                force=f,
                maxVelocity=vm,
                physicsClientId=c,
            )
        self._ref_x = [0.0] * 9
        self._ref_v = [0.0] * 9
        self._ref_step = [0] * 9
        self._moving = False
        self._dirty = False

        # loop closures: rod tip (rod frame origin) == top joint a_i; pivots are given in the COM frames
        self._constraints: list[int] = []
        for i in range(6):
            cid = p.createConstraint(
                self._rig,
                self._legs[i],
                self._platform,
                -1,
                p.JOINT_POINT2POINT,
                [0.0, 0.0, 0.0],
                list(-self._rod_com),
                list(self._top[i] - self._top_com),
                physicsClientId=c,
            )
            p.changeConstraint(
                cid, maxForce=cfg.constraint_max_force_n, erp=cfg.erp, physicsClientId=c
            )
            self._constraints.append(cid)

    def _set_inertia(self, body: int, link: int, inertia: np.ndarray) -> None:
        c = self._cid
        # damping and inertia in separate calls: PyBullet drops the inertia when both are passed at once
        p.changeDynamics(
            body, link, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0, physicsClientId=c
        )
        p.changeDynamics(
            body, link, localInertiaDiagonal=[float(v) for v in inertia], physicsClientId=c
        )
        got = np.array(p.getDynamicsInfo(body, link, physicsClientId=c)[2])
        if not np.allclose(got, inertia, rtol=1e-9) or np.any(got <= 0.0):
            msg = (
                f'inertia of body {body} link {link} not set: wanted {inertia}, PyBullet has {got}'
            )
            raise WorldError(msg)

    _PAD_COLORS = (
        (0.25, 0.27, 0.3, 1.0),
        (0.9, 0.45, 0.1, 1.0),
        (1.0, 0.85, 0.0, 1.0),
        (0.25, 0.27, 0.3, 1.0),
        (1.0, 1.0, 1.0, 1.0),
        (1.0, 1.0, 1.0, 1.0),
        (1.0, 1.0, 1.0, 1.0),
    )

    def _pad_visual(self) -> int:
        """Pad plate, payload box, and the marker: yellow ring (two discs) with a white 'H' on top."""
        g, cfg = self.geom, self.cfg
        s, t = g.pad_size_m, g.pad_thickness_m
        r_out, r_in, e = 0.44 * s, 0.36 * s, 0.004
        shapes = [
            p.GEOM_BOX,
            p.GEOM_BOX,
            p.GEOM_CYLINDER,
            p.GEOM_CYLINDER,
            p.GEOM_BOX,
            p.GEOM_BOX,
            p.GEOM_BOX,
        ]
        half = [
            [s / 2, s / 2, t / 2],
            [cfg.payload_size_m / 2, cfg.payload_size_m / 2, cfg.payload_height_m / 2],
            [0, 0, 0],
            [0, 0, 0],
            [0.05 * s, 0.22 * s, e],
            [0.05 * s, 0.22 * s, e],
            [0.12 * s, 0.04 * s, e],
        ]
        radii = [0.0, 0.0, r_out, r_in, 0.0, 0.0, 0.0]
        lengths = [0.0, 0.0, e, e, 0.0, 0.0, 0.0]
        frames = [
            [0, 0, t / 2],
            [0, 0, -cfg.payload_height_m / 2],
            [0, 0, t + e / 2],
            [0, 0, t + 1.5 * e],
            [-0.14 * s, 0, t + 3 * e],
            [0.14 * s, 0, t + 3 * e],
            [0, 0, t + 3 * e],
        ]
        return p.createVisualShapeArray(
            shapeTypes=shapes,
            halfExtents=half,
            radii=radii,
            lengths=lengths,
            visualFramePositions=frames,
            physicsClientId=self._cid,
        )

    def _color_pad(self) -> None:
        for k, rgba in enumerate(self._PAD_COLORS):
            p.changeVisualShape(
                self._platform, -1, shapeIndex=k, rgbaColor=list(rgba), physicsClientId=self._cid
            )

    # ------------------------------------------------------------------ commands
    def _check_open(self) -> None:
        if self._closed:
            msg = 'SimWorld is closed'
            raise WorldError(msg)

    def _u_joint_angles(self, i: int, n: np.ndarray) -> tuple[float, float]:
        """Universal-joint angles (a about x, b about y) that point leg i along unit vector n (deck frame)."""
        nl = self._leg_frames[i].T @ n  # = (sin b, -sin a cos b, cos a cos b)
        b = float(np.arcsin(np.clip(nl[0], -1.0, 1.0)))
        a = float(np.arctan2(-nl[1], nl[2]))
        return a, b

    def reset(self, deck_hrp: np.ndarray, platform_q: np.ndarray) -> None:
        """Put the wave platform at ``deck_hrp`` and the Stewart top at ``platform_q``, all at rest.

        Args:
            deck_hrp: (3,) [heave m, roll rad, pitch rad] of the deck, inside the Table-1 range.
            platform_q: (6,) [x, y, z m, roll, pitch, yaw rad] of the platform frame in the deck frame;
                the legs are set to the inverse-kinematics lengths (must be inside the stroke).

        Every joint is set consistently (universal-joint angles from the leg directions), all velocities
        are zero, and the servos hold this state. Sim time is *not* rewound (``/clock`` stays monotonic).
        """
        self._check_open()
        g, c = self.geom, self._cid
        hrp = np.array(_as_list('deck_hrp', deck_hrp, 3))
        if np.any(np.abs(hrp) > self._deck_range):
            msg = (
                f'deck_hrp {hrp.tolist()} is outside the wave platform range +-{self.cfg.heave_max_m} m, '
                f'+-{self.cfg.tilt_max_deg} deg'
            )
            raise WorldError(msg)
        q = np.array(_as_list('platform_q', platform_q, 6))
        lengths = inverse_kinematics(g, q)
        if np.any(lengths < g.leg_min_m) or np.any(lengths > g.leg_max_m):
            msg = (
                f'platform_q {q.tolist()} needs leg lengths {np.round(lengths, 4).tolist()} m outside the '
                f'stroke [{g.leg_min_m}, {g.leg_max_m}] m'
            )
            raise WorldError(msg)
        for j, v in zip(self._deck_joints, hrp):
            p.resetJointState(self._rig, j, float(v), 0.0, physicsClientId=c)
        tops = top_points_in_deck(g, q)
        for i in range(6):
            a, b = self._u_joint_angles(i, (tops[i] - self._base[i]) / lengths[i])
            p.resetJointState(self._rig, self._u1[i], a, 0.0, physicsClientId=c)
            p.resetJointState(self._rig, self._u2[i], b, 0.0, physicsClientId=c)
            p.resetJointState(
                self._rig, self._legs[i], float(lengths[i] - g.leg_min_m), 0.0, physicsClientId=c
            )
        rot_deck = Rotation.from_euler('xyz', [hrp[1], hrp[2], 0.0])
        origin_deck = np.array([0.0, 0.0, self.cfg.deck_height_m + hrp[0]])
        rot_top = rot_deck * Rotation.from_euler('xyz', q[3:])
        com = origin_deck + rot_deck.apply(q[:3]) + rot_top.apply(self._top_com)
        p.resetBasePositionAndOrientation(
            self._platform, com.tolist(), rot_top.as_quat().tolist(), physicsClientId=c
        )
        p.resetBaseVelocity(self._platform, [0.0] * 3, [0.0] * 3, physicsClientId=c)
        self._set_ref(0, hrp.tolist(), [0.0] * 3, 0.0, 'deck_range', 'deck_speed')
        self._set_ref(3, lengths.tolist(), [0.0] * 6, g.leg_min_m, 'leg_stroke', 'leg_speed')
        self._apply(self._ref_x)
        self._dirty = False

    def set_deck_target(self, hrp: np.ndarray, hrp_vel: np.ndarray) -> None:
        """Reference of the wave platform servo.

        Args:
            hrp: (3,) [heave m, roll rad, pitch rad]; clipped to +-heave_max_m, +-tilt_max_deg (counted in
                ``saturation_counts['deck_range']``).
            hrp_vel: (3,) their rates [m/s, rad/s, rad/s] (velocity feed-forward and extrapolation); clipped
                to the Table-1 speed limits (counted in ``saturation_counts['deck_speed']``).
        """
        self._check_open()
        self._set_ref(
            0,
            _as_list('hrp', hrp, 3),
            _as_list('hrp_vel', hrp_vel, 3),
            0.0,
            'deck_range',
            'deck_speed',
        )

    def set_leg_targets(self, lengths: np.ndarray, velocities: np.ndarray) -> None:
        """Reference of the six leg position servos.

        Args:
            lengths: (6,) leg lengths [m] (joint centre to joint centre); clipped to
                [leg_min_m, leg_max_m] (counted in ``saturation_counts['leg_stroke']``).
            velocities: (6,) feed-forward leg rates [m/s]; clipped to +-leg_speed_max_mps (counted in
                ``saturation_counts['leg_speed']``). The servo output speed is limited to the same value
                and its force to leg_force_max_n.
        """
        self._check_open()
        self._set_ref(
            3,
            _as_list('lengths', lengths, 6),
            _as_list('velocities', velocities, 6),
            self.geom.leg_min_m,
            'leg_stroke',
            'leg_speed',
        )

    def _set_ref(
        self, first: int, x: list[float], v: list[float], offset: float, x_key: str, v_key: str
    ) -> None:
        """Clip (and count) a reference to the servo range and speed and store it from servo joint ``first``
        on (servo coordinate = x - offset); step() hands it to PyBullet. Plain floats: runs every tick."""
        lo, hi, vmax = self._servo_lo, self._servo_hi, self._servo_vmax
        x_clipped = v_clipped = False
        for k, (xk, vk) in enumerate(zip(x, v)):
            j = first + k
            xk -= offset
            if xk < lo[j] or xk > hi[j]:
                xk, x_clipped = min(max(xk, lo[j]), hi[j]), True
            if abs(vk) > vmax[j]:
                vk, v_clipped = (vmax[j] if vk > 0 else -vmax[j]), True
            self._ref_x[j], self._ref_v[j], self._ref_step[j] = xk, vk, self._steps
        self._sat[x_key] += x_clipped
        self._sat[v_key] += v_clipped
        self._moving = any(self._ref_v)
        self._dirty = True

    def _apply(self, targets: list[float]) -> None:
        p.setJointMotorControlArray(
            self._rig,
            self._servo_joints,
            p.POSITION_CONTROL,
            targetPositions=targets,
            targetVelocities=self._ref_v,
            forces=self._servo_force,
            positionGains=self._servo_kp,
            velocityGains=self._servo_kd,
            physicsClientId=self._cid,
        )

    def _extrapolate(self) -> None:
        """First-order hold of the references to the current step (runs every physics step while moving).

        After max_extrapolation_s without a new command a joint holds its last extrapolated position
        (velocity feed-forward dropped), so a lost command stream cannot run a servo to its end stop.
        """
        k, dt, horizon = self._steps, self._dt, self.cfg.max_extrapolation_s
        targets = []
        expired = False
        for x, v, k0, lo, hi in zip(
            self._ref_x, self._ref_v, self._ref_step, self._servo_lo, self._servo_hi
        ):
            tau = (k - k0) * dt
            if tau > horizon:
                tau, expired = horizon, True
            x += v * tau
            targets.append(lo if x < lo else hi if x > hi else x)
        if expired:
            for j in range(9):
                if (k - self._ref_step[j]) * dt > horizon:
                    self._ref_x[j], self._ref_v[j], self._ref_step[j] = targets[j], 0.0, k
            self._moving = any(self._ref_v)
        self._apply(targets)

    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps of ``physics_dt``; raises WorldError if the state turns non-finite."""
        self._check_open()
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            msg = f'step(n): n must be a positive integer, got {n!r}'
            raise WorldError(msg)
        c = self._cid
        for _ in range(int(n)):
            if self._moving:
                self._extrapolate()
            elif self._dirty:
                self._apply(self._ref_x)
            self._dirty = False
            p.stepSimulation(physicsClientId=c)
            self._steps += 1
        pos, orn = p.getBasePositionAndOrientation(self._platform, physicsClientId=c)
        if not all(map(math.isfinite, pos + orn)):
            msg = f'physics diverged (non-finite platform state) at t = {self.time_s:.4f} s'
            raise WorldError(msg)

    # ------------------------------------------------------------------ measurements
    def _link_frame_pb(self, link: int) -> tuple[np.ndarray, np.ndarray]:
        """Link frame (position, quaternion) in PyBullet world coordinates.

        Computed from the link's COM state, which PyBullet reports in double precision (its
        worldLinkFramePosition is rounded to float32, ~0.5 um at these distances).
        """
        s = p.getLinkState(self._rig, link, computeForwardKinematics=1, physicsClientId=self._cid)
        orn = np.array(s[1])
        return np.array(s[0]) - Rotation.from_quat(orn).apply(self._link_com[link]), orn

    def _deck_frame_pb(self) -> tuple[np.ndarray, np.ndarray]:
        return self._link_frame_pb(self._DECK)

    def _platform_frame_pb(self) -> tuple[np.ndarray, np.ndarray]:
        com, orn = p.getBasePositionAndOrientation(self._platform, physicsClientId=self._cid)
        orn = np.array(orn)
        return np.array(com) - Rotation.from_quat(orn).apply(self._top_com), orn

    def deck_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Deck frame origin in ``world``: position (3,) [m] (z = PyBullet z - deck_height_m), quaternion (4,) xyzw."""
        self._check_open()
        pos, orn = self._deck_frame_pb()
        pos[2] -= self.cfg.deck_height_m
        return pos, orn

    def deck_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Measured wave-platform joints: hrp (3,) [m, rad, rad] and their rates (3,) [m/s, rad/s, rad/s]."""
        self._check_open()
        st = p.getJointStates(self._rig, self._deck_joints, physicsClientId=self._cid)
        return np.array([s[0] for s in st]), np.array([s[1] for s in st])

    def platform_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Landing-pad centre (platform frame origin) in ``world``: position (3,) [m], quaternion (4,) xyzw."""
        self._check_open()
        pos, orn = self._platform_frame_pb()
        pos[2] -= self.cfg.deck_height_m
        return pos, orn

    def platform_pose_in_deck(self) -> np.ndarray:
        """Measured q = [x, y, z m, roll, pitch, yaw rad] (scipy 'xyz' extrinsic) of the platform in the deck frame."""
        self._check_open()
        pd, od = self._deck_frame_pb()
        pt, ot = self._platform_frame_pb()
        rd = Rotation.from_quat(od)
        rel = rd.inv() * Rotation.from_quat(ot)
        return np.concatenate([rd.inv().apply(pt - pd), rel.as_euler('xyz')])

    def leg_states(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Measured legs: lengths (6,) [m] joint centre to joint centre, rates (6,) [m/s], actuator forces
        (6,) [N] along the leg (positive pushes the platform away from the deck)."""
        self._check_open()
        st = p.getJointStates(self._rig, self._legs, physicsClientId=self._cid)
        lengths = np.array([s[0] for s in st]) + self.geom.leg_min_m
        return lengths, np.array([s[1] for s in st]), np.array([s[3] for s in st])

    def closure_error(self) -> np.ndarray:
        """Distance (6,) [m] between each rod tip and its top joint on the platform (loop-closure violation)."""
        self._check_open()
        pt, ot = self._platform_frame_pb()
        joints = pt + Rotation.from_quat(ot).apply(self._top)
        tips = np.array([self._link_frame_pb(j)[0] for j in self._legs])
        return np.linalg.norm(tips - joints, axis=1)

    def base_joint_positions(self) -> np.ndarray:
        """Universal-joint centres (6, 3) in ``world`` [m], measured from the leg links."""
        self._check_open()
        pts = np.array([self._link_frame_pb(j)[0] for j in self._u1])
        pts[:, 2] -= self.cfg.deck_height_m
        return pts

    def render(self, width: int = 320, height: int = 240) -> np.ndarray:
        """TinyRenderer image (height, width, 3) uint8 of the platform from a fixed oblique viewpoint."""
        self._check_open()
        if not (16 <= int(width) <= 4096 and 16 <= int(height) <= 4096):
            msg = f'render size must be 16..4096 pixels, got {width}x{height}'
            raise WorldError(msg)
        target, _ = self._platform_frame_pb()
        target[2] -= 0.8
        view = p.computeViewMatrixFromYawPitchRoll(
            target.tolist(), 12.0, 35.0, -28.0, 0.0, 2, physicsClientId=self._cid
        )
        proj = p.computeProjectionMatrixFOV(
            50.0, width / height, 0.1, 100.0, physicsClientId=self._cid
        )
        img = p.getCameraImage(
            int(width),
            int(height),
            view,
            proj,
            renderer=p.ER_TINY_RENDERER,
            shadow=0,
            lightDirection=[1.0, -2.0, 6.0],
            lightAmbientCoeff=0.55,
            lightDiffuseCoeff=0.5,
            lightSpecularCoeff=0.05,
            physicsClientId=self._cid,
        )
        rgba = np.reshape(np.asarray(img[2], dtype=np.uint8), (int(height), int(width), 4))
        return np.ascontiguousarray(rgba[:, :, :3])

    # ------------------------------------------------------------------ lifecycle
    @property
    def saturation_counts(self) -> dict[str, int]:
        """Commands clipped so far: 'leg_stroke', 'leg_speed', 'deck_range', 'deck_speed' (one per call)."""
        return dict(self._sat)

    @property
    def time_s(self) -> float:
        """Sim time elapsed since construction [s] (number of steps x physics_dt)."""
        return self._steps * self._dt

    @property
    def physics_dt(self) -> float:
        """Physics step [s]."""
        return self._dt

    @property
    def client_id(self) -> int:
        """This world's PyBullet physicsClientId."""
        return self._cid

    @property
    def closed(self) -> bool:
        """True after close()."""
        return self._closed

    def close(self) -> None:
        """Disconnect the physics client (idempotent)."""
        if not self._closed:
            self._closed = True
            p.disconnect(physicsClientId=self._cid)

    def __enter__(self) -> SimWorld:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        # a forgotten world must not leak its physics server; nothing can be raised from here
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown may already have torn pybullet down
            pass
