"""``BatchedSpreadVecEnv``: MPE2's ``simple_spread`` (continuous or discrete actions) for B envs at once, as numpy.

The training env of the positive control (``benchmarks/positive_control_spread.py``): the VecEnv that
``baselines.pz_vec_env.ParallelAgentVecEnv`` makes of B copies of ``mpe2.simple_spread_v4.parallel_env(N=N,
local_ratio=..., max_cycles=..., continuous_actions=True)``, with the same slots, spaces, info conventions,
``state()``, ``alive_mask()``, seeding and counters, but with the world of all B envs held as arrays of shape
``(B, N, 2)`` and stepped by a handful of vectorised numpy operations instead of a Python loop over envs,
agents and agent pairs. With ``continuous_actions=False`` it is the same env with mpe2's discrete actions
(``parallel_env(..., continuous_actions=False)``): one integer in ``0 .. 4`` per slot (below); everything but
the action is unchanged. ``tests/test_spread_batched.py`` steps it against mpe2 through ``ParallelAgentVecEnv``
(continuous and discrete actions) and checks every observation, reward and episode end.
Nothing here imports mpe2; ``import_mpe2_spread`` finds mpe2's module for the callers that want the real env.

What one env step does (re-derived from mpe2 1.2's ``simple_spread`` scenario, ``_mpe_utils/core.py`` and
``_mpe_utils/simple_env.py``; the world computes in float64, observations are float32):

| | |
|---|---|
| Action | continuous: the slot's ``a`` in ``[-1, 1]^5`` is sent as ``a' = (clip(a, -1, 1) + 1) / 2``, float32 |
| | (``action_map``; ``[no_action, left, right, down, up]``); force ``u = 5 (a'_2 - a'_1, a'_4 - a'_3)``, the |
| | differences in float32. Discrete: the slot's integer ``k`` gives ``u = 5 MOVES[k]``, float64 (next table) |
| Contact | agents ``i != j`` (size 0.15 each, so ``d_min = 0.3``) push each other with ``100 (p_i - p_j) / d * s`` |
| | where ``d = |p_i - p_j|`` and ``s = 1e-3 log(1 + exp(-(d - d_min) / 1e-3))``; landmarks never collide |
| Integration | ``p <- p + 0.1 v`` (old velocity), then ``v <- 0.75 v + 0.1 F`` (mass 1, damping 0.25, dt 0.1, no max |
| | speed), ``F`` = ``u`` plus the contact forces added in ascending order of the other agent, as mpe2 does |
| Reward | agent ``i`` gets ``(1 - r) G - r c_i`` (``r`` = ``local_ratio``), ``G = -sum_l min_i |p_i - l|`` (after the |
| | move), ``c_i`` = other agents within ``d_min`` of it; the slot's reward is the team's sum (or mean) |
| Observation | ``[v_i, p_i, l_1 - p_i .. l_N - p_i, p_j - p_i (j != i, ascending), 0 (2 (N - 1) comm. values)]``, |
| | ``obs_dim = 4 + 2 N + 4 (N - 1)`` (18 for N = 3); agents are silent, so the comm. part is always zero |
| End | truncation after ``max_cycles`` steps (``TimeLimit.truncated=True``); never a termination |
| Reset | agents then landmarks at ``uniform(-1, 1)`` positions, velocities zero |

Discrete actions (``continuous_actions=False``): per agent mpe2's ``Discrete(5)`` (``SimpleEnv.__init__`` in
``mpe2._mpe_utils.simple_env``: a movable agent has ``2 * dim_p + 1`` moves; spread's agents are silent, so no
communication factor), and the VecEnv's slot space is the same ``Discrete(5)``, with no mapping: the slot's
integer is what mpe2 receives. ``SimpleEnv._execute_world_step`` takes ``action % 5`` as the move, and
``SimpleEnv._set_action`` sets ``u = 0`` and then ``u[0] = -1`` for 1, ``u[0] = +1`` for 2, ``u[1] = -1`` for 3,
``u[1] = +1`` for 4, and multiplies by the sensitivity, 5.0 (``agent.accel`` is None in spread); that is
``MOVES`` below:

| ``k`` | 0 | 1 | 2 | 3 | 4 |
|---|---|---|---|---|---|
| move | no-op | left | right | down | up |
| ``u`` | ``(0, 0)`` | ``(-5, 0)`` | ``(+5, 0)`` | ``(0, -5)`` | ``(0, +5)`` |

(the same forces as the continuous ``a`` that is ``+1`` on the move's component and ``-1`` on the others). mpe2
(``make_env``'s ``AssertOutOfBoundsWrapper``) asserts the action is in ``Discrete(5)``; here ``step`` checks the
slot actions by ``ParallelAgentVecEnv``'s rule (``baselines.pz_vec_env.discrete_actions``): ``(B * N,)`` (what
SB3 passes for a ``Discrete`` space), ``(B * N, 1)`` or ``(B, N)``, integers or floats holding whole numbers
(such as SB3's rollout buffer holds), and a ``ValueError`` naming the slot, with no env stepped, on an action
that is not a whole number in ``0 .. 4``.

The slot layout and infos are ``ParallelAgentVecEnv``'s (its module docstring): slot ``b * N + i`` is agent
``i`` of env ``b``; every step's info holds ``agent_reward`` and ``alive`` (always True: no agent leaves
early); an ending env's slots get ``terminal_observation``, ``terminal_state`` and ``TimeLimit.truncated``,
and the returned observation is the next episode's first; ``reset_infos`` are empty dicts.

Reproduced exactly: the arithmetic above, operation by operation and in mpe2's order, so that observations,
rewards and episode ends equal mpe2's to the last bit where this was written (numpy 2.4 on x86-64 Linux; the
test allows ``1e-5``); and the reset generators: env ``b`` owns a ``gymnasium.utils.seeding.np_random``
generator, seeded ``s + b`` by ``seed(s)`` and the next ``reset()`` (slot-by-slot seeds as
``ParallelAgentVecEnv``) and then continued by every auto-reset, and a reset draws its ``2 N`` positions from it
in mpe2's order. So after the same ``seed(s)`` and the same actions, this env and ``ParallelAgentVecEnv`` over
mpe2 give the same episodes.

Not reproduced: rendering, mpe2's options beyond ``N``, ``local_ratio`` and ``max_cycles``
(``curriculum``, ``terminate_on_success``, the partial-observability options, ``benchmark_data``: all at
their defaults here, i.e. off), the AEC interface, and the draws of an *unseeded* env (fresh entropy in both,
so different numbers; mpe2 also draws one world at construction, which a seeded reset discards). Two agents
at exactly the same point divide by zero in mpe2 (a NaN force and a warning); here too (the NaN, silently).
Reset options are accepted and ignored, as mpe2 ignores them.
"""

from __future__ import annotations

import importlib
from types import ModuleType
from typing import Any

import gymnasium
import numpy as np
from gymnasium.utils import seeding
from stable_baselines3.common.vec_env import VecEnv

from baselines.agent_vec_env import AgentVecEnv
from baselines.pz_vec_env import TEAM_REWARDS, box_actions, discrete_actions, env_seeds

N_MOVES = 5
"""mpe2's moves of a movable agent, ``2 * dim_p + 1``: the size of its ``Discrete`` action space."""
MOVES = np.array([[0.0, 0.0], [-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]])
"""Discrete action ``k``'s force direction (``SimpleEnv._set_action``): no-op, left, right, down, up."""
MOVE_NAMES = ("no-op", "left", "right", "down", "up")
MOVES_MEANING = ", ".join(f"{k} {name}" for k, name in enumerate(MOVE_NAMES))
"""The moves as the error message of a bad discrete action lists them: ``0 no-op, 1 left, ..., 4 up``."""

# mpe2's world and scenario constants (``World``, ``Entity``, ``SimpleEnv._set_action``, simple_spread)
DT = 0.1
DAMPING = 0.25
CONTACT_FORCE = 100.0
CONTACT_MARGIN = 1e-3
SENSITIVITY = 5.0
MASS = 1.0
AGENT_SIZE = 0.15
DIM_C = 2
INIT_RANGE = 1.0
"""Initial positions are ``uniform(-INIT_RANGE, INIT_RANGE)`` per coordinate."""
SPREAD_MODULES = ("mpe2.simple_spread_v3", "mpe2.simple_spread_v4")
"""mpe2's simple_spread module by version: ``_v3`` in mpe2 1.1.x, ``_v4`` from 1.2 (the same env with
``terminate_on_success=False``, the default)."""


def import_mpe2_spread() -> ModuleType:
    """mpe2's simple_spread module: ``simple_spread_v3`` where mpe2 has it (1.1.x), else ``simple_spread_v4``.

    Imported with ``importlib`` (not statically), so that ``baselines`` and mypy's check of it need no mpe2.

    Returns:
        The module (``parallel_env``, ``env``, ``raw_env``); its name is ``module.__name__``.

    Raises:
        ModuleNotFoundError: mpe2 is not installed (or has neither module).
    """
    importlib.import_module("mpe2")
    for name in SPREAD_MODULES[:-1]:
        try:
            return importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:  # the module exists but something it imports does not: not a version question
                raise
    return importlib.import_module(SPREAD_MODULES[-1])


def _check_int(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
        raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


class BatchedSpreadVecEnv(AgentVecEnv):
    """SB3 ``VecEnv`` over ``n_envs`` batched ``simple_spread`` worlds, one slot per agent (module docstring).

    Args:
        n_envs: number of envs ``B``; the VecEnv has ``B * N`` slots.
        n_agents: ``N``, agents (and landmarks) per env (mpe2's ``N``).
        local_ratio: weight ``r`` of the agent's own collision penalty against the shared distance term.
        max_cycles: steps per episode (the time limit).
        team_reward: ``"sum"`` or ``"mean"`` of the agents' rewards of a step (``ParallelAgentVecEnv``'s).
        continuous_actions: mpe2's ``continuous_actions``: ``Box`` actions (True, the default) or ``Discrete(5)``
            (False; module docstring).

    Raises:
        ValueError: ``n_envs``, ``n_agents`` or ``max_cycles`` not an integer >= 1, ``local_ratio`` outside
            ``[0, 1]``, an unknown ``team_reward``, or a ``continuous_actions`` that is not a bool.

    Attributes:
        n_envs: ``B``.
        n_agents: ``N``.
        n_landmarks: ``N``.
        possible_agents: ``["agent_0", ..., "agent_{N-1}"]``, mpe2's names, slot order.
        obs_dim: ``4 + 2 N + 4 (N - 1)``.
        continuous_actions: the action type.
        act_dim: the width of one slot's action: 5 (continuous), 1 (discrete: one integer; SB3's
            ``get_action_dim`` of a ``Discrete``).
        n_moves: 5, mpe2's moves (``Discrete(5)``; the components of a continuous action).
        env_action_space: mpe2's action space: ``Box(0, 1, (5,), float32)`` (continuous: what ``action_map`` maps
            onto) or ``Discrete(5)`` (discrete: the slot's own space too).
        state_space: ``Box(-inf, inf, (N * obs_dim,), float32)``, one row of ``state()``.
        agent_pos: ``(B, N, 2)`` float64 agent positions (read them; change them with ``set_state``).
        agent_vel: ``(B, N, 2)`` float64 agent velocities.
        landmark_pos: ``(B, N, 2)`` float64 landmark positions.
        steps: ``(B,)`` int64, steps taken in each env's current episode.
        rngs: env ``b``'s reset generator.
        env_steps: env steps taken so far (``B`` per ``step``).
        episodes: episodes finished so far (over all envs).
    """

    def __init__(self, n_envs: int = 8, n_agents: int = 3, local_ratio: float = 0.5, max_cycles: int = 25,
                 team_reward: str = "sum", continuous_actions: bool = True) -> None:
        B = _check_int("n_envs", n_envs, 1)
        N = _check_int("n_agents", n_agents, 1)
        self.max_cycles = _check_int("max_cycles", max_cycles, 1)
        if isinstance(local_ratio, bool) or not isinstance(local_ratio, int | float | np.floating) or \
                not 0.0 <= float(local_ratio) <= 1.0:
            raise ValueError(f"local_ratio must be a number in [0, 1], got {local_ratio!r}")
        if team_reward not in TEAM_REWARDS:
            raise ValueError(f"team_reward must be one of {TEAM_REWARDS}, got {team_reward!r}")
        if not isinstance(continuous_actions, bool | np.bool_):
            raise ValueError(f"continuous_actions must be a bool, got {continuous_actions!r}")
        self.continuous_actions = bool(continuous_actions)
        self.local_ratio = float(local_ratio)
        self.team_reward = team_reward
        self.n_envs, self.n_agents, self.n_landmarks = B, N, N
        self.possible_agents = [f"agent_{i}" for i in range(N)]
        self.obs_dim = 4 + 2 * self.n_landmarks + 2 * (N - 1) + DIM_C * (N - 1)
        self.n_moves = N_MOVES
        action_space: gymnasium.spaces.Box | gymnasium.spaces.Discrete
        if self.continuous_actions:
            self.act_dim = N_MOVES
            box = gymnasium.spaces.Box(0.0, 1.0, (N_MOVES,), np.float32)
            self.env_action_space: gymnasium.spaces.Box | gymnasium.spaces.Discrete = box
            self._low = box.low.astype(np.float32)
            self._high = box.high.astype(np.float32)
            action_space = gymnasium.spaces.Box(-1.0, 1.0, (N_MOVES,), np.float32)
        else:
            self.act_dim = 1
            self.env_action_space = gymnasium.spaces.Discrete(N_MOVES)
            action_space = gymnasium.spaces.Discrete(N_MOVES)
        self.state_space = gymnasium.spaces.Box(-np.inf, np.inf, (N * self.obs_dim,), np.float32)
        self.render_mode = None

        self.agent_pos = np.zeros((B, N, 2))
        self.agent_vel = np.zeros((B, N, 2))
        self.landmark_pos = np.zeros((B, self.n_landmarks, 2))
        self.steps = np.zeros(B, dtype=np.int64)
        self.rngs: list[np.random.Generator] = [seeding.np_random(None)[0] for _ in range(B)]
        # agent i's other agents, ascending: mpe2's order in the observation
        self._others = np.array([[j for j in range(N) if j != i] for i in range(N)], dtype=np.intp).reshape(N, N - 1)
        self._obs = np.zeros((B, N, self.obs_dim), np.float32)  # comm. columns stay zero forever
        self._geometry: tuple[np.ndarray, np.ndarray] | None = None  # _pairs() of the current positions
        self._alive = np.zeros((B, N), bool)  # False until the first reset, as ParallelAgentVecEnv
        self._actions: np.ndarray | None = None
        self.env_steps = 0
        self.episodes = 0
        VecEnv.__init__(  # AgentVecEnv.__init__ builds a batched core of our benchmarks: skip it, keep its API
            self, B * N,
            gymnasium.spaces.Box(-np.inf, np.inf, (self.obs_dim,), np.float32),
            action_space,
        )

    # ------------------------------------------------------------------------------------------- the world
    def _draw(self, envs: np.ndarray) -> None:
        """Start new episodes in ``envs``: positions from each env's own generator (agents, then landmarks)."""
        N, L = self.n_agents, self.n_landmarks
        for b in envs.tolist():  # once per episode; each env owns its generator
            xy = self.rngs[b].uniform(-INIT_RANGE, INIT_RANGE, (N + L, 2))  # mpe2's draws, in its order
            self.agent_pos[b] = xy[:N]
            self.landmark_pos[b] = xy[N:]
        self.agent_vel[envs] = 0.0
        self.steps[envs] = 0
        self._geometry = None

    def _pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """``rel[b, i, j] = p_j - p_i``, ``(B, N, N, 2)``, and ``d[b, i, j] = |p_j - p_i|``, ``(B, N, N)`` (mpe2's
        square root of the sum of squares), of the current positions (computed once per move)."""
        if self._geometry is None:
            pos = self.agent_pos
            rel = pos[:, None, :, :] - pos[:, :, None, :]
            sq = np.square(rel)
            self._geometry = rel, np.sqrt(sq[..., 0] + sq[..., 1])
        return self._geometry

    def _action_forces(self, raw: np.ndarray) -> np.ndarray:
        """Check a step's slot actions and return the agents' action forces ``u``, ``(B, N, 2)`` float64.

        Raises:
            ValueError: a wrong shape or dtype, a non-finite continuous action, or a discrete action that is not
                a whole number in ``0 .. 4``.
        """
        B, N = self.n_envs, self.n_agents
        if not self.continuous_actions:
            moves = discrete_actions(raw, B, N, N_MOVES, meaning=MOVES_MEANING)  # ParallelAgentVecEnv's rule
            return SENSITIVITY * MOVES[moves]  # mpe2: u = (+-1 or 0) * 5.0, float64
        env_actions = box_actions(raw, B, N, self._low, self._high)  # ParallelAgentVecEnv's rule and map
        u = np.empty(self.agent_pos.shape)
        u[..., 0] = env_actions[..., 2] - env_actions[..., 1]  # float32 differences, then float64, as mpe2
        u[..., 1] = env_actions[..., 4] - env_actions[..., 3]
        u *= SENSITIVITY
        return u

    def _forces(self, u: np.ndarray) -> np.ndarray:
        """Total force on every agent, ``(B, N, 2)`` float64, from the action forces ``u`` (``_action_forces``)."""
        if self.n_agents == 1:
            return u
        rel, dist = self._pairs()
        k = CONTACT_MARGIN
        penetration = np.logaddexp(0.0, -(dist - 2 * AGENT_SIZE) / k) * k
        with np.errstate(divide="ignore", invalid="ignore"):  # 0 / 0 on the diagonal, zeroed below
            # on i from j: 100 (p_i - p_j) / d * s, mpe2's operations in mpe2's order (-rel is p_i - p_j exactly)
            pair = CONTACT_FORCE * -rel / dist[..., None] * penetration[..., None]
        diagonal = np.arange(self.n_agents)
        pair[:, diagonal, diagonal] = 0.0
        force = u
        for j in range(self.n_agents):  # mpe2 adds the forces on agent i in ascending order of the other agent j
            force += pair[:, :, j]  # (+0 for i = j)
        return force

    def _agent_rewards(self) -> np.ndarray:
        """Every agent's reward after the move, ``(B, N)`` float64."""
        sq = np.square(self.agent_pos[:, :, None, :] - self.landmark_pos[:, None, :, :])
        nearest = np.sqrt(sq[..., 0] + sq[..., 1]).min(axis=1)  # (B, L): each landmark's nearest agent
        shared = -nearest[:, 0]
        for lm in range(1, self.n_landmarks):  # mpe2 subtracts landmark by landmark
            shared = shared - nearest[:, lm]
        _, dist = self._pairs()
        collisions = (dist < 2 * AGENT_SIZE).sum(axis=2) - 1  # other agents within reach (d_ii = 0 counts too)
        r = self.local_ratio
        return shared[:, None] * (1 - r) + -collisions.astype(np.float64) * r

    def observations(self) -> np.ndarray:
        """Every agent's observation of the current world, ``(B, N, obs_dim)`` float32 (a fresh array)."""
        B, N, L = self.n_envs, self.n_agents, self.n_landmarks
        obs = self._obs
        pos = self.agent_pos
        obs[..., 0:2] = self.agent_vel
        obs[..., 2:4] = pos
        obs[..., 4:4 + 2 * L] = (self.landmark_pos[:, None, :, :] - pos[:, :, None, :]).reshape(B, N, 2 * L)
        if N > 1:
            rel, _ = self._pairs()
            others = rel[:, np.arange(N)[:, None], self._others]  # (B, N, N - 1, 2), ascending j != i
            obs[..., 4 + 2 * L:4 + 2 * L + 2 * (N - 1)] = others.reshape(B, N, 2 * (N - 1))
        return obs.copy()

    def set_state(self, agent_pos: np.ndarray, agent_vel: np.ndarray, landmark_pos: np.ndarray,
                  steps: np.ndarray | None = None) -> np.ndarray:
        """Put every env's world into a given state (e.g. copied from mpe2's ``world``), replacing the current one.

        The next ``step`` moves on from it; the episode counters and generators are untouched, and every agent
        is alive afterwards (as after a reset).

        Args:
            agent_pos: ``(B, N, 2)`` agent positions (``world.agents[i].state.p_pos`` of env ``b``).
            agent_vel: ``(B, N, 2)`` agent velocities (``p_vel``).
            landmark_pos: ``(B, N, 2)`` landmark positions.
            steps: ``(B,)`` steps already taken in each env's episode, each in ``0 .. max_cycles - 1``; None
                keeps the current counts.

        Returns:
            The observations of the new state, ``(B * N, obs_dim)`` float32.

        Raises:
            ValueError: a wrong shape, a non-finite value or a step count out of range (nothing changes).
        """
        B, N, L = self.n_envs, self.n_agents, self.n_landmarks
        arrays = {}
        for name, value, shape in (("agent_pos", agent_pos, (B, N, 2)), ("agent_vel", agent_vel, (B, N, 2)),
                                   ("landmark_pos", landmark_pos, (B, L, 2))):
            a = np.asarray(value)
            if a.shape != shape:
                raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
            if not np.issubdtype(a.dtype, np.number) or np.iscomplexobj(a) or not np.isfinite(a).all():
                raise ValueError(f"{name} must hold finite real numbers")
            arrays[name] = a.astype(np.float64)
        if steps is not None:
            s = np.asarray(steps)
            if s.shape != (B,) or not np.issubdtype(s.dtype, np.integer) or (s < 0).any() or \
                    (s >= self.max_cycles).any():
                raise ValueError(f"steps must be {B} integers in 0 .. {self.max_cycles - 1}, got {steps!r}")
            self.steps[:] = s
        self.agent_pos[:] = arrays["agent_pos"]
        self.agent_vel[:] = arrays["agent_vel"]
        self.landmark_pos[:] = arrays["landmark_pos"]
        self._geometry = None
        self._alive[:] = True
        return self.observations().reshape(self.num_envs, -1)

    # ------------------------------------------------------------------------------------------- VecEnv API
    def reset(self) -> np.ndarray:
        """Reset every env, using the seeds given to ``seed()`` (if any) once.

        After ``seed(s)`` env ``b``'s generator is re-created from ``s + b``; seeds set slot by slot give env
        ``b`` the seed of its first slot (None keeps its generator). Reset options are ignored (as mpe2 does).

        Returns:
            Observations, shape ``(B * N, obs_dim)`` float32.
        """
        N = self.n_agents
        per_env = env_seeds(self._seeds, self.n_envs, N)
        for b, seed in enumerate(per_env):
            if seed is not None:
                self.rngs[b] = seeding.np_random(int(seed))[0]
        self._draw(np.arange(self.n_envs))
        self._alive[:] = True
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return self.observations().reshape(self.num_envs, -1)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """Step every env with the stored actions; auto-reset envs whose episode ended.

        Returns:
            Observations ``(B * N, obs_dim)`` float32, rewards ``(B * N,)`` float32, dones ``(B * N,)`` bool
            and one info dict per slot.

        Raises:
            RuntimeError: without a preceding ``step_async``, or before the first ``reset``.
            ValueError: on a wrong shape, or a non-real or non-finite action, or (discrete) an action that is
                not a whole number in ``0 .. 4`` (no env steps).
        """
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        raw = np.asarray(self._actions)
        self._actions = None
        if not self._alive.all():
            raise RuntimeError("reset() must be called before step()")
        B, N = self.n_envs, self.n_agents
        force = self._forces(self._action_forces(raw))
        self.agent_pos += self.agent_vel * DT
        self._geometry = None
        self.agent_vel = self.agent_vel * (1 - DAMPING)
        self.agent_vel += (force / MASS) * DT
        self.steps += 1
        self.env_steps += B

        agent_rewards = self._agent_rewards()
        team = agent_rewards.sum(axis=1) if self.team_reward == "sum" else agent_rewards.mean(axis=1)
        rewards = np.repeat(team.astype(np.float32), N)
        obs = self.observations()
        ended = self.steps >= self.max_cycles
        dones = np.repeat(ended, N)
        infos: list[dict[str, Any]] = [{"agent_reward": r, "alive": True} for r in agent_rewards.reshape(-1).tolist()]
        envs = np.flatnonzero(ended)
        if envs.size:
            self.episodes += int(envs.size)
            terminal = obs[envs]  # fancy indexing copies
            terminal_state = terminal.reshape(envs.size, -1)
            self._draw(envs)
            obs = self.observations()
            for k, b in enumerate(envs.tolist()):
                for i in range(N):
                    infos[b * N + i].update(terminal_observation=terminal[k, i], terminal_state=terminal_state[k],
                                            **{"TimeLimit.truncated": True})
        return obs.reshape(B * N, -1), rewards, dones, infos

    def close(self) -> None:
        """Nothing to release."""

    # ------------------------------------------------------------------------------------------- extras
    def alive_mask(self) -> np.ndarray:
        """Slots whose current observation belongs to a live agent, ``(B * N,)`` bool (a copy): all of them once
        reset (no agent of simple_spread leaves early)."""
        return self._alive.reshape(self.num_envs).copy()

    def state(self) -> np.ndarray:
        """Global state of every env for a centralised critic, shape ``(B, N * obs_dim)`` float32.

        mpe2's ``state()``: the agents' observations concatenated in agent order. Slot ``b * N + i`` belongs to
        row ``b``.
        """
        return self.observations().reshape(self.n_envs, -1)
