"""The SuperSuit recipe: seeded PPO runs, agreement with AgentVecEnv, black death on HCT, the episode-end fix."""

from __future__ import annotations

import numpy as np
import pytest
import supersuit
import torch as th
from stable_baselines3 import PPO

from baselines.agent_vec_env import AgentVecEnv
from baselines.supersuit_recipe import supersuit_vec_env
from cg_envs import get_entry
from cg_envs.policies import ScriptedHCT

AII_SMALL = dict(n_hunters=6, n_invaders=2, n_landmarks=3)
HCT_SMALL = dict(n_workers=10, n_cargos=2)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _parallel_envs(venv):
    """The ParallelEnv of each env of a ``supersuit_vec_env``, in slot order."""
    concat = venv.venv.venv  # our seeding wrapper -> SuperSuit's SB3 wrapper -> ConcatVecEnv
    return [markov.par_env.env for markov in concat.vec_envs]  # MarkovVectorEnv -> black death -> ParallelEnv


def _ppo_parameters(seed: int) -> np.ndarray:
    """All policy parameters after one rollout of 8 steps (crossing an episode end) and one epoch."""
    venv = supersuit_vec_env("aii", 2, **AII_SMALL, max_cycles=5)
    model = PPO("MlpPolicy", venv, n_steps=8, batch_size=48, n_epochs=1, seed=seed, device="cpu",
                policy_kwargs=dict(net_arch=[16]))
    model.learn(total_timesteps=8 * venv.num_envs)
    assert model.num_timesteps == 8 * venv.num_envs
    return th.cat([p.detach().flatten() for p in model.policy.parameters()]).numpy()


def test_seeded_ppo_runs_are_bit_identical():
    first, again, other = _ppo_parameters(0), _ppo_parameters(0), _ppo_parameters(1)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, other)


def test_same_transitions_as_agent_vec_env():
    """Seeded alike, both give env k the episodes of ``parallel_env().reset(seed=s + k)``, auto-resets included."""
    kwargs = dict(AII_SMALL, max_cycles=5)
    ours, theirs = AgentVecEnv("aii", 2, **kwargs), supersuit_vec_env("aii", 2, **kwargs)
    N = ours.n_agents
    assert theirs.num_envs == ours.num_envs == 2 * N
    assert theirs.observation_space == ours.observation_space and theirs.action_space == ours.action_space
    assert theirs.seed(7) == [7] * N + [8] * N  # the seed of each slot's env
    ours.seed(7)
    first = theirs.reset()
    np.testing.assert_array_equal(first, ours.reset())
    pars = [get_entry("aii").load_module().parallel_env(**kwargs) for _ in range(2)]
    par_obs = [p.reset(seed=7 + k)[0] for k, p in enumerate(pars)]
    by_slot = [o[a] for p, o in zip(pars, par_obs, strict=True) for a in p.possible_agents]  # slot k * N + i
    np.testing.assert_array_equal(first, np.stack(by_slot))

    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(12):
        actions = rng.uniform(-1, 1, (2 * N, 3)).astype(np.float32)
        obs, reward, dones, infos = theirs.step(actions)
        o_obs, o_reward, o_dones, o_infos = ours.step(actions)
        np.testing.assert_array_equal(obs, o_obs)
        np.testing.assert_array_equal(reward, o_reward)
        np.testing.assert_array_equal(dones.astype(bool), o_dones)
        for info, o_info in zip(infos, o_infos, strict=True):
            assert ("terminal_observation" in info) == ("terminal_observation" in o_info)
            if "terminal_observation" in info:
                np.testing.assert_array_equal(info["terminal_observation"], o_info["terminal_observation"])
                assert info["is_success"] == o_info["is_success"]
        ends += int(dones.all())
    assert ends == 2  # both envs end on steps 5 and 10

    # the seed is used once: a second reset continues each env's generator, as AgentVecEnv's does
    again = theirs.reset()
    np.testing.assert_array_equal(again, ours.reset())
    assert not np.array_equal(again, first)


def test_hct_destroyed_workers_observe_zeros_and_episodes_end():
    """Scripted HCT: carriers of a delivered cargo read zeros and get 0, the env runs on, ends and auto-resets.

    Every step also matches an ``AgentVecEnv`` seeded alike under the same actions.
    """
    B, N = 2, HCT_SMALL["n_workers"]
    venv, native = supersuit_vec_env("hct", B, **HCT_SMALL), AgentVecEnv("hct", B, **HCT_SMALL)
    pars = _parallel_envs(venv)
    policies = [ScriptedHCT() for _ in pars]  # one per env: a policy keeps a per-episode plan per sim
    venv.seed(0)
    native.seed(0)
    obs = venv.reset()
    np.testing.assert_array_equal(obs, native.reset())
    dead_before = np.zeros(B * N, dtype=bool)
    saw_dead_step = saw_end_with_dead = False
    ends = [0] * B
    for _ in range(200):
        actions = np.concatenate([pol.act(p.sim)[0] for pol, p in zip(policies, pars, strict=True)]).astype(np.float32)
        actions[dead_before] = np.nan  # destroyed agents' actions must be ignored
        obs, reward, dones, infos = venv.step(actions)
        n_obs, n_reward, n_dones, _ = native.step(actions)  # AgentVecEnv's black death gives the same transitions
        np.testing.assert_array_equal(obs, n_obs)
        np.testing.assert_array_equal(reward, n_reward)
        np.testing.assert_array_equal(dones.astype(bool), n_dones)
        for k, p in enumerate(pars):
            rows = slice(k * N, (k + 1) * N)
            was_dead = dead_before[rows]
            if dones[rows].any():
                assert dones[rows].all()  # the env's end is every slot's end
                ends[k] += 1
                saw_end_with_dead |= bool(was_dead.any())
                assert p.agents == p.possible_agents and p.sim.t[0] == 0  # auto-reset: a fresh episode
                assert (np.abs(obs[rows]).sum(1) > 0).all()
                for i in np.flatnonzero(was_dead):
                    np.testing.assert_array_equal(infos[k * N + i]["terminal_observation"], 0.0)
                    assert reward[k * N + i] == 0.0
                dead_before[rows] = False
            else:
                alive = np.array([a in p.agents for a in p.possible_agents])
                saw_dead_step |= bool((~alive & ~was_dead).any())
                assert (obs[rows][~alive] == 0).all()  # destroyed this step or before: zeros
                assert (reward[rows][was_dead] == 0).all()
                dead_before[rows] = ~alive
    assert saw_dead_step and saw_end_with_dead and min(ends) >= 1


def test_stock_black_death_never_ends_the_episode():
    """SuperSuit 3.11.0's ``black_death_v3``: the ended env is never reported done, and the next step raises."""
    kwargs = dict(AII_SMALL, max_cycles=3)
    par = get_entry("aii").load_module().parallel_env(**kwargs)
    stock = supersuit.concat_vec_envs_v1(supersuit.pettingzoo_env_to_vec_env_v1(supersuit.black_death_v3(par)), 1,
                                         num_cpus=0, base_class="stable_baselines3")
    fixed = supersuit_vec_env("aii", 1, **kwargs)
    stock.reset()
    fixed.reset()
    actions = np.zeros((stock.num_envs, 3), dtype=np.float32)
    for t in range(1, 4):
        assert not stock.step(actions)[2].any()
        assert fixed.step(actions)[2].all() == (t == 3)
    with pytest.raises(RuntimeError, match="no live agents"):
        stock.step(actions)


def test_stock_concat_vec_env_cannot_be_seeded():
    """SuperSuit 3.9.3-3.11.0 with SB3 2.9: the SB3 vector env has no working ``seed`` (the recipe's second fix)."""
    par = get_entry("hct").load_module().parallel_env(**HCT_SMALL)
    stock = supersuit.concat_vec_envs_v1(supersuit.pettingzoo_env_to_vec_env_v1(supersuit.black_death_v3(par)), 1,
                                         num_cpus=0, base_class="stable_baselines3")
    with pytest.raises(AttributeError, match="'ConcatVecEnv' object has no attribute 'seed'"):
        stock.seed(0)
    fixed = supersuit_vec_env("hct", 1, **HCT_SMALL)
    assert fixed.seed(0) == [0] * HCT_SMALL["n_workers"]
    np.testing.assert_array_equal(fixed.reset()[0], par.reset(seed=0)[0]["worker_0"])


def test_bad_arguments():
    with pytest.raises(ValueError, match="unknown env"):
        supersuit_vec_env("mpe", 2)
    with pytest.raises(ValueError, match="n_envs"):
        supersuit_vec_env("aii", 0)
    with pytest.raises(ValueError, match="max_cycles"):
        supersuit_vec_env("aii", 1, max_cycles=0)
