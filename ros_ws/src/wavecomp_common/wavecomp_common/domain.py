"""ROS_DOMAIN_ID allocation: every run and every test gets a domain no other live process holds.

A domain is held by an exclusive ``flock`` on ``/tmp/wavecomp_domains/<id>.lock`` for as long as
the returned :class:`DomainLease` is open, so parallel runs (``wavecomp compare --jobs``) and
parallel test sessions never share DDS traffic. DDS domains are machine-wide, so the lock
directory is too (:func:`lock_dir`: not ``$TMPDIR``, which differs between shells, users and
pytest sessions; ``WAVECOMP_DOMAIN_LOCK_DIR`` overrides it). Fast DDS supports ids 0-232 with default ports;
0 is left to the user's own ROS graph.

The orchestrator passes the lease's file descriptor on to every node process it starts
(:meth:`DomainLease.fileno`): a flock belongs to the open file description, so the domain stays
leased until the last process of the run has exited, even when the orchestrator itself is killed
first and a node outlives it for a moment.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from pathlib import Path

MIN_ID, MAX_ID = 1, 232


class DomainError(RuntimeError):
    """No free ROS domain id could be leased."""


class DomainLease:
    """An exclusively held ROS domain id; release with :meth:`close` (or use as context manager)."""

    def __init__(self, domain_id: int, fd: int) -> None:
        self.domain_id = domain_id
        self._fd: int | None = fd

    def fileno(self) -> int:
        """The locked descriptor (to pass to child processes: ``Popen(pass_fds=...)``)."""
        if self._fd is None:
            msg = f'domain lease {self.domain_id} is closed'
            raise DomainError(msg)
        return self._fd

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)  # closing releases the flock
            self._fd = None

    def __enter__(self) -> DomainLease:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        self.close()


#: environment variable naming another lock directory (e.g. on a machine without a shared /tmp)
LOCK_DIR_ENV = 'WAVECOMP_DOMAIN_LOCK_DIR'


def lock_dir() -> Path:
    """The machine-wide directory of the domain locks: $WAVECOMP_DOMAIN_LOCK_DIR, else
    /tmp/wavecomp_domains (world-writable and sticky, like /tmp, so every user's runs share it);
    only if /tmp cannot hold it, the per-user temporary directory."""
    given = os.environ.get(LOCK_DIR_ENV)
    if given:
        root = Path(given)
        root.mkdir(parents=True, exist_ok=True)
        return root
    root = Path('/tmp') / 'wavecomp_domains'
    try:
        if not root.is_dir():
            root.mkdir(exist_ok=True)
            os.chmod(root, 0o1777)
        if os.access(root, os.W_OK | os.X_OK):
            return root
    except OSError:
        pass
    root = Path(tempfile.gettempdir()) / 'wavecomp_domains'
    root.mkdir(parents=True, exist_ok=True)
    return root


def lease_domain(preferred: int | None = None) -> DomainLease:
    """Lease a free domain id, trying ``preferred`` first, then ids from a pid-dependent start."""
    root = lock_dir()
    span = MAX_ID - MIN_ID + 1
    start = (os.getpid() * 7) % span
    order = [preferred] if preferred is not None else []
    order += [MIN_ID + (start + i) % span for i in range(span)]
    for did in order:
        fd = os.open(root / f'{did}.lock', os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        return DomainLease(did, fd)
    msg = f'no free ROS domain id in [{MIN_ID}, {MAX_ID}] (all leased under {root})'
    raise DomainError(msg)
