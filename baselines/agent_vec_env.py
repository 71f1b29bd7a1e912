"""``AgentVecEnv``: every agent of B batched envs as one slot of an SB3 ``VecEnv`` (raw per-agent actions).

This is the vector env of the raw-action baselines (parameter-shared IPPO, MAPPO): one network sees each
agent as a batch row, so SB3's stock algorithms train it unchanged. There are ``n_envs * N`` slots, slot
``b * N + i`` being agent ``i`` of env ``b``; everything runs in one process over one batched core.

| | |
|---|---|
| Slots | ``num_envs = n_envs * N``; slot ``b * N + i`` is agent ``i`` of env ``b`` |
| Observation | the agent's own observation, ``Box(-inf, inf, (obs_dim,), float32)``, as ``sim.observations()`` |
| Action | ``Box(-1, 1, (act_dim,), float32)`` per slot; the batch ``(n_envs * N, act_dim)`` |
| Reward | the team reward of the slot's env, the same for its N slots, float32 (0 for a destroyed agent) |
| Done | the slot's env ended this step (both benchmarks end by task rules, so never a truncation) |
| ``state()`` | ``(n_envs, state_dim)`` float32, row ``b`` for the slots ``b * N .. b * N + N - 1`` |

Auto-reset (SB3 conventions): when env ``b`` ends, each of its N slots gets ``terminal_observation`` (that
agent's final observation), ``terminal_state`` (the env's final ``state()`` row), ``is_success`` and
``TimeLimit.truncated=False`` in its info, and the returned
observation is already the first of the env's next episode (drawn from the env's own generator).

Destroyed agents ("black death", as SuperSuit's ``black_death_v3``; only HCT destroys agents: the
carriers of a delivered cargo):

* The step in which an agent is destroyed is still its own: it gets that step's team reward (the delivery
  bonus it earned) and its real (all-zero) observation, with ``done=False`` unless the env ended.
* From then until its env ends, the slot observes zeros, gets reward 0 and ``done=False``; its actions are
  ignored (even NaN). At the env's end its slot gets ``done=True`` like every other slot of the env.
* ``infos[slot]["alive"]`` (every step) and ``alive_mask()`` (any time) say whether the slot's *current*
  observation belongs to a live agent, i.e. whether the next action from it takes effect. A learner that
  wants to drop dead transitions from its loss masks step ``t`` with the ``alive`` it held at ``t``
  (``alive_mask()`` before stepping, or the previous step's infos). Stock SB3 keeps them: they are harmless
  zero-reward transitions from a constant observation.

Seeding: ``seed(s)`` makes the next ``reset()`` seed env ``b`` with ``s + b`` (not ``s + b * N``), so env
``b`` replays exactly the episodes of the PettingZoo env reset with ``seed=s+b``, auto-resets included.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from cg_envs import get_entry
from cg_envs.core.batched import BatchedSim
from cg_envs.core.vec_seeding import seed_for_reset
from cg_envs.vec_plumbing import SharedCoreVecEnvMixin


class AgentVecEnv(SharedCoreVecEnvMixin, VecEnv):
    """SB3 ``VecEnv`` with one slot per agent of ``n_envs`` batched envs (see the module docstring).

    Args:
        env: registry name of the benchmark (``"aii"`` or ``"hct"``, see ``cg_envs.REGISTRY``).
        n_envs: number of envs ``B``; the VecEnv has ``B * N`` slots.
        **env_kwargs: fields of the env's config (``AIIConfig`` / ``HCTConfig``), e.g. ``max_cycles=50``.

    Raises:
        ValueError: on an unknown env name (listing the known ones), an unknown or out-of-range config
            keyword (the config's message), or ``n_envs`` not an integer >= 1.

    Attributes:
        sim: the batched core, ``B = n_envs`` slots.
        config: the env's config.
        n_envs: ``B``.
        n_agents: ``N``, agents per env.
        state_space: ``Box(-inf, inf, (state_dim,), float32)``, one row of ``state()``.
        env_steps: env steps taken so far (``n_envs`` per ``step``; one env step moves all N agents).
    """

    def __init__(self, env: str = "aii", n_envs: int = 8, **env_kwargs: Any) -> None:
        entry = get_entry(env)
        self.env_name = env
        self.config = entry.load_config_cls().from_kwargs(**env_kwargs)
        self.sim: BatchedSim = entry.load_sim_cls()(self.config, n_envs=n_envs)
        self.n_envs = self.sim.n_envs
        self.n_agents = self.sim.n_agents
        self.render_mode = None
        self._actions: np.ndarray | None = None
        self.env_steps = 0
        obs_space = gymnasium.spaces.Box(-np.inf, np.inf, (self.sim.obs_dim,), np.float32)
        act_space = gymnasium.spaces.Box(-1.0, 1.0, (self.sim.act_dim,), np.float32)
        self.state_space = gymnasium.spaces.Box(-np.inf, np.inf, (self.sim.state_dim,), np.float32)
        super().__init__(self.n_envs * self.n_agents, obs_space, act_space)

    # ------------------------------------------------------------------------------------------- VecEnv API
    def reset(self) -> np.ndarray:
        """Reset every env, using the seeds given to ``seed()`` (if any) once.

        Returns:
            Observations, shape ``(B * N, obs_dim)`` float32.
        """
        seed_for_reset(self.sim, self._seeds, slots_per_env=self.n_agents)  # env b is seeded s + b, not s + b * N
        self.sim.reset()
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self.sim.observations().reshape(self.num_envs, -1)

    def step_async(self, actions: np.ndarray) -> None:
        """Store the actions, ``(B * N, act_dim)`` (or ``(B, N, act_dim)``, as the scripted policies give), for
        ``step_wait``."""
        self._actions = actions

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """Step every env with the stored actions; auto-reset envs whose episode ended.

        Returns:
            Observations ``(B * N, obs_dim)`` float32, rewards ``(B * N,)`` float32, dones ``(B * N,)`` bool
            and one info dict per slot.

        Raises:
            RuntimeError: without a preceding ``step_async``, or before the first ``reset``.
            ValueError: on a wrong shape, or a non-real or non-finite action of a live agent (nothing changes).
        """
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        actions = np.asarray(self._actions)
        self._actions = None
        B, N, D = self.n_envs, self.n_agents, self.sim.act_dim
        if actions.shape not in ((B * N, D), (B, N, D)):
            raise ValueError(f"actions must have shape ({B * N}, {D}) (one row per slot) or ({B}, {N}, {D}), "
                             f"got {actions.shape}")
        actions = actions.reshape(B, N, D)
        alive = self.sim.alive.copy()  # who acts in this step (the sim updates alive in place)
        if not alive.all():
            actions = actions.copy()  # never write into the caller's array
            actions[~alive] = 0  # destroyed agents' actions are ignored, whatever they hold

        result = self.sim.step(actions)
        self.env_steps += B
        reward = np.where(alive, result.reward[:, None], 0.0).astype(np.float32).reshape(B * N)
        ended = result.terminated
        dones = np.repeat(ended, N)
        obs = self.sim.observations()  # a destroyed agent's row is already all zeros (HCTSim's specification)

        envs = np.flatnonzero(ended)
        if envs.size:
            terminal = obs[envs]  # fancy indexing copies: safe from the overwrite below
            terminal_state = self.sim.state()[envs]
            self.sim.reset_slots(envs)
            obs[envs] = self.sim.subset(envs).observations()  # only the new episodes' first observations
        infos: list[dict[str, Any]] = [{"alive": a} for a in self.sim.alive.reshape(B * N).tolist()]
        for k, b in enumerate(envs.tolist()):  # once per finished episode, not per step
            success = bool(result.success[b])
            for i in range(N):
                infos[b * N + i].update(
                    terminal_observation=terminal[k, i], terminal_state=terminal_state[k], is_success=success,
                    **{"TimeLimit.truncated": False},
                )
        return obs.reshape(B * N, -1), reward, dones, infos


    # ------------------------------------------------------------------------------------------- extras
    def alive_mask(self) -> np.ndarray:
        """Slots whose current observation belongs to a live agent, shape ``(B * N,)`` bool (a copy)."""
        return self.sim.alive.reshape(self.num_envs).copy()

    def state(self) -> np.ndarray:
        """Global state of every env for a centralised critic, shape ``(B, state_dim)`` float32.

        Slot ``b * N + i`` belongs to row ``b`` (``np.repeat(state, N, axis=0)`` gives one row per slot).
        """
        return self.sim.state()
