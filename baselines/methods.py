"""The baselines as registered methods: each object below is named by an entry point of the group
``cg_marl.methods`` in ``pyproject.toml``, which is how ``cg-agent`` finds them (``cg_agent.methods``).

Learning methods (``ippo``, ``ippo_independent``, ``mappo``) train through the shared loop; floors and ceilings
(``random``, ``random_cg``, ``scripted``, ``scripted_cg``) are evaluated once into a run directory.
"""

from __future__ import annotations

import dataclasses
from functools import partial
from pathlib import Path
from typing import Any

from baselines.config import FLOOR_METHODS, LEARNING_METHODS, BaselineConfig, baseline_config_data
from cg_agent.methods import Method
from cg_agent.run_dir import read_config

SUMMARIES = {
    "ippo": "IPPO: parameter-shared PPO on raw per-agent actions",
    "ippo_independent": "independent PPO: one policy per agent on raw actions",
    "mappo": "MAPPO: shared actor on raw actions, centralised critic on the global state",
    "random": "floor: uniform random raw actions (evaluated, not trained)",
    "random_cg": "floor: random Cooperation-Graph adjustments (evaluated, not trained)",
    "scripted": "ceiling: the env's scripted raw-action policy (evaluated, not trained)",
    "scripted_cg": "ceiling: the scripted Cooperation-Graph controller (evaluated, not trained)",
}
"""One line per baseline."""


def _train(name: str, cfg, run: Path, resume: bool = False, episodes: int | None = None,
           minutes: float | None = None, progress: bool = True, env: str | None = None) -> dict[str, Any]:
    from baselines.train import train_baseline

    return train_baseline(cfg, run, resume=resume, episodes=episodes, minutes=minutes, progress=progress, env=env,
                          method=name)


def _evaluate(run: Path, checkpoint: str, episodes: int):
    """A learning baseline's checkpoint, or a floor/ceiling's controller, on the evaluation seeds."""
    from baselines.train import floor_summary, load_baseline_run
    from cg_envs.rollout import EVAL_SEED_BASE, evaluate_raw

    cfg = BaselineConfig.from_dict(read_config(run))
    if not cfg.learning:  # nothing was trained: evaluate the floor/ceiling itself again
        return floor_summary(dataclasses.replace(cfg, eval_episodes=episodes))
    cfg, policy = load_baseline_run(run, checkpoint)
    return evaluate_raw(cfg.env, policy, episodes, seed=EVAL_SEED_BASE, **cfg.env_kwargs)


def _record_gif(run: Path, checkpoint: str, path: str, seed: int | None) -> str:
    from baselines.train import load_baseline_run
    from cg_envs.policies import make_policy
    from cg_envs.rollout import EVAL_SEED_BASE, record_gif

    cfg = BaselineConfig.from_dict(read_config(run))
    if cfg.method in ("random", "scripted"):
        policy = make_policy(cfg.env, cfg.method, seed=cfg.seed)
    elif cfg.learning:
        cfg, policy = load_baseline_run(run, checkpoint)
    else:
        raise ValueError(f"{run} is a {cfg.method} evaluation: watch it with cg-agent view --env {cfg.env} "
                         f"--controller {cfg.method.removesuffix('_cg')}")
    n = record_gif(cfg.env, policy, path, seed=EVAL_SEED_BASE if seed is None else seed, **cfg.env_kwargs)
    return f"wrote {n} frames to {path}"


def _method(name: str) -> Method:
    return Method(
        name=name,
        summary=SUMMARIES[name],
        config_data=partial(baseline_config_data, name),
        config_from_dict=BaselineConfig.from_dict,
        train=partial(_train, name),
        evaluate=_evaluate,
        record_gif=_record_gif,
        learns=name in LEARNING_METHODS,
        config_help="baselines/configs/ENV.toml",
    )


IPPO, IPPO_INDEPENDENT, MAPPO = (_method(n) for n in LEARNING_METHODS)
RANDOM, RANDOM_CG, SCRIPTED, SCRIPTED_CG = (_method(n) for n in FLOOR_METHODS)
