"""Bounded spinning: the one spin-until loop of the project (nodes, orchestrator, tools, tests),
and the executor a node process spins on (:func:`make_executor`, issue 14).

Executors: ``single`` is rclpy's SingleThreadedExecutor, which rebuilds its wait set on every
spin; ``events`` is rclpy.experimental.EventsExecutor (C++ event queue, no wait-set rebuild),
much cheaper per callback. Two defects of the EventsExecutor in this rclpy (7.1.6) are handled:
its ``spin()`` busy-loops without dispatching, so :func:`spin_forever` loops ``spin_once``; and a
subscription callback that takes a MessageInfo raises SystemError, so nodes that need the
receive time (the recorder) take the wall clock themselves.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any

#: environment variable choosing the executor of a node process (set by the orchestrator)
EXECUTOR_ENV = 'WAVECOMP_EXECUTOR'
#: the executors a node process can spin on
EXECUTORS = ('single', 'events')


def spin_until(
    executor: Any, cond: Callable[[], bool], timeout_s: float | None, period_s: float = 0.02
) -> bool:
    """Spin ``executor`` until ``cond()`` holds or ``timeout_s`` of wall time passed.

    Returns ``cond()`` at the end (True: reached). ``timeout_s`` None spins until ``cond()``.
    ``period_s`` bounds each ``spin_once`` wait, so a condition set outside a callback (another
    thread, a timer) is seen within that time.
    """
    end = None if timeout_s is None else time.monotonic() + timeout_s
    while not cond():
        now = time.monotonic()
        if end is not None and now >= end:
            return cond()
        wait = period_s if end is None else max(0.0, min(period_s, end - now))
        executor.spin_once(timeout_sec=wait)
    return True


def spin_for(executor: Any, seconds: float, period_s: float = 0.02) -> None:
    """Process callbacks for ``seconds`` of wall time (let what is in flight arrive)."""
    end = time.monotonic() + seconds
    while (left := end - time.monotonic()) > 0:
        executor.spin_once(timeout_sec=min(period_s, left))


def executor_kind(env: dict[str, str] | None = None) -> str:
    """The executor named by ``WAVECOMP_EXECUTOR`` ('single' when unset); ValueError if unknown."""
    kind = (os.environ if env is None else env).get(EXECUTOR_ENV, '') or 'single'
    if kind not in EXECUTORS:
        msg = f'{EXECUTOR_ENV}={kind!r} is not an executor; allowed one of {", ".join(EXECUTORS)}'
        raise ValueError(msg)
    return kind


def make_executor(kind: str, context: Any = None) -> Any:
    """A new executor of ``kind`` ('single' or 'events') on ``context`` (default: rclpy's)."""
    if kind == 'events':
        from rclpy.experimental import EventsExecutor  # lazy: rclpy (this module is pure)

        return EventsExecutor(context=context)
    from rclpy.executors import SingleThreadedExecutor  # lazy: rclpy (as above)

    return SingleThreadedExecutor(context=context)


def spin_forever(executor: Any, context: Any, period_s: float = 0.2) -> None:
    """Spin until ``context`` shuts down (SIGINT, SIGTERM, rclpy.shutdown): ``spin_once`` in a
    loop, which works on both executors (the EventsExecutor's ``spin()`` busy-loops)."""
    while context.ok():
        executor.spin_once(timeout_sec=period_s)
