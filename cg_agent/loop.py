"""The training loop every learning method shares: budgets, progress rows, evaluation, checkpoints and resume.

CG-MARL (``cg_agent.train``) and the raw-action PPO baselines (``baselines.train``) differ only in the model,
the training VecEnv and how they evaluate; each hands this loop a ``Job`` and gets the same run directory
(``cg_agent.run_dir``), metric names, evaluation schedule, progress bar and resume semantics.

Each iteration calls SB3's ``learn`` for exactly one rollout of ``num_envs x n_steps`` samples and one update,
records one ``progress.csv`` row, evaluates every ``eval_every`` updates (deterministic policy, fixed
evaluation seeds) and checkpoints. It stops at an update boundary once the episode or wall-clock budget is
reached, so a finished run holds whole updates only.

Resume: the caller restores the model and its own state (``Job.restore``) from the latest checkpoint; the loop
restores its counters (updates, episodes, env steps, wall time, evaluation history) and drops rows that the
killed run logged after that checkpoint, so no update is counted twice or lost. Episodes in flight at
checkpoint time are discarded: the envs start fresh episodes from their restored generators.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cg_agent.run_dir import (
    EVAL_COLUMNS,
    PROGRESS_COLUMNS,
    CSVLog,
    RunDirError,
    check_fresh,
    load_state,
    read_config,
    save_checkpoint,
    write_json_atomic,
)


@dataclass
class Job:
    """What a method gives the shared loop.

    ``model`` is an SB3 on-policy algorithm whose env is (a ``VecMonitor`` over) the training VecEnv.
    """

    method: str
    """Method name written to ``summary.json`` (the ``compare`` group key), e.g. ``"cg_marl"``, ``"ippo"``."""
    model: Any
    """The SB3 algorithm (``DualClipPPO``)."""
    samples_per_update: int
    """``num_envs * n_steps``: what one ``learn`` call collects."""
    env_steps: Callable[[], int]
    """Cumulative env steps taken by the training envs (each env step counts once, whatever its N agents)."""
    evaluate: Callable[[], dict[str, float]]
    """Deterministic evaluation: ``eval/success_rate``, ``eval/return``, ``eval/ep_length``."""
    snapshot: Callable[[], dict[str, Any]]
    """Extra checkpoint state (RNG states, graph init), JSON-ready."""
    slots_per_episode: int = 1
    """VecEnv slots that share one episode (N for one-slot-per-agent envs): an episode ends in all of them."""
    extra_row: Callable[[], dict[str, Any]] = field(default=dict)
    """Extra ``progress.csv`` fields of the update just made (e.g. the no-op share of CG decisions)."""


def fresh_state(env: str) -> dict[str, Any]:
    """The loop's counters at the start of a run."""
    return {
        "env": env, "update": 0, "episodes": 0, "successes": 0, "decisions": 0, "env_steps": 0,
        "wall_seconds": 0.0, "best_success": -1.0, "eval_history": [],
    }


def open_run(run: Path, cfg, resume: bool, from_dict: Callable[[dict], Any], episodes: int | None,
             minutes: float | None, env: str | None, method: str | None = None) -> tuple[Any, Path | None, dict]:
    """Check the run directory and resolve the config of a fresh or resumed run.

    Args:
        run: the run directory.
        cfg: the config of a new run (None when resuming: the saved one is used).
        resume: continue from the latest checkpoint.
        from_dict: builds the config class from ``config.json``.
        episodes: when resuming, a new episode budget (total); None keeps the saved one.
        minutes: when resuming, a new wall-clock budget (total); None keeps the saved one.
        env: when resuming, the env the caller expects (a mismatch is an error).
        method: when resuming, the method the caller expects (a mismatch is an error; a config without a
            ``method`` field is a CG-MARL run).

    Returns:
        ``(cfg, model_path, state)``: the model path and saved state are ``None`` / fresh for a new run.

    Raises:
        RunDirError: a fresh run over an existing one, a missing/corrupted run, or another env's or method's run.
        ValueError: no config for a new run, or no budget.
    """
    model_path = None
    if resume:
        saved = from_dict(read_config(run))
        expected = env if env is not None else (cfg.env if cfg is not None else saved.env)
        if expected != saved.env:
            raise RunDirError(f"{run} is a run on {saved.env!r}, not {expected!r}")
        saved_method = getattr(saved, "method", "cg_marl")
        if method is not None and method != saved_method:
            raise RunDirError(f"{run} is a {saved_method} run, not {method}")
        cfg = saved
        if episodes is not None or minutes is not None:
            cfg.episodes, cfg.minutes = episodes, minutes
            cfg.__post_init__()
        model_path, state = load_state(run, "latest")
        if state.get("env") != cfg.env:
            raise RunDirError(f"checkpoint in {run} is from env {state.get('env')!r}, config says {cfg.env!r}")
    else:
        if cfg is None:
            raise ValueError("a config is needed for a new run")
        check_fresh(run)
        state = fresh_state(cfg.env)
    if cfg.episodes is None and cfg.minutes is None:
        raise ValueError("give a budget: --episodes N or --minutes M")
    run.mkdir(parents=True, exist_ok=True)
    write_json_atomic(run / "config.json", cfg.to_dict())
    return cfg, model_path, state


def rng_snapshot(sim) -> dict[str, Any]:
    """The RNG states a checkpoint needs: every env slot's generator and torch's."""
    import torch

    return {"env_rng": [rng.bit_generator.state for rng in sim.rngs], "torch_rng": torch.get_rng_state().tolist()}


def resume_model(model_path: Path, env, sim, state: dict) -> Any:
    """Load a checkpointed ``DualClipPPO`` onto ``env`` and put back the RNG states of ``rng_snapshot``.

    Args:
        model_path: the checkpoint's ``model.zip``.
        env: the training VecEnv (wrapped as the model expects).
        sim: the batched core under ``env``, whose per-slot generators are restored.
        state: the checkpoint's state (``env_rng``, ``torch_rng``).

    Returns:
        The model, with no last observation: the next ``learn`` starts fresh episodes from the restored
        generators (episodes in flight at checkpoint time are discarded).
    """
    import torch

    from cg_agent.ppo import DualClipPPO

    model = DualClipPPO.load(model_path, env=env, device="cpu")
    sim.rngs = [np.random.Generator(np.random.PCG64()) for _ in range(sim.n_envs)]
    for rng, s in zip(sim.rngs, state["env_rng"], strict=True):
        rng.bit_generator.state = s
    torch.set_rng_state(torch.tensor(state["torch_rng"], dtype=torch.uint8))
    model._last_obs = None
    return model


class _EpisodeCounter:
    """Counts finished episodes and successes from the VecEnv step results (an SB3 callback)."""

    def __init__(self, stride: int) -> None:
        from stable_baselines3.common.callbacks import BaseCallback

        counter = self

        class _CB(BaseCallback):
            def _on_step(self) -> bool:
                dones = self.locals["dones"][::stride]  # one slot per episode
                if dones.any():
                    infos = self.locals["infos"]
                    idx = np.flatnonzero(dones) * stride
                    counter.episodes += idx.size
                    counter.successes += sum(bool(infos[i].get("is_success")) for i in idx)
                counter.decisions += self.locals["dones"].size
                return True

        self.callback = _CB()
        self.episodes = self.successes = self.decisions = 0


def run_loop(cfg, run: Path, job: Job, state: dict, resume: bool, progress: bool = True) -> dict:
    """Train until the budget of ``cfg`` is spent; write ``summary.json`` and the evaluation curve.

    Args:
        cfg: the run config (fields ``env``, ``seed``, ``episodes``, ``minutes``, ``eval_every``,
            ``eval_episodes``, ``checkpoint_every``).
        run: the run directory (already opened by ``open_run``).
        job: the method's model and hooks.
        state: the loop counters (``fresh_state`` or a checkpoint's, already restored into the job).
        resume: whether ``state`` comes from a checkpoint (rows logged after it are dropped).
        progress: show a tqdm progress bar.

    Returns:
        The run's summary.
    """
    from stable_baselines3.common.logger import configure

    model = job.model
    model.set_logger(configure(str(run / "tb"), ["tensorboard"]))
    keep = state["update"] if resume else None
    progress_log = CSVLog(run / "progress.csv", PROGRESS_COLUMNS, keep_through_update=keep)
    eval_log = CSVLog(run / "eval.csv", EVAL_COLUMNS, keep_through_update=keep)
    counter = _EpisodeCounter(job.slots_per_episode)
    counter.episodes, counter.successes, counter.decisions = state["episodes"], state["successes"], state["decisions"]

    def budget_left() -> bool:
        if cfg.episodes is not None and counter.episodes >= cfg.episodes:
            return False
        return cfg.minutes is None or state["wall_seconds"] < 60.0 * cfg.minutes

    def snapshot() -> dict:
        return {**state, **job.snapshot()}

    bar = None
    if progress:
        from tqdm import tqdm

        total = cfg.episodes if cfg.episodes is not None else None
        bar = tqdm(total=total, initial=min(counter.episodes, total or counter.episodes), unit="ep",
                   desc=f"{job.method} {cfg.env}", dynamic_ncols=True)
    while budget_left():
        start = time.perf_counter()
        episodes_before, successes_before = counter.episodes, counter.successes
        steps_before = job.env_steps()
        # collect one rollout and make one update
        model.learn(total_timesteps=job.samples_per_update, reset_num_timesteps=False, callback=counter.callback,
                    progress_bar=False, log_interval=None)
        elapsed = time.perf_counter() - start
        steps = job.env_steps() - steps_before
        state["update"] += 1
        state.update(episodes=counter.episodes, successes=counter.successes, decisions=counter.decisions)
        state["env_steps"] += steps
        state["wall_seconds"] += elapsed
        logged = dict(model.logger.name_to_value)
        finished = counter.episodes - episodes_before
        row = {
            "update": state["update"], "episodes": state["episodes"], "decisions": state["decisions"],
            "env_steps": state["env_steps"], "wall_seconds": round(state["wall_seconds"], 3),
            "time/fps": round(job.samples_per_update / elapsed, 1),
            "time/env_steps_per_s": round(steps / elapsed, 1),
            "rollout/success_rate": (counter.successes - successes_before) / finished if finished else "",
            **job.extra_row(),
            **{k: v for k, v in logged.items() if k.startswith("train/")},
        }
        if len(model.ep_info_buffer):
            row["rollout/ep_rew_mean"] = float(np.mean([e["r"] for e in model.ep_info_buffer]))
            row["rollout/ep_len_mean"] = float(np.mean([e["l"] for e in model.ep_info_buffer]))
        last = not budget_left()
        if state["update"] % cfg.eval_every == 0 or last:
            result = job.evaluate()
            row.update(result)
            state["eval_history"].append({"update": state["update"], "episodes": state["episodes"],
                                          "env_steps": state["env_steps"], **result})
            eval_log.append({**row, **result})
            if result["eval/success_rate"] > state["best_success"]:
                state["best_success"] = result["eval/success_rate"]
                save_checkpoint(run, "best", model, snapshot())
        for key in ("time/fps", "rollout/success_rate", "rollout/noop_fraction", "eval/success_rate",
                    "eval/return", "rollout/ep_rew_mean"):
            if row.get(key, "") != "":
                model.logger.record(key, row[key])
        model.logger.record("rollout/episodes", state["episodes"])
        model.logger.dump(model.num_timesteps)
        # wall_seconds counts rollouts and updates (the budget); elapsed_seconds adds evaluations and logging
        state["elapsed_seconds"] = state.get("elapsed_seconds", 0.0) + time.perf_counter() - start
        row["elapsed_seconds"] = round(state["elapsed_seconds"], 3)
        progress_log.append(row)
        if state["update"] % cfg.checkpoint_every == 0 or last:
            save_checkpoint(run, "latest", model, snapshot())
        if bar is not None:
            bar.update(finished if cfg.episodes is not None else 0)
            last_eval = state["eval_history"][-1]["eval/success_rate"] if state["eval_history"] else float("nan")
            bar.set_postfix(upd=state["update"], eval=f"{last_eval:.2f}", fps=row["time/fps"])
    if bar is not None:
        bar.close()
    summary = run_summary(cfg, job.method, state)
    write_json_atomic(run / "summary.json", summary)
    if state["eval_history"]:
        from cg_agent.plots import eval_curve_png

        eval_curve_png(run)
    return summary


def run_summary(cfg, method: str, state: dict) -> dict:
    """The ``summary.json`` of a run from its loop state (``compare`` reads it)."""
    return {
        "env": cfg.env,
        "method": method,
        "seed": cfg.seed,
        "updates": state["update"],
        "episodes": state["episodes"],
        "decisions": state["decisions"],
        "env_steps": state["env_steps"],
        "wall_seconds": round(state["wall_seconds"], 1),
        "elapsed_seconds": round(state["elapsed_seconds"], 1) if "elapsed_seconds" in state else None,
        "final_eval_success_rate": state["eval_history"][-1]["eval/success_rate"] if state["eval_history"] else None,
        "best_eval_success_rate": state["best_success"],
        "eval_episodes": cfg.eval_episodes,
    }


def load_checkpoint(run: Path, checkpoint: str, env: str) -> tuple[Any, dict]:
    """The ``DualClipPPO`` model and state of a run's checkpoint (``checkpoint``: "best" or "latest").

    Raises:
        RunDirError: a missing or corrupted checkpoint, or one from another env than ``env``.
    """
    from cg_agent.ppo import DualClipPPO

    model_path, state = load_state(run, checkpoint)
    if state.get("env") != env:
        raise RunDirError(f"checkpoint {model_path} is from env {state.get('env')!r}, the run says {env!r}")
    try:
        return DualClipPPO.load(model_path, device="cpu"), state
    except Exception as exc:  # a truncated or foreign zip: say which file
        raise RunDirError(f"cannot load {model_path}: {exc}") from None
