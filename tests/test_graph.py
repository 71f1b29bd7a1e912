"""Tests for the batched Cooperation Graph (cg_agent.graph) against a pure-Python FIFO queue model."""

from __future__ import annotations

from collections import deque

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cg_agent.graph import CooperationGraph


class QueueGraph:
    """Reference model: one deque of agents per cluster and one deque of clusters per target.

    The left end of a deque is its longest-resident entry; the initial queues hold entries in index order.
    """

    def __init__(self, n_clusters: int, n_targets: int, cluster_of: list[int], target_of: list[int]) -> None:
        self.members = [deque() for _ in range(n_clusters)]
        self.clusters_on = [deque() for _ in range(n_targets)]
        for agent, cluster in enumerate(cluster_of):
            self.members[cluster].append(agent)
        for cluster, target in enumerate(target_of):
            self.clusters_on[target].append(cluster)

    def apply(self, ac_src: int, ac_dst: int, cd_src: int, cd_dst: int) -> tuple[bool, bool]:
        agent_moved = ac_src != ac_dst and len(self.members[ac_src]) > 0
        if agent_moved:
            self.members[ac_dst].append(self.members[ac_src].popleft())
        cluster_moved = cd_src != cd_dst and len(self.clusters_on[cd_src]) > 0
        if cluster_moved:
            self.clusters_on[cd_dst].append(self.clusters_on[cd_src].popleft())
        return agent_moved, cluster_moved

    def assign_agent(self, agent: int, cluster: int) -> None:
        for queue in self.members:
            if agent in queue:
                queue.remove(agent)
        self.members[cluster].append(agent)

    def designate_cluster(self, cluster: int, target: int) -> None:
        for queue in self.clusters_on:
            if cluster in queue:
                queue.remove(cluster)
        self.clusters_on[target].append(cluster)


def assert_matches(graph: CooperationGraph, b: int, ref: QueueGraph) -> None:
    """Slot ``b`` of ``graph`` holds the same edges and the same FIFO order as ``ref``."""
    cluster_of, target_of = graph.cluster_of[b], graph.target_of[b]
    for cluster, queue in enumerate(ref.members):
        members = np.flatnonzero(cluster_of == cluster)
        by_age = members[np.argsort(graph.joined_at[b, members])]
        assert by_age.tolist() == list(queue)
    for target, queue in enumerate(ref.clusters_on):
        clusters = np.flatnonzero(target_of == target)
        by_age = clusters[np.argsort(graph.designated_at[b, clusters])]
        assert by_age.tolist() == list(queue)


def assert_invariants(graph: CooperationGraph) -> None:
    """Every agent in exactly one valid cluster, every cluster on one valid target, stamps unique."""
    B, N, K, T = graph.n_envs, graph.n_agents, graph.n_clusters, graph.n_targets
    assert graph.cluster_of.shape == (B, N) and graph.target_of.shape == (B, K)
    assert ((graph.cluster_of >= 0) & (graph.cluster_of < K)).all()
    assert ((graph.target_of >= 0) & (graph.target_of < T)).all()
    assert (graph.agent_onehot().sum(axis=2) == 1).all()
    assert (graph.cluster_onehot().sum(axis=2) == 1).all()
    for b in range(B):
        assert len(set(graph.joined_at[b].tolist())) == N
        assert len(set(graph.designated_at[b].tolist())) == K
        assert graph.joined_at[b].max() < graph.clock[b] and graph.designated_at[b].max() < graph.clock[b]


def state(graph: CooperationGraph) -> tuple[np.ndarray, ...]:
    """Copies of every array that makes up the graph's state."""
    return tuple(
        np.array(a)
        for a in (
            graph.cluster_of,
            graph.target_of,
            graph.joined_at,
            graph.designated_at,
            graph.clock,
            graph.init_cluster_of,
            graph.init_target_of,
        )
    )


def assert_same_state(before: tuple[np.ndarray, ...], graph: CooperationGraph) -> None:
    for old, new in zip(before, state(graph), strict=True):
        np.testing.assert_array_equal(old, new)


@st.composite
def scenarios(draw: st.DrawFn) -> dict:
    """Sizes, an initial graph and a sequence of operations (mostly moves, some human overrides)."""
    B = draw(st.integers(1, 4))
    N = draw(st.integers(1, 7))
    K = draw(st.integers(1, 5))
    T = draw(st.integers(1, 5))
    init_cluster_of = draw(st.lists(st.integers(0, K - 1), min_size=N, max_size=N))
    init_target_of = draw(st.lists(st.integers(0, T - 1), min_size=K, max_size=K))
    ac = st.integers(0, K - 1)
    cd = st.integers(0, T - 1)
    move = st.tuples(st.just("apply"), st.lists(st.tuples(ac, ac, cd, cd), min_size=B, max_size=B))
    assign = st.tuples(st.just("assign"), st.tuples(st.integers(0, B - 1), st.integers(0, N - 1), ac))
    designate = st.tuples(st.just("designate"), st.tuples(st.integers(0, B - 1), ac, cd))
    ops = draw(st.lists(st.one_of(move, move, move, assign, designate), max_size=30))
    return dict(B=B, N=N, K=K, T=T, init=(init_cluster_of, init_target_of), ops=ops)


@settings(max_examples=150, deadline=None)
@given(scenarios())
def test_random_sequences_match_reference_and_independent_slots(sc: dict) -> None:
    B, N, K, T = sc["B"], sc["N"], sc["K"], sc["T"]
    graph = CooperationGraph(B, N, K, T)
    graph.set_init(np.array(sc["init"][0]), np.array(sc["init"][1]))
    graph.reset()
    singles = [CooperationGraph(1, N, K, T) for _ in range(B)]
    for single in singles:
        single.set_init(np.array(sc["init"][0]), np.array(sc["init"][1]))
        single.reset()
    refs = [QueueGraph(K, T, *sc["init"]) for _ in range(B)]
    for b in range(B):
        assert_matches(graph, b, refs[b])

    for kind, args in sc["ops"]:
        if kind == "apply":
            flags = graph.apply(np.array(args, dtype=np.int64))
            assert flags.shape == (B, 2) and flags.dtype == bool
            for b in range(B):
                assert tuple(flags[b]) == refs[b].apply(*args[b])
                single_flags = singles[b].apply(np.array([args[b]]))
                np.testing.assert_array_equal(single_flags[0], flags[b])
        elif kind == "assign":
            b, agent, cluster = args
            graph.assign_agent(b, agent, cluster)
            singles[b].assign_agent(0, agent, cluster)
            refs[b].assign_agent(agent, cluster)
        else:
            b, cluster, target = args
            graph.designate_cluster(b, cluster, target)
            singles[b].designate_cluster(0, cluster, target)
            refs[b].designate_cluster(cluster, target)
        assert_invariants(graph)
        for b in range(B):
            assert_matches(graph, b, refs[b])
            for name in ("cluster_of", "target_of", "joined_at", "designated_at", "clock"):
                np.testing.assert_array_equal(getattr(graph, name)[b], getattr(singles[b], name)[0])


def test_hand_worked_fifo() -> None:
    # N=4 agents all start in cluster 0 (so FIFO order is 0, 1, 2, 3), K=3, T=2
    graph = CooperationGraph(1, 4, 3, 2)
    graph.set_init(np.array([0, 0, 0, 0]), np.array([0, 0, 1]))
    graph.reset()
    np.testing.assert_array_equal(graph.joined_at[0], [0, 1, 2, 3])
    np.testing.assert_array_equal(graph.designated_at[0], [0, 1, 2])
    assert graph.clock[0] == 4
    assert graph.apply(np.array([[0, 1, 0, 1]])).tolist() == [[True, True]]  # agent 0 -> 1; cluster 0 -> 1
    assert graph.snapshot(0) == {"cluster_of": [1, 0, 0, 0], "target_of": [1, 0, 1]}
    assert graph.apply(np.array([[0, 2, 1, 0]])).tolist() == [[True, True]]  # agent 1 -> 2; cluster 2 -> 0
    assert graph.snapshot(0) == {"cluster_of": [1, 2, 0, 0], "target_of": [1, 0, 0]}
    assert graph.apply(np.array([[1, 1, 0, 0]])).tolist() == [[False, False]]  # src == dst: no-ops
    assert graph.apply(np.array([[1, 0, 1, 0]])).tolist() == [[True, True]]  # agent 0 back; cluster 0 back
    assert graph.snapshot(0) == {"cluster_of": [0, 2, 0, 0], "target_of": [0, 0, 0]}
    assert graph.apply(np.array([[1, 0, 1, 0]])).tolist() == [[False, False]]  # empty sources: no-ops
    # cluster 0 now holds 2, 3 (initial) and 0 (rejoined last): 2 leaves first, 0 last
    for expected in (2, 3, 0):
        before = graph.cluster_of[0].copy()
        graph.apply(np.array([[0, 1, 0, 0]]))
        assert np.flatnonzero(before != graph.cluster_of[0]).tolist() == [expected]


def test_served_counts_only_non_empty_clusters() -> None:
    # K=3, T=3: clusters 0 and 1 on target 0, cluster 2 on target 2; cluster 1 empty, then agent 3 retired
    graph = CooperationGraph(1, 4, 3, 3)
    graph.set_init(np.array([0, 0, 2, 2]), np.array([0, 0, 2]))
    graph.reset()
    np.testing.assert_array_equal(graph.served(), [[1, 0, 1]])
    graph.retire_agents(np.array([[False, False, True, True]]))
    np.testing.assert_array_equal(graph.served(), [[1, 0, 0]])


def test_overridden_agent_is_last_to_leave() -> None:
    graph = CooperationGraph(2, 6, 2, 3)
    graph.set_init(np.array([0, 0, 0, 1, 1, 1]), np.array([0, 1]))
    graph.reset()
    graph.assign_agent(1, 0, 0)  # agent 0 already in cluster 0: it moves to the back of the queue
    graph.assign_agent(1, 4, 0)  # agent 4 joins cluster 0 behind agent 0
    assert graph.snapshot(1)["cluster_of"] == [0, 0, 0, 1, 0, 1]
    assert graph.snapshot(0)["cluster_of"] == [0, 0, 0, 1, 1, 1]  # slot 0 untouched
    assert graph.joined_at[1, 4] == graph.joined_at[1].max()
    order = []
    for _ in range(4):
        before = graph.cluster_of[1].copy()
        graph.apply(np.array([[1, 1, 0, 0], [0, 1, 0, 0]]))
        order += np.flatnonzero(before != graph.cluster_of[1]).tolist()
    assert order == [1, 2, 0, 4]

    graph.designate_cluster(0, 1, 0)  # both clusters on target 0; cluster 0 designated first
    assert graph.designated_at[0, 1] == graph.designated_at[0].max()
    graph.designate_cluster(0, 0, 0)  # re-designating to the same target restamps: cluster 1 is now oldest
    flags = graph.apply(np.array([[0, 0, 0, 2], [0, 0, 0, 0]]))
    assert flags.tolist() == [[False, True], [False, False]]
    assert graph.snapshot(0)["target_of"] == [0, 2]


def test_entropy_init_picks_max_and_is_seeded() -> None:
    for seed in range(5):
        c1, t1, h1 = CooperationGraph.entropy_init(np.random.default_rng(seed), 15, 6, 15)
        c2, t2, h2 = CooperationGraph.entropy_init(np.random.default_rng(seed), 15, 6, 15)
        assert h1.shape == (20,) and c1.shape == (15,) and t1.shape == (6,)
        np.testing.assert_array_equal(c1, c2)
        np.testing.assert_array_equal(t1, t2)
        np.testing.assert_array_equal(h1, h2)
        p = np.bincount(c1, minlength=6) / 15
        chosen = -sum(x * np.log(x) for x in p if x > 0)
        assert chosen == pytest.approx(h1.max(), abs=1e-12)
        assert ((c1 >= 0) & (c1 < 6)).all() and ((t1 >= 0) & (t1 < 15)).all()
        assert (h1 >= 0).all() and (h1 <= np.log(6) + 1e-12).all()
    graphs = {
        tuple(CooperationGraph.entropy_init(np.random.default_rng(s), 15, 6, 15)[0].tolist())
        for s in range(10)
    }
    assert len(graphs) > 1


def test_entropy_init_first_draw_wins_ties() -> None:
    # K=1: every draw puts all agents in cluster 0, so all entropies are exactly 0 and the first draw is kept
    rng = np.random.default_rng(3)
    cluster_of, target_of, entropies = CooperationGraph.entropy_init(rng, 5, 1, 4, n_draws=7)
    np.testing.assert_array_equal(entropies, np.zeros(7))
    first_targets = np.random.default_rng(3)
    first_targets.integers(0, 1, size=(7, 5), dtype=np.int64)
    np.testing.assert_array_equal(target_of, first_targets.integers(0, 4, size=(7, 1), dtype=np.int64)[0])
    # N=2, K=2: draws [0, 1] and [1, 0] tie at log 2; the first such draw must be chosen
    clusters = np.random.default_rng(11).integers(0, 2, size=(20, 2), dtype=np.int64)
    cluster_of, _, entropies = CooperationGraph.entropy_init(np.random.default_rng(11), 2, 2, 2)
    first = int(np.flatnonzero(clusters[:, 0] != clusters[:, 1])[0])
    np.testing.assert_array_equal(cluster_of, clusters[first])
    assert entropies[first] == entropies.max()
    # same occupancies in another cluster order are the same entropy: no earlier draw may share them
    for seed in range(40):
        clusters = np.random.default_rng(seed).integers(0, 6, size=(20, 15), dtype=np.int64)
        cluster_of, _, entropies = CooperationGraph.entropy_init(np.random.default_rng(seed), 15, 6, 15)
        chosen = int(np.flatnonzero((clusters == cluster_of).all(axis=1))[0])
        occupancy = [sorted(np.bincount(row, minlength=6).tolist()) for row in clusters]
        assert occupancy.index(occupancy[chosen]) == chosen
        assert entropies[chosen] == entropies.max()


def test_reset_restores_init_per_slot() -> None:
    cluster_of, target_of, _ = CooperationGraph.entropy_init(np.random.default_rng(0), 15, 6, 15)
    graph = CooperationGraph(3, 15, 6, 15)
    graph.set_init(cluster_of, target_of)
    graph.reset()
    fresh = state(graph)
    rng = np.random.default_rng(1)
    for _ in range(20):
        graph.apply(np.concatenate([rng.integers(0, 6, (3, 2)), rng.integers(0, 15, (3, 2))], axis=1))
    graph.assign_agent(2, 0, 5)
    assert not (graph.cluster_of == cluster_of).all(axis=1).any()
    moved = state(graph)
    graph.reset(np.array([1]))
    for after, was_moved, was_fresh in zip(state(graph)[:5], moved, fresh, strict=False):
        np.testing.assert_array_equal(after[[0, 2]], was_moved[[0, 2]])  # other slots keep their moves
        np.testing.assert_array_equal(after[1], was_fresh[1])
    graph.reset(np.array([True, False, True]))
    assert_same_state(fresh, graph)
    graph.apply(np.zeros((3, 4), dtype=np.int64) + np.array([0, 1, 0, 1]))
    graph.reset()
    assert_same_state(fresh, graph)


def test_masks_match_counts_and_occupancy() -> None:
    rng = np.random.default_rng(5)
    graph = CooperationGraph(8, 5, 6, 4)
    for _ in range(30):
        mu = np.concatenate([rng.integers(0, 6, (8, 2)), rng.integers(0, 4, (8, 2))], axis=1)
        graph.apply(mu)
        cluster_ok, target_ok = graph.valid_sources()
        counts = graph.counts()
        assert counts.shape == (8, 6) and cluster_ok.shape == (8, 6) and target_ok.shape == (8, 4)
        np.testing.assert_array_equal(counts.sum(axis=1), np.full(8, 5))
        np.testing.assert_array_equal(counts, graph.agent_onehot().sum(axis=1))
        np.testing.assert_array_equal(cluster_ok, counts > 0)
        np.testing.assert_array_equal(target_ok, graph.cluster_onehot().sum(axis=1) > 0)
        for b in range(8):
            np.testing.assert_array_equal(counts[b], np.bincount(graph.cluster_of[b], minlength=6))
            np.testing.assert_array_equal(np.flatnonzero(target_ok[b]), np.unique(graph.target_of[b]))


def test_onehots() -> None:
    graph = CooperationGraph(2, 3, 4, 5)
    a, c = graph.agent_onehot(), graph.cluster_onehot()
    assert a.shape == (2, 3, 4) and a.dtype == np.float32
    assert c.shape == (2, 4, 5) and c.dtype == np.float32
    np.testing.assert_array_equal(a.argmax(axis=2), graph.cluster_of)
    np.testing.assert_array_equal(c.argmax(axis=2), graph.target_of)


def test_default_init_is_round_robin_and_state_is_read_only() -> None:
    graph = CooperationGraph(2, 7, 3, 2)
    np.testing.assert_array_equal(graph.init_cluster_of, [0, 1, 2, 0, 1, 2, 0])
    np.testing.assert_array_equal(graph.init_target_of, [0, 1, 0])
    np.testing.assert_array_equal(graph.cluster_of, np.tile(graph.init_cluster_of, (2, 1)))
    for name in ("cluster_of", "target_of", "joined_at", "designated_at", "clock", "init_cluster_of"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(graph, name)[0] = 1
    snap = graph.snapshot(1)
    assert snap == {"cluster_of": [0, 1, 2, 0, 1, 2, 0], "target_of": [0, 1, 0]}
    assert all(type(x) is int for x in snap["cluster_of"] + snap["target_of"])


@pytest.mark.parametrize(
    "mu, match",
    [
        (np.zeros((2, 3), dtype=np.int64), r"shape \(2, 4\)"),
        (np.zeros((3, 4), dtype=np.int64), r"shape \(2, 4\)"),
        (np.zeros(4, dtype=np.int64), r"shape \(2, 4\)"),
        (np.zeros((2, 4), dtype=np.float32), "integer"),
        (np.zeros((2, 4), dtype=bool), "integer"),
        (
            np.array([[0, 0, 0, 0], [3, 0, 0, 0]]),
            r"mu\[1, 0\] \(ac_src\) = 3 .* 0 <= ac_src < n_clusters = 3",
        ),
        (np.array([[0, -1, 0, 0], [1, 0, 0, 0]]), r"mu\[0, 1\] \(ac_dst\) = -1 .* < n_clusters = 3"),
        (np.array([[1, 0, 4, 0], [1, 0, 0, 0]]), r"mu\[0, 2\] \(cd_src\) = 4 .* 0 <= cd_src < n_targets = 4"),
        (np.array([[1, 0, 0, 0], [1, 0, 0, 9]]), r"mu\[1, 3\] \(cd_dst\) = 9"),
    ],
)
def test_apply_rejects_bad_mu_and_changes_nothing(mu: np.ndarray, match: str) -> None:
    graph = CooperationGraph(2, 5, 3, 4)
    graph.apply(np.array([[0, 1, 0, 1], [1, 2, 1, 3]]))
    before = state(graph)
    with pytest.raises(ValueError, match=match):
        graph.apply(mu)
    assert_same_state(before, graph)


def test_bad_overrides_change_nothing() -> None:
    graph = CooperationGraph(2, 5, 3, 4)
    before = state(graph)
    bad_calls = [
        (graph.assign_agent, (2, 0, 0), "b must be in"),
        (graph.assign_agent, (-1, 0, 0), "b must be in"),
        (graph.assign_agent, (0, 5, 0), "agent must be in"),
        (graph.assign_agent, (0, 0, 3), "cluster must be in"),
        (graph.assign_agent, (0, 0, 1.0), "cluster must be an integer"),
        (graph.assign_agent, (0, True, 1), "agent must be an integer"),
        (graph.designate_cluster, (0, 3, 0), "cluster must be in"),
        (graph.designate_cluster, (0, 0, 4), "target must be in"),
        (graph.designate_cluster, (5, 0, 0), "b must be in"),
        (graph.designate_cluster, (0, "1", 0), "cluster must be an integer"),
        (graph.snapshot, (2,), "b must be in"),
    ]
    for method, args, match in bad_calls:
        with pytest.raises(ValueError, match=match):
            method(*args)
        assert_same_state(before, graph)
    graph.assign_agent(np.int64(1), np.int32(4), np.uint8(2))  # numpy integers are accepted
    assert graph.cluster_of[1, 4] == 2


def test_bad_set_init_reset_and_sizes() -> None:
    graph = CooperationGraph(2, 5, 3, 4)
    before = state(graph)
    bad_inits = [
        ((np.zeros(4, dtype=np.int64), np.zeros(3, dtype=np.int64)), r"cluster_of must have shape \(5,\)"),
        ((np.zeros(5, dtype=np.int64), np.zeros(2, dtype=np.int64)), r"target_of must have shape \(3,\)"),
        ((np.array([0, 1, 2, 3, 0]), np.zeros(3, dtype=np.int64)), r"cluster_of\[3\] = 3 .* < 3"),
        ((np.zeros(5, dtype=np.int64), np.array([0, 4, 0])), r"target_of\[1\] = 4 .* < 4"),
        ((np.zeros(5), np.zeros(3, dtype=np.int64)), "integer array"),
    ]
    for args, match in bad_inits:
        with pytest.raises(ValueError, match=match):
            graph.set_init(*args)
        assert_same_state(before, graph)
    for slots, match in [(np.array([2]), "slot 2"), (np.array([True]), "mask"), (np.array([0.5]), "dtype")]:
        with pytest.raises(ValueError, match=match):
            graph.reset(slots)
    for i, name in enumerate(("n_envs", "n_agents", "n_clusters", "n_targets")):
        for bad in (0, -2, 2.0):
            sizes = [1, 1, 1, 1]
            sizes[i] = bad
            with pytest.raises(ValueError, match=name):
                CooperationGraph(*sizes)
    with pytest.raises(ValueError, match="n_draws"):
        CooperationGraph.entropy_init(np.random.default_rng(0), 3, 2, 2, n_draws=0)


def test_set_init_takes_effect_at_reset() -> None:
    graph = CooperationGraph(2, 3, 2, 2)
    live = graph.cluster_of.copy()
    graph.set_init(np.array([1, 1, 0]), np.array([1, 1]))
    np.testing.assert_array_equal(graph.cluster_of, live)
    graph.reset()
    np.testing.assert_array_equal(graph.cluster_of, [[1, 1, 0], [1, 1, 0]])
    np.testing.assert_array_equal(graph.target_of, [[1, 1], [1, 1]])
