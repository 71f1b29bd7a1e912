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

import dataclasses
import json
from pathlib import Path

import numpy as np

from cg_agent.loop import (
    Job,
    StopSignals,
    claim_run,
    load_checkpoint,
    prepare_run,
    resume_model,
    rng_snapshot,
    run_loop,
)
from cg_agent.run_dir import RunDirError, read_config
from cg_agent.train_config import TrainConfig


def make_model(cfg: TrainConfig, env):
    """A fresh ``DualClipPPO`` with the attention policy for ``cfg`` (training and every loader build it here)."""
    from cg_agent.policy import CGAttentionPolicy
    from cg_agent.ppo import DualClipPPO

    per_env_step = cfg.ppo.discount == "env_step"
    return DualClipPPO(
        CGAttentionPolicy,
        env,
        **cfg.ppo.algorithm_kwargs(),
        env_step_discount=env.unwrapped.max_cycles if per_env_step else None,
        policy_kwargs=dataclasses.asdict(cfg.policy),  # every PolicyConfig field is a policy argument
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
    *,
    method: str = "cg_marl",
    config_cls: type[TrainConfig] = TrainConfig,
    model_factory=None,
) -> dict:
    """Train (or resume) a run.

    The whole config is validated and the env and model are built before the run directory is created and
    locked; a start that fails leaves nothing behind.

    Args:
        cfg: the run config (None when resuming: the run's saved config is used).
        run: the run directory.
        resume: continue the run in ``run`` from its latest checkpoint.
        episodes: when resuming, a new episode budget (total, not additional); None keeps the saved one.
        minutes: when resuming, a new wall-clock budget (total); None keeps the saved one.
        progress: show a progress bar.
        env: when resuming, the env the caller expects (a mismatch is an error).
        method: the method's name (``summary.json``; a resumed run must be of this method). Another method
            on the Cooperation Graph env passes its own name, config class and model factory
            (``cg_agent.method_cg.cg_method``).
        config_cls: the config class (``TrainConfig`` or a subclass; a subclass names its method in a
            ``method`` field, so that ``config.json`` says whose run it is).
        model_factory: ``f(cfg, env) -> SB3 algorithm`` (default ``make_model``: CG-MARL's policy).

    Returns:
        The run's summary (also written to ``summary.json``).

    Raises:
        RunDirError: a fresh run over an existing one, a missing/corrupted run to resume, or a checkpoint from
            another env.
        RunLockedError: another process trains in ``run``.
        ValueError: a bad config.
        TrainingInterrupted: SIGINT/SIGTERM (the checkpoint and summary are written first).
    """
    import torch
    from stable_baselines3.common.vec_env import VecMonitor

    from cg_agent.cg_vec_env import CGVecEnv
    from cg_agent.evaluation import evaluate_controller, model_controller

    with StopSignals(run) as stop:
        cfg = prepare_run(run, cfg, resume, config_cls.from_dict, episodes, minutes, env,
                          method=method if resume else None)
        torch.set_num_threads(cfg.torch_threads)
        cg = cfg.cg_config()
        venv = CGVecEnv(cg, n_envs=cfg.n_envs)
        model = (model_factory or make_model)(cfg, VecMonitor(venv))
        stop.check_before_start()

        def restore(model_path: Path, state: dict) -> None:
            resume_model(model, model_path, venv.core.sim, state)
            venv.core.graph.set_init(*_graph_init(state, model_path))

        with claim_run(run, cfg, resume, restore) as state:
            if not resume:
                venv.seed(cfg.seed)
            graph_init = [venv.core.graph.init_cluster_of.tolist(), venv.core.graph.init_target_of.tolist()]

            def evaluate() -> dict:
                summary = evaluate_controller(model_controller(model), cg, cfg.eval_episodes, graph_init=graph_init)
                return summary.metrics()

            job = Job(
                method=method,
                model=model,
                samples_per_update=cfg.n_envs * cfg.ppo.n_steps,
                env_steps=lambda: venv.core.env_steps,
                evaluate=evaluate,
                snapshot=lambda: {"graph_init": graph_init, **rng_snapshot(venv.core.sim)},
                extra_row=lambda: {"rollout/noop_fraction": venv.core.pop_noop_fraction()},
            )
            return run_loop(cfg, run, job, state, resume, progress, stop)


def _graph_init(state: dict, where: Path) -> tuple[np.ndarray, np.ndarray]:
    """The checkpoint's fixed graph init ``(cluster_of, target_of)``, as int arrays."""
    try:
        cluster_of, target_of = state["graph_init"]
        return np.asarray(cluster_of, dtype=np.int64), np.asarray(target_of, dtype=np.int64)
    except (KeyError, TypeError, ValueError) as exc:
        raise RunDirError(f"checkpoint {where} has no usable graph init: {exc}") from None


def load_run_model(run: Path, checkpoint: str = "best", *, method: str = "cg_marl",
                   config_cls: type[TrainConfig] = TrainConfig, model_factory=None):
    """Load a run's config, model and graph init (``checkpoint`` is "best" or "latest").

    The model is built from ``config.json`` by ``model_factory`` (default ``make_model``; on a two-slot env:
    the network does not depend on the slot count) and the checkpoint's weights are loaded weights-only;
    nothing is unpickled. ``method`` and ``config_cls`` as in ``train``.

    Raises:
        RunDirError: a run of another method, an invalid config, or a missing, corrupted or unsafe checkpoint.
    """
    import warnings

    from stable_baselines3.common.vec_env import VecMonitor

    from cg_agent.cg_vec_env import CGVecEnv

    data = read_config(run)
    if data.get("method", "cg_marl") != method:
        raise RunDirError(f"{run} is a {data['method']} run, not a {method} run")
    try:
        cfg = config_cls.from_dict(data)
    except ValueError as exc:
        raise RunDirError(f"{run / 'config.json'} is not a valid config: {exc}") from None
    with warnings.catch_warnings():
        # SB3 warns that the rollout buffer of this small env does not fill a minibatch: it is never trained
        warnings.filterwarnings("ignore", message=".*mini-batch size.*")
        model = (model_factory or make_model)(cfg, VecMonitor(CGVecEnv(cfg.cg_config(), n_envs=2)))
    state = load_checkpoint(run, checkpoint, cfg, model)
    graph_init = _graph_init(state, run / "checkpoints" / checkpoint)
    return cfg, model, graph_init


def summary_json(run: Path) -> dict:
    """The run's ``summary.json``."""
    return json.loads((run / "summary.json").read_text())
