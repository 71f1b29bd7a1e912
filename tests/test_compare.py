"""``cg-agent compare`` on synthetic run directories with known numbers."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from cg_agent.compare import CompareError, compare, group_runs, markdown_table, table_rows
from cg_agent.methods import get_method
from cg_agent.run_dir import EVAL_COLUMNS


def fake_run(root: Path, env: str, method: str, seed: int, finals: float, steps: int = 1000,
             overrides: tuple[str, ...] = (), name: str = "") -> Path:
    """A finished run with known final numbers; its ``config.json`` is the method's default on ``env`` with
    ``overrides`` (``--set`` items)."""
    run = root / (name or f"{env}_{method}_{seed}")
    run.mkdir()
    m = get_method(method)
    config = m.config_from_dict(m.config_data(env, None, list(overrides), seed=seed)).to_dict()
    (run / "config.json").write_text(json.dumps(config))
    summary = {"env": env, "method": method, "seed": seed, "episodes": 10 * steps, "env_steps": steps,
               "wall_seconds": 60.0 * (seed + 1)}
    (run / "summary.json").write_text(json.dumps(summary))
    with (run / "eval.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=EVAL_COLUMNS)
        w.writeheader()
        w.writerow({"update": 1, "episodes": 5, "env_steps": steps // 2, "wall_seconds": 30.0,
                    "eval/success_rate": 0.0, "eval/return": -1.0, "eval/ep_length": 50})
        w.writerow({"update": 2, "episodes": 10, "env_steps": steps, "wall_seconds": 60.0,
                    "eval/success_rate": finals, "eval/return": 2 * finals - 1, "eval/ep_length": 140})
    return run


def test_table_iqm_cis_and_per_seed_values_by_hand(tmp_path):
    runs = [fake_run(tmp_path, "aii", "cg_marl", s, v) for s, v in enumerate([0.9, 0.8, 1.0])]
    runs.append(fake_run(tmp_path, "aii", "ippo", 0, 0.1))
    rows = compare(runs, tmp_path / "out")
    cg = next(r for r in rows if r["method"] == "cg_marl")
    assert cg["success"] == pytest.approx(0.9) and cg["success_sd"] == pytest.approx(0.1)
    assert cg["success_iqm"] == pytest.approx(0.9)  # 3 seeds: nothing trimmed
    lo, hi = cg["success_iqm_ci"]
    assert 0.8 <= lo < 0.9 < hi <= 1.0
    assert cg["success_per_seed"] == {0: 0.9, 1: 0.8, 2: 1.0}
    assert cg["minutes"] == pytest.approx(2.0)  # 1, 2, 3 minutes
    assert cg["success_poi"] is None  # the reference itself
    ippo = next(r for r in rows if r["method"] == "ippo")
    assert ippo["seeds"] == 1 and ippo["success_sd"] is None and ippo["success_iqm_ci"] == [0.1, 0.1]
    assert ippo["success_poi"] == [1.0, 1.0, 1.0]  # every cg_marl seed beats ippo's one seed
    text = (tmp_path / "out" / "comparison.md").read_text()
    assert f"| aii | cg_marl | default | 3 | 90.0% [{lo:.1%}, {hi:.1%}] | 90.0% +- 10.0% |  |" in text
    assert "| aii | ippo | default | 1 | 10.0% [10.0%, 10.0%] | 10.0% | 1.00 [1.00, 1.00] |" in text
    assert "| aii | cg_marl | default | s0 90.0%, s1 80.0%, s2 100.0% | s0 0.800, s1 0.600, s2 1.000 |" in text
    assert json.loads((tmp_path / "out" / "stats.json").read_text())[0]["success_iqm"] == pytest.approx(0.9)
    data = json.loads((tmp_path / "out" / "marl_eval.json").read_text())
    run0 = data["aii"]["aii"]["cg_marl"]["run_0"]
    assert run0["step_1"] == {"step_count": 1000, "elapsed_time": 60.0, "win_rate": [0.9], "return": [0.8]}
    assert run0["absolute_metrics"]["win_rate"] == [0.9]
    assert (tmp_path / "out" / "curves.png").stat().st_size > 1000


def test_additions_are_separate_labelled_rows_and_the_reference_is_the_default_setting(tmp_path):
    paper = [fake_run(tmp_path, "aii", "cg_marl", s, 0.2) for s in (0, 1)]
    bonus = [fake_run(tmp_path, "aii", "cg_marl", s, 1.0, name=f"bonus{s}",
                      overrides=("cg.env_kwargs.reward_mode=intercept_bonus", "cg.n_clusters=5")) for s in (0, 1)]
    ippo = fake_run(tmp_path, "aii", "ippo", 0, 0.1)
    no_config = fake_run(tmp_path, "aii", "ippo", 1, 0.0)
    (no_config / "config.json").unlink()
    rows = compare([*paper, *bonus, ippo, no_config], tmp_path / "out")
    by = {(r["method"], r["setting"]): r for r in rows}
    added = 'cg.env_kwargs.reward_mode="intercept_bonus", cg.n_clusters=5'
    assert set(by) == {("cg_marl", "default"), ("cg_marl", added), ("ippo", "default"),
                       ("ippo", "unknown (no readable config.json)")}
    assert by["cg_marl", "default"]["success"] == pytest.approx(0.2)  # never averaged with the bonus runs
    assert by["cg_marl", added]["success"] == pytest.approx(1.0)
    assert by["cg_marl", added]["success_poi"] == [0.0, 0.0, 0.0]  # compared with the paper's setting
    assert by["ippo", "default"]["success_poi"] == [1.0, 1.0, 1.0]
    text = (tmp_path / "out" / "comparison.md").read_text()
    assert f"| aii | cg_marl | {added} | 2 | 100.0%" in text
    data = json.loads((tmp_path / "out" / "marl_eval.json").read_text())["aii"]["aii"]
    assert set(data) == {"cg_marl", f"cg_marl [{added}]", "ippo", "ippo [unknown (no readable config.json)]"}
    # bookkeeping fields (seed, budgets, evaluation period, threads) do not make a setting
    extra = fake_run(tmp_path, "aii", "cg_marl", 2, 0.2, name="longer",
                     overrides=("minutes=7", "eval_every=3", "torch_threads=2"))
    assert group_runs([extra])[("aii", "cg_marl", "default")]
    # a run made before a field existed: the field shows as absent, not as today's default ...
    old = fake_run(tmp_path, "aii", "cg_marl", 3, 0.2, name="old")
    config = json.loads((old / "config.json").read_text())
    del config["policy"]["noop_bias"]
    (old / "config.json").write_text(json.dumps(config))
    assert list(group_runs([old])) == [("aii", "cg_marl", "policy.noop_bias=<absent>")]
    # ... unless what the code did before it is known (ADDED_FIELDS): then it is read as that value
    del config["policy"]["heads"]
    (old / "config.json").write_text(json.dumps(config))
    assert list(group_runs([old])) == [("aii", "cg_marl", 'policy.heads="independent"')]


def test_iqm_of_five_seeds_trims_the_extremes_and_per_seed_values_are_left_out(tmp_path):
    finals = [0.0, 0.5, 0.6, 0.7, 1.0]
    runs = [fake_run(tmp_path, "hct", "cg_marl", s, v) for s, v in enumerate(finals)]
    (row,) = compare(runs, tmp_path / "out")
    assert row["success_iqm"] == pytest.approx(0.6)  # drop 0.0 and 1.0: mean of 0.5, 0.6, 0.7
    assert row["success"] == pytest.approx(0.56)
    lo, hi = row["success_iqm_ci"]
    assert lo < row["success_iqm"] < hi
    assert "per seed" not in (tmp_path / "out" / "comparison.md").read_text()


@pytest.mark.parametrize("theirs, expected", [([0.1, 0.2], 1.0), ([0.5, 0.5], 0.5), ([0.8, 0.9], 0.0)])
def test_probability_of_improvement_over_the_reference(tmp_path, theirs, expected):
    ours = [fake_run(tmp_path, "aii", "cg_marl", s, 0.5 if expected == 0.5 else v)
            for s, v in enumerate([0.6, 0.7])]
    others = [fake_run(tmp_path, "aii", "mappo", s, v) for s, v in enumerate(theirs)]
    groups = group_runs(ours + others)  # the table without the (slow) curves
    rows = table_rows(groups)
    mappo = next(r for r in rows if r["method"] == "mappo")
    assert mappo["success_poi"][0] == expected
    assert f"| {expected:.2f} [" in markdown_table(rows)
    swapped = next(r for r in table_rows(groups, reference="mappo") if r["method"] == "cg_marl")
    assert swapped["success_poi"][0] == 1.0 - expected
    assert "P(mappo > method)" in markdown_table(rows, reference="mappo")


def test_missing_and_mismatched_runs(tmp_path):
    with pytest.raises(CompareError, match="not a finished run"):
        compare([tmp_path / "nothing"], tmp_path / "out")
    a = fake_run(tmp_path, "aii", "cg_marl", 0, 0.5)
    dup = tmp_path / "dup"
    dup.mkdir()
    for name in ("summary.json", "eval.csv", "config.json"):
        (dup / name).write_text((a / name).read_text())
    with pytest.raises(CompareError, match="duplicate seeds"):
        compare([a, dup], tmp_path / "out")
    proc = subprocess.run([sys.executable, "-m", "cg_agent.cli", "compare", str(tmp_path / "nothing"), "--out",
                           str(tmp_path / "o")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "not a finished run" in proc.stderr


def test_floors_join_the_table_and_mismatched_protocols_are_refused(tmp_path):
    runs = [fake_run(tmp_path, "aii", "cg_marl", s, 0.5) for s in (0, 1)]
    floor = tmp_path / "floor"
    floor.mkdir()
    (floor / "summary.json").write_text(json.dumps({"env": "aii", "method": "scripted", "seed": 0, "updates": 0,
                                                    "episodes": 0, "env_steps": 0, "wall_seconds": 0.0}))
    with (floor / "eval.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=EVAL_COLUMNS)
        w.writeheader()
        w.writerow({"update": 0, "episodes": 0, "env_steps": 0, "wall_seconds": 0.0, "eval/success_rate": 1.0,
                    "eval/return": 1.0, "eval/ep_length": 120})
    rows = compare([*runs, floor], tmp_path / "out")
    by_method = {r["method"]: r for r in rows}
    assert by_method["scripted"]["success"] == 1.0 and by_method["scripted"]["env_steps"] == 0
    assert by_method["cg_marl"]["success"] == 0.5
    assert (tmp_path / "out" / "curves.png").stat().st_size > 0
    other = fake_run(tmp_path, "aii", "ippo", 0, 0.0)
    summary = json.loads((other / "summary.json").read_text())
    (other / "summary.json").write_text(json.dumps({**summary, "eval_episodes": 50}))
    for r in runs:
        (r / "summary.json").write_text(json.dumps({**json.loads((r / "summary.json").read_text()),
                                                    "eval_episodes": 200}))
    with pytest.raises(CompareError, match="different numbers of episodes"):
        compare([*runs, other], tmp_path / "out2")
