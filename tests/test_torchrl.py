"""TorchRL's ``PettingZooWrapper`` over both envs: specs, and full scripted episodes to their real end.

Skipped unless the ``torchrl`` extra is installed (``pip install -e ".[torchrl]"``; CI installs it). The
settings are the README's: ``use_mask=True`` (HCT workers leave mid-episode) and ``done_on_any=False`` (an HCT
episode ends when the last worker leaves, not at the first delivery).
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("torchrl")

import torch  # noqa: E402
from torchrl.envs import PettingZooWrapper  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

from cg_envs import aii_v0, hct_v0  # noqa: E402
from cg_envs.policies import ScriptedAII, ScriptedHCT  # noqa: E402

pytestmark = [
    pytest.mark.usefixtures("one_torch_thread"),
    pytest.mark.filterwarnings("ignore:PettingZoo in TorchRL is tested using version"),
]

CASES = [(aii_v0, "hunter", ScriptedAII), (hct_v0, "worker", ScriptedHCT)]


def wrap(module, done_on_any: bool = False):
    """A ParallelEnv of ``module`` and its TorchRL wrapper with the README's settings."""
    par = module.parallel_env()
    return par, PettingZooWrapper(par, use_mask=True, done_on_any=done_on_any)


def scripted(par, group: str, policy_cls):
    """A TorchRL policy that writes the scripted raw-action controller's actions into the tensordict."""
    policy = policy_cls()

    def act(td):
        actions = policy.act(par.sim)[0]  # (N, act_dim) for every possible agent; rows of left agents unused
        td.set((group, "action"), torch.as_tensor(actions, dtype=torch.float32))
        return td

    return act


def native_episode(module, policy_cls, seed: int) -> tuple[list[float], list[dict], np.ndarray]:
    """A scripted episode on the plain ParallelEnv: the team reward and observations of each step, and which
    agents are still in ``agents`` after each step, shape ``(T, N)`` bool."""
    par = module.parallel_env()
    policy = policy_cls()
    par.reset(seed=seed)
    rewards, observations, still_in = [], [], []
    while par.agents:
        actions = policy.act(par.sim)[0].astype(np.float32)  # as TorchRL's float32 action tensor
        obs, rew, _, _, _ = par.step({a: actions[par.agent_name_mapping[a]] for a in par.agents})
        rewards.append(next(iter(rew.values())))
        observations.append(obs)
        still_in.append([a in par.agents for a in par.possible_agents])
    return rewards, observations, np.array(still_in)


@pytest.mark.parametrize("module, group, policy_cls", CASES, ids=["aii", "hct"])
def test_check_env_specs(module, group, policy_cls):
    _, env = wrap(module)
    check_env_specs(env, seed=0)
    assert list(env.group_map) == [group]


@pytest.mark.parametrize("module, group, policy_cls", CASES, ids=["aii", "hct"])
def test_scripted_episode_to_its_real_end(module, group, policy_cls):
    """The wrapped episode is the native one step for step: same length, rewards and live observations."""
    par, env = wrap(module)
    rewards, observations, still_in = native_episode(module, policy_cls, seed=3)
    td = env.reset(seed=3)
    rollout = env.rollout(1000, policy=scripted(par, group, policy_cls), auto_reset=False, tensordict=td)
    done = rollout["next", "done"][:, 0].numpy()
    assert len(rollout) == len(rewards) and done[-1] and not done[:-1].any()
    reward = rollout["next", group, "reward"][..., 0].numpy()  # (T, N); 0 for agents that have left
    team = reward.max(1)
    np.testing.assert_allclose(team, rewards, atol=1e-6)
    np.testing.assert_array_equal(rollout["next", group, "mask"].numpy(), still_in)
    for t, obs in enumerate(observations):  # agents that acted at step t, in index order
        acted = [par.agent_name_mapping[a] for a in obs]
        wrapped = rollout["next", group, "observation"][t, acted].numpy()
        np.testing.assert_array_equal(wrapped, np.stack(list(obs.values())))
    if module is hct_v0:
        assert team.sum() == pytest.approx(1.8, abs=1e-5)
        first_leave = int(np.flatnonzero(~still_in.all(1))[0])
        assert first_leave < len(rollout) - 2  # workers left, and the episode went on to its real end
    else:
        assert team.sum() == pytest.approx(1.0)


def test_hct_done_on_any_cuts_the_episode_at_the_first_delivery():
    """Why the README says ``done_on_any=False``: TorchRL's default ends HCT when the first workers leave."""
    par, env = wrap(hct_v0, done_on_any=True)
    td = env.reset(seed=3)
    rollout = env.rollout(1000, policy=scripted(par, "worker", ScriptedHCT), auto_reset=False, tensordict=td)
    rewards, _, _ = native_episode(hct_v0, ScriptedHCT, seed=3)
    assert len(rollout) < len(rewards)
    assert rollout["next", "worker", "reward"][..., 0].max(1).values.sum().item() < 1.0  # the +1 is never paid
