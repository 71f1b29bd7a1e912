"""The shipped raw-action controllers on 100 fixed-seed episodes each, and the rollout CLI.

Thresholds were measured (``cg-agent rollout --episodes 1000``): scripted AII 100% (95.6% by threat cleared,
median length 124), scripted HCT 100% (return 1.8, mean length 72); random actions 0% on both, AII always
-1 (median step 55), HCT always 0 (no cargo ever starts). An independent numpy prototype of the rules measured the same.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from cg_envs import hct_v0
from cg_envs.policies import RandomPolicy, ScriptedAII, ScriptedHCT, make_policy
from cg_envs.rollout import evaluate_raw


def test_scripted_aii_wins():
    summary = evaluate_raw("aii", ScriptedAII(), episodes=100, seed=0)
    assert summary.success.mean() >= 0.99
    assert np.all(summary.returns[summary.success] == 1.0)


def test_scripted_hct_delivers_everything():
    summary = evaluate_raw("hct", ScriptedHCT(), episodes=100, seed=0)
    assert summary.success.mean() >= 0.99
    np.testing.assert_allclose(summary.returns[summary.success], 1.8)
    assert summary.lengths.max() <= 100


@pytest.mark.parametrize("env, ret", [("aii", -1.0), ("hct", 0.0)])
def test_random_actions_never_win(env, ret):
    summary = evaluate_raw(env, RandomPolicy(seed=0), episodes=100, seed=0)
    assert summary.success.mean() == 0.0
    np.testing.assert_allclose(summary.returns, ret)


def test_scripted_hct_through_the_parallel_env_matches_the_batch():
    """The same controller driving the PettingZoo view of episode seed 5 gets the batched core's outcome."""
    env = hct_v0.parallel_env()
    env.reset(seed=5)
    policy, total, steps = ScriptedHCT(), 0.0, 0
    while env.agents:
        actions = policy.act(env.sim)[0]
        _, rewards, _, _, infos = env.step({a: actions[env.agent_name_mapping[a]] for a in env.agents})
        total += next(iter(rewards.values()))
        steps += 1
    batch = evaluate_raw("hct", ScriptedHCT(), episodes=6, seed=0)
    assert total == pytest.approx(batch.returns[5]) and steps == batch.lengths[5]
    assert next(iter(infos.values()))["is_success"]


def test_rollout_cli(tmp_path):
    gif = tmp_path / "aii.gif"
    proc = subprocess.run(
        [sys.executable, "-m", "cg_agent.cli", "rollout", "--env", "aii", "--policy", "scripted", "--episodes", "5",
         "--gif", str(gif)], capture_output=True, text=True, timeout=300, check=True,
    )
    out = json.loads(proc.stdout.splitlines()[0])
    assert out["success_rate"] == 1.0 and out["episodes"] == 5
    assert gif.stat().st_size > 1000
    bad = subprocess.run([sys.executable, "-m", "cg_agent.cli", "rollout", "--episodes", "0"], capture_output=True,
                         text=True, timeout=60)
    assert bad.returncode == 2 and "episodes" in bad.stderr


def test_make_policy_rejects_unknown_names():
    with pytest.raises(ValueError, match="policy"):
        make_policy("aii", "greedy")
    with pytest.raises(ValueError, match="env"):
        make_policy("sc2", "scripted")
