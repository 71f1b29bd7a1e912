"""``ParallelAgentVecEnv``: every agent of B copies of a PettingZoo ``ParallelEnv`` as one slot of an SB3 ``VecEnv``.

The same slot layout and info conventions as ``baselines.agent_vec_env.AgentVecEnv`` (and a subclass of it, so
``baselines.agent_obs.AgentDictObs`` wraps it and ``baselines.agent_policy.AgentMLPPolicy`` trains on it
unchanged), over any ``ParallelEnv`` whose agents share one observation space (a ``Box``) and one action space
(a ``Box`` or a ``Discrete``). It is the vector env of the positive control on MPE2's ``simple_spread``
(``benchmarks/positive_control_spread.py``), continuous or discrete; nothing here imports MPE2 or any other env
package: the caller passes a factory.

| | |
|---|---|
| Slots | ``num_envs = n_envs * N``; slot ``b * N + i`` is agent ``possible_agents[i]`` of env ``b`` |
| Observation | the agent's own observation, ``Box(-inf, inf, (obs_dim,), float32)`` (the env's 1-D Box, flattened) |
| Action | a Box env: ``Box(-1, 1, (act_dim,), float32)`` per slot, mapped affinely onto the env's Box; a |
| | ``Discrete(n, start)`` env: ``Discrete(n)`` per slot (``act_dim`` 1), ``k`` sent as ``start + k`` (below) |
| Reward | the team reward of the slot's env (``team_reward``: sum or mean of its agents' rewards), float32, the same |
| | for its live slots (0 for an agent that has left the env) |
| Done | the slot's env ended this step: every agent terminated or truncated, or none is left |
| ``state()`` | ``(n_envs, state_dim)`` float32: the env's own ``state()`` if it declares a Box ``state_space``, |
| | else its agents' observations concatenated in ``possible_agents`` order (zeros for an agent that has left) |

Actions (a ``Box`` env): the policy acts in ``[-1, 1]^act_dim`` (as on our benchmarks); the env receives
``low + (clip(a, -1, 1) + 1) / 2 * (high - low)``, the affine map of ``[-1, 1]`` onto the env's ``[low, high]``
(``action_map``). For MPE's continuous ``Box(0, 1, (5,))`` (``[no_action, left, right, down, up]``) that is
``(a + 1) / 2``: MPE's force is ``u_x = 5 (a'_2 - a'_1) = 2.5 (a_2 - a_1)``, ``u_y = 2.5 (a_4 - a_3)``, so the
policy's initial mean action (0) is no force, and each axis still reaches MPE's full ``+-5``. A ``Box`` action
space must have finite bounds.

Discrete actions: where the agents share a gymnasium ``Discrete(n, start)`` (MPE with
``continuous_actions=False``: ``Discrete(5)``), a slot's action space is ``Discrete(n)`` and ``act_dim`` is 1
(SB3's ``get_action_dim`` of a ``Discrete``); the policy's ``k`` in ``0 .. n - 1`` reaches the env as the Python
int ``start + k`` (just ``k`` for MPE, whose ``start`` is 0; SB3's env checker warns that SB3 does not support a
non-zero ``start``, hence the shift). A step's actions are ``(B * N,)`` (what SB3 passes for a ``Discrete``
space), ``(B * N, 1)`` or ``(B, N)``, integers or floats holding whole numbers (SB3's rollout buffer stores them
as floats). ``discrete_actions`` is the rule: a live agent's action that is not a whole number in ``0 .. n - 1``
(NaN, inf, 2.5, -1, n), a bool, complex or non-numeric dtype, or a wrong shape raises a ``ValueError`` (naming
the slot and the range) before any env steps. Other action spaces (``MultiDiscrete``, ``Dict``, ...) are
refused.

Team reward: ``"sum"`` (default) or ``"mean"`` over the agents' rewards of the step. The sum is MPE's own
cooperative convention (its original ``MultiAgentEnv`` gives every agent of a collaborative world the sum of
the agents' rewards; EPyMARL then sums the agents into a common reward and the benchmark papers divide that
by N, i.e. report the per-step sum): see ``benchmarks/positive_control_spread.py`` for the cited convention.

Auto-reset (SB3 conventions, as ``AgentVecEnv``): when env ``b`` ends, each of its N slots gets
``terminal_observation`` (that agent's final observation), ``terminal_state`` (the env's final ``state()`` row)
and ``TimeLimit.truncated`` in its info, and the returned observation is already the first of the env's next
episode. Unlike our benchmarks (which end by task rules), a PettingZoo env may end by a time limit:
``TimeLimit.truncated`` is True for a slot whose agent was truncated and not terminated (MPE's ``max_cycles``),
so SB3 bootstraps its value from ``terminal_observation``. Every step's info holds ``alive`` (as
``AgentVecEnv``'s) and ``agent_reward`` (the agent's own reward of the step, 0 once it has left).

Agents that leave before their env ends (a ``ParallelEnv`` removes terminated agents from ``env.agents``) are
handled like ``AgentVecEnv``'s destroyed agents: from then until the env ends their slot observes zeros, gets
reward 0 and ``done=False``, and its actions are ignored (even NaN).

Seeding (as ``AgentVecEnv``): ``seed(s)`` makes the next ``reset()`` reset env ``b`` with ``seed=s+b``; seeds
set slot by slot give env ``b`` the seed of its first slot. Auto-resets call ``reset(seed=None)``, so env ``b``
replays exactly the episodes of the PettingZoo env reset once with ``seed=s+b`` and then unseeded (for MPE:
its generator continues).

``AgentVecEnv`` attributes that belong to the batched core (``sim``, ``config``) do not exist here.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from baselines.agent_vec_env import AgentVecEnv

TEAM_REWARDS = ("sum", "mean")
"""How the team reward of an env step is formed from its agents' rewards."""


def env_seeds(seeds: list, n_envs: int, n_agents: int) -> list[int | None]:
    """One reset seed per env from the slots' seeds that SB3's ``VecEnv.seed`` stored (``n_envs * n_agents`` or none).

    ``seed(s)`` stores ``s + k`` for slot ``k``; env ``b`` then gets ``s + b`` (not ``s + b * n_agents``), so the
    envs' seeds are consecutive as in every other vec env here. Seeds set slot by slot give env ``b`` the seed of
    its first slot; no seeds give ``None`` (keep the env's generator).
    """
    first = seeds[0] if seeds else None
    if first is not None and seeds == [first + k for k in range(n_envs * n_agents)]:
        return [first + b for b in range(n_envs)]
    return list(seeds[::n_agents]) if seeds else [None] * n_envs


def slot_actions(raw: np.ndarray, n_envs: int, n_agents: int, act_dim: int) -> np.ndarray:
    """Check a step's actions (one row per slot, or already ``(B, N, D)``) and return them as ``(B, N, D)``.

    Raises:
        ValueError: on a wrong shape or a non-real dtype.
    """
    B, N, D = n_envs, n_agents, act_dim
    if raw.shape not in ((B * N, D), (B, N, D)):
        raise ValueError(f"actions must have shape ({B * N}, {D}) (one row per slot) or ({B}, {N}, {D}), "
                         f"got {raw.shape}")
    if not np.issubdtype(raw.dtype, np.number) or np.iscomplexobj(raw):
        raise ValueError(f"actions must be real numbers, got dtype {raw.dtype}")
    return raw.reshape(B, N, D)


def box_actions(raw: np.ndarray, n_envs: int, n_agents: int, low: np.ndarray, high: np.ndarray,
                alive: np.ndarray | None = None) -> np.ndarray:
    """Check a step's ``Box`` slot actions and return what the env receives, ``(B, N, D)`` float32 (``action_map``).

    The one rule for Box slot actions here (``ParallelAgentVecEnv``, ``baselines.spread_batched``), the twin of
    ``discrete_actions``: ``slot_actions``' shapes and dtypes, and every checked action finite.

    Args:
        raw: the step's actions, ``(B * N, D)`` or ``(B, N, D)``.
        n_envs: ``B``.
        n_agents: ``N``.
        low: ``(D,)`` the env's lower bounds.
        high: ``(D,)`` the env's upper bounds.
        alive: ``(B, N)`` bool, the slots whose actions count; the others are not checked and are mapped from 0.
            None: every slot counts.

    Raises:
        ValueError: a wrong shape, a non-real dtype, or a checked action that is NaN or inf.
    """
    actions = slot_actions(raw, n_envs, n_agents, int(low.shape[0]))
    if not np.isfinite(actions if alive is None else actions[alive]).all():
        raise ValueError("actions of live agents must be finite (got NaN or inf)")
    if alive is not None:
        actions = np.where(alive[..., None], actions, 0.0)
    return action_map(actions, low, high)


def discrete_actions(raw: np.ndarray, n_envs: int, n_agents: int, n: int, alive: np.ndarray | None = None,
                     meaning: str = "") -> np.ndarray:
    """Check a step's ``Discrete(n)`` slot actions and return them as ``(B, N)`` int64 choices in ``0 .. n - 1``.

    The one rule for discrete slot actions here (``ParallelAgentVecEnv``, ``baselines.spread_batched``): shape
    ``(B * N,)`` (what SB3 passes for a ``Discrete`` space), ``(B * N, 1)`` or ``(B, N)``; a real numeric dtype
    other than bool (integers, or floats holding whole numbers, as SB3's rollout buffer stores them); every
    checked value a whole number in ``0 .. n - 1``.

    Args:
        raw: the step's actions.
        n_envs: ``B``.
        n_agents: ``N``; slot ``b * N + i`` is agent ``i`` of env ``b``.
        n: the number of choices.
        alive: ``(B, N)`` bool, the slots whose actions count; the others are not checked (they may hold NaN)
            and come back as 0. None: every slot counts.
        meaning: what the choices mean, shown in parentheses after the range in the error message.

    Returns:
        ``(B, N)`` int64, a fresh array.

    Raises:
        ValueError: a wrong shape, a bool, complex or non-numeric dtype, or a checked value that is not a whole
            number in ``0 .. n - 1`` (NaN, inf, 2.5, -1, n), naming the first such slot.
    """
    B, N = n_envs, n_agents
    if raw.shape not in ((B * N,), (B * N, 1), (B, N)):
        raise ValueError(f"discrete actions must have shape ({B * N},) (one integer per slot), ({B * N}, 1) "
                         f"or ({B}, {N}), got {raw.shape}")
    if not np.issubdtype(raw.dtype, np.number) or np.iscomplexobj(raw):
        raise ValueError(f"discrete actions must be real numbers (integers, or floats holding whole numbers), "
                         f"got dtype {raw.dtype}")
    flat = raw.reshape(B * N)
    checked = np.ones(B * N, bool) if alive is None else np.asarray(alive, dtype=bool).reshape(B * N)
    bad = np.flatnonzero(checked & ~np.isin(flat, np.arange(n)))  # also NaN, inf and 2.5
    if bad.size:
        slot = int(bad[0])
        b, i = divmod(slot, N)
        note = f" ({meaning})" if meaning else ""
        raise ValueError(f"discrete actions must be integers in 0 .. {n - 1}{note}, got {flat[slot].item()!r} in "
                         f"slot {slot} (agent {i} of env {b})")
    return np.where(checked, flat, 0).astype(np.int64).reshape(B, N)


def action_map(actions: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Map policy actions in ``[-1, 1]`` (clipped there first) affinely onto ``[low, high]``.

    Args:
        actions: ``(..., act_dim)`` policy actions.
        low: ``(act_dim,)`` the env's lower bounds (finite).
        high: ``(act_dim,)`` the env's upper bounds (finite).

    Returns:
        ``low + (clip(actions, -1, 1) + 1) / 2 * (high - low)``, float32, the shape of ``actions``.
    """
    a = np.clip(np.asarray(actions, dtype=np.float32), -1.0, 1.0)
    return (low + (a + 1.0) * 0.5 * (high - low)).astype(np.float32)


def _common_space(env: Any, agents: list[str], kind: str) -> gymnasium.spaces.Space:
    """The one ``kind`` ("observation" or "action") space all ``agents`` share."""
    spaces = [getattr(env, f"{kind}_space")(a) for a in agents]
    first = spaces[0]
    for agent, space in zip(agents[1:], spaces[1:], strict=True):
        if space != first:
            raise ValueError(f"ParallelAgentVecEnv needs every agent to share one {kind} space: {agents[0]!r} has "
                             f"{first}, {agent!r} has {space}")
    return first


class ParallelAgentVecEnv(AgentVecEnv):
    """SB3 ``VecEnv`` with one slot per agent of ``n_envs`` PettingZoo ``ParallelEnv`` copies (module docstring).

    Args:
        env_fn: a factory returning a fresh ``ParallelEnv`` (called ``n_envs`` times), e.g.
            ``lambda: simple_spread_v3.parallel_env(N=3, continuous_actions=True)``.
        n_envs: number of envs ``B``; the VecEnv has ``B * N`` slots.
        team_reward: ``"sum"`` or ``"mean"`` of the agents' rewards of a step.

    Raises:
        ValueError: ``n_envs`` not an integer >= 1, an unknown ``team_reward``, agents whose observation or
            action spaces differ, a non-Box observation space, an action space neither ``Box`` nor
            ``Discrete``, an action Box with an infinite bound, or copies of the env that disagree on their
            agents.

    Attributes:
        envs: the ``n_envs`` PettingZoo envs.
        n_envs: ``B``.
        n_agents: ``N``, agents per env (``len(possible_agents)``).
        possible_agents: the agent names, slot order.
        act_dim: the width of one slot's action: the env's Box size, or 1 for ``Discrete``.
        env_action_space: the env's own action space (a Box: what ``action_map`` maps onto; or a ``Discrete``).
        state_space: ``Box(-inf, inf, (state_dim,), float32)``, one row of ``state()``.
        env_steps: env steps taken so far (``n_envs`` per ``step``; one env step moves all N agents).
        episodes: episodes finished so far (over all envs).
    """

    def __init__(self, env_fn: Callable[[], Any], n_envs: int = 8, team_reward: str = "sum") -> None:
        if isinstance(n_envs, bool) or not isinstance(n_envs, int) or n_envs < 1:
            raise ValueError(f"n_envs must be an integer >= 1, got {n_envs!r}")
        if team_reward not in TEAM_REWARDS:
            raise ValueError(f"team_reward must be one of {TEAM_REWARDS}, got {team_reward!r}")
        self.team_reward = team_reward
        self.envs = [env_fn() for _ in range(n_envs)]
        self.possible_agents: list[str] = list(self.envs[0].possible_agents)
        for k, e in enumerate(self.envs[1:], start=1):
            if list(e.possible_agents) != self.possible_agents:
                raise ValueError(f"env copy {k} has agents {list(e.possible_agents)}, copy 0 has "
                                 f"{self.possible_agents}: env_fn must build the same env every time")
        self.n_envs = n_envs
        self.n_agents = len(self.possible_agents)
        obs_space = _common_space(self.envs[0], self.possible_agents, "observation")
        if not isinstance(obs_space, gymnasium.spaces.Box):
            raise ValueError(f"ParallelAgentVecEnv needs Box observation spaces, got {obs_space}")
        act_space = _common_space(self.envs[0], self.possible_agents, "action")
        slot_space: gymnasium.spaces.Box | gymnasium.spaces.Discrete
        self._discrete: gymnasium.spaces.Discrete | None = None
        if isinstance(act_space, gymnasium.spaces.Discrete):
            self._discrete = act_space
            self.act_dim = 1
            slot_space = gymnasium.spaces.Discrete(int(act_space.n))
            self._low = self._high = np.zeros(0, np.float32)
        elif isinstance(act_space, gymnasium.spaces.Box):
            if not (np.all(np.isfinite(act_space.low)) and np.all(np.isfinite(act_space.high))):
                raise ValueError(f"ParallelAgentVecEnv maps [-1, 1] onto the env's action Box, which needs finite "
                                 f"bounds; got {act_space}")
            self._low = act_space.low.reshape(-1).astype(np.float32)
            self._high = act_space.high.reshape(-1).astype(np.float32)
            self.act_dim = int(np.prod(act_space.shape))
            slot_space = gymnasium.spaces.Box(-1.0, 1.0, (self.act_dim,), np.float32)
        else:
            raise ValueError(f"ParallelAgentVecEnv needs Box or Discrete action spaces, got {act_space}")
        self.env_action_space: gymnasium.spaces.Box | gymnasium.spaces.Discrete = act_space
        self.obs_dim = int(np.prod(obs_space.shape))
        # the env's own global state where it declares one (MPE does), else the agents' observations
        self._own_state = isinstance(getattr(self.envs[0], "state_space", None), gymnasium.spaces.Box)
        state_dim = (int(np.prod(self.envs[0].state_space.shape)) if self._own_state
                     else self.n_agents * self.obs_dim)
        self.state_space = gymnasium.spaces.Box(-np.inf, np.inf, (state_dim,), np.float32)
        self.render_mode = None
        self._actions: np.ndarray | None = None
        self._obs = np.zeros((n_envs, self.n_agents, self.obs_dim), np.float32)
        self._alive = np.zeros((n_envs, self.n_agents), bool)
        self.env_steps = 0
        self.episodes = 0
        VecEnv.__init__(  # AgentVecEnv.__init__ builds a batched core: skip it, keep its VecEnv API
            self, n_envs * self.n_agents,
            gymnasium.spaces.Box(-np.inf, np.inf, (self.obs_dim,), np.float32),
            slot_space,
        )

    # ------------------------------------------------------------------------------------------- helpers
    def _store_obs(self, b: int, obs: dict[str, Any]) -> None:
        """Env ``b``'s observations into its row (zeros for agents absent from ``obs``), and who is alive."""
        env = self.envs[b]
        self._obs[b] = 0.0
        self._alive[b] = False
        live = set(env.agents)
        for i, agent in enumerate(self.possible_agents):
            if agent in obs and agent in live:
                self._obs[b, i] = np.asarray(obs[agent], dtype=np.float32).reshape(-1)
                self._alive[b, i] = True

    def _state_row(self, b: int) -> np.ndarray:
        if self._own_state:
            return np.asarray(self.envs[b].state(), dtype=np.float32).reshape(-1)
        return self._obs[b].reshape(-1).copy()

    def _env_actions(self, raw: np.ndarray, alive: np.ndarray) -> list[list[Any]]:
        """Every slot's action as the env receives it, ``[b][i]``, from a step's slot actions (checked).

        A Box env gets ``action_map``'s float32 array in its action shape, a ``Discrete(n, start)`` env the Python
        int ``start + k``; a slot that is not ``alive`` is not checked and its entry is a placeholder, never sent.

        Raises:
            ValueError: a wrong shape, a non-real dtype, a non-finite Box action or a discrete action that is not
                a whole number in ``0 .. n - 1``, of a live agent.
        """
        B, N = self.n_envs, self.n_agents
        if self._discrete is not None:
            start = int(self._discrete.start)
            meaning = f"env action {start} + k" if start else ""
            choices = discrete_actions(raw, B, N, int(self._discrete.n), alive=alive, meaning=meaning)
            return (choices + start).tolist()
        env_actions = box_actions(raw, B, N, self._low, self._high, alive=alive)
        shape = self.env_action_space.shape
        return [[env_actions[b, i].reshape(shape) for i in range(N)] for b in range(B)]

    def _reset_env(self, b: int, seed: int | None, options: dict | None = None) -> dict[str, Any]:
        obs, infos = self.envs[b].reset(seed=seed, options=options)
        self._store_obs(b, obs)
        return infos

    # ------------------------------------------------------------------------------------------- VecEnv API
    def reset(self) -> np.ndarray:
        """Reset every env, using the seeds given to ``seed()`` (if any) once.

        Returns:
            Observations, shape ``(B * N, obs_dim)`` float32.
        """
        N = self.n_agents
        per_env = env_seeds(self._seeds, self.n_envs, N)
        self.reset_infos = [{} for _ in range(self.num_envs)]
        for b in range(self.n_envs):
            options = self._options[b * N] if self._options else None
            infos = self._reset_env(b, per_env[b], options or None)
            for i, agent in enumerate(self.possible_agents):
                self.reset_infos[b * N + i] = dict(infos.get(agent, {}))
        self._reset_seeds()
        self._reset_options()
        return self._obs.reshape(self.num_envs, -1).copy()

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """Step every env with the stored actions; auto-reset envs whose episode ended.

        Returns:
            Observations ``(B * N, obs_dim)`` float32, rewards ``(B * N,)`` float32, dones ``(B * N,)`` bool
            and one info dict per slot.

        Raises:
            RuntimeError: without a preceding ``step_async``.
            ValueError: on a wrong shape, or a non-real or non-finite action of a live agent, or (``Discrete``) a
                live agent's action that is not a whole number in ``0 .. n - 1`` (no env steps).
        """
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        raw = np.asarray(self._actions)
        self._actions = None
        B, N = self.n_envs, self.n_agents
        alive = self._alive.copy()  # who acts in this step
        env_actions = self._env_actions(raw, alive)

        rewards = np.zeros((B, N), np.float32)
        dones = np.zeros((B, N), bool)
        infos: list[dict[str, Any]] = [{} for _ in range(B * N)]
        index = {a: i for i, a in enumerate(self.possible_agents)}
        for b, env in enumerate(self.envs):
            acting = [a for i, a in enumerate(self.possible_agents) if alive[b, i]]
            obs, rew, term, trunc, info = env.step({a: env_actions[b][index[a]] for a in acting})
            agent_rewards = np.array([float(rew.get(a, 0.0)) for a in acting], dtype=np.float64)
            team = 0.0
            if agent_rewards.size:
                team = float(agent_rewards.sum() if self.team_reward == "sum" else agent_rewards.mean())
            ended = not env.agents or all(bool(term.get(a, False)) or bool(trunc.get(a, False)) for a in acting)
            self._store_obs(b, obs)
            for i, a in enumerate(self.possible_agents):
                slot_info: dict[str, Any] = dict(info.get(a, {})) if a in acting else {}
                slot_info["agent_reward"] = float(rew.get(a, 0.0)) if a in acting else 0.0
                infos[b * N + i] = slot_info
                if alive[b, i]:
                    rewards[b, i] = team
                    if a in obs:  # its real last observation, even if it has just left
                        self._obs[b, i] = np.asarray(obs[a], dtype=np.float32).reshape(-1)
            if ended:
                dones[b] = True
                self.episodes += 1
                terminal_obs = self._obs[b].copy()
                terminal_state = self._state_row(b)
                self._reset_env(b, None)
                for i, a in enumerate(self.possible_agents):
                    truncated = bool(trunc.get(a, False)) and not bool(term.get(a, False)) and bool(alive[b, i])
                    infos[b * N + i].update(terminal_observation=terminal_obs[i], terminal_state=terminal_state,
                                            **{"TimeLimit.truncated": truncated})
        self.env_steps += B
        live_now = self._alive.reshape(B * N)
        for slot in range(B * N):
            infos[slot]["alive"] = bool(live_now[slot])
        obs_out = self._obs.reshape(B * N, -1).copy()
        return obs_out, rewards.reshape(B * N), dones.reshape(B * N), infos

    def close(self) -> None:
        """Close every env."""
        for env in self.envs:
            env.close()

    # ------------------------------------------------------------------------------------------- extras
    def alive_mask(self) -> np.ndarray:
        """Slots whose current observation belongs to a live agent, shape ``(B * N,)`` bool (a copy)."""
        return self._alive.reshape(self.num_envs).copy()

    def state(self) -> np.ndarray:
        """Global state of every env for a centralised critic, shape ``(B, state_dim)`` float32.

        Slot ``b * N + i`` belongs to row ``b``.
        """
        return np.stack([self._state_row(b) for b in range(self.n_envs)])
