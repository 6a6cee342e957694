"""Test support shared by every package's tests: a private ROS domain and context per test, and a
harness that spins the node under test with its peers.

Registered in the workspace conftest (``pytest_plugins``), so the fixtures ``ros_domain_id`` and
``ros_context`` are there for every test. Imports pytest and rclpy; production code never imports
this module (it uses :mod:`wavecomp_common.spin`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest

from wavecomp_common.domain import lease_domain
from wavecomp_common.spin import spin_for, spin_until


@pytest.fixture
def ros_domain_id() -> Iterator[int]:
    """A ROS_DOMAIN_ID leased for this test only (no other live process holds it)."""
    with lease_domain() as lease:
        yield lease.domain_id


@pytest.fixture
def ros_context(ros_domain_id: int) -> Iterator[object]:
    """An initialised rclpy Context on a private domain; shut down after the test."""
    import rclpy  # lazy: this pytest plugin loads in every test session; rclpy only for ros_context
    from rclpy.context import Context  # lazy: rclpy (as above)

    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain_id)
    try:
        yield ctx
    finally:
        rclpy.try_shutdown(context=ctx)
        destroy_nodes_of(ctx)
        ctx.destroy()  # the participant goes once nothing uses the context


def destroy_nodes_of(ctx: Any) -> int:
    """Destroy every rclpy Node still alive in ``ctx``; how many there were.

    A test that fails leaves its nodes alive in pytest's traceback (the frame locals), and with
    them the context's DDS participant: its endpoints (a 'recorder' publishing /diagnostics and
    subscribing to every topic) stay in the graph after the domain lease is released, and every
    later test that leases the same domain sees a stranger there (seen: one failed recorder test
    made 25 graph tests of the session fail as 'rogue publisher'). Called after the context is
    shut down, before the lease is released.
    """
    import gc  # lazy: teardown only

    from rclpy.node import Node  # lazy: rclpy (as above)

    nodes = [o for o in gc.get_objects() if isinstance(o, Node) and o.context is ctx]
    for node in nodes:
        try:
            node.destroy_node()
        except Exception:  # noqa: BLE001, S110 - already destroyed, or its handle is gone
            pass
    return len(nodes)


class NodeHarness:
    """One executor spinning the node under test and the test's peer nodes.

    Subclasses create their nodes, then :meth:`add` them. ``spin_until`` returns whether the
    condition was reached; ``wait_until`` fails the test saying what was awaited.
    """

    def __init__(self, ctx: Any) -> None:
        from rclpy.executors import SingleThreadedExecutor  # lazy: rclpy (as above)

        self.ex = SingleThreadedExecutor(context=ctx)

    def add(self, *nodes: Any) -> None:
        for node in nodes:
            self.ex.add_node(node)

    def spin_until(self, cond: Callable[[], bool], timeout_s: float = 5.0) -> bool:
        """Spin until ``cond()`` or ``timeout_s`` of wall time; True if reached."""
        return spin_until(self.ex, cond, timeout_s)

    def wait_until(
        self, cond: Callable[[], bool], timeout_s: float = 5.0, what: str = 'condition'
    ) -> None:
        """:meth:`spin_until`, failing the test (AssertionError naming ``what``) on timeout."""
        assert self.spin_until(cond, timeout_s), f'timed out after {timeout_s} s waiting for {what}'

    def settle(self, seconds: float = 0.3) -> None:
        """Spin ``seconds`` longer, so that anything still in flight arrives."""
        spin_for(self.ex, seconds)

    def close(self) -> None:
        self.ex.shutdown()
