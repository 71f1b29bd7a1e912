"""``CGVecEnv``: B Cooperation-Graph controllers as one SB3 ``VecEnv`` over the batched core (no subprocesses).

SB3 conventions: each slot auto-resets when its episode ends; the final observation is in
``infos[b]["terminal_observation"]``; ``infos[b]["is_success"]`` is set on the last decision; episodes never
truncate (``TimeLimit.truncated`` is always False: both benchmarks end by task rules). ``seed(s)`` makes the
next ``reset()`` seed slot ``b`` with ``s + b``, so slot ``b`` replays ``CGEnv`` reset with ``seed=s+b``. Rewards
are the env rewards summed between decisions (Time Step Degeneration, see :mod:`cg_agent.cg_core`).

``get_graph(b)`` returns slot ``b``'s graph for dashboards; ``core.graph`` exposes the batched graph, including
the human-override methods.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from cg_agent.cg_core import CGConfig, CGCore, ResolvedCGConfig
from cg_envs.core.vec_seeding import seed_for_reset
from cg_envs.vec_plumbing import SharedCoreVecEnvMixin


class CGVecEnv(SharedCoreVecEnvMixin, VecEnv):
    """SB3 ``VecEnv`` of ``n_envs`` CG controllers.

    Args:
        config: the CG configuration (env, TSD schedule, clusters, cluster-action).
        n_envs: number of slots.
    """

    def __init__(self, config: CGConfig | ResolvedCGConfig | None = None, n_envs: int = 8) -> None:
        self.core = CGCore(config if config is not None else CGConfig(), n_envs)
        self.config = self.core.config
        self.render_mode = None
        self._actions: np.ndarray | None = None
        super().__init__(n_envs, self.core.observation_space, self.core.action_space)

    @property
    def max_cycles(self) -> int:
        """The env's episode horizon in env steps: the observation's ``time`` is ``t / max_cycles``."""
        return int(self.core.sim.max_cycles)

    # ------------------------------------------------------------------------------------------- VecEnv API
    def reset(self) -> dict[str, np.ndarray]:
        """Reset every slot, using the seeds given to ``seed()`` (if any) once."""
        seed_for_reset(self.core.sim, self._seeds)
        self.core.reset()
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self.core.observe()

    def step_async(self, actions: np.ndarray) -> None:
        """Store the adjustments ``(B, 4)`` for ``step_wait``."""
        self._actions = actions

    def step_wait(self) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """Apply the stored adjustments; auto-reset slots whose episode ended."""
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        mu = np.asarray(self._actions)
        self._actions = None
        if mu.shape != (self.num_envs, 4):
            mu = mu.reshape(self.num_envs, 4) if mu.size == 4 * self.num_envs else mu
        reward, ended, success = self.core.step(mu)
        obs = self.core.observe()
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if ended.any():
            slots = np.flatnonzero(ended)
            for b in slots.tolist():  # once per finished episode, not per step
                infos[b] = {
                    "terminal_observation": {k: v[b].copy() for k, v in obs.items()},
                    "is_success": bool(success[b]),
                    "TimeLimit.truncated": False,
                }
            self.core.reset_slots(slots)
            fresh = self.core.observe(slots)  # only the new episodes' first observations
            for k in obs:
                obs[k][slots] = fresh[k]
        return obs, reward.astype(np.float32), ended.copy(), infos


    # ------------------------------------------------------------------------------------------- extras
    def get_graph(self, b: int = 0) -> dict:
        """Slot ``b``'s graph as plain lists: ``{"cluster_of": [...], "target_of": [...]}``."""
        return self.core.graph.snapshot(b)

    def action_masks(self) -> np.ndarray:
        """Valid adjustment components per slot, ``(B, K + K + T + T)`` bool (sources masked, destinations free)."""
        ac_ok, cd_ok = self.core.graph.valid_sources()
        B, K, T = self.num_envs, self.core.n_clusters, self.core.n_targets
        return np.concatenate([ac_ok, np.ones((B, K), bool), cd_ok, np.ones((B, T), bool)], axis=1)
