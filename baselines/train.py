"""Run a baseline: PPO on raw per-agent actions (``ippo``, ``ippo_independent``, ``mappo``), or evaluate a floor
or ceiling (``random``, ``random_cg``, ``scripted``, ``scripted_cg``), into the run directory CG-MARL uses.

Learning methods train through the loop CG-MARL trains through (``cg_agent.loop``): the same budgets
(``--episodes``, ``--minutes`` of rollouts and updates), ``progress.csv``/``eval.csv`` columns, evaluation
schedule, TensorBoard, atomic checkpoints and ``--resume``. Their training env is ``AgentVecEnv`` (one slot per
agent, destroyed HCT workers masked) under ``AgentDictObs``; the model is ``DualClipPPO`` with
``dual_clip=None`` (SB3's PPO loss, bit for bit) and ``AgentMLPPolicy``. Evaluation runs the deterministic
policy on the fixed evaluation seeds every method shares (episode ``k`` has seed ``EVAL_SEED_BASE + k``).

Counting: an episode is one env's episode (its N slots end together); ``env_steps`` counts env steps (one
moves all N agents), the unit CG-MARL's ``env_steps`` counts too; ``decisions`` counts agent-steps (samples).

Floors and ceilings do not learn: their run directory holds ``config.json``, a one-row ``eval.csv`` (update 0,
0 env steps), ``summary.json`` (method, 0 env steps and 0 minutes) and no checkpoint, so ``compare`` puts them
in the same table. ``random`` and ``random_cg`` draw from the run seed; the scripted controllers are
deterministic. The CG floors/ceilings act through the CG-MARL config of the env (``cg_agent/configs``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from baselines.config import BaselineConfig
from cg_agent.loop import (
    Job,
    StopSignals,
    claim_run,
    load_checkpoint,
    prepare_run,
    resume_model,
    rng_snapshot,
    run_loop,
    run_summary,
)
from cg_agent.run_dir import EVAL_COLUMNS, CSVLog, RunDirError, check_fresh, read_config, write_json_atomic
from cg_envs.rollout import EVAL_SEED_BASE, RolloutSummary


def policy_kwargs(cfg: BaselineConfig) -> dict:
    """``AgentMLPPolicy`` arguments of a learning method."""
    return dict(hidden=list(cfg.net.hidden), log_std_init=cfg.net.log_std_init,
                banked=cfg.method == "ippo_independent", critic="state" if cfg.method == "mappo" else "obs")


def make_baseline_model(cfg: BaselineConfig, env):
    """A fresh ``DualClipPPO`` with ``AgentMLPPolicy`` for a learning method."""
    from baselines.agent_policy import AgentMLPPolicy
    from cg_agent.ppo import DualClipPPO

    return DualClipPPO(AgentMLPPolicy, env, **cfg.ppo.algorithm_kwargs(), policy_kwargs=policy_kwargs(cfg),
                       seed=cfg.seed, device="cpu", verbose=0)


class ModelPolicy:
    """A trained raw-action model as a batched-core policy: ``act(sim) -> (B, N, act_dim)`` (deterministic).

    Rows of destroyed agents are whatever the model gives: the core ignores them (``BatchedSim.step``).

    Args:
        model: an SB3 model whose policy takes ``AgentDictObs`` dicts.
        with_state: the policy needs the ``state`` key (MAPPO).
    """

    def __init__(self, model, with_state: bool) -> None:
        self.model, self.with_state = model, bool(with_state)

    def act(self, sim) -> np.ndarray:
        from baselines.agent_obs import agent_obs_dict

        obs = agent_obs_dict(sim.observations(), sim.state() if self.with_state else None, sim.n_agents)
        actions, _ = self.model.predict(obs, deterministic=True)
        return np.asarray(actions, dtype=np.float32).reshape(sim.n_envs, sim.n_agents, sim.act_dim)


def evaluate_agents(model, env: str, episodes: int, with_state: bool, seed: int = EVAL_SEED_BASE,
                    **env_kwargs) -> RolloutSummary:
    """Deterministic evaluation of a raw-action model: episode ``k`` in slot ``k`` of one core, seed ``seed + k``.

    Args:
        model: an SB3 model whose policy takes ``AgentDictObs`` dicts.
        env: benchmark name.
        episodes: number of episodes.
        with_state: the policy needs the ``state`` key (MAPPO).
        seed: episode ``k`` uses ``seed + k``.
        **env_kwargs: config fields of the env.
    """
    from cg_envs.rollout import evaluate_raw

    return evaluate_raw(env, ModelPolicy(model, with_state), episodes, seed=seed, **env_kwargs)


def _training_env(cfg: BaselineConfig, n_envs: int):
    """The training VecEnv of a learning method, as its model sees it, and the ``AgentVecEnv`` under it."""
    from stable_baselines3.common.vec_env import VecMonitor

    from baselines.agent_obs import AgentDictObs
    from baselines.agent_vec_env import AgentVecEnv

    venv = AgentVecEnv(cfg.env, n_envs=n_envs, **cfg.env_kwargs)
    return VecMonitor(AgentDictObs(venv, with_state=cfg.method == "mappo")), venv


def load_baseline_run(run: Path, checkpoint: str = "best") -> tuple[BaselineConfig, ModelPolicy]:
    """A learning baseline's config and its checkpointed model as a policy (``checkpoint``: best or latest).

    The model is built from ``config.json`` by ``make_baseline_model`` (on a one-env VecEnv: the network does
    not depend on the env count) and the weights are loaded weights-only; nothing is unpickled.

    Raises:
        RunDirError: not a learning baseline's run, an invalid config, or a missing, corrupted or unsafe
            checkpoint.
    """
    import warnings

    data = read_config(run)
    if "method" not in data:
        raise RunDirError(f"{run} is a CG-MARL run, not a baseline run")
    try:
        cfg = BaselineConfig.from_dict(data)
    except ValueError as exc:
        raise RunDirError(f"{run / 'config.json'} is not a valid config: {exc}") from None
    if not cfg.learning:
        raise RunDirError(f"{run} is a {cfg.method} evaluation: it has no model")
    with warnings.catch_warnings():
        # SB3 warns that the rollout buffer of this small env does not fill a minibatch: it is never trained
        warnings.filterwarnings("ignore", message=".*mini-batch size.*")
        model = make_baseline_model(cfg, _training_env(cfg, 1)[0])
    load_checkpoint(run, checkpoint, cfg, model)
    return cfg, ModelPolicy(model, with_state=cfg.method == "mappo")


def train_baseline(
    cfg: BaselineConfig | None,
    run: Path,
    resume: bool = False,
    episodes: int | None = None,
    minutes: float | None = None,
    progress: bool = True,
    env: str | None = None,
    method: str | None = None,
) -> dict:
    """Train (or resume) a learning baseline, or evaluate a floor/ceiling, in ``run``.

    Args:
        cfg: the run config (None when resuming: the run's saved config is used).
        run: the run directory.
        resume: continue the run in ``run`` from its latest checkpoint.
        episodes: when resuming, a new episode budget (total); None keeps the saved one.
        minutes: when resuming, a new wall-clock budget (total); None keeps the saved one.
        progress: show a progress bar.
        env: when resuming, the env the caller expects (a mismatch is an error).
        method: when resuming, the method the caller expects (a mismatch is an error).

    Returns:
        The run's summary (also written to ``summary.json``).

    Raises:
        RunDirError: a fresh run over an existing one, a missing/corrupted run to resume, or a run of another
            env or method.
        ValueError: a bad config, a floor with ``resume``, or a checkpoint from another env.
    """
    if cfg is not None and not cfg.learning:
        if resume:
            raise ValueError(f"{cfg.method} does not learn: nothing to resume")
        return evaluate_floor(cfg, run)
    import torch

    with StopSignals(run) as stop:
        cfg = prepare_run(run, cfg, resume, BaselineConfig.from_dict, episodes, minutes, env, method)
        if not cfg.learning:
            raise ValueError(f"{run} holds a {cfg.method} evaluation: nothing to resume")
        torch.set_num_threads(cfg.torch_threads)
        wrapped, venv = _training_env(cfg, cfg.n_envs)
        with_state = cfg.method == "mappo"
        model = make_baseline_model(cfg, wrapped)
        stop.check_before_start()

        def restore(model_path: Path, state: dict) -> None:
            resume_model(model, model_path, venv.sim, state)
            venv.env_steps = state["env_steps"]

        with claim_run(run, cfg, resume, restore) as state:
            if not resume:
                venv.seed(cfg.seed)

            def evaluate() -> dict:
                return evaluate_agents(model, cfg.env, cfg.eval_episodes, with_state, **cfg.env_kwargs).metrics()

            job = Job(
                method=cfg.method,
                model=model,
                samples_per_update=venv.num_envs * cfg.ppo.n_steps,
                env_steps=lambda: venv.env_steps,
                evaluate=evaluate,
                snapshot=lambda: rng_snapshot(venv.sim),
                slots_per_episode=venv.n_agents,
            )
            return run_loop(cfg, run, job, state, resume, progress, stop)


def evaluate_floor(cfg: BaselineConfig, run: Path) -> dict:
    """Evaluate a floor or ceiling on the fixed evaluation seeds and write its run directory (locked while written)."""
    check_fresh(run)
    summary = floor_summary(cfg)
    with claim_run(run, cfg, resume=False) as state:
        row = {"update": 0, "episodes": 0, "env_steps": 0, "wall_seconds": 0.0, **summary.metrics()}
        CSVLog(run / "eval.csv", EVAL_COLUMNS).append(row)
        state["eval_history"].append(row)
        state["best_success"] = row["eval/success_rate"]
        out = run_summary(cfg, cfg.method, state)
        write_json_atomic(run / "summary.json", out)
    return out


def floor_summary(cfg: BaselineConfig) -> RolloutSummary:
    """Outcomes of a floor/ceiling on ``cfg.eval_episodes`` evaluation episodes."""
    if cfg.method in ("random", "scripted"):
        from cg_envs.policies import make_policy
        from cg_envs.rollout import evaluate_raw

        policy = make_policy(cfg.env, cfg.method, seed=cfg.seed)
        return evaluate_raw(cfg.env, policy, cfg.eval_episodes, seed=EVAL_SEED_BASE, **cfg.env_kwargs)
    from cg_agent.env_specs import cg_spec
    from cg_agent.evaluation import evaluate_controller, scripted_controller
    from cg_agent.scripted_cg import RandomAdjustments
    from cg_agent.train_config import load_config

    cg = load_config(cfg.env).cg_config()
    policy = RandomAdjustments(seed=cfg.seed) if cfg.method == "random_cg" else cg_spec(cfg.env).scripted()
    return evaluate_controller(scripted_controller(policy), cg, cfg.eval_episodes)
