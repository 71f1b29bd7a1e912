"""The SuperSuit vector env of AII or HCT: the recipe researchers know, with the two fixes it needs here.

``supersuit_vec_env(env, n_envs)`` is the usual way to train one parameter-shared SB3 policy on a PettingZoo
env::

    concat_vec_envs_v1(pettingzoo_env_to_vec_env_v1(black_death_v3(parallel_env())), n_envs,
                       num_cpus=0, base_class="stable_baselines3")

It is our reference point for ``baselines.agent_vec_env.AgentVecEnv`` (the speed comparison is
``benchmarks/agent_vec_throughput.py``). With SuperSuit 3.11.0 and SB3 2.9.2 the plain recipe breaks twice
on our envs, so it is built here with two small fixes that leave SuperSuit's per-step work as it is:

* **Episode end** (Farama-Foundation/SuperSuit#265). 3.11.0's ``black_death_v3`` computes "episode over" as
  ``(terminations & truncations).all()``, which never holds for envs that terminate without truncating (both
  of ours). No slot ever gets ``done=True``, no auto-reset happens and the next step reaches the ended env,
  which raises ``RuntimeError``. Upstream changed it to ``|`` after 3.11.0; ``_BlackDeathEnds`` adds only the
  missing end: when the wrapped env has no agents left, every slot is terminated (never truncated: both
  benchmarks end by task rules).
* **Seeding** (SuperSuit 3.9.3-3.11.0 with SB3 2.9.2). ``seed()`` and ``reset(seed=...)`` of SuperSuit's SB3
  wrapper call ``seed`` on its inner ``ConcatVecEnv``, which has none (``AttributeError: 'ConcatVecEnv' object
  has no attribute 'seed'``), so ``PPO(..., seed=0)`` fails; unseeded training works. ``_SeededReset``
  stores the seed and hands it to ``ConcatVecEnv.reset(seed=s)`` at the next reset, once; two seeded runs
  are then bit-identical. (It also answers ``get_attr("render_mode")`` itself, which
  SB3's ``VecEnv`` constructor asks and ``ConcatVecEnv`` cannot answer.)

| | |
|---|---|
| Slots | ``num_envs = n_envs * N``; slot ``k * N + i`` is agent ``i`` (``possible_agents`` order) of env ``k`` |
| Observation, action | the ParallelEnv's per-agent spaces: ``Box(-inf, inf, (obs_dim,))``, ``Box(-1, 1, (act_dim,))`` |
| Reward | the team reward of the slot's env (0 for a destroyed agent), float32 |
| Done | the slot's env ended this step; ``done=True`` for all N slots of that env at once |
| Destroyed agents | black death: zero observation, reward 0, ``done=False`` until the env ends; actions ignored |

How it compares to ``AgentVecEnv(env, n_envs)``:

* The same slot order, spaces, rewards, dones and black death, and the same seeding convention: ``seed(s)``
  makes env ``k`` start from ``parallel_env().reset(seed=s + k)`` and its auto-resets continue that env's own
  generator. So the two vector envs seeded alike give the same observations, rewards and dones under the
  same actions, auto-resets included. Unseeded, every env draws its own entropy (SuperSuit copies the env
  by pickling, and our envs' ``EzPickle`` rebuilds each copy from its arguments).
* Infos and dtypes differ. Here an ended env's slots get ``terminal_observation`` (zeros for a slot destroyed
  earlier) and ``is_success`` (live agents only: a slot destroyed earlier has none), but no
  ``TimeLimit.truncated`` and no ``alive``; there is no ``alive_mask()`` or ``state()``. Dones are ``uint8``
  0/1 (SuperSuit's SB3 wrapper), not ``bool``.
* Here every step goes through PettingZoo's dicts, one ParallelEnv per env in a Python loop; ``AgentVecEnv``
  steps one batched core.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import supersuit
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn
from supersuit.multiagent_wrappers.black_death import black_death_par

from cg_envs import get_entry
from cg_envs.core.checks import check_int

__all__ = ["supersuit_vec_env"]


class _BlackDeathEnds(black_death_par):
    """``black_death_v3`` that also reports the episode end (Farama-Foundation/SuperSuit#265)."""

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Step as ``black_death_par``; when the wrapped env ended, every agent is terminated, none truncated."""
        obs, rewards, terms, truncs, infos = super().step(actions)
        if not self.env.agents:  # the wrapped env ended its episode (PettingZoo: no agents left)
            terms = dict.fromkeys(terms, True)
            truncs = dict.fromkeys(truncs, False)
            self.agents.clear()
        return obs, rewards, terms, truncs, infos


class _SeededReset(VecEnvWrapper):
    """Makes ``seed(s)`` work on SuperSuit's SB3 vector env: the next ``reset()`` seeds the envs with ``s``."""

    def __init__(self, venv: VecEnv, n_agents: int) -> None:
        super().__init__(venv)
        self._n_agents = n_agents
        self._seed: int | None = None

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Attribute of the wrapped envs; ``render_mode`` from the wrapper (``ConcatVecEnv`` has no ``get_attr``)."""
        if attr_name == "render_mode":
            return [self.venv.render_mode for _ in self._get_indices(indices)]
        return self.venv.get_attr(attr_name, indices)

    def seed(self, seed: int | None = None) -> list[int]:
        """Store ``seed`` for the next ``reset()``; ``None`` draws one from OS entropy, as SB3's ``VecEnv.seed`` does.

        Returns:
            The seed of each slot's env, ``seed + k`` for the N slots of env ``k``.
        """
        if seed is None:
            seed = int(np.random.default_rng().integers(np.iinfo(np.uint32).max))
        self._seed = int(seed)
        return [self._seed + k // self._n_agents for k in range(self.num_envs)]

    def reset(self) -> VecEnvObs:
        """Reset every env, with the seed given to ``seed()`` (if any), once.

        Returns:
            Observations, shape ``(n_envs * N, obs_dim)`` float32.
        """
        if self._seed is None:
            obs = self.venv.reset()
        else:
            # SuperSuit's SB3 wrapper would call ConcatVecEnv.seed (missing); its ConcatVecEnv seeds env k with s + k
            # (SuperSuit has no type information: SB3 types the wrapper's .venv as an SB3 VecEnv, not a ConcatVecEnv)
            obs, self.venv.reset_infos = self.venv.venv.reset(seed=self._seed)  # type: ignore[attr-defined]
            self._seed = None
        self.reset_infos = self.venv.reset_infos
        return obs

    def step_wait(self) -> VecEnvStepReturn:
        """Observations, rewards, dones and infos of the wrapped vector env."""
        return self.venv.step_wait()


def supersuit_vec_env(env: str, n_envs: int, **env_kwargs: Any) -> VecEnv:
    """SuperSuit's SB3 vector env over ``n_envs`` copies of the env's ParallelEnv (see the module docstring).

    Args:
        env: registry name of the benchmark (``"aii"`` or ``"hct"``, see ``cg_envs.REGISTRY``).
        n_envs: number of ParallelEnvs; the VecEnv has ``n_envs * N`` slots.
        **env_kwargs: keyword arguments of the env's ``parallel_env`` (config fields, e.g. ``max_cycles=50``).

    Returns:
        An SB3 ``VecEnv`` with ``n_envs * N`` slots, slot ``k * N + i`` being agent ``i`` of env ``k``.

    Raises:
        ValueError: on an unknown env name (listing the known ones), an unknown or out-of-range config
            keyword (the config's message), or ``n_envs`` not an integer >= 1.
    """
    check_int("n_envs", n_envs, 1)
    par = get_entry(env).load_module().parallel_env(**env_kwargs)
    n_agents = len(par.possible_agents)
    vec = supersuit.pettingzoo_env_to_vec_env_v1(_BlackDeathEnds(par))
    venv = supersuit.concat_vec_envs_v1(vec, int(n_envs), num_cpus=0, base_class="stable_baselines3")
    return _SeededReset(venv, n_agents)
