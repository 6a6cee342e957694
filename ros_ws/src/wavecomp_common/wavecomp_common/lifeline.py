"""The lifeline of a node started by the orchestrator (no rclpy: imported first thing).

The orchestrator passes the read end of a pipe whose write end only it holds
(``WAVECOMP_PARENT_FD``). When the orchestrator is gone, even by SIGKILL, the read returns
end-of-file: a node still importing or building exits at once (:data:`PARENT_GONE_CODE`); a
running node stops the way SIGINT stops it (the recorder closes its bag), and exits hard
:data:`PARENT_GONE_EXIT_S` later if it has not. ``wavecomp_common`` starts the watcher when it is
imported in such a process, before the heavy imports of the node. PR_SET_PDEATHSIG is not used: it
fires when the spawning *thread* exits, and campaigns start runs from worker threads.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

#: environment variable naming the inherited read end of the orchestrator's lifeline pipe
PARENT_FD_ENV = 'WAVECOMP_PARENT_FD'
#: wall time after the parent is gone before a node that has not stopped exits hard [s]
PARENT_GONE_EXIT_S = 3.0
#: exit code of a node that had to exit hard because its parent was gone
PARENT_GONE_CODE = 75


#: set by run_node once the node is built and spinning (until then the watcher exits hard)
_running = threading.Event()
_watcher: list[threading.Thread] = []


def mark_running() -> None:
    """The node is built and spinning: from now on a lost parent means an orderly stop."""
    _running.set()


def watch_parent(env: dict[str, str] | None = None) -> threading.Thread | None:
    """Start the lifeline watcher (once) if ``WAVECOMP_PARENT_FD`` names a descriptor.

    Called when this module is imported, so a node killed with its orchestrator while it still
    imports or builds exits at once instead of finishing its start-up as an orphan.
    """
    if _watcher:
        return _watcher[0]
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
        if not _running.is_set():  # still importing or building the node: nothing to close
            print(
                'wavecomp: the orchestrator is gone before the node ran: exiting',
                file=sys.stderr,
                flush=True,
            )
            os._exit(PARENT_GONE_CODE)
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
    _watcher.append(t)
    return t
