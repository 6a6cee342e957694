"""Deterministic sample messages of every contract type (tests and the recorder benchmark).

:func:`contract_samples` gives, per topic of the contract (DESIGN.md §4), ``n`` messages with
seeded, distinct field values; :func:`plain` turns an rclpy message or a rosbags-deserialised
one into the same nested ``dict``/``list``/scalar form, so values can be compared across the
two libraries; :func:`cdr` gives the exact wire bytes of a sample.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from typing import Any, NamedTuple

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, PoseStamped
from mcap_ros2._dynamic import serialize_dynamic
from nav_msgs.msg import Path
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from .msgdefs import message_definition


class Sample(NamedTuple):
    """One message to publish: topic (absolute), type name, rclpy message."""

    topic: str
    type: str
    msg: Any


#: topic -> type of the contract (absolute names, as a recorder sees them).
CONTRACT_TOPICS = {
    '/clock': 'rosgraph_msgs/msg/Clock',
    '/wave/elevation': 'geometry_msgs/msg/PointStamped',
    '/deck/pose_true': 'geometry_msgs/msg/PoseStamped',
    '/deck/pose_measured': 'geometry_msgs/msg/PoseStamped',
    '/deck/pose_filtered': 'geometry_msgs/msg/PoseStamped',
    '/deck/pose_predicted': 'nav_msgs/msg/Path',
    '/stewart/leg_command': 'trajectory_msgs/msg/JointTrajectory',
    '/stewart/joint_states': 'sensor_msgs/msg/JointState',
    '/platform/pose': 'geometry_msgs/msg/PoseStamped',
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
}


def _stamp(target: Any, ns: int) -> None:
    target.sec, target.nanosec = divmod(int(ns), 10**9)


def _pose(rng: np.random.Generator, frame: str, ns: int) -> Any:
    m = PoseStamped()
    _stamp(m.header.stamp, ns)
    m.header.frame_id = frame
    p = rng.normal(size=3)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in p)
    o = m.pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in q)
    return m


def sample_message(type_name: str, rng: np.random.Generator, ns: int, path_len: int = 25) -> Any:
    """One message of contract type ``type_name`` stamped ``ns``, with random field values."""
    if type_name == 'rosgraph_msgs/msg/Clock':
        m = Clock()
        _stamp(m.clock, ns)
        return m
    if type_name == 'geometry_msgs/msg/PointStamped':
        m = PointStamped()
        _stamp(m.header.stamp, ns)
        m.header.frame_id = 'world'
        m.point.z = float(rng.normal())
        return m
    if type_name == 'geometry_msgs/msg/PoseStamped':
        return _pose(rng, 'world', ns)
    if type_name == 'nav_msgs/msg/Path':
        m = Path()
        _stamp(m.header.stamp, ns)
        m.header.frame_id = 'world'
        m.poses = [_pose(rng, 'world', ns + i * 20_000_000) for i in range(path_len)]
        return m
    if type_name == 'trajectory_msgs/msg/JointTrajectory':
        m = JointTrajectory()
        _stamp(m.header.stamp, ns)
        m.joint_names = [f'leg_{i}' for i in range(1, 7)]
        pt = JointTrajectoryPoint()
        pt.positions = [float(v) for v in rng.uniform(0.4, 0.8, 6)]
        pt.velocities = [float(v) for v in rng.normal(0.0, 0.1, 6)]
        _stamp(pt.time_from_start, 20_000_000)
        m.points = [pt]
        return m
    if type_name == 'sensor_msgs/msg/JointState':
        m = JointState()
        _stamp(m.header.stamp, ns)
        m.name = [f'leg_{i}' for i in range(1, 7)]
        m.position = [float(v) for v in rng.uniform(0.4, 0.8, 6)]
        m.velocity = [float(v) for v in rng.normal(0.0, 0.1, 6)]
        m.effort = [float(v) for v in rng.normal(0.0, 100.0, 6)]
        return m
    if type_name == 'diagnostic_msgs/msg/DiagnosticArray':
        m = DiagnosticArray()
        _stamp(m.header.stamp, ns)
        level = int(rng.integers(0, 3))
        st = DiagnosticStatus(
            level=bytes([level]), name='/sample', message=f'level {level}', hardware_id='sample'
        )
        st.values = [
            KeyValue(key='deadline_misses', value=str(int(rng.integers(0, 9)))),
            KeyValue(key='ns', value=str(ns)),
        ]
        m.status = [st]
        return m
    msg = f'no sample for type {type_name!r}'
    raise ValueError(msg)


def contract_samples(
    n: int,
    seed: int = 0,
    dt_ns: int = 20_000_000,
    topics: dict[str, str] | None = None,
    path_len: int = 25,
) -> list[Sample]:
    """``n`` ticks of every contract topic, tick-major (tick k: every topic, stamped k·dt)."""
    rng = np.random.default_rng(seed)
    topics = topics or CONTRACT_TOPICS
    return [
        Sample(topic, type_name, sample_message(type_name, rng, k * dt_ns, path_len))
        for k in range(n)
        for topic, type_name in topics.items()
    ]


def cdr(sample: Sample) -> bytes:
    """The exact CDR bytes of a sample, as a publisher puts them on the wire.

    (``rclpy.serialization.serialize_message`` may append slack bytes to its buffer, e.g. for
    JointTrajectory; the wire payload has none. The mcap_ros2 encoder gives the exact bytes.)
    """
    return bytes(_encoders(sample.type)(plain(sample.msg)))


_ENCODERS: dict[str, Any] = {}


def _encoders(type_name: str) -> Any:
    if type_name not in _ENCODERS:
        _ENCODERS[type_name] = serialize_dynamic(type_name, message_definition(type_name))[
            type_name
        ]
    return _ENCODERS[type_name]


def plain(obj: Any) -> Any:
    """Nested plain-Python form of an rclpy or rosbags message (arrays as lists, byte as int)."""
    if hasattr(obj, 'get_fields_and_field_types'):
        return {name: plain(getattr(obj, name)) for name in obj.get_fields_and_field_types()}
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        # rosbags: skip the type name and the constants (ROS field names are lower case)
        return {
            f.name: plain(getattr(obj, f.name))
            for f in dataclasses.fields(obj)
            if f.name != '__msgtype__' and not f.name.isupper()
        }
    if isinstance(obj, (bytes, bytearray)):
        return obj[0] if len(obj) == 1 else list(obj)
    if isinstance(obj, np.ndarray):
        return [plain(v) for v in obj.tolist()]
    if isinstance(obj, (list, tuple)) or type(obj).__name__ == 'array':
        return [plain(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


class SpinThread:
    """Spins an executor with some nodes in a background thread (``with SpinThread(ctx, n):``)."""

    def __init__(self, context: Any, *nodes: Any) -> None:
        from rclpy.executors import SingleThreadedExecutor  # lazy: rclpy only for SpinThread

        self.executor = SingleThreadedExecutor(context=context)
        for node in nodes:
            self.executor.add_node(node)
        self._thread = threading.Thread(target=self._spin, daemon=True)

    def _spin(self) -> None:
        from rclpy.executors import ExternalShutdownException  # lazy: rclpy (as above)

        try:
            while self.executor.context.ok() and not self._stop:
                self.executor.spin_once(timeout_sec=0.02)
        except ExternalShutdownException:
            pass

    def __enter__(self) -> SpinThread:
        self._stop = False
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop = True
        self._thread.join(timeout=5.0)
        self.executor.shutdown(timeout_sec=1.0)


def wait_for(cond: Any, timeout_s: float, period_s: float = 0.01) -> bool:
    """Poll ``cond()`` until it is true or ``timeout_s`` passes; returns its last value."""
    end = time.monotonic() + timeout_s
    while not (ok := bool(cond())) and time.monotonic() < end:
        time.sleep(period_s)
    return ok
