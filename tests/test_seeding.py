"""Determinism over many episodes, and batch/single consistency of the seeding convention."""

from __future__ import annotations

import numpy as np
import pytest

from cg_envs import get_entry
from tests.conftest import ENV_CASES


def random_trajectory(module, kwargs, seed: int, episodes: int) -> list:
    """Play ``episodes`` episodes of seeded random actions: reset(seed) once, then plain resets."""
    env = module.parallel_env(**kwargs)
    rng = np.random.default_rng(1234)  # the action stream is fixed; only the env seed varies
    record = []
    obs, _ = env.reset(seed=seed)
    for _ in range(episodes):
        while env.agents:
            record.append({a: o.copy() for a, o in obs.items()})
            actions = {a: rng.uniform(-1, 1, env.action_space(a).shape) for a in env.agents}
            obs, rew, term, trunc, info = env.step(actions)
            record.append((rew, term, trunc, info))
        record.append({a: o.copy() for a, o in obs.items()})
        obs, _ = env.reset()
    return record


def assert_same(a, b) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        if isinstance(x, dict):
            assert x.keys() == y.keys()
            for k in x:
                np.testing.assert_array_equal(x[k], y[k])
        else:
            assert x == y


@pytest.mark.parametrize("module, kwargs", ENV_CASES)
def test_twenty_seeded_episodes_are_bit_identical(module, kwargs):
    kwargs = dict(kwargs, max_cycles=30)  # 20 full episodes, kept short
    first = random_trajectory(module, kwargs, seed=7, episodes=20)
    assert_same(first, random_trajectory(module, kwargs, seed=7, episodes=20))
    other = random_trajectory(module, kwargs, seed=8, episodes=20)
    assert not all(
        isinstance(x, dict) and x.keys() == y.keys() and all(np.array_equal(x[k], y[k]) for k in x)
        for x, y in zip(first[:1], other[:1], strict=True)
    )


@pytest.mark.parametrize("name", ["aii", "hct"])
def test_slot_b_replays_single_env_seeded_s_plus_b(name):
    """Slot b of a batch reset with seed s replays a ParallelEnv reset with seed s + b, auto-resets included."""
    entry = get_entry(name)
    kwargs = dict(max_cycles=15)
    B, s = 4, 100
    sim = entry.load_sim_cls()(entry.load_config_cls()(**kwargs), n_envs=B)
    sim.reset(seed=s)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (2 * 15, B, sim.n_agents, sim.act_dim))
    batch_obs = [sim.observations()]
    for t in range(2 * 15):  # two episodes: the second one starts from each slot's own generator
        sim.step(actions[t])
        batch_obs.append(sim.observations())
        if sim.done.any():
            sim.reset_slots(sim.done)
            batch_obs[-1] = sim.observations()
    for b in range(B):
        env = entry.load_module().parallel_env(**kwargs)
        obs, _ = env.reset(seed=s + b)
        single = [np.stack([obs[a] for a in env.possible_agents])]
        for t in range(2 * 15):
            acts = {a: actions[t, b, i] for i, a in enumerate(env.possible_agents) if a in env.agents}
            obs, *_ = env.step(acts)
            if not env.agents:
                obs, _ = env.reset()
            single.append(np.stack([obs[a] for a in env.possible_agents if a in obs]))
        for t in range(len(single)):
            np.testing.assert_array_equal(single[t], batch_obs[t][b][: len(single[t])])
