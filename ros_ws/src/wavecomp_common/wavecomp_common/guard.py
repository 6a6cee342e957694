"""The lifeline of a node that cannot watch one itself:
``python -m wavecomp_common.guard PID --lifeline-fd FD``.

A built-in node watches the orchestrator's lifeline pipe itself (:mod:`wavecomp_common.lifeline`);
an external node (``run.predictor_command``, any language) knows nothing of it. The orchestrator
starts this small guard beside such a node, in a session of its own (so a kill of the
orchestrator's process group spares it), holding only the lifeline's read end. The guard waits
for whichever comes first:

* the node exits (its pidfd becomes readable): the guard exits 0;
* the lifeline reads end-of-file, i.e. the orchestrator is gone, even by SIGKILL: the guard stops
  the node's process group as the orchestrator would (SIGINT, :data:`STOP_WAIT_S` later SIGTERM,
  then SIGKILL; SIGCONT after each so a stopped node can act on it) until no process of the
  group is left (a shell's background children ignore SIGINT), and exits 0.

The node keeps the domain lease's descriptor itself, so the domain stays leased until the node
has gone; the guard holds no lease. The descriptor comes as an argument, not as
``WAVECOMP_PARENT_FD``: with that variable importing wavecomp_common would start the lifeline
watcher of a node in the guard itself, which exits at once on end-of-file. Linux only
(``os.pidfd_open``, kernel 5.3); elsewhere it polls the pid every 0.2 s.
"""

from __future__ import annotations

import argparse
import os
import select
import signal
import subprocess
import sys
import time

from wavecomp_common.lifeline import PARENT_FD_ENV

#: wall time a lost orchestrator's node gets after SIGINT, then after SIGTERM [s]
STOP_WAIT_S = (3.0, 2.0)
#: poll period where pidfd_open is missing [s]
POLL_S = 0.2


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _wait_exit(pid: int, pidfd: int | None, timeout_s: float | None) -> bool:
    """True once ``pid`` has exited (within ``timeout_s``; None: forever)."""
    end = None if timeout_s is None else time.monotonic() + timeout_s
    while True:
        left = None if end is None else max(0.0, end - time.monotonic())
        if pidfd is not None:
            if select.select([pidfd], [], [], left)[0]:
                return True
        elif not _alive(pid):
            return True
        else:
            time.sleep(POLL_S if left is None else min(POLL_S, left))
        if end is not None and time.monotonic() >= end:
            return pidfd is None and not _alive(pid)


def guard(pid: int, lifeline_fd: int) -> str:
    """Follow node ``pid`` until it exits or the lifeline closes; what happened (for the log)."""
    try:
        pidfd: int | None = os.pidfd_open(pid)
    except ProcessLookupError:
        return 'node already gone'
    except (AttributeError, OSError):
        pidfd = None
    watch = [lifeline_fd] + ([pidfd] if pidfd is not None else [])
    while True:
        ready = select.select(watch, [], [], None if pidfd is not None else POLL_S)[0]
        if pidfd is not None and pidfd in ready:
            return 'node exited'
        if pidfd is None and not _alive(pid):
            return 'node exited'
        if lifeline_fd in ready:
            try:
                if os.read(lifeline_fd, 64):
                    continue  # nobody writes; ignore noise
            except OSError:
                pass
            break
    try:  # its process group if it leads one (the orchestrator's nodes do), else itself
        group = os.getpgid(pid) == pid
    except ProcessLookupError:
        return 'orchestrator gone; node already gone'

    def send(sig: int) -> None:
        (os.killpg if group else os.kill)(pid, sig)

    def gone(wait_s: float) -> bool:
        """The node (and, for a group, every process left in it) has exited within wait_s."""
        end = time.monotonic() + wait_s
        while True:
            try:
                send(0)
            except ProcessLookupError:
                return True
            if time.monotonic() >= end:
                return False
            if not group and _wait_exit(pid, pidfd, min(POLL_S, end - time.monotonic())):
                return True
            if group:
                time.sleep(0.05)

    for sig, wait_s in ((signal.SIGINT, STOP_WAIT_S[0]), (signal.SIGTERM, STOP_WAIT_S[1])):
        try:
            send(sig)
            send(signal.SIGCONT)
        except ProcessLookupError:
            return 'orchestrator gone; node already gone'
        if gone(wait_s):
            return f'orchestrator gone; node stopped by {sig.name}'
    try:
        send(signal.SIGKILL)
    except ProcessLookupError:
        pass
    return 'orchestrator gone; node killed (SIGKILL)'


def start_guard(
    pid: int, lifeline_fd: int, label: str, env: dict[str, str]
) -> subprocess.Popen[bytes]:
    """Start the guard of node ``pid`` on lifeline ``lifeline_fd`` (its process group is stopped
    if it leads one, else the process alone).

    ``label`` goes on its command line (the params file of the node: a scan of the run's
    processes finds it); ``env`` is the node's environment (the lifeline variable is set here).
    """
    env = {k: v for k, v in env.items() if k != PARENT_FD_ENV}  # see the module docstring
    cmd = [sys.executable, '-m', 'wavecomp_common.guard', str(pid), '--lifeline-fd']
    return subprocess.Popen(
        [*cmd, str(lifeline_fd), '--label', label],
        env=env,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
        pass_fds=(lifeline_fd,),
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog='python -m wavecomp_common.guard',
        description='Stop node PID (its process group) when the orchestrator lifeline closes.',
    )
    ap.add_argument(
        'pid', type=int, help='the node: a process-group leader started by the orchestrator'
    )
    ap.add_argument(
        '--lifeline-fd',
        type=int,
        required=True,
        help="inherited read end of the orchestrator's pipe",
    )
    ap.add_argument('--label', default='', help='what the node is (shown in ps; not used)')
    args = ap.parse_args(argv)
    try:
        os.fstat(args.lifeline_fd)
    except OSError as exc:
        print(
            f'guard: --lifeline-fd {args.lifeline_fd} is not an open descriptor: {exc}',
            file=sys.stderr,
        )
        return 2
    print(f'guard of {args.pid}: {guard(args.pid, args.lifeline_fd)}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
