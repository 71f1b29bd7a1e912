"""The PettingZoo ``ParallelEnv`` view over a batched core with one slot.

The view owns no rules: it validates the dict of actions, stacks it into a ``(1, N, act_dim)`` array, steps
the core and unpacks the result into PettingZoo's dicts. So a researcher's PettingZoo env and our fast
batched trainers can never disagree.

Choices a user may meet:
* Actions may be any real dtype (float32, float64, int) and shape ``(act_dim,)``; a NaN/inf, a complex,
  string or object dtype, a wrong shape, or a missing/unknown agent key raises ``ValueError`` naming the agent,
  before anything changes (the env stays usable).
* The dict must hold every live agent (``agents``). It may also hold agents that have left (in
  ``possible_agents`` but no longer in ``agents``, e.g. delivered HCT workers): their actions are accepted and
  ignored, whatever their value, as wrappers that keep a fixed set of agents (TorchRL's ``PettingZooWrapper``)
  send them. A name that is not in ``possible_agents`` is refused.
* ``step`` before ``reset`` or after the episode ended raises ``RuntimeError``.
* Every agent acting in a step gets the same team reward. Agents that leave (HCT workers destroyed on
  delivery) are ``terminated`` in that step's dicts and are gone from ``agents`` afterwards.
* On the last step every agent's info holds ``is_success``; other steps give empty infos.
* ``render()`` with ``render_mode=None`` warns and returns ``None`` (Gymnasium's convention).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, ClassVar, NoReturn

import gymnasium
import numpy as np
from gymnasium.utils import EzPickle
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec_wrapper

from cg_envs.core.batched import ACTION_KINDS, BatchedSim, BatchedSimClass, action_fault

if TYPE_CHECKING:
    from cg_envs import EnvConfigClass
    from cg_envs.render.human import Window


class BatchedParallelEnv(ParallelEnv, EzPickle):
    """Base of the AII and HCT ParallelEnvs: a dict API over a batch of one.

    Subclasses set ``metadata``, ``agent_prefix``, ``_config_cls``, ``_sim_cls`` and ``_make_frame``.
    """

    metadata: ClassVar[dict[str, Any]]
    agent_prefix: ClassVar[str]
    _config_cls: ClassVar[EnvConfigClass]
    _sim_cls: ClassVar[BatchedSimClass]

    def __init__(self, *, render_mode: str | None = None, **kwargs: Any) -> None:
        EzPickle.__init__(self, render_mode=render_mode, **kwargs)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self.config = self._config_cls.from_kwargs(**kwargs)
        self.sim: BatchedSim = self._sim_cls(self.config, n_envs=1)
        n = self.sim.n_agents
        self.possible_agents = [f"{self.agent_prefix}_{i}" for i in range(n)]
        self.agent_name_mapping = {a: i for i, a in enumerate(self.possible_agents)}
        self.agents: list[str] = []
        obs_space = gymnasium.spaces.Box(-np.inf, np.inf, (self.sim.obs_dim,), np.float32)
        act_space = gymnasium.spaces.Box(-1.0, 1.0, (self.sim.act_dim,), np.float32)
        # one space object per agent, built once (PettingZoo: spaces must be cached, not rebuilt per call)
        self.observation_spaces = {a: obs_space for a in self.possible_agents}
        self.action_spaces = {a: act_space for a in self.possible_agents}
        self.state_space = gymnasium.spaces.Box(-np.inf, np.inf, (self.sim.state_dim,), np.float32)
        self.np_random = self.sim.rngs[0]
        self._window: Window | None = None

    def observation_space(self, agent: str) -> gymnasium.spaces.Box:
        """Observation space of ``agent`` (the same cached Box for all)."""
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> gymnasium.spaces.Box:
        """Action space of ``agent``: ``Box(-1, 1, (act_dim,), float32)``; longer vectors are scaled to norm 1."""
        return self.action_spaces[agent]

    # --------------------------------------------------------------------------------------------- API
    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Start an episode; ``seed`` reseeds the env's generator (``self.np_random``). ``options`` is unused."""
        self.sim.reset(seed=seed)
        self.np_random = self.sim.rngs[0]
        self.agents = self.possible_agents[:]
        obs = self.sim.observations()[0]
        observations = {a: obs[i] for i, a in enumerate(self.agents)}
        return observations, {a: {} for a in self.agents}

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Step every live agent at once. See the module docstring for validation and end-of-episode rules."""
        if not self.agents:
            raise RuntimeError(
                "step() called with no live agents: call reset() first (before the first episode or after one ended)"
            )
        agents = self.agents
        array = self._stack_actions(actions, agents)
        result = self.sim.step(array)
        ended = bool(result.terminated[0])
        obs = self.sim.observations()[0]
        idx = self.agent_name_mapping
        reward = float(result.reward[0])
        observations = {a: obs[idx[a]] for a in agents}
        rewards = dict.fromkeys(agents, reward)
        truncations = dict.fromkeys(agents, False)
        if ended:
            terminations = dict.fromkeys(agents, True)
            success = bool(result.success[0])
            infos = {a: {"is_success": success} for a in agents}
            self.agents = []
        else:
            alive = self.sim.alive[0]
            terminations = {a: not alive[idx[a]] for a in agents}
            infos = {a: {} for a in agents}
            if len(agents) != int(alive.sum()):
                self.agents = [a for a in agents if alive[idx[a]]]
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    def _stack_actions(self, actions: dict[str, Any], agents: list[str]) -> np.ndarray:
        """Validate the action dict and return it as a ``(1, N, act_dim)`` float64 array (dead rows zero)."""
        if not isinstance(actions, dict):
            raise ValueError(f"actions must be a dict {{agent: action}}, got {type(actions).__name__}")
        if len(actions) != len(agents) or actions.keys() != set(agents):
            # an agent that has left (in possible_agents, not in agents) may still be sent an action, which is
            # ignored unread: TorchRL's PettingZooWrapper, for one, sends an action for every possible agent
            live = set(agents)
            missing = sorted(live - actions.keys(), key=lambda a: self.agent_name_mapping[a])
            unknown = sorted(str(k) for k in actions.keys() - live if k not in self.agent_name_mapping)
            if missing or unknown:
                raise ValueError(
                    "actions must hold every live agent (actions of agents that have left are ignored); "
                    f"missing: {missing}, unknown: {unknown}"
                )
        d = self.sim.act_dim
        stacked: np.ndarray | None = None
        try:
            values = [np.asarray(actions[a]) for a in agents]
            # the dtype rule per action, as the core applies it: stacking would turn a bool row into floats
            if all(v.dtype.kind in ACTION_KINDS for v in values):
                stacked = np.asarray(values)
        except (ValueError, TypeError):
            stacked = None
        if stacked is None or stacked.shape != (len(agents), d) or not np.isfinite(stacked).all():
            self._raise_bad_action(actions, agents)
        array = np.zeros((1, self.sim.n_agents, d))
        if len(agents) == self.sim.n_agents:
            array[0] = stacked
        else:
            array[0, [self.agent_name_mapping[a] for a in agents]] = stacked
        return array

    def _raise_bad_action(self, actions: dict[str, Any], agents: list[str]) -> NoReturn:
        """Find the first bad action and raise a ``ValueError`` that names its agent and the fault."""
        for a in agents:
            self.check_action(a, actions[a])
        raise ValueError("actions could not be stacked into an array")  # unreachable unless numpy changes

    def check_action(self, agent: str, action: Any) -> None:
        """Raise ``ValueError`` naming ``agent`` if ``action`` breaks the rule of ``step`` (and of the core).

        The AEC env calls this for each action as it is given, so a bad one is refused at once and can be
        retried, instead of failing (under another agent's name) when the last agent acts.
        """
        fault = action_fault(action, self.sim.act_dim)
        if fault is not None:
            raise ValueError(f"action of {agent} {fault}")

    def state(self) -> np.ndarray:
        """Global entity table of the current episode, shape ``(state_dim,)`` float32."""
        return self.sim.state()[0]

    def render(self) -> np.ndarray | None:
        """Draw the scene: an ``(H, W, 3) uint8`` frame in ``rgb_array`` mode; a window in ``human`` mode."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        frame = self._make_frame()
        if self.render_mode == "rgb_array":
            return frame
        from cg_envs.render.human import show_frame

        self._window = show_frame(frame, self._window, title=self.metadata["name"])
        return None

    def _make_frame(self) -> np.ndarray:
        raise NotImplementedError

    def close(self) -> None:
        """Close the human-mode window, if any."""
        if self._window is not None:
            from cg_envs.render.human import close_window

            close_window(self._window)
            self._window = None


class ValidatingAECWrapper(parallel_to_aec_wrapper):
    """PettingZoo's ``parallel_to_aec`` over a ``BatchedParallelEnv``, checking each action when it is given.

    PettingZoo's wrapper stores each agent's action and validates nothing until the last agent acts; then a
    bad early action fails under whichever agent the parallel env names first, and every retry fails until
    ``reset()``. Here a bad action raises ``ValueError`` naming the acting agent, nothing is stored, the turn
    stays with that agent and a corrected action can be given.
    """

    def step(self, action: Any) -> None:
        """Act for ``agent_selection``; ``None`` for an agent that is done (PettingZoo's dead step)."""
        agent = self.agent_selection
        if not (self.terminations[agent] or self.truncations[agent]):
            self.env.check_action(agent, action)
        super().step(action)
