"""Deterministic evaluation of a CG controller on the fixed evaluation seeds shared by every method.

Episode ``k`` runs in slot ``k`` of one ``CGCore`` reset with seed ``EVAL_SEED_BASE`` (so it is the episode of
seed ``EVAL_SEED_BASE + k``); ``cg_envs.rollout.first_episodes`` steps the batch until every slot has finished once.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from cg_agent.cg_core import CGConfig, CGCore, ResolvedCGConfig
from cg_envs.rollout import EVAL_SEED_BASE, RolloutSummary, first_episodes

Controller = Callable[[dict[str, np.ndarray], CGCore], np.ndarray]


def evaluate_controller(
    act: Controller,
    cg_config: CGConfig | ResolvedCGConfig,
    episodes: int,
    seed: int = EVAL_SEED_BASE,
    graph_init=None,
) -> RolloutSummary:
    """Run ``episodes`` seeded episodes of a controller.

    Args:
        act: ``act(obs, core) -> (B, 4)`` adjustments (``obs`` is the batched observation dict).
        cg_config: the CG configuration (the same as the controller was trained on).
        episodes: number of episodes, one slot each.
        seed: episode ``k`` uses ``seed + k``.
        graph_init: optional ``(cluster_of, target_of)`` initial graph (e.g. from a checkpoint).

    Returns:
        Success, return and length (env steps) of every episode.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    core = CGCore(cg_config, episodes)
    if graph_init is not None:
        core.graph.set_init(*graph_init)
    core.reset(seed=seed)
    return first_episodes(
        lambda: core.step(np.asarray(act(core.observe(), core))), lambda: core.sim.t, core.reset_slots, episodes
    )


def model_controller(model, deterministic: bool = True) -> Controller:
    """Wrap an SB3 model as a controller (``predict`` on the batched observation)."""

    def act(obs: dict[str, np.ndarray], core: CGCore) -> np.ndarray:
        actions, _ = model.predict(obs, deterministic=deterministic)
        return actions

    return act


def scripted_controller(policy) -> Controller:
    """Wrap a scripted CG controller (``policy.act(core)``) as a controller."""
    return lambda obs, core: policy.act(core)
