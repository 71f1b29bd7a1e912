"""Scripted HCT controller: groups sized to the cargo weights, then carry each cargo home.

At the start of each episode cargos are served in index order, each taking its ``weight`` nearest workers
not yet taken; the ``N - W`` spare workers stay still. A free worker steers straight at its cargo; an
attached worker pulls its cargo straight at the cargo's destination. Cargos sit on a circle around the
workers' start grid, so a worker's straight path to its cargo does not pass another cargo.
"""

from __future__ import annotations

import numpy as np

from cg_envs.core.kinematics import unit


def weight_groups(dist: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Give every cargo its ``weight`` nearest untaken workers, cargos in index order.

    Args:
        dist: worker-cargo distances, shape ``(B, N, C)``.
        weights: cargo weights, shape ``(B, C)`` int, with ``weights.sum(1) <= N``.

    Returns:
        Cargo of every worker, ``-1`` for spare workers, shape ``(B, N)`` int64.
    """
    B, N, C = dist.shape
    group = np.full((B, N), -1, dtype=np.int64)
    for c in range(C):  # a loop over the cargo entity type, vectorised over slots and workers
        d = np.where(group >= 0, np.inf, dist[:, :, c])
        rank = np.argsort(np.argsort(d, axis=1, kind="stable"), axis=1, kind="stable")
        group[rank < weights[:, c : c + 1]] = c
    return group


class ScriptedHCT:
    """Weight-sized groups carry each cargo straight to its destination."""

    def __init__(self) -> None:
        self.group: np.ndarray | None = None

    def act(self, sim) -> np.ndarray:
        """Actions of shape ``(B, N, d)`` for an :class:`~cg_envs.core.hct_sim.HCTSim`."""
        fresh = sim.t == 0
        if self.group is None or self.group.shape[0] != sim.n_envs:
            self.group = np.full((sim.n_envs, sim.n_agents), -1, dtype=np.int64)
            fresh = np.ones(sim.n_envs, dtype=bool)
        if fresh.any():
            diff = sim.worker_pos[fresh][:, :, None, :] - sim.cargo_pos[fresh][:, None, :, :]
            self.group[fresh] = weight_groups(np.sqrt((diff**2).sum(-1)), sim.cargo_weight[fresh])
        rows = np.arange(sim.n_envs)[:, None]
        attached = sim.attached  # the sim's own rule (destroyed workers stay attached to their cargo)
        cargo = np.where(attached, sim.attached_to, np.maximum(self.group, 0))
        to_cargo = sim.cargo_pos[rows, cargo] - sim.worker_pos
        to_dest = sim.dest_pos[rows, cargo] - sim.cargo_pos[rows, cargo]
        u = unit(np.where(attached[..., None], to_dest, to_cargo))
        u[(self.group < 0) & ~attached] = 0.0
        return u
