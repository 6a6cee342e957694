"""The recording lock: a recorder holds ``<bag dir>/.recording.lock`` while it writes the bag.

The lock is an exclusive ``fcntl.flock`` on that file, taken before the storage file is created
and released (the file removed) when the bag is closed; the kernel releases it when the recorder
process dies, even by SIGKILL (the file then stays, unlocked: a stale lock that means nothing).
``wavecomp bag recover`` tries the lock with ``LOCK_EX | LOCK_NB`` and refuses while it is held,
so it never renames a file a live recorder is still appending to.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

from .errors import BagError

__all__ = ['LOCK_NAME', 'RecordingLock', 'is_being_recorded']

LOCK_NAME = '.recording.lock'


class RecordingLock:
    """Exclusive ``flock`` on ``<directory>/.recording.lock`` (a context manager, or
    :meth:`acquire` / :meth:`release`).

    Args:
        directory: the bag directory (created if missing).
        create: create the lock file if it does not exist (the recorder); with False a missing
            file means that no recorder ever wrote here, and :meth:`acquire` holds nothing.
    """

    def __init__(self, directory: str | os.PathLike[str], *, create: bool = True) -> None:
        self.directory = Path(directory)
        self.path = self.directory / LOCK_NAME
        self._create = create
        self._fd: int | None = None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def acquire(self) -> RecordingLock:
        """Take the lock without waiting.

        Raises:
            BagError: another process holds it (a recorder is writing the bag), or the lock
                file cannot be created.
        """
        if self._fd is not None:
            return self
        try:
            if self._create:
                self.directory.mkdir(parents=True, exist_ok=True)
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            else:
                fd = os.open(self.path, os.O_RDWR | os.O_CLOEXEC)
        except FileNotFoundError:
            if self._create:
                raise BagError(f'cannot create {self.path}: no such directory') from None
            return self  # never recorded here: nothing to hold
        except OSError as exc:
            raise BagError(f'cannot open {self.path}: {exc.strerror or exc}') from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            msg = (
                f'{self.directory}: a recorder is still writing this bag (it holds '
                f'{self.path}); stop it first'
            )
            raise BagError(msg) from None
        except OSError as exc:
            os.close(fd)
            raise BagError(f'cannot lock {self.path}: {exc.strerror or exc}') from None
        self._fd = fd
        return self

    def release(self, *, remove: bool = True) -> None:
        """Release the lock (idempotent); ``remove`` deletes the lock file first."""
        if self._fd is None:
            return
        try:
            if remove:
                self.path.unlink(missing_ok=True)
        finally:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> RecordingLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def is_being_recorded(directory: str | os.PathLike[str]) -> bool:
    """True if a process holds the recording lock of bag ``directory`` now."""
    path = Path(directory) / LOCK_NAME
    try:
        fd = os.open(path, os.O_RDWR | os.O_CLOEXEC)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:
        return False
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return False
    finally:
        os.close(fd)
