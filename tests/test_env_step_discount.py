"""Per-env-step discounting (``ppo.discount = "env_step"``): GAE by hand, the spans, the wiring, the labels."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import DictRolloutBuffer

from cg_agent.env_step_discount import EnvStepDiscountBuffer
from cg_agent.ppo import DualClipPPO
from cg_agent.run_setting import run_setting
from cg_agent.train_config import PPOConfig, load_config
from tests.test_ppo import make_model

pytestmark = pytest.mark.usefixtures("one_torch_thread")

SPACE = spaces.Dict({"time": spaces.Box(0, 1, (1,), np.float32), "x": spaces.Box(-1, 1, (2,), np.float32)})
H = 20  # max_cycles


def filled(buffer_cls, times, rewards, starts, values, **kw):
    """A buffer of 4 decisions x 2 slots holding the given columns."""
    buf = buffer_cls(4, SPACE, spaces.Discrete(2), n_envs=2, gamma=0.9, gae_lambda=0.8, **kw)
    for i in range(4):
        obs = {"time": np.array(times[i], np.float32).reshape(2, 1) / H, "x": np.zeros((2, 2), np.float32)}
        buf.add(obs, np.zeros((2, 1)), np.array(rewards[i], np.float32), np.array(starts[i], np.float32),
                th.tensor(values[i], dtype=th.float32), th.zeros(2))
    return buf


# slot 0: a head start (two moves at t=0), then decisions every 5 steps; slot 1: an episode ends after
# its second decision (the third row is the next episode's first decision, at t=0)
TIMES = [[0, 0], [0, 5], [1, 0], [6, 0]]
NEXT_TIMES = [11, 5]
REWARDS = [[0.0, 0.5], [0.1, -1.0], [0.0, 0.0], [1.0, 0.2]]
STARTS = [[1, 1], [0, 0], [0, 1], [0, 0]]
VALUES = [[0.3, 0.1], [0.2, -0.4], [0.5, 0.0], [0.7, 0.6]]
LAST_VALUES, DONES = [0.4, 0.9], [False, True]


def by_hand(spans):
    gamma, lam = 0.9, 0.8
    adv = np.zeros((4, 2))
    for b in range(2):
        a = 0.0
        for t in range(3, -1, -1):
            nxt_v = LAST_VALUES[b] if t == 3 else VALUES[t + 1][b]
            live = 1.0 - (DONES[b] if t == 3 else STARTS[t + 1][b])
            g = gamma ** spans[t][b]
            a = REWARDS[t][b] + g * nxt_v * live - VALUES[t][b] + g * lam * live * a
            adv[t, b] = a
    return adv


def test_spans_and_gae_by_hand():
    buf = filled(EnvStepDiscountBuffer, TIMES, REWARDS, STARTS, VALUES, time_scale=H)
    buf.next_observation = lambda: {"time": np.array(NEXT_TIMES, np.float32).reshape(2, 1) / H}
    # slot 1's row 1 ends an episode (the next row is t=0): clipped at 0, and not bootstrapped anyway
    np.testing.assert_array_equal(buf.spans(), [[0, 5], [1, 0], [5, 0], [5, 5]])
    buf.compute_returns_and_advantage(th.tensor(LAST_VALUES), np.array(DONES))
    expected = by_hand(buf.spans())
    np.testing.assert_allclose(buf.advantages, expected, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(buf.returns, expected + np.array(VALUES), rtol=1e-6, atol=1e-6)


def test_one_env_step_per_decision_is_sb3s_gae():
    """With every decision one env step apart the discount per env step is SB3's per decision, exactly."""
    times = [[0, 3], [1, 4], [2, 5], [3, 6]]
    ours = filled(EnvStepDiscountBuffer, times, REWARDS, [[1, 1], [0, 0], [0, 0], [0, 0]], VALUES, time_scale=H)
    ours.next_observation = lambda: {"time": np.array([4, 7], np.float32).reshape(2, 1) / H}
    sb3 = filled(DictRolloutBuffer, times, REWARDS, [[1, 1], [0, 0], [0, 0], [0, 0]], VALUES)
    for buf in (ours, sb3):
        buf.compute_returns_and_advantage(th.tensor(LAST_VALUES), np.array([False, False]))
    np.testing.assert_allclose(ours.advantages, sb3.advantages, rtol=1e-5, atol=1e-6)  # float64 vs float32 sums
    np.testing.assert_allclose(ours.returns, sb3.returns, rtol=1e-5, atol=1e-6)


def test_a_longer_gap_discounts_more():
    """Decisions 1 or 5 env steps apart: the final bootstrap weighs gamma ** 4 or gamma ** 20."""
    out = []
    for gap in (1, 5):
        buf = filled(EnvStepDiscountBuffer, [[0, 0], [gap, gap], [2 * gap, 2 * gap], [3 * gap, 3 * gap]],
                     [[0, 0]] * 4, [[1, 1], [0, 0], [0, 0], [0, 0]], [[0, 0]] * 4, time_scale=H)
        buf.next_observation = lambda gap=gap: {"time": np.full((2, 1), 4 * gap / H, np.float32)}
        buf.compute_returns_and_advantage(th.tensor([1.0, 1.0]), np.array([False, False]))
        out.append(buf.returns[0, 0])
    np.testing.assert_allclose(out, [0.8 ** 3 * 0.9 ** 4, 0.8 ** 3 * 0.9 ** 20], rtol=1e-5)  # zero values: lambda ** 3


def test_bad_buffer_input_is_a_clear_error():
    for bad in (0, -1.0, True, "140"):
        with pytest.raises(ValueError, match="time_scale must be a number > 0"):
            EnvStepDiscountBuffer(4, SPACE, spaces.Discrete(2), n_envs=2, time_scale=bad)
    no_time = spaces.Dict({"x": spaces.Box(-1, 1, (2,), np.float32)})
    with pytest.raises(ValueError, match="needs an observation entry 'time'"):
        EnvStepDiscountBuffer(4, no_time, spaces.Discrete(2), n_envs=2, time_scale=H)
    buf = filled(EnvStepDiscountBuffer, TIMES, REWARDS, STARTS, VALUES, time_scale=H)
    with pytest.raises(RuntimeError, match="next_observation is not set"):
        buf.compute_returns_and_advantage(th.tensor(LAST_VALUES), np.array(DONES))


def live_spans(model, steps: int) -> np.ndarray:
    """The spans of the non-terminal decisions of every rollout of ``model.learn(steps)``, read as GAE reads them
    (before ``train`` flattens the buffer)."""
    buf, seen = model.rollout_buffer, []
    compute = buf.compute_returns_and_advantage

    def spy(last_values, dones):
        seen.append(buf.spans()[:-1][buf.episode_starts[1:] == 0])
        compute(last_values, dones)

    buf.compute_returns_and_advantage = spy
    model.learn(steps)
    return np.concatenate(seen)


def test_dual_clip_ppo_learns_with_it_and_says_so(tmp_path):
    model = make_model(env_step_discount=8)
    assert isinstance(model.rollout_buffer, EnvStepDiscountBuffer) and model.rollout_buffer.time_scale == 8
    # FakeCGEnv's decisions are one env step apart (time = step / 8): the spans are 1 within an episode
    assert set(np.unique(live_spans(model, 128))) == {1}
    assert not isinstance(make_model().rollout_buffer, EnvStepDiscountBuffer)
    model.save(tmp_path / "m.zip")  # SB3's own save/load keeps the discount
    loaded = DualClipPPO.load(tmp_path / "m.zip", env=model.env, device="cpu")
    assert loaded.env_step_discount == 8 and isinstance(loaded.rollout_buffer, EnvStepDiscountBuffer)
    assert loaded.rollout_buffer.next_observation is not None
    with pytest.raises(ValueError, match="brings its own rollout buffer"):
        make_model(env_step_discount=8, rollout_buffer_class=DictRolloutBuffer)


def test_the_config_field_is_validated_mapped_and_labelled(tmp_path):
    with pytest.raises(ValueError, match=r"ppo.discount must be one of \['decision', 'env_step'\]"):
        PPOConfig(discount="per_step")
    assert "discount" not in PPOConfig().algorithm_kwargs()
    from cg_agent.cg_vec_env import CGVecEnv
    from cg_agent.train import make_model as make_cg_model

    for env, horizon in (("aii", 140), ("hct", 150)):
        cfg = load_config(env, None, ["ppo.discount=env_step", "n_envs=2", "ppo.n_steps=4", "ppo.batch_size=8"])
        model = make_cg_model(cfg, CGVecEnv(cfg.cg_config(), 2))
        assert isinstance(model.rollout_buffer, EnvStepDiscountBuffer) and model.rollout_buffer.time_scale == horizon
    # a run without the key (made before it existed) did what "decision" does: it is the default setting
    cfg = load_config("aii").to_dict()
    del cfg["ppo"]["discount"]
    assert run_setting(cfg, "cg_marl", "aii") == "default"
    cfg["ppo"]["discount"] = "env_step"
    assert run_setting(cfg, "cg_marl", "aii") == 'ppo.discount="env_step"'


def test_runs_made_before_a_field_existed_are_read_as_they_ran():
    """The committed paper-setting AII run predates four fields: three of them did then what their default does
    now, so they are not differences; the no-op bias's start did differ, so it still shows."""
    import json
    from pathlib import Path

    cfg = json.loads((Path(__file__).parents[1] / "results/aii/cg_marl_paper_ar/seed0/config.json").read_text())
    assert not {"discount", "lr_decay_start", "lr_decay_end"} & set(cfg["ppo"])
    # the explicit no-op it ran with was aii's default then; today's is the paper's self-move one
    assert run_setting(cfg, "cg_marl", "aii") == 'policy.noop="explicit", policy.noop_bias=<absent>'


def test_on_the_cg_env_the_spans_are_the_tsd_schedule():
    """AII: 15 head-start moves at t = 0 (span 0 between them, 5 after the last), then one every 5 steps."""
    from cg_agent.cg_vec_env import CGVecEnv

    cfg = load_config("aii", None, ["ppo.discount=env_step", "n_envs=2", "ppo.n_steps=24", "ppo.batch_size=16"])
    model = DualClipPPO("CGAttentionPolicy", CGVecEnv(cfg.cg_config(), 2), n_steps=24, batch_size=16,
                        env_step_discount=140, policy_kwargs=dict(width=16), device="cpu", seed=0)
    spans = live_spans(model, 48)
    assert set(np.unique(spans)) == {0, 5}
    assert (spans == 0).sum() == 2 * 14  # 14 gaps between the 15 moves of each slot's first episode


def test_the_independent_heads_are_labelled_as_such_and_their_unread_noop_fields_are_not():
    """A first-implementation run (no ``policy.heads`` key: the heads were independent then) is labelled
    ``policy.heads="independent"``, not ``<absent>``; under those heads the no-op fields are never read, so two
    runs that differ only there share one setting."""
    import json
    from pathlib import Path

    cfg = json.loads((Path(__file__).parents[1] / "results/hct/cg_marl/seed0/config.json").read_text())
    assert "heads" not in cfg["policy"] and "noop" not in cfg["policy"]
    assert run_setting(cfg, "cg_marl", "hct") == 'policy.heads="independent", ppo.ent_coef=0.01'
    labels = set()
    for noop in ("explicit", "self_move"):
        today = load_config("hct", None, ["policy.heads=independent", f"policy.noop={noop}"]).to_dict()
        labels.add(run_setting(today, "cg_marl", "hct"))
    assert labels == {'policy.heads="independent"'}
    # under the autoregressive heads the no-op encoding is a difference (hct's default is the self-move one)
    explicit = load_config("hct", None, ["policy.noop=explicit"]).to_dict()
    assert run_setting(explicit, "cg_marl", "hct") == 'policy.noop="explicit"'
