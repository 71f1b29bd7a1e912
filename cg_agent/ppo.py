"""Dual-clip PPO: SB3's PPO with the dual-clip policy objective of Ye et al. (2020).

Ye et al., "Mastering Complex Control in MOBA Games with Deep Reinforcement Learning", AAAI 2020, eq. 5.
PPO's clipped surrogate ``L_clip = min(r A, clip(r, 1 - eps, 1 + eps) A)`` is unbounded below when
``A < 0`` and the ratio ``r`` is large (a sample the new policy made far more likely although it was bad);
one such sample can dominate a minibatch. The dual clip bounds it: for ``A < 0`` the objective is
``max(L_clip, c A)`` with ``c > 1``, so the bound binds exactly when ``A < 0`` and ``r > c``. For ``A >= 0``
nothing changes. ``dual_clip=None`` is standard PPO.

Everything else is SB3's ``PPO`` (rollouts, GAE, schedules, save/load, callbacks, logger); only ``train``
is replaced, with the same semantics and logger keys as SB3 2.x plus ``train/dual_clip_fraction``, and one
addition for stopping cleanly: with ``stop_requested`` set (the training loop sets it to "a stop signal has
arrived"), ``train`` asks it before every gradient step and, when it answers True, puts the weights and the
optimiser state back to before the update and returns with ``update_abandoned`` set. A Ctrl-C therefore
waits for at most one minibatch, not a whole update (16 epochs over 512 episodes with the reference's
settings), and the checkpoint the loop then writes holds the last finished update exactly.

``env_step_discount`` (off by default) swaps SB3's rollout buffer for ``EnvStepDiscountBuffer``, whose GAE
discounts by ``gamma`` per env step instead of per decision (``cg_agent.env_step_discount``).
"""

from __future__ import annotations

from collections.abc import Callable
from numbers import Real
from typing import Any, ClassVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
from stable_baselines3.common.utils import explained_variance
from torch.nn import functional as F

from cg_agent.env_step_discount import EnvStepDiscountBuffer
from cg_agent.policy import CGAttentionPolicy


def dual_clip_policy_loss(
    ratio: th.Tensor, advantages: th.Tensor, clip_range: float, dual_clip: float | None
) -> tuple[th.Tensor, th.Tensor]:
    """Dual-clip PPO policy loss.

    Args:
        ratio: (B,) probability ratios ``pi_new(a|s) / pi_old(a|s)``.
        advantages: (B,) advantages (already normalised if wanted).
        clip_range: PPO's ``eps``.
        dual_clip: the dual bound ``c > 1``; ``None`` gives the standard clipped loss.

    Returns:
        loss: scalar, ``-mean(objective)``.
        clip_fraction: scalar, share of samples with ``|ratio - 1| > clip_range`` (as SB3 logs it).
    """
    surrogate = ratio * advantages
    clipped_surrogate = th.clamp(ratio, 1.0 - clip_range, 1.0 + clip_range) * advantages
    objective = th.min(surrogate, clipped_surrogate)
    if dual_clip is not None:
        # dual clip, Ye et al. 2020, eq. 5: for A < 0 bound the clipped objective below by c * A
        objective = th.where(advantages < 0, th.max(objective, dual_clip * advantages), objective)
    clip_fraction = th.mean((th.abs(ratio - 1.0) > clip_range).float())
    return -objective.mean(), clip_fraction


def dual_clip_fraction(ratio: th.Tensor, advantages: th.Tensor, dual_clip: float | None) -> th.Tensor:
    """Share of samples where the dual bound binds (``A < 0`` and ``ratio > c``); 0 when disabled.

    Args:
        ratio: (B,) probability ratios.
        advantages: (B,) advantages.
        dual_clip: the dual bound ``c`` or ``None``.

    Returns:
        Scalar tensor in [0, 1].
    """
    if dual_clip is None:
        return th.zeros((), device=ratio.device)
    return th.mean(((advantages < 0) & (ratio > dual_clip)).float())


def clone_tensors(tree: Any) -> Any:
    """A copy of a state dict (nested dicts and lists) whose tensors are cloned, the other leaves shared.

    ``DualClipPPO.train`` takes one such copy per update, so it copies the tensors and nothing else (no
    ``copy.deepcopy`` of every Python object in the tree).
    """
    if isinstance(tree, th.Tensor):
        return tree.detach().clone()
    if isinstance(tree, dict):
        return {key: clone_tensors(value) for key, value in tree.items()}
    if isinstance(tree, list | tuple):
        return type(tree)(clone_tensors(value) for value in tree)
    return tree


class DualClipPPO(PPO):
    """PPO with the dual-clip objective (Ye et al. 2020).

    Accepts every argument of ``stable_baselines3.PPO`` (positionally after ``env`` or by keyword) plus:

    Args:
        policy: policy class or alias; ``"CGAttentionPolicy"`` is registered besides SB3's aliases.
        env: environment or its id.
        *args: passed to ``PPO``.
        dual_clip: the dual bound ``c`` (> 1) applied to samples with negative advantage; ``None`` gives
            standard PPO. Saved and restored with the model.
        env_step_discount: ``None`` (default): ``gamma`` per decision, SB3's GAE. A number: the env steps per
            unit of the observation's ``time`` entry (the env's ``max_cycles``); ``gamma`` then applies per env
            step between decisions (``EnvStepDiscountBuffer``; needs a Dict observation with ``time``).
        **kwargs: passed to ``PPO``.

    Raises:
        ValueError: if ``dual_clip`` is not ``None`` and not a number > 1; ``env_step_discount`` not ``None``
            and not a number > 0, given with a ``rollout_buffer_class`` of the caller's, or with an observation
            space without ``time``.
    """

    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        **PPO.policy_aliases,
        "CGAttentionPolicy": CGAttentionPolicy,
    }

    stop_requested: Callable[[], bool] | None = None
    """Asked before each gradient step of ``train``; True abandons the update (None: never asked). Not saved."""
    update_abandoned: bool = False
    """The last ``train`` call was abandoned: the weights and optimiser state are those from before it."""

    def __init__(
        self,
        policy: str | type[ActorCriticPolicy],
        env: Any,
        *args: Any,
        dual_clip: float | None = 3.0,
        env_step_discount: float | None = None,
        **kwargs: Any,
    ) -> None:
        if dual_clip is not None:
            if isinstance(dual_clip, bool) or not isinstance(dual_clip, Real) or not dual_clip > 1:
                raise ValueError(f"dual_clip must be a number > 1 or None (disabled), got {dual_clip!r}")
            dual_clip = float(dual_clip)
        self.dual_clip = dual_clip
        if env_step_discount is not None:
            if kwargs.get("rollout_buffer_class") is not None:
                raise ValueError("env_step_discount brings its own rollout buffer; give no rollout_buffer_class")
            kwargs["rollout_buffer_class"] = EnvStepDiscountBuffer
            kwargs["rollout_buffer_kwargs"] = {**(kwargs.get("rollout_buffer_kwargs") or {}),
                                               "time_scale": env_step_discount}
        self.env_step_discount = env_step_discount
        super().__init__(policy, env, *args, **kwargs)

    def _setup_model(self) -> None:
        super()._setup_model()
        if isinstance(self.rollout_buffer, EnvStepDiscountBuffer):
            # GAE needs the observation after the last decision: SB3 keeps it as _last_obs
            self.rollout_buffer.next_observation = lambda: self._last_obs  # type: ignore[assignment]

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "stop_requested", "update_abandoned"]

    def _before_update(self) -> tuple[dict, dict, int] | None:
        """What ``train`` restores when abandoned: copies of the weights, the optimiser state, ``_n_updates``."""
        if self.stop_requested is None:
            return None
        optimizer = clone_tensors(self.policy.optimizer.state_dict())
        return clone_tensors(self.policy.state_dict()), optimizer, self._n_updates

    def _abandon(self, before: tuple[dict, dict, int]) -> None:
        """Put the model back to ``before`` (``_before_update``) and flag the update as abandoned."""
        weights, optimizer, n_updates = before
        self.policy.load_state_dict(weights)
        self.policy.optimizer.load_state_dict(optimizer)
        self._n_updates = n_updates
        self.update_abandoned = True

    def train(self) -> None:
        """Update the policy on the current rollout buffer (SB3 PPO semantics, dual-clip policy loss).

        Abandoned, with nothing changed, when ``stop_requested`` answers True before a gradient step.
        """
        self.update_abandoned = False
        before = self._before_update()
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        # SB3 types clip_range(_vf) as float | Schedule; _setup_model made them Schedules (SB3's PPO.train ignores too)
        clip_range = self.clip_range(self._current_progress_remaining)  # type: ignore[operator]
        clip_range_vf = None
        if self.clip_range_vf is not None:
            clip_range_vf = self.clip_range_vf(self._current_progress_remaining)  # type: ignore[operator]

        entropy_losses, pg_losses, value_losses = [], [], []
        clip_fractions, dual_fractions = [], []
        approx_kl_divs: list[float] = []
        continue_training = True
        for epoch in range(self.n_epochs):
            approx_kl_divs = []
            for rollout_data in self.rollout_buffer.get(self.batch_size):
                if before is not None and self.stop_requested is not None and self.stop_requested():
                    self._abandon(before)
                    return
                actions = rollout_data.actions
                if isinstance(self.action_space, spaces.Discrete):
                    actions = actions.long().flatten()  # the buffer stores actions as float
                values, log_prob, entropy = self.policy.evaluate_actions(rollout_data.observations, actions)
                values = values.flatten()

                # normalise advantages (not for a minibatch of one, SB3 GH#325)
                advantages = rollout_data.advantages
                if self.normalize_advantage and len(advantages) > 1:
                    advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)

                # policy loss
                log_ratio = log_prob - rollout_data.old_log_prob
                ratio = th.exp(log_ratio)
                pg_loss, clip_fraction = dual_clip_policy_loss(ratio, advantages, clip_range, self.dual_clip)
                pg_losses.append(pg_loss.item())
                clip_fractions.append(clip_fraction.item())
                dual_fractions.append(dual_clip_fraction(ratio, advantages, self.dual_clip).item())

                # value loss, optionally clipped around the old values (depends on reward scale)
                if clip_range_vf is None:
                    values_pred = values
                else:
                    values_pred = rollout_data.old_values + th.clamp(
                        values - rollout_data.old_values, -clip_range_vf, clip_range_vf
                    )
                v_loss = F.mse_loss(rollout_data.returns, values_pred)
                value_losses.append(v_loss.item())

                # entropy bonus (approximated by -log_prob where no closed form exists)
                entropy_loss = -th.mean(-log_prob) if entropy is None else -th.mean(entropy)
                entropy_losses.append(entropy_loss.item())

                loss = pg_loss + self.ent_coef * entropy_loss + self.vf_coef * v_loss

                # early stop on the approximate reverse KL, http://joschu.net/blog/kl-approx.html (SB3 #417)
                with th.no_grad():
                    approx_kl_div = th.mean((ratio - 1) - log_ratio).item()
                approx_kl_divs.append(approx_kl_div)
                if self.target_kl is not None and approx_kl_div > 1.5 * self.target_kl:
                    continue_training = False
                    if self.verbose >= 1:
                        print(f"Early stopping at step {epoch} due to reaching max kl: {approx_kl_div:.2f}")
                    break

                # optimisation step
                self.policy.optimizer.zero_grad()
                loss.backward()
                th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
                self.policy.optimizer.step()

            self._n_updates += 1
            if not continue_training:
                break

        explained_var = explained_variance(
            self.rollout_buffer.values.flatten(), self.rollout_buffer.returns.flatten()
        )

        self.logger.record("train/entropy_loss", np.mean(entropy_losses))
        self.logger.record("train/policy_gradient_loss", np.mean(pg_losses))
        self.logger.record("train/value_loss", np.mean(value_losses))
        self.logger.record("train/approx_kl", np.mean(approx_kl_divs))
        self.logger.record("train/clip_fraction", np.mean(clip_fractions))
        self.logger.record("train/dual_clip_fraction", np.mean(dual_fractions))
        self.logger.record("train/ent_coef", float(self.ent_coef))  # changes with ``ppo.ent_final``
        self.logger.record("train/loss", loss.item())
        self.logger.record("train/explained_variance", explained_var)
        if hasattr(self.policy, "log_std"):
            self.logger.record("train/std", th.exp(self.policy.log_std).mean().item())
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/clip_range", clip_range)
        if clip_range_vf is not None:
            self.logger.record("train/clip_range_vf", clip_range_vf)
