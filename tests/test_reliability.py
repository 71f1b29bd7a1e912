"""Reliability and security of runs: weights-only loading, the run lock, clean interrupts, failed starts,
atomic CSV rewrites, budgets across a resume, and the env edge cases that used to fail late or silently."""

from __future__ import annotations

import base64
import json
import os
import pickle
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cg_agent.cli import main
from cg_agent.run_dir import CSVLog, RunDirError
from cg_agent.train import train
from cg_agent.train_config import load_config
from tests.helpers import rows

pytestmark = pytest.mark.usefixtures("one_torch_thread")

# short AII episodes (30 steps) keep every run here to a few seconds
TINY = ["n_envs=4", "eval_episodes=2", "eval_every=1", "checkpoint_every=1", "ppo.n_steps=8", "ppo.batch_size=16",
        "ppo.n_epochs=1", "policy.width=16", "cg.env_kwargs={max_cycles=30}"]
TINY_ARGS = [a for s in TINY for a in ("--set", s)]
BASELINE_TINY_ARGS = [a for s in TINY[:-2] + ["env_kwargs={max_cycles=30}"] for a in ("--set", s)]


def tiny_config(episodes: int = 4, **top):
    return load_config("aii", None, TINY, seed=0, episodes=episodes, **top)


@pytest.fixture(scope="module")
def cg_run(tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("rel") / "cg"
    train(tiny_config(), run, progress=False)
    return run


@pytest.fixture(scope="module")
def baseline_run(tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("rel") / "ippo"
    assert main(["baseline", "ippo", "--env", "aii", "--episodes", "1", "--run-dir", str(run), "--no-progress",
                 *BASELINE_TINY_ARGS]) == 0
    return run


# ------------------------------------------------------------------------------------------ 1. no unpickling
class _WriteFile:
    """Unpickling this writes a file: the stand-in for arbitrary code in a crafted checkpoint."""

    def __init__(self, target: Path) -> None:
        self.target = str(target)

    def __reduce__(self):
        return exec, (f"open({self.target!r}, 'w').write('pwned')",)


def _rewrite_zip(path: Path, replace: dict[str, bytes]) -> None:
    """Rewrite a zip archive with some entries replaced."""
    with zipfile.ZipFile(path) as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    entries.update(replace)
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in entries.items():
            archive.writestr(name, data)


def _craft_data_entry(model_zip: Path, target: Path) -> None:
    """Put a payload into SB3's ``data`` entry, where ``BaseAlgorithm.load`` cloudpickle-loads ``:serialized:``."""
    with zipfile.ZipFile(model_zip) as archive:
        data = json.loads(archive.read("data"))
    data["policy_class"] = {":type:": "<class 'type'>",
                            ":serialized:": base64.b64encode(pickle.dumps(_WriteFile(target))).decode()}
    _rewrite_zip(model_zip, {"data": json.dumps(data).encode()})


def test_payload_is_live(tmp_path):
    """The payload really writes its file when unpickled (so the tests below could fail)."""
    target = tmp_path / "control"
    pickle.loads(pickle.dumps(_WriteFile(target)))
    assert target.read_text() == "pwned"


@pytest.mark.parametrize("which", ["cg", "baseline"])
def test_crafted_data_entry_is_never_unpickled(which, cg_run, baseline_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(cg_run if which == "cg" else baseline_run, run)
    target = tmp_path / "pwned"
    for name in ("best", "latest"):
        _craft_data_entry(run / "checkpoints" / name / "model.zip", target)
    assert main(["evaluate", str(run), "--episodes", "2"]) == 0
    assert main(["render", str(run), "--gif", str(tmp_path / "ep.gif"), "--checkpoint", "latest"]) == 0
    command = (["train"] if which == "cg" else ["baseline", "ippo", "--env", "aii"])
    assert main([*command, "--resume", "--run-dir", str(run), "--episodes", "6", "--no-progress"]) == 0
    assert not target.exists()


def test_sb3_load_would_have_run_the_payload(cg_run, tmp_path):
    """The same crafted file runs its payload through SB3's own ``load`` (what loading used to do)."""
    from cg_agent.ppo import DualClipPPO

    model_zip = tmp_path / "model.zip"
    shutil.copy(cg_run / "checkpoints" / "latest" / "model.zip", model_zip)
    target = tmp_path / "pwned"
    _craft_data_entry(model_zip, target)
    try:
        DualClipPPO.load(model_zip, device="cpu")
    except Exception:  # noqa: BLE001 - the payload returns None, so SB3 fails afterwards: the file is written
        pass
    assert target.exists()


@pytest.mark.parametrize("which", ["cg", "baseline"])
def test_crafted_weights_are_refused_without_running(which, cg_run, baseline_run, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(cg_run if which == "cg" else baseline_run, run)
    target = tmp_path / "pwned"
    _rewrite_zip(run / "checkpoints" / "best" / "model.zip", {"policy.pth": pickle.dumps(_WriteFile(target))})
    capsys.readouterr()
    assert main(["evaluate", str(run), "--episodes", "2"]) == 2
    err = capsys.readouterr().err
    assert "refused" in err and len(err.strip().splitlines()) == 1
    assert not target.exists()


# ------------------------------------------------------------------------------------------ 2. the run lock
def _hold_lock(run: Path) -> subprocess.Popen:
    code = ("import sys, time; from pathlib import Path; from cg_agent.run_lock import RunLock; "
            "lock = RunLock(Path(sys.argv[1])); print('held', flush=True); time.sleep(120)")
    proc = subprocess.Popen([sys.executable, "-c", code, str(run)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "held"
    return proc


def test_a_locked_run_is_refused_naming_the_holder_and_freed_when_it_dies(cg_run, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(cg_run, run)
    before = (run / "progress.csv").read_text()
    holder = _hold_lock(run)
    try:
        capsys.readouterr()
        assert main(["train", "--resume", "--run-dir", str(run), "--episodes", "8", "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert f"pid {holder.pid}" in err and len(err.strip().splitlines()) == 1
        assert (run / "progress.csv").read_text() == before
        # a fresh start in a directory another process holds is refused too
        fresh = tmp_path / "fresh"
        fresh.mkdir()
        other = _hold_lock(fresh)
        try:
            assert main(["train", "--env", "aii", "--episodes", "4", "--run-dir", str(fresh), *TINY_ARGS]) == 2
            assert f"pid {other.pid}" in capsys.readouterr().err
            assert [p.name for p in fresh.iterdir()] == [".lock"]
        finally:
            other.kill()
            other.wait()
    finally:
        holder.kill()  # SIGKILL: the OS drops the lock, nothing needs cleaning up
        holder.wait()
    assert main(["train", "--resume", "--run-dir", str(run), "--episodes", "8", "--no-progress"]) == 0
    updates = [int(r["update"]) for r in rows(run / "progress.csv")]
    assert updates == list(range(1, len(updates) + 1))


# ------------------------------------------------------------------------------------------ 3. interrupts
def _start_training(args: list[str]) -> subprocess.Popen:
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    return subprocess.Popen([sys.executable, "-m", "cg_agent.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)


def _wait_for_rows(proc: subprocess.Popen, csv_path: Path, n: int, timeout: float = 300.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if csv_path.exists() and len(rows(csv_path)) >= n:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)
    raise AssertionError("training made no progress")


@pytest.mark.parametrize("sig, status, command", [
    (signal.SIGINT, 130, ["train", "--env", "aii", *TINY_ARGS]),
    (signal.SIGTERM, 143, ["baseline", "ippo", "--env", "aii", *BASELINE_TINY_ARGS]),
])
def test_signal_writes_checkpoint_and_summary_and_says_how_to_resume(sig, status, command, tmp_path):
    run = tmp_path / "run"
    proc = _start_training([*command, "--minutes", "30", "--run-dir", str(run), "--no-progress"])
    try:
        _wait_for_rows(proc, run / "progress.csv", 1)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == status, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    resume = lines[0].split("resume with: ")[1]
    assert resume.startswith("cg-agent ") and "--resume" in resume and str(run) in resume
    summary = json.loads((run / "summary.json").read_text())
    assert summary["interrupted"] == signal.Signals(sig).name
    state = json.loads((run / "checkpoints" / "latest" / "state.json").read_text())
    assert state["update"] == summary["updates"] == len(rows(run / "progress.csv")) >= 1
    if sig == signal.SIGTERM:
        return  # resuming is the same code for both signals: checked once, below, to keep the test run short
    # the resume command it printed works (in-process, with an episode budget that ends it at once)
    args = resume.split()[1:] + ["--episodes", str(summary["episodes"] + 1), "--no-progress"]
    assert main(args) == 0
    updates = [int(r["update"]) for r in rows(run / "progress.csv")]
    assert updates == list(range(1, len(updates) + 1)) and len(updates) > summary["updates"]


# ------------------------------------------------------------------------------------------ 4. failed starts
def test_a_start_that_fails_in_training_leaves_no_directory(tmp_path, monkeypatch, capsys):
    import cg_agent.evaluation

    def broken(*args, **kwargs):
        raise RuntimeError("evaluation failed")

    monkeypatch.setattr(cg_agent.evaluation, "evaluate_controller", broken)
    run = tmp_path / "run"
    assert main(["train", "--env", "aii", "--episodes", "4", "--run-dir", str(run), "--no-progress", *TINY_ARGS]) == 2
    assert "evaluation failed" in capsys.readouterr().err
    assert not run.exists()
    monkeypatch.undo()
    assert main(["train", "--env", "aii", "--episodes", "4", "--run-dir", str(run), "--no-progress", *TINY_ARGS]) == 0


# ------------------------------------------------------------------------------------------ 6, 9. CSV log
def test_csv_log_adds_unknown_columns_instead_of_dropping_them(tmp_path):
    path = tmp_path / "log.csv"
    log = CSVLog(path, ["update", "a"])
    log.append({"update": 1, "a": 1})
    log.append({"update": 2, "a": 2, "new/metric": 0.5})
    assert rows(path) == [{"update": "1", "a": "1", "new/metric": ""}, {"update": "2", "a": "2", "new/metric": "0.5"}]
    resumed = CSVLog(path, ["update", "a"], keep_through_update=1)  # the wider header survives a resume
    resumed.append({"update": 2, "a": 3, "new/metric": 0.25})
    assert rows(path)[-1] == {"update": "2", "a": "3", "new/metric": "0.25"}


def test_csv_rewrite_on_resume_is_atomic(tmp_path, monkeypatch):
    path = tmp_path / "progress.csv"
    log = CSVLog(path, ["update", "a"])
    for u in range(1, 4):
        log.append({"update": u, "a": u})
    before = path.read_text()

    def killed(src, dst):  # the process dies between writing the new file and moving it into place
        raise KeyboardInterrupt

    monkeypatch.setattr("cg_agent.run_dir.os.replace", killed)
    with pytest.raises(KeyboardInterrupt):
        CSVLog(path, ["update", "a"], keep_through_update=2)
    assert path.read_text() == before
    assert [p.name for p in tmp_path.iterdir()] == ["progress.csv"]  # no temporary file left behind


def test_resume_drops_a_half_written_last_row(tmp_path):
    path = tmp_path / "progress.csv"
    path.write_text("update,a\n1,1\n2,2\n3,")
    CSVLog(path, ["update", "a"], keep_through_update=2)
    assert [r["update"] for r in rows(path)] == ["1", "2"]


# ------------------------------------------------------------------------------------------ 10. budgets
def test_resume_keeps_the_budget_it_is_not_given(tmp_path):
    run = tmp_path / "run"
    train(tiny_config(episodes=4, minutes=30.0), run, progress=False)
    assert main(["train", "--resume", "--run-dir", str(run), "--minutes", "40", "--no-progress"]) == 0
    saved = json.loads((run / "config.json").read_text())
    assert (saved["episodes"], saved["minutes"]) == (4, 40.0)
    assert main(["train", "--resume", "--run-dir", str(run), "--episodes", "6", "--no-progress"]) == 0
    saved = json.loads((run / "config.json").read_text())
    assert (saved["episodes"], saved["minutes"]) == (6, 40.0)
    assert json.loads((run / "summary.json").read_text())["episodes"] >= 6


def test_resume_restores_sb3_counters_from_our_json(cg_run):
    from cg_agent.train import load_run_model

    state = json.loads((cg_run / "checkpoints" / "latest" / "state.json").read_text())
    _, model, _ = load_run_model(cg_run, "latest")
    assert model.num_timesteps == state["sb3"]["num_timesteps"] >= state["decisions"] > 0
    assert model._n_updates == state["sb3"]["n_updates"] == state["update"]  # one epoch per update


def test_a_checkpoint_of_another_config_is_a_clear_error(cg_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(cg_run, run)
    cfg = json.loads((run / "config.json").read_text())
    cfg["policy"]["width"] = 32
    (run / "config.json").write_text(json.dumps(cfg))
    from cg_agent.train import load_run_model

    with pytest.raises(RunDirError, match="does not fit"):
        load_run_model(run, "latest")


# ------------------------------------------------------------------------------------------ 7. AEC
@pytest.mark.parametrize("victim", [0, 4])
def test_aec_refuses_a_bad_action_when_given_and_stays_usable(victim):
    from cg_envs import aii_v0

    env = aii_v0.env(n_hunters=6, n_invaders=2, n_landmarks=3)
    env.reset(seed=0)
    for i in range(6):
        agent = env.agent_selection
        if i == victim:
            with pytest.raises(ValueError, match=agent):
                env.step(np.array([np.nan, 0.0, 0.0]))
            assert env.agent_selection == agent  # the turn stays: give a corrected action
            with pytest.raises(ValueError, match=agent):
                env.step(np.array([True, False, True]))
        env.step(np.zeros(3, np.float32))
    assert env.unwrapped.sim.t[0] == 1  # the step happened once every agent had acted
    env.step(np.zeros(3, np.float32))


# ------------------------------------------------------------------------------------------ 8. env edge cases
def test_a_huge_finite_action_is_a_unit_force():
    from cg_envs.core.kinematics import clip_unit_norm

    u = clip_unit_norm(np.array([[1e300, 0.0, 0.0], [-1.7e308, 0.0, 1.7e308], [1e154, 1e154, 0.0], [0.3, 0.4, 0.0]]))
    np.testing.assert_allclose(np.linalg.norm(u, axis=-1), [1.0, 1.0, 1.0, 0.5])
    np.testing.assert_allclose(u[1], [-(0.5**0.5), 0.0, 0.5**0.5])


def test_a_huge_action_moves_the_agent_like_a_unit_action():
    from cg_envs import aii_v0

    moved = []
    for scale in (1.0, 1e200):
        env = aii_v0.parallel_env()
        env.reset(seed=0)
        env.step({a: np.array([scale, 0.0, 0.0]) for a in env.agents})
        moved.append(env.state().copy())
    np.testing.assert_allclose(moved[0], moved[1])


def test_bool_actions_follow_one_rule_in_the_parallel_env_and_the_core():
    from cg_envs import aii_v0

    env = aii_v0.parallel_env(n_hunters=6, n_invaders=2, n_landmarks=3)
    env.reset(seed=0)
    actions = {a: np.zeros(3) for a in env.agents}
    actions["hunter_2"] = np.array([True, False, False])
    with pytest.raises(ValueError, match="hunter_2.*dtype bool"):
        env.step(actions)
    with pytest.raises(ValueError, match="dtype bool"):
        env.sim.step(np.zeros((1, 6, 3), dtype=bool))
    assert env.sim.t[0] == 0


def test_reset_and_seed_slots_validate_before_acting():
    from cg_envs.core.aii_sim import AIISim

    sim = AIISim(None, 4)
    sim.reset(seed=0)
    sim.step(np.zeros((4, 15, 3)))
    state, t = sim.state().copy(), sim.t.copy()
    rng_states = [r.bit_generator.state for r in sim.rngs]
    for bad in ([0, 4], [0, -1], [1, 1], np.array([True, False]), np.array([0.0, 1.0]), [[0, 1]]):
        with pytest.raises(ValueError):
            sim.reset_slots(bad)
    with pytest.raises(ValueError, match="seed"):
        sim.seed_slots([1, 2, 3, -1])
    np.testing.assert_array_equal(sim.state(), state)
    np.testing.assert_array_equal(sim.t, t)
    assert [r.bit_generator.state for r in sim.rngs] == rng_states


def test_cg_vec_env_seed_is_checked_when_given():
    from cg_agent.cg_vec_env import CGVecEnv

    venv = CGVecEnv(n_envs=2)
    with pytest.raises(ValueError, match="seed"):
        venv.seed(-1)
    venv.seed(5)
    venv.reset()


def test_core_config_may_be_a_dict_and_hct_dim_must_be_an_int():
    from cg_envs.core.aii_sim import AIISim
    from cg_envs.core.hct_sim import HCTConfig, HCTSim

    assert AIISim({"n_hunters": 6, "n_invaders": 2, "n_landmarks": 3}).n_agents == 6
    with pytest.raises(ValueError, match="n_hunter"):
        AIISim({"n_hunter": 6})
    with pytest.raises(ValueError, match="HCTConfig"):
        HCTSim([("dim", 3)])
    with pytest.raises(ValueError, match="dim"):
        HCTConfig(dim=2.0)


def test_an_absurd_n_envs_is_refused_at_once_with_the_memory_it_needs():
    from cg_envs.core.hct_sim import HCTSim

    start = time.perf_counter()
    with pytest.raises(ValueError, match=r"n_envs=100000000 needs at least [\d.]+ GiB"):
        HCTSim(None, 100_000_000)
    assert time.perf_counter() - start < 1.0
