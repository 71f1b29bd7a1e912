"""``benchmarks/run_comparison.sh`` carries a comparison across sessions: with a stand-in ``cg-agent`` on
``PATH`` (it only records its arguments), a rerun skips finished runs, resumes checkpointed or interrupted ones,
moves a start that died before its first checkpoint aside and starts it again, and leaves a run whose lock a
live process holds where it is."""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "run_comparison.sh"

pytestmark = pytest.mark.skipif(shutil.which("bash") is None or shutil.which("flock") is None,
                                reason="needs bash and util-linux flock")


def _stub(bin_dir: Path, calls: Path) -> None:
    bin_dir.mkdir()
    stub = bin_dir / "cg-agent"
    stub.write_text(f'#!/bin/sh\necho "$@" >> {calls}\n')
    stub.chmod(0o755)


def _run(root: Path, bin_dir: Path) -> None:
    env = dict(os.environ, PATH=f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    subprocess.run(["bash", str(SCRIPT), "1", "0", "", str(root)], env=env, check=True, capture_output=True,
                   timeout=60)


def test_rerun_skips_resumes_and_restarts(tmp_path: Path) -> None:
    root, calls = tmp_path / "root", tmp_path / "calls.txt"
    _stub(tmp_path / "bin", calls)
    aii = root / "aii"
    finished = aii / "cg_marl" / "seed0"
    finished.mkdir(parents=True)
    (finished / "summary.json").write_text(json.dumps({"episodes": 10}))
    interrupted = aii / "ippo" / "seed0"
    (interrupted / "checkpoints" / "latest").mkdir(parents=True)
    (interrupted / "summary.json").write_text(json.dumps({"interrupted": "SIGINT"}))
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


def test_records_carry_the_comparison_to_a_fresh_machine(tmp_path: Path) -> None:
    """With RECORDS, finished runs' small files go there and come back on a machine whose OUT_ROOT is empty."""
    bin_dir, calls = tmp_path / "bin", tmp_path / "calls.txt"
    bin_dir.mkdir()
    stub = bin_dir / "cg-agent"  # a run that finishes: it leaves a config, a summary and a checkpoint
    stub.write_text(f'#!/bin/sh\necho "$@" >> {calls}\nwhile [ $# -gt 0 ]; do\n'
                    '  if [ "$1" = --run-dir ]; then mkdir -p "$2/checkpoints/latest"; echo "{}" > "$2/config.json"; '
                    'echo \'{"episodes": 1}\' > "$2/summary.json"; fi\n  shift\ndone\n')
    stub.chmod(0o755)
    env = dict(os.environ, PATH=f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    records = tmp_path / "records"

    def run(root: Path) -> list[str]:
        calls.unlink(missing_ok=True)
        subprocess.run(["bash", str(SCRIPT), "1", "0", "", str(root), str(records)], env=env, check=True,
                       capture_output=True, timeout=60)
        return calls.read_text().splitlines()

    first = run(tmp_path / "machine1")
    assert sum(" --minutes 1 " in line for line in first) == 4  # cg_marl and the three baselines on AII
    kept = records / "aii" / "mappo" / "seed0"
    assert sorted(p.name for p in kept.iterdir()) == ["config.json", "summary.json"]  # no checkpoints
    assert (records / "aii" / "scripted_cg" / "seed0" / "summary.json").exists()  # the floors too
    second = run(tmp_path / "machine2")
    assert [line.split()[0] for line in second] == ["compare"]  # everything restored, nothing retrained
    assert (tmp_path / "machine2" / "aii" / "mappo" / "seed0" / "summary.json").exists()
