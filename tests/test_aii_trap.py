"""The controllers of benchmarks/aii_trap.py do what its figures say they do."""

from __future__ import annotations

import numpy as np
import pytest

from cg_agent.cg_core import CGConfig, CGCore
from cg_agent.evaluation import evaluate_controller
from tests.helpers import benchmark_module


@pytest.fixture(scope="module")
def trap():
    """benchmarks/aii_trap.py as a module."""
    return benchmark_module("aii_trap")


def _noop(core) -> np.ndarray:
    return np.zeros((core.n_envs, 4), dtype=np.int64)


def test_uniform_picks_only_valid_sources_and_never_dst_equal_src(trap):
    core = CGCore(CGConfig(env="aii"), 64)
    core.reset(seed=3)
    rng = np.random.default_rng(0)
    valid_ac, valid_cd = core.graph.valid_sources()
    seen_noop = seen_move = False
    for _ in range(20):
        mu = trap.uniform_mu(core, rng)
        rows = np.arange(64)
        for src, dst, valid in ((mu[:, 0], mu[:, 1], valid_ac), (mu[:, 2], mu[:, 3], valid_cd)):
            moved = src != dst
            assert valid[rows[moved], src[moved]].all()
            assert (src[~moved] == 0).all()  # a no-op is written as 0 -> 0
            seen_noop |= bool((~moved).any())
            seen_move |= bool(moved.any())
    assert seen_noop and seen_move


@pytest.mark.parametrize("m", [0, 3, 5])
def test_cover_m_covers_exactly_m_invaders_after_the_head_start(trap, m):
    ctrl = trap.TwoPart(lambda core: trap.cover_mu(core, m), _noop)
    summary = evaluate_controller(ctrl, CGConfig(env="aii"), 16, seed=0)
    assert ctrl.coverage is not None
    covered = (ctrl.coverage >= 3).sum(1)
    assert (covered == m).all(), covered
    assert (ctrl.coverage[:, m:] == 0).all()  # the other invaders have nobody
    if m == 5:
        assert np.asarray(summary.success).all()
    else:
        assert not np.asarray(summary.success).any()


def test_discounted_first_return(trap):
    g = trap.discounted_first_return(np.array([True, False]), np.array([140, 55]), 5, 15)
    # the final reward lands on decision 14 + (L - 1) // 5
    np.testing.assert_allclose(g, [0.99 ** (14 + 27), -(0.99 ** (14 + 10))])
