"""The ``main()`` every node executable shares (ros2/examples minimal_publisher pattern).

A node started by the orchestrator also watches its parent (wavecomp_common.lifeline): when the
orchestrator is gone, even by SIGKILL, the node stops the way SIGINT stops it.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from wavecomp_common.config import ConfigError
from wavecomp_common.lifeline import PARENT_FD_ENV, mark_running, watch_parent  # noqa: F401
from wavecomp_common.spin import executor_kind, make_executor, spin_forever


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """Init rclpy, build the node, spin until SIGINT/shutdown; exit code 2 on a config error.

    The executor is ``WAVECOMP_EXECUTOR``'s ('single' or 'events', :mod:`wavecomp_common.spin`).
    """
    watch_parent()
    try:
        kind = executor_kind()
    except ValueError as exc:
        print(f'configuration error: {exc}', file=sys.stderr, flush=True)
        return 2
    rclpy.init(args=args)
    node = None
    executor = None
    code = 0
    try:
        node = factory()
        executor = make_executor(kind, node.context)
        executor.add_node(node)
        mark_running()
        spin_forever(executor, node.context)
    except ConfigError as exc:
        print(f'configuration error: {exc}', file=sys.stderr, flush=True)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # noqa: BLE001
        # A SIGINT/SIGTERM can invalidate the context while spin() is inside the wait set
        # ("context is not valid"): that is an ordinary shutdown, not a crash.
        if rclpy.ok():
            raise
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            close = getattr(node, 'close', None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code
