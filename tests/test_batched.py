"""The batched core's contract: subsets, per-slot seeding, step preconditions (both envs)."""

from __future__ import annotations

import numpy as np
import pytest

from cg_envs import get_entry


def make(name: str, n_envs: int, seed: int = 0):
    entry = get_entry(name)
    sim = entry.load_sim_cls()(entry.load_config_cls()(), n_envs=n_envs)
    sim.reset(seed=seed)
    return sim


@pytest.mark.parametrize("name", ["aii", "hct"])
def test_stepping_a_subset_equals_stepping_everything(name):
    full, part = make(name, 6), make(name, 6)
    rng = np.random.default_rng(0)
    slots = np.array([1, 4, 5])
    for _ in range(20):
        actions = rng.uniform(-1, 1, (6, full.n_agents, full.act_dim))
        r_full = full.step(actions)
        sub = part.subset(slots)
        r_sub = sub.step(actions[slots])
        part.write_back(sub, slots)
        np.testing.assert_array_equal(r_full.reward[slots], r_sub.reward)
        if full.done.any():
            break
    for name_ in full.slot_arrays:
        a, b = getattr(full, name_), getattr(part, name_)
        np.testing.assert_array_equal(a[slots], b[slots], err_msg=name_)
    np.testing.assert_array_equal(full.observations()[slots], part.observations()[slots])
    # the other slots did not move
    untouched = make(name, 6)
    for name_ in ("t",):
        np.testing.assert_array_equal(getattr(part, name_)[[0, 2, 3]], getattr(untouched, name_)[[0, 2, 3]])


@pytest.mark.parametrize("name", ["aii", "hct"])
def test_seed_slots_equals_consecutive_seed(name):
    a, b = make(name, 3, seed=10), make(name, 3)
    b.seed_slots([10, 11, 12])
    b.reset()
    np.testing.assert_array_equal(a.state(), b.state())
    with pytest.raises(ValueError, match="one seed per slot"):
        b.seed_slots([1, 2])


@pytest.mark.parametrize("name", ["aii", "hct"])
def test_step_preconditions(name):
    entry = get_entry(name)
    sim = entry.load_sim_cls()(entry.load_config_cls()(), n_envs=2)
    with pytest.raises(RuntimeError, match="reset"):
        sim.step(np.zeros((2, sim.n_agents, sim.act_dim)))
    sim.reset(seed=0)
    before = sim.state().copy()
    with pytest.raises(ValueError, match="shape"):
        sim.step(np.zeros((2, sim.n_agents, sim.act_dim + 1)))
    bad = np.zeros((2, sim.n_agents, sim.act_dim))
    bad[1, 3, 0] = np.nan
    with pytest.raises(ValueError, match="slot 1, agent 3"):
        sim.step(bad)
    with pytest.raises(ValueError, match="dtype"):
        sim.step(np.zeros((2, sim.n_agents, sim.act_dim), dtype=complex))
    np.testing.assert_array_equal(sim.state(), before)
    with pytest.raises(ValueError, match="n_envs"):
        entry.load_sim_cls()(entry.load_config_cls()(), n_envs=0)


@pytest.mark.parametrize("name", ["aii", "hct"])
def test_observations_into_a_reused_buffer(name):
    sim = make(name, 3, seed=4)
    sim.step(np.random.default_rng(0).uniform(-1, 1, (3, sim.n_agents, sim.act_dim)))
    buf = np.full((3, sim.n_agents, sim.obs_dim), np.nan, dtype=np.float32)
    assert sim.observations(out=buf) is buf
    np.testing.assert_array_equal(buf, sim.observations())
    for bad in (np.zeros((3, sim.n_agents, sim.obs_dim + 1), np.float32), np.zeros(buf.shape, np.float64)):
        with pytest.raises(ValueError, match="out must be"):
            sim.observations(out=bad)
