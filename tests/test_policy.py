"""CGAttentionPolicy: shapes, source masking, deterministic argmax, log-probs, gradients, save/load.

The tests of the independent heads run with ``heads="independent"``; the autoregressive heads are tested at
the end of this file and, as a distribution, in ``test_adjustment_distribution.py``."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.distributions import MultiCategoricalDistribution
from torch.nn import functional as F

from cg_agent.policy import MASKED_LOGIT, CGAttentionPolicy, _EdgeAttention

pytestmark = pytest.mark.usefixtures("one_torch_thread")


N, K, T, FA, FT = 7, 4, 5, 6, 3


def make_spaces(n: int = N, k: int = K, t: int = T) -> tuple[spaces.Dict, spaces.MultiDiscrete]:
    inf = np.inf
    obs_space = spaces.Dict(
        {
            "agents": spaces.Box(-inf, inf, (n, FA + 1), np.float32),
            "targets": spaces.Box(-inf, inf, (t, FT), np.float32),
            "clusters": spaces.Box(0, 1, (k, 2), np.float32),
            "agent_cluster": spaces.Box(0, 1, (n, k), np.float32),
            "cluster_target": spaces.Box(0, 1, (k, t), np.float32),
            "time": spaces.Box(0, 1, (1,), np.float32),
        }
    )
    return obs_space, spaces.MultiDiscrete([k, k, t, t])


def make_policy(heads: str = "independent", **kwargs) -> CGAttentionPolicy:
    th.manual_seed(0)
    obs_space, act_space = make_spaces()
    return CGAttentionPolicy(obs_space, act_space, lambda _: 1e-3, width=16, heads=heads, **kwargs)


def graph_batch(cluster_of: np.ndarray, target_of: np.ndarray, seed: int = 0) -> dict[str, th.Tensor]:
    """Observations for given graphs: cluster_of (B, N) ints in [0, K), target_of (B, K) ints in [0, T)."""
    gen = th.Generator().manual_seed(seed)
    batch = len(cluster_of)
    agent_cluster = F.one_hot(th.as_tensor(cluster_of), K).float()
    cluster_target = F.one_hot(th.as_tensor(target_of), T).float()
    # FIFO flags as after a reset: the lowest index goes first
    first = lambda onehot: (onehot.cumsum(dim=1) == 1) & (onehot > 0)  # noqa: E731
    agent_head = first(agent_cluster).any(dim=2, keepdim=True).float()  # (B, N, 1)
    cluster_head = first(cluster_target).any(dim=2).float()  # (B, K)
    return {
        "agents": th.cat([th.randn(batch, N, FA, generator=gen), agent_head], dim=-1),
        "targets": th.randn(batch, T, FT, generator=gen),
        "clusters": th.stack([agent_cluster.sum(dim=1) / N, cluster_head], dim=-1),
        "agent_cluster": agent_cluster,
        "cluster_target": cluster_target,
        "time": th.rand(batch, 1, generator=gen),
    }


def random_batch(batch: int, seed: int = 0) -> dict[str, th.Tensor]:
    rng = np.random.default_rng(seed)
    # cluster K-1 is always empty, target T-1 never designated
    return graph_batch(rng.integers(0, K - 1, (batch, N)), rng.integers(0, T - 1, (batch, K)), seed)


def split_heads(logits: th.Tensor) -> list[th.Tensor]:
    return list(th.split(logits, [K, K, T, T], dim=1))


def test_output_shapes():
    policy = make_policy(n_blocks=2)
    obs = random_batch(9)
    actions, values, log_prob = policy(obs)
    assert actions.shape == (9, 4) and actions.dtype == th.int64
    assert values.shape == (9, 1)
    assert log_prob.shape == (9,)
    assert policy.action_logits(obs).shape == (9, 2 * K + 2 * T)
    values, log_prob, entropy = policy.evaluate_actions(obs, actions.float())
    assert values.shape == (9, 1) and log_prob.shape == (9,) and entropy.shape == (9,)
    assert policy.predict_values(obs).shape == (9, 1)
    assert isinstance(policy.get_distribution(obs), MultiCategoricalDistribution)
    numpy_obs = {key: value.numpy() for key, value in obs.items()}
    predicted, _ = policy.predict(numpy_obs)
    assert predicted.shape == (9, 4)
    single, _ = policy.predict({key: value[0] for key, value in numpy_obs.items()})
    assert single.shape == (4,)


def test_invalid_sources_are_masked_and_never_sampled():
    policy = make_policy()
    rng = np.random.default_rng(1)
    # 8 graphs with different empty clusters / undesignated targets, tiled to 2000 rows
    cluster_of = rng.integers(0, 2, (8, N)) * 2  # only clusters 0 and 2 are used
    cluster_of[4:] = rng.integers(1, K, (4, N))  # clusters 1..K-1, cluster 0 empty
    target_of = rng.integers(0, 2, (8, K)) + 3 * (np.arange(8)[:, None] % 2)  # {0,1} or {3,4}
    rows = np.arange(2000) % 8
    obs = graph_batch(cluster_of[rows], target_of[rows])
    nonempty = obs["agent_cluster"].sum(dim=1) > 0
    designated = obs["cluster_target"].sum(dim=1) > 0
    assert not nonempty.all() and not designated.all()

    logits = split_heads(policy.action_logits(obs))
    assert th.all(logits[0][~nonempty] == MASKED_LOGIT) and th.all(logits[0][nonempty] > MASKED_LOGIT / 2)
    assert th.all(logits[2][~designated] == MASKED_LOGIT) and th.all(logits[2][designated] > MASKED_LOGIT / 2)

    with th.no_grad():
        actions, _, log_prob = policy(obs)
    batch = th.arange(2000)
    assert nonempty[batch, actions[:, 0]].all(), "sampled an empty source cluster"
    assert designated[batch, actions[:, 2]].all(), "sampled a source target with no cluster"
    assert th.isfinite(log_prob).all()
    # destinations are not masked: the same sample reaches empty clusters and undesignated targets
    assert (~nonempty[batch, actions[:, 1]]).any()
    assert (~designated[batch, actions[:, 3]]).any()


def test_deterministic_predict_is_argmax_of_masked_logits():
    policy = make_policy()
    with th.no_grad():  # spread the scores so the argmax is not a near-tie
        policy.cluster_scores.weight.normal_(0.0, 1.0)
        policy.target_scores.weight.normal_(0.0, 1.0)
    obs = random_batch(64, seed=3)
    predicted, _ = policy.predict({key: value.numpy() for key, value in obs.items()}, deterministic=True)
    with th.no_grad():
        expected = th.stack([head.argmax(dim=1) for head in split_heads(policy.action_logits(obs))], dim=1)
    np.testing.assert_array_equal(predicted, expected.numpy())
    # and so never lands on an invalid source
    assert (obs["agent_cluster"].sum(dim=1)[th.arange(64), expected[:, 0]] > 0).all()


def test_evaluate_actions_matches_distribution():
    policy = make_policy()
    obs = random_batch(32, seed=4)
    with th.no_grad():
        actions, _, sampled_log_prob = policy(obs)
        values, log_prob, entropy = policy.evaluate_actions(obs, actions.float())
        distribution = policy.get_distribution(obs)
        heads = split_heads(policy.action_logits(obs))
    th.testing.assert_close(log_prob, distribution.log_prob(actions))
    th.testing.assert_close(log_prob, sampled_log_prob)
    th.testing.assert_close(entropy, distribution.entropy())
    th.testing.assert_close(values, policy.predict_values(obs))
    by_hand = sum(th.log_softmax(head, dim=1)[th.arange(32), actions[:, i]] for i, head in enumerate(heads))
    th.testing.assert_close(log_prob, by_hand)


def test_gradients_reach_every_parameter():
    policy = make_policy(n_blocks=2)
    obs = random_batch(16, seed=5)
    with th.no_grad():
        actions, _, _ = policy(obs)
    values, log_prob, entropy = policy.evaluate_actions(obs, actions.float())
    (values.sum() + log_prob.sum() + entropy.sum()).backward()
    named = dict(policy.named_parameters())
    assert any(name.startswith("agent_encoder.") for name in named)
    for name, param in named.items():
        assert param.grad is not None and param.grad.abs().sum() > 0, f"no gradient reaches {name}"


@pytest.mark.parametrize("n_queries, n_tokens", [(3, 8), (8, 3)])
def test_attention_by_hand(n_queries, n_tokens):
    # with more queries than tokens the projection moves onto the keys; the function must not change
    th.manual_seed(0)
    attention = _EdgeAttention(8)
    queries, tokens = th.randn(2, n_queries, 8), th.randn(2, n_tokens, 8)
    edges = (th.rand(2, n_queries, n_tokens) > 0.5).float()
    scores = attention.query(queries) @ tokens.transpose(1, 2) / 8**0.5 + attention.edge_bonus * edges
    expected = th.softmax(scores, dim=-1) @ tokens
    th.testing.assert_close(attention(queries, tokens, edges), expected)


def test_save_load_round_trip(tmp_path):
    policy = make_policy(n_blocks=2)
    path = tmp_path / "policy.pt"
    policy.save(str(path))
    loaded = CGAttentionPolicy.load(str(path))
    assert (loaded.width, loaded.n_blocks) == (16, 2)
    obs = random_batch(8, seed=6)
    with th.no_grad():
        th.testing.assert_close(loaded.action_logits(obs), policy.action_logits(obs))
        th.testing.assert_close(loaded.predict_values(obs), policy.predict_values(obs))


def test_rejects_bad_spaces_and_arguments():
    obs_space, act_space = make_spaces()
    lr = lambda _: 1e-3  # noqa: E731
    with pytest.raises(ValueError, match="MultiDiscrete"):
        CGAttentionPolicy(obs_space, spaces.MultiDiscrete([K, K, T, T + 1]), lr)
    bad = spaces.Dict({key: space for key, space in obs_space.spaces.items() if key != "time"})
    with pytest.raises(ValueError, match="time"):
        CGAttentionPolicy(bad, act_space, lr)
    with pytest.raises(ValueError, match="n_blocks"):
        CGAttentionPolicy(obs_space, act_space, lr, n_blocks=0)
    with pytest.raises(ValueError, match="use_sde"):
        CGAttentionPolicy(obs_space, act_space, lr, use_sde=True)


def test_without_token_ids_the_policy_is_permutation_equivariant_over_targets():
    """Relabelling the targets permutes the target logits and leaves the value unchanged (and not so with ids)."""
    obs = random_batch(4, seed=3)
    perm = th.tensor([2, 0, 4, 1, 3])
    permuted = dict(obs)
    permuted["targets"] = obs["targets"][:, perm]
    permuted["cluster_target"] = obs["cluster_target"][:, :, perm]
    for ids, equal in ((False, True), (True, False)):
        policy = make_policy(token_ids=ids)
        with th.no_grad():
            a, b = policy.action_logits(obs), policy.action_logits(permuted)
            va, vb = policy.predict_values(obs), policy.predict_values(permuted)
        cd_a, cd_b = split_heads(a)[2], split_heads(b)[2]
        assert th.allclose(cd_a[:, perm], cd_b, atol=1e-5) == equal
        assert th.allclose(va, vb, atol=1e-5) == equal
    assert "token_ids" in make_policy(token_ids=False)._get_constructor_parameters()


# ---------------------------------------------------------------------------------- autoregressive heads


def test_autoregressive_heads_sample_valid_moves_and_match_their_log_probs():
    policy = make_policy("autoregressive")
    obs = random_batch(3000, seed=7)  # cluster K-1 empty, target T-1 undesignated
    with th.no_grad():
        actions, _, sampled_log_prob = policy(obs)
        _, log_prob, entropy = policy.evaluate_actions(obs, actions.float())
    th.testing.assert_close(log_prob, sampled_log_prob)
    assert th.isfinite(entropy).all() and (entropy > 0).all()
    ac_noop = actions[:, 0] == actions[:, 1]
    cd_noop = actions[:, 2] == actions[:, 3]
    # a no-op is written (0, 0); a move never comes from an invalid source
    assert (actions[ac_noop, 0] == 0).all() and (actions[cd_noop, 2] == 0).all()
    assert (actions[~ac_noop, 0] != K - 1).all() and (actions[~cd_noop, 2] != T - 1).all()
    # the untrained heads are near uniform: the no-op is one choice among (valid sources + 1)
    n_ac = (obs["agent_cluster"].sum(dim=1) > 0).sum(dim=1)
    n_cd = (obs["cluster_target"].sum(dim=1) > 0).sum(dim=1)
    assert abs(ac_noop.float().mean() - (1.0 / (n_ac + 1)).mean()) < 0.03
    assert abs(cd_noop.float().mean() - (1.0 / (n_cd + 1)).mean()) < 0.03
    # destinations are free: empty clusters and undesignated targets are reached
    assert (actions[~ac_noop, 1] == K - 1).any() and (actions[~cd_noop, 3] == T - 1).any()


def test_autoregressive_destination_depends_on_what_the_source_move_takes():
    """The destination scores given source s see s's mover: changing the token of cluster 1's FIFO-head agent
    (agent 2) changes row 1 of the ACG destination table and no other row."""
    policy = make_policy("autoregressive")
    with th.no_grad():  # scale the query map up from its near-zero initialisation
        policy.ac_query.weight.normal_(0.0, 1.0)
    obs = graph_batch(np.array([[0, 0, 1, 1, 2, 2, 0]]), np.array([[0, 1, 2, 3]]))
    with th.no_grad():
        trunk = policy._trunk(obs)
        table = policy._autoregressive_logits(*trunk)[1]
        trunk[3]["agent_tokens"] = trunk[3]["agent_tokens"].clone()
        trunk[3]["agent_tokens"][0, 2] += 1.0
        changed = policy._autoregressive_logits(*trunk)[1]
    moved = (table - changed).abs().amax(dim=-1)[0]  # (K,) per source row
    assert moved[1] > 1e-3
    assert th.equal(moved[[0, 2, 3]], th.zeros(3))
    # and a different mover (agent 3 instead of agent 2 at the head of cluster 1) gives a different row
    other = {key: value.clone() for key, value in obs.items()}
    other["agents"][0, 2, -1], other["agents"][0, 3, -1] = 0.0, 1.0
    with th.no_grad():
        table_other = policy._autoregressive_logits(*policy._trunk(other))[1]
    assert not th.allclose(table[0, 1], table_other[0, 1])


def test_autoregressive_mode_predict_and_gradients():
    policy = make_policy("autoregressive", n_blocks=2)
    with th.no_grad():
        for layer in (policy.cluster_scores, policy.target_scores, policy.noop_scores, policy.ac_query):
            layer.weight.normal_(0.0, 1.0)
    obs = random_batch(64, seed=8)
    predicted, _ = policy.predict({key: value.numpy() for key, value in obs.items()}, deterministic=True)
    with th.no_grad():
        expected = policy.get_distribution(obs).mode()
    np.testing.assert_array_equal(predicted, expected.numpy())
    with th.no_grad():
        actions, _, _ = policy(obs)
    values, log_prob, entropy = policy.evaluate_actions(obs, actions.float())
    (values.sum() + log_prob.sum() + entropy.sum()).backward()
    for name, param in policy.named_parameters():
        assert param.grad is not None and param.grad.abs().sum() > 0, f"no gradient reaches {name}"


def test_autoregressive_save_load_and_bad_heads(tmp_path):
    policy = make_policy("autoregressive")
    path = tmp_path / "policy.pt"
    policy.save(str(path))
    loaded = CGAttentionPolicy.load(str(path))
    assert loaded.heads == "autoregressive"
    obs = random_batch(8, seed=9)
    actions = th.zeros(8, 4)
    with th.no_grad():
        th.testing.assert_close(loaded.evaluate_actions(obs, actions)[1], policy.evaluate_actions(obs, actions)[1])
    with pytest.raises(ValueError, match="action_logits"):
        policy.action_logits(obs)
    obs_space, act_space = make_spaces()
    with pytest.raises(ValueError, match="heads"):
        CGAttentionPolicy(obs_space, act_space, lambda _: 1e-3, heads="joint")


@pytest.mark.parametrize("bias", [1.5, -2.0])
def test_noop_bias_sets_the_untrained_no_op_weight(bias):
    """An untrained policy with ``noop_bias=b`` samples the no-op with probability e^b / (e^b + valid sources)
    in each half; other weights are the same as without the bias (the fill draws no random numbers)."""
    policy = make_policy("autoregressive", noop_bias=bias)
    plain = make_policy("autoregressive")
    obs = random_batch(4000, seed=11)
    with th.no_grad():
        actions, _, _ = policy(obs)
    n_ac = (obs["agent_cluster"].sum(dim=1) > 0).sum(dim=1)
    n_cd = (obs["cluster_target"].sum(dim=1) > 0).sum(dim=1)
    w = np.exp(bias)
    assert abs((actions[:, 0] == actions[:, 1]).float().mean() - (w / (w + n_ac)).mean()) < 0.03
    assert abs((actions[:, 2] == actions[:, 3]).float().mean() - (w / (w + n_cd)).mean()) < 0.03
    th.testing.assert_close(policy.noop_scores.bias, th.full((2,), bias))
    for (name, param), other in zip(policy.named_parameters(), plain.parameters(), strict=True):
        if name != "noop_scores.bias":
            assert th.equal(param, other), name
    assert policy._get_constructor_parameters()["noop_bias"] == bias  # so a saved policy is rebuilt with it


def test_noop_bias_needs_autoregressive_heads():
    obs_space, act_space = make_spaces()
    with pytest.raises(ValueError, match="noop_bias"):
        CGAttentionPolicy(obs_space, act_space, lambda _: 1e-3, heads="independent", noop_bias=1.0)


def test_self_move_noop_is_the_papers_encoding_end_to_end():
    """``noop="self_move"``: the untrained policy does nothing in a half with probability ~1/valid sources (a
    move from a source to itself), never picks an invalid source, trains, and is rebuilt with its encoding."""
    policy = make_policy("autoregressive", noop="self_move")
    obs = random_batch(4000, seed=12)
    with th.no_grad():
        actions, _, log_prob = policy(obs)
    n_ac = (obs["agent_cluster"].sum(dim=1) > 0).sum(dim=1).float()
    n_cd = (obs["cluster_target"].sum(dim=1) > 0).sum(dim=1).float()
    # near-zero logits: the source uniform over the valid ones, the destination near uniform over all K / T
    assert abs((actions[:, 0] == actions[:, 1]).float().mean() - 1 / K) < 0.03
    assert abs((actions[:, 2] == actions[:, 3]).float().mean() - 1 / T) < 0.03
    rows = th.arange(len(actions))
    assert (obs["agent_cluster"].sum(dim=1)[rows, actions[:, 0]] > 0).all()  # the source has a member
    assert (obs["cluster_target"].sum(dim=1)[rows, actions[:, 2]] > 0).all()
    assert n_ac.min() >= 1 and n_cd.min() >= 1
    _, again, _ = policy.evaluate_actions(obs, actions)
    th.testing.assert_close(again, log_prob)
    assert policy._get_constructor_parameters()["noop"] == "self_move"


@pytest.mark.parametrize("kwargs, match", [
    (dict(heads="autoregressive", noop="self_move", noop_bias=1.0), "noop_bias=0"),
    (dict(heads="autoregressive", noop="neither"), "noop must be one of"),
])
def test_bad_noop_settings_are_refused(kwargs, match):
    obs_space, act_space = make_spaces()
    with pytest.raises(ValueError, match=match):
        CGAttentionPolicy(obs_space, act_space, lambda _: 1e-3, **kwargs)


def test_the_config_checks_the_noop_encoding_at_the_door():
    from cg_agent.train_config import PolicyConfig

    assert PolicyConfig(noop="self_move").noop == "self_move"
    # the independent heads do nothing by src == dst whatever the field says, so HCT's self_move default
    # leaves `--set policy.heads="independent"` working
    assert PolicyConfig(heads="independent", noop="self_move").heads == "independent"
    with pytest.raises(ValueError, match="policy.noop_bias=0"):
        PolicyConfig(noop="self_move", noop_bias=1.0)
