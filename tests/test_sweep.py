"""``cg-agent sweep``: grid expansion, trial naming, what a trial directory needs, summaries, and a tiny grid
on a local Ray (skipped when the ``sweep`` extra is not installed)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from cg_agent.run_dir import EVAL_COLUMNS
from cg_agent.sweep import run_sweep, status_line, summary_markdown, trial_plan
from cg_agent.sweep_grid import SweepError, SweepSpec, cell_name, expand, parse_grid_arg, parse_seeds, spec_from_args
from tests.helpers import cli, rows

# a tiny AII: 6 hunters, 2 invaders; one update of 2 slots x 42 decisions finishes 2 or more episodes
TINY = ["n_envs=2", "eval_episodes=2", "eval_every=100", "ppo.n_steps=42", "ppo.batch_size=84", "ppo.n_epochs=1",
        "policy.width=16", "cg.env_kwargs={n_hunters=6, n_invaders=2, n_landmarks=3}"]


def tiny_spec(grid: dict, seeds=(0,), episodes: int = 2) -> SweepSpec:
    return SweepSpec(env="aii", grids=[grid], seeds=list(seeds), episodes=episodes, overrides=list(TINY))


# ---------------------------------------------------------------- the specification


def test_seeds_and_grid_arguments():
    assert parse_seeds("0-2") == [0, 1, 2]
    assert parse_seeds("0,3,5-6") == [0, 3, 5, 6]
    assert parse_seeds([1, 1, 2]) == [1, 2] and parse_seeds(4) == [4]
    for bad in ("2-1", "a", "", "-1"):
        with pytest.raises(SweepError):
            parse_seeds(bad)
    assert parse_grid_arg("cg.n_clusters=3,4,6") == ("cg.n_clusters", [3, 4, 6])
    assert parse_grid_arg("cg.cluster_action=lead_pursuit,arrive_together") == (
        "cg.cluster_action", ["lead_pursuit", "arrive_together"])
    assert parse_grid_arg("ppo.dual_clip=3.0,\"none\"") == ("ppo.dual_clip", [3.0, "none"])
    assert parse_grid_arg("cg.env_kwargs={n_hunters=6},{n_hunters=9}")[1] == [{"n_hunters": 6}, {"n_hunters": 9}]
    with pytest.raises(SweepError, match="key=v1"):
        parse_grid_arg("cg.n_clusters")


def test_expand_names_resolves_and_deduplicates_cells():
    spec = SweepSpec(env="hct", grids=[{"cg.n_clusters": [3, 6], "cg.t_deg": [25]},
                                       {"cg.t_deg": [15, 25], "cg.n_clusters": [6]}],
                     seeds=[0, 1], minutes=45.0, overrides=["ppo.n_epochs=8"])
    trials = expand(spec)
    names = [t.name for t in trials]
    assert names == ["cg.n_clusters=3__cg.t_deg=25/seed0", "cg.n_clusters=3__cg.t_deg=25/seed1",
                     "cg.n_clusters=6__cg.t_deg=25/seed0", "cg.n_clusters=6__cg.t_deg=25/seed1",
                     "cg.n_clusters=6__cg.t_deg=15/seed0", "cg.n_clusters=6__cg.t_deg=15/seed1"]
    cfg = trials[5].config
    assert cfg["env"] == "hct" and cfg["seed"] == 1 and cfg["minutes"] == 45.0 and cfg["episodes"] is None
    assert cfg["cg"]["n_clusters"] == 6 and cfg["cg"]["t_deg"] == 15 and cfg["ppo"]["n_epochs"] == 8
    assert cfg["checkpoint_every"] == 1 and cfg["torch_threads"] == 1  # at most one update lost; one thread
    assert cell_name({}) == "base" and cell_name({"b": 1, "a": "x y"}) == "a=x-y__b=1"


def test_invalid_cells_fail_alone_and_invalid_sweeps_are_refused():
    trials = expand(tiny_spec({"cg.n_clusters": [2, 0]}))
    assert trials[0].config is not None and trials[0].error is None
    assert trials[1].config is None and "n_clusters" in trials[1].error
    with pytest.raises(SweepError, match="base config"):
        expand(SweepSpec(env="aii", grids=[{}], seeds=[0], episodes=2, overrides=["ppo.n_epoch=3"]))
    with pytest.raises(SweepError, match="--seeds"):
        spec_from_args("aii", ["seed=1,2"], None, 2, None, None, [])
    with pytest.raises(SweepError, match="budget"):
        spec_from_args("aii", ["cg.t_deg=5,15"], None, None, None, None, [])


def test_sweep_file(tmp_path):
    (tmp_path / "base.toml").write_text((Path(__file__).parents[1] / "cg_agent/configs/hct.toml").read_text())
    file = tmp_path / "ablation.toml"
    file.write_text('env = "hct"\nseeds = "0-2"\nminutes = 45\nconfig = "base.toml"\nset = ["eval_every=4"]\n'
                    '[[grid]]\n"cg.n_clusters" = [3, 4, 6, 8, 10]\n"cg.t_deg" = [25]\n'
                    '[[grid]]\n"cg.n_clusters" = [6]\n"cg.t_deg" = [5, 10, 15, 25]\n')
    spec = spec_from_args(None, [], None, None, None, None, ["ppo.n_epochs=8"], file=str(file))
    assert spec.env == "hct" and spec.seeds == [0, 1, 2] and spec.minutes == 45
    assert spec.config == str(tmp_path / "base.toml") and spec.overrides == ["eval_every=4", "ppo.n_epochs=8"]
    trials = expand(spec)
    assert len(trials) == (5 + 4 - 1) * 3  # the K=6, T=25 cell is in both grids and runs once
    assert trials[0].config["eval_every"] == 4
    assert spec_from_args(None, [], "1", None, 10.0, None, [], file=str(file)).seeds == [1]  # the flag wins
    with pytest.raises(SweepError, match="not both"):
        spec_from_args(None, ["cg.t_deg=5"], None, None, None, None, [], file=str(file))
    file.write_text('env = "hct"\nminutes = 1\nbogus = 1\n[grid]\n"cg.t_deg" = [5]\n')
    with pytest.raises(SweepError, match="bogus"):
        spec_from_args(None, [], None, None, None, None, [], file=str(file))


# ---------------------------------------------------------------- what a trial directory needs


def fake_trial_dir(run: Path, config: dict, update: int | None = None, episodes: int = 0,
                   summary_updates: int | None = None, final: float = 0.5, best: float = 0.75) -> Path:
    """A run directory as the training loop leaves it: config, optionally a latest checkpoint and a summary."""
    run.mkdir(parents=True)
    (run / "config.json").write_text(json.dumps(config))
    if update is not None:
        ckpt = run / "checkpoints" / "latest"
        ckpt.mkdir(parents=True)
        (ckpt / "model.zip").write_bytes(b"not a zip")
        (ckpt / "state.json").write_text(json.dumps({"env": config["env"], "update": update, "episodes": episodes,
                                                     "wall_seconds": 1.0}))
    if summary_updates is not None:
        (run / "summary.json").write_text(json.dumps({"updates": summary_updates, "episodes": episodes,
                                                      "wall_seconds": 90.0, "final_eval_success_rate": final,
                                                      "best_eval_success_rate": best}))
        with (run / "eval.csv").open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=EVAL_COLUMNS)
            w.writeheader()
            w.writerow({"update": update, "episodes": episodes, "env_steps": 10, "wall_seconds": 1.0,
                        "eval/success_rate": final, "eval/return": 0.25, "eval/ep_length": 10})
    return run


def test_trial_plan_reads_the_run_directory(tmp_path):
    (trial,) = expand(tiny_spec({"cg.n_clusters": [2]}, episodes=4))
    cfg = trial.config
    assert trial_plan(tmp_path / "absent", cfg) == "fresh"
    (tmp_path / "locked").mkdir()
    (tmp_path / "locked" / ".lock").write_text("123\n")
    assert trial_plan(tmp_path / "locked", cfg) == "fresh"
    assert trial_plan(fake_trial_dir(tmp_path / "no_ckpt", cfg), cfg) == "restart"
    assert trial_plan(fake_trial_dir(tmp_path / "half", cfg, update=1, episodes=2), cfg) == "resume"
    done = fake_trial_dir(tmp_path / "done", cfg, update=2, episodes=4, summary_updates=2)
    assert trial_plan(done, cfg) == "done"
    assert trial_plan(done, {**cfg, "episodes": 8}) == "resume"  # a larger budget continues it
    # killed after its last checkpoint, before the summary: resumed (it only writes the summary)
    assert trial_plan(fake_trial_dir(tmp_path / "nosum", cfg, update=2, episodes=4), cfg) == "resume"
    # a summary left by an earlier, shorter budget is not this budget's end
    assert trial_plan(fake_trial_dir(tmp_path / "stale", cfg, update=3, episodes=4, summary_updates=2), cfg) == "resume"
    other = {**cfg, "cg": {**cfg["cg"], "n_clusters": 3}}
    with pytest.raises(SweepError, match="cg.n_clusters: 3 there, 2 here"):
        trial_plan(fake_trial_dir(tmp_path / "other", other), cfg)
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "notes.txt").write_text("mine")
    with pytest.raises(SweepError, match="no run this sweep can continue"):
        trial_plan(tmp_path / "foreign", cfg)


def test_a_finished_sweep_is_skipped_without_ray(tmp_path, monkeypatch):
    spec = tiny_spec({"cg.n_clusters": [2, 3]}, seeds=(0, 1), episodes=4)
    for i, t in enumerate(expand(spec)):
        fake_trial_dir(tmp_path / t.name, t.config, update=2, episodes=4, summary_updates=2, final=0.25 * i)

    def no_ray():
        raise AssertionError("nothing to run: Ray must not be started")

    monkeypatch.setattr("cg_agent.sweep._import_ray", no_ray)
    summary = run_sweep(spec, tmp_path, progress=False)
    assert summary["done"] == 4 and summary["failed"] == 0
    assert {r["ran"] for r in summary["records"]} == {"skipped"}
    assert [r["final_success"] for r in summary["records"]] == [0.0, 0.25, 0.5, 0.75]
    text = (tmp_path / "sweep_summary.md").read_text()
    assert "| cg.n_clusters=2/seed1 | done | 25.0% | 75.0% | 0.250 | 2 | 4 | 1.5 | skipped |" in text
    assert ("| cg.n_clusters=3 | 2/2 | 62.5% [50.0%, 75.0%] | 62.5% +- 17.7% | s0 50.0%, s1 75.0% "
            "| s0 75.0%, s1 75.0% | 0.250 +- 0.000 |") in text
    assert json.loads((tmp_path / "sweep.json").read_text())["trials"][0] == "cg.n_clusters=2/seed0"


def test_status_line_and_summary_of_running_and_failed_trials(tmp_path):
    (t_run, t_fail) = expand(tiny_spec({"cg.n_clusters": [2, 3]}))
    fake_trial_dir(tmp_path / t_run.name, t_run.config, update=1, summary_updates=1, final=0.4)
    records = [{"trial": t_run.name, "cell": t_run.cell, "seed": 0, "status": "running", "best_success": None,
                "final_success": None, "final_return": None, "updates": None, "episodes": None, "minutes": None,
                "ran": None, "error": None},
               {"trial": t_fail.name, "cell": t_fail.cell, "seed": 0, "status": "failed", "best_success": None,
                "final_success": None, "final_return": None, "updates": None, "episodes": None, "minutes": None,
                "ran": None, "error": "RunDirError: cannot load x | y\ntraceback"}]
    line = status_line(records, tmp_path)
    assert line == "done 0 running 1 pending 0 failed 1 best 40.0% (cg.n_clusters=2/seed0)"
    text = summary_markdown(records)
    assert "| cg.n_clusters=3/seed0 | failed |  |  |  |  |  |  | RunDirError: cannot load x / y |" in text
    assert "| cg.n_clusters=3 | 0/1 |" in text


def test_cli_sweep_errors_exit_2(tmp_path):
    proc = cli("sweep", "--env", "aii", "--grid", "cg.n_clusters=2", "--sweep-dir", str(tmp_path / "s"),
               check=False)
    assert proc.returncode == 2 and "budget" in proc.stderr
    proc = cli("sweep", "--env", "aii", "--grid", "cg.n_clusters=2", "--episodes", "2", "--set", "bogus=1",
               "--sweep-dir", str(tmp_path / "s"), check=False)
    assert proc.returncode == 2 and "bogus" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


# ---------------------------------------------------------------- a tiny grid, trained for real


class InProcessRay:
    """The part of Ray's task API the sweep uses, run in this process: a task runs when its result is fetched."""

    def __init__(self) -> None:
        self.queued: dict[object, tuple] = {}
        self.most_in_flight = 0

    def is_initialized(self) -> bool:
        return True

    def cluster_resources(self) -> dict:
        return {"CPU": 2.0}

    def remote(self, **options):
        ray = self

        class Task:
            def __init__(self, fn):
                self.fn = fn

            def remote(self, *args):
                ref = object()
                ray.queued[ref] = (self.fn, args)
                ray.most_in_flight = max(ray.most_in_flight, len(ray.queued))
                return ref

        return Task

    def wait(self, refs, num_returns, timeout):
        return refs[:num_returns], refs[num_returns:]

    def get(self, ref):
        fn, args = self.queued.pop(ref)
        return fn(*args)

    def cancel(self, ref, force):
        self.queued.pop(ref, None)


def tiny_grid_scenario(sweep: Path) -> None:
    """Four trials: two train, one has a corrupted checkpoint, one an invalid config; then a killed trial and a
    larger budget resume; then a re-run skips everything."""
    spec = tiny_spec({"cg.n_clusters": [2, 3, 4, 0]}, episodes=2)
    trials = {t.cell: t for t in expand(spec)}
    # cg.n_clusters=4: a corrupted checkpoint, found only when the trial loads it on its worker
    fake_trial_dir(sweep / trials["cg.n_clusters=4"].name, trials["cg.n_clusters=4"].config, update=1)

    first = run_sweep(spec, sweep, max_concurrent=2, progress=False)
    by_cell = {r["cell"]: r for r in first["records"]}
    assert by_cell["cg.n_clusters=2"]["status"] == by_cell["cg.n_clusters=3"]["status"] == "done"
    assert by_cell["cg.n_clusters=2"]["ran"] == "fresh" and by_cell["cg.n_clusters=2"]["episodes"] >= 2
    assert by_cell["cg.n_clusters=4"]["status"] == "failed" and "model.zip" in by_cell["cg.n_clusters=4"]["error"]
    assert (sweep / "errors" / "cg.n_clusters=4__seed0.txt").read_text().startswith("Traceback")
    assert by_cell["cg.n_clusters=0"]["status"] == "failed" and "n_clusters" in by_cell["cg.n_clusters=0"]["error"]
    assert (first["done"], first["failed"]) == (2, 2)
    run2, run3 = (sweep / trials[c].name for c in ("cg.n_clusters=2", "cg.n_clusters=3"))
    assert json.loads((run2 / "config.json").read_text())["cg"]["n_clusters"] == 2
    before = rows(run2 / "progress.csv")

    # trial 2 killed after its checkpoint (no summary), and a larger budget: both trials resume
    (run2 / "summary.json").unlink()
    second = run_sweep(tiny_spec({"cg.n_clusters": [2, 3, 4, 0]}, episodes=4), sweep, max_concurrent=2,
                       progress=False)
    by_cell = {r["cell"]: r for r in second["records"]}
    assert by_cell["cg.n_clusters=2"]["ran"] == by_cell["cg.n_clusters=3"]["ran"] == "resumed"
    after = rows(run2 / "progress.csv")
    assert [int(r["update"]) for r in after] == list(range(1, len(after) + 1)) and len(after) > len(before)
    assert after[: len(before)] == before  # the updates made before the kill are kept, not redone
    assert by_cell["cg.n_clusters=2"]["episodes"] >= 4 and by_cell["cg.n_clusters=4"]["status"] == "failed"

    # and once more: nothing left to train
    summary3 = (run3 / "summary.json").stat().st_mtime_ns
    third = run_sweep(tiny_spec({"cg.n_clusters": [2, 3]}, episodes=4), sweep, progress=False)
    assert [r["ran"] for r in third["records"]] == ["skipped", "skipped"]
    assert (run3 / "summary.json").stat().st_mtime_ns == summary3
    assert "| cg.n_clusters=2 | 1/1 |" in (sweep / "sweep_summary.md").read_text()


def test_tiny_grid_in_process(tmp_path, monkeypatch, one_torch_thread):
    """The driver and the trial body without Ray (tasks run in this process, in submission order)."""
    ray = InProcessRay()
    monkeypatch.setattr("cg_agent.sweep._import_ray", lambda: ray)
    tiny_grid_scenario(tmp_path / "sweep")
    assert ray.most_in_flight == 2 and not ray.queued  # max_concurrent held; nothing left behind


def test_the_summary_on_disk_shows_the_running_trials_while_they_run(tmp_path, monkeypatch, one_torch_thread):
    """``sweep_summary.json`` names a trial "running" from its dispatch, not "pending" until it ends."""
    seen: list[dict[str, str]] = []
    sweep = tmp_path / "sweep"

    class Watching(InProcessRay):
        def get(self, ref):  # the trial runs now: what does the summary on disk say?
            summary = json.loads((sweep / "sweep_summary.json").read_text())
            seen.append({r["trial"]: r["status"] for r in summary["records"]})
            return super().get(ref)

    monkeypatch.setattr("cg_agent.sweep._import_ray", lambda: Watching())
    spec = tiny_spec({"cg.n_clusters": [2, 3, 4]}, episodes=2)
    names = [t.name for t in expand(spec)]
    run_sweep(spec, sweep, progress=False, max_concurrent=2)
    assert seen[0] == {names[0]: "running", names[1]: "running", names[2]: "pending"}
    assert seen[1][names[0]] == "done" and seen[1][names[2]] == "running"


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_tiny_grid_on_local_ray(tmp_path, local_ray):
    tiny_grid_scenario(tmp_path / "sweep")


# ---------------------------------------------------------------- carrying finished trials by their records


def test_trial_plan_of_a_records_only_directory(tmp_path):
    (trial,) = expand(tiny_spec({"cg.n_clusters": [2]}, episodes=4))
    cfg = trial.config
    records = fake_trial_dir(tmp_path / "records", cfg, episodes=4, summary_updates=2)  # no checkpoint
    assert trial_plan(records, cfg) == "done"
    with pytest.raises(SweepError, match="finished at 4 episodes, 1.5 min, without its checkpoints"):
        trial_plan(records, {**cfg, "episodes": 8})
    interrupted = fake_trial_dir(tmp_path / "interrupted", cfg, episodes=4, summary_updates=2)
    summary = json.loads((interrupted / "summary.json").read_text())
    (interrupted / "summary.json").write_text(json.dumps({**summary, "interrupted": "SIGINT"}))
    assert trial_plan(interrupted, cfg) == "restart"  # an interruption before the first checkpoint


def test_records_carry_a_sweep_to_a_fresh_machine(tmp_path, monkeypatch, one_torch_thread):
    from cg_agent.sweep_records import RECORD_FILES

    monkeypatch.setattr("cg_agent.sweep._import_ray", lambda: InProcessRay())
    spec = tiny_spec({"cg.n_clusters": [2, 3]}, episodes=2)
    kept = tmp_path / "results" / "trials"
    first = run_sweep(spec, tmp_path / "machine1", progress=False, records_dir=kept)
    assert [r["ran"] for r in first["records"]] == ["fresh", "fresh"]
    for t in expand(spec):
        assert sorted(p.name for p in (kept / t.name).iterdir()) == sorted(RECORD_FILES)  # no checkpoints

    def no_ray():
        raise AssertionError("every trial is done: Ray must not be started")

    monkeypatch.setattr("cg_agent.sweep._import_ray", no_ray)
    second = run_sweep(spec, tmp_path / "machine2", progress=False, records_dir=kept)
    assert [r["ran"] for r in second["records"]] == ["skipped", "skipped"]
    assert ([r["final_success"] for r in second["records"]] == [r["final_success"] for r in first["records"]])
    assert ([r["episodes"] for r in second["records"]] == [r["episodes"] for r in first["records"]])
    run = tmp_path / "machine2" / expand(spec)[0].name
    assert (run / "eval.csv").read_text() == (tmp_path / "machine1" / expand(spec)[0].name / "eval.csv").read_text()

    # a larger budget cannot continue a run that has no checkpoint: each trial fails and says why
    third = run_sweep(tiny_spec({"cg.n_clusters": [2, 3]}, episodes=50), tmp_path / "machine2", progress=False,
                      records_dir=kept)
    assert [r["status"] for r in third["records"]] == ["failed", "failed"]
    assert "without its checkpoints" in third["records"][0]["error"]
    assert sorted(p.name for p in (kept / expand(spec)[0].name).iterdir()) == sorted(RECORD_FILES)


def test_cli_sweep_records_flag(tmp_path, monkeypatch, capsys):
    from cg_agent.cli import main

    spec = tiny_spec({"cg.n_clusters": [2]}, episodes=4)
    (trial,) = expand(spec)
    fake_trial_dir(tmp_path / "kept" / trial.name, trial.config, episodes=4, summary_updates=2, final=0.25)

    def no_ray():
        raise AssertionError("the carried trial is done: Ray must not be started")

    monkeypatch.setattr("cg_agent.sweep._import_ray", no_ray)
    argv = ["sweep", "--env", "aii", "--grid", "cg.n_clusters=2", "--episodes", "4", "--sweep-dir",
            str(tmp_path / "s"), "--records", str(tmp_path / "kept"), "--no-progress"]
    assert main(argv + [w for s in TINY for w in ("--set", s)]) == 0
    assert "1 of 1 trials done" in capsys.readouterr().out
    sweep_json = json.loads((tmp_path / "s" / "sweep.json").read_text())
    assert f"--records {tmp_path / 'kept'}" in sweep_json["command"]
    assert json.loads((tmp_path / "s" / trial.name / "summary.json").read_text())["final_eval_success_rate"] == 0.25


@pytest.mark.parametrize("sweep_file, records, finished", [
    ("examples/hct_ablation_explicit.toml", "results/ablation/explicit_noop/trials", 9),
    ("examples/hct_ablation.toml", "results/ablation/trials", 0),
])
def test_the_example_ablation_sweeps_go_on_from_their_committed_trials(sweep_file, records, finished):
    """Each committed ablation sweep file resolves, trial by trial, to the configs of its finished trials in its
    records directory, so that its committed command carries on with them (a changed embedded default, such as
    HCT's no-op encoding, would otherwise make ``trial_plan`` refuse every one of them)."""
    root = Path(__file__).parents[1]
    spec = spec_from_args(None, [], None, None, None, None, [], file=str(root / sweep_file))
    checked = 0
    for trial in expand(spec):
        record = root / records / trial.name
        if (record / "config.json").exists():
            assert trial_plan(record, trial.config) == "done", trial.name
            checked += 1
    assert checked >= finished
