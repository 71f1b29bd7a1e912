"""What the training loop records of each update: ``progress.csv``, ``eval.csv`` and TensorBoard scalars.

One ``progress.csv`` row per update (``PROGRESS_COLUMNS`` first, then any other key a method logs), one
``eval.csv`` row per evaluation, and a few of the row's figures mirrored to TensorBoard (``tb/``, SB3's
logger, which also holds SB3's own ``train/`` values). On resume both CSV files keep only the rows up to the
checkpoint's update: rows a killed run logged after its last checkpoint are redone, never counted twice.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cg_agent.run_dir import EVAL_COLUMNS, PROGRESS_COLUMNS, CSVLog

if TYPE_CHECKING:
    from cg_agent.loop_update import UpdateTook

TENSORBOARD_KEYS = ("time/fps", "rollout/success_rate", "rollout/noop_fraction", "eval/success_rate",
                    "eval/return", "rollout/ep_rew_mean")
"""The row's figures mirrored to TensorBoard (when the row has them), besides ``rollout/episodes``."""


def progress_row(state: dict, took: UpdateTook, model, extra: dict[str, Any]) -> dict[str, Any]:
    """The ``progress.csv`` row of the update just made, before evaluation and ``elapsed_seconds``.

    Args:
        state: the loop counters after the update.
        took: what the update took.
        model: the SB3 model, for its logger's ``train/`` values and its episode-info buffer.
        extra: the method's extra fields (``Job.extra_row``).

    Returns:
        The row; ``rollout/success_rate`` is empty when no episode finished during the rollout.
    """
    logged = dict(model.logger.name_to_value)
    row = {
        "update": state["update"], "episodes": state["episodes"], "decisions": state["decisions"],
        "env_steps": state["env_steps"], "wall_seconds": round(state["wall_seconds"], 3),
        "time/fps": round(took.samples / took.seconds, 1),
        "time/env_steps_per_s": round(took.env_steps / took.seconds, 1),
        "rollout/success_rate": took.successes / took.episodes if took.episodes else "",
        **extra,
        **{k: v for k, v in logged.items() if k.startswith("train/")},
    }
    if len(model.ep_info_buffer):
        row["rollout/ep_rew_mean"] = float(np.mean([e["r"] for e in model.ep_info_buffer]))
        row["rollout/ep_len_mean"] = float(np.mean([e["l"] for e in model.ep_info_buffer]))
    return row


class RunRecords:
    """The run's ``progress.csv``, ``eval.csv`` and TensorBoard logger.

    Making it opens both CSV files (a fresh run starts them; a resume drops the rows past
    ``keep_through_update``) and points the model's SB3 logger at ``run/tb``.

    Args:
        run: the run directory.
        model: the SB3 model whose logger writes TensorBoard.
        keep_through_update: on resume, the checkpoint's update (rows after it are dropped); None for a
            fresh run.
    """

    def __init__(self, run: Path, model, keep_through_update: int | None) -> None:
        from stable_baselines3.common.logger import configure

        self.model = model
        model.set_logger(configure(str(run / "tb"), ["tensorboard"]))
        self.progress = CSVLog(run / "progress.csv", PROGRESS_COLUMNS, keep_through_update=keep_through_update)
        self.evals = CSVLog(run / "eval.csv", EVAL_COLUMNS, keep_through_update=keep_through_update)

    def evaluation(self, row: dict[str, Any]) -> None:
        """Append the ``eval.csv`` row of an evaluated update (its ``EVAL_COLUMNS`` fields)."""
        self.evals.append({k: row[k] for k in EVAL_COLUMNS})

    def tensorboard(self, row: dict[str, Any], episodes: int) -> None:
        """Write the row's ``TENSORBOARD_KEYS`` (those it has) and the episode count, with SB3's pending values."""
        logger = self.model.logger
        for key in TENSORBOARD_KEYS:
            if row.get(key, "") != "":
                logger.record(key, row[key])
        logger.record("rollout/episodes", episodes)
        logger.dump(self.model.num_timesteps)

    def progress_update(self, row: dict[str, Any], state: dict, took: UpdateTook) -> None:
        """Append the update's ``progress.csv`` row, with ``elapsed_seconds`` (kept in ``state`` too).

        ``wall_seconds`` counts rollouts and updates (the budget); ``elapsed_seconds`` adds evaluations and
        logging, up to now.
        """
        state["elapsed_seconds"] = state.get("elapsed_seconds", 0.0) + time.perf_counter() - took.started
        row["elapsed_seconds"] = round(state["elapsed_seconds"], 3)
        self.progress.append(row)
