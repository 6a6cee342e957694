"""Stewart platform geometry: the one validated dataclass shared by stewart_controller and wave_sim.

Frames: ``deck`` (base) has its origin at the base-joint circle centre on the deck, z up;
``platform`` has its origin at the top-joint circle centre (the landing-pad centre), z up.
Joint layout is the semi-regular 6-6 hexagon: base joint pair k (k = 0, 1, 2) sits at azimuth
120°·k ± base_pair_half_angle_deg/2 ... see :meth:`StewartGeometry.base_points` (Eq. 2) and
:meth:`StewartGeometry.top_points` (Eq. 1, in the platform frame). The top joints are rotated by
60° relative to the base so that neighbouring legs cross (the classic 6-6 Stewart "SPS" layout).

Default numbers (sized to the paper's Table 1): 5 m × 5 m pad, neutral pad height 2.2 m above the
deck, top joint radius 1.8 m, base joint radius 2.4 m, leg length 1.70-3.30 m (stroke 1.6 m),
leg speed ≤ 1.0 m/s, leg acceleration ≤ 8 m/s², joint cone angle ≤ 65°, 1000 kg payload on a
600 kg top structure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wavecomp_common.config import ConfigError, param, validate


class GeometryError(ConfigError):
    """The Stewart geometry is invalid (bad numbers, or neutral pose unreachable)."""


@dataclass(frozen=True)
class StewartGeometry:
    """Geometry, limits and masses of the 6-DOF Stewart platform (SI units)."""

    base_radius_m: float = param(2.4, 0.3, 10.0, 'm', 'radius of the base-joint circle on the deck')
    top_radius_m: float = param(1.8, 0.3, 10.0, 'm', 'radius of the top-joint circle under the pad')
    base_pair_angle_deg: float = param(
        20.0, 0.0, 100.0, 'deg', 'angular spacing of a base-joint pair'
    )
    top_pair_angle_deg: float = param(
        20.0, 0.0, 100.0, 'deg', 'angular spacing of a top-joint pair'
    )
    neutral_height_m: float = param(
        2.2, 0.5, 10.0, 'm', 'pad height above the deck at the neutral pose'
    )
    leg_min_m: float = param(1.70, 0.1, 20.0, 'm', 'fully retracted leg length (joint to joint)')
    leg_max_m: float = param(3.30, 0.2, 20.0, 'm', 'fully extended leg length (joint to joint)')
    leg_speed_max_mps: float = param(1.0, 0.01, 10.0, 'm/s', 'leg actuator speed limit')
    leg_accel_max_mps2: float = param(8.0, 0.1, 100.0, 'm/s^2', 'leg actuator acceleration limit')
    leg_force_max_n: float = param(1.5e5, 1.0e3, 1.0e7, 'N', 'leg actuator force limit')
    joint_angle_max_deg: float = param(
        65.0, 1.0, 89.0, 'deg', 'max angle between a leg and the joint axis normal'
    )
    pad_size_m: float = param(5.0, 0.5, 20.0, 'm', 'side of the square landing pad')
    pad_thickness_m: float = param(0.15, 0.01, 2.0, 'm', 'thickness of the pad plate')
    top_mass_kg: float = param(600.0, 1.0, 1.0e5, 'kg', 'mass of the top structure without payload')
    payload_kg: float = param(1000.0, 0.0, 1.0e5, 'kg', 'payload on the pad (UAV + equipment)')
    leg_mass_kg: float = param(60.0, 0.1, 1.0e4, 'kg', 'mass of one leg (cylinder + rod)')

    def __post_init__(self) -> None:
        try:
            validate(self)
        except ConfigError as exc:
            raise GeometryError(str(exc)) from None
        if self.leg_min_m >= self.leg_max_m:
            msg = f'leg_min_m ({self.leg_min_m}) must be < leg_max_m ({self.leg_max_m})'
            raise GeometryError(msg)
        legs = self.top_points() + [0.0, 0.0, self.neutral_height_m] - self.base_points()
        lengths = np.linalg.norm(legs, axis=1)
        if np.any(lengths <= self.leg_min_m) or np.any(lengths >= self.leg_max_m):
            msg = (
                f'neutral pose unreachable: neutral leg length {lengths.min():.3f} m is outside the '
                f'stroke [{self.leg_min_m}, {self.leg_max_m}] m; change neutral_height_m or the stroke'
            )
            raise GeometryError(msg)
        # At the neutral pose both joint normals are e_z: cone angle = angle(leg, e_z).
        cone_deg = float(np.degrees(np.arccos(np.min(legs[:, 2] / lengths))))
        if cone_deg > self.joint_angle_max_deg:
            msg = (
                f'neutral pose unreachable: joint cone angle {cone_deg:.2f} deg exceeds '
                f'joint_angle_max_deg {self.joint_angle_max_deg} deg; raise neutral_height_m or '
                f'bring base_radius_m and top_radius_m closer'
            )
            raise GeometryError(msg)

    @staticmethod
    def _ring(radius: float, pair_deg: float, offset_deg: float) -> np.ndarray:
        # Joint i of pair k at azimuth 120k + offset -/+ pair/2, ordered leg_1..leg_6 counter-clockwise.
        az = []
        for k in range(3):
            c = 120.0 * k + offset_deg
            az += [c - pair_deg / 2.0, c + pair_deg / 2.0]
        a = np.radians(az)
        return np.column_stack([radius * np.cos(a), radius * np.sin(a), np.zeros(6)])

    def base_points(self) -> np.ndarray:
        """B_i (Eq. 2): base joint centres in the deck frame, shape (6, 3) [m]."""
        return self._ring(self.base_radius_m, self.base_pair_angle_deg, 0.0)

    def top_points(self) -> np.ndarray:
        """a_i (Eq. 1, before rotation): top joint centres in the platform frame, shape (6, 3) [m].

        Pair k of the top is centred at 120k + 60° - paired so that leg i joins base joint i to
        the nearest top joint of the neighbouring top pair (legs cross in the usual 6-6 layout).
        """
        pts = self._ring(self.top_radius_m, self.top_pair_angle_deg, 60.0)
        # roll the top joints by one so leg i connects B_i to its neighbour: B_0-A_5, B_1-A_0, ...
        return np.roll(pts, 1, axis=0)

    @property
    def neutral_pose(self) -> np.ndarray:
        """q at rest: [x, y, z, roll, pitch, yaw] = [0, 0, neutral_height_m, 0, 0, 0]."""
        return np.array([0.0, 0.0, self.neutral_height_m, 0.0, 0.0, 0.0])

    @property
    def stroke_m(self) -> float:
        """Usable stroke leg_max_m - leg_min_m [m]."""
        return self.leg_max_m - self.leg_min_m
