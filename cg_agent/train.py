"""Train CG-MARL: dual-clip PPO with the attention policy on ``CGVecEnv``, with evaluation, checkpoints and resume.

The loop itself (budgets, one ``learn`` call per update, progress rows, evaluation every ``eval_every`` updates,
atomic checkpoints, resume without lost or duplicated updates) is ``cg_agent.loop``, shared with the raw-action
baselines; this module builds the CG-MARL job: the ``CGVecEnv``, the ``DualClipPPO`` model, the evaluation of
the deterministic controller on the fixed evaluation seeds, and the extra checkpoint state.

Resume (``--resume``): the latest checkpoint restores the model (policy, optimiser, SB3 counters), the loop's
counters and evaluation history, the fixed graph init and the RNG states (torch and every env slot's
generator); episodes in flight at checkpoint time are discarded and the envs start fresh episodes from the
restored generators. The learning rate is constant (the paper's), so there is no schedule to re-align.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from cg_agent.loop import Job, load_checkpoint, open_run, resume_model, rng_snapshot, run_loop
from cg_agent.run_dir import read_config
from cg_agent.train_config import TrainConfig


def make_model(cfg: TrainConfig, env):
    """A fresh ``DualClipPPO`` with the attention policy for ``cfg``."""
    from cg_agent.policy import CGAttentionPolicy
    from cg_agent.ppo import DualClipPPO

    return DualClipPPO(
        CGAttentionPolicy,
        env,
        **cfg.ppo.algorithm_kwargs(),
        policy_kwargs=dict(width=cfg.policy.width, n_blocks=cfg.policy.n_blocks, token_ids=cfg.policy.token_ids),
        seed=cfg.seed,
        device="cpu",
        verbose=0,
    )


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
    from stable_baselines3.common.vec_env import VecMonitor

    from cg_agent.cg_vec_env import CGVecEnv
    from cg_agent.evaluation import evaluate_controller, model_controller

    cfg, model_path, state = open_run(run, cfg, resume, TrainConfig.from_dict, episodes, minutes, env,
                                      method="cg_marl" if resume else None)
    torch.set_num_threads(cfg.torch_threads)
    cg = cfg.cg_config()

    venv = CGVecEnv(cg, n_envs=cfg.n_envs)
    if resume:
        model = resume_model(model_path, VecMonitor(venv), venv.core.sim, state)
        venv.core.graph.set_init(np.asarray(state["graph_init"][0]), np.asarray(state["graph_init"][1]))
    else:
        model = make_model(cfg, VecMonitor(venv))
        venv.seed(cfg.seed)
    graph_init = [venv.core.graph.init_cluster_of.tolist(), venv.core.graph.init_target_of.tolist()]

    def evaluate() -> dict:
        summary = evaluate_controller(model_controller(model), cg, cfg.eval_episodes, graph_init=graph_init)
        return summary.metrics()

    job = Job(
        method="cg_marl",
        model=model,
        samples_per_update=cfg.n_envs * cfg.ppo.n_steps,
        env_steps=lambda: venv.core.env_steps,
        evaluate=evaluate,
        snapshot=lambda: {"graph_init": graph_init, **rng_snapshot(venv.core.sim)},
        extra_row=lambda: {"rollout/noop_fraction": venv.core.pop_noop_fraction()},
    )
    return run_loop(cfg, run, job, state, resume, progress)


def load_run_model(run: Path, checkpoint: str = "best"):
    """Load a run's config, model and graph init (``checkpoint`` is "best" or "latest")."""
    cfg = TrainConfig.from_dict(read_config(run))
    model, state = load_checkpoint(run, checkpoint, cfg.env)
    graph_init = (np.asarray(state["graph_init"][0]), np.asarray(state["graph_init"][1]))
    return cfg, model, graph_init


def summary_json(run: Path) -> dict:
    """The run's ``summary.json``."""
    return json.loads((run / "summary.json").read_text())
