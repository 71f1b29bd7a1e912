"""``cg-agent ablation``: runs placed in the paper's ablation cells, exact per-cell statistics, the trend rule,
labelled settings, unfinished runs left out, clear errors. The run directories are written by hand (config as
a real run resolves it, a made-up evaluation history), so every number in the table is known in advance."""

from __future__ import annotations

import copy
import csv
import json
from pathlib import Path

import numpy as np
import pytest

from cg_agent.ablation import (
    AblationError,
    Budget,
    ablation,
    build_tables,
    find_runs,
    table_rows,
    trend,
    within_cap,
)
from cg_agent.cli import main
from cg_agent.env_specs import cg_spec
from cg_agent.methods import get_method
from cg_agent.run_dir import EVAL_COLUMNS
from cg_agent.stats import iqm_ci, probability_of_improvement_ci

T15 = {"cg.t_deg": 15, "ppo.n_steps": 21, "ppo.batch_size": 1344}
"""The t_deg=15 cell as the embedded rule has it (one 21-decision episode per env per update, 2 minibatches)."""


def _default(env: str = "hct") -> dict:
    m = get_method("cg_marl")
    return m.config_from_dict(m.config_data(env, None, [])).to_dict()


def make_run(path: Path, seed: int, success: list[float], ret: float = 0.5, env: str = "hct",
             sets: dict | None = None, finished: bool = True, interrupted: bool = False,
             minutes_apart: float = 1.0) -> Path:
    """A run directory: the default config with ``sets`` (``{"cg.t_deg": 15}``) and an evaluation history
    of ``success`` at 1,000 episodes and ``minutes_apart`` minutes of training apart (return ``ret`` at the
    last one)."""
    config = copy.deepcopy(_default(env))
    config["seed"] = seed
    for key, value in (sets or {}).items():
        section, name = key.split(".")
        config[section][name] = value
    path.mkdir(parents=True)
    (path / "config.json").write_text(json.dumps(config))
    with (path / "eval.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=EVAL_COLUMNS)
        w.writeheader()
        for i, s in enumerate(success):
            w.writerow({"update": i, "episodes": 1000 * i, "env_steps": 150_000 * i,
                        "wall_seconds": 60.0 * minutes_apart * i, "eval/success_rate": s,
                        "eval/return": ret if i == len(success) - 1 else 0.0, "eval/ep_length": 150})
    if finished:
        summary = {"env": env, "method": "cg_marl", "seed": seed, "updates": len(success), "episodes":
                   1000 * (len(success) - 1), "env_steps": 1, "wall_seconds": 60.0 * minutes_apart * (len(success) - 1)}
        if interrupted:
            summary["interrupted"] = "SIGINT"
        (path / "summary.json").write_text(json.dumps(summary))
    return path


def k_cell(root: Path, k: int, seed: int, final: float, **kw) -> Path:
    return make_run(root / f"cg.n_clusters={k}__cg.t_deg=25" / f"seed{seed}", seed, [0.0, final],
                    sets={"cg.n_clusters": k, "cg.t_deg": 25}, **kw)


def test_runs_land_in_their_cells_with_exact_statistics(tmp_path):
    for seed, final in enumerate([0.9, 1.0, 0.8]):
        k_cell(tmp_path, 6, seed, final, ret=1.0 + seed)
    for seed, final in enumerate([0.0, 0.1, 0.0]):
        k_cell(tmp_path, 3, seed, final)
    env, tables = build_tables(find_runs([tmp_path]))
    assert env == "hct"
    assert [t.ablation.key for t in tables] == ["cg.n_clusters", "cg.t_deg"]  # K=6, T=25 is in both
    k_rows = {r["value"]: r for r in table_rows(tables[0])}
    assert sorted(k_rows) == [3, 4, 6, 8, 10]  # every paper value, run or not
    six = k_rows[6]
    assert six["seeds"] == 3 and six["seed_list"] == [0, 1, 2]
    assert six["success"] == pytest.approx(0.9) and six["success_sd"] == pytest.approx(0.1)
    assert six["return"] == pytest.approx(2.0) and six["return_sd"] == pytest.approx(1.0)
    assert six["success_iqm_ci"] == pytest.approx(list(iqm_ci([0.9, 1.0, 0.8])[1:]))
    assert six["success_poi"] is None and six["paper_success"] == pytest.approx(0.9658)
    three = k_rows[3]
    assert three["success_poi"] == pytest.approx(list(probability_of_improvement_ci([0.0, 0.1, 0.0],
                                                                                   [0.9, 1.0, 0.8])))
    assert three["success_poi"][0] == 0.0
    assert three["trend"] == "agrees"  # the paper's K=3 (0%) is below its K=6 too
    assert k_rows[4]["seeds"] == 0 and k_rows[4]["success"] is None
    t_rows = {r["value"]: r for r in table_rows(tables[1])}
    assert t_rows[25]["seeds"] == 3 and t_rows[5]["seeds"] == 0


def test_trend_rule():
    assert trend(0.9, 0.5, [0.9, 0.7, 1.0]) == "agrees"
    assert trend(0.9, 0.5, [0.1, 0.0, 0.3]) == "differs"
    assert trend(0.1, 0.5, [0.1, 0.0, 0.3]) == "agrees"
    assert trend(0.9, 0.5, [0.6, 0.2, 0.9]) == "undecided"
    assert trend(None, 0.5, [0.9, 0.7, 1.0]) == "-"
    assert trend(0.9, 0.5, None) == "-"
    assert trend(0.9, 0.5, [1.0, 1.0, 1.0], seeds=1) == "too few seeds"  # one seed: a degenerate interval
    assert trend(0.9, 0.5, [1.0, 1.0, 1.0], main_seeds=2) == "too few seeds"


def test_additions_get_their_own_labelled_table(tmp_path):
    k_cell(tmp_path, 6, 0, 0.5)
    make_run(tmp_path / "lr" / "seed0", 0, [0.0, 0.9], sets={**T15, "ppo.lr_final": 5e-5})
    _, tables = build_tables(find_runs([tmp_path]))
    settings = [(t.ablation.key, t.setting) for t in tables]
    assert ("cg.t_deg", "default") in settings
    assert ("cg.t_deg", "ppo.lr_final=5e-05") in settings
    added = next(t for t in tables if t.setting != "default")
    assert list(added.cells) == [15]  # never pooled with the paper's setting's cells


def test_unfinished_and_interrupted_runs_are_left_out_and_counted(tmp_path):
    k_cell(tmp_path, 6, 0, 0.5)
    (tmp_path / "baseline").mkdir()  # another method's run beside them is not an ablation run: ignored
    (tmp_path / "baseline" / "config.json").write_text(json.dumps({"env": "hct", "method": "mappo"}))
    k_cell(tmp_path, 6, 1, 1.0, finished=False)
    k_cell(tmp_path, 6, 2, 1.0, interrupted=True)
    _, tables = build_tables(find_runs([tmp_path]))
    six = {r["value"]: r for r in table_rows(tables[0])}[6]
    assert six["seeds"] == 1 and six["unfinished"] == 2 and six["success"] == 0.5


def test_cli_writes_the_table_json_and_curves(tmp_path, capsys):
    for seed, final in enumerate([0.5, 0.6, 0.5]):
        k_cell(tmp_path / "sweep", 6, seed, final)
        make_run(tmp_path / "sweep" / "t15" / f"seed{seed}", seed, [0.0, 1.0], sets=T15)
    out = tmp_path / "out"
    assert main(["ablation", str(tmp_path / "sweep"), "--out", str(out)]) == 0
    text = (out / "ablation.md").read_text()
    assert "| 15 | 99.7% | 3 | 100.0% +- 0.0% |" in text
    assert "| 3 | 0.0% | 0 | not run |" in text
    assert "Per-seed final values" in text and "s0 50.0%" in text
    records = json.loads((out / "ablation.json").read_text())
    assert [r["ablation"] for r in records] == ["cg.n_clusters", "cg.t_deg"]
    t15 = next(r for r in records[1]["rows"] if r["value"] == 15)
    assert t15["success_poi"] == [1.0, 1.0, 1.0]  # every t_deg=15 seed beats every t_deg=25 seed
    assert t15["trend"] == "agrees"  # the paper's 99.7% is above its 96.6% too
    assert (out / "ablation_curves.png").stat().st_size > 1000
    assert "wrote" in capsys.readouterr().out


@pytest.mark.parametrize("case, message", [
    ("empty", "no run directory"),
    ("aii", "no ablation on 'aii'"),
    ("mixed_envs", "several envs"),
    ("protocols", "different numbers of episodes"),
    ("other_cells", "no hct run belongs to an ablation"),
    ("baseline_only", "none of the 1 runs is a cg_marl run"),
])
def test_clear_errors(tmp_path, case, message):
    if case == "aii":
        make_run(tmp_path / "a", 0, [0.0], env="aii")
    elif case == "mixed_envs":
        make_run(tmp_path / "a", 0, [0.0], env="aii")
        make_run(tmp_path / "h", 0, [0.0])
    elif case == "protocols":
        make_run(tmp_path / "h0", 0, [0.0])
        run = make_run(tmp_path / "h1", 1, [0.0])
        config = json.loads((run / "config.json").read_text())
        config["eval_episodes"] += 1
        (run / "config.json").write_text(json.dumps(config))
    elif case == "baseline_only":
        (tmp_path / "m").mkdir()
        (tmp_path / "m" / "config.json").write_text(json.dumps({"env": "hct", "method": "mappo"}))
    elif case == "other_cells":
        make_run(tmp_path / "h", 0, [0.0], sets={"cg.n_clusters": 4, "cg.t_deg": 10})
    with pytest.raises(AblationError, match=message):
        ablation([tmp_path], tmp_path / "out")
    assert not (tmp_path / "out").exists()  # nothing written on bad input


def test_cli_bad_path_exits_2(tmp_path, capsys):
    assert main(["ablation", str(tmp_path / "missing"), "--out", str(tmp_path / "o")]) == 2
    assert "is not a directory" in capsys.readouterr().err


def test_paper_figures_on_the_env_spec():
    ks, ts = cg_spec("hct").ablations
    assert dict(ks.paper_success)[6] == dict(ts.paper_success)[25]  # one cell in both ablations
    assert ks.fixed == {"cg.t_deg": 25} and ts.fixed == {"cg.n_clusters": 6}
    assert np.all(np.diff([ks.paper_success[k] for k in sorted(ks.paper_success)]) >= 0)
    assert cg_spec("aii").ablations == ()


def test_a_budget_reads_every_run_at_the_same_point(tmp_path):
    # evaluations at 0, 1000, 2000, 3000 episodes (0, 1, 2, 3 minutes)
    for seed in range(3):
        make_run(tmp_path / "long" / f"seed{seed}", seed, [0.0, 0.2, 0.4, 1.0], sets=T15)
    make_run(tmp_path / "short" / "seed3", 3, [0.0, 0.9], sets=T15)  # ends at 1000 episodes
    # read at the first evaluation at or past the budget, where a run given that budget ends; a run that
    # ended before the budget is left out
    for budget, expected, left_out in ((Budget(episodes=2500), 1.0, 1), (Budget(minutes=1.5), 0.4, 1),
                                       (Budget(episodes=1000), (0.2 * 3 + 0.9) / 4, 0), (Budget(), (3 + 0.9) / 4, 0),
                                       (Budget(episodes=2000), 0.4, 1), (Budget(episodes=3001), None, 4),
                                       (Budget(episodes=2500, minutes=1.5), 0.4, 1)):  # whichever comes first
        _, tables = build_tables(find_runs([tmp_path]), budget)
        t15 = {r["value"]: r for r in table_rows(tables[0])}[15]
        assert t15["success"] == (None if expected is None else pytest.approx(expected))
        assert t15["unfinished"] == left_out
    _, tables = build_tables(find_runs([tmp_path]), Budget(minutes=1.5))
    t15 = {r["value"]: r for r in table_rows(tables[0])}[15]
    assert t15["episodes"] == 2000 and t15["minutes"] == 2.0  # where the runs were read
    _, tables = build_tables(find_runs([tmp_path]), Budget())  # at the ends: 3, 3, 3 and 1 minutes
    t15 = {r["value"]: r for r in table_rows(tables[0])}[15]
    assert (t15["minutes"], t15["minutes_max"]) == (2.5, 3.0)
    with pytest.raises(AblationError, match="--at-minutes must be > 0"):
        Budget(minutes=0)


def test_a_cap_gives_the_largest_budget_within_it_and_the_cells_read_past_it(tmp_path):
    # evaluations 1,000 episodes apart: three runs at 1 minute apart, one slow run at 2 minutes apart
    for seed in range(3):
        make_run(tmp_path / "t15" / f"seed{seed}", seed, [0.0, 0.2, 0.4, 1.0], sets=T15)
    slow = make_run(tmp_path / "t15" / "seed3", 3, [0.0, 0.3, 0.5, 0.9], sets=T15, minutes_apart=2.0)
    cap = within_cap(find_runs([tmp_path]), 3.0)
    assert (cap.minutes, cap.episodes, cap.run) == (3.0, 1000, slow)  # its last evaluation within 3 min: 1,000
    assert within_cap(find_runs([tmp_path]), 0.5).episodes == 0  # no slow-run evaluation past the start
    with pytest.raises(AblationError, match="--cap-minutes must be > 0"):
        within_cap(find_runs([tmp_path]), 0.0)
    # at the ends the slow run is read at 6 min, past the cap; at the cap's budget every run is within it
    assert main(["ablation", str(tmp_path), "--out", str(tmp_path / "o"), "--cap-minutes", "3"]) == 0
    text = (tmp_path / "o" / "ablation.md").read_text()
    assert ("Cap: 3 minutes of training per trial. The largest episode budget that every run reaches within it: "
            "1,000 episodes (set by t15/seed3). Read past the cap: t_deg=15 (6.0 min).") in text
    assert main(["ablation", str(tmp_path), "--out", str(tmp_path / "o"), "--cap-minutes", "3",
                 "--at-episodes", "1000"]) == 0
    assert "Every run is read within the cap." in (tmp_path / "o" / "ablation.md").read_text()
    record = json.loads((tmp_path / "o" / "ablation.json").read_text())[0]
    assert record["cap"] == {"minutes": 3.0, "episodes_within": 1000}
    assert {r["value"]: r["minutes_max"] for r in record["rows"] if r["seeds"]}[15] == 2.0
    assert main(["ablation", str(tmp_path), "--out", str(tmp_path / "o"), "--cap-minutes", "-1"]) == 2


def test_cli_budget_is_written_down(tmp_path):
    make_run(tmp_path / "r" / "seed0", 0, [0.0, 0.5, 1.0], sets=T15)
    assert main(["ablation", str(tmp_path / "r"), "--out", str(tmp_path / "o"), "--at-episodes", "1000"]) == 0
    assert "Every run read at 1,000 training episodes." in (tmp_path / "o" / "ablation.md").read_text()
    assert json.loads((tmp_path / "o" / "ablation.json").read_text())[0]["read"] == "at 1,000 training episodes"
    assert main(["ablation", str(tmp_path / "r"), "--out", str(tmp_path / "o"), "--at-episodes", "-1"]) == 2


def test_the_rollout_follows_t_deg_without_making_a_new_setting(tmp_path):
    # hct_t15's rollout (21 decisions = one episode, 2 minibatches) is the embedded rule: the default setting
    make_run(tmp_path / "t15" / "seed0", 0, [0.0, 0.9], sets=T15)
    # a bare t_deg grid keeps t_deg=25's 17 decisions: not one episode per update, so labelled
    make_run(tmp_path / "bare" / "seed0", 0, [0.0, 0.5], sets={"cg.t_deg": 15})
    # one episode per update but 4 minibatches: labelled too
    make_run(tmp_path / "mb" / "seed0", 0, [0.0, 0.5], sets={"cg.t_deg": 15, "ppo.n_steps": 21, "ppo.batch_size": 672})
    _, tables = build_tables(find_runs([tmp_path]))
    settings = {t.setting: list(t.cells) for t in tables if t.ablation.key == "cg.t_deg"}
    assert settings["default"] == [15]
    assert settings["rollout not the embedded rule (ppo.n_steps=17, ppo.batch_size=1088)"] == [15]
    assert settings["ppo.batch_size=672, ppo.n_steps=21, rollout not the embedded rule (ppo.n_steps=21, "
                    "ppo.batch_size=672)"] == [15]


@pytest.mark.parametrize("name, budget, other", [
    ("hct_ablation.toml", (100_000, None), []),  # the paper's setting: nothing but the cell and its rollout
    ("hct_ablation_explicit.toml", (None, 45), ['policy.noop="explicit"']),
])
def test_the_example_sweep_files_are_the_paper_ablation_with_full_episode_rollouts(name, budget, other):
    from cg_agent.ablation import follows_rollout_rule
    from cg_agent.cg_core import CGConfig, CGCore
    from cg_agent.run_setting import setting_diff
    from cg_agent.sweep_grid import expand, spec_from_args

    spec = spec_from_args(None, [], None, None, None, None, [], file=str(Path(__file__).parents[1] / "examples" /
                                                                     name))
    trials = expand(spec)
    assert (spec.episodes, spec.minutes) == budget and spec.seeds == [0, 1, 2]
    cells = {(t.config["cg"]["n_clusters"], t.config["cg"]["t_deg"]) for t in trials}
    ks, ts = cg_spec("hct").ablations
    assert cells == {(k, 25) for k in ks.paper_success} | {(6, t) for t in ts.paper_success}
    assert len(trials) == 3 * len(cells)
    default = _default()
    for t in trials:
        assert t.error is None
        core = CGCore(CGConfig.from_dict({"env": "hct", **t.config["cg"]}), n_envs=1)
        assert t.config["ppo"]["n_steps"] == core.decisions_per_episode()
        assert follows_rollout_rule(t.config, default)
        cell = ("cg.n_clusters", "cg.t_deg", "ppo.n_steps", "ppo.batch_size")
        assert [d for d in setting_diff(t.config, default) if not d.startswith(cell)] == other


def test_a_trial_read_at_its_own_budget_is_read_at_its_end(tmp_path):
    """A 3-minute trial ends with the update that crossed 180 s (here 180.4 s) and evaluates then: read at
    ``--at-minutes 3`` it gives that final evaluation, as read at its end; a 4-minute run read at 3 minutes
    gives its evaluation at 3 minutes."""
    trial = make_run(tmp_path / "trial" / "seed0", 0, [0.0, 0.2, 0.4, 0.7], sets=T15)
    rows = list(csv.DictReader((trial / "eval.csv").open()))
    rows[-1]["wall_seconds"] = "180.4"
    with (trial / "eval.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=EVAL_COLUMNS)
        w.writeheader()
        w.writerows(rows)
    make_run(tmp_path / "long" / "seed1", 1, [0.0, 0.2, 0.4, 0.9, 1.0], sets=T15)
    for budget, expected in ((Budget(minutes=3), (0.7 + 0.9) / 2), (Budget(), (0.7 + 1.0) / 2)):
        _, tables = build_tables(find_runs([tmp_path]), budget)
        assert {r["value"]: r for r in table_rows(tables[0])}[15]["success"] == pytest.approx(expected)
