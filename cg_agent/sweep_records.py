"""Carrying a sweep's finished trials to another machine by their records alone (``cg-agent sweep --records``).

A trial's checkpoints (about 2 MB each at the default HCT policy) are what lets it resume; once it has
finished, what the tables and curves read is four small files, its *records*:

| file | read by |
|---|---|
| ``config.json`` | the sweep (is this the same trial?), ``cg-agent ablation`` / ``compare`` (which cell) |
| ``summary.json`` | the sweep (did it finish this budget?), the summaries' final and best success |
| ``eval.csv`` | the learning curves, ``--at-episodes`` / ``--at-minutes`` |
| ``progress.csv`` | per-update training statistics |

With ``--records DIR`` a sweep copies each trial's records to ``DIR/<cell>/seed<S>/`` as it finishes, and at
its start copies the records of every trial its own directory lacks back from ``DIR``. A trial directory that
holds finished records and no checkpoint is done (``sweep.trial_plan``), so a sweep too long for one machine's
lifetime continues on a fresh machine from a committed ``DIR`` (for example ``results/ablation/trials``)
without carrying a checkpoint. Such a trial cannot be continued to a larger budget: it has nothing to resume
from, and the sweep says so instead of retraining it silently.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from cg_agent.run_lock import LOCK_NAME

RECORD_FILES = ("config.json", "summary.json", "eval.csv", "progress.csv")
"""The files of a finished trial that are carried (config and summary are required, the CSVs when present)."""


def has_records(run: Path) -> bool:
    """Whether ``run`` holds a finished run's records: a config and a summary that records no interruption."""
    try:
        summary = json.loads((run / "summary.json").read_text())
    except (OSError, ValueError):
        return False
    return ((run / "config.json").is_file() and isinstance(summary, dict) and "interrupted" not in summary
            and {"updates", "episodes", "wall_seconds"} <= summary.keys())


def holds_a_run(run: Path) -> bool:
    """Whether ``run`` exists and holds anything but its lock file (``cg_agent.run_lock``)."""
    return run.exists() and any(p.name != LOCK_NAME for p in run.iterdir())


def _copy_files(src: Path, dst: Path) -> None:
    """Copy ``src``'s record files that exist into the directory ``dst``."""
    for name in RECORD_FILES:
        if (src / name).is_file():
            shutil.copy2(src / name, dst / name)


def _copy_records(src: Path, dst: Path) -> None:
    """Replace ``dst`` by a directory of ``src``'s record files, written beside it first (never half a copy)."""
    tmp = dst.with_name(dst.name + ".records.tmp")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    _copy_files(src, tmp)
    if dst.exists():
        shutil.rmtree(dst)
    os.replace(tmp, dst)


def restore_records(records_dir: Path, sweep_dir: Path, names: list[str]) -> list[str]:
    """Copy the records of the trials ``names`` from ``records_dir`` into ``sweep_dir`` where it holds no run.

    A trial directory in ``sweep_dir`` that already holds anything but its lock file is left as it is (its own
    checkpoints and records come first). Returns the names restored.
    """
    restored = []
    for name in names:
        src, dst = records_dir / name, sweep_dir / name
        if not has_records(src) or holds_a_run(dst):
            continue
        dst.mkdir(parents=True, exist_ok=True)
        _copy_files(src, dst)  # beside a lock file that may be there, so file by file
        restored.append(name)
    return restored


def save_records(sweep_dir: Path, records_dir: Path, name: str) -> bool:
    """Copy trial ``name``'s records from ``sweep_dir`` to ``records_dir`` if it has finished; returns whether.

    The copy replaces what ``records_dir`` held for that trial (the sweep's own run is the newer).
    """
    src = sweep_dir / name
    if not has_records(src):
        return False
    dst = records_dir / name
    if src.resolve() == dst.resolve():
        return True
    dst.parent.mkdir(parents=True, exist_ok=True)
    _copy_records(src, dst)
    return True
