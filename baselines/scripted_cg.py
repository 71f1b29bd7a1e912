"""Scripted Cooperation-Graph controllers: they act only through graph adjustments ``mu``.

They prove that the cluster-actions and the adjustment interface suffice to solve the tasks, and give the
learning runs a ceiling (and, with random adjustments, a floor). Every rule is vectorised over slots.

AII (``ScriptedCGAII``): every invader should be served by exactly one cluster of three. Each decision's
``cd`` half moves a cluster away from a target that has more clusters than it should (a non-invader, or an
invader served twice) to an unserved invader; the ``ac`` half moves one agent (FIFO picks which) from the
largest cluster above three to the smallest below three.

HCT (``ScriptedCGHCT``): cluster ``c < C`` should serve cargo ``c`` with at least ``weight_c`` members; the spare
clusters collect the rest. The ``ac`` half moves one agent from the cluster with the largest surplus to the one
with the largest deficit (spare clusters have no minimum); the ``cd`` half first designates cluster ``c`` to
cargo ``c`` (spares to a destination, where they are harmless), then, once a cargo is full, redesignates one
of its clusters to the cargo's destination, farthest cargo first. What limits it: one move per decision and,
with ``t_deg=25``, only five decisions after the head start, so a cargo must be sized within the 12 head-start
moves and redesignated at step 25, 50, 75 or 100, leaving the last one little time to travel.
"""

from __future__ import annotations

import numpy as np


def _first(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index of the first True along the last axis and whether there is one. Shapes ``(B,)``."""
    return mask.argmax(-1), mask.any(-1)


class RandomAdjustments:
    """Uniformly random adjustments: the floor of the CG interface.

    Args:
        seed: seed of the controller's generator.
    """

    def __init__(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def act(self, core) -> np.ndarray:
        """``(B, 4)`` random adjustments."""
        B, K, T = core.n_envs, core.n_clusters, core.n_targets
        return np.stack([self.rng.integers(0, n, B) for n in (K, K, T, T)], axis=1)


class ScriptedCGAII:
    """Five clusters of three, one per invader, through adjustments only."""

    def act(self, core) -> np.ndarray:
        """``(B, 4)`` adjustments for a :class:`~cg_agent.cg_core.CGCore` over AII."""
        graph, I = core.graph, core.sim.config.n_invaders  # noqa: E741
        B, K, T = core.n_envs, core.n_clusters, core.n_targets
        mu = np.zeros((B, 4), dtype=np.int64)
        # designations: each invader served once, everything else unserved
        served = graph.cluster_onehot().sum(1)  # (B, T)
        wanted = np.zeros(T)
        wanted[:I] = 1
        src, has_src = _first(served > wanted)
        dst, has_dst = _first(served[:, :I] == 0)
        ok = has_src & has_dst
        mu[ok, 2], mu[ok, 3] = src[ok], dst[ok]
        # membership: sizes of 3 (clusters beyond the invaders take what is left)
        counts = graph.counts()
        serving = np.zeros((B, K), dtype=bool)
        serving[:, : min(K, I)] = True
        surplus = np.where(serving, counts - 3, counts)
        deficit = np.where(serving, 3 - counts, 0)
        src, dst = surplus.argmax(1), deficit.argmax(1)
        ok = (surplus.max(1) > 0) & (deficit.max(1) > 0)
        mu[ok, 0], mu[ok, 1] = src[ok], dst[ok]
        return mu


class ScriptedCGHCT:
    """Clusters sized to the cargo weights, designated to their cargo, then to its destination."""

    def act(self, core) -> np.ndarray:
        """``(B, 4)`` adjustments for a :class:`~cg_agent.cg_core.CGCore` over HCT."""
        sim, graph = core.sim, core.graph
        C = sim.config.n_cargos
        B, K = core.n_envs, core.n_clusters
        rows = np.arange(B)
        mu = np.zeros((B, 4), dtype=np.int64)
        target_of = graph.target_of  # (B, K)
        home = np.arange(K) < C
        wanted = np.where(home, np.arange(K), C + (np.arange(K) - C) % C)  # (K,): cargo c, spares a destination
        sent = home & (target_of == C + np.arange(K) % C)  # (B, K): already redesignated to its destination
        # membership: home cluster c needs at least weight_c members; clusters already sent keep theirs
        counts = graph.counts()
        need = np.zeros((B, K), dtype=np.int64)
        need[:, :C] = sim.cargo_weight[:, : min(C, K)]
        surplus = np.where(sent, 0, counts - need)
        deficit = np.where(sent, 0, need - counts)
        src, dst = surplus.argmax(1), deficit.argmax(1)
        ok = (surplus.max(1) > 0) & (deficit.max(1) > 0)
        mu[ok, 0], mu[ok, 1] = src[ok], dst[ok]
        # designations, part 1: each cluster to its wanted target (a cd move takes the FIFO head of a target)
        head = self._fifo_heads(graph)  # (B, K)
        movable = (target_of != wanted) & ~sent & head
        k, has = _first(movable)
        mu[has, 2] = target_of[rows[has], k[has]]
        mu[has, 3] = np.broadcast_to(wanted, (B, K))[rows[has], k[has]]
        # designations, part 2: a full cargo's cluster goes to the destination, farthest cargo first
        full = sim.moving[:, : min(C, K)] | (sim.cargo_count[:, : min(C, K)] == sim.cargo_weight[:, : min(C, K)])
        waiting = full & (target_of[:, : min(C, K)] == np.arange(min(C, K))) & head[:, : min(C, K)]
        dist = np.linalg.norm(sim.dest_pos - sim.cargo_pos, axis=-1)[:, : min(C, K)]
        score = np.where(waiting, dist, -1.0)
        c = score.argmax(1)
        go = ~has & (score.max(1) >= 0)
        mu[go, 2], mu[go, 3] = c[go], C + c[go]
        return mu

    @staticmethod
    def _fifo_heads(graph) -> np.ndarray:
        """``(B, K)`` bool: the cluster is the longest-designated one at its target (so a cd move takes it)."""
        t, stamp = graph.target_of, graph.designated_at
        same = t[:, :, None] == t[:, None, :]  # (B, K, K)
        earlier = same & (stamp[:, None, :] < stamp[:, :, None])
        return ~earlier.any(2)
