"""The autoregressive adjustment distribution, checked exactly against enumeration of every outcome."""

from __future__ import annotations

import itertools

import pytest
import torch as th

from cg_agent.adjustment_distribution import MASKED_LOGIT, AdjustmentDistribution

K, T, B = 3, 4, 5


def make_logits(seed: int = 0, requires_grad: bool = False) -> list[th.Tensor]:
    gen = th.Generator().manual_seed(seed)
    logits = [th.randn(B, K + 1, generator=gen), th.randn(B, K, K, generator=gen),
              th.randn(B, T + 1, generator=gen), th.randn(B, T, T, generator=gen)]
    logits[0][:, 1] = MASKED_LOGIT  # cluster 1 is an invalid source in every row
    logits[2][0, :T] = MASKED_LOGIT  # row 0: only the CDG no-op is possible
    return [x.requires_grad_(requires_grad) for x in logits]


def outcomes(n: int) -> list[tuple[int, int]]:
    """Every distinct outcome of one half: the no-op (0, 0) and each (s, d) with s != d."""
    return [(0, 0)] + [(s, d) for s, d in itertools.product(range(n), range(n)) if s != d]


def half_probability(src_logits, dst_logits, s, d):
    """p of one outcome by the definition: p(no-op), or p_src(s) p_dst(d | s) with the diagonal excluded."""
    p_src = th.softmax(src_logits, -1)
    if s == d:
        return p_src[:, -1]
    row = dst_logits[:, s].clone()
    row[:, s] = -float("inf")
    return p_src[:, s] * th.softmax(row, -1)[:, d]


def test_log_prob_is_the_sum_of_the_conditional_log_probs():
    logits = make_logits()
    dist = AdjustmentDistribution(K, T).proba_distribution(*logits)
    for (a, b), (c, d) in itertools.product(outcomes(K), outcomes(T)):
        actions = th.tensor([[a, b, c, d]] * B)
        expected = half_probability(logits[0], logits[1], a, b) * half_probability(logits[2], logits[3], c, d)
        th.testing.assert_close(dist.log_prob(actions).exp(), expected, atol=1e-6, rtol=1e-5)


def test_probabilities_sum_to_one_and_any_src_equal_dst_is_the_no_op():
    dist = AdjustmentDistribution(K, T).proba_distribution(*make_logits(1))
    total = sum(dist.log_prob(th.tensor([[a, b, c, d]] * B)).exp()
                for (a, b), (c, d) in itertools.product(outcomes(K), outcomes(T)))
    th.testing.assert_close(total, th.ones(B))
    th.testing.assert_close(dist.log_prob(th.tensor([[2, 2, 3, 3]] * B)), dist.log_prob(th.zeros(B, 4)))


def test_entropy_and_mode_match_enumeration():
    dist = AdjustmentDistribution(K, T).proba_distribution(*make_logits(2))
    all_actions = [(a, b, c, d) for (a, b), (c, d) in itertools.product(outcomes(K), outcomes(T))]
    log_p = th.stack([dist.log_prob(th.tensor([act] * B)) for act in all_actions], dim=1)  # (B, outcomes)
    p = log_p.exp()
    th.testing.assert_close(dist.entropy(), -(p * log_p).sum(1), atol=1e-5, rtol=1e-5)
    best = th.tensor([all_actions[i] for i in log_p.argmax(1).tolist()])
    assert th.equal(dist.mode(), best)
    assert th.equal(dist.get_actions(deterministic=True), best)


def test_masked_choices_have_probability_zero_and_are_never_sampled():
    th.manual_seed(0)
    logits = [x.repeat(400, *([1] * (x.dim() - 1))) for x in make_logits(3)]  # 2000 rows
    dist = AdjustmentDistribution(K, T).proba_distribution(*logits)
    actions = dist.sample()
    assert actions.shape == (2000, 4) and actions.dtype == th.int64
    moves = actions[:, 0] != actions[:, 1]
    assert (actions[moves, 0] != 1).all(), "sampled the masked source cluster"
    row0 = th.arange(2000) % B == 0
    assert (actions[row0, 2] == actions[row0, 3]).all(), "a CDG move where only the no-op is possible"
    assert (dist.log_prob(th.tensor([[1, 0, 0, 0]] * 2000)) < -1e8).all()
    # sample frequencies follow the probabilities (3 sigma of a binomial over 2000 draws)
    p_noop = th.softmax(logits[0], -1)[:, -1].mean()
    assert abs((~moves).float().mean() - p_noop) < 3 * (p_noop * (1 - p_noop) / 2000) ** 0.5


def test_gradients_flow_to_the_source_and_the_destination_step():
    logits = make_logits(4, requires_grad=True)
    dist = AdjustmentDistribution(K, T).proba_distribution(*logits)
    actions = th.tensor([[0, 2, 1, 3]] * B)
    (dist.log_prob(actions).sum() + dist.entropy().sum()).backward()
    for name, x in zip(("ac_src", "ac_dst", "cd_src", "cd_dst"), logits, strict=True):
        assert x.grad is not None and x.grad.abs().sum() > 0, f"no gradient reaches {name}"
    assert logits[1].grad[:, 0].abs().sum() > 0  # the row of the chosen source cluster


def test_use_before_logits_is_an_error():
    with pytest.raises(RuntimeError, match="proba_distribution"):
        AdjustmentDistribution(K, T).sample()
    with pytest.raises(NotImplementedError):
        AdjustmentDistribution(K, T).proba_distribution_net()


# ------------------------------------------------------------------ the paper's encoding: noop="self_move"
def self_outcomes(n: int) -> list[tuple[int, int]]:
    """Every outcome of one half under the self-move encoding: each (s, d), its diagonal the S no-ops."""
    return list(itertools.product(range(n), range(n)))


def self_logits(seed: int = 0) -> list[th.Tensor]:
    logits = make_logits(seed)
    logits[2][0, :T] = th.randn(T)  # every row has a CDG source here; the all-masked row is tested below
    return logits


def self_half_probability(src_logits, dst_logits, s, d):
    """p_src(s) p_dst(d | s) over the S sources (no no-op column) and all S destinations."""
    return th.softmax(src_logits[:, :-1], -1)[:, s] * th.softmax(dst_logits[:, s], -1)[:, d]


def test_self_move_log_prob_sums_and_enumeration():
    logits = self_logits(5)
    dist = AdjustmentDistribution(K, T, "self_move").proba_distribution(*logits)
    all_actions = [(a, b, c, d) for (a, b), (c, d) in itertools.product(self_outcomes(K), self_outcomes(T))]
    log_p = th.stack([dist.log_prob(th.tensor([act] * B)) for act in all_actions], dim=1)
    expected = th.stack([self_half_probability(logits[0], logits[1], a, b)
                         * self_half_probability(logits[2], logits[3], c, d) for a, b, c, d in all_actions], dim=1)
    th.testing.assert_close(log_p.exp(), expected, atol=1e-6, rtol=1e-5)
    th.testing.assert_close(log_p.exp().sum(1), th.ones(B))
    p = log_p.exp()
    th.testing.assert_close(dist.entropy(), -(p * log_p).sum(1), atol=1e-5, rtol=1e-5)
    best = th.tensor([all_actions[i] for i in log_p.argmax(1).tolist()])
    assert th.equal(dist.mode(), best)
    # the masked source cluster 1 is never the source, not even of a no-op
    assert (log_p[:, [i for i, act in enumerate(all_actions) if act[0] == 1]] < -1e8).all()


def test_self_move_samples_every_no_op_as_a_move_to_itself():
    th.manual_seed(1)
    logits = [x.repeat(400, *([1] * (x.dim() - 1))) for x in self_logits(6)]
    dist = AdjustmentDistribution(K, T, "self_move").proba_distribution(*logits)
    actions = dist.sample()
    assert (actions[:, 0] != 1).all()
    noop = actions[:, 0] == actions[:, 1]
    p_noop = sum(self_half_probability(logits[0], logits[1], s, s) for s in range(K)).mean()
    assert abs(noop.float().mean() - p_noop) < 3 * (p_noop * (1 - p_noop) / 2000) ** 0.5
    assert set(actions[noop, 0].tolist()) == {0, 2}  # the no-op comes from either valid source


def test_self_move_with_no_source_left_is_the_no_op():
    logits = self_logits(7)
    logits[0][:, :K] = MASKED_LOGIT  # no cluster has a member to move
    dist = AdjustmentDistribution(K, T, "self_move").proba_distribution(*logits)
    actions = dist.sample()
    assert (actions[:, 0] == 0).all() and (actions[:, 1] == 0).all()
    th.testing.assert_close(dist.log_prob(actions), AdjustmentDistribution(K, T, "self_move").proba_distribution(
        *logits).cd.log_prob(actions[:, 2], actions[:, 3]))  # the ACG half's log-probability is 0


@pytest.mark.parametrize("noop, expected", [("explicit", 1 / (1 + K * (K - 1))), ("self_move", 1 / K)])
def test_the_entropy_maximum_gives_the_no_op_what_the_docstring_says(noop, expected):
    """Gradient ascent on the entropy alone: the no-op's share of a half at the maximum."""
    src = th.zeros(1, K + 1, requires_grad=True)
    dst = th.zeros(1, K, K, requires_grad=True)
    other = [th.zeros(1, T + 1), th.zeros(1, T, T)]
    opt = th.optim.Adam([src, dst], lr=0.1)
    for _ in range(400):
        opt.zero_grad()
        (-AdjustmentDistribution(K, T, noop).proba_distribution(src, dst, *other).entropy().sum()).backward()
        opt.step()
    dist = AdjustmentDistribution(K, T, noop).proba_distribution(src, dst, *other)
    p_noop = sum(dist.ac.log_prob(th.tensor([s]), th.tensor([s])).exp() for s in range(K if noop == "self_move" else 1))
    assert float(p_noop.detach()) == pytest.approx(expected, abs=1e-3)


def test_an_unknown_noop_is_refused():
    with pytest.raises(ValueError, match=r"noop must be one of \['explicit', 'self_move'\]"):
        AdjustmentDistribution(K, T, "none")
