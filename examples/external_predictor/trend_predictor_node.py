#!/usr/bin/env python3
"""An external predictor node for wavecomp, written against the topic contract only.

It imports nothing of wavecomp: rclpy and the standard message packages, so the same node could
be written with any ROS 2 client library (rclcpp, rclrs, ...). docs/predictor_api.md §6 is the
contract it follows:

* subscribes ``/deck/pose_filtered`` (geometry_msgs/PoseStamped), publishes ``/deck/pose_predicted``
  (nav_msgs/Path), both reliable, keep-last 100, volatile;
* answers every input with a newer stamp with exactly one Path stamped with the input stamp
  (lockstep): ``n = round(horizon_s / path_dt_s) + 1`` poses in frame ``world``, pose i stamped
  ``t + i·path_dt_s``; an input with a NaN/Inf or a zero quaternion is answered with an *empty*
  Path (no forecast: the controller holds); a stamp not newer than the last one is not answered;
* publishes ``/diagnostics`` (diagnostic_msgs/DiagnosticArray) once a second of node time, status
  name = its fully qualified node name (``/wave_predictor``: the orchestrator starts it with
  ``-r __node:=wave_predictor``), so the orchestrator's heartbeat check sees it;
* reads ``horizon_s``, ``path_dt_s`` and ``gap_reset_s`` from the params file the orchestrator
  gives every predictor (``use_sim_time`` too).

The forecast: heave extrapolated along a damped trend (the slope of a least-squares line through
the last ``fit_samples`` heave samples, decaying with time constant ``damping_s``); roll, pitch and
the horizontal pose held (persistence). Run it in the graph with

    wavecomp run --predictor-command ".venv/bin/python examples/external_predictor/trend_predictor_node.py"
"""

from __future__ import annotations

import math
import sys
from collections import deque

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
NS = 1_000_000_000


class TrendPredictorNode(Node):
    """Damped-trend heave, persistence for the rest (an external predictor example)."""

    def __init__(self) -> None:
        super().__init__('trend_predictor')  # renamed to wave_predictor by the orchestrator
        self.horizon_s = float(self.declare_parameter('horizon_s', 1.0).value)
        self.path_dt_s = float(self.declare_parameter('path_dt_s', 0.05).value)
        self.gap_reset_s = float(self.declare_parameter('gap_reset_s', 0.5).value)
        self.fit_samples = int(self.declare_parameter('fit_samples', 10).value)
        self.damping_s = float(self.declare_parameter('damping_s', 0.5).value)
        if not (0.0 < self.path_dt_s <= self.horizon_s) or self.fit_samples < 2:
            raise ValueError('need 0 < path_dt_s <= horizon_s and fit_samples >= 2')
        self.n_poses = round(self.horizon_s / self.path_dt_s) + 1
        self.history: deque[tuple[float, float]] = deque(maxlen=self.fit_samples)
        self.last_ns: int | None = None
        self.counts = {'answered': 0, 'empty': 0, 'dropped_stale': 0, 'gap_resets': 0}
        self.pub = self.create_publisher(Path, '/deck/pose_predicted', QOS)
        self.create_subscription(PoseStamped, '/deck/pose_filtered', self.on_pose, QOS)
        self.diag = self.create_publisher(DiagnosticArray, '/diagnostics', QOS)
        self.create_timer(1.0, self.publish_diagnostics)

    def on_pose(self, msg: PoseStamped) -> None:
        t_ns = msg.header.stamp.sec * NS + msg.header.stamp.nanosec
        if self.last_ns is not None and t_ns <= self.last_ns:
            self.counts['dropped_stale'] += 1  # that tick was answered already
            return
        gap_s = None if self.last_ns is None else (t_ns - self.last_ns) / NS
        self.last_ns = t_ns
        p, q = msg.pose.position, msg.pose.orientation
        values = (p.x, p.y, p.z, q.x, q.y, q.z, q.w)
        if not all(math.isfinite(v) for v in values) or (q.x, q.y, q.z, q.w) == (0, 0, 0, 0):
            self.answer(msg, None)
            return
        if gap_s is not None and gap_s > self.gap_reset_s:
            self.history.clear()
            self.counts['gap_resets'] += 1
        self.history.append((t_ns / NS, p.z))
        self.answer(msg, self.slope())

    def slope(self) -> float:
        """Least-squares slope of the heave history [m/s] (0 with fewer than two samples)."""
        n = len(self.history)
        if n < 2:
            return 0.0
        t0 = self.history[-1][0]
        ts = [t - t0 for t, _ in self.history]
        zs = [z for _, z in self.history]
        mt, mz = sum(ts) / n, sum(zs) / n
        var = sum((t - mt) ** 2 for t in ts)
        return sum((t - mt) * (z - mz) for t, z in zip(ts, zs)) / var if var > 0 else 0.0

    def answer(self, msg: PoseStamped, slope: float | None) -> None:
        out = Path()
        out.header.frame_id = 'world'
        out.header.stamp = msg.header.stamp
        if slope is None:  # invalid input: no forecast, the controller holds
            self.counts['empty'] += 1
        else:
            t_ns = msg.header.stamp.sec * NS + msg.header.stamp.nanosec
            for i in range(self.n_poses):
                h = i * self.path_dt_s
                ps = PoseStamped()
                ps.header.frame_id = 'world'
                ps.header.stamp.sec, ps.header.stamp.nanosec = divmod(t_ns + round(h * NS), NS)
                ps.pose = msg.pose.__class__()
                ps.pose.position.x = msg.pose.position.x
                ps.pose.position.y = msg.pose.position.y
                ps.pose.position.z = msg.pose.position.z + slope * self.damping_s * -math.expm1(
                    -h / self.damping_s
                )
                ps.pose.orientation = msg.pose.orientation
                out.poses.append(ps)
            self.counts['answered'] += 1
        self.pub.publish(out)

    def publish_diagnostics(self) -> None:
        st = DiagnosticStatus(
            level=DiagnosticStatus.OK,
            name=self.get_fully_qualified_name(),
            message='ok',
            hardware_id='trend_predictor',
        )
        st.values = [KeyValue(key='predictor', value='external:trend_predictor')] + [
            KeyValue(key=k, value=str(v)) for k, v in self.counts.items()
        ]
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [st]
        self.diag.publish(arr)


def main() -> int:
    rclpy.init(args=sys.argv)
    node = None
    try:
        node = TrendPredictorNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
