"""The run directory: layout, atomic checkpoints, the progress CSV, and the checks that protect existing runs.

Layout of ``RUN``:

| path | content |
|---|---|
| ``config.json`` | the resolved ``TrainConfig`` (CG-MARL) or ``BaselineConfig`` (``cg-agent baseline``) |
| ``progress.csv`` | one row per update (``PROGRESS_COLUMNS``) |
| ``eval.csv`` | one row per evaluation |
| ``tb/`` | TensorBoard events (SB3 logger) |
| ``checkpoints/latest/``, ``checkpoints/best/`` | ``model.zip`` (SB3's format), ``state.json`` |
| ``summary.json`` | final figures of the run |
| ``.lock`` | the lock a training process holds (``cg_agent.run_lock``) |

``state.json`` holds our counters, SB3's counters, the evaluation history, the fixed graph init and the RNG
states. Loading reads only the weights of ``model.zip``, weights-only (``cg_agent.checkpoint``).

A checkpoint is written into a fresh temporary directory and moved into place with ``os.replace`` after the
old one is moved aside, so a crash leaves either the old or the new checkpoint, never a half-written one.
JSON files and CSV rewrites go through a temporary file and ``os.replace`` too.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

from cg_agent.run_lock import LOCK_NAME

PROGRESS_COLUMNS = [
    "update", "episodes", "decisions", "env_steps", "wall_seconds", "elapsed_seconds",
    "time/fps", "time/env_steps_per_s", "rollout/ep_rew_mean", "rollout/ep_len_mean", "rollout/success_rate",
    "rollout/noop_fraction", "train/loss", "train/policy_gradient_loss", "train/value_loss", "train/entropy_loss",
    "train/approx_kl", "train/clip_fraction", "train/dual_clip_fraction", "train/explained_variance",
    "train/learning_rate", "train/clip_range", "train/n_updates", "train/std",
    "eval/success_rate", "eval/return", "eval/ep_length",
]
"""The first columns of ``progress.csv``; a key a method logs beyond these is added as a new column."""
EVAL_COLUMNS = ["update", "episodes", "env_steps", "wall_seconds", "eval/success_rate", "eval/return", "eval/ep_length"]


class RunDirError(ValueError):
    """A run directory is missing, incomplete, corrupted or would be overwritten."""


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``path`` through a uniquely named temporary file in its directory, flushed, then ``os.replace``."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o644)  # mkstemp makes 0600; run files are as readable as any other output
        with os.fdopen(fd, "w", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_json_atomic(path: Path, data: Any) -> None:
    """Write JSON to ``path`` atomically (``write_text_atomic``)."""
    write_text_atomic(path, json.dumps(data, indent=2))


def save_checkpoint(run: Path, name: str, model, state: dict) -> None:
    """Atomically write ``checkpoints/<name>/`` with ``model.zip`` and ``state.json`` (plus SB3's counters)."""
    from cg_agent.checkpoint import model_counters

    state = {**state, "sb3": model_counters(model)}
    root = run / "checkpoints"
    root.mkdir(parents=True, exist_ok=True)
    tmp = root / f".{name}.tmp"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    model.save(tmp / "model.zip")
    (tmp / "state.json").write_text(json.dumps(state))
    final, old = root / name, root / f".{name}.old"
    if old.exists():
        shutil.rmtree(old)
    if final.exists():
        os.replace(final, old)
    os.replace(tmp, final)
    if old.exists():
        shutil.rmtree(old)


def load_state(run: Path, name: str = "latest") -> tuple[Path, dict]:
    """The model path and the state dict of a checkpoint, with clear errors when they are unusable."""
    ckpt = run / "checkpoints" / name
    old = run / "checkpoints" / f".{name}.old"
    if not ckpt.exists() and old.exists():  # crashed between the two renames: the old one is complete
        ckpt = old
    model, state = ckpt / "model.zip", ckpt / "state.json"
    if not model.is_file() or not state.is_file():
        raise RunDirError(f"{run} has no complete '{name}' checkpoint (expected {model} and {state})")
    try:
        data = json.loads(state.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise RunDirError(f"checkpoint state {state} is corrupted: {exc}") from None
    if not isinstance(data, dict) or not isinstance(data.get("update"), int) or "env" not in data:
        raise RunDirError(f"checkpoint state {state} is corrupted: not the state of a cg-agent checkpoint")
    return model, data


def read_config(run: Path) -> dict:
    """The saved config of a run directory (a JSON object naming at least its env).

    Raises:
        RunDirError: no such directory, no ``config.json``, or one that is not a saved config (invalid JSON,
            ``null``, a list, an empty object).
    """
    path = run / "config.json"
    if not run.is_dir():
        raise RunDirError(f"run directory {run} does not exist" if not run.exists() else f"{run} is not a directory")
    if not path.is_file():
        raise RunDirError(f"{run} is not a run directory (no config.json)")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise RunDirError(f"{path} is corrupted: {exc}") from None
    # every saved config names its env: an empty object is a damaged run, not a default AII run
    if not isinstance(data, dict) or "env" not in data:
        raise RunDirError(f"{path} is corrupted: expected a saved config (a JSON object with 'env'), "
                          f"got {json.dumps(data)[:60]}")
    return data


def check_fresh(run: Path) -> None:
    """Refuse to start a new run where one cannot be created or would overwrite another.

    Run before anything is built (a cheap early error) and again under the run's lock (the decisive check).

    Raises:
        RunDirError: ``run`` is a file, lies below a file, is not writable, or holds files (a run).
    """
    if run.exists() and not run.is_dir():
        raise RunDirError(f"--run-dir {run} is a file, not a directory")
    if run.is_dir() and any(p.name != LOCK_NAME for p in run.iterdir()):
        raise RunDirError(
            f"{run} already exists and is not empty; use --resume to continue it or pick another --run-dir"
        )
    parent = run if run.is_dir() else run.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise RunDirError(f"cannot create --run-dir {run}: {parent} is a file")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise RunDirError(f"cannot create --run-dir {run}: {parent} is not writable")


def make_run_dir(run: Path) -> None:
    """Create the run directory (and its parents), as a one-line error when the OS refuses."""
    try:
        run.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunDirError(f"cannot create --run-dir {run}: {exc.strerror or exc}") from None


class CSVLog:
    """Append-only CSV; on resume, rows past the checkpoint are dropped (they will be redone).

    The header starts as ``columns`` (plus any column an existing file has); a row with a key not in the
    header adds that column: the file is rewritten with the wider header, never a value dropped. Every rewrite
    is atomic (a temporary file and ``os.replace``), so a kill during a resume cannot lose the history.

    Args:
        path: the CSV file.
        columns: the leading columns, in order.
        keep_through_update: resume: keep the existing rows with ``update`` up to this (others, including a
            half-written last row of a killed run, are dropped); None starts a new file.
    """

    def __init__(self, path: Path, columns: list[str], keep_through_update: int | None = None) -> None:
        self.path, self.columns = path, list(columns)
        self.rows: list[dict] = []
        if keep_through_update is not None and path.exists():
            with path.open(newline="") as f:
                reader = csv.DictReader(f)
                self.columns += [c for c in reader.fieldnames or [] if c not in self.columns]
                self.rows = [r for r in reader if (u := _update_of(r)) is not None and u <= keep_through_update]
        self._rewrite()

    def _rewrite(self) -> None:
        """Write the header and every kept row atomically."""
        import io

        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=self.columns)
        writer.writeheader()
        writer.writerows(self.rows)
        write_text_atomic(self.path, buf.getvalue())

    def append(self, row: dict) -> None:
        """Write one row (missing columns stay empty; a new key widens the header)."""
        row = {k: v for k, v in row.items()}
        self.rows.append(row)
        new = [k for k in row if k not in self.columns]
        if new:
            self.columns += new
            self._rewrite()
            return
        with self.path.open("a", newline="") as f:
            csv.DictWriter(f, fieldnames=self.columns).writerow(row)


def _update_of(row: dict) -> int | None:
    """The ``update`` of a CSV row, or None for a damaged row (e.g. the half-written last line of a killed run)."""
    try:
        return int(row.get("update") or "")
    except ValueError:
        return None
