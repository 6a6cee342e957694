"""Orderly stop on SIGINT, SIGTERM and SIGHUP: one request that every run in the process follows.

``wavecomp run`` and ``wavecomp compare`` install the handlers (:func:`stop_on_signals`, main
thread only); each :class:`~wave_bringup.orchestrator.Orchestrator` polls :func:`requested` in its
loops and ends its run the same way whatever the signal: nodes stopped in data-flow order, the bag
closed, ``metrics.json`` written with the cause, exit code 128 + signal number (130, 143, 129). A
second signal while stopping does not interrupt the stop (it is said, and ignored). A signal the
process was started ignoring (``nohup``: SIGHUP; a background job of a script: SIGINT) stays
ignored.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

#: the signals that request an orderly stop
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

_event = threading.Event()
_signum: list[int] = []


def requested() -> int | None:
    """The signal number of the stop request, or None while no stop was requested."""
    return _signum[0] if _event.is_set() and _signum else None


def request(signum: int) -> None:
    """Request an orderly stop of every run in this process (what the handler does)."""
    if _event.is_set():
        print(
            f'wavecomp: {signal.Signals(signum).name} received while stopping: the stop goes on',
            file=sys.stderr,
            flush=True,
        )
        return
    _signum[:] = [signum]
    _event.set()
    print(
        f'wavecomp: {signal.Signals(signum).name} received: stopping the run (nodes stopped in '
        'order, bag closed, metrics.json written)',
        file=sys.stderr,
        flush=True,
    )


def reset() -> None:
    """Forget a stop request (tests; a new command in the same process)."""
    _event.clear()
    _signum.clear()


def exit_code(signum: int) -> int:
    """The shell's convention for a process ended by a signal: 128 + its number."""
    return 128 + int(signum)


@contextmanager
def stop_on_signals() -> Iterator[None]:
    """Install the stop handlers for the duration of the block (no-op off the main thread)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous: dict[int, Any] = {}
    for sig in STOP_SIGNALS:
        if signal.getsignal(sig) is signal.SIG_IGN:
            continue  # nohup (SIGHUP) or a background job (SIGINT): ignored it stays
        previous[sig] = signal.signal(sig, lambda signum, _frame: request(signum))
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
