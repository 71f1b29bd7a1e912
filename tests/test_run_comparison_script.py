"""``benchmarks/run_comparison.sh`` carries a comparison across sessions: with a stand-in ``cg-agent`` on
``PATH`` (it only records its arguments), a rerun skips finished runs, resumes checkpointed or interrupted ones,
moves a start that died before its first checkpoint aside and starts it again, and leaves a run whose lock a
live process holds where it is; a run it would keep or resume that is not today's default setting or budget
stops it before anything starts (``cg_agent.default_check``)."""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "run_comparison.sh"

pytestmark = pytest.mark.skipif(shutil.which("bash") is None or shutil.which("flock") is None,
                                reason="needs bash and util-linux flock")


METHODS = ("cg_marl", "ippo", "ippo_independent", "mappo", "random", "random_cg", "scripted", "scripted_cg")
REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def defaults(tmp_path_factory) -> Path:
    """Today's default config of every method the script runs, on both envs (``"method/env"`` keys)."""
    from cg_agent.methods import get_method

    out = {f"{name}/{env}": get_method(name).load_config(env).to_dict() for name in METHODS for env in ("aii", "hct")}
    path = tmp_path_factory.mktemp("defaults") / "defaults.json"
    path.write_text(json.dumps(out))
    return path


def _stub(bin_dir: Path, calls: Path, defaults: Path | None = None) -> None:
    """A ``cg-agent`` that records its arguments; given ``defaults``, every run it is asked for also finishes:
    today's default config (with the run's seed and budget), a summary and a checkpoint."""
    bin_dir.mkdir()
    stub = bin_dir / "cg-agent"
    finish = "" if defaults is None else f"""
if "--run-dir" in args and args[0] in ("train", "baseline"):
    method = "cg_marl" if args[0] == "train" else args[1]
    env = args[args.index("--env") + 1]
    config = json.loads(open({str(defaults)!r}).read())[method + "/" + env]
    if "--seed" in args:
        config["seed"] = int(args[args.index("--seed") + 1])
    if "--minutes" in args:
        config["minutes"] = float(args[args.index("--minutes") + 1])
    run = args[args.index("--run-dir") + 1]
    os.makedirs(run + "/checkpoints/latest", exist_ok=True)
    open(run + "/config.json", "w").write(json.dumps(config))
    open(run + "/summary.json", "w").write(json.dumps({{"episodes": 1, "method": method, "env": env}}))
"""
    stub.write_text(f"#!{sys.executable}\nimport json, os, sys\nargs = sys.argv[1:]\n"
                    f"open({str(calls)!r}, 'a').write(' '.join(args) + '\\n')\n{finish}")
    stub.chmod(0o755)


def _run(root: Path, bin_dir: Path, *extra: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PATH=f"{bin_dir}{os.pathsep}{os.environ['PATH']}", PYTHON=sys.executable)
    return subprocess.run(["bash", str(SCRIPT), "1", "0", "", str(root), *extra], env=env, check=check,
                          capture_output=True, text=True, timeout=120)


def _write_run(run: Path, defaults: Path, method: str, summary: dict, **changes) -> None:
    """A run of ``method`` on AII with today's default config, 1 minute, plus ``changes`` (``section__field``
    keys, ``field`` for a top-level one)."""
    config = json.loads(defaults.read_text())[f"{method}/aii"]
    config["minutes"] = 1.0
    for key, value in changes.items():
        section, _, field = key.rpartition("__")
        (config[section] if section else config)[field] = value
    run.mkdir(parents=True, exist_ok=True)
    (run / "config.json").write_text(json.dumps(config))
    (run / "summary.json").write_text(json.dumps({"method": method, "env": "aii", **summary}))


def test_rerun_skips_resumes_and_restarts(tmp_path: Path, defaults: Path) -> None:
    root, calls = tmp_path / "root", tmp_path / "calls.txt"
    _stub(tmp_path / "bin", calls)
    aii = root / "aii"
    finished = aii / "cg_marl" / "seed0"
    _write_run(finished, defaults, "cg_marl", {"episodes": 10})
    interrupted = aii / "ippo" / "seed0"
    (interrupted / "checkpoints" / "latest").mkdir(parents=True)
    _write_run(interrupted, defaults, "ippo", {"interrupted": "SIGINT"})
    dead = aii / "ippo_independent" / "seed0"
    dead.mkdir(parents=True)
    (dead / "config.json").write_text("{}")
    live = aii / "mappo" / "seed0"
    live.mkdir(parents=True)
    (live / "config.json").write_text("{}")
    with open(live / ".lock", "w") as held:  # a live trainer holds this run
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        _run(root, tmp_path / "bin")
    lines = calls.read_text().splitlines()
    learning = [line for line in lines if " --minutes 1 " in line]
    assert not any(str(finished) in line for line in learning)
    assert f"train --resume --run-dir {interrupted} --minutes 1 --no-progress" in learning
    assert f"baseline ippo_independent --env aii --seed 0 --minutes 1 --run-dir {dead} --no-progress" in learning
    assert f"baseline mappo --env aii --seed 0 --minutes 1 --run-dir {live} --no-progress" in learning
    moved = sorted(p.name for p in dead.parent.iterdir())
    assert len(moved) == 1 and moved[0].startswith("dead-start-seed0-")  # kept, out of compare's seed* glob
    assert (dead.parent / moved[0] / "config.json").read_text() == "{}"
    assert (live / "config.json").exists()  # the locked run was left alone
    assert lines[-1].startswith("compare ") and "dead-start" not in lines[-1]


def test_records_carry_the_comparison_to_a_fresh_machine(tmp_path: Path, defaults: Path) -> None:
    """With RECORDS, finished runs' small files go there and come back on a machine whose OUT_ROOT is empty."""
    bin_dir, calls = tmp_path / "bin", tmp_path / "calls.txt"
    _stub(bin_dir, calls, defaults)  # a run that finishes: it leaves a config, a summary and a checkpoint
    records = tmp_path / "records"

    def run(root: Path) -> list[str]:
        calls.unlink(missing_ok=True)
        _run(root, bin_dir, str(records))
        return calls.read_text().splitlines()

    first = run(tmp_path / "machine1")
    assert sum(" --minutes 1 " in line for line in first) == 4  # cg_marl and the three baselines on AII
    kept = records / "aii" / "mappo" / "seed0"
    assert sorted(p.name for p in kept.iterdir()) == ["config.json", "summary.json"]  # no checkpoints
    assert (records / "aii" / "scripted_cg" / "seed0" / "summary.json").exists()  # the floors too
    second = run(tmp_path / "machine2")
    assert [line.split()[0] for line in second] == ["compare"]  # everything restored, nothing retrained
    assert (tmp_path / "machine2" / "aii" / "mappo" / "seed0" / "summary.json").exists()


@pytest.mark.parametrize("method, summary, changes, expected", [
    ("cg_marl", {"episodes": 10}, {"cg__n_clusters": 5}, "cg.n_clusters=5"),
    ("cg_marl", {"episodes": 10}, {"policy__noop": "explicit"}, 'policy.noop="explicit"'),
    ("ippo", {"episodes": 10}, {"minutes": 12.0}, "budget 12.0 minutes, this comparison's is 1"),
    ("mappo", {"interrupted": "SIGINT"}, {"env_kwargs__reward_mode": "intercept_bonus"},
     'env_kwargs.reward_mode="intercept_bonus"'),
])
def test_a_run_that_is_not_todays_default_stops_the_script_before_anything_starts(
        tmp_path: Path, defaults: Path, method: str, summary: dict, changes: dict, expected: str) -> None:
    """A finished run (or, last row, one to be resumed) made under another setting or budget would stand in
    for today's: the script names it and what differs, starts nothing and exits 1."""
    root, calls = tmp_path / "root", tmp_path / "calls.txt"
    _stub(tmp_path / "bin", calls)
    run = root / "aii" / method / "seed0"
    if "interrupted" in summary:
        (run / "checkpoints" / "latest").mkdir(parents=True)
    _write_run(run, defaults, method, summary, **changes)
    done = _run(root, tmp_path / "bin", check=False)
    assert done.returncode == 1
    assert f"{run}: " in done.stderr and expected in done.stderr and "nothing was started" in done.stderr
    assert not calls.exists()  # no training, no floors, no compare


def test_the_first_comparisons_records_are_refused_as_records_of_a_new_one(tmp_path: Path) -> None:
    """The trap the check is for: RECORDS = the first comparison's committed records (the first implementation,
    the intercept bonus on AII, 12 minutes) would have been restored as finished runs of today's comparison."""
    root, calls = tmp_path / "root", tmp_path / "calls.txt"
    _stub(tmp_path / "bin", calls)
    done = _run(root, tmp_path / "bin", str(REPO / "results" / "comparison" / "first" / "runs"), check=False)
    assert done.returncode == 1 and not calls.exists()
    assert f"{root}/aii/cg_marl/seed0: made with a setting other than today's default cg_marl on aii" in done.stderr
    assert "budget 12.0 minutes" in done.stderr and 'reward_mode="intercept_bonus"' in done.stderr
    assert not list(root.glob("*/*/seed*/*"))  # the records it had copied in are gone again: OUT_ROOT as it was


def test_default_check_reads_only_json_and_names_a_bad_file(tmp_path: Path) -> None:
    from cg_agent.default_check import main, problems

    assert problems(tmp_path) == [f"{tmp_path / 'config.json'}: missing (every run writes its config.json when it "
                                  "starts)"]
    (tmp_path / "config.json").write_text("[1, 2]")
    assert problems(tmp_path) == [f"{tmp_path / 'config.json'}: expected a JSON object, got list"]
    (tmp_path / "config.json").write_text("{not json")
    assert problems(tmp_path)[0].startswith(f"{tmp_path / 'config.json'}: not JSON (")
    (tmp_path / "config.json").write_text("{}")
    assert problems(tmp_path) == [f"{tmp_path}: no env in summary.json or config.json"]
    assert main([str(tmp_path)]) == 1
