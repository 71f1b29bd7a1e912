"""Slow: CG-MARL learns the README's main job, the ``aii_small`` demo preset (6 hunters, 2 invaders,
3 landmarks, K = 2, the +0.05 intercept bonus), from scratch.

Run with ``python -m pytest -m slow`` (about 10 minutes on 2 cores). The same preset and seed reached 99.0%
evaluation success at 12,369 episodes (``results/main_job/``); the test runs the preset's own budget (20,000
episodes) and asks for 80%.
"""

from __future__ import annotations

import pytest

from cg_agent.train import train
from cg_agent.train_config import load_config

pytestmark = pytest.mark.slow


def test_small_aii_reaches_80_percent(tmp_path):
    cfg = load_config(None, "aii_small", seed=0)
    summary = train(cfg, tmp_path / "run", progress=False)
    assert summary["best_eval_success_rate"] >= 0.8, summary
