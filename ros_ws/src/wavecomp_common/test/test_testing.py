"""The test fixtures' teardown: a test that fails must not leave its nodes in the DDS graph of a
domain that the next test leases (wavecomp_common.testing.destroy_nodes_of)."""

from __future__ import annotations

import time
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context

from wavecomp_common.testing import destroy_nodes_of


def _publishers(node: Any, topic: str, timeout_s: float, want: list[str]) -> list[str]:
    """The node names publishing ``topic``, once they are ``want`` or after ``timeout_s``."""
    end = time.monotonic() + timeout_s
    while True:
        names = [i.node_name for i in node.get_publishers_info_by_topic(topic)]
        if names == want or time.monotonic() > end:
            return names
        time.sleep(0.05)


def test_a_node_kept_alive_by_a_failed_test_leaves_the_graph(ros_domain_id: int) -> None:
    watcher_ctx = Context()
    rclpy.init(context=watcher_ctx, domain_id=ros_domain_id)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain_id)
    try:
        watcher = rclpy.create_node('watcher', context=watcher_ctx)
        kept = rclpy.create_node('recorder', context=ctx)  # as pytest's traceback would keep it
        kept.create_publisher(DiagnosticArray, '/diagnostics', 10)
        assert _publishers(watcher, '/diagnostics', 10.0, ['recorder']) == ['recorder']
        rclpy.try_shutdown(context=ctx)
        assert _publishers(watcher, '/diagnostics', 1.0, []) == ['recorder'], (
            'a shut-down context alone removes its nodes: the teardown would not be needed'
        )
        assert destroy_nodes_of(ctx) == 1
        assert _publishers(watcher, '/diagnostics', 10.0, []) == []
        assert kept is not None  # still referenced, yet gone from the graph
    finally:
        rclpy.try_shutdown(context=watcher_ctx)
        rclpy.try_shutdown(context=ctx)
