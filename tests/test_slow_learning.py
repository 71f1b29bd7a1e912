"""Slow: CG-MARL learns the small AII config (6 hunters, 2 invaders, 3 landmarks, K = 2) from scratch.

Run with ``python -m pytest -m slow`` (about 6 minutes on 2 cores). The same config and seed reached 95%
evaluation success at 21,725 episodes in ``results/aii_small/cg_marl/seed0``
(``benchmarks/learning_speed.py --case small``); the test gives it 30,000 episodes and asks for 80%.
"""

from __future__ import annotations

import pytest

from cg_agent.train import train
from cg_agent.train_config import SMALL_AII_OVERRIDES, load_config

pytestmark = pytest.mark.slow


def test_small_aii_reaches_80_percent(tmp_path):
    cfg = load_config("aii", None, SMALL_AII_OVERRIDES, seed=0, episodes=30_000)
    summary = train(cfg, tmp_path / "run", progress=False)
    assert summary["best_eval_success_rate"] >= 0.8, summary
