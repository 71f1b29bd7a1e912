"""Scripted and random Cooperation-Graph controllers: the ceiling and the floor of the adjustment interface.

Each evaluation is one batch of 100 slots seeded 0..99 (slot b replays seed b) on ``CGVecEnv``; only each
slot's first episode counts. Thresholds sit a little below what was measured here (ScriptedCGAII: 100% on
seeds 0..99 and on 2000 seeds; ScriptedCGHCT: 100% on seeds 0..99 and on 2x2000 seeds; random adjustments:
0% on both, AII always lost around step 55, HCT with a mean return of 0.17: a cargo or two starts, none is
ever delivered).
"""

from __future__ import annotations

import numpy as np
import pytest

from cg_agent.cg_core import CGConfig
from cg_agent.cg_vec_env import CGVecEnv
from cg_agent.scripted_cg import RandomAdjustments, ScriptedCGAII, ScriptedCGHCT


def evaluate(config: CGConfig, controller, n_episodes: int = 100, seed: int = 0) -> dict[str, np.ndarray]:
    """First-episode outcome of every slot of one batch: ``success``, ``return`` and ``length`` (decisions).

    The controller acts on the vec env's core (after auto-resets); episodes that finish early are
    auto-reset and their second episodes are ignored.
    """
    venv = CGVecEnv(config, n_envs=n_episodes)
    venv.seed(seed)
    venv.reset()
    done = np.zeros(n_episodes, dtype=bool)
    success = np.zeros(n_episodes, dtype=bool)
    returns = np.zeros(n_episodes)
    length = np.zeros(n_episodes, dtype=np.int64)
    while not done.all():
        _, rewards, dones, infos = venv.step(controller.act(venv.core))
        live = ~done
        returns[live] += rewards[live]
        length[live] += 1
        for b in np.flatnonzero(dones & live):  # once per finished episode
            success[b] = infos[b]["is_success"]
        done |= dones
    return {"success": success, "return": returns, "length": length}


def test_scripted_aii_wins():
    result = evaluate(CGConfig(env="aii"), ScriptedCGAII())
    assert result["success"].mean() >= 0.97  # measured 1.00
    np.testing.assert_allclose(result["return"][result["success"]], 1.0)
    assert result["length"].max() <= 42  # never more decisions than a full-length episode


def test_random_adjustments_lose_aii():
    result = evaluate(CGConfig(env="aii"), RandomAdjustments(seed=0))
    assert result["success"].mean() <= 0.05  # measured 0.00
    assert result["return"].mean() <= -0.9


def test_scripted_hct_delivers_every_cargo():
    result = evaluate(CGConfig(env="hct"), ScriptedCGHCT())
    assert result["success"].mean() >= 0.97  # measured 1.00 (the first version, one cargo per decision: 0.53)
    np.testing.assert_allclose(result["return"][result["success"]], 1.8, atol=1e-6)  # 4 x (0.1 + 0.1) + 1


def test_random_adjustments_are_the_hct_floor():
    result = evaluate(CGConfig(env="hct"), RandomAdjustments(seed=0))
    assert result["success"].mean() <= 0.05  # measured 0.00
    assert (result["length"] == 17).all()  # every episode runs into the time limit
    assert result["return"].mean() <= 0.5  # measured 0.17: a few cargos start, none is delivered


@pytest.mark.parametrize(
    "schedule",
    [dict(n_clusters=8), dict(t_deg=15), dict(n_clusters=10)],
    ids=["K8", "t_deg15", "K10"],
)
def test_scripted_hct_on_ablation_settings(schedule):
    result = evaluate(CGConfig(env="hct", **schedule), ScriptedCGHCT(), n_episodes=50)
    assert result["success"].mean() >= 0.9  # measured 1.00, 1.00, 0.98 on 100 seeds


def test_scripted_hct_on_a_small_config():
    cfg = CGConfig(env="hct", env_kwargs=dict(n_workers=10, n_cargos=2), n_clusters=3)
    result = evaluate(cfg, ScriptedCGHCT(), n_episodes=50)
    assert result["success"].mean() >= 0.95  # measured 1.00
    np.testing.assert_allclose(result["return"][result["success"]], 1.4, atol=1e-6)  # 2 x (0.1 + 0.1) + 1
