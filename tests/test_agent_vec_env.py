"""AgentVecEnv: slot order, auto-reset, agreement with the PettingZoo env, black-death masking, SB3 PPO, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.agent_vec_env import AgentVecEnv
from cg_envs import get_entry
from cg_envs.core.aii_sim import AIIConfig, AIISim
from cg_envs.policies import ScriptedHCT

AII_SMALL = dict(n_hunters=6, n_invaders=2, n_landmarks=3)
HCT_SMALL = dict(n_workers=10, n_cargos=2)


def test_slot_order_observations_actions_state():
    venv = AgentVecEnv("aii", n_envs=3, **AII_SMALL)
    B, N = 3, 6
    assert venv.num_envs == B * N
    assert venv.observation_space.shape == (venv.sim.obs_dim,) and venv.observation_space.dtype == np.float32
    assert venv.action_space.shape == (3,) and venv.action_space.dtype == np.float32
    venv.seed(0)
    obs = venv.reset()
    expected = venv.sim.observations()
    assert obs.shape == (B * N, venv.sim.obs_dim) and obs.dtype == np.float32
    for b in range(B):
        for i in range(N):
            np.testing.assert_array_equal(obs[b * N + i], expected[b, i])
    assert not np.array_equal(obs[0], obs[1])  # distinct agents, not one row repeated

    # an action in slot b * N + i moves agent i of env b and nobody else
    actions = np.zeros((B * N, 3), dtype=np.float32)
    actions[1 * N + 2] = [1.0, 0.0, 0.0]
    obs, reward, dones, infos = venv.step(actions)
    moved = np.abs(venv.sim.hunter_vel).sum(-1) > 0
    assert np.argwhere(moved).tolist() == [[1, 2]]
    np.testing.assert_array_equal(obs.reshape(B, N, -1), venv.sim.observations())
    assert reward.shape == (B * N,) and reward.dtype == np.float32
    assert dones.shape == (B * N,) and dones.dtype == bool and not dones.any()
    assert [info["alive"] for info in infos] == [True] * (B * N) and venv.alive_mask().all()
    np.testing.assert_array_equal(venv.state(), venv.sim.state())
    assert venv.state().shape == (B, venv.sim.state_dim)


def test_auto_reset_terminal_observation_and_fresh_episode():
    kwargs = dict(AII_SMALL, max_cycles=5)
    venv = AgentVecEnv("aii", n_envs=2, **kwargs)
    twin = AIISim(AIIConfig(**kwargs), n_envs=2)  # the same episodes stepped by hand
    venv.seed(11)
    venv.reset()
    twin.reset(seed=11)
    rng = np.random.default_rng(0)
    for t in range(1, 6):
        actions = rng.uniform(-1, 1, (12, 3)).astype(np.float32)
        obs, reward, dones, infos = venv.step(actions)
        result = twin.step(actions.reshape(2, 6, 3))
        if t < 5:
            assert not dones.any() and all("terminal_observation" not in info for info in infos)
    assert dones.all() and result.terminated.all()  # the time limit ends both envs on step 5
    last = twin.observations()
    for s, info in enumerate(infos):
        np.testing.assert_array_equal(info["terminal_observation"], last[s // 6, s % 6])
        assert info["is_success"] is True and info["TimeLimit.truncated"] is False and info["alive"] is True
    np.testing.assert_array_equal(reward, np.repeat(result.reward, 6).astype(np.float32))
    twin.reset_slots(np.arange(2))
    np.testing.assert_array_equal(obs, twin.observations().reshape(12, -1))
    assert (obs[:, 6] == 0).all()  # time fraction of a fresh episode
    assert not np.array_equal(obs, last.reshape(12, -1))


def _aii_random(rng):
    def act(venv):
        return rng.uniform(-1, 1, (venv.num_envs, venv.sim.act_dim)).astype(np.float32)

    return act


def _hct_scripted_nan_for_dead():
    policy = ScriptedHCT()

    def act(venv):
        actions = policy.act(venv.sim).reshape(venv.num_envs, -1)
        actions[~venv.alive_mask()] = np.nan  # destroyed agents' actions must be ignored
        return actions

    return act


@pytest.mark.parametrize(
    "env, kwargs, make_policy, steps",
    [
        pytest.param("aii", dict(AII_SMALL, max_cycles=60), lambda: _aii_random(np.random.default_rng(1)), 130,
                     id="aii-random"),
        pytest.param("hct", dict(HCT_SMALL, max_cycles=90), _hct_scripted_nan_for_dead, 130, id="hct-scripted"),
    ],
)
def test_same_transitions_as_parallel_env(env, kwargs, make_policy, steps):
    """Env b of an AgentVecEnv seeded s replays ``parallel_env().reset(seed=s + b)``, across episode ends."""
    B, seed = 2, 5
    venv = AgentVecEnv(env, n_envs=B, **kwargs)
    venv.seed(seed)
    obs = venv.reset()
    pars = [get_entry(env).load_module().parallel_env(**kwargs) for _ in range(B)]
    par_obs = [p.reset(seed=seed + b)[0] for b, p in enumerate(pars)]
    N, zeros = venv.n_agents, np.zeros(venv.sim.obs_dim, dtype=np.float32)
    policy = make_policy()
    ends, deaths = [0] * B, 0
    for _ in range(steps):
        for b, p in enumerate(pars):
            for i, a in enumerate(p.possible_agents):
                np.testing.assert_array_equal(obs[b * N + i], par_obs[b].get(a, zeros))
            np.testing.assert_array_equal(venv.state()[b], p.state())
        actions = policy(venv)
        obs, reward, dones, infos = venv.step(actions)
        for b, p in enumerate(pars):
            acting = list(p.agents)
            p_actions = {a: actions[b * N + p.agent_name_mapping[a]] for a in acting}
            p_obs, p_rew, p_term, p_trunc, p_info = p.step(p_actions)
            ended = not p.agents
            deaths += sum(p_term.values()) if not ended else 0
            for i, a in enumerate(p.possible_agents):
                s = b * N + i
                assert reward[s] == (np.float32(p_rew[a]) if a in acting else 0.0)
                assert dones[s] == ended
                if ended:
                    np.testing.assert_array_equal(infos[s]["terminal_observation"], p_obs.get(a, zeros))
                    assert infos[s]["is_success"] == p_info[acting[0]]["is_success"]
                    assert infos[s]["TimeLimit.truncated"] is False
            assert not any(p_trunc.values())
            if ended:
                ends[b] += 1
                par_obs[b] = p.reset()[0]  # unseeded: the env's generator continues, as in the auto-reset
            else:
                par_obs[b] = p_obs
            assert [infos[b * N + i]["alive"] for i in range(N)] == [a in p.agents for a in p.possible_agents]
    assert min(ends) >= 1
    if env == "hct":
        assert deaths > 0  # deliveries destroyed workers before an episode end


def test_destroyed_workers_are_masked():
    """Scripted HCT: carriers of a delivered cargo read zeros and get no reward, and the env keeps running."""
    B, N = 2, 10
    venv = AgentVecEnv("hct", n_envs=B, **HCT_SMALL)
    venv.seed(3)
    venv.reset()
    policy = ScriptedHCT()
    saw_death = saw_masked_reward = False
    for _ in range(150):
        alive_before = venv.alive_mask()
        actions = policy.act(venv.sim).reshape(B * N, 2)
        actions[~alive_before] = np.inf
        obs, reward, dones, infos = venv.step(actions)
        alive_after = venv.alive_mask()
        assert [info["alive"] for info in infos] == alive_after.tolist()
        team = reward.reshape(B, N).max(1)  # some agent of each env is alive, so the max is the team reward
        for b in range(B):
            rows = slice(b * N, (b + 1) * N)
            was_dead, died = ~alive_before[rows], alive_before[rows] & ~alive_after[rows]
            assert (reward[rows][was_dead] == 0).all()
            assert (reward[rows][alive_before[rows]] == team[b]).all()  # the dying still earn their step
            saw_death |= bool(died.any())
            saw_masked_reward |= bool(was_dead.any() and team[b] > 0)
            if dones[rows].all():
                assert alive_after[rows].all()
                for s in np.flatnonzero(was_dead) + b * N:
                    assert not infos[s]["terminal_observation"].any()
                continue
            assert not dones[rows].any()
            assert not obs[rows][~alive_after[rows]].any() and obs[rows][alive_after[rows]].any(axis=1).all()
        if dones[:N].all():
            assert infos[0]["is_success"] is True  # env 0 delivered every cargo
            break
    else:
        pytest.fail("env 0 did not finish its episode")
    assert saw_death and saw_masked_reward


def test_seed_then_reset():
    venv = AgentVecEnv("hct", n_envs=2, **HCT_SMALL)
    venv.seed(4)
    first = venv.reset()
    venv.seed(4)
    np.testing.assert_array_equal(venv.reset(), first)
    again = venv.reset()  # the seed is used once: the generators continue
    assert not np.array_equal(again, first)
    single = AgentVecEnv("hct", n_envs=1, **HCT_SMALL)
    single.seed(5)
    np.testing.assert_array_equal(single.reset(), first[10:])  # env 1 of seed 4 is seed 5


@pytest.mark.filterwarnings("ignore:You have specified a mini-batch size")  # 480 samples, batch 64: intended
def test_sb3_ppo_runs(one_torch_thread):
    from stable_baselines3 import PPO

    venv = AgentVecEnv("aii", n_envs=2, max_cycles=20)
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=64, seed=0)
    model.learn(200)
    assert model.num_timesteps >= 200
    assert venv.get_attr("n_agents", [0, 1]) == [15, 15] and venv.env_is_wrapped(object) == [False] * 30


def test_bad_input():
    with pytest.raises(ValueError, match=r"unknown env 'mpe'.*\['aii', 'hct'\]"):
        AgentVecEnv("mpe")
    with pytest.raises(ValueError, match="unknown argument.*n_hunterz"):
        AgentVecEnv("aii", n_hunterz=3)
    with pytest.raises(ValueError, match="max_cycles"):
        AgentVecEnv("hct", max_cycles=0)
    with pytest.raises(ValueError, match="n_envs"):
        AgentVecEnv("aii", n_envs=0)
    venv = AgentVecEnv("aii", n_envs=2, **AII_SMALL)
    with pytest.raises(RuntimeError, match="reset"):
        venv.step(np.zeros((12, 3)))
    venv.reset()
    with pytest.raises(RuntimeError, match="step_async"):
        venv.step_wait()
    with pytest.raises(ValueError, match=r"\(12, 3\)"):
        venv.step(np.zeros((12, 2)))
    bad = np.zeros((12, 3))
    bad[7, 1] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        venv.step(bad)
    obs, *_ = venv.step(np.zeros((2, 6, 3)))  # the env is still usable; (B, N, act_dim) is accepted too
    assert obs.shape == (12, venv.sim.obs_dim)
