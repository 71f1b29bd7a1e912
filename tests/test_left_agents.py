"""HCT's ParallelEnv accepts and ignores actions for workers that have left; other names are still refused."""

from __future__ import annotations

import numpy as np
import pytest

from cg_envs import hct_v0
from cg_envs.policies import ScriptedHCT


def play(seed: int, send_left: bool) -> tuple[list, list[float], list[list[str]]]:
    """A scripted HCT episode; with ``send_left`` every possible worker gets an action each step, and those of
    workers that have left are garbage (NaN, wrong shape, strings), which must be ignored unread."""
    env = hct_v0.parallel_env(n_workers=10, n_cargos=2)
    policy = ScriptedHCT()
    env.reset(seed=seed)
    garbage = [np.full(2, np.nan), np.zeros(7), "not an action"]
    observations, rewards, agents = [], [], []
    while env.agents:
        actions = policy.act(env.sim)[0]
        acts = {a: actions[i] for i, a in enumerate(env.possible_agents) if a in env.agents}
        if send_left:
            left = [a for a in env.possible_agents if a not in env.agents]
            acts.update({a: garbage[k % len(garbage)] for k, a in enumerate(left)})
        obs, rew, _, _, _ = env.step(acts)
        observations.append(obs)
        rewards.append(next(iter(rew.values())))
        agents.append(list(env.agents))
    return observations, rewards, agents


def test_actions_of_left_workers_are_ignored():
    base_obs, base_rew, base_agents = play(0, send_left=False)
    obs, rew, agents = play(0, send_left=True)
    assert rew == base_rew and agents == base_agents
    assert sum(rew) == pytest.approx(0.2 * 2 + 1)  # solved: the most two cargos pay
    assert any(len(a) < 10 for a in agents[:-1])  # workers left before the end, so left actions were sent
    for o, b in zip(obs, base_obs, strict=True):
        assert o.keys() == b.keys()
        for a in o:
            np.testing.assert_array_equal(o[a], b[a])


def deliver_first_cargo(env) -> list[str]:
    """Step the scripted policy until some workers have left; return the names of those that left."""
    policy = ScriptedHCT()
    while len(env.agents) == len(env.possible_agents):
        actions = policy.act(env.sim)[0]
        env.step({a: actions[i] for i, a in enumerate(env.possible_agents) if a in env.agents})
    return [a for a in env.possible_agents if a not in env.agents]


@pytest.mark.parametrize("name", ["intruder_0", "worker_10", "worker_-1", 3])
def test_unknown_names_are_still_refused(name):
    env = hct_v0.parallel_env(n_workers=10, n_cargos=2)
    env.reset(seed=0)
    left = deliver_first_cargo(env)
    acts = {a: np.zeros(2) for a in env.possible_agents}  # live and left workers: accepted
    acts[name] = np.zeros(2)
    t = int(env.sim.t[0])
    with pytest.raises(ValueError, match=r"unknown: \[.*" + str(name)):
        env.step(acts)
    assert int(env.sim.t[0]) == t  # nothing changed
    del acts[name]
    env.step(acts)
    assert left and int(env.sim.t[0]) == t + 1


def test_a_missing_live_worker_is_still_refused():
    env = hct_v0.parallel_env(n_workers=10, n_cargos=2)
    env.reset(seed=0)
    left = deliver_first_cargo(env)
    acts = {a: np.zeros(2) for a in left}  # only workers that have left
    live = env.agents[0]
    acts.update({a: np.zeros(2) for a in env.agents if a != live})
    with pytest.raises(ValueError, match=rf"missing: \['{live}'\]"):
        env.step(acts)
