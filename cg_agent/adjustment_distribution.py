"""The autoregressive distribution of one graph adjustment ``mu = [ac_src, ac_dst, cd_src, cd_dst]``.

Each half of the adjustment (ACG: move an agent between clusters; CDG: move a cluster between targets) is
one choice among ``S + 1`` options: the explicit **no-op**, or a source ``s`` of the ``S`` sources (clusters
for ACG, ``S = K``; targets for CDG, ``S = T``). Only after a source is chosen is its destination drawn,
**conditioned on that source**: ``p(d | s)`` over the ``S - 1`` other sources (``d == s`` would be the no-op,
which is its own choice). So the probability of one half is

    p(no-op)                       for ``src == dst`` (any value: the env treats it as a no-op)
    p_src(s) * p_dst(d | s)        for ``s != d``

and the two halves are independent given the observation: ``log p(mu) = log p(ACG half) + log p(CDG half)``.

The network (``cg_agent.policy``) hands over, per half, the source logits ``(B, S + 1)`` (index ``S`` is the
no-op; invalid sources already at ``MASKED_LOGIT``) and the full table of conditional destination logits
``(B, S, S)`` (row ``s`` scores every destination given source ``s``; its diagonal is masked here). With
the table, sampling, log-probabilities, the exact entropy ``H(src) + sum_s p(s) H(dst | s)`` and the mode
are closed forms over at most ``S^2 + 1`` outcomes (``S <= 15`` here): no sampling inside the loss.

A sampled no-op is written as ``src = dst = 0`` so that every action stays inside ``MultiDiscrete([K, K,
T, T])``. ``mode()`` is the most probable outcome of each half (the joint argmax over no-op and all
``(s, d)`` pairs, not the greedy argmax of the source then of the destination).

``noop="self_move"`` is the paper's own encoding instead (its ``mu``: a half whose destination equals its
source does nothing): there is no explicit no-op choice (its source column is masked), every half picks a
source and then a destination among all ``S`` (its own source included, the diagonal is not masked), and
``p(s, s) = p_src(s) p_dst(s | s)`` for the ``S`` ways of doing nothing. Why it matters: the entropy bonus is
largest for the uniform distribution over a half's outcomes, which gives the explicit no-op ``1 / (1 + S (S -
1))`` (1/31 of the ACG half at K = 6, 1/211 of the CDG half at T = 15) and the self-move encoding ``1 / S``
(1/6, 1/15), so with the explicit no-op the bonus pays the policy to stop holding the graph still.
"""

from __future__ import annotations

import torch as th
from stable_baselines3.common.distributions import Distribution
from torch import nn

from cg_agent.policy_options import NOOPS

#: Logit of an impossible choice. Finite so that log-probabilities and entropies stay finite.
MASKED_LOGIT = -1e9


class _Half:
    """One half (source-or-no-op, then destination given source) with its log-probability tables.

    Args:
        src_logits: (B, S + 1), index ``S`` is the no-op.
        dst_logits: (B, S, S) conditional destination logits; the diagonal is masked here (explicit no-op).
        self_move: the paper's encoding (module docstring): the no-op column is masked, the diagonal is not.
    """

    def __init__(self, src_logits: th.Tensor, dst_logits: th.Tensor, self_move: bool = False) -> None:
        S = dst_logits.shape[-1]
        self.n_sources = S
        self.self_move = self_move
        # self-move: no no-op column, except where every source is masked (no member left to move), where it is
        # the only outcome, as in the explicit encoding
        self.only_noop = (src_logits[:, :S] <= MASKED_LOGIT / 2).all(-1)  # (B,)
        if self_move:
            src_logits = src_logits.clone()
            src_logits[:, S] = th.where(self.only_noop, 0.0, MASKED_LOGIT)
        else:
            dst_logits = dst_logits.masked_fill(th.eye(S, dtype=th.bool, device=dst_logits.device), MASKED_LOGIT)
        self.log_src = th.log_softmax(src_logits, dim=-1)  # (B, S + 1)
        self.log_dst = th.log_softmax(dst_logits, dim=-1)  # (B, S, S)

    def log_prob(self, src: th.Tensor, dst: th.Tensor) -> th.Tensor:
        """Log-probability of given ``(src, dst)`` pairs, (B,) int each. Returns (B,)."""
        rows = th.arange(src.shape[0], device=src.device)
        pair = self.log_src[rows, src] + self.log_dst[rows, src, dst]
        noop = (src == dst) & self.only_noop if self.self_move else src == dst
        return th.where(noop, self.log_src[:, self.n_sources], pair)

    def entropy(self) -> th.Tensor:
        """Exact entropy of the half, (B,)."""
        p_src = self.log_src.exp()
        h_src = -(p_src * self.log_src).sum(-1)
        h_dst = -(self.log_dst.exp() * self.log_dst).sum(-1)  # (B, S)
        return h_src + (p_src[:, : self.n_sources] * h_dst).sum(-1)

    def sample(self) -> tuple[th.Tensor, th.Tensor]:
        """Draw ``(src, dst)``, (B,) each; an explicit no-op comes out as ``(0, 0)``."""
        choice = th.multinomial(self.log_src.exp(), 1).squeeze(-1)  # (B,) in [0, S]
        noop = choice == self.n_sources
        src = th.where(noop, th.zeros_like(choice), choice)
        rows = th.arange(src.shape[0], device=src.device)
        dst = th.multinomial(self.log_dst[rows, src].exp(), 1).squeeze(-1)
        return src, th.where(noop, src, dst)

    def mode(self) -> tuple[th.Tensor, th.Tensor]:
        """The most probable outcome ``(src, dst)``, (B,) each; a no-op comes out as ``(0, 0)``."""
        S = self.n_sources
        joint = (self.log_src[:, :S, None] + self.log_dst).flatten(1)  # (B, S * S), masked pairs ~ -1e9
        joint = th.cat([joint, self.log_src[:, S:]], dim=1)  # last column: the no-op
        best = joint.argmax(dim=1)
        noop = best == S * S
        src = th.where(noop, th.zeros_like(best), best // S)
        dst = th.where(noop, src, best % S)
        return src, dst


class AdjustmentDistribution(Distribution):
    """SB3 ``Distribution`` over ``MultiDiscrete([K, K, T, T])`` adjustments, autoregressive in each half.

    Args:
        n_clusters: K.
        n_targets: T.
        noop: ``"explicit"`` (a half's own no-op choice) or ``"self_move"`` (the paper's ``src == dst``; the
            module docstring).

    The logits are produced by the policy's own heads (they need the graph tokens), so
    :meth:`proba_distribution_net` has no network to build and raises; use :meth:`proba_distribution`.

    Raises:
        ValueError: an unknown ``noop``.
    """

    def __init__(self, n_clusters: int, n_targets: int, noop: str = "explicit") -> None:
        super().__init__()
        if noop not in NOOPS:
            raise ValueError(f"noop must be one of {list(NOOPS)}, got {noop!r}")
        self.noop = noop
        self.n_clusters = int(n_clusters)
        self.n_targets = int(n_targets)
        self.ac: _Half | None = None
        self.cd: _Half | None = None

    def proba_distribution_net(self, *args, **kwargs) -> nn.Module:
        """Not used: the policy computes the source and destination logits from its graph tokens."""
        raise NotImplementedError("AdjustmentDistribution takes its logits from CGAttentionPolicy's heads")

    def proba_distribution(
        self,
        ac_src_logits: th.Tensor,
        ac_dst_logits: th.Tensor,
        cd_src_logits: th.Tensor,
        cd_dst_logits: th.Tensor,
    ) -> AdjustmentDistribution:
        """Set the logits.

        Args:
            ac_src_logits: (B, K + 1) cluster sources, then the ACG no-op.
            ac_dst_logits: (B, K, K) destination cluster given the source cluster.
            cd_src_logits: (B, T + 1) target sources, then the CDG no-op.
            cd_dst_logits: (B, T, T) destination target given the source target.

        Returns:
            self.
        """
        self_move = self.noop == "self_move"
        self.ac = _Half(ac_src_logits.float(), ac_dst_logits.float(), self_move)
        self.cd = _Half(cd_src_logits.float(), cd_dst_logits.float(), self_move)
        return self

    def _halves(self) -> tuple[_Half, _Half]:
        if self.ac is None or self.cd is None:
            raise RuntimeError("call proba_distribution() before using the distribution")
        return self.ac, self.cd

    def log_prob(self, actions: th.Tensor) -> th.Tensor:
        """Log-probability of adjustments.

        Args:
            actions: (B, 4) ``[ac_src, ac_dst, cd_src, cd_dst]`` (float or int).

        Returns:
            (B,) log-probabilities.
        """
        ac, cd = self._halves()
        a = actions.long()
        return ac.log_prob(a[:, 0], a[:, 1]) + cd.log_prob(a[:, 2], a[:, 3])

    def entropy(self) -> th.Tensor:
        """Exact entropy, (B,)."""
        ac, cd = self._halves()
        return ac.entropy() + cd.entropy()

    def sample(self) -> th.Tensor:
        """Sampled adjustments, (B, 4) int64."""
        ac, cd = self._halves()
        return th.stack([*ac.sample(), *cd.sample()], dim=1)

    def mode(self) -> th.Tensor:
        """Most probable adjustment of each half, (B, 4) int64."""
        ac, cd = self._halves()
        return th.stack([*ac.mode(), *cd.mode()], dim=1)

    def actions_from_params(self, *logits: th.Tensor, deterministic: bool = False) -> th.Tensor:
        """Set the four logit tensors (see :meth:`proba_distribution`) and return actions."""
        self.proba_distribution(*logits)
        return self.get_actions(deterministic=deterministic)

    def log_prob_from_params(self, *logits: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Set the four logit tensors, sample actions and return them with their log-probabilities."""
        actions = self.actions_from_params(*logits)
        return actions, self.log_prob(actions)
