"""The ``main()`` every node executable shares (ros2/examples minimal_publisher pattern).

A node started by the orchestrator also watches its parent: the orchestrator passes the read end
of a pipe whose write end only it holds (``WAVECOMP_PARENT_FD``). When the orchestrator is gone,
even by SIGKILL, the read returns end-of-file and the node stops the way SIGINT stops it (the
recorder closes its bag); a node that has not stopped :data:`PARENT_GONE_EXIT_S` later exits hard.
PR_SET_PDEATHSIG is not used: it fires when the spawning *thread* exits, and campaigns start runs
from worker threads.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from wavecomp_common.config import ConfigError

#: environment variable naming the inherited read end of the orchestrator's lifeline pipe
PARENT_FD_ENV = 'WAVECOMP_PARENT_FD'
#: wall time after the parent is gone before a node that has not stopped exits hard [s]
PARENT_GONE_EXIT_S = 3.0
#: exit code of a node that had to exit hard because its parent was gone
PARENT_GONE_CODE = 75


def watch_parent(env: dict[str, str] | None = None) -> threading.Thread | None:
    """Start the lifeline watcher if ``WAVECOMP_PARENT_FD`` names a descriptor; else None."""
    value = (os.environ if env is None else env).get(PARENT_FD_ENV, '')
    if not value:
        return None
    try:
        fd = int(value)
        os.fstat(fd)
    except (ValueError, OSError) as exc:
        print(
            f'{PARENT_FD_ENV}={value!r} is not an open descriptor ({exc}): no parent watch',
            file=sys.stderr,
            flush=True,
        )
        return None

    def _watch() -> None:
        try:
            while os.read(fd, 64):  # nobody writes: the read returns b'' once the parent is gone
                pass
        except OSError:
            pass
        print(
            'wavecomp: the orchestrator is gone: stopping (as on SIGINT)',
            file=sys.stderr,
            flush=True,
        )
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(PARENT_GONE_EXIT_S)
        print(
            f'wavecomp: not stopped {PARENT_GONE_EXIT_S} s after the orchestrator left: exiting',
            file=sys.stderr,
            flush=True,
        )
        os._exit(PARENT_GONE_CODE)

    t = threading.Thread(target=_watch, name='parent-watch', daemon=True)
    t.start()
    return t


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """Init rclpy, build the node, spin until SIGINT/shutdown; exit code 2 on a config error."""
    rclpy.init(args=args)
    watch_parent()
    node = None
    code = 0
    try:
        node = factory()
        rclpy.spin(node)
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
        if node is not None:
            close = getattr(node, 'close', None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code
