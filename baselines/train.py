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
from cg_agent.loop import Job, fresh_state, open_run, resume_model, rng_snapshot, run_loop, run_summary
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


def load_baseline_run(run: Path, checkpoint: str = "best") -> tuple[BaselineConfig, ModelPolicy]:
    """A learning baseline's config and its checkpointed model as a policy (``checkpoint``: best or latest).

    Raises:
        RunDirError: not a learning baseline's run, or a missing/corrupted checkpoint.
    """
    from cg_agent.loop import load_checkpoint

    cfg = BaselineConfig.from_dict(read_config(run))
    if not cfg.learning:
        raise RunDirError(f"{run} is a {cfg.method} evaluation: it has no model")
    model, _ = load_checkpoint(run, checkpoint, cfg.env)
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
    from stable_baselines3.common.vec_env import VecMonitor

    from baselines.agent_obs import AgentDictObs
    from baselines.agent_vec_env import AgentVecEnv

    cfg, model_path, state = open_run(run, cfg, resume, BaselineConfig.from_dict, episodes, minutes, env, method)
    if not cfg.learning:
        raise ValueError(f"{run} holds a {cfg.method} evaluation: nothing to resume")
    torch.set_num_threads(cfg.torch_threads)
    venv = AgentVecEnv(cfg.env, n_envs=cfg.n_envs, **cfg.env_kwargs)
    with_state = cfg.method == "mappo"
    wrapped = VecMonitor(AgentDictObs(venv, with_state=with_state))
    if resume:
        model = resume_model(model_path, wrapped, venv.sim, state)
        venv.env_steps = state["env_steps"]
    else:
        model = make_baseline_model(cfg, wrapped)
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
    return run_loop(cfg, run, job, state, resume, progress)


def evaluate_floor(cfg: BaselineConfig, run: Path) -> dict:
    """Evaluate a floor or ceiling on the fixed evaluation seeds and write its run directory."""
    check_fresh(run)
    summary = floor_summary(cfg)
    run.mkdir(parents=True, exist_ok=True)
    write_json_atomic(run / "config.json", cfg.to_dict())
    state = fresh_state(cfg.env)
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
    from baselines.scripted_cg import RandomAdjustments, ScriptedCGAII, ScriptedCGHCT
    from cg_agent.evaluation import evaluate_controller, scripted_controller
    from cg_agent.train_config import load_config

    cg = load_config(cfg.env).cg_config()
    if cfg.method == "random_cg":
        policy = RandomAdjustments(seed=cfg.seed)
    else:
        policy = ScriptedCGAII() if cfg.env == "aii" else ScriptedCGHCT()
    return evaluate_controller(scripted_controller(policy), cg, cfg.eval_episodes)
