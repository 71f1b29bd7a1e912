"""Train CG-MARL: dual-clip PPO with the attention policy on ``CGVecEnv``, with evaluation, checkpoints and resume.

The loop is ours and readable top to bottom: each iteration calls SB3's ``learn`` for exactly one rollout of
``n_envs x n_steps`` decisions and one update, then records one ``progress.csv`` row, evaluates every
``eval_every`` updates on the fixed evaluation seeds (deterministic policy), and checkpoints. It stops at an
update boundary once the episode or wall-clock budget is reached, so a finished run holds whole updates only.

Resume (``--resume``): the latest checkpoint restores the model (policy, optimiser, SB3 counters), our
counters (updates, episodes, env steps, wall time), the evaluation history, the fixed graph init and the RNG
states (torch and every env slot's generator); episodes in flight at checkpoint time are discarded and the
envs start fresh episodes from the restored generators. Rows logged after the checkpoint by the killed run are
dropped, so no update is counted twice or lost. The learning rate is constant (the paper's), so there is no
schedule to re-align.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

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
from cg_agent.train_config import TrainConfig


def make_model(cfg: TrainConfig, env):
    """A fresh ``DualClipPPO`` with the attention policy for ``cfg``."""
    from cg_agent.policy import CGAttentionPolicy
    from cg_agent.ppo import DualClipPPO

    p = cfg.ppo
    return DualClipPPO(
        CGAttentionPolicy,
        env,
        learning_rate=p.learning_rate,
        n_steps=p.n_steps,
        batch_size=p.batch_size,
        n_epochs=p.n_epochs,
        gamma=p.gamma,
        gae_lambda=p.gae_lambda,
        clip_range=p.clip_range,
        ent_coef=p.ent_coef,
        vf_coef=p.vf_coef,
        max_grad_norm=p.max_grad_norm,
        target_kl=p.target_kl,
        dual_clip=p.dual_clip,
        policy_kwargs=dict(width=cfg.policy.width, n_blocks=cfg.policy.n_blocks, token_ids=cfg.policy.token_ids),
        seed=cfg.seed,
        device="cpu",
        verbose=0,
    )


class _EpisodeCounter:
    """Counts finished episodes and successes from the VecEnv step results (an SB3 callback)."""

    def __init__(self) -> None:
        from stable_baselines3.common.callbacks import BaseCallback

        counter = self

        class _CB(BaseCallback):
            def _on_step(self) -> bool:
                dones = self.locals["dones"]
                if dones.any():
                    infos = self.locals["infos"]
                    idx = np.flatnonzero(dones)
                    counter.episodes += idx.size
                    counter.successes += sum(bool(infos[i].get("is_success")) for i in idx)
                counter.decisions += dones.size
                return True

        self.callback = _CB()
        self.episodes = self.successes = self.decisions = 0


def train(
    cfg: TrainConfig | None,
    run: Path,
    resume: bool = False,
    episodes: int | None = None,
    minutes: float | None = None,
    progress: bool = True,
    env: str | None = None,
) -> dict:
    """Train (or resume) a run.

    Args:
        cfg: the run config (None when resuming: the run's saved config is used).
        run: the run directory.
        resume: continue the run in ``run`` from its latest checkpoint.
        episodes: when resuming, a new episode budget (total, not additional); None keeps the saved one.
        minutes: when resuming, a new wall-clock budget (total); None keeps the saved one.
        progress: show a progress bar.
        env: when resuming, the env the caller expects (a mismatch is an error).

    Returns:
        The run's summary (also written to ``summary.json``).

    Raises:
        RunDirError: a fresh run over an existing one, or a missing/corrupted run to resume.
        ValueError: a bad config or a checkpoint from another env.
    """
    import torch
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecMonitor

    from cg_agent.cg_vec_env import CGVecEnv
    from cg_agent.evaluation import evaluate_controller, model_controller

    state: dict = {}
    if resume:
        saved = TrainConfig.from_dict(read_config(run))
        expected = env if env is not None else (cfg.env if cfg is not None else saved.env)
        if expected != saved.env:
            raise RunDirError(f"{run} is a run on {saved.env!r}, not {expected!r}")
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
    if cfg.episodes is None and cfg.minutes is None:
        raise ValueError("give a budget: --episodes N or --minutes M")
    run.mkdir(parents=True, exist_ok=True)
    write_json_atomic(run / "config.json", cfg.to_dict())
    torch.set_num_threads(cfg.torch_threads)
    cg = cfg.cg_config()

    venv = CGVecEnv(cg, n_envs=cfg.n_envs)
    env = VecMonitor(venv)
    if resume:
        from cg_agent.ppo import DualClipPPO

        model = DualClipPPO.load(model_path, env=env, device="cpu")
        venv.core.graph.set_init(np.asarray(state["graph_init"][0]), np.asarray(state["graph_init"][1]))
        venv.core.sim.rngs = [np.random.Generator(np.random.PCG64()) for _ in range(cfg.n_envs)]
        for rng, s in zip(venv.core.sim.rngs, state["env_rng"], strict=True):
            rng.bit_generator.state = s
        torch.set_rng_state(torch.tensor(state["torch_rng"], dtype=torch.uint8))
        model._last_obs = None  # start fresh episodes from the restored generators
    else:
        model = make_model(cfg, env)
        venv.seed(cfg.seed)
        state = {
            "env": cfg.env, "update": 0, "episodes": 0, "successes": 0, "decisions": 0, "env_steps": 0,
            "wall_seconds": 0.0, "best_success": -1.0, "eval_history": [],
        }
    graph_init = [venv.core.graph.init_cluster_of.tolist(), venv.core.graph.init_target_of.tolist()]
    model.set_logger(configure(str(run / "tb"), ["tensorboard"]))
    keep = state["update"] if resume else None
    progress_log = CSVLog(run / "progress.csv", PROGRESS_COLUMNS, keep_through_update=keep)
    eval_log = CSVLog(run / "eval.csv", EVAL_COLUMNS, keep_through_update=keep)
    counter = _EpisodeCounter()
    counter.episodes, counter.successes, counter.decisions = state["episodes"], state["successes"], state["decisions"]

    def budget_left() -> bool:
        if cfg.episodes is not None and counter.episodes >= cfg.episodes:
            return False
        return cfg.minutes is None or state["wall_seconds"] < 60.0 * cfg.minutes

    def snapshot() -> dict:
        return {
            **state,
            "graph_init": graph_init,
            "env_rng": [rng.bit_generator.state for rng in venv.core.sim.rngs],
            "torch_rng": torch.get_rng_state().tolist(),
        }

    def evaluate() -> dict:
        summary = evaluate_controller(model_controller(model), cg, cfg.eval_episodes, graph_init=graph_init)
        row = {
            "eval/success_rate": float(summary.success.mean()),
            "eval/return": float(summary.returns.mean()),
            "eval/ep_length": float(summary.lengths.mean()),
        }
        return row

    bar = None
    if progress:
        from tqdm import tqdm

        total = cfg.episodes if cfg.episodes is not None else None
        bar = tqdm(total=total, initial=min(counter.episodes, total or counter.episodes), unit="ep",
                   desc=f"cg-marl {cfg.env}", dynamic_ncols=True)
    rollout = cfg.n_envs * cfg.ppo.n_steps
    while budget_left():
        start = time.perf_counter()
        episodes_before, successes_before = counter.episodes, counter.successes
        steps_before = venv.core.env_steps
        # collect rollouts + update (exactly one of each)
        model.learn(total_timesteps=rollout, reset_num_timesteps=False, callback=counter.callback,
                    progress_bar=False, log_interval=None)
        elapsed = time.perf_counter() - start
        state["update"] += 1
        state.update(episodes=counter.episodes, successes=counter.successes, decisions=counter.decisions)
        state["env_steps"] += venv.core.env_steps - steps_before
        state["wall_seconds"] += elapsed
        logged = dict(model.logger.name_to_value)
        finished = counter.episodes - episodes_before
        row = {
            "update": state["update"], "episodes": state["episodes"], "decisions": state["decisions"],
            "env_steps": state["env_steps"], "wall_seconds": round(state["wall_seconds"], 3),
            "time/fps": round(rollout / elapsed, 1),
            "time/env_steps_per_s": round((venv.core.env_steps - steps_before) / elapsed, 1),
            "rollout/success_rate": (counter.successes - successes_before) / finished if finished else "",
            "rollout/noop_fraction": venv.core.pop_noop_fraction(),
            **{k: v for k, v in logged.items() if k.startswith("train/")},
        }
        if len(model.ep_info_buffer):
            row["rollout/ep_rew_mean"] = float(np.mean([e["r"] for e in model.ep_info_buffer]))
            row["rollout/ep_len_mean"] = float(np.mean([e["l"] for e in model.ep_info_buffer]))
        last = not budget_left()
        if state["update"] % cfg.eval_every == 0 or last:
            result = evaluate()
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
    summary = {
        "env": cfg.env,
        "method": "cg_marl",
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
    write_json_atomic(run / "summary.json", summary)
    if state["eval_history"]:
        from cg_agent.plots import eval_curve_png

        eval_curve_png(run)
    return summary


def load_run_model(run: Path, checkpoint: str = "best"):
    """Load a run's config, model and graph init (``checkpoint`` is "best" or "latest")."""
    from cg_agent.ppo import DualClipPPO

    cfg = TrainConfig.from_dict(read_config(run))
    model_path, state = load_state(run, checkpoint)
    if state.get("env") != cfg.env:
        raise RunDirError(f"checkpoint {model_path} is from env {state.get('env')!r}, the run says {cfg.env!r}")
    try:
        model = DualClipPPO.load(model_path, device="cpu")
    except Exception as exc:  # a truncated or foreign zip: say which file
        raise RunDirError(f"cannot load {model_path}: {exc}") from None
    graph_init = (np.asarray(state["graph_init"][0]), np.asarray(state["graph_init"][1]))
    return cfg, model, graph_init


def summary_json(run: Path) -> dict:
    """The run's ``summary.json``."""
    return json.loads((run / "summary.json").read_text())
