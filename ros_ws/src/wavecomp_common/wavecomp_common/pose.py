"""Pose conventions of the topic contract (REP-103).

Deck and platform poses are ``geometry_msgs/Pose`` in frame ``world`` (z up; z = 0 is the deck's
calm-water height). The scalar motion vector used by the filter, predictors and controller is
``hrp = [heave_m, roll_rad, pitch_rad]`` with heave = position.z and roll/pitch the REP-103
fixed-axis angles: R = Rz(yaw) · Ry(pitch) · Rx(roll) (scipy extrinsic 'xyz').
"""

from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import Pose

DOF_NAMES = ('heave', 'roll', 'pitch')


def rpy_from_quat(x: float, y: float, z: float, w: float) -> np.ndarray:
    """[roll, pitch, yaw] [rad] of a quaternion (x, y, z, w) (normalised here).

    Closed form of scipy's ``Rotation.from_quat(q).as_euler('xyz')`` (tested against it): the
    per-tick hot paths call this thousands of times per second, where scipy's object set-up
    costs ~60 µs a call.
    """
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    sp = max(-1.0, min(1.0, 2.0 * (w * y - z * x)))
    pitch = math.asin(sp)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.array([roll, pitch, yaw])


def quat_from_rpy(roll: float, pitch: float, yaw: float = 0.0) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of R = Rz(yaw) Ry(pitch) Rx(roll) (scipy 'xyz', closed form)."""
    cr, sr = math.cos(roll / 2.0), math.sin(roll / 2.0)
    cp, sp = math.cos(pitch / 2.0), math.sin(pitch / 2.0)
    cy, sy = math.cos(yaw / 2.0), math.sin(yaw / 2.0)
    return np.array(
        [
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy,
        ]
    )


def pose_to_vector(pose: Pose) -> np.ndarray:
    """Pose -> [x, y, z, roll, pitch, yaw] (m, rad)."""
    o = pose.orientation
    rpy = rpy_from_quat(o.x, o.y, o.z, o.w)
    p = pose.position
    return np.array([p.x, p.y, p.z, rpy[0], rpy[1], rpy[2]])


def vector_to_pose(v: np.ndarray, pose: Pose | None = None) -> Pose:
    """[x, y, z, roll, pitch, yaw] (m, rad) -> Pose (fills ``pose`` if given)."""
    pose = pose or Pose()
    pose.position.x, pose.position.y, pose.position.z = float(v[0]), float(v[1]), float(v[2])
    q = quat_from_rpy(v[3], v[4], v[5])
    pose.orientation.x, pose.orientation.y = float(q[0]), float(q[1])
    pose.orientation.z, pose.orientation.w = float(q[2]), float(q[3])
    return pose


def hrp_of(v6: np.ndarray) -> np.ndarray:
    """[heave, roll, pitch] of a 6-vector [x, y, z, roll, pitch, yaw]."""
    return np.array([v6[2], v6[3], v6[4]])


def with_hrp(v6: np.ndarray, hrp: np.ndarray) -> np.ndarray:
    """Copy of 6-vector ``v6`` with heave, roll, pitch replaced by ``hrp``."""
    out = np.array(v6, dtype=float)
    out[2], out[3], out[4] = hrp[0], hrp[1], hrp[2]
    return out


def pose_defect(pose: Pose) -> str | None:
    """Why a pose is unusable: 'nan', 'inf' or 'zero_quaternion'; None for a usable pose."""
    p, o = pose.position, pose.orientation
    vals = np.array([p.x, p.y, p.z, o.x, o.y, o.z, o.w], dtype=float)
    if np.any(np.isnan(vals)):
        return 'nan'
    if np.any(np.isinf(vals)):
        return 'inf'
    if float(np.linalg.norm(vals[3:])) < 1e-9:
        return 'zero_quaternion'
    return None


def pose_is_finite(pose: Pose) -> bool:
    """True if every position and quaternion component is finite and the quaternion is non-zero."""
    return pose_defect(pose) is None
