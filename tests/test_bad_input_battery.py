"""A battery of bad inputs: each must give a clear error and leave the env or run as it was.

* CLI (in-process ``cg-agent``): exit status 2, exactly one line on stderr naming the problem, no traceback;
  a failed fresh start creates no run directory; a command on an existing (or damaged) run changes no file.
* Envs and cores: ``ValueError`` (``RuntimeError`` for a call out of order) naming the problem; nothing changed
  and the env still steps.

``test_battery_size`` counts the inputs tried (printed with ``pytest -s``).
"""

from __future__ import annotations

import json
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cg_agent.cli import main
from cg_agent.train import train
from cg_agent.train_config import load_config

pytestmark = pytest.mark.usefixtures("one_torch_thread")

TINY = ["n_envs=4", "eval_episodes=2", "eval_every=1", "checkpoint_every=1", "ppo.n_steps=8", "ppo.batch_size=16",
        "ppo.n_epochs=1", "policy.width=16", "cg.env_kwargs={max_cycles=30}"]


def run_cli(args: list[str], capsys) -> tuple[int, str]:
    capsys.readouterr()
    try:
        code = main([str(a) for a in args])
    except SystemExit as exc:  # argparse's own usage errors
        code = exc.code
    return code, capsys.readouterr().err


def assert_one_line_error(code: int, err: str, message: str) -> None:
    assert code == 2, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert message.lower() in err.lower(), err


def snapshot(root: Path) -> dict[str, bytes]:
    """Every file under ``root`` (except the lock file) and its bytes."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
            and p.name != ".lock"}


# ------------------------------------------------------------------------------------------ fresh starts
SET_CASES = [
    ("ppo.dual_clip=0.5", "dual_clip"), ("ppo.dual_clip=1", "dual_clip"), ("ppo.dual_clip=true", "dual_clip"),
    ("ppo.dual_clip=\"off\"", "dual_clip"), ("policy.width=0", "width"), ("policy.width=2.5", "width"),
    ("policy.n_blocks=0", "n_blocks"), ("policy.token_ids=1", "token_ids"), ("policy.heads=\"tree\"", "heads"),
    ("policy.noop_bias=nan", "noop_bias"), ("policy.noop_bias=50", "noop_bias"), ("policy.noop_bias=true", "noop_bias"),
    ("policy.noop=\"skip\"", "policy.noop must be"), ("ppo.discount=\"episode\"", "ppo.discount must be"),
    ("cg.env_kwargs={n_hunters=0}", "n_hunters"), ("cg.env_kwargs={bogus=1}", "bogus"),
    ("cg.env_kwargs=3", "env_kwargs"),
    ("cg.env_kwargs={reward_mode=\"dense\"}", "reward_mode"), ("cg.t_deg=0", "t_deg"), ("cg.bogus=1", "bogus"),
    ("cg.cluster_action=\"nope\"", "nope"), ("cg.n_clusters=-2", "n_clusters"),
    ("ppo.learning_rate=abc", "learning_rate"), ("ppo.learning_rate=0", "learning_rate"),
    ("ppo.learning_rate=-1e-3", "learning_rate"), ("ppo.learning_rate=nan", "learning_rate"),
    ("ppo.learning_rate=inf", "learning_rate"), ("ppo.n_epochs=2.5", "n_epochs"), ("ppo.n_epochs=abc", "n_epochs"),
    ("ppo.n_epochs=0", "n_epochs"), ("ppo.n_epochs=true", "n_epochs"), ("ppo.n_steps=0", "n_steps"),
    ("ppo.batch_size=1", "batch_size"), ("ppo.gamma=1.5", "gamma"), ("ppo.gamma=-0.1", "gamma"),
    ("ppo.gae_lambda=2", "gae_lambda"), ("ppo.clip_range=0", "clip_range"), ("ppo.clip_range=-0.2", "clip_range"),
    ("ppo.ent_coef=-0.01", "ent_coef"), ("ppo.vf_coef=-1", "vf_coef"), ("ppo.max_grad_norm=0", "max_grad_norm"),
    ("ppo.lr_final=0", "lr_final"), ("ppo.lr_final=1e-4", "lr_decay_end"), ("ppo.lr_decay_start=5", "lr_final"),
    ("ppo.lr_decay_end=-1", "lr_decay_end"), ("ppo.lr_decay_start=2.5", "lr_decay_start"),
    ("ppo.lr_decay_on_success=0.9", "lr_decay_on_success"), ("ppo.lr_decay_on_success=1.5", "lr_decay_on_success"),
    ("ppo.ent_final=-0.01", "ent_final"), ("ppo.ent_final=0.01", "lr_decay_end"),
    ("ppo.target_kl=0", "target_kl"), ("ppo.target_kl=-1", "target_kl"), ("ppo.n_epoch=3", "ppo.n_epoch"),
    ("ppo=3", "ppo"), ("cg=3", "cg"), ("policy=3", "policy"), ("policy=\"wide\"", "policy"),
    ("ppo.n_epochs.x=1", "not a section"), ("n_envs=0", "n_envs"), ("n_envs=2.5", "n_envs"), ("n_envs=true", "n_envs"),
    ("n_envs=100000000", "GiB"), ("eval_every=0", "eval_every"), ("eval_episodes=0", "eval_episodes"),
    ("checkpoint_every=0", "checkpoint_every"), ("torch_threads=0", "torch_threads"), ("env=\"hct\"", "conflicts"),
    ("seed=-5", "seed"), ("seed=3", "conflicts"), ("bogus=1", "bogus"), ("noequals", "key=value"),
]


@pytest.mark.parametrize("override, message", SET_CASES, ids=[c[0] for c in SET_CASES])
def test_bad_set_override(override, message, tmp_path, capsys):
    run = tmp_path / "run"
    code, err = run_cli(["train", "--env", "aii", "--episodes", 4, "--seed", 4, "--run-dir", run, "--set", override,
                         "--no-progress"], capsys)
    assert_one_line_error(code, err, message)
    assert not run.exists()


FLAG_CASES = [
    (["--seed", "-1"], "seed"), (["--seed", str(2**70)], "seed"), (["--seed", "zero"], "invalid int"),
    (["--episodes", "0"], "episodes"), (["--episodes", "-3"], "episodes"), (["--episodes", "2.5"], "invalid int"),
    (["--minutes", "0"], "minutes"), (["--minutes", "-1"], "minutes"), (["--minutes", "nan"], "minutes"),
    (["--minutes", "inf"], "minutes"), ([], "budget"), (["--env", "sc2", "--episodes", "4"], "invalid choice"),
]


@pytest.mark.parametrize("flags, message", FLAG_CASES, ids=[" ".join(c[0]) or "no-budget" for c in FLAG_CASES])
def test_bad_flag(flags, message, tmp_path, capsys):
    run = tmp_path / "run"
    env = [] if "--env" in flags else ["--env", "aii"]
    code, err = run_cli(["train", *env, *flags, "--run-dir", run, "--no-progress"], capsys)
    assert_one_line_error(code, err, message)
    assert not run.exists()


CONFIG_FILE_CASES = [
    ("directory", None, "directory"), ("missing", None, "No such file"), ("binary", b"\xff\xfe\x00\x01", "text"),
    ("invalid TOML", "seed = = 3", "TOML"), ("seed zero", 'seed = "zero"', "seed"), ("ppo number", "ppo = 3", "ppo"),
    ("cg number", "cg = 3", "cg"), ("n_epochs string", '[ppo]\nn_epochs = "four"', "n_epochs"),
    ("policy width", "[policy]\nwidth = -1", "width"), ("unknown section", "[bogus]\nx = 1", "bogus"),
]


@pytest.mark.parametrize("case, content, message", CONFIG_FILE_CASES, ids=[c[0] for c in CONFIG_FILE_CASES])
def test_bad_config_file(case, content, message, tmp_path, capsys):
    path = tmp_path / "config.toml"
    if case == "directory":
        path.mkdir()
    elif isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        path.write_text(content)
    run = tmp_path / "run"
    code, err = run_cli(["train", "--env", "aii", "--episodes", 4, "--config", path, "--run-dir", run], capsys)
    assert_one_line_error(code, err, message)
    assert not run.exists()


def test_run_dir_that_cannot_be_made(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("x")
    for run, message in ((afile, "is a file"), (afile / "below", "is a file"), (Path("/proc/cg_marl_run"), "cannot")):
        code, err = run_cli(["train", "--env", "aii", "--episodes", 4, "--run-dir", run, *sum(
            (["--set", s] for s in TINY), [])], capsys)
        assert_one_line_error(code, err, message)
    assert afile.read_text() == "x"


BASELINE_CASES = [
    (["baseline", "ippo", "--env", "aii", "--episodes", 1, "--set", "net.hidden=[]"], "hidden"),
    (["baseline", "ippo", "--env", "aii", "--episodes", 1, "--set", "net.hidden=3"], "hidden"),
    (["baseline", "ippo", "--env", "aii", "--episodes", 1, "--set", "net.hidden=[64, 0]"], "hidden"),
    (["baseline", "ippo", "--env", "aii", "--episodes", 1, "--set", "net.log_std_init=nan"], "log_std_init"),
    (["baseline", "ippo", "--env", "aii", "--episodes", 1, "--set", "net=3"], "net"),
    (["baseline", "ippo", "--env", "aii", "--episodes", 1, "--set", "env_kwargs=3"], "env_kwargs"),
    (["baseline", "ippo", "--env", "aii", "--episodes", 1, "--set", "method=\"mappo\""], "conflicts"),
    (["baseline", "ippo", "--env", "aii", "--episodes", 1, "--set", "ppo.gamma=2"], "gamma"),
    (["baseline", "random", "--env", "aii", "--resume"], "nothing to resume"),
    (["baseline", "ippo", "--env", "hct", "--episodes", 1, "--set", "env_kwargs={dim=2.0}"], "dim"),
]


@pytest.mark.parametrize("args, message", BASELINE_CASES, ids=[str(i) for i in range(len(BASELINE_CASES))])
def test_bad_baseline_input(args, message, tmp_path, capsys):
    run = tmp_path / "run"
    code, err = run_cli([*args, "--run-dir", run, "--no-progress"], capsys)
    assert_one_line_error(code, err, message)
    assert not run.exists()


# ------------------------------------------------------------------------------------------ existing runs
@pytest.fixture(scope="module")
def good_run(tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("battery") / "run"
    train(load_config("aii", None, TINY, seed=0, episodes=4), run, progress=False)
    return run


def _rewrite_zip(path: Path, replace: dict[str, bytes | None]) -> None:
    with zipfile.ZipFile(path) as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    for name, data in replace.items():
        if data is None:
            entries.pop(name, None)
        else:
            entries[name] = data
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in entries.items():
            archive.writestr(name, data)


def _edit_config(run: Path, edit) -> None:
    cfg = json.loads((run / "config.json").read_text())
    edit(cfg)
    (run / "config.json").write_text(json.dumps(cfg))


DAMAGE = {
    "config null": lambda r: (r / "config.json").write_text("null"),
    "config list": lambda r: (r / "config.json").write_text("[1, 2]"),
    "config empty object": lambda r: (r / "config.json").write_text("{}"),
    "config invalid JSON": lambda r: (r / "config.json").write_text("{not json"),
    "config binary": lambda r: (r / "config.json").write_bytes(b"\xff\xfe\x00"),
    "config ppo number": lambda r: _edit_config(r, lambda c: c.__setitem__("ppo", 3)),
    "config policy list": lambda r: _edit_config(r, lambda c: c.__setitem__("policy", [1])),
    "config cg string": lambda r: _edit_config(r, lambda c: c.__setitem__("cg", "x")),
    "config seed string": lambda r: _edit_config(r, lambda c: c.__setitem__("seed", "zero")),
    "config gamma out of range": lambda r: _edit_config(r, lambda c: c["ppo"].__setitem__("gamma", 7)),
    "config unknown key": lambda r: _edit_config(r, lambda c: c.__setitem__("bogus", 1)),
    "config another width": lambda r: _edit_config(r, lambda c: c["policy"].__setitem__("width", 32)),
    "no config": lambda r: (r / "config.json").unlink(),
    "no checkpoints": lambda r: shutil.rmtree(r / "checkpoints"),
    "state invalid JSON": lambda r: (r / "checkpoints" / "best" / "state.json").write_text("{"),
    "state null": lambda r: (r / "checkpoints" / "best" / "state.json").write_text("null"),
    "state without graph init": lambda r: (r / "checkpoints" / "best" / "state.json").write_text(
        json.dumps({k: v for k, v in json.loads((r / "checkpoints" / "best" / "state.json").read_text()).items()
                    if k != "graph_init"})),
    "model truncated": lambda r: (r / "checkpoints" / "best" / "model.zip").write_bytes(
        (r / "checkpoints" / "best" / "model.zip").read_bytes()[:500]),
    "model not a zip": lambda r: (r / "checkpoints" / "best" / "model.zip").write_text("hello"),
    "model without weights": lambda r: _rewrite_zip(r / "checkpoints" / "best" / "model.zip", {"policy.pth": None}),
    "model weights garbage": lambda r: _rewrite_zip(r / "checkpoints" / "best" / "model.zip",
                                                    {"policy.pth": b"garbage"}),
    "model optimiser pickle": lambda r: _rewrite_zip(r / "checkpoints" / "best" / "model.zip",
                                                     {"policy.optimizer.pth": b"cos\nsystem\n(S'true'\ntR."}),
}
"""Damage done to a copy of a good run; ``cg-agent evaluate`` on it must fail clearly and change nothing."""


@pytest.mark.parametrize("damage", list(DAMAGE))
def test_evaluate_a_damaged_run(damage, good_run, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(good_run, run)
    DAMAGE[damage](run)
    before = snapshot(run)
    code, err = run_cli(["evaluate", run, "--episodes", 2], capsys)
    assert_one_line_error(code, err, "")
    assert snapshot(run) == before


def test_resume_a_damaged_run(good_run, tmp_path, capsys):
    for damage in ("config empty object", "config ppo number", "no checkpoints", "config another width"):
        run = tmp_path / damage.replace(" ", "_")
        shutil.copytree(good_run, run)
        DAMAGE[damage](run)
        shutil.rmtree(run / "checkpoints" / "best", ignore_errors=True)
        if (run / "checkpoints" / "latest").exists() and damage != "no checkpoints":
            shutil.rmtree(run / "checkpoints" / "latest")
            shutil.copytree(good_run / "checkpoints" / "latest", run / "checkpoints" / "latest")
        before = snapshot(run)
        code, err = run_cli(["train", "--resume", "--run-dir", run, "--episodes", 8, "--no-progress"], capsys)
        assert_one_line_error(code, err, "")
        assert snapshot(run) == before, damage


def _existing_cases(run: Path, tmp: Path) -> list[tuple[list, str]]:
    afile = tmp / "afile"
    afile.write_text("x")
    return [
        (["train", "--env", "aii", "--episodes", 4, "--run-dir", run], "already exists"),
        (["train", "--env", "hct", "--resume", "--run-dir", run], "aii"),
        (["train", "--resume", "--run-dir", run, "--episodes", 0], "episodes"),
        (["train", "--resume", "--run-dir", run, "--minutes", -1], "minutes"),
        (["train", "--resume"], "--run-dir"),
        (["train", "--resume", "--run-dir", run, "--set", "ppo.n_epochs=2"], "--set ppo.n_epochs=2 would change it"),
        (["train", "--resume", "--run-dir", run, "--config", "hct_t15"], "--config hct_t15"),
        (["train", "--resume", "--run-dir", run, "--seed", 3], "--seed 3"),
        (["train", "--resume", "--run-dir", tmp / "missing"], "does not exist"),
        (["train", "--resume", "--run-dir", afile], "not a directory"),
        (["baseline", "ippo", "--env", "aii", "--resume", "--run-dir", run], "cg_marl"),
        (["evaluate", run, "--episodes", 0], "episodes"),
        (["evaluate", run, "--episodes", -1], "episodes"),
        (["evaluate", run, "--checkpoint", "worst"], "invalid choice"),
        (["evaluate", tmp / "missing"], "does not exist"),
        (["evaluate", afile], "not a directory"),
        (["render", run, "--gif", tmp / "no" / "such" / "dir" / "ep.gif"], "does not exist"),
        (["dashboard", run, "--png", tmp], "directory"),
        (["compare", run, "--out", afile], "is a file"),
        (["compare", tmp / "missing", "--out", tmp / "cmp"], "missing"),
    ]


def test_bad_commands_on_an_existing_run(good_run, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(good_run, run)
    before = snapshot(run)
    cases = _existing_cases(run, tmp_path)
    for args, message in cases:
        code, err = run_cli(args, capsys)
        assert code == 2, args
        assert_one_line_error(code, err, message)
        assert snapshot(run) == before, args


# ------------------------------------------------------------------------------------------ envs and cores
def _env(name: str):
    from cg_envs import aii_v0, hct_v0

    module = aii_v0 if name == "aii" else hct_v0
    env = module.parallel_env(**({"n_hunters": 6, "n_invaders": 2, "n_landmarks": 3} if name == "aii"
                                 else {"n_workers": 10, "n_cargos": 2}))
    env.reset(seed=0)
    return env


BAD_ACTIONS = {
    "nan": lambda d: np.full(d, np.nan), "inf": lambda d: np.full(d, np.inf), "-inf": lambda d: np.full(d, -np.inf),
    "too long": lambda d: np.zeros(d + 1), "2-D": lambda d: np.zeros((1, d)), "scalar": lambda d: np.float64(0.5),
    "strings": lambda d: np.array(["a"] * d), "complex": lambda d: np.zeros(d, complex),
    "bool": lambda d: np.ones(d, bool), "None": lambda d: None, "ragged": lambda d: [[0.0], [0.0, 1.0]],
    "object": lambda d: np.array([object()] * d),
}


@pytest.mark.parametrize("name", ["aii", "hct"])
@pytest.mark.parametrize("bad", list(BAD_ACTIONS))
def test_parallel_env_bad_action(name, bad):
    env = _env(name)
    state = env.state().copy()
    d = env.sim.act_dim
    actions = {a: np.zeros(d) for a in env.agents}
    victim = env.agents[2]
    actions[victim] = BAD_ACTIONS[bad](d)
    with pytest.raises(ValueError, match=victim):
        env.step(actions)
    np.testing.assert_array_equal(env.state(), state)
    env.step({a: np.zeros(d) for a in env.agents})


@pytest.mark.parametrize("name", ["aii", "hct"])
@pytest.mark.parametrize("bad", ["nan", "bool", "too long", "strings", "None"])
def test_aec_env_bad_action(name, bad):
    from cg_envs import aii_v0, hct_v0

    module = aii_v0 if name == "aii" else hct_v0
    env = module.env(**({"n_hunters": 6, "n_invaders": 2, "n_landmarks": 3} if name == "aii"
                        else {"n_workers": 10, "n_cargos": 2}))
    env.reset(seed=0)
    d = env.unwrapped.sim.act_dim
    env.step(np.zeros(d))
    victim = env.agent_selection
    with pytest.raises(ValueError, match=victim):
        env.step(BAD_ACTIONS[bad](d))
    assert env.agent_selection == victim
    while env.agent_selection != env.possible_agents[0]:  # the rest of the turn, then one more step
        env.step(np.zeros(d))
    assert env.unwrapped.sim.t[0] == 1


@pytest.mark.parametrize("name", ["aii", "hct"])
@pytest.mark.parametrize("bad", [{}, "not a dict", [0.0], {"intruder": np.zeros(2)}])
def test_parallel_env_bad_action_dict(name, bad):
    env = _env(name)
    state = env.state().copy()
    with pytest.raises(ValueError):
        env.step(bad)
    np.testing.assert_array_equal(env.state(), state)


CORE_CALLS = {
    "reset_slots out of range": lambda s: s.reset_slots([0, s.n_envs]),
    "reset_slots negative": lambda s: s.reset_slots([-1]),
    "reset_slots repeated": lambda s: s.reset_slots([1, 1]),
    "reset_slots short mask": lambda s: s.reset_slots(np.array([True, False])),
    "reset_slots float": lambda s: s.reset_slots(np.array([0.0])),
    "reset_slots 2-D": lambda s: s.reset_slots([[0, 1]]),
    "seed_slots negative": lambda s: s.seed_slots([1, 2, -1]),
    "seed_slots short": lambda s: s.seed_slots([1]),
    "seed_slots string": lambda s: s.seed_slots([1, "2", 3]),
    "seed negative": lambda s: s.seed(-1),
    "seed string": lambda s: s.seed("x"),
    "seed bool": lambda s: s.seed(True),
    "seed float": lambda s: s.seed(1.5),
    "step wrong shape": lambda s: s.step(np.zeros((s.n_envs, s.n_agents))),
    "step bool": lambda s: s.step(np.zeros((s.n_envs, s.n_agents, s.act_dim), bool)),
    "step complex": lambda s: s.step(np.zeros((s.n_envs, s.n_agents, s.act_dim), complex)),
    "step nan": lambda s: s.step(np.full((s.n_envs, s.n_agents, s.act_dim), np.nan)),
}


@pytest.mark.parametrize("name", ["aii", "hct"])
@pytest.mark.parametrize("call", list(CORE_CALLS))
def test_core_bad_call_changes_nothing(name, call):
    from cg_envs import get_entry

    sim = get_entry(name).load_sim_cls()(None, 3)
    sim.reset(seed=0)
    state, t = sim.state().copy(), sim.t.copy()
    rngs = [r.bit_generator.state for r in sim.rngs]
    with pytest.raises(ValueError):
        CORE_CALLS[call](sim)
    np.testing.assert_array_equal(sim.state(), state)
    np.testing.assert_array_equal(sim.t, t)
    assert [r.bit_generator.state for r in sim.rngs] == rngs
    sim.step(np.zeros((3, sim.n_agents, sim.act_dim)))


CONSTRUCTORS = {
    "aii config int": lambda: _sim("aii")(3), "aii config list": lambda: _sim("aii")([1]),
    "aii config bad key": lambda: _sim("aii")({"bogus": 1}),
    "aii config bad value": lambda: _sim("aii")({"n_hunters": 0}),
    "hct dim float": lambda: _sim("hct")({"dim": 2.0}), "hct dim string": lambda: _sim("hct")({"dim": "2"}),
    "hct dim 4": lambda: _sim("hct")({"dim": 4}), "aii n_envs 0": lambda: _sim("aii")(None, 0),
    "aii n_envs float": lambda: _sim("aii")(None, 2.5), "aii n_envs bool": lambda: _sim("aii")(None, True),
    "aii n_envs 1e8": lambda: _sim("aii")(None, 100_000_000), "hct n_envs 1e8": lambda: _sim("hct")(None, 100_000_000),
    "cg vec env seed -1": lambda: _cg_vec_env().seed(-1), "cg vec env seed str": lambda: _cg_vec_env().seed("a"),
    "agent vec env seed -1": lambda: _agent_vec_env().seed(-1),
}


def _sim(name: str):
    from cg_envs import get_entry

    return get_entry(name).load_sim_cls()


def _cg_vec_env():
    from cg_agent.cg_vec_env import CGVecEnv

    return CGVecEnv(n_envs=2)


def _agent_vec_env():
    from baselines.agent_vec_env import AgentVecEnv

    return AgentVecEnv("aii", n_envs=1)


@pytest.mark.parametrize("case", list(CONSTRUCTORS))
def test_bad_construction(case):
    with pytest.raises(ValueError):
        CONSTRUCTORS[case]()


def test_battery_size(tmp_path):
    """Count the bad inputs this battery tries (``pytest -s`` prints the figure)."""
    counts = {
        "--set overrides": len(SET_CASES), "flags": len(FLAG_CASES), "config files": len(CONFIG_FILE_CASES),
        "run dirs that cannot be made": 3, "baseline inputs": len(BASELINE_CASES),
        "damaged runs (evaluate)": len(DAMAGE), "damaged runs (resume)": 4,
        "bad commands on a run": len(_existing_cases(tmp_path / "r", tmp_path)),
        "parallel-env actions": 2 * len(BAD_ACTIONS), "AEC actions": 2 * 5, "action dicts": 2 * 4,
        "core calls": 2 * len(CORE_CALLS), "constructors": len(CONSTRUCTORS),
    }
    total = sum(counts.values())
    print(f"\nbad-input battery: {total} inputs ({', '.join(f'{k} {v}' for k, v in counts.items())})")
    assert total >= 200
