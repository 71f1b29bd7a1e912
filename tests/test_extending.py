"""A third benchmark and a third method plug in without touching the package (docs/extending.md)."""

from __future__ import annotations

import json
from importlib import metadata
from pathlib import Path

import pytest

from cg_agent import methods
from cg_agent.cli import main
from cg_envs import REGISTRY, register_env, unregister_env

ROOT = Path(__file__).resolve().parents[1]
SMALL_AII = [
    "--set", 'cg.env_kwargs={n_hunters=6, n_invaders=2, n_landmarks=3, reward_mode="sparse"}', "--set", "n_envs=4",
    "--set", "ppo.n_steps=8", "--set", "ppo.batch_size=16", "--set", "ppo.n_epochs=1", "--set", "eval_episodes=4",
    "--set", "eval_every=1", "--set", "checkpoint_every=1",
]


@pytest.fixture
def rendezvous():
    """The tiny third benchmark of tests/third_env.py, registered for one test."""
    from tests.third_env import ENTRY

    register_env("rendezvous", ENTRY)
    yield "rendezvous"
    unregister_env("rendezvous")


@pytest.fixture
def stock_method(monkeypatch):
    """The worked example of examples/stock_policy_method.py, registered in this process for one test."""
    monkeypatch.syspath_prepend(str(ROOT / "examples"))
    from stock_policy_method import STOCK_MLP

    methods.register_method(STOCK_MLP)
    yield STOCK_MLP
    methods.unregister_method(STOCK_MLP.name)


def test_a_third_env_runs_the_cg_env(rendezvous):
    from cg_agent.cg_core import CGConfig
    from cg_agent.cg_env import CGEnv
    from cg_agent.env_specs import cg_env_names

    assert rendezvous in cg_env_names()
    env = CGEnv(CGConfig(env=rendezvous))
    assert env.config.n_clusters == 2 and env.config.t_deg == 5  # the spec's defaults
    obs, _ = env.reset(seed=0)
    assert obs["targets"].shape == (1, 2 + 2) and obs["agents"].shape == (4, 4 + 1)
    total, ended, steps = 0.0, False, 0
    while not ended:
        obs, reward, ended, truncated, _ = env.step(env.action_space.sample())
        total, steps = total + reward, steps + 1
        assert not truncated
    assert total in (1.0, -1.0) and steps <= 30


def test_a_third_env_trains_one_update(rendezvous, tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["train", "--env", rendezvous, "--episodes", "4", "--run-dir", str(run), "--no-progress"]) == 0
    summary = json.loads((run / "summary.json").read_text())
    assert summary["env"] == rendezvous and summary["updates"] >= 1 and summary["method"] == "cg_marl"
    assert main(["evaluate", str(run), "--episodes", "3"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["env"] == rendezvous and out["episodes"] == 3


def test_an_unregistered_env_is_refused(tmp_path, capsys):
    assert "rendezvous" not in REGISTRY
    with pytest.raises(SystemExit) as exc:
        main(["train", "--env", "rendezvous", "--episodes", "4", "--run-dir", str(tmp_path / "r")])
    assert exc.value.code == 2 and "invalid choice: 'rendezvous'" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_register_env_checks_its_input():
    from tests.third_env import ENTRY

    with pytest.raises(ValueError, match="already registered"):
        register_env("aii", ENTRY)
    with pytest.raises(ValueError, match="lower-case"):
        register_env("Bad Name", ENTRY)
    with pytest.raises(ValueError, match="must be an EnvEntry"):
        register_env("x", {"module": "m"})


def test_a_third_method_runs_through_every_command(stock_method, tmp_path, capsys):
    run = tmp_path / "stock"
    argv = ["train", "--method", stock_method.name, "--env", "aii", "--episodes", "8", "--run-dir", str(run),
            "--no-progress", *SMALL_AII]
    assert main(argv) == 0
    config = json.loads((run / "config.json").read_text())
    summary = json.loads((run / "summary.json").read_text())
    assert config["method"] == summary["method"] == stock_method.name
    # the model is SB3's stock policy, not CG-MARL's attention policy
    _, model, _ = stock_method.replay_graph(run, "best")
    assert type(model.policy).__name__ == "MultiInputActorCriticPolicy"
    # resume finds the method from config.json
    assert main(["train", "--resume", "--run-dir", str(run), "--episodes", "16", "--no-progress"]) == 0
    assert json.loads((run / "summary.json").read_text())["episodes"] >= 16
    capsys.readouterr()
    assert main(["evaluate", str(run), "--episodes", "2"]) == 0
    assert json.loads(capsys.readouterr().out.strip())["episodes"] == 2
    assert main(["render", str(run), "--gif", str(tmp_path / "s.gif")]) == 0
    assert (tmp_path / "s.gif").stat().st_size > 0
    assert main(["compare", str(run), "--out", str(tmp_path / "cmp")]) == 0
    assert stock_method.name in (tmp_path / "cmp" / "comparison.md").read_text()
    capsys.readouterr()
    assert main(["methods"]) == 0
    assert stock_method.name in capsys.readouterr().out


def test_a_method_is_found_through_its_entry_point(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "examples"))
    ep = metadata.EntryPoint("cg_stock_mlp", "stock_policy_method:STOCK_MLP", methods.ENTRY_POINT_GROUP)
    bad = metadata.EntryPoint("not_a_method", "stock_policy_method:make_stock_model", methods.ENTRY_POINT_GROUP)
    real = methods._entry_points
    monkeypatch.setattr(methods, "_entry_points", lambda: {**real(), ep.name: ep, bad.name: bad})
    monkeypatch.setattr(methods, "_LOADED", {})
    assert "cg_stock_mlp" in methods.method_names()
    assert methods.get_method("cg_stock_mlp").summary.startswith("example")
    with pytest.raises(ValueError, match="is not a Method named 'not_a_method'"):
        methods.get_method("not_a_method")
    with pytest.raises(ValueError, match=r"unknown method 'nope'; known: \['cg_marl', 'cg_stock_mlp'"):
        methods.get_method("nope")


def test_the_baselines_are_installed_methods():
    """They come from this distribution's entry points, as a third-party method would."""
    names = {ep.name for ep in metadata.entry_points(group=methods.ENTRY_POINT_GROUP)}
    assert {"ippo", "ippo_independent", "mappo", "random", "random_cg", "scripted", "scripted_cg"} <= names
    learns = {name: methods.get_method(name).learns for name in names}
    assert learns == {"ippo": True, "ippo_independent": True, "mappo": True, "random": False, "random_cg": False,
                      "scripted": False, "scripted_cg": False}


def test_cg_method_checks_its_config_class():
    from dataclasses import dataclass

    from cg_agent.method_cg import cg_method
    from cg_agent.train_config import TrainConfig

    @dataclass
    class NoName(TrainConfig):
        pass

    with pytest.raises(ValueError, match="needs a field method: str = 'x'"):
        cg_method("x", "x", config_cls=NoName)
