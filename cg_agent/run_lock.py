"""An exclusive OS lock on a run directory, held for the life of the process that trains in it.

The lock is ``fcntl.flock`` on ``RUN/.lock``. The kernel drops it when the holder's file descriptor closes,
including when the process is killed (SIGKILL, OOM), so a dead run never needs cleaning up before it is
resumed. The holder writes its pid into the file, so a refused process can say who holds the run. The file
itself is never deleted: unlinking a lock file while another process opens it would let both "hold" it.
"""

from __future__ import annotations

import fcntl
import os
import time
from pathlib import Path

LOCK_NAME = ".lock"
"""The lock file inside a run directory."""


class RunLockedError(ValueError):
    """Another live process holds the run directory (a user error: exit status 2)."""


class RunLock:
    """Hold ``RUN/.lock`` exclusively until ``release`` (or process exit).

    Args:
        run: the run directory (must exist).

    Raises:
        RunLockedError: another process holds the lock; the message names its pid.
    """

    def __init__(self, run: Path) -> None:
        self.path = run / LOCK_NAME
        self._fd: int | None = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self._fd)
            self._fd = None
            raise RunLockedError(
                f"{run} is in use by another training process (pid {holder_pid(self.path)}); "
                "wait for it to finish or stop it first"
            ) from None
        os.ftruncate(self._fd, 0)
        os.write(self._fd, f"{os.getpid()}\n".encode())

    def release(self) -> None:
        """Drop the lock (closing the descriptor releases it)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> RunLock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def holder_pid(path: Path, wait: float = 0.5) -> str:
    """The pid written in a lock file, or ``"unknown"``.

    The holder writes its pid just after taking the lock, so an empty file is retried for up to ``wait``
    seconds before giving up.
    """
    deadline = time.monotonic() + wait
    while True:
        try:
            text = path.read_text().strip()
        except OSError:
            text = ""
        if text.isdigit() or time.monotonic() >= deadline:
            return text if text.isdigit() else "unknown"
        time.sleep(0.02)
