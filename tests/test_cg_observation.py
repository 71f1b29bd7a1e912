"""The controller's observation: FIFO heads, member counts, HCT's cargo pairing, destroyed agents out of the graph."""

from __future__ import annotations

import numpy as np
import pytest

from cg_agent.cg_core import CGConfig, CGCore
from cg_agent.graph import CooperationGraph
from cg_agent.scripted_cg import RandomAdjustments, ScriptedCGHCT


def fifo_by_stamps(graph: CooperationGraph) -> tuple[np.ndarray, np.ndarray]:
    """FIFO heads by a plain loop over the stamps: (B, K) agent (-1: none), (B, T) cluster (-1: none)."""
    B, K, T = graph.n_envs, graph.n_clusters, graph.n_targets
    agents, clusters = np.full((B, K), -1), np.full((B, T), -1)
    for b in range(B):
        for k in range(K):
            members = [i for i in range(graph.n_agents) if graph.cluster_of[b, i] == k and graph.active[b, i]]
            if members:
                agents[b, k] = min(members, key=lambda i: graph.joined_at[b, i])
        for t in range(T):
            on = [k for k in range(K) if graph.target_of[b, k] == t]
            if on:
                clusters[b, t] = min(on, key=lambda k: graph.designated_at[b, k])
    return agents, clusters


def check_graph_features(core: CGCore, obs: dict[str, np.ndarray]) -> None:
    """Every graph column of the observation against a recomputation from the graph itself."""
    graph, N, K = core.graph, core.n_agents, core.n_clusters
    fifo_agents, fifo_clusters = fifo_by_stamps(graph)
    np.testing.assert_array_equal(graph.fifo_agents(), fifo_agents)
    np.testing.assert_array_equal(graph.fifo_clusters(), fifo_clusters)
    for b in range(core.n_envs):
        heads = set(fifo_agents[b][fifo_agents[b] >= 0].tolist())
        np.testing.assert_array_equal(obs["agents"][b, :, -1], [float(i in heads) for i in range(N)])
        counts = [sum(graph.active[b] & (graph.cluster_of[b] == k)) for k in range(K)]
        np.testing.assert_allclose(obs["clusters"][b, :, 0], np.array(counts) / N, rtol=1e-6)
        firsts = set(fifo_clusters[b][fifo_clusters[b] >= 0].tolist())
        np.testing.assert_array_equal(obs["clusters"][b, :, 1], [float(k in firsts) for k in range(K)])
        for t in range(core.n_targets):
            on = graph.target_of[b] == t
            np.testing.assert_allclose(obs["targets"][b, t, -2], on.sum() / K, rtol=1e-6)
            serving = sum(counts[k] for k in np.flatnonzero(on))
            np.testing.assert_allclose(obs["targets"][b, t, -1], serving / N, rtol=1e-6)
    assert core.observation_space.contains({key: value[0] for key, value in obs.items()})


@pytest.mark.parametrize("env", ["aii", "hct"])
def test_graph_features_follow_random_adjustments(env):
    core = CGCore(CGConfig(env=env), n_envs=4)
    core.reset(seed=0)
    controller = RandomAdjustments(seed=1)
    for _ in range(14):  # inside the first episode of both envs (42 and 17 decisions)
        check_graph_features(core, core.observe())
        core.step(controller.act(core))
    # a subset observation is the same rows
    full, part = core.observe(), core.observe(np.array([2, 0]))
    for key in full:
        np.testing.assert_array_equal(part[key], full[key][[2, 0]])


def run_until_a_delivery(n_envs: int = 8) -> CGCore:
    core = CGCore(CGConfig(env="hct"), n_envs=n_envs)
    core.reset(seed=3)
    controller = ScriptedCGHCT()
    for _ in range(17):
        core.step(controller.act(core))
        if (~core.sim.alive).any(axis=1).all():
            return core
    raise AssertionError("the scripted controller delivered no cargo in some slot")


def test_destroyed_workers_leave_the_graph():
    core = run_until_a_delivery()
    graph, dead = core.graph, ~core.sim.alive
    np.testing.assert_array_equal(graph.active, ~dead)
    obs = core.observe()
    assert (obs["agent_cluster"][dead] == 0).all() and (obs["agent_cluster"][~dead].sum(-1) == 1).all()
    check_graph_features(core, obs)
    np.testing.assert_array_equal(graph.counts().sum(1), (~dead).sum(1))
    # a move out of every cluster never takes a destroyed worker
    for k in range(core.n_clusters):
        before = graph.cluster_of.copy()
        mu = np.zeros((core.n_envs, 4), dtype=np.int64)
        mu[:, 0], mu[:, 1] = k, (k + 1) % core.n_clusters
        moved = graph.apply(mu)[:, 0]
        changed = graph.cluster_of != before
        assert not (changed & dead).any()
        np.testing.assert_array_equal(moved, changed.any(1))
        np.testing.assert_array_equal(moved, (before == k).__and__(~dead).any(1))
    with pytest.raises(ValueError, match="destroyed"):
        b, i = np.argwhere(dead)[0]
        graph.assign_agent(int(b), int(i), 0)
    # a new episode brings every worker back
    core.reset_slots(np.array([0]))
    assert graph.active[0].all() and not graph.active[1:].all()


def test_a_cluster_of_destroyed_workers_is_an_invalid_source():
    graph = CooperationGraph(n_envs=2, n_agents=4, n_clusters=2, n_targets=2)
    graph.set_init(np.array([0, 0, 1, 1]), np.array([0, 1]))
    graph.reset()
    graph.retire_agents(np.array([[True, True, False, False], [False, False, False, False]]))
    cluster_ok, _ = graph.valid_sources()
    np.testing.assert_array_equal(cluster_ok, [[False, True], [True, True]])
    moved = graph.apply(np.array([[0, 1, 0, 0], [0, 1, 0, 0]]))[:, 0]
    np.testing.assert_array_equal(moved, [False, True])
    # slot 1: agent 0 joined cluster 1 behind agents 2 and 3
    np.testing.assert_array_equal(graph.fifo_agents(), [[-1, 2], [1, 2]])
    with pytest.raises(ValueError, match="retired"):
        graph.retire_agents(np.zeros((2, 3), dtype=bool))


def test_hct_features_carry_the_cargo_pairing_and_the_attachment():
    core = run_until_a_delivery(n_envs=4)
    sim, obs = core.sim, core.observe()
    C, d = sim.config.n_cargos, sim.config.dim
    targets = obs["targets"]
    to_dest = sim.dest_pos - sim.cargo_pos
    base = 2 * d + 7  # position, velocity, type one-hot (3), weight, seats needed, moving, delivered
    np.testing.assert_allclose(targets[:, :C, base : base + d], to_dest, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(targets[:, C : 2 * C, base : base + d], to_dest, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(targets[:, :C, base + d], np.linalg.norm(to_dest, axis=-1), rtol=1e-5, atol=1e-6)
    attached = obs["agents"][:, :, 2 * d + 2 : 2 * d + 2 + C]  # one-hot of the cargo, after alive and attached
    for c in range(C):
        np.testing.assert_array_equal(attached[..., c], sim.attached_to == c)
    assert ((sim.attached_to >= 0) == (attached.sum(-1) == 1)).all() and attached.sum() > 0
