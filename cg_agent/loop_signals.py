"""Stopping on SIGINT/SIGTERM: the stop request the training loop honours, and the exception it ends with.

``StopSignals`` turns the first signal into a request (``signum``) that the loop checks at safe points; the
loop then writes the latest checkpoint and ``summary.json`` and raises ``TrainingInterrupted``. A second
signal raises ``TrainingInterrupted(abandoned=True)`` at once, without writing.
"""

from __future__ import annotations

import signal
import threading
from pathlib import Path
from typing import Any


class TrainingInterrupted(Exception):  # noqa: N818 - it is a stop, not an error
    """Training stopped on SIGINT/SIGTERM (a checkpoint and ``summary.json`` are written unless abandoned).

    Attributes:
        signum: the signal (``signal.SIGINT`` or ``signal.SIGTERM``).
        started: False when the signal came before the run directory was claimed (nothing written).
        run: the run directory.
        update: the last finished update (the one the latest checkpoint holds when not ``abandoned``).
        abandoned: a second signal cut the stop short: nothing new was written; the run resumes from its
            last checkpoint.
    """

    def __init__(self, signum: int, run: Path, update: int, abandoned: bool = False, started: bool = True) -> None:
        self.signum, self.run, self.update, self.abandoned, self.started = signum, run, update, abandoned, started
        name = signal.Signals(signum).name
        if not started:
            what = "before training started, nothing written"
        elif abandoned:
            what = "a second time: stopped without writing, the last checkpoint is kept"
        else:
            what = f"checkpoint and summary.json written at update {update}"
        super().__init__(f"interrupted by {name} {what}")

    @property
    def exit_status(self) -> int:
        """The shell's status for a process stopped by this signal: 130 (SIGINT), 143 (SIGTERM)."""
        return 128 + self.signum


class StopSignals:
    """Turn SIGINT and SIGTERM into a stop request that the loop honours at a safe point.

    The first signal sets ``signum``; the loop abandons the rollout or the update in progress (the update
    after its current minibatch step, the model put back to before it), writes a checkpoint and the summary,
    and raises ``TrainingInterrupted``. A second signal raises ``TrainingInterrupted(abandoned=True)`` at once,
    for a user who will not wait. Handlers are installed only in the main thread (Python allows no other) and
    restored on exit.

    Attributes:
        run: the run directory (named by the exceptions).
        signum: the first signal received, or None.
        update: the last finished update; the loop keeps it current so that an abandoning second signal
            names the update the last checkpoint may hold.
    """

    def __init__(self, run: Path) -> None:
        self.run = run
        self.signum: int | None = None
        self.update = 0
        self._old: dict[int, Any] = {}

    def _handle(self, signum: int, frame) -> None:
        if self.signum is not None:
            raise TrainingInterrupted(signum, self.run, self.update, abandoned=True)
        self.signum = signum

    def check_before_start(self) -> None:
        """Raise ``TrainingInterrupted`` if a signal came while the run was being set up (nothing written yet)."""
        if self.signum is not None:
            raise TrainingInterrupted(self.signum, self.run, self.update, started=False)

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._old[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._old.items():
            signal.signal(sig, handler)
        self._old.clear()
