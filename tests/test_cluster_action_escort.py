"""The HCT-only ``escort`` cluster-action (an addition of ours): formula, behaviour, where it is allowed."""

from __future__ import annotations

import numpy as np
import pytest

from cg_agent.cg_core import CGConfig, CGCore
from cg_agent.cluster_actions import CLUSTER_ACTIONS
from cg_agent.env_specs import cg_spec, env_cluster_action
from cg_envs.core.kinematics import unit


def attach_cargo(core: CGCore, cargo: int, workers: np.ndarray) -> None:
    """Attach ``workers`` of slot 0 to ``cargo`` and make it full with exactly them."""
    sim = core.sim
    sim.attached_to[0, workers] = cargo
    sim.cargo_count[0] = np.bincount(sim.attached_to[0][sim.attached_to[0] >= 0], minlength=sim.cargo_count.shape[1])
    sim.cargo_weight[0, cargo] = len(workers)
    sim.worker_pos[0, workers] = sim.cargo_pos[0, cargo]


def misdirected_core(cluster_action: str) -> tuple[CGCore, np.ndarray]:
    """HCT core, slot 0: cargo 0 full with workers 0-3, all workers in cluster 0, which is designated to cargo
    1's destination (the wrong one for cargo 0)."""
    core = CGCore(CGConfig(env="hct", cluster_action=cluster_action), 1)
    core.reset(seed=3)
    workers = np.arange(4)
    attach_cargo(core, 0, workers)
    for i in range(core.n_agents):
        core.graph.assign_agent(0, i, 0)
    core.graph.designate_cluster(0, 0, core.targets.names.index("dest_1"))
    return core, workers


def test_carrying_workers_push_their_cargo_to_its_own_destination_the_others_lead_pursue():
    escort_core, workers = misdirected_core("escort")
    pursuit_core, _ = misdirected_core("lead_pursuit")
    sim = escort_core.sim
    sim.alive[0, 3] = False  # a destroyed worker keeps its cargo index but carries nothing: it lead-pursues
    pursuit_core.sim.alive[0, 3] = False
    got = escort_core.agent_actions(sim)[0]
    pursuit = pursuit_core.agent_actions(pursuit_core.sim)[0]
    own = unit(sim.dest_pos[0, :1] - sim.cargo_pos[0, :1])[0]
    np.testing.assert_allclose(got[:3], np.broadcast_to(own, (3, own.shape[-1])), atol=1e-12)
    np.testing.assert_allclose(got[3:], pursuit[3:], atol=1e-12)
    # lead pursuit sends them toward dest_1 instead: a different direction here
    assert np.abs(pursuit[0] - own).max() > 0.1


@pytest.mark.parametrize("cluster_action, closer", [("escort", True), ("lead_pursuit", False)])
def test_a_misdesignated_full_cargo_still_reaches_its_own_destination_with_escort(cluster_action, closer):
    core, _ = misdirected_core(cluster_action)
    sim = core.sim
    start = float(np.linalg.norm(sim.dest_pos[0, 0] - sim.cargo_pos[0, 0]))
    steps = 10
    for _ in range(steps):
        sim.step(core.agent_actions(sim))
    end = float(np.linalg.norm(sim.dest_pos[0, 0] - sim.cargo_pos[0, 0]))
    speed = sim.config.cargo_speed
    if closer:  # straight at its destination, cargo_speed per step (the first step carries it too)
        assert end == pytest.approx(max(start - steps * speed, 0.0), abs=1e-9)
    else:
        assert end > start - steps * speed + 0.05


def test_escort_is_hct_only_and_named_in_the_error():
    assert "escort" not in CLUSTER_ACTIONS  # not a global cluster-action
    assert "escort" in cg_spec("hct").cluster_actions
    with pytest.raises(ValueError, match=r"'escort' for env 'aii'.*\['hct'\].*lead_pursuit"):
        CGConfig(env="aii", cluster_action="escort")
    with pytest.raises(ValueError, match="escort"):  # HCT's error lists its own cluster-actions too
        env_cluster_action("hct", "nope")
    assert env_cluster_action("hct", "lead_pursuit") is CLUSTER_ACTIONS["lead_pursuit"]


def test_escort_lifts_a_controller_that_never_redesignates():
    """The controller's only moves are in the head start (the scripted allocation); afterwards it does nothing.

    Without escort no full cargo is ever sent to its destination (its cluster stays on the cargo), so nothing is
    delivered; with escort the carrying workers take every full cargo home: after a complete allocation the
    controller has nothing left to decide.
    """
    delivered, won = {}, {}
    for action in ("lead_pursuit", "escort"):
        core = CGCore(CGConfig(env="hct", cluster_action=action), 8)
        core.reset(seed=11)
        scripted = cg_spec("hct").scripted()
        first = np.full(core.n_envs, -1)  # cargos delivered in each slot's first episode
        wins = np.zeros(core.n_envs, dtype=bool)
        noop = np.zeros((core.n_envs, 4), dtype=np.int64)
        while (first < 0).any():
            in_head = core.sim.t < core.config.head_start_steps
            mu = np.where(in_head[:, None], scripted.act(core), noop)
            _, done, success = core.step(mu)
            new = done & (first < 0)
            first[new] = core.sim.cargo_delivered[new].sum(axis=1)
            wins[new] = success[new]
            if done.any():
                core.reset_slots(np.flatnonzero(done))
        delivered[action], won[action] = int(first.sum()), int(wins.sum())
    assert delivered["lead_pursuit"] == 0 and won["lead_pursuit"] == 0
    # the scripted head-start allocation is complete, so escort alone delivers everything: 8 of 8 won
    assert delivered["escort"] == 4 * 8 and won["escort"] == 8
