"""The run directory: layout, atomic checkpoints, the progress CSV, and the checks that protect existing runs.

Layout of ``RUN``:

| path | content |
|---|---|
| ``config.json`` | the resolved ``TrainConfig`` (CG-MARL) or ``BaselineConfig`` (``cg-agent baseline``) |
| ``progress.csv`` | one row per update (``PROGRESS_COLUMNS``) |
| ``eval.csv`` | one row per evaluation |
| ``tb/`` | TensorBoard events (SB3 logger) |
| ``checkpoints/latest/``, ``checkpoints/best/`` | ``model.zip`` (SB3: policy, optimiser, counters), ``state.json`` |

``state.json`` holds our counters, the evaluation history, the fixed graph init and the RNG states.
| ``summary.json`` | final figures of the run |

A checkpoint is written into a fresh temporary directory and moved into place with ``os.replace`` after the
old one is moved aside, so a crash leaves either the old or the new checkpoint, never a half-written one.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
from pathlib import Path
from typing import Any

PROGRESS_COLUMNS = [
    "update", "episodes", "decisions", "env_steps", "wall_seconds", "elapsed_seconds",
    "time/fps", "time/env_steps_per_s", "rollout/ep_rew_mean", "rollout/ep_len_mean", "rollout/success_rate",
    "rollout/noop_fraction", "train/loss", "train/policy_gradient_loss", "train/value_loss", "train/entropy_loss",
    "train/approx_kl", "train/clip_fraction", "train/dual_clip_fraction", "train/explained_variance",
    "train/learning_rate", "eval/success_rate", "eval/return", "eval/ep_length",
]
EVAL_COLUMNS = ["update", "episodes", "env_steps", "wall_seconds", "eval/success_rate", "eval/return", "eval/ep_length"]


class RunDirError(ValueError):
    """A run directory is missing, incomplete, corrupted or would be overwritten."""


def write_json_atomic(path: Path, data: Any) -> None:
    """Write JSON to ``path`` through a temporary file and ``os.replace``."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2))
    os.replace(tmp, path)


def save_checkpoint(run: Path, name: str, model, state: dict) -> None:
    """Atomically write ``checkpoints/<name>/`` with ``model.zip`` and ``state.json``."""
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
        return model, json.loads(state.read_text())
    except json.JSONDecodeError as exc:
        raise RunDirError(f"checkpoint state {state} is corrupted: {exc}") from None


def read_config(run: Path) -> dict:
    """The saved config of a run directory."""
    path = run / "config.json"
    if not run.is_dir():
        raise RunDirError(f"run directory {run} does not exist")
    if not path.is_file():
        raise RunDirError(f"{run} is not a run directory (no config.json)")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise RunDirError(f"{path} is corrupted: {exc}") from None


def check_fresh(run: Path) -> None:
    """Refuse to start a new run in a directory that already holds one (nothing is overwritten)."""
    if run.exists() and any(run.iterdir()):
        raise RunDirError(
            f"{run} already exists and is not empty; use --resume to continue it or pick another --run-dir"
        )


class CSVLog:
    """Append-only CSV with a fixed header; on resume, rows past the checkpoint are dropped (they will be redone)."""

    def __init__(self, path: Path, columns: list[str], keep_through_update: int | None = None) -> None:
        self.path, self.columns = path, columns
        rows: list[dict] = []
        if keep_through_update is not None and path.exists():
            with path.open() as f:
                rows = [r for r in csv.DictReader(f) if int(r["update"]) <= keep_through_update]
        with path.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
            writer.writeheader()
            writer.writerows(rows)

    def append(self, row: dict) -> None:
        """Write one row (missing columns stay empty)."""
        with self.path.open("a", newline="") as f:
            csv.DictWriter(f, fieldnames=self.columns, extrasaction="ignore").writerow(row)
