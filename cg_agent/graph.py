"""The Cooperation Graph of CG-MARL, batched over ``B`` environment slots.

The graph has three layers: ``N`` agents -> ``K`` clusters (the agent-cluster graph, ACG) -> ``T`` targets
(the cluster-designation graph, CDG). It is stored as two integer arrays per slot::

    cluster_of[b, i]  (B, N)   the cluster of agent i
    target_of[b, k]   (B, K)   the target cluster k is designated to

so by construction every agent is in exactly one cluster and every cluster is designated to exactly one
target. Clusters may be empty; targets may have no cluster.

Adjustment action ``mu = [ac_src, ac_dst, cd_src, cd_dst]`` (one row per slot, paper order):

* ACG half: if ``ac_src != ac_dst`` and cluster ``ac_src`` has a member, its longest-resident member
  moves to cluster ``ac_dst``; otherwise the half is a no-op.
* CDG half: if ``cd_src != cd_dst`` and some cluster is designated to target ``cd_src``, the cluster
  designated to it longest ago is redesignated to target ``cd_dst``; otherwise the half is a no-op.

Both halves of one row are applied in the same call and are independent of each other.

Retired agents. An agent destroyed by its env (an HCT worker whose cargo was delivered) leaves the graph for
the rest of the episode with :meth:`retire_agents`: it is no longer a member of any cluster (not counted by
:meth:`counts`, zero row in :meth:`agent_onehot`, never taken by a move, refused by :meth:`assign_agent`).
``cluster_of`` keeps its last cluster, for drawing. :meth:`reset` brings every agent back.

FIFO and stamps. "Longest-resident" is decided by stamps, not by queues: ``joined_at[b, i]`` is when agent
``i`` joined its current cluster and ``designated_at[b, k]`` is when cluster ``k`` was designated to its
current target. The mover is the member with the smallest stamp (an argmin over a masked stamp array).
Stamps come from a per-slot monotonic clock ``clock[b]``. After a reset the stamps follow index order,
``joined_at = arange(N)`` and ``designated_at = arange(K)``, and the clock starts at ``max(N, K)``; that
is the tie-break for the initial graph: among agents that start in the same cluster, the lowest agent
index leaves first (likewise the lowest cluster index among clusters on the same target). Every call to
:meth:`CooperationGraph.apply` reads one stamp ``clock[b]`` per slot, gives it to whatever moved in that
slot (the agent and/or the cluster; they live in different stamp arrays) and then advances the clock by
one, whether or not anything moved. Each human override reads and advances the clock of its slot in the
same way. So stamps are unique within ``joined_at[b]`` and within ``designated_at[b]``, FIFO never sees
a tie, and a slot's stamps depend only on that slot's own history (a batch of ``B`` slots behaves exactly
like ``B`` independent graphs with one slot each).

Initial graph. The graph restored by :meth:`CooperationGraph.reset` is fixed per run and set with
:meth:`CooperationGraph.set_init`, typically from :meth:`CooperationGraph.entropy_init` (the paper's
highest-occupancy-entropy draw of 20). Until then it is round-robin: agent ``i`` in cluster ``i % K``,
cluster ``k`` on target ``k % T``.

The live arrays are exposed as read-only views; change the graph only through :meth:`apply`, :meth:`reset`
and the human overrides :meth:`assign_agent` / :meth:`designate_cluster`, which keep the stamps right.
"""

from __future__ import annotations

import operator
from typing import Any

import numpy as np

from cg_envs.core.checks import check_int

__all__ = ["CooperationGraph"]

_NEVER = np.iinfo(np.int64).max  # masked-out stamp: larger than any real stamp, so argmin skips it
_MU_COLUMNS = ("ac_src", "ac_dst", "cd_src", "cd_dst")


def _check_count(name: str, value: object) -> int:
    """Return ``value`` as a Python int >= 1, or raise ``ValueError`` naming ``name``."""
    return check_int(name, value, 1)


def _check_index(name: str, value: Any, upper: int) -> int:
    """Return ``value`` as a Python int in ``[0, upper)``, or raise ``ValueError`` naming ``name``."""
    if isinstance(value, bool):
        raise ValueError(f"{name} must be an integer in [0, {upper}), got {value!r}")
    try:
        index = operator.index(value)
    except TypeError:
        raise ValueError(f"{name} must be an integer in [0, {upper}), got {value!r}") from None
    if not 0 <= index < upper:
        raise ValueError(f"{name} must be in [0, {upper}), got {index}")
    return index


def _check_int_array(name: str, value: object, shape: tuple[int, ...], upper: int) -> np.ndarray:
    """Return ``value`` as an int64 array of ``shape`` with entries in ``[0, upper)``, or raise ValueError."""
    arr = np.asarray(value)
    if arr.dtype.kind not in "iu":
        raise ValueError(f"{name} must be an integer array, got dtype {arr.dtype}")
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    bad = np.flatnonzero((arr < 0) | (arr >= upper))
    if bad.size:
        raise ValueError(
            f"{name}[{bad[0]}] = {arr.flat[bad[0]]} is out of range; allowed 0 <= value < {upper}"
        )
    return arr.astype(np.int64)


def _read_only(arr: np.ndarray) -> np.ndarray:
    """A read-only view of ``arr`` (made on each access so copies and pickles never go stale)."""
    view = arr.view()
    view.flags.writeable = False
    return view


class CooperationGraph:
    """Three layers: agents -> clusters (ACG) -> targets (CDG), batched over B envs.

    Args:
        n_envs: number of environment slots ``B``.
        n_agents: agents ``N`` per slot.
        n_clusters: clusters ``K`` per slot.
        n_targets: targets ``T`` per slot.

    Raises:
        ValueError: if any size is not an integer >= 1 (the message names the argument).

    Attributes:
        n_envs, n_agents, n_clusters, n_targets: the sizes ``B, N, K, T`` (ints).
        cluster_of: ``(B, N)`` int64, read-only view: cluster of each agent.
        target_of: ``(B, K)`` int64, read-only view: target each cluster is designated to.
        joined_at: ``(B, N)`` int64, read-only view: stamp of when each agent joined its cluster.
        designated_at: ``(B, K)`` int64, read-only view: stamp of when each cluster got its target.
        clock: ``(B,)`` int64, read-only view: the next stamp of each slot.
        active: ``(B, N)`` bool, read-only view: the agent is a member of the graph (not retired).
        init_cluster_of: ``(N,)`` int64, read-only: the initial agent -> cluster graph.
        init_target_of: ``(K,)`` int64, read-only: the initial cluster -> target graph.
    """

    def __init__(self, n_envs: int, n_agents: int, n_clusters: int, n_targets: int) -> None:
        self.n_envs = _check_count("n_envs", n_envs)
        self.n_agents = _check_count("n_agents", n_agents)
        self.n_clusters = _check_count("n_clusters", n_clusters)
        self.n_targets = _check_count("n_targets", n_targets)
        B, N, K, T = self.n_envs, self.n_agents, self.n_clusters, self.n_targets

        self._init_cluster_of = np.arange(N, dtype=np.int64) % K
        self._init_target_of = np.arange(K, dtype=np.int64) % T
        self._cluster_of = np.empty((B, N), dtype=np.int64)
        self._target_of = np.empty((B, K), dtype=np.int64)
        self._joined_at = np.empty((B, N), dtype=np.int64)
        self._designated_at = np.empty((B, K), dtype=np.int64)
        self._clock = np.empty(B, dtype=np.int64)
        self._active = np.ones((B, N), dtype=bool)
        self._rows = np.arange(B)
        self._mu_upper = np.array([K, K, T, T], dtype=np.int64)
        self.reset()

    # ------------------------------------------------------------------ read-only state

    @property
    def cluster_of(self) -> np.ndarray:
        """``(B, N)`` int64: cluster of each agent (read-only view)."""
        return _read_only(self._cluster_of)

    @property
    def target_of(self) -> np.ndarray:
        """``(B, K)`` int64: target each cluster is designated to (read-only view)."""
        return _read_only(self._target_of)

    @property
    def joined_at(self) -> np.ndarray:
        """``(B, N)`` int64: stamp of when each agent joined its current cluster (read-only view)."""
        return _read_only(self._joined_at)

    @property
    def designated_at(self) -> np.ndarray:
        """``(B, K)`` int64: stamp of when each cluster was designated to its target (read-only view)."""
        return _read_only(self._designated_at)

    @property
    def clock(self) -> np.ndarray:
        """``(B,)`` int64: the stamp the next change in each slot will get (read-only view)."""
        return _read_only(self._clock)

    @property
    def active(self) -> np.ndarray:
        """``(B, N)`` bool: the agent is a member of the graph (False once retired; read-only view)."""
        return _read_only(self._active)

    @property
    def init_cluster_of(self) -> np.ndarray:
        """``(N,)`` int64: the initial agent -> cluster graph restored at every reset (read-only)."""
        return _read_only(self._init_cluster_of)

    @property
    def init_target_of(self) -> np.ndarray:
        """``(K,)`` int64: the initial cluster -> target graph restored at every reset (read-only)."""
        return _read_only(self._init_target_of)

    # ------------------------------------------------------------------ initial graph

    def set_init(self, cluster_of: np.ndarray, target_of: np.ndarray) -> None:
        """Set the fixed initial graph; it takes effect at the next :meth:`reset`.

        Args:
            cluster_of: ``(N,)`` integers in ``[0, K)``: initial cluster of each agent.
            target_of: ``(K,)`` integers in ``[0, T)``: initial target of each cluster.

        Raises:
            ValueError: on a non-integer dtype, a wrong shape or an out-of-range entry (nothing is changed).
        """
        new_cluster_of = _check_int_array("cluster_of", cluster_of, (self.n_agents,), self.n_clusters)
        new_target_of = _check_int_array("target_of", target_of, (self.n_clusters,), self.n_targets)
        self._init_cluster_of = new_cluster_of.copy()
        self._init_target_of = new_target_of.copy()

    @staticmethod
    def entropy_init(
        rng: np.random.Generator, n_agents: int, n_clusters: int, n_targets: int, n_draws: int = 20
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Draw ``n_draws`` random graphs and keep the one with the highest cluster-occupancy entropy.

        Each draw puts every agent in a uniformly random cluster and designates every cluster to a
        uniformly random target (all agent draws come first, as one ``(n_draws, N)`` array, then all target
        draws as one ``(n_draws, K)`` array). The score is ``H = -sum_k p(k) log p(k)`` with
        ``p(k) = |A_k| / N`` (natural log, ``0 log 0 = 0``); only the agent -> cluster half is scored.
        Ties go to the first drawn: the entropy is summed over sorted occupancies, so draws whose
        occupancies are permutations of each other get bit-identical scores.

        Args:
            rng: the generator all draws come from.
            n_agents: agents ``N``.
            n_clusters: clusters ``K``.
            n_targets: targets ``T``.
            n_draws: how many graphs to draw (the paper: 20).

        Returns:
            ``(cluster_of, target_of, entropies)``: the chosen graph, shapes ``(N,)`` and ``(K,)`` int64,
            and the entropy of every draw, ``(n_draws,)`` float64.

        Raises:
            ValueError: if any size is not an integer >= 1.
        """
        N = _check_count("n_agents", n_agents)
        K = _check_count("n_clusters", n_clusters)
        T = _check_count("n_targets", n_targets)
        D = _check_count("n_draws", n_draws)
        clusters = rng.integers(0, K, size=(D, N), dtype=np.int64)
        targets = rng.integers(0, T, size=(D, K), dtype=np.int64)
        occupancy = np.sort((clusters[:, :, None] == np.arange(K)).sum(axis=1), axis=1)  # (D, K)
        p = occupancy / N
        plogp = np.where(p > 0, p * np.log(np.where(p > 0, p, 1.0)), 0.0)
        entropies = -plogp.sum(axis=1)
        best = int(np.argmax(entropies))  # argmax returns the first maximum
        return clusters[best].copy(), targets[best].copy(), entropies

    def reset(self, slots: np.ndarray | None = None) -> None:
        """Restore the initial graph and the initial stamps in some slots.

        Args:
            slots: which slots to reset: ``None`` (all), a ``(B,)`` bool mask, or integer slot indices.

        Raises:
            ValueError: on a bad mask shape, a non-integer index or an index out of ``[0, B)``.
        """
        if slots is None:
            index: np.ndarray | slice = slice(None)
        else:
            arr = np.asarray(slots)
            if arr.dtype == bool:
                if arr.shape != (self.n_envs,):
                    raise ValueError(f"a bool slots mask must have shape ({self.n_envs},), got {arr.shape}")
                index = np.flatnonzero(arr)
            elif arr.dtype.kind in "iu":
                index = arr.reshape(-1).astype(np.int64)
                bad = (index < 0) | (index >= self.n_envs)
                if bad.any():
                    raise ValueError(
                        f"slot {index[bad][0]} is out of range; allowed 0 <= slot < {self.n_envs}"
                    )
            else:
                raise ValueError(f"slots must be None, a bool mask or integer indices, got dtype {arr.dtype}")
        self._cluster_of[index] = self._init_cluster_of
        self._target_of[index] = self._init_target_of
        self._joined_at[index] = np.arange(self.n_agents)
        self._designated_at[index] = np.arange(self.n_clusters)
        self._clock[index] = max(self.n_agents, self.n_clusters)
        self._active[index] = True

    def retire_agents(self, retired: np.ndarray) -> None:
        """Take agents out of the graph for the rest of their episode (destroyed by the env).

        Args:
            retired: ``(B, N)`` bool, True for every agent to retire (already retired ones may be included).

        Raises:
            ValueError: on a wrong shape or dtype (nothing is changed).
        """
        arr = np.asarray(retired)
        if arr.dtype != bool or arr.shape != (self.n_envs, self.n_agents):
            raise ValueError(
                f"retired must be a bool array of shape ({self.n_envs}, {self.n_agents}), "
                f"got {arr.dtype} {arr.shape}"
            )
        self._active &= ~arr

    # ------------------------------------------------------------------ adjustment action

    def _check_mu(self, mu: np.ndarray) -> np.ndarray:
        """Validate a ``(B, 4)`` integer adjustment action; raise ``ValueError`` saying what is wrong."""
        arr = np.asarray(mu)
        if arr.dtype.kind not in "iu":
            raise ValueError(f"mu must be an integer array, got dtype {arr.dtype}")
        if arr.shape != (self.n_envs, 4):
            raise ValueError(
                f"mu must have shape ({self.n_envs}, 4) = (n_envs, [ac_src, ac_dst, cd_src, cd_dst]), "
                f"got {arr.shape}"
            )
        bad = (arr < 0) | (arr >= self._mu_upper)
        if bad.any():
            env, col = np.argwhere(bad)[0]
            name = _MU_COLUMNS[col]
            bound, what = (self.n_clusters, "n_clusters") if col < 2 else (self.n_targets, "n_targets")
            raise ValueError(
                f"mu[{env}, {col}] ({name}) = {arr[env, col]} is out of range; "
                f"allowed 0 <= {name} < {what} = {bound}"
            )
        return arr.astype(np.int64, copy=False)

    def apply(self, mu: np.ndarray) -> np.ndarray:
        """Apply one adjustment action per slot (both halves, FIFO), vectorised over slots.

        Args:
            mu: ``(B, 4)`` integers ``[ac_src, ac_dst, cd_src, cd_dst]`` with ``0 <= ac_* < K`` and
                ``0 <= cd_* < T``.

        Returns:
            ``(B, 2)`` bool: ``[:, 0]`` whether an agent moved, ``[:, 1]`` whether a cluster was redesignated.

        Raises:
            ValueError: on a non-integer dtype, a wrong shape or an out-of-range entry; the graph is then
                unchanged in every slot.
        """
        mu = self._check_mu(mu)
        ac_src, ac_dst, cd_src, cd_dst = mu.T
        stamp = self._clock

        # ACG half: the member of ac_src with the smallest joined_at moves to ac_dst
        member = (self._cluster_of == ac_src[:, None]) & self._active  # (B, N), retired agents never move
        agent_moves = (ac_src != ac_dst) & member.any(axis=1)
        oldest_agent = np.where(member, self._joined_at, _NEVER).argmin(axis=1)
        b, agent = self._rows[agent_moves], oldest_agent[agent_moves]
        self._cluster_of[b, agent] = ac_dst[agent_moves]
        self._joined_at[b, agent] = stamp[agent_moves]

        # CDG half: the cluster on cd_src with the smallest designated_at is redesignated to cd_dst
        on_src = self._target_of == cd_src[:, None]  # (B, K)
        cluster_moves = (cd_src != cd_dst) & on_src.any(axis=1)
        oldest_cluster = np.where(on_src, self._designated_at, _NEVER).argmin(axis=1)
        b, cluster = self._rows[cluster_moves], oldest_cluster[cluster_moves]
        self._target_of[b, cluster] = cd_dst[cluster_moves]
        self._designated_at[b, cluster] = stamp[cluster_moves]

        self._clock += 1
        return np.stack([agent_moves, cluster_moves], axis=1)

    # ------------------------------------------------------------------ derived views

    def counts(self) -> np.ndarray:
        """Members per cluster.

        Returns:
            ``(B, K)`` int64.
        """
        K = self.n_clusters
        flat = (self._rows[:, None] * K + self._cluster_of).ravel()
        weights = self._active.ravel().astype(np.float64)
        return np.bincount(flat, weights, minlength=self.n_envs * K).reshape(self.n_envs, K).astype(np.int64)

    def fifo_agents(self) -> np.ndarray:
        """The agent the next move out of each cluster takes (its longest-resident active member).

        Returns:
            ``(B, K)`` int64 agent index, ``-1`` for a cluster with no active member.
        """
        member = (self._cluster_of[:, None, :] == np.arange(self.n_clusters)[:, None]) & self._active[:, None, :]
        head = np.where(member, self._joined_at[:, None, :], _NEVER).argmin(axis=2)  # (B, K)
        return np.where(member.any(axis=2), head, -1)

    def fifo_clusters(self) -> np.ndarray:
        """The cluster the next move away from each target takes (designated to it longest ago).

        Returns:
            ``(B, T)`` int64 cluster index, ``-1`` for a target no cluster is designated to.
        """
        on = self._target_of[:, None, :] == np.arange(self.n_targets)[:, None]  # (B, T, K)
        head = np.where(on, self._designated_at[:, None, :], _NEVER).argmin(axis=2)
        return np.where(on.any(axis=2), head, -1)

    def valid_sources(self) -> tuple[np.ndarray, np.ndarray]:
        """Which sources a move can take from (a move from any other source is a no-op).

        Returns:
            ``(cluster_ok, target_ok)``: ``(B, K)`` bool, cluster has at least one active member; ``(B, T)`` bool,
            at least one cluster is designated to the target.
        """
        T = self.n_targets
        flat = (self._rows[:, None] * T + self._target_of).ravel()
        target_ok = np.bincount(flat, minlength=self.n_envs * T).reshape(self.n_envs, T) > 0
        return self.counts() > 0, target_ok

    def agent_onehot(self) -> np.ndarray:
        """Agent -> cluster graph as one-hot rows.

        Returns:
            ``(B, N, K)`` float32, ``[b, i, k] = 1`` iff agent ``i`` is an active member of cluster ``k``
            (a retired agent's row is all zero).
        """
        onehot = self._cluster_of[:, :, None] == np.arange(self.n_clusters)
        return (onehot & self._active[:, :, None]).astype(np.float32)

    def served(self) -> np.ndarray:
        """Non-empty clusters (at least one active member) designated to each target.

        Returns:
            ``(B, T)`` int64.
        """
        T = self.n_targets
        flat = (self._rows[:, None] * T + self._target_of).ravel()
        weights = (self.counts() > 0).ravel().astype(np.float64)
        return np.bincount(flat, weights, minlength=self.n_envs * T).reshape(self.n_envs, T).astype(np.int64)

    def cluster_onehot(self) -> np.ndarray:
        """Cluster -> target graph as one-hot rows.

        Returns:
            ``(B, K, T)`` float32, ``[b, k, t] = 1`` iff cluster ``k`` is designated to target ``t``.
        """
        return (self._target_of[:, :, None] == np.arange(self.n_targets)).astype(np.float32)

    # ------------------------------------------------------------------ human override

    def assign_agent(self, b: int, agent: int, cluster: int) -> None:
        """Human override: put ``agent`` of slot ``b`` into ``cluster`` as its newest member.

        The agent always gets a fresh stamp, even if it already was in ``cluster``: it goes to the back of
        that cluster's FIFO queue, so it is the last of the current members to be moved out.

        Args:
            b: slot in ``[0, B)``.
            agent: agent in ``[0, N)``.
            cluster: cluster in ``[0, K)``.

        Raises:
            ValueError: on a non-integer or out-of-range argument, or a retired agent (nothing is changed).
        """
        b = _check_index("b", b, self.n_envs)
        agent = _check_index("agent", agent, self.n_agents)
        cluster = _check_index("cluster", cluster, self.n_clusters)
        if not self._active[b, agent]:
            raise ValueError(f"agent {agent} of slot {b} was destroyed this episode and cannot be reassigned")
        self._cluster_of[b, agent] = cluster
        self._joined_at[b, agent] = self._clock[b]
        self._clock[b] += 1

    def designate_cluster(self, b: int, cluster: int, target: int) -> None:
        """Human override: designate ``cluster`` of slot ``b`` to ``target`` as its newest cluster.

        The cluster always gets a fresh stamp, even if it already was on ``target`` (see
        :meth:`assign_agent`).

        Args:
            b: slot in ``[0, B)``.
            cluster: cluster in ``[0, K)``.
            target: target in ``[0, T)``.

        Raises:
            ValueError: on a non-integer or out-of-range argument (nothing is changed).
        """
        b = _check_index("b", b, self.n_envs)
        cluster = _check_index("cluster", cluster, self.n_clusters)
        target = _check_index("target", target, self.n_targets)
        self._target_of[b, cluster] = target
        self._designated_at[b, cluster] = self._clock[b]
        self._clock[b] += 1

    def snapshot(self, b: int) -> dict:
        """Plain-Python copy of slot ``b``'s graph, for dashboards and ``info`` dicts.

        Args:
            b: slot in ``[0, B)``.

        Returns:
            ``{"cluster_of": list of N ints, "target_of": list of K ints}``.

        Raises:
            ValueError: if ``b`` is not an integer in ``[0, B)``.
        """
        b = _check_index("b", b, self.n_envs)
        return {"cluster_of": self._cluster_of[b].tolist(), "target_of": self._target_of[b].tolist()}
