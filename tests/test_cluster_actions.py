"""Cluster-actions: the lead-pursuit formula by hand, arrive-together behaviour, and the open registry."""

from __future__ import annotations

import numpy as np
import pytest

from cg_agent.cg_core import CGConfig, CGCore
from cg_agent.cluster_actions import (
    CLUSTER_ACTIONS,
    ClusterContext,
    arrive_together,
    get_cluster_action,
    lead_pursuit,
    register_cluster_action,
)
from cg_envs.core.kinematics import unit

AII_NEVER_ENDS = dict(invader_spawn_min=50.0, invader_spawn_max=51.0, clear_factor=10.0)


def context(agent_pos, target_pos, target_vel, lead=0.8, cluster_of=None) -> ClusterContext:
    """A ``ClusterContext`` for one slot from hand-written ``(N, D)`` rows."""
    agent_pos = np.asarray(agent_pos, dtype=float)[None]
    n = agent_pos.shape[1]
    cluster_of = np.zeros((1, n), dtype=np.int64) if cluster_of is None else np.asarray(cluster_of)[None]
    return ClusterContext(
        agent_pos=agent_pos,
        agent_vel=np.zeros_like(agent_pos),
        target_pos=np.asarray(target_pos, dtype=float)[None],
        target_vel=np.asarray(target_vel, dtype=float)[None],
        target_heading=unit(np.asarray(target_vel, dtype=float))[None],
        cluster_of=cluster_of,
        target_of_agent=np.zeros((1, n), dtype=np.int64),
        n_clusters=int(cluster_of.max()) + 1,
        lead=lead,
        sim=None,
    )


# ---------------------------------------------------------------------------------------------- lead pursuit
def test_lead_pursuit_matches_the_formula_by_hand():
    # agent 0: target at (3, 4, 0) from the origin, moving along +z at speed 2:
    #   unit(p) = (0.6, 0.8, 0), unit(v) = (0, 0, 1); sum (0.6, 0.8, 0.8), norm sqrt(1.64)
    # agent 1: from (1, 1, 1) to (1, 1, 3) (unit (0, 0, 1)), target moving along -x at speed 5:
    #   sum (-0.8, 0, 1), norm sqrt(1.64)
    ctx = context(
        agent_pos=[[0, 0, 0], [1, 1, 1]],
        target_pos=[[3, 4, 0], [1, 1, 3]],
        target_vel=[[0, 0, 2], [-5, 0, 0]],
    )
    expected = np.array([[0.6, 0.8, 0.8], [-0.8, 0.0, 1.0]]) / np.sqrt(1.64)
    np.testing.assert_allclose(lead_pursuit(ctx)[0], expected, rtol=0, atol=1e-15)


def test_lead_pursuit_with_a_static_target_is_plain_pursuit():
    ctx = context(agent_pos=[[1, 2], [0, 0]], target_pos=[[4, 6], [0, -2]], target_vel=[[0, 0], [0, 0]])
    np.testing.assert_allclose(lead_pursuit(ctx)[0], [[0.6, 0.8], [0.0, -1.0]], rtol=0, atol=1e-15)


def test_lead_pursuit_is_zero_safe():
    ctx = context(
        agent_pos=[[1, 1, 1], [2, 2, 2], [0, 0, 0]],
        target_pos=[[1, 1, 1], [2, 2, 2], [0, 0, 1]],
        target_vel=[[0, 0, 0], [0, 3, 0], [0, 0, -1]],  # on a static target; on a moving one; lead cancels
        lead=1.0,
    )
    u = lead_pursuit(ctx)[0]
    assert np.isfinite(u).all()
    np.testing.assert_array_equal(u[0], [0, 0, 0])  # nothing to do
    np.testing.assert_allclose(u[1], [0, 1, 0], atol=1e-15)  # on the target: follow its velocity
    np.testing.assert_array_equal(u[2], [0, 0, 0])  # unit(+z) + 1.0 * unit(-z) = 0


def test_lead_factor_scales_only_the_velocity_term():
    ctx = context(agent_pos=[[0, 0]], target_pos=[[1, 0]], target_vel=[[0, 7]], lead=0.5)
    np.testing.assert_allclose(lead_pursuit(ctx)[0, 0], np.array([1.0, 0.5]) / np.sqrt(1.25), atol=1e-15)


def test_arrive_together_scales_members_by_distance_over_the_farthest_in_their_cluster():
    ctx = context(
        agent_pos=[[1, 0], [4, 0], [0, 2], [0, 0]],
        target_pos=[[0, 0], [0, 0], [0, 0], [0, 0]],
        target_vel=np.zeros((4, 2)),
        cluster_of=[0, 0, 1, 1],
    )
    u = arrive_together(ctx)[0]
    np.testing.assert_allclose(u, [[-0.25, 0], [-1, 0], [0, -1], [0, 0]], atol=1e-15)


# ------------------------------------------------------------------------------------------------- behaviour
def arrival_steps(cluster_action: str, distances: tuple[float, ...], steps: int = 120) -> np.ndarray:
    """First env step at which each member of a cluster of three is within 0.1 of a static gathering point.

    Three hunters start at rest at the given distances from the gathering point (0, 0, 0) along different
    axes, in cluster 0 (designated to that point); every other hunter is in cluster 1, designated to the
    point (1, 0, 0). The invaders are far away, so nothing ends the episode.
    """
    core = CGCore(CGConfig(env="aii", env_kwargs=AII_NEVER_ENDS, cluster_action=cluster_action), 1)
    core.reset(seed=0)
    sim, graph = core.sim, core.graph
    origin = sim.config.n_invaders + sim.config.n_landmarks  # first gathering point, (0, 0, 0)
    for i in range(core.n_agents):
        graph.assign_agent(0, i, 0 if i < 3 else 1)
    graph.designate_cluster(0, 0, origin)
    graph.designate_cluster(0, 1, origin + 1)
    axes = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, -1.0]])
    sim.hunter_pos[0, :3] = np.asarray(distances)[:, None] * axes
    first = np.full(3, -1)
    for t in range(1, steps + 1):
        sim.step(core.agent_actions(sim))
        close = np.linalg.norm(sim.hunter_pos[0, :3], axis=1) <= 0.1
        first[(first < 0) & close] = t
    assert (first > 0).all(), f"{cluster_action}: not every member arrived within {steps} steps: {first}"
    return first


@pytest.mark.parametrize("distances", [(0.5, 1.5, 2.5), (1.0, 1.2, 3.0)])
def test_arrive_together_arrives_as_a_group(distances):
    pursuit = arrival_steps("lead_pursuit", distances)
    together = arrival_steps("arrive_together", distances)
    assert np.ptp(pursuit) >= 30  # one by one: about (distance difference) / (terminal speed x dt)
    assert np.ptp(together) <= 0.3 * np.ptp(pursuit)
    assert together.max() <= pursuit.max() + 2  # waiting for the farthest member costs it no time


# -------------------------------------------------------------------------------------------------- registry
@pytest.fixture
def registry_guard():
    """Remove whatever a test registers, so the global registry is the same before and after."""
    before = dict(CLUSTER_ACTIONS)
    yield
    CLUSTER_ACTIONS.clear()
    CLUSTER_ACTIONS.update(before)


def toward_origin(ctx: ClusterContext) -> np.ndarray:
    """Every agent heads for the origin, whatever its target (a deliberately different cluster-action)."""
    return unit(-ctx.agent_pos)


def test_registered_cluster_action_is_used_by_the_core(registry_guard):
    register_cluster_action("toward_origin_test", toward_origin)
    assert get_cluster_action("toward_origin_test") is toward_origin
    core = CGCore(CGConfig(env="aii", env_kwargs=AII_NEVER_ENDS, cluster_action="toward_origin_test"), 2)
    core.reset(seed=0)
    expected = -core.sim.hunter_pos / np.linalg.norm(core.sim.hunter_pos, axis=-1, keepdims=True)
    np.testing.assert_allclose(core.agent_actions(core.sim), expected, atol=1e-12)
    before = np.linalg.norm(core.sim.hunter_pos, axis=-1)
    noop = np.zeros((2, 4), dtype=np.int64)
    for _ in range(16):  # head start, then 5 env steps
        core.step(noop)
    assert (np.linalg.norm(core.sim.hunter_pos, axis=-1) < before).all()


def test_register_rejects_duplicates_and_non_callables(registry_guard):
    with pytest.raises(ValueError, match="already registered"):
        register_cluster_action("lead_pursuit", toward_origin)
    assert CLUSTER_ACTIONS["lead_pursuit"] is lead_pursuit
    with pytest.raises(ValueError, match="callable"):
        register_cluster_action("not_a_function", 3.0)
    assert "not_a_function" not in CLUSTER_ACTIONS
    register_cluster_action("once_test", toward_origin)
    with pytest.raises(ValueError, match="once_test"):
        register_cluster_action("once_test", lead_pursuit)
    assert CLUSTER_ACTIONS["once_test"] is toward_origin


def test_unknown_cluster_action_lists_the_known_ones():
    with pytest.raises(ValueError, match="arrive_together"):
        CGConfig(cluster_action="nope")
    assert "toward_origin_test" not in CLUSTER_ACTIONS and "once_test" not in CLUSTER_ACTIONS
