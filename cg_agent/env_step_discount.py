"""GAE with the discount applied per env step, for a controller that decides on a schedule (semi-MDP discounting).

Under Time Step Degeneration one controller decision is followed by ``k`` env steps before the next one: ``k = 0``
between the head start's moves inside one env step, ``k = t_deg`` afterwards (``cg_agent.cg_core``). SB3's GAE
discounts by ``gamma`` once per decision whatever ``k`` is; this buffer discounts a decision's successor by
``gamma ** k`` instead, so that a return is discounted by the env time it spans (Sutton, Precup and Singh 1999,
options as semi-Markov decisions). With it a loss delayed by a few env steps changes the return by ``~k`` times
as much as under per-decision discounting, which is what AII's loss-time signal before its first win is made
of (``docs/method.md``, section 10). The paper gives gamma = 0.99 without saying per what; per decision stays
the default.

``k`` is read from the observations the buffer already holds: the observation's ``time`` entry is the env time
fraction ``t / max_cycles`` (``cg_agent.cg_core``), so ``k = round((time' - time) * max_cycles)`` between a
decision and the next observation. The next observation after the buffer's last decision is the algorithm's
``_last_obs``, given to the buffer as ``next_observation``. GAE's lambda stays per decision:

    g_t = gamma ** k_t
    delta_t = r_t + g_t * V(s_t+1) * (1 - done_t) - V(s_t)
    A_t = delta_t + g_t * lambda * (1 - done_t) * A_t+1
    returns_t = A_t + V(s_t)

A decision that ends its episode is not bootstrapped, so its ``k`` does not matter (the next observation is then
the following episode's first, and ``k`` is clipped at 0).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.buffers import DictRolloutBuffer

TIME_KEY = "time"
"""The observation entry holding the env time fraction ``t / max_cycles``, shape ``(1,)``."""


class EnvStepDiscountBuffer(DictRolloutBuffer):
    """SB3's ``DictRolloutBuffer`` whose GAE discounts by ``gamma ** k`` for ``k`` env steps between decisions.

    Args:
        *args: as ``DictRolloutBuffer`` (buffer size, observation and action spaces, ...).
        time_scale: env steps per unit of the observation's ``time`` entry (the env's ``max_cycles``), > 0.
        **kwargs: as ``DictRolloutBuffer`` (``gamma``, ``gae_lambda``, ``n_envs``, ``device``).

    Raises:
        ValueError: ``time_scale`` not > 0, or an observation space without a ``time`` entry of shape ``(1,)``.
    """

    def __init__(self, *args: Any, time_scale: float, **kwargs: Any) -> None:
        if isinstance(time_scale, bool) or not isinstance(time_scale, int | float) or not time_scale > 0:
            raise ValueError(f"time_scale must be a number > 0 (the env's max_cycles), got {time_scale!r}")
        super().__init__(*args, **kwargs)
        if self.obs_shape.get(TIME_KEY) != (1,):
            raise ValueError(f"per-env-step discounting needs an observation entry {TIME_KEY!r} of shape (1,) "
                             f"(the env time fraction); this space has {sorted(self.obs_shape)}")
        self.time_scale = float(time_scale)
        self.next_observation: Callable[[], dict[str, np.ndarray]] | None = None
        """Returns the observation after the buffer's last decision (set by the algorithm)."""

    def spans(self) -> np.ndarray:
        """Env steps from each stored decision to the next observation, ``(buffer_size, n_envs)`` int.

        Raises:
            RuntimeError: ``next_observation`` was never set.
        """
        if self.next_observation is None:
            raise RuntimeError("EnvStepDiscountBuffer.next_observation is not set: the algorithm gives it the "
                               "observation that follows the last stored decision")
        times = self.observations[TIME_KEY][..., 0].astype(np.float64)  # (n, B)
        after = np.asarray(self.next_observation()[TIME_KEY], dtype=np.float64).reshape(1, self.n_envs)
        steps = np.rint((np.concatenate([times[1:], after]) - times) * self.time_scale)
        return np.maximum(steps, 0).astype(np.int64)

    def compute_returns_and_advantage(self, last_values: th.Tensor, dones: np.ndarray) -> None:
        """GAE(lambda) advantages and lambda-returns with ``gamma ** k`` per decision (the module's formulas).

        Args:
            last_values: value estimates of the observations after the last decision, ``(n_envs,)``.
            dones: whether each slot's last decision ended its episode, ``(n_envs,)``.
        """
        discount = self.gamma ** self.spans().astype(np.float64)  # (n, B)
        next_values = np.concatenate([self.values[1:], last_values.detach().cpu().numpy().reshape(1, -1)])
        next_live = 1.0 - np.concatenate([self.episode_starts[1:], dones.reshape(1, -1).astype(np.float32)])
        advantage = np.zeros(self.n_envs, dtype=np.float64)
        for step in range(self.buffer_size - 1, -1, -1):
            keep = discount[step] * next_live[step]
            delta = self.rewards[step] + keep * next_values[step] - self.values[step]
            advantage = delta + keep * self.gae_lambda * advantage
            self.advantages[step] = advantage
        self.returns = self.advantages + self.values
