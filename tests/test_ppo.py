"""DualClipPPO: the dual-clip loss by hand, equality with SB3 PPO when disabled, training, save/load."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

from cg_agent.policy import CGAttentionPolicy
from cg_agent.ppo import DualClipPPO, dual_clip_fraction, dual_clip_policy_loss

pytestmark = pytest.mark.usefixtures("one_torch_thread")


TRAIN_KEYS = {
    "train/policy_gradient_loss",
    "train/value_loss",
    "train/entropy_loss",
    "train/approx_kl",
    "train/clip_fraction",
    "train/dual_clip_fraction",
    "train/loss",
    "train/explained_variance",
    "train/n_updates",
    "train/clip_range",
}


class FakeCGEnv(gym.Env):
    """Random valid CG graphs; reward 1 per step for choosing cluster 0 as ``ac_dst``; 8 steps.

    ``step`` asserts that the sources are valid for the graph it showed, so a masking bug fails training.
    """

    def __init__(self, n: int = 5, k: int = 3, t: int = 4, horizon: int = 8) -> None:
        self.n, self.k, self.t, self.horizon = n, k, t, horizon
        self.observation_space = spaces.Dict(
            {
                "agents": spaces.Box(-np.inf, np.inf, (n, 6), np.float32),
                "targets": spaces.Box(-np.inf, np.inf, (t, 7), np.float32),
                "clusters": spaces.Box(0, 1, (k, 2), np.float32),
                "agent_cluster": spaces.Box(0, 1, (n, k), np.float32),
                "cluster_target": spaces.Box(0, 1, (k, t), np.float32),
                "time": spaces.Box(0, 1, (1,), np.float32),
            }
        )
        self.action_space = spaces.MultiDiscrete([k, k, t, t])

    def _obs(self) -> dict[str, np.ndarray]:
        rng = self.np_random
        eye_k, eye_t = np.eye(self.k, dtype=np.float32), np.eye(self.t, dtype=np.float32)
        agent_cluster = eye_k[rng.integers(0, self.k - 1, self.n)]  # last cluster empty
        cluster_target = eye_t[rng.integers(0, self.t - 1, self.k)]  # last target unused
        agents = rng.normal(size=(self.n, 6)).astype(np.float32)
        agents[:, -1] = (agent_cluster.cumsum(0) * agent_cluster == 1).any(1)
        self._obs_now = {
            "agents": agents,  # last column: FIFO head of its cluster (lowest index)
            "targets": rng.normal(size=(self.t, 7)).astype(np.float32),
            "clusters": np.stack([agent_cluster.sum(0) / self.n, rng.integers(0, 2, self.k)], 1).astype(np.float32),
            "agent_cluster": agent_cluster,
            "cluster_target": cluster_target,
            "time": np.array([self._step / self.horizon], np.float32),
        }
        return self._obs_now

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._step = 0
        return self._obs(), {}

    def step(self, action):
        ac_src, ac_dst, cd_src, cd_dst = (int(a) for a in action)
        if ac_src != ac_dst:  # src == dst is the no-op, valid whatever the source
            assert self._obs_now["agent_cluster"][:, ac_src].sum() > 0, "empty source cluster was chosen"
        if cd_src != cd_dst:
            assert self._obs_now["cluster_target"][:, cd_src].sum() > 0, "source target without cluster chosen"
        self._step += 1
        return self._obs(), float(ac_dst == 0), self._step >= self.horizon, False, {}


def make_model(cls=DualClipPPO, seed: int = 0, **kwargs):
    kwargs.setdefault("policy_kwargs", dict(width=16))
    return cls(
        CGAttentionPolicy,
        DummyVecEnv([FakeCGEnv, FakeCGEnv]),
        n_steps=32,
        batch_size=16,
        n_epochs=2,
        learning_rate=1e-3,
        seed=seed,
        device="cpu",
        **kwargs,
    )


# ratios inside/outside [0.8, 1.2] for A > 0 and A < 0; the last sample has A < 0 and ratio 4 > c = 3
RATIO = th.tensor([0.5, 1.0, 1.5, 0.5, 1.1, 4.0])
ADV = th.tensor([1.0, 2.0, 1.0, -1.0, -2.0, -1.0])


def test_dual_clip_loss_by_hand():
    # per-sample min(rA, clip(r)A) = [0.5, 2, 1.2, -0.8, -2.2, -4]; the dual bound max(., 3A) lifts -4 to -3
    loss, clip_fraction = dual_clip_policy_loss(RATIO, ADV, clip_range=0.2, dual_clip=3.0)
    assert loss.item() == pytest.approx(-(0.5 + 2.0 + 1.2 - 0.8 - 2.2 - 3.0) / 6)
    assert clip_fraction.item() == pytest.approx(4 / 6)  # |r - 1| > 0.2 for r = 0.5, 1.5, 0.5, 4
    assert dual_clip_fraction(RATIO, ADV, 3.0).item() == pytest.approx(1 / 6)

    loss, _ = dual_clip_policy_loss(RATIO, ADV, clip_range=0.2, dual_clip=None)
    assert loss.item() == pytest.approx(-(0.5 + 2.0 + 1.2 - 0.8 - 2.2 - 4.0) / 6)
    assert dual_clip_fraction(RATIO, ADV, None).item() == 0.0


def test_dual_bound_stops_the_gradient_of_bound_samples():
    ratio = RATIO.clone().requires_grad_(True)
    dual_clip_policy_loss(ratio, ADV, 0.2, 3.0)[0].backward()
    # d(loss)/d(ratio) = -A/6 where the unclipped branch is active, 0 where a clip (or the dual bound) binds
    th.testing.assert_close(ratio.grad, th.tensor([-1.0, -2.0, 0.0, 0.0, 2.0, 0.0]) / 6)


def test_disabled_dual_clip_equals_sb3_clipped_loss():
    gen = th.Generator().manual_seed(0)
    ratio = th.exp(0.5 * th.randn(1000, generator=gen))
    advantages = th.randn(1000, generator=gen)
    loss, clip_fraction = dual_clip_policy_loss(ratio, advantages, 0.2, None)
    # stable_baselines3/ppo/ppo.py, PPO.train
    sb3_loss = -th.min(advantages * ratio, advantages * th.clamp(ratio, 0.8, 1.2)).mean()
    th.testing.assert_close(loss, sb3_loss)
    assert clip_fraction.item() == th.mean((th.abs(ratio - 1) > 0.2).float()).item()
    # and with the dual clip on, only samples with A < 0 and ratio > c differ
    dual_loss, _ = dual_clip_policy_loss(ratio, advantages, 0.2, 3.0)
    bound = (advantages < 0) & (ratio > 3.0)
    assert bound.any()
    clipped = th.min(advantages * ratio, advantages * th.clamp(ratio, 0.8, 1.2))
    th.testing.assert_close(dual_loss, -th.where(bound, 3.0 * advantages, clipped).mean())


@pytest.mark.parametrize(
    "extra, early_stop", [({}, False), ({"clip_range_vf": 0.1, "target_kl": 1e-5}, True)]
)
def test_train_without_dual_clip_matches_sb3_ppo(extra, early_stop):
    ours = make_model(DualClipPPO, dual_clip=None, **extra).learn(128)
    reference = make_model(PPO, **extra).learn(128)
    assert (ours._n_updates < 2 * 2) == early_stop  # 2 rollouts x 2 epochs unless target_kl stops early
    pairs = zip(ours.policy.state_dict().items(), reference.policy.state_dict().values(), strict=True)
    for (name, mine), theirs in pairs:
        th.testing.assert_close(mine, theirs, msg=f"parameter {name} differs from SB3 PPO")
    assert ours._n_updates == reference._n_updates
    for key in TRAIN_KEYS - {"train/dual_clip_fraction"}:
        assert ours.logger.name_to_value[key] == pytest.approx(reference.logger.name_to_value[key]), key


def test_learns_logs_and_round_trips(tmp_path):
    model = make_model(dual_clip=2.5, policy_kwargs=dict(width=16, n_blocks=2))
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(320)
    assert TRAIN_KEYS <= set(model.logger.name_to_value)
    assert model.logger.name_to_value["train/n_updates"] == 5 * 2  # 320 / (32 * 2) rollouts x 2 epochs
    assert any(not th.equal(a, b) for a, b in zip(before, model.policy.parameters(), strict=True))

    path = tmp_path / "model.zip"
    model.save(path)
    loaded = DualClipPPO.load(path, device="cpu")
    assert loaded.dual_clip == 2.5
    assert (loaded.policy.width, loaded.policy.n_blocks) == (16, 2)
    env = FakeCGEnv()
    obs, _ = env.reset(seed=7)
    batch = {key: np.stack([value] * 4) for key, value in obs.items()}
    np.testing.assert_array_equal(
        loaded.predict(batch, deterministic=True)[0], model.predict(batch, deterministic=True)[0]
    )

    make_model(dual_clip=None).save(tmp_path / "plain.zip")
    assert DualClipPPO.load(tmp_path / "plain.zip", device="cpu").dual_clip is None


def test_policy_alias():
    model = DualClipPPO("CGAttentionPolicy", DummyVecEnv([FakeCGEnv]), n_steps=8, batch_size=8, device="cpu")
    assert isinstance(model.policy, CGAttentionPolicy)


@pytest.mark.parametrize("bad", [1.0, 0.5, -3.0, True, "3"])
def test_invalid_dual_clip_raises(bad):
    with pytest.raises(ValueError, match="dual_clip"):
        make_model(dual_clip=bad)


def test_a_stop_request_abandons_the_update_with_weights_and_optimiser_as_before(tmp_path):
    import json
    import zipfile

    model = make_model()
    model.learn(64)  # one update first, so that Adam has state to restore
    weights = {k: v.clone() for k, v in model.policy.state_dict().items()}
    adam = model.policy.optimizer.state_dict()
    steps = [s["step"].clone() for s in adam["state"].values()]
    exp_avg = [s["exp_avg"].clone() for s in adam["state"].values()]
    n_updates = model._n_updates
    asked = []

    def stop_at_third_minibatch() -> bool:
        asked.append(True)
        return len(asked) >= 3  # 64 samples / 16 = 4 minibatches per epoch: two gradient steps are taken first

    model.stop_requested = stop_at_third_minibatch
    model.learn(64, reset_num_timesteps=False)
    assert model.update_abandoned and len(asked) == 3 and model._n_updates == n_updates
    for key, value in model.policy.state_dict().items():
        th.testing.assert_close(value, weights[key], rtol=0, atol=0, msg=key)
    state = model.policy.optimizer.state_dict()["state"].values()
    assert [s["step"] for s in state] == steps
    for s, before in zip(state, exp_avg, strict=True):
        th.testing.assert_close(s["exp_avg"], before, rtol=0, atol=0)

    model.save(tmp_path / "model.zip")  # the callable is not saved
    with zipfile.ZipFile(tmp_path / "model.zip") as zf:
        data = json.loads(zf.read("data"))
    assert "stop_requested" not in data and "update_abandoned" not in data

    model.stop_requested = lambda: False  # no stop: the update is made
    model.learn(64, reset_num_timesteps=False)
    assert not model.update_abandoned and model._n_updates == n_updates + 2
    assert any(not th.equal(v, weights[k]) for k, v in model.policy.state_dict().items())
