"""BatchedSpreadVecEnv: step-by-step equality with MPE2's simple_spread through ParallelAgentVecEnv, continuous
and discrete actions (agents overlapping, through the time limit and the auto-reset; only where mpe2 is
installed: CI may not install it), and, always:
slots and spaces, one step computed by hand, reset ranges, the time limit and auto-reset, ``state()``, seeding,
``set_state``, bad input, discrete moves against their continuous equivalents, and PPO with the positive
control's config on it (and SB3's categorical policy on the discrete env)."""

from __future__ import annotations

import math

import gymnasium
import numpy as np
import pytest

from baselines.agent_obs import AgentDictObs
from baselines.pz_vec_env import ParallelAgentVecEnv
from baselines.spread_batched import MOVES, SPREAD_MODULES, BatchedSpreadVecEnv, import_mpe2_spread
from tests.helpers import benchmark_module

ATOL = 1e-5  # observations, rewards, terminal observations and states against mpe2 (float32 values)
WORLD_ATOL = 1e-9  # positions and velocities against mpe2's world (float64)


def zeros(venv):
    return np.zeros((venv.num_envs, venv.act_dim), np.float32)


def one_hot(moves):
    """The continuous actions that push as discrete ``moves`` do: +1 on the move's component, -1 elsewhere."""
    actions = -np.ones((len(moves), 5), np.float32)
    actions[np.arange(len(moves)), moves] = 1.0
    return actions


def far_apart(venv):
    """Agents and landmarks of every env on a wide grid (nobody within reach of anybody), at rest."""
    B, N = venv.n_envs, venv.n_agents
    agent_pos = np.zeros((B, N, 2))
    agent_pos[..., 0] = np.arange(N) * 1.5 - 1.5
    agent_pos[:, :, 1] = np.arange(B)[:, None] * 0.1
    landmark_pos = agent_pos + np.array([0.0, 0.4])
    return agent_pos, np.zeros((B, N, 2)), landmark_pos


@pytest.fixture(scope="module")
def script():
    """benchmarks/positive_control_spread.py as a module (its top level imports neither mpe2 nor torch)."""
    return benchmark_module("positive_control_spread")


# ----------------------------------------------------------------------------------------- without mpe2
def test_slots_spaces_and_counters():
    venv = BatchedSpreadVecEnv(n_envs=4)
    assert venv.num_envs == 12 and venv.n_agents == 3 and venv.n_landmarks == 3
    assert venv.obs_dim == 18 and venv.act_dim == 5
    assert venv.possible_agents == ["agent_0", "agent_1", "agent_2"]
    assert venv.observation_space == gymnasium.spaces.Box(-np.inf, np.inf, (18,), np.float32)
    assert venv.action_space == gymnasium.spaces.Box(-1.0, 1.0, (5,), np.float32)
    assert venv.env_action_space == gymnasium.spaces.Box(0.0, 1.0, (5,), np.float32)
    assert venv.state_space == gymnasium.spaces.Box(-np.inf, np.inf, (54,), np.float32)
    assert not venv.alive_mask().any()  # before the first reset, as ParallelAgentVecEnv
    obs = venv.reset()
    assert obs.shape == (12, 18) and obs.dtype == np.float32
    assert venv.alive_mask().all() and venv.reset_infos == [{}] * 12
    obs, rewards, dones, infos = venv.step(zeros(venv))
    assert rewards.shape == (12,) and rewards.dtype == np.float32 and dones.dtype == bool
    assert venv.env_steps == 4 and venv.episodes == 0
    for b in range(4):  # the team reward (sum over agents) is the same for the env's slots
        assert rewards[3 * b] == rewards[3 * b + 1] == rewards[3 * b + 2]
        team = sum(infos[3 * b + i]["agent_reward"] for i in range(3))
        assert rewards[3 * b] == pytest.approx(team, rel=1e-6)
    assert set(infos[0]) == {"agent_reward", "alive"} and all(info["alive"] for info in infos)
    big = BatchedSpreadVecEnv(n_envs=1, n_agents=5)
    assert big.obs_dim == 4 + 10 + 8 + 8 and big.state_space.shape == (5 * 30,)


def test_one_step_computed_by_hand():
    """Two agents in contact (one pushing right), landmarks apart: mpe2's formulas written out for scalars."""
    venv = BatchedSpreadVecEnv(n_envs=1, n_agents=2, local_ratio=0.25)
    p = [(0.0, 0.0), (0.2, 0.05)]
    v = [(0.1, -0.2), (0.0, 0.3)]
    lm = [(1.0, 1.0), (-0.5, 0.3)]
    venv.set_state(np.array([p]), np.array([v]), np.array([lm]))
    a = np.array([[0, -1, 1, -1, -1], [0, 0, 0, 0, 0.6]], np.float32)  # env actions [.5,0,1,0,0], [.5,.5,.5,.5,.8]
    obs, rewards, dones, infos = venv.step(a)
    u = [(5.0, 0.0), (0.0, 5 * (0.8 - 0.5))]
    d = math.dist(p[0], p[1])
    s = 1e-3 * math.log1p(math.exp(-(d - 0.3) / 1e-3))
    contact = [tuple(100 * (p[0][k] - p[1][k]) / d * s for k in range(2))]
    contact.append(tuple(-c for c in contact[0]))
    new_p = [tuple(p[i][k] + 0.1 * v[i][k] for k in range(2)) for i in range(2)]
    new_v = [tuple(0.75 * v[i][k] + 0.1 * (u[i][k] + contact[i][k]) for k in range(2)) for i in range(2)]
    np.testing.assert_allclose(venv.agent_pos[0], new_p, rtol=0, atol=1e-12)
    np.testing.assert_allclose(venv.agent_vel[0], new_v, rtol=0, atol=1e-6)  # float32 actions in u
    shared = -sum(min(math.dist(q, mark) for q in new_p) for mark in lm)
    touching = math.dist(*new_p) < 0.3
    assert touching
    agent_rewards = [0.75 * shared - 0.25 * 1.0] * 2
    assert [info["agent_reward"] for info in infos] == pytest.approx(agent_rewards, rel=1e-12)
    assert rewards.tolist() == pytest.approx([sum(agent_rewards)] * 2, rel=1e-6)
    for i, j in ((0, 1), (1, 0)):
        expected = [*new_v[i], *new_p[i], *(lm[0][k] - new_p[i][k] for k in range(2)),
                    *(lm[1][k] - new_p[i][k] for k in range(2)), *(new_p[j][k] - new_p[i][k] for k in range(2)), 0, 0]
        np.testing.assert_allclose(obs[i], expected, rtol=1e-6, atol=1e-6)
    assert not dones.any()


def test_reset_ranges():
    venv = BatchedSpreadVecEnv(n_envs=2000)
    venv.seed(0)
    obs = venv.reset().reshape(2000, 3, 18)
    for xy in (venv.agent_pos, venv.landmark_pos):
        assert (xy >= -1).all() and (xy < 1).all()
        assert xy.min() < -0.99 and xy.max() > 0.99 and abs(xy.mean()) < 0.02
    assert not venv.agent_vel.any() and not venv.steps.any()
    np.testing.assert_array_equal(obs[..., 2:4], venv.agent_pos.astype(np.float32))
    assert not obs[..., :2].any() and not obs[..., 14:].any()  # at rest; silent agents


def test_time_limit_and_auto_reset():
    venv = BatchedSpreadVecEnv(n_envs=2)
    venv.reset()
    first = venv.set_state(*far_apart(venv))
    for t in range(24):
        _, _, dones, infos = venv.step(zeros(venv))  # zero actions: no force, so the far-apart world rests
        assert not dones.any() and "terminal_observation" not in infos[0]
        assert venv.steps.tolist() == [t + 1] * 2
    obs, _, dones, infos = venv.step(zeros(venv))
    assert dones.all() and venv.episodes == 2 and venv.env_steps == 50
    for slot in range(6):
        b, i = divmod(slot, 3)
        info = infos[slot]
        assert set(info) == {"agent_reward", "alive", "terminal_observation", "terminal_state", "TimeLimit.truncated"}
        assert info["TimeLimit.truncated"] is True  # MPE's max_cycles is a time limit: SB3 bootstraps
        np.testing.assert_allclose(info["terminal_observation"], first[slot], atol=1e-6)  # the last step's own
        np.testing.assert_array_equal(info["terminal_state"], np.concatenate([infos[3 * b + k]["terminal_observation"]
                                                                              for k in range(3)]))
    assert not obs.reshape(2, 3, 18)[..., :2].any()  # already the next episode: at rest, new positions
    assert not np.allclose(obs, first, atol=1e-3) and not venv.steps.any()
    np.testing.assert_array_equal(venv.state(), obs.reshape(2, 54))
    short = BatchedSpreadVecEnv(n_envs=1, max_cycles=1)
    short.reset()
    assert all(short.step(zeros(short))[2]) and short.episodes == 1


def test_state_and_observation_layout():
    venv = BatchedSpreadVecEnv(n_envs=2)
    venv.reset()
    agent_pos, agent_vel, landmark_pos = far_apart(venv)
    agent_vel[1, 2] = (0.3, -0.4)
    obs = venv.set_state(agent_pos, agent_vel, landmark_pos).reshape(2, 3, 18)
    row = obs[1, 2]
    np.testing.assert_allclose(row[0:4], [0.3, -0.4, *agent_pos[1, 2]], rtol=1e-6)
    np.testing.assert_allclose(row[4:10], (landmark_pos[1] - agent_pos[1, 2]).reshape(-1), rtol=1e-6)
    np.testing.assert_allclose(row[10:14], (agent_pos[1, :2] - agent_pos[1, 2]).reshape(-1), rtol=1e-6)
    assert not row[14:].any()
    state = venv.state()
    assert state.shape == (2, 54) and state.dtype == np.float32
    np.testing.assert_array_equal(state, obs.reshape(2, 54))  # mpe2's state(): the observations concatenated
    wrapped = AgentDictObs(venv, with_state=True)
    d = wrapped.reset()
    assert d["state"].shape == (6, 54) and d["agent"][:, 0].tolist() == [0, 1, 2, 0, 1, 2]
    np.testing.assert_array_equal(d["state"][4], d["obs"][3:6].reshape(-1))


def test_seeding_determinism():
    def trajectory(seed, n_envs=3, steps=30):  # through an auto-reset
        venv = BatchedSpreadVecEnv(n_envs=n_envs)
        venv.seed(seed)
        out = [venv.reset()]
        rng = np.random.default_rng(0)
        for _ in range(steps):
            out.append(venv.step(rng.uniform(-1, 1, (venv.num_envs, 5)).astype(np.float32))[0])
        return np.stack(out), venv

    a, venv = trajectory(10)
    b, _ = trajectory(10)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[0], trajectory(11)[0][0])
    assert not np.array_equal(venv.reset(), a[0])  # a seed is used once
    for env in range(3):  # env b of seed(s) replays the single env seeded s + b (its first reset)
        single, _ = trajectory(10 + env, n_envs=1, steps=0)
        np.testing.assert_array_equal(single[0], a[0, 3 * env:3 * env + 3])
    one, two = BatchedSpreadVecEnv(n_envs=2), BatchedSpreadVecEnv(n_envs=2)
    assert not np.array_equal(one.reset(), two.reset())  # unseeded: fresh entropy


def test_set_state_steps():
    venv = BatchedSpreadVecEnv(n_envs=2)
    venv.reset()
    venv.set_state(*far_apart(venv), steps=np.array([24, 3]))
    _, _, dones, _ = venv.step(zeros(venv))
    assert dones.tolist() == [True] * 3 + [False] * 3 and venv.steps.tolist() == [0, 4]


def test_bad_input():
    with pytest.raises(ValueError, match="n_envs"):
        BatchedSpreadVecEnv(n_envs=0)
    with pytest.raises(ValueError, match="n_agents"):
        BatchedSpreadVecEnv(n_agents=1.5)
    with pytest.raises(ValueError, match="max_cycles"):
        BatchedSpreadVecEnv(max_cycles=True)
    with pytest.raises(ValueError, match="local_ratio"):
        BatchedSpreadVecEnv(local_ratio=1.5)
    with pytest.raises(ValueError, match="team_reward"):
        BatchedSpreadVecEnv(team_reward="max")
    venv = BatchedSpreadVecEnv(n_envs=2)
    with pytest.raises(RuntimeError, match="reset"):
        venv.step(zeros(venv))
    obs = venv.reset()
    with pytest.raises(ValueError, match=r"shape \(6, 5\).*\(2, 3, 5\).*got \(6, 4\)"):
        venv.step(np.zeros((6, 4), np.float32))
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros(30, np.float32))
    bad = zeros(venv)
    bad[4, 1] = np.nan
    with pytest.raises(ValueError, match="finite"):
        venv.step(bad)
    with pytest.raises(ValueError, match="real numbers"):
        venv.step(zeros(venv).astype(complex))
    with pytest.raises(ValueError, match="real numbers"):
        venv.step(np.full((6, 5), "a"))
    with pytest.raises(RuntimeError, match="step_async"):
        venv.step_wait()
    agent_pos, agent_vel, landmark_pos = far_apart(venv)
    with pytest.raises(ValueError, match=r"agent_pos must have shape \(2, 3, 2\)"):
        venv.set_state(agent_pos[:1], agent_vel, landmark_pos)
    with pytest.raises(ValueError, match="landmark_pos must hold finite"):
        venv.set_state(agent_pos, agent_vel, np.full_like(landmark_pos, np.inf))
    with pytest.raises(ValueError, match="steps"):
        venv.set_state(agent_pos, agent_vel, landmark_pos, steps=np.array([0, 25]))
    assert venv.env_steps == 0 and not venv.steps.any()
    np.testing.assert_array_equal(venv.observations().reshape(6, 18), obs)  # nothing changed
    with pytest.raises(ValueError, match="seed"):
        venv.seed(-1)


def test_discrete_slots_and_spaces():
    venv = BatchedSpreadVecEnv(n_envs=4, continuous_actions=False)
    assert not venv.continuous_actions and venv.num_envs == 12 and venv.obs_dim == 18
    assert venv.action_space == venv.env_action_space == gymnasium.spaces.Discrete(5)
    assert venv.act_dim == 1 and venv.n_moves == 5
    assert venv.observation_space == BatchedSpreadVecEnv(n_envs=4).observation_space
    assert venv.state_space == gymnasium.spaces.Box(-np.inf, np.inf, (54,), np.float32)
    assert BatchedSpreadVecEnv(n_envs=1).continuous_actions  # the default (mpe2's own default is discrete)
    # mpe2's force u of moves 0..4 (no-op, left, right, down, up): SimpleEnv._set_action, sensitivity 5
    np.testing.assert_array_equal(MOVES * 5, [[0, 0], [-5, 0], [5, 0], [0, -5], [0, 5]])


def test_discrete_moves_equal_their_continuous_actions():
    """Move ``k`` pushes exactly as the continuous action +1 on component ``k`` and -1 elsewhere (mpe2's forces
    are the same numbers), so the two envs give the same episodes bit for bit, auto-reset included; the discrete
    env takes ``(B * N,)``, ``(B * N, 1)`` and ``(B, N)`` slot actions, integer or whole-number floats."""
    discrete, continuous = BatchedSpreadVecEnv(n_envs=3, continuous_actions=False), BatchedSpreadVecEnv(n_envs=3)
    discrete.seed(5)
    continuous.seed(5)
    np.testing.assert_array_equal(discrete.reset(), continuous.reset())
    pos = discrete.agent_pos.copy()
    pos[:, 1] = pos[:, 0] + [0.1, 0.05]  # in contact from the start
    for venv in (discrete, continuous):
        venv.set_state(pos, np.zeros((3, 3, 2)), venv.landmark_pos.copy())
    rng = np.random.default_rng(0)
    forms = (lambda k: k, lambda k: k.reshape(9, 1).astype(np.float64), lambda k: k.reshape(3, 3).astype(np.int32))
    for t in range(30):
        moves = rng.integers(0, 5, 9)
        out = discrete.step(forms[t % 3](moves))
        ref = continuous.step(one_hot(moves))
        for mine, theirs in zip(out[:3], ref[:3], strict=True):
            np.testing.assert_array_equal(mine, theirs)
        assert [i["agent_reward"] for i in out[3]] == [i["agent_reward"] for i in ref[3]]
        np.testing.assert_array_equal(discrete.agent_vel, continuous.agent_vel)
    assert discrete.episodes == continuous.episodes == 3


def test_bad_discrete_input():
    with pytest.raises(ValueError, match="continuous_actions must be a bool"):
        BatchedSpreadVecEnv(continuous_actions=1)
    venv = BatchedSpreadVecEnv(n_envs=2, continuous_actions=False)
    with pytest.raises(RuntimeError, match="reset"):
        venv.step(np.zeros(6, np.int64))
    obs = venv.reset()
    allowed = r"integers in 0 \.\. 4 \(0 no-op, 1 left, 2 right, 3 down, 4 up\), got "
    for value, slot, shown in ((5, 4, "5"), (-1, 0, "-1"), (2.5, 5, "2.5"), (np.nan, 1, "nan"), (np.inf, 3, "inf")):
        actions = np.zeros(6, np.float64 if isinstance(value, float) else np.int64)
        actions[slot] = value
        with pytest.raises(ValueError, match=allowed + shown + f" in slot {slot}"):
            venv.step(actions)
    with pytest.raises(ValueError, match=r"shape \(6,\) \(one integer per slot\), \(6, 1\) or \(2, 3\), got \(6, 5"):
        venv.step(np.zeros((6, 5), np.int64))  # continuous-shaped actions
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros(3, np.int64))
    for bad in (np.zeros(6, complex), np.full(6, "a"), np.zeros(6, bool)):
        with pytest.raises(ValueError, match="real numbers"):
            venv.step(bad)
    assert venv.env_steps == 0 and not venv.steps.any()
    np.testing.assert_array_equal(venv.observations().reshape(6, 18), obs)  # nothing changed
    venv.step(np.arange(6) % 5)  # and it still steps
    assert venv.env_steps == 2


@pytest.mark.usefixtures("one_torch_thread")
@pytest.mark.parametrize("method", ["ippo", "mappo"])
def test_ppo_on_the_batched_backend(script, method):
    from stable_baselines3.common.vec_env import VecMonitor

    from baselines.train import make_baseline_model

    cfg = script.make_config(method, seed=0, n_envs=2)
    venv = script.training_env("batched", 2)
    assert isinstance(venv, BatchedSpreadVecEnv)
    model = make_baseline_model(cfg, VecMonitor(AgentDictObs(venv, with_state=method == "mappo")))
    venv.seed(0)
    model.learn(total_timesteps=300)
    assert model.num_timesteps == 300 and venv.episodes == 4 and len(model.ep_info_buffer) == 12
    with pytest.raises(ValueError, match="backend"):
        script.training_env("jax", 2)


@pytest.mark.usefixtures("one_torch_thread")
def test_sb3_categorical_ppo_on_discrete_actions(script):
    """The discrete env under AgentDictObs trains with DualClipPPO and SB3's own Dict-input policy (a
    categorical distribution for Discrete(5)); the positive control's config and entropy option."""
    from stable_baselines3.common.vec_env import VecMonitor

    from cg_agent.ppo import DualClipPPO

    venv = script.training_env("batched", 2, continuous_actions=False)
    assert isinstance(venv, BatchedSpreadVecEnv) and venv.action_space == gymnasium.spaces.Discrete(5)
    cfg = script.make_config("ippo", seed=0, n_envs=2, ent_coef=0.01)
    assert cfg.ppo.ent_coef == 0.01 and script.make_config("ippo", seed=0, n_envs=2).ppo.ent_coef == 0.0
    model = DualClipPPO("MultiInputPolicy", VecMonitor(AgentDictObs(venv)), n_steps=50, batch_size=75, n_epochs=1,
                        ent_coef=cfg.ppo.ent_coef, dual_clip=None, policy_kwargs=dict(net_arch=[16]), seed=0,
                        device="cpu")
    venv.seed(0)
    model.learn(total_timesteps=300)
    assert model.num_timesteps == 300 and venv.episodes == 4
    actions, _ = model.predict(AgentDictObs(venv).reset(), deterministic=True)
    assert actions.shape == (6,) and set(actions.tolist()) <= set(range(5))


# ----------------------------------------------------------------------------------------- against mpe2
def spread_maker(continuous_actions):
    module = import_mpe2_spread()

    def make():
        return module.parallel_env(N=3, local_ratio=0.5, max_cycles=25, continuous_actions=continuous_actions)

    return make


@pytest.fixture(scope="module")
def mpe2_factory():
    pytest.importorskip("mpe2")
    return spread_maker(True)


@pytest.fixture(scope="module")
def mpe2_discrete_factory():
    pytest.importorskip("mpe2")
    return spread_maker(False)


def reference(actions, n_envs):
    """mpe2 as the batched env's reference: ParallelAgentVecEnv over n_envs of its envs, continuous or discrete."""
    return ParallelAgentVecEnv(spread_maker(actions == "continuous"), n_envs=n_envs)


def world_state(venv):
    """Agent positions and velocities and landmark positions of every mpe2 env of a ParallelAgentVecEnv."""
    worlds = [env.unwrapped.world for env in venv.envs]
    return (np.array([[a.state.p_pos for a in w.agents] for w in worlds]),
            np.array([[a.state.p_vel for a in w.agents] for w in worlds]),
            np.array([[lm.state.p_pos for lm in w.landmarks] for w in worlds]))


def test_import_mpe2_spread(mpe2_factory):
    module = import_mpe2_spread()
    assert module.__name__ in SPREAD_MODULES and callable(module.parallel_env)


@pytest.mark.parametrize("actions", ["continuous", "discrete"])
def test_spaces_match_mpe2(mpe2_factory, script, actions):
    """The batched env and the positive control's mpe2 backend (ParallelAgentVecEnv over mpe2) agree on slots
    and spaces; discrete: every agent's mpe2 space and the slot's are ``Discrete(5)``."""
    continuous = actions == "continuous"
    ref = script.training_env("mpe2", 2, continuous_actions=continuous)
    assert isinstance(ref, ParallelAgentVecEnv)
    venv = BatchedSpreadVecEnv(n_envs=2, continuous_actions=continuous)
    for attr in ("num_envs", "n_agents", "obs_dim", "act_dim", "possible_agents", "observation_space",
                 "action_space", "state_space", "env_action_space"):
        assert getattr(venv, attr) == getattr(ref, attr), attr
    if not continuous:
        env = ref.envs[0]
        assert [env.action_space(a) for a in env.possible_agents] == [gymnasium.spaces.Discrete(5)] * 3
        assert env.unwrapped.state_space == venv.state_space
    with pytest.raises(ValueError, match=f"continuous_actions={not continuous} but the factory's env has"):
        script.training_env("mpe2", 1, spread_maker(continuous), continuous_actions=not continuous)
    ref.close()


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("actions", ["continuous", "discrete"])
def test_matches_mpe2_step_by_step(mpe2_factory, actions, seed):
    """Each env of the batch against its own mpe2 env: the same seeded reset, then agents placed overlapping
    (and moving) in mpe2's world and copied over, 55 steps of the same random actions (through the time limit
    and the auto-reset, whose draws must match too), the first 20 driving two agents into each other.
    Continuous actions reach beyond ``[-1, 1]``; discrete ones are every one of the 5 moves."""
    B = 3
    continuous = actions == "continuous"
    ref = reference(actions, B)
    venv = BatchedSpreadVecEnv(n_envs=B, continuous_actions=continuous)
    ref.seed(seed)
    venv.seed(seed)
    np.testing.assert_allclose(venv.reset(), ref.reset(), rtol=0, atol=ATOL)
    rng = np.random.default_rng(seed)
    for b, env in enumerate(ref.envs):
        agents = env.unwrapped.world.agents
        agents[1].state.p_pos = agents[0].state.p_pos + np.array([0.2, 0.0])  # overlapping (d_min 0.3)
        if b >= 1:
            agents[2].state.p_pos = agents[1].state.p_pos + np.array([0.0, -0.12])  # a pile of three
        if b == 2:
            agents[0].state.p_pos = agents[1].state.p_pos.copy() + 1e-4  # nearly on top of each other
        for a in agents:
            a.state.p_vel = rng.uniform(-0.5, 0.5, 2)
    obs_ref = np.concatenate([ref.envs[b].unwrapped.state().reshape(3, 18) for b in range(B)])
    np.testing.assert_allclose(venv.set_state(*world_state(ref)), obs_ref, rtol=0, atol=ATOL)

    colliding_steps = 0  # (env, step) pairs with agents in contact
    moves_taken = set()
    for t in range(55):
        if continuous:
            a = rng.uniform(-1.5, 1.5, (B * 3, 5)).astype(np.float32)  # beyond [-1, 1]: clipped by both
            if t < 20:
                a[0::3] = [0, -1, 1, 0, 0]  # agent 0 of every env pushes right, into agent 1
                a[1::3] = [0, 1, -1, 0, 0]  # agent 1 pushes left
        else:
            a = rng.integers(0, 5, B * 3)  # what SB3 passes for a Discrete space: (B * N,) int64
            if t < 20:
                a[0::3] = 2  # agent 0 of every env moves right, into agent 1
                a[1::3] = 1  # agent 1 moves left
            moves_taken.update(a.tolist())
        obs, rewards, dones, infos = venv.step(a)
        obs_r, rewards_r, dones_r, infos_r = ref.step(a)
        np.testing.assert_allclose(obs, obs_r, rtol=0, atol=ATOL, err_msg=f"step {t}")
        np.testing.assert_allclose(rewards, rewards_r, rtol=0, atol=ATOL, err_msg=f"step {t}")
        np.testing.assert_array_equal(dones, dones_r)
        assert dones.all() == (t in (24, 49))
        for slot, (info, info_r) in enumerate(zip(infos, infos_r, strict=True)):
            assert set(info) == set(info_r), (t, slot)
            assert info["agent_reward"] == pytest.approx(info_r["agent_reward"], rel=0, abs=ATOL)
            assert info["alive"] == info_r["alive"]
            if "terminal_observation" in info_r:
                assert info["TimeLimit.truncated"] == info_r["TimeLimit.truncated"] is True
                for key in ("terminal_observation", "terminal_state"):
                    np.testing.assert_allclose(info[key], info_r[key], rtol=0, atol=ATOL)
        np.testing.assert_allclose(venv.state(), ref.state(), rtol=0, atol=ATOL)
        for mine, theirs in zip((venv.agent_pos, venv.agent_vel, venv.landmark_pos), world_state(ref), strict=True):
            np.testing.assert_allclose(mine, theirs, rtol=0, atol=WORLD_ATOL, err_msg=f"step {t}")
        scenario = ref.envs[0].unwrapped.scenario
        worlds = [env.unwrapped.world for env in ref.envs]
        colliding_steps += sum(any(scenario.is_collision(a, o) for a in w.agents for o in w.agents if a is not o)
                               for w in worlds)
    assert colliding_steps >= 5  # the contact forces and collision penalties were exercised
    assert continuous or moves_taken == set(range(5))
    assert venv.episodes == ref.episodes == 2 * B and venv.env_steps == ref.env_steps == 55 * B
    ref.close()


def test_discrete_evaluation_on_mpe2(mpe2_discrete_factory, mpe2_factory, script):
    """The positive control's evaluation on mpe2's discrete env: the no-op policy scores what the continuous
    no-op (action 0, mapped to 0.5 on every component: no force) scores on the same episodes; the random floor
    draws every move."""
    def still(obs, venv):
        return np.zeros((venv.num_envs, venv.act_dim), np.float32 if venv.act_dim == 5 else np.int64)

    discrete = script.run_episodes(still, mpe2_discrete_factory, episodes=2, with_state=True)
    continuous = script.run_episodes(still, mpe2_factory, episodes=2, with_state=True)
    np.testing.assert_allclose(discrete, continuous, rtol=0, atol=1e-4)
    floor = script.random_floor(mpe2_discrete_factory, episodes=2)
    assert floor.shape == (2,) and np.isfinite(floor).all() and not np.allclose(floor, discrete)
