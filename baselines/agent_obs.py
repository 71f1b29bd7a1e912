"""``AgentDictObs``: the ``Dict`` observation of the raw-action baselines over an ``AgentVecEnv``.

| key | shape per slot | content |
|---|---|---|
| ``obs`` | ``(obs_dim,)`` float32 | the agent's own observation (``AgentVecEnv``'s) |
| ``agent`` | ``(1,)`` float32 | the slot's agent index ``i`` in ``0..N-1`` (slot ``b * N + i``) |
| ``state`` | ``(state_dim,)`` float32 | with ``with_state`` only: the env's ``state()``, the same for its N slots |

The agent index lets a banked policy pick agent ``i``'s parameters (``ippo_independent``); the state feeds
MAPPO's centralised critic. ``terminal_observation`` in an ending slot's info becomes the same dict, with the
env's final state (``AgentVecEnv``'s ``terminal_state``). ``agent_obs_dict`` builds the dict from a raw batch,
so evaluation on a bare batched core feeds the policy exactly what training did.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from stable_baselines3.common.vec_env import VecEnvWrapper

from baselines.agent_vec_env import AgentVecEnv


def agent_obs_dict(obs: np.ndarray, state: np.ndarray | None, n_agents: int) -> dict[str, np.ndarray]:
    """The policy input of ``B * N`` slots.

    Args:
        obs: ``(B * N, obs_dim)`` (or ``(B, N, obs_dim)``) per-agent observations.
        state: ``(B, state_dim)`` global states, or None for no ``state`` key.
        n_agents: ``N``.

    Returns:
        ``{"obs": (B * N, obs_dim), "agent": (B * N, 1)[, "state": (B * N, state_dim)]}``, float32.
    """
    obs = np.asarray(obs, dtype=np.float32)
    obs = obs.reshape(-1, obs.shape[-1])
    n_envs = obs.shape[0] // n_agents
    out = {"obs": obs, "agent": np.tile(np.arange(n_agents, dtype=np.float32), n_envs)[:, None]}
    if state is not None:
        out["state"] = np.repeat(np.asarray(state, dtype=np.float32), n_agents, axis=0)
    return out


class AgentDictObs(VecEnvWrapper):
    """Wrap an ``AgentVecEnv`` so that each slot observes the dict of the module docstring.

    Args:
        venv: the ``AgentVecEnv``.
        with_state: add the global ``state`` key (MAPPO).
    """

    venv: AgentVecEnv  # what __init__ accepts (VecEnvWrapper types it as any VecEnv)

    def __init__(self, venv: AgentVecEnv, with_state: bool = False) -> None:
        if not isinstance(venv, AgentVecEnv):
            raise ValueError(f"AgentDictObs wraps an AgentVecEnv, got {type(venv).__name__}")
        self.with_state = bool(with_state)
        keys: dict[str, gymnasium.Space] = {
            "obs": venv.observation_space,
            "agent": gymnasium.spaces.Box(0.0, float(venv.n_agents - 1), (1,), np.float32),
        }
        if self.with_state:
            keys["state"] = venv.state_space
        super().__init__(venv, observation_space=gymnasium.spaces.Dict(keys))

    def _wrap(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        return agent_obs_dict(obs, self.venv.state() if self.with_state else None, self.venv.n_agents)

    def reset(self) -> dict[str, np.ndarray]:
        """Reset the wrapped env; the dict of its first observations."""
        return self._wrap(self.venv.reset())

    def step_wait(self) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """Step the wrapped env; observations (and terminal observations) as dicts."""
        obs, rewards, dones, infos = self.venv.step_wait()
        N = self.venv.n_agents
        for slot in np.flatnonzero(dones).tolist():
            info = infos[slot]
            terminal = {"obs": info["terminal_observation"], "agent": np.array([slot % N], dtype=np.float32)}
            if self.with_state:
                terminal["state"] = info["terminal_state"]
            info["terminal_observation"] = terminal
        return self._wrap(obs), rewards, dones, infos
