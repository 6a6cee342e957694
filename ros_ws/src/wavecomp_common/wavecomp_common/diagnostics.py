"""Counted rejections and /diagnostics status messages, shared by every node."""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Pose
from rclpy.node import Node

from wavecomp_common.contract import DIAG_QOS, DIAGNOSTICS
from wavecomp_common.pose import pose_defect


class Rejections:
    """Counts rejected inputs by reason and logs each reason throttled (never crashes)."""

    def __init__(self, node: Node) -> None:
        self._node = node
        self.counts: Counter[str] = Counter()

    def reject(self, reason: str, detail: str = '') -> None:
        """Count one rejection; log the first one of each reason, then every 100th."""
        self.counts[reason] += 1
        n = self.counts[reason]
        if n == 1 or n % 100 == 0:
            self._node.get_logger().warning(
                f'rejected input ({reason}, #{n}){": " + detail if detail else ""}'
            )

    def screen(self, stamp_ns: int, last_ns: int | None, pose: Pose) -> str:
        """The input rule of the chain's nodes for one stamped pose.

        Returns '' to accept; 'skip' for a reversed or duplicate stamp (counted; publish nothing);
        'hold' for an unusable pose (NaN, Inf, zero quaternion) with a newer stamp (counted; the
        node answers the tick from its current state so the lockstep tick still completes).
        """
        if last_ns is not None and stamp_ns <= last_ns:
            reason = 'duplicate' if stamp_ns == last_ns else 'out_of_order'
            self.reject(reason, f'stamp {stamp_ns} ns <= last {last_ns} ns')
            return 'skip'
        bad = pose_defect(pose)
        if bad is not None:
            self.reject(bad, f'stamp {stamp_ns} ns')
            return 'hold'
        return ''

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def diagnostic_values(self) -> dict[str, int]:
        """``{'rejected_<reason>': count}``, sorted: the one key form every node publishes."""
        return {f'rejected_{r}': n for r, n in sorted(self.counts.items())}


class DiagnosticsPublisher:
    """Publishes one DiagnosticStatus for the node on /diagnostics."""

    def __init__(self, node: Node, hardware_id: str = 'wavecomp') -> None:
        self._node = node
        self._hw = hardware_id
        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS, DIAG_QOS)

    def publish(
        self,
        values: Mapping[str, object],
        level: int = 0,
        message: str = 'ok',
        stamp: Time | None = None,
    ) -> None:
        """Publish ``values`` (stringified) with ``level`` (0 OK, 1 WARN, 2 ERROR).

        ``stamp`` defaults to the node clock (sim time under use_sim_time).
        """
        arr = DiagnosticArray()
        arr.header.stamp = stamp if stamp is not None else self._node.get_clock().now().to_msg()
        st = DiagnosticStatus(
            level=bytes([level]),
            name=self._node.get_fully_qualified_name(),
            message=message,
            hardware_id=self._hw,
        )
        st.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
        arr.status = [st]
        self._pub.publish(arr)
