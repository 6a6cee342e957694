"""Time series of a run, decoded from its bag (the bag is the source of truth).

:func:`load_series` decodes the contract topics of ``runs/<id>/<id>_0.mcap`` into numpy arrays and
caches them in ``series.npz`` beside the bag (delete it and it is rebuilt from the bag).
Times are header stamps in seconds of sim time; angles in radians; lengths in metres.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from mcap_ros2.reader import read_ros2_messages

from wavecomp_common.pose import rpy_from_quat

CACHE = 'series.npz'


class SeriesError(RuntimeError):
    """The bag of a run is missing or lacks a topic the analysis needs."""


def find_bag(run_dir: Path) -> Path:
    """The run's MCAP file (``<run_id>_0.mcap``)."""
    files = sorted(Path(run_dir).glob('*.mcap'))
    if not files:
        msg = f'no .mcap bag in {run_dir}'
        raise SeriesError(msg)
    return files[0]


def _stamp(h: Any) -> float:
    return h.stamp.sec + h.stamp.nanosec * 1e-9


def _pose6(p: Any) -> list[float]:
    o = p.orientation
    rpy = rpy_from_quat(o.x, o.y, o.z, o.w) if (o.x or o.y or o.z or o.w) else np.zeros(3)
    return [p.position.x, p.position.y, p.position.z, rpy[0], rpy[1], rpy[2]]


def decode_bag(bag: Path) -> dict[str, np.ndarray]:
    """Decode the contract topics of ``bag`` into arrays (see module docstring)."""
    acc: dict[str, list[Any]] = {
        k: []
        for k in (
            'true_t',
            'true',
            'meas_t',
            'meas',
            'filt_t',
            'filt',
            'plat_t',
            'plat',
            'elev_t',
            'elev',
            'pred_t',
            'pred',
            'pred_dt',
            'cmd_t',
            'cmd_pos',
            'cmd_vel',
            'js_t',
            'js_pos',
            'js_vel',
            'js_eff',
        )
    }
    pose_topics = {
        '/deck/pose_true': 'true',
        '/deck/pose_measured': 'meas',
        '/deck/pose_filtered': 'filt',
        '/platform/pose': 'plat',
    }
    wanted = [
        *pose_topics,
        '/wave/elevation',
        '/deck/pose_predicted',
        '/stewart/leg_command',
        '/stewart/joint_states',
    ]
    for m in read_ros2_messages(str(bag), topics=wanted):
        topic, msg = m.channel.topic, m.ros_msg
        if topic in pose_topics:
            k = pose_topics[topic]
            acc[k + '_t'].append(_stamp(msg.header))
            acc[k].append(_pose6(msg.pose))
        elif topic == '/wave/elevation':
            acc['elev_t'].append(_stamp(msg.header))
            acc['elev'].append(msg.point.z)
        elif topic == '/deck/pose_predicted':
            if not msg.poses:
                continue
            acc['pred_t'].append(_stamp(msg.header))
            acc['pred'].append([_pose6(ps.pose) for ps in msg.poses])
            if len(msg.poses) > 1 and not acc['pred_dt']:
                acc['pred_dt'].append(_stamp(msg.poses[1].header) - _stamp(msg.poses[0].header))
        elif topic == '/stewart/leg_command':
            if not msg.points:
                continue
            acc['cmd_t'].append(_stamp(msg.header))
            acc['cmd_pos'].append(list(msg.points[0].positions))
            acc['cmd_vel'].append(list(msg.points[0].velocities) or [0.0] * 6)
        elif topic == '/stewart/joint_states':
            acc['js_t'].append(_stamp(msg.header))
            acc['js_pos'].append(list(msg.position))
            acc['js_vel'].append(list(msg.velocity))
            acc['js_eff'].append(list(msg.effort))
    out: dict[str, np.ndarray] = {}
    for k, v in acc.items():
        if k == 'pred':
            n = min((len(p) for p in v), default=0)
            out[k] = np.array([p[:n] for p in v], dtype=float).reshape(len(v), n, 6)
        else:
            out[k] = np.asarray(v, dtype=float)
    return out


def load_series(run_dir: Path, use_cache: bool = True) -> dict[str, np.ndarray]:
    """Arrays of a run, from ``series.npz`` if present, else decoded from the bag (and cached)."""
    run_dir = Path(run_dir)
    cache = run_dir / CACHE
    if use_cache and cache.exists():
        with np.load(cache) as z:
            return {k: z[k] for k in z.files}
    data = decode_bag(find_bag(run_dir))
    if data['true_t'].size == 0:
        msg = f'{run_dir}: the bag has no /deck/pose_true messages'
        raise SeriesError(msg)
    np.savez_compressed(cache, **data)
    return data
