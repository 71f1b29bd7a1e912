"""``AgentMLPPolicy``: the actor-critic of the raw-action baselines (IPPO, independent PPO, MAPPO).

One SB3 ``ActorCriticPolicy`` covers the three baselines by two switches:

| method | ``banked`` | ``critic`` | parameters |
|---|---|---|---|
| ``ippo`` | False | ``"obs"`` | one actor and one critic shared by all agents (agents are batch rows) |
| ``ippo_independent`` | True | ``"obs"`` | N actors, N critics and N log-stds, agent ``i`` uses bank ``i`` only |
| ``mappo`` | False | ``"state"`` | one shared actor on the local observation, one critic on the global state |

Inputs (a ``Dict`` observation, from ``baselines.agent_obs.AgentDictObs``): ``obs`` ``(batch, obs_dim)`` the
agent's own observation (the only input of the actor), ``agent`` ``(batch, 1)`` the agent's index ``0..N-1``
(used only to pick the bank; it is not an input feature), and for MAPPO ``state`` ``(batch, state_dim)`` the
env's global state (the only input of the critic).

Actions: for a ``Box`` action space a diagonal Gaussian over the ``act_dim`` accelerations with a
state-independent log-std (SB3's default for Box actions), clipped to ``[-1, 1]`` by SB3 before the env sees
them; for a ``Discrete(n)`` space (MPE's discrete moves) a categorical over the ``n`` choices, whose logits are
the actor's output (no log-std parameter then). MLPs are ``hidden`` wide
with tanh and SB3's orthogonal initialisation (gain sqrt(2) hidden, 0.01 action mean, 1 value).

Independence (``banked=True``): every weight, bias and log-std is a bank of N slices; a sample of agent ``i``
flows through slice ``i`` only, so the gradient of agent ``i``'s samples is zero on every other slice (the test
``test_banked_gradient_touches_only_its_agent`` checks a step on agent 0's samples changes agent 0's slices
only). What still couples the agents, as in any implementation that trains them in one PPO update: the
per-minibatch advantage normalisation, the global gradient-norm clip, and Adam's moment estimates of a slice
carrying over minibatches that hold no sample of that agent (never the case in practice: every minibatch
holds samples of every agent). Banking is computed by sorting the batch by agent once per forward and running
one matmul per agent and layer.
"""

from __future__ import annotations

from typing import Any, Literal, cast, overload

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.distributions import CategoricalDistribution, DiagGaussianDistribution, Distribution
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.type_aliases import PyTorchObs, Schedule
from torch import nn

CRITIC_INPUTS = ("obs", "state")


class _Groups:
    """A batch sorted by bank: ``order`` (rows sorted by bank), ``counts`` per bank, ``inverse`` to unsort."""

    def __init__(self, bank: th.Tensor, n_banks: int) -> None:
        self.order = th.argsort(bank, stable=True)
        self.counts = th.bincount(bank, minlength=n_banks).tolist()
        self.inverse = th.argsort(self.order)


class BankedMLP(nn.Module):
    """``n_banks`` independent MLPs of the same shape; row ``r`` of a batch goes through bank ``bank[r]``.

    With ``n_banks == 1`` it is a plain MLP over the whole batch.

    Args:
        n_banks: number of independent parameter sets.
        sizes: layer widths, input first, output last.
        out_gain: orthogonal-init gain of the last layer (hidden layers use sqrt(2)).
        activation: activation class between layers.
    """

    def __init__(self, n_banks: int, sizes: list[int], out_gain: float, activation: type[nn.Module] = nn.Tanh):
        super().__init__()
        self.n_banks = int(n_banks)
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for k, (fan_in, fan_out) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
            gain = out_gain if k == len(sizes) - 2 else float(np.sqrt(2))
            w = th.empty(self.n_banks, fan_in, fan_out)
            for n in range(self.n_banks):
                nn.init.orthogonal_(w[n], gain=gain)
            self.weights.append(nn.Parameter(w))
            self.biases.append(nn.Parameter(th.zeros(self.n_banks, fan_out)))
        self.act = activation()

    def _mlp(self, x: th.Tensor, n: int) -> th.Tensor:
        last = len(self.weights) - 1
        for k, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            x = th.addmm(b[n], x, w[n])
            if k < last:
                x = self.act(x)
        return x

    def forward(self, x: th.Tensor, groups: _Groups | None) -> th.Tensor:
        """Apply each row's bank.

        Args:
            x: ``(batch, sizes[0])``.
            groups: the batch's bank grouping (None when ``n_banks == 1``).

        Returns:
            ``(batch, sizes[-1])``.
        """
        if self.n_banks == 1:
            return self._mlp(x, 0)
        if groups is None:
            raise ValueError(f"a BankedMLP of {self.n_banks} banks needs the batch's grouping by bank")
        chunks = x[groups.order].split(groups.counts)
        out = th.cat([self._mlp(c, n) for n, c in enumerate(chunks)])
        return out[groups.inverse]


class AgentMLPPolicy(ActorCriticPolicy):
    """Actor-critic MLP over one agent's observation (see the module docstring for the three variants).

    Args:
        observation_space: ``Dict`` with ``obs`` and ``agent`` (and ``state`` when ``critic="state"``).
        action_space: ``Box`` of the accelerations, or ``Discrete(n)`` moves.
        lr_schedule: learning-rate schedule.
        hidden: hidden-layer widths of the actor and of the critic.
        banked: one independent parameter set per agent (``ippo_independent``).
        critic: the critic's input, ``"obs"`` (IPPO) or ``"state"`` (MAPPO's centralised critic).
        log_std_init: initial log standard deviation of the actions (``Box`` actions only).
        activation_fn: activation class.
        ortho_init: accepted for SB3 compatibility; the layers are always orthogonally initialised.
        use_sde: must be False.
        optimizer_class: optimizer class.
        optimizer_kwargs: optimizer keyword arguments (default for Adam: ``eps=1e-5``, as SB3).
        **kwargs: other ``ActorCriticPolicy`` arguments SB3 passes (``normalize_images``...).

    Raises:
        ValueError: on a space without the needed keys, an unknown ``critic``, or ``use_sde=True``.
    """

    # what __init__ accepts (it checks both; SB3 types them as any space)
    observation_space: spaces.Dict
    action_space: spaces.Box | spaces.Discrete
    action_dist: DiagGaussianDistribution | CategoricalDistribution  # set by _build

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        hidden: tuple[int, ...] | list[int] = (64, 64),
        banked: bool = False,
        critic: str = "obs",
        log_std_init: float = 0.0,
        activation_fn: type[nn.Module] = nn.Tanh,
        ortho_init: bool = True,
        use_sde: bool = False,
        optimizer_class: type[th.optim.Optimizer] = th.optim.Adam,
        optimizer_kwargs: dict[str, Any] | None = None,
        **kwargs: Any,
    ) -> None:
        if use_sde:
            raise ValueError("AgentMLPPolicy does not support use_sde=True")
        if critic not in CRITIC_INPUTS:
            raise ValueError(f"critic must be one of {CRITIC_INPUTS}, got {critic!r}")
        if not isinstance(observation_space, spaces.Dict):
            raise ValueError(f"AgentMLPPolicy needs a Dict observation space (AgentDictObs), got {observation_space}")
        needed = {"obs", "agent"} | ({"state"} if critic == "state" else set())
        missing = needed - set(observation_space.spaces)
        if missing:
            raise ValueError(f"observation space lacks key(s) {sorted(missing)}; it has {sorted(observation_space)}")
        if not isinstance(action_space, spaces.Box | spaces.Discrete):
            raise ValueError(f"AgentMLPPolicy needs Box or Discrete actions, got {action_space}")
        self.hidden = [int(h) for h in hidden]
        if not self.hidden or min(self.hidden) < 1:
            raise ValueError(f"hidden must be a non-empty list of positive widths, got {hidden!r}")
        self.banked = bool(banked)
        self.critic_input = critic
        self.n_agents = int(cast(spaces.Box, observation_space["agent"]).high.max()) + 1  # AgentDictObs: a Box
        if optimizer_kwargs is None:
            optimizer_kwargs = {"eps": 1e-5} if optimizer_class == th.optim.Adam else {}
        super().__init__(
            observation_space, action_space, lr_schedule, activation_fn=activation_fn, ortho_init=ortho_init,
            use_sde=False, log_std_init=log_std_init, optimizer_class=optimizer_class,
            optimizer_kwargs=optimizer_kwargs, **kwargs,
        )

    def _build(self, lr_schedule: Schedule) -> None:
        n_banks = self.n_agents if self.banked else 1
        space = self.action_space
        discrete = isinstance(space, spaces.Discrete)
        act_dim = int(space.n) if isinstance(space, spaces.Discrete) else int(np.prod(space.shape))
        # the observation keys of AgentDictObs are Boxes (gymnasium types a Dict's item as any space)
        obs_dim = int(cast(spaces.Box, self.observation_space["obs"]).shape[0])
        critic_dim = int(cast(spaces.Box, self.observation_space[self.critic_input]).shape[0])
        self.actor = BankedMLP(n_banks, [obs_dim, *self.hidden, act_dim], 0.01, self.activation_fn)
        self.critic = BankedMLP(n_banks if self.critic_input == "obs" else 1, [critic_dim, *self.hidden, 1], 1.0,
                                self.activation_fn)
        if discrete:  # the actor's outputs are the logits
            self.action_dist = CategoricalDistribution(act_dim)
        else:
            self.log_std = nn.Parameter(th.full((n_banks, act_dim), float(self.log_std_init)))
            self.action_dist = DiagGaussianDistribution(act_dim)
        # torch types Optimizer.__init__ without ``lr`` (its subclasses take it); SB3 ignores the same line
        self.optimizer = self.optimizer_class(  # type: ignore[call-arg]
            self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs
        )

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        for key in ("net_arch", "full_std", "use_expln", "squash_output", "features_extractor_class",
                    "features_extractor_kwargs", "share_features_extractor", "use_sde"):
            data.pop(key, None)
        data.update(hidden=self.hidden, banked=self.banked, critic=self.critic_input, log_std_init=self.log_std_init)
        return data

    # ------------------------------------------------------------------ forward passes
    @overload
    def _heads(self, obs: PyTorchObs, value: Literal[True] = ...) -> tuple[Distribution, th.Tensor]: ...

    @overload
    def _heads(self, obs: PyTorchObs, value: Literal[False]) -> tuple[Distribution, None]: ...

    def _heads(self, obs: PyTorchObs, value: bool = True) -> tuple[Distribution, th.Tensor | None]:
        obs = cast(dict[str, th.Tensor], obs)  # a Dict observation space (checked in __init__): a dict of tensors
        x = obs["obs"].float()
        groups, bank = None, None
        if self.banked:
            bank = obs["agent"].reshape(-1).long()
            groups = _Groups(bank, self.n_agents)
        out = self.actor(x, groups)
        dist: Distribution
        if isinstance(self.action_dist, CategoricalDistribution):
            dist = self.action_dist.proba_distribution(out)
        else:
            log_std = self.log_std[0].expand(x.shape[0], -1) if bank is None else self.log_std[bank]
            dist = self.action_dist.proba_distribution(out, log_std)
        if not value:
            return dist, None
        if self.critic_input == "state":
            v = self.critic(obs["state"].float(), None)
        else:
            v = self.critic(x, groups)
        return dist, v

    def forward(self, obs: PyTorchObs, deterministic: bool = False) -> tuple[th.Tensor, th.Tensor, th.Tensor]:
        """Sample actions; return ``(actions, values (batch, 1), log_prob (batch,))``."""
        dist, values = self._heads(obs)
        actions = dist.get_actions(deterministic=deterministic)
        return actions, values, dist.log_prob(actions)

    def evaluate_actions(
        self, obs: PyTorchObs, actions: th.Tensor
    ) -> tuple[th.Tensor, th.Tensor, th.Tensor | None]:
        """Values ``(batch, 1)``, log-probabilities ``(batch,)`` and entropies ``(batch,)`` of given actions."""
        dist, values = self._heads(obs)
        return values, dist.log_prob(actions), dist.entropy()

    def get_distribution(self, obs: PyTorchObs) -> Distribution:
        """The action distribution."""
        return self._heads(obs, value=False)[0]

    def predict_values(self, obs: PyTorchObs) -> th.Tensor:
        """Values ``(batch, 1)``."""
        return self._heads(obs)[1]

    def _predict(self, observation: PyTorchObs, deterministic: bool = False) -> th.Tensor:
        return self.get_distribution(observation).get_actions(deterministic=deterministic)
