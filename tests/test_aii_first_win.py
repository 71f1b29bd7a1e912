"""benchmarks/aii_first_win.py: the exact binomial interval and the table row it prints."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cg_agent.cg_core import CGConfig, CGCore
from tests.helpers import benchmark_module


@pytest.fixture(scope="module")
def first_win():
    """benchmarks/aii_first_win.py as a module."""
    return benchmark_module("aii_first_win")


def test_binomial_tail_by_hand(first_win):
    assert first_win.binomial_tail(0, 10, 0.1) == pytest.approx(0.9 ** 10)
    assert first_win.binomial_tail(1, 10, 0.1) == pytest.approx(0.9 ** 10 + 10 * 0.1 * 0.9 ** 9)
    assert first_win.binomial_tail(10, 10, 0.3) == pytest.approx(1.0)
    assert first_win.binomial_tail(2, 1_000_000, 1e-6) == pytest.approx(math.exp(-1) * (1 + 1 + 0.5), rel=1e-5)


def test_clopper_pearson_closed_forms_and_a_table_value(first_win):
    n = 20_000
    low, high = first_win.clopper_pearson(0, n)
    assert low == 0.0 and high == pytest.approx(1 - 0.025 ** (1 / n), rel=1e-6)
    low, high = first_win.clopper_pearson(n, n)
    assert high == 1.0 and low == pytest.approx(0.025 ** (1 / n), rel=1e-6)
    # k = 1 of 10: the textbook exact interval [0.0025, 0.4450]
    low, high = first_win.clopper_pearson(1, 10)
    assert (round(low, 4), round(high, 4)) == (0.0025, 0.4450)
    # symmetric in successes and failures
    a, b = first_win.clopper_pearson(3, 40), first_win.clopper_pearson(37, 40)
    assert a[0] == pytest.approx(1 - b[1], abs=1e-9) and a[1] == pytest.approx(1 - b[0], abs=1e-9)
    with pytest.raises(ValueError, match="0 <= k <= n"):
        first_win.clopper_pearson(5, 4)


def test_row_reports_rate_wait_and_the_window(first_win):
    cells = [c.strip() for c in first_win.row("x", 2, 20_000).strip("|").split("|")]
    assert cells[:4] == ["x", "20,000", "2", "1.00e-04"]
    assert cells[5] == "10,000" and cells[6] == f"{1 - (1 - 1e-4) ** 100_000:.0%}"
    assert first_win.row("none", 0, 20_000).split("|")[6].strip().startswith("> ")


def test_the_script_runs_end_to_end(first_win, tmp_path, monkeypatch, capsys):
    out = tmp_path / "first_win.md"
    monkeypatch.setattr("sys.argv", ["aii_first_win.py", "--episodes", "6", "--chunk", "4", "--out", str(out)])
    first_win.main()
    text = out.read_text()
    assert "--episodes 6 --chunk 4" in text
    assert "--graph-seed 0" in text and "graph seed 0" in text
    rows = [line for line in text.splitlines() if line.startswith("| uniform")]
    assert len(rows) == 4 and all("| 6 |" in r for r in rows)


def test_uniform_self_move_takes_valid_sources_uniformly_and_any_destination(first_win):
    """The untrained self-move controller: the source uniform over the valid ones, the destination uniform over
    all ``S`` (itself included, the no-op), so each half does nothing with probability ``1 / S``."""
    core = CGCore(CGConfig(env="aii"), 4000)
    core.reset(seed=5)
    valid_ac, valid_cd = core.graph.valid_sources()
    rows = np.arange(core.n_envs)
    mu = first_win.uniform_self_move_mu(core, np.random.default_rng(0))
    for (src, dst, valid, n) in ((mu[:, 0], mu[:, 1], valid_ac, core.n_clusters),
                                 (mu[:, 2], mu[:, 3], valid_cd, core.n_targets)):
        assert valid[rows, src].all()
        assert np.bincount(dst, minlength=n).min() > 0 and dst.max() < n
        assert abs((src == dst).mean() - 1 / n) < 0.02  # 4,000 draws: sd of the share <= 0.006
        first = valid.argmax(1)  # every valid source is drawn, each about equally often in each slot
        assert (src == first).mean() == pytest.approx((1 / valid.sum(1)).mean(), abs=0.03)
    core.graph.set_init(np.zeros(core.n_agents, dtype=np.int64), np.zeros(core.n_clusters, dtype=np.int64))
    core.graph.reset()
    _, valid_cd = core.graph.valid_sources()
    assert valid_cd[:, 0].all() and valid_cd[:, 1:].sum() == 0  # every cluster on target 0
    mu = first_win.uniform_self_move_mu(core, np.random.default_rng(1))
    assert (mu[:, 2] == 0).all()  # the only valid target source
