"""Uniform random actions: the floor of both benchmarks."""

from __future__ import annotations

import numpy as np


class RandomPolicy:
    """Each action component uniform in [-1, 1], from the policy's own generator.

    Args:
        seed: seed of the policy's generator (independent of the env's).
    """

    def __init__(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def act(self, sim) -> np.ndarray:
        """Actions of shape ``(B, N, act_dim)``."""
        return self.rng.uniform(-1.0, 1.0, size=(sim.n_envs, sim.n_agents, sim.act_dim))
