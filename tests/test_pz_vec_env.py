"""ParallelAgentVecEnv: slot layout, team reward, auto-reset, truncation, seeding, the action map, discrete
actions (the shift by ``start``, the accepted forms, bad ones), bad input, agents that leave early, and SB3 PPO
with the baselines' policy, on a tiny hand-written ParallelEnv (always) and on MPE2's simple_spread, continuous
and discrete (the latter step by step against ``BatchedSpreadVecEnv``; only where mpe2 is installed: CI may not
install it)."""

from __future__ import annotations

import re

import gymnasium
import numpy as np
import pytest
from pettingzoo import ParallelEnv

from baselines.agent_obs import AgentDictObs
from baselines.pz_vec_env import ParallelAgentVecEnv, action_map
from baselines.spread_batched import BatchedSpreadVecEnv
from tests.helpers import benchmark_module

pytestmark = pytest.mark.usefixtures("one_torch_thread")

LOW = np.array([0.0, -2.0], np.float32)
HIGH = np.array([1.0, 2.0], np.float32)


class TinyEnv(ParallelEnv):
    """3 agents; observation ``[copy id, agent index, t, random draw]``; agent ``i`` earns ``i + 1`` a step.

    Episodes last ``length`` steps and end by truncation; with ``leave_at``, agent_2 terminates at that step
    (and leaves the env) while the others go on; with ``terminate``, the episode ends by termination instead.
    ``received`` logs the actions of every step (as arrays), ``sent`` as they were passed.
    """

    metadata = {"name": "tiny_v0"}
    copies = 0

    def __init__(self, length=4, leave_at=None, terminate=False, obs_space=None, act_space=None, with_state=False):
        self.possible_agents = ["agent_0", "agent_1", "agent_2"]
        self.agents = []
        self.length, self.leave_at, self.terminate = length, leave_at, terminate
        self.copy_id = TinyEnv.copies
        TinyEnv.copies += 1
        obs = gymnasium.spaces.Box(-np.inf, np.inf, (4,), np.float32)
        act = gymnasium.spaces.Box(LOW, HIGH, dtype=np.float32)
        self._obs_spaces = {a: obs for a in self.possible_agents}
        self._act_spaces = {a: act for a in self.possible_agents}
        if obs_space is not None:
            self._obs_spaces["agent_1"] = obs_space
        if act_space is not None:
            self._act_spaces["agent_1"] = act_space
        if with_state:
            self.state_space = gymnasium.spaces.Box(-np.inf, np.inf, (2,), np.float32)
        self.rng = np.random.default_rng()
        self.received: list[dict] = []
        self.sent: list[dict] = []

    def observation_space(self, agent):
        return self._obs_spaces[agent]

    def action_space(self, agent):
        return self._act_spaces[agent]

    def state(self):
        return np.array([self.copy_id, self.t], np.float32)

    def _obs(self):
        return {a: np.array([self.copy_id, int(a[-1]), self.t, self.draw], np.float32) for a in self.agents}

    def reset(self, seed=None, options=None):
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.agents = list(self.possible_agents)
        self.t = 0
        self.draw = float(self.rng.random())
        return self._obs(), {a: {"reset": True} for a in self.agents}

    def step(self, actions):
        assert set(actions) == set(self.agents), (actions, self.agents)
        self.received.append({a: np.array(v) for a, v in actions.items()})
        self.sent.append(dict(actions))
        self.t += 1
        self.draw = float(self.rng.random())
        rewards = {a: float(int(a[-1]) + 1) for a in self.agents}
        end = self.t >= self.length
        term = {a: end and self.terminate for a in self.agents}
        trunc = {a: end and not self.terminate for a in self.agents}
        if self.leave_at is not None and self.t == self.leave_at and "agent_2" in self.agents:
            term["agent_2"] = True
        obs = self._obs()
        infos = {a: {"t": self.t} for a in self.agents}
        self.agents = [a for a in self.agents if not (term[a] or trunc[a])]
        return obs, rewards, term, trunc, infos


def tiny(n_envs=2, **kwargs):
    return ParallelAgentVecEnv(lambda: TinyEnv(**kwargs), n_envs=n_envs)


def zeros(venv):
    return np.zeros((venv.num_envs, venv.act_dim), np.float32)


# ----------------------------------------------------------------------------------------- hand-written env
def test_slot_layout_and_spaces():
    venv = tiny(n_envs=3)
    assert venv.num_envs == 9 and venv.n_agents == 3
    assert venv.observation_space == gymnasium.spaces.Box(-np.inf, np.inf, (4,), np.float32)
    assert venv.action_space == gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float32)
    obs = venv.reset()
    assert obs.shape == (9, 4) and obs.dtype == np.float32
    for b in range(3):
        for i in range(3):
            assert obs[b * 3 + i, 0] == venv.envs[b].copy_id and obs[b * 3 + i, 1] == i
    assert venv.reset_infos[4] == {"reset": True}


@pytest.mark.parametrize("team_reward, expected", [("sum", 6.0), ("mean", 2.0)])
def test_team_reward(team_reward, expected):
    venv = ParallelAgentVecEnv(lambda: TinyEnv(), n_envs=2, team_reward=team_reward)
    venv.reset()
    _, rewards, dones, infos = venv.step(zeros(venv))
    np.testing.assert_array_equal(rewards, np.full(6, expected, np.float32))
    assert rewards.dtype == np.float32 and not dones.any()
    assert [info["agent_reward"] for info in infos[:3]] == [1.0, 2.0, 3.0]
    assert all(info["alive"] for info in infos)


def test_auto_reset_terminal_observation_and_truncation():
    venv = tiny(n_envs=2, length=3, with_state=True)
    venv.reset()
    for _ in range(2):
        _, _, dones, infos = venv.step(zeros(venv))
        assert not dones.any() and "terminal_observation" not in infos[0]
    obs, _, dones, infos = venv.step(zeros(venv))
    assert dones.all() and venv.episodes == 2 and venv.env_steps == 6
    for slot in range(6):
        b, i = divmod(slot, 3)
        terminal = infos[slot]["terminal_observation"]
        assert terminal[1] == i and terminal[2] == 3  # the last step's own observation
        assert obs[slot, 2] == 0  # already the next episode's first observation
        assert infos[slot]["TimeLimit.truncated"] is True  # a time limit: SB3 bootstraps from it
        np.testing.assert_array_equal(infos[slot]["terminal_state"], [venv.envs[b].copy_id, 3])
    np.testing.assert_array_equal(venv.state()[:, 1], [0, 0])  # the env's own state(), after the reset


def test_termination_is_not_a_truncation():
    venv = tiny(n_envs=1, length=2, terminate=True)
    venv.reset()
    venv.step(zeros(venv))
    _, _, dones, infos = venv.step(zeros(venv))
    assert dones.all() and all(info["TimeLimit.truncated"] is False for info in infos)


def test_state_falls_back_to_concatenated_observations():
    venv = tiny(n_envs=2)
    obs = venv.reset()
    state = venv.state()
    assert venv.state_space.shape == (12,) and state.shape == (2, 12) and state.dtype == np.float32
    np.testing.assert_array_equal(state[1], obs[3:6].reshape(-1))
    wrapped = AgentDictObs(venv, with_state=True)
    d = wrapped.reset()
    assert d["state"].shape == (6, 12) and d["agent"][:, 0].tolist() == [0, 1, 2, 0, 1, 2]


def test_seeding_replays_the_seeded_env():
    venv = tiny(n_envs=3, length=2)
    venv.seed(10)
    obs = venv.reset()
    steps = [venv.step(zeros(venv))[0] for _ in range(3)]  # through an auto-reset
    for b in range(3):
        ref = TinyEnv(length=2)
        ref_obs, _ = ref.reset(seed=10 + b)  # env b: seed s + b, not s + b * N
        assert obs[b * 3, 3] == ref_obs["agent_0"][3]
        draws = []
        for _ in range(3):
            o, *_ = ref.step({a: LOW for a in ref.agents})
            draws.append(o["agent_0"][3])
            if not ref.agents:
                o, _ = ref.reset()  # unseeded: the env's generator goes on
                draws[-1] = o["agent_0"][3]
        assert [s[b * 3, 3] for s in steps] == draws
    again = tiny(n_envs=3, length=2)
    again.seed(10)
    np.testing.assert_array_equal(again.reset()[:, 1:], obs[:, 1:])  # (column 0: each copy's own id)
    assert again.reset()[0, 3] != obs[0, 3]  # a seed is used once


def test_action_map():
    a = np.array([[-1.0, -1.0], [1.0, 1.0], [0.0, 0.5], [-7.0, 9.0]], np.float32)
    np.testing.assert_allclose(action_map(a, LOW, HIGH), [[0, -2], [1, 2], [0.5, 1.0], [0, 2]])
    venv = tiny(n_envs=1)
    venv.reset()
    venv.step(np.array([[-1, -1], [0, 0], [1, 0.5]], np.float32))
    got = venv.envs[0].received[-1]
    np.testing.assert_allclose(got["agent_0"], [0, -2])
    np.testing.assert_allclose(got["agent_1"], [0.5, 0])
    np.testing.assert_allclose(got["agent_2"], [1, 1])
    assert got["agent_0"].dtype == np.float32


def test_agents_must_share_spaces():
    other_obs = gymnasium.spaces.Box(-np.inf, np.inf, (5,), np.float32)
    with pytest.raises(ValueError, match="share one observation space.*'agent_1'"):
        tiny(obs_space=other_obs)
    other_act = gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float32)
    with pytest.raises(ValueError, match="share one action space.*'agent_1'"):
        tiny(act_space=other_act)


def test_bad_spaces_and_arguments():
    with pytest.raises(ValueError, match="Box or Discrete action spaces, got MultiDiscrete"):
        ParallelAgentVecEnv(_multi_discrete, n_envs=1)
    with pytest.raises(ValueError, match="Box observation spaces, got Discrete"):
        ParallelAgentVecEnv(_discrete_obs, n_envs=1)
    with pytest.raises(ValueError, match="finite bounds"):
        ParallelAgentVecEnv(_unbounded, n_envs=1)
    with pytest.raises(ValueError, match="n_envs"):
        tiny(n_envs=0)
    with pytest.raises(ValueError, match="team_reward"):
        ParallelAgentVecEnv(lambda: TinyEnv(), n_envs=1, team_reward="max")


def _multi_discrete():
    env = TinyEnv()
    env._act_spaces = {a: gymnasium.spaces.MultiDiscrete([3, 3]) for a in env.possible_agents}
    return env


def _discrete_obs():
    env = TinyEnv()
    env._obs_spaces = {a: gymnasium.spaces.Discrete(5) for a in env.possible_agents}
    return env


def _unbounded():
    env = TinyEnv()
    env._act_spaces = {a: gymnasium.spaces.Box(-np.inf, np.inf, (2,), np.float32) for a in env.possible_agents}
    return env


def test_bad_actions():
    venv = tiny(n_envs=2)
    venv.reset()
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((6, 3), np.float32))
    bad = zeros(venv)
    bad[4, 1] = np.nan
    with pytest.raises(ValueError, match="finite"):
        venv.step(bad)
    with pytest.raises(RuntimeError, match="step_async"):
        venv.step_wait()
    assert venv.env_steps == 0


def test_agent_that_leaves_early():
    venv = tiny(n_envs=1, length=4, leave_at=2)
    venv.reset()
    venv.step(zeros(venv))
    obs, rewards, dones, infos = venv.step(zeros(venv))  # agent_2 terminates in this step
    assert rewards[2] == 6.0 and obs[2, 2] == 2 and not dones.any()  # its own last step
    assert [i["alive"] for i in infos] == [True, True, False] and venv.alive_mask().tolist() == [True, True, False]
    nan = zeros(venv)
    nan[2] = np.nan  # ignored: the agent has left
    obs, rewards, dones, infos = venv.step(nan)
    assert set(venv.envs[0].received[-1]) == {"agent_0", "agent_1"}
    assert rewards.tolist() == [3.0, 3.0, 0.0] and not obs[2].any() and infos[2]["agent_reward"] == 0.0
    _, _, dones, infos = venv.step(zeros(venv))
    assert dones.all()
    assert [i["TimeLimit.truncated"] for i in infos] == [True, True, False]
    assert venv.alive_mask().all()  # the next episode has all three


def discrete_tiny(n_envs=2, n=4, start=-1, **kwargs):
    """``tiny`` with every agent's action space ``Discrete(n, start)``."""
    def make():
        env = TinyEnv(**kwargs)
        env._act_spaces = {a: gymnasium.spaces.Discrete(n, start=start) for a in env.possible_agents}
        return env

    return ParallelAgentVecEnv(make, n_envs=n_envs)


def test_discrete_actions_are_shifted_by_start():
    """``Discrete(4, start=-1)`` agents: ``Discrete(4)`` slots (act_dim 1, as SB3's get_action_dim); slot action
    ``k`` reaches the env as the Python int ``k - 1``, from ``(B*N,)``, ``(B*N, 1)`` or ``(B, N)`` actions,
    integers or whole-number floats."""
    from stable_baselines3.common.preprocessing import get_action_dim

    venv = discrete_tiny()
    assert venv.action_space == gymnasium.spaces.Discrete(4) and venv.action_space.start == 0
    assert venv.act_dim == get_action_dim(venv.action_space) == 1
    assert venv.env_action_space == gymnasium.spaces.Discrete(4, start=-1)
    venv.reset()
    k = np.array([0, 1, 2, 3, 3, 0])
    for form in (k, k.reshape(6, 1).astype(np.float32), k.reshape(2, 3).astype(np.uint8)):
        venv.step(form)
        for b in range(2):
            sent = venv.envs[b].sent[-1]
            assert sent == {f"agent_{i}": int(k[3 * b + i]) - 1 for i in range(3)}
            assert {type(v) for v in sent.values()} == {int}
    assert venv.env_steps == 6
    mpe_like = discrete_tiny(n_envs=1, n=5, start=0)
    mpe_like.reset()
    mpe_like.step(np.array([4, 0, 2]))
    assert mpe_like.envs[0].sent[-1] == {"agent_0": 4, "agent_1": 0, "agent_2": 2}


def test_bad_discrete_actions_step_no_env():
    venv = discrete_tiny()
    obs = venv.reset()
    allowed = r"integers in 0 \.\. 3 \(env action -1 \+ k\), got "
    for value, slot, shown in ((4, 4, "4"), (-1, 0, "-1"), (1.5, 5, "1.5"), (np.nan, 1, "nan"), (-np.inf, 3, "-inf"),
                               (1e20, 2, "1e+20")):
        actions = np.zeros(6, np.float64 if isinstance(value, float) else np.int64)
        actions[slot] = value
        b, i = divmod(slot, 3)
        with pytest.raises(ValueError, match=allowed + re.escape(shown) + rf" in slot {slot} \(agent {i} of env {b}\)"):
            venv.step(actions)
    for bad in (np.zeros(6, complex), np.zeros(6, bool), np.full(6, "1"), np.array([0, 1, 2, 3, None, 0])):
        with pytest.raises(ValueError, match="real numbers"):
            venv.step(bad)
    for shape in ((6, 4), (3,), (2, 3, 1)):
        with pytest.raises(ValueError, match=r"shape \(6,\) \(one integer per slot\), \(6, 1\) or \(2, 3\)"):
            venv.step(np.zeros(shape, np.int64))
    assert venv.env_steps == 0 and all(not env.received and env.t == 0 for env in venv.envs)
    obs_after, *_ = venv.step(np.zeros(6, np.int64))  # and it still steps: one step from the reset
    np.testing.assert_array_equal(obs_after[:, 2], obs[:, 2] + 1)


def test_discrete_action_of_an_agent_that_has_left_is_ignored():
    venv = discrete_tiny(n_envs=1, length=4, leave_at=1)
    venv.reset()
    venv.step(np.array([0, 1, 2]))  # agent_2 leaves in this step
    assert venv.alive_mask().tolist() == [True, True, False]
    for ignored in (np.nan, 99.0, -3.0):
        venv.step(np.array([3.0, 2.0, ignored]))
        assert venv.envs[0].sent[-1] == {"agent_0": 2, "agent_1": 1}
    with pytest.raises(ValueError, match=r"got 99 in slot 1 \(agent 1 of env 0\)"):
        venv.step(np.array([0, 99, 0]))  # a live agent's is checked


@pytest.mark.parametrize("critic, discrete", [("obs", False), ("state", False), ("state", True)])
def test_ppo_learns_on_the_tiny_env(critic, discrete):
    from baselines.agent_policy import AgentMLPPolicy
    from cg_agent.ppo import DualClipPPO

    venv = discrete_tiny(n_envs=4, length=5) if discrete else ParallelAgentVecEnv(lambda: TinyEnv(length=5), n_envs=4)
    model = DualClipPPO(AgentMLPPolicy, AgentDictObs(venv, with_state=critic == "state"), n_steps=16,
                        batch_size=48, n_epochs=1, dual_clip=None, policy_kwargs=dict(hidden=[16], critic=critic),
                        seed=0, device="cpu")
    model.learn(total_timesteps=2 * 12 * 16)
    assert model.num_timesteps == 384 and venv.episodes > 0


# ----------------------------------------------------------------------------------------- MPE2 simple_spread
@pytest.fixture(scope="module")
def spread():
    pytest.importorskip("mpe2")
    return benchmark_module("positive_control_spread")


def test_spread_slots_truncation_and_state(spread):
    factory, _ = spread.spread_factory()
    venv = ParallelAgentVecEnv(factory, n_envs=2)
    assert venv.observation_space.shape == (18,) and venv.action_space.shape == (5,)
    assert venv.state_space.shape == (54,)
    venv.seed(3)
    obs = venv.reset()
    ref = factory()
    ref_obs, _ = ref.reset(seed=4)  # env 1
    for i, agent in enumerate(ref.possible_agents):
        np.testing.assert_array_equal(obs[3 + i], ref_obs[agent])
    np.testing.assert_array_equal(venv.state()[1], ref.state())
    rng = np.random.default_rng(0)
    for t in range(25):
        a = rng.uniform(-1, 1, (6, 5)).astype(np.float32)
        obs, rewards, dones, infos = venv.step(a)
        ref_obs, ref_rew, *_ = ref.step({ag: (a[3 + i] + 1) / 2 for i, ag in enumerate(ref.possible_agents)})
        assert rewards[3] == pytest.approx(sum(ref_rew.values()), rel=1e-6)
        assert dones.all() == (t == 24)
    assert all(info["TimeLimit.truncated"] for info in infos)  # MPE's max_cycles is a time limit
    for i, agent in enumerate(ref.possible_agents):
        np.testing.assert_allclose(infos[3 + i]["terminal_observation"], ref_obs[agent], rtol=1e-6)


def test_spread_cited_convention_identity(spread):
    """2 * (sum of mpe2's rewards, local_ratio 0.5) - N == the cited per-step reward, computed from the world."""
    factory, _ = spread.spread_factory()
    env = factory()
    env.reset(seed=0)
    world = env.unwrapped.world
    scenario = env.unwrapped.scenario
    rng = np.random.default_rng(1)
    world.agents[1].state.p_pos = world.agents[0].state.p_pos + 0.05  # a collision from the first step
    collided = False
    for _ in range(25):
        _, rew, *_ = env.step({a: rng.uniform(0, 1, 5).astype(np.float32) for a in env.agents})
        agents = world.agents
        g = -sum(min(np.linalg.norm(a.state.p_pos - lm.state.p_pos) for a in agents) for lm in world.landmarks)
        # the 2017 MPE scenario: every agent counts all agents it touches, itself included
        cited = sum(g - sum(scenario.is_collision(a, me) for a in agents) for me in agents)
        collided |= any(scenario.is_collision(a, b) for a in agents for b in agents if a is not b)
        assert float(spread.cited_return(sum(rew.values()), length=1)) == pytest.approx(cited, rel=1e-9)
    assert collided
    env.close()


@pytest.mark.parametrize("method", ["ippo", "mappo"])
def test_spread_ppo_with_the_baseline_config(spread, method):
    from stable_baselines3.common.vec_env import VecMonitor

    from baselines.train import make_baseline_model

    cfg = spread.make_config(method, seed=0, n_envs=2)
    assert cfg.ppo.n_steps == 50 and cfg.ppo.batch_size == 75 and cfg.ppo.dual_clip is None
    factory, _ = spread.spread_factory()
    venv = ParallelAgentVecEnv(factory, n_envs=2)
    model = make_baseline_model(cfg, VecMonitor(AgentDictObs(venv, with_state=method == "mappo")))
    venv.seed(0)
    model.learn(total_timesteps=300)
    assert model.num_timesteps == 300 and venv.episodes == 4 and len(model.ep_info_buffer) == 12

    def policy(obs, _venv):
        return model.predict(obs, deterministic=True)[0]

    returns = spread.run_episodes(policy, factory, episodes=2, with_state=method == "mappo")
    assert returns.shape == (2,) and np.isfinite(returns).all() and (returns < 0).all()


def discrete_spread(spread, n_envs):
    factory, _ = spread.spread_factory(continuous_actions=False)
    return ParallelAgentVecEnv(factory, n_envs=n_envs)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_spread_discrete_equals_the_batched_env(spread, seed):
    """mpe2's discrete simple_spread through ParallelAgentVecEnv and ``BatchedSpreadVecEnv(continuous_actions=False)``,
    seeded alike and given the same moves (in each accepted form), agree step by step through the time limit and
    the auto-reset: observations, rewards, dones and terminal infos."""
    venv, batched = discrete_spread(spread, 2), BatchedSpreadVecEnv(n_envs=2, continuous_actions=False)
    assert venv.action_space == batched.action_space == gymnasium.spaces.Discrete(5)
    venv.seed(seed)
    batched.seed(seed)
    np.testing.assert_allclose(venv.reset(), batched.reset(), rtol=0, atol=1e-5)
    rng = np.random.default_rng(seed)
    forms = (lambda k: k, lambda k: k.reshape(6, 1).astype(np.float32), lambda k: k.reshape(2, 3).astype(np.int32))
    for t in range(28):
        moves = rng.integers(0, 5, 6)
        (obs, rew, done, infos), (b_obs, b_rew, b_done, b_infos) = (env.step(forms[t % 3](moves))
                                                                    for env in (venv, batched))
        np.testing.assert_allclose(obs, b_obs, rtol=0, atol=1e-5, err_msg=f"step {t}")
        np.testing.assert_allclose(rew, b_rew, rtol=0, atol=1e-5, err_msg=f"step {t}")
        assert done.tolist() == b_done.tolist() == [t == 24] * 6
        for info, b_info in zip(infos, b_infos, strict=True):
            assert set(info) == set(b_info)
            if done[0]:
                assert info["TimeLimit.truncated"] is b_info["TimeLimit.truncated"] is True
                for key in ("terminal_observation", "terminal_state"):
                    np.testing.assert_allclose(info[key], b_info[key], rtol=0, atol=1e-5)
        np.testing.assert_allclose(venv.state(), batched.state(), rtol=0, atol=1e-5)
    assert venv.episodes == batched.episodes == 2 and venv.env_steps == batched.env_steps == 56


def test_spread_bad_discrete_actions_step_no_env(spread):
    venv = discrete_spread(spread, 2)
    assert venv.action_space == gymnasium.spaces.Discrete(5) and venv.act_dim == 1
    venv.seed(0)
    obs = venv.reset()
    for bad, shown in ((5, "5.0"), (-1, "-1.0"), (2.5, "2.5"), (np.nan, "nan")):
        actions = np.full(6, 4.0)  # "up" elsewhere: a step would move every agent
        actions[4] = bad
        with pytest.raises(ValueError, match=rf"integers in 0 \.\. 4, got {shown} in slot 4 \(agent 1 of env 1\)"):
            venv.step(actions)
    with pytest.raises(ValueError, match="real numbers"):
        venv.step(np.ones(6, bool))
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.ones((6, 5), np.float32))  # continuous-shaped
    assert venv.env_steps == 0 and [env.unwrapped.steps for env in venv.envs] == [0, 0]
    np.testing.assert_array_equal(venv.state(), obs.reshape(2, 54))  # mpe2's world as it was reset
    moved, *_ = venv.step(np.full(6, 4))
    assert (moved[:, 1] > 0).all()  # "up" sets every agent's y velocity: it steps now
