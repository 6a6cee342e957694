"""Bounded spinning: the one spin-until loop of the project (nodes, orchestrator, tools, tests)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any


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
