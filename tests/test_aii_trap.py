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
    # per env step: the decision the reward lands on is taken at env step 5 * ((L - 1) // 5)
    g = trap.discounted_first_return(np.array([True, False]), np.array([140, 55]), 5, 15, "env_step")
    np.testing.assert_allclose(g, [0.99 ** 135, -(0.99 ** 50)])


def test_slope_and_se_match_a_least_squares_fit(trap):
    rng = np.random.default_rng(1)
    x = rng.integers(0, 5, 200).astype(float)
    y = 0.01 * x + rng.normal(0, 0.05, 200)
    slope, se = trap.slope_and_se(x, y)
    coef = np.polyfit(x, y, 1)
    fit = coef[0]
    resid = y - np.polyval(coef, x)
    expected_se = np.sqrt(resid @ resid / 198 / ((x - x.mean()) ** 2).sum())
    assert slope == pytest.approx(fit) and se == pytest.approx(expected_se)
    assert all(np.isnan(trap.slope_and_se(np.ones(10), y[:10])))  # a constant x has no slope


def test_critic_row_reads_the_value_loss_and_episode_length(trap, tmp_path):
    rows = ["update,episodes,rollout/ep_len_mean,train/value_loss"]
    rows += [f"{u},{u * 100},{25 + u / 10},{0.0004 if u > 10 else 1.0}" for u in range(1, 21)]
    (tmp_path / "progress.csv").write_text("\n".join(rows) + "\n")
    cells = [c.strip() for c in trap.critic_row(tmp_path).strip("|").split("|")]
    # second half of the updates (11-20): value loss 0.0004 -> RMS 0.02; first / last two updates' lengths
    assert cells[1:] == ["20", "2000", "0.0200", "25.15", "26.95"]
    (tmp_path / "progress.csv").write_text("\n".join(rows[:5]) + "\n")
    with pytest.raises(SystemExit, match="at least 10"):
        trap.critic_row(tmp_path)


def test_critic_row_reads_up_to_an_episode_budget(trap, tmp_path):
    rows = ["update,episodes,rollout/ep_len_mean,train/value_loss"]
    rows += [f"{u},{u * 100},25,{0.0004 if u <= 10 else 1.0}" for u in range(1, 41)]
    (tmp_path / "progress.csv").write_text("\n".join(rows) + "\n")
    cells = [c.strip() for c in trap.critic_row(tmp_path, max_episodes=2000).strip("|").split("|")]
    assert cells[1:4] == ["20", "2000", "1.0000"]  # updates 1-20 read; their second half has value loss 1


def test_noop_row_reads_the_first_and_last_tenth(trap, tmp_path):
    rows = ["update,episodes,rollout/noop_fraction"]
    rows += [f"{u},{u * 100},{0.01 if u <= 2 else (0.2 if u > 18 else 0.1)}" for u in range(1, 21)]
    (tmp_path / "progress.csv").write_text("\n".join(rows) + "\n")
    cells = [c.strip() for c in trap.noop_row(tmp_path).strip("|").split("|")]
    assert cells[1:] == ["0.0100", "0.2000"]
