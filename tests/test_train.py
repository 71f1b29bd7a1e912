"""Training runs: the CLI end to end, checkpoints, resume, and clear errors on bad input."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from cg_agent.train import load_run_model, train
from cg_agent.train_config import load_config
from tests.helpers import cli, rows

TINY = ["n_envs=4", "eval_episodes=4", "eval_every=1", "checkpoint_every=1", "ppo.n_steps=8", "ppo.batch_size=16",
        "ppo.n_epochs=1", "policy.width=16"]


def tiny_config(env: str = "aii", episodes: int = 8, **top):
    return load_config(env, None, TINY, seed=0, episodes=episodes, **top)


@pytest.fixture(scope="module")
def aii_run(tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("runs") / "aii"
    overrides = [arg for s in TINY for arg in ("--set", s)]
    cli("train", "--env", "aii", "--episodes", "8", "--run-dir", str(run), "--no-progress", *overrides)
    return run


def test_cli_train_writes_the_run_directory(aii_run):
    for name in ("config.json", "progress.csv", "eval.csv", "summary.json"):
        assert (aii_run / name).is_file(), name
    assert any((aii_run / "tb").iterdir())
    summary = json.loads((aii_run / "summary.json").read_text())
    assert summary["episodes"] >= 8 and summary["env_steps"] > 0 and summary["final_eval_success_rate"] is not None
    progress = rows(aii_run / "progress.csv")
    assert [int(r["update"]) for r in progress] == list(range(1, len(progress) + 1))
    assert all(r["eval/success_rate"] != "" for r in progress)  # eval_every=1
    assert 0.0 <= float(progress[-1]["rollout/noop_fraction"]) <= 1.0
    cfg = json.loads((aii_run / "config.json").read_text())
    assert cfg["ppo"]["n_steps"] == 8 and cfg["n_envs"] == 4


def test_cli_evaluate_render_dashboard(aii_run, tmp_path):
    out = json.loads(cli("evaluate", str(aii_run), "--episodes", "3").stdout.splitlines()[0])
    assert out["episodes"] == 3 and 0.0 <= out["success_rate"] <= 1.0
    gif, png = tmp_path / "ep.gif", tmp_path / "dash.png"
    cli("render", str(aii_run), "--gif", str(gif))
    cli("dashboard", str(aii_run), "--png", str(png))
    assert gif.stat().st_size > 1000 and png.stat().st_size > 1000


def test_save_load_identical_predictions_and_graph_init(aii_run):
    cfg, model, graph_init = load_run_model(aii_run, "latest")
    cfg2, model2, graph_init2 = load_run_model(aii_run, "latest")
    from cg_agent.cg_core import CGCore

    core = CGCore(cfg.cg_config(), 6)
    core.graph.set_init(*graph_init)
    core.reset(seed=3)
    obs = core.observe()
    a1, _ = model.predict(obs, deterministic=True)
    a2, _ = model2.predict(obs, deterministic=True)
    np.testing.assert_array_equal(a1, a2)
    # the graph init in the checkpoint is the run's max-entropy init for its graph seed
    fresh = CGCore(cfg.cg_config(), 1)
    np.testing.assert_array_equal(graph_init[0], fresh.graph.init_cluster_of)
    np.testing.assert_array_equal(graph_init[1], fresh.graph.init_target_of)


def test_resume_continues_counters_and_history(tmp_path):
    run = tmp_path / "run"
    first = train(tiny_config(episodes=8), run, progress=False)
    progress = rows(run / "progress.csv")
    # simulate a crash after the last checkpoint: the killed run had logged one more row
    with (run / "progress.csv").open("a", newline="") as f:
        csv.DictWriter(f, fieldnames=list(progress[0])).writerow({**progress[-1], "update": first["updates"] + 1})
    second = train(None, run, resume=True, episodes=16, progress=False)
    assert second["updates"] > first["updates"] and second["episodes"] >= 16
    resumed = rows(run / "progress.csv")
    updates = [int(r["update"]) for r in resumed]
    assert updates == list(range(1, second["updates"] + 1))  # none duplicated, none lost
    before, after = resumed[first["updates"] - 1], resumed[first["updates"]]
    assert int(after["decisions"]) == int(before["decisions"]) + 4 * 8  # one more rollout of n_envs x n_steps
    assert int(after["episodes"]) >= int(before["episodes"])
    assert float(after["wall_seconds"]) > float(before["wall_seconds"])
    evals = rows(run / "eval.csv")
    assert [int(r["update"]) for r in evals] == updates
    state = json.loads((run / "checkpoints" / "latest" / "state.json").read_text())
    assert len(state["eval_history"]) == second["updates"]
    _, model, _ = load_run_model(run, "latest")
    assert model.num_timesteps >= second["decisions"]  # SB3's counter also holds the discarded in-flight steps


def test_the_summary_names_the_machine_of_each_part_of_a_run(tmp_path, monkeypatch):
    """A fresh run notes its machine; a resume on the same machine adds nothing; one on another machine adds a
    segment beginning at the update it resumed from (the minutes of each part are that machine's)."""
    import cg_agent.loop_machine as lm

    run = tmp_path / "run"
    first = train(tiny_config(episodes=8), run, progress=False)
    here = first["machines"]
    assert len(here) == 1 and here[0]["from_update"] == 0 and here[0]["from_wall_seconds"] == 0.0
    assert set(lm.MACHINE_KEYS) <= set(here[0]) and here[0]["usable_cores"] >= 1
    assert here[0]["torch_threads"] == json.loads((run / "config.json").read_text())["torch_threads"]
    second = train(None, run, resume=True, episodes=12, progress=False)
    assert second["machines"] == here
    real = lm.machine_info
    monkeypatch.setattr(lm, "machine_info", lambda: {**real(), "cpu": "another CPU", "logical_cores": 64})
    third = train(None, run, resume=True, episodes=16, progress=False)
    assert [m["cpu"] for m in third["machines"]] == [here[0]["cpu"], "another CPU"]
    assert third["machines"][1]["from_update"] == second["updates"]
    assert third["machines"][1]["from_wall_seconds"] == round(second["wall_seconds"], 1)
    assert json.loads((run / "summary.json").read_text())["machines"] == third["machines"]


def test_a_state_from_before_the_machine_record_starts_its_list_at_the_resume():
    from cg_agent.loop_machine import MACHINE_KEYS, note_machine

    info = {k: "x" for k in MACHINE_KEYS} | {"load_1min": 0.5}
    state = {"update": 7, "wall_seconds": 12.34}
    note_machine(state, info)
    note_machine(state, {**info, "load_1min": 1.9})  # the load is not the machine: no new segment
    assert state["machines"] == [{"from_update": 7, "from_wall_seconds": 12.3, **info}]


def test_resume_is_deterministic(tmp_path):
    """Two runs killed and resumed at the same point produce the same weights."""
    import torch

    weights = []
    for name in ("a", "b"):
        run = tmp_path / name
        train(tiny_config(episodes=8), run, progress=False)
        train(None, run, resume=True, episodes=12, progress=False)
        _, model, _ = load_run_model(run, "latest")
        weights.append(torch.cat([p.detach().flatten() for p in model.policy.parameters()]))
    assert torch.equal(weights[0], weights[1])


@pytest.mark.parametrize(
    "args, message",
    [
        (["train", "--env", "sc2", "--episodes", "4"], "invalid choice"),
        (["train", "--env", "aii", "--episodes", "0"], "episodes"),
        (["train", "--env", "aii", "--minutes", "-1"], "minutes"),
        (["train", "--env", "aii", "--episodes", "4", "--set", "ppo.n_epoch=3"], "ppo.n_epoch"),
        (["train", "--env", "aii", "--episodes", "4", "--set", "bogus=1"], "bogus"),
        (["train", "--env", "aii", "--episodes", "4", "--set", "cg.t_deg=0"], "t_deg"),
        (["train", "--env", "aii", "--episodes", "4", "--config", "/nonexistent.toml"], "nonexistent"),
        (["evaluate", "/nonexistent/run"], "does not exist"),
    ],
)
def test_bad_input_exits_2_with_one_line(args, message, tmp_path):
    proc = cli(*args, "--run-dir", str(tmp_path / "r"), check=False) if args[0] == "train" else cli(*args, check=False)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr
    if args[0] == "train" and "invalid choice" not in message:
        assert len(proc.stderr.strip().splitlines()) == 1
        assert not (tmp_path / "r" / "checkpoints").exists()


def test_existing_run_is_not_overwritten_and_corruption_is_reported(aii_run, tmp_path):
    before = (aii_run / "summary.json").read_text()
    proc = cli("train", "--env", "aii", "--episodes", "4", "--run-dir", str(aii_run), check=False)
    assert proc.returncode == 2 and "already exists" in proc.stderr
    assert (aii_run / "summary.json").read_text() == before
    # a checkpoint from the other env
    proc = cli("train", "--env", "hct", "--episodes", "4", "--run-dir", str(aii_run), "--resume", check=False)
    assert proc.returncode == 2 and "aii" in proc.stderr
    # a corrupted run directory
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "config.json").write_text("{not json")
    proc = cli("evaluate", str(broken), check=False)
    assert proc.returncode == 2 and "corrupted" in proc.stderr
    missing = tmp_path / "missing_ckpt"
    missing.mkdir()
    (missing / "config.json").write_text((aii_run / "config.json").read_text())
    proc = cli("evaluate", str(missing), check=False)
    assert proc.returncode == 2 and "checkpoint" in proc.stderr
