"""The embedded presets: ``--config NAME``, the ``aii_small`` demo of the README's main job, ``train --gif``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cg_agent.run_setting import ADDED_FIELDS
from cg_agent.train_config import config_file, load_config, preset_help, preset_names

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_presets_are_the_embedded_configs():
    assert {"aii", "hct", "aii_small"} <= set(preset_names())
    assert config_file(None, "aii_small").name == "aii_small.toml" and config_file(None, "aii_small").is_file()
    assert config_file("hct", None) == config_file(None, "hct")


def test_the_env_defaults_are_the_papers_setting():
    """``--env aii`` and ``--env hct``: K = 6 in both, AII at t_deg = 5 on the +1 / -1 reward, HCT at t_deg = 25,
    and the paper's ``src == dst`` no-op in both (the dataclass default stays the explicit one)."""
    aii, hct = load_config("aii", None), load_config("hct", None)
    assert (aii.cg["n_clusters"], aii.cg["t_deg"], aii.cg["env_kwargs"]) == (6, 5, {"reward_mode": "sparse"})
    assert (hct.cg["n_clusters"], hct.cg["t_deg"]) == (6, 25)
    assert aii.policy.noop == hct.policy.noop == "self_move"
    assert load_config(None, "aii_small").policy.noop == "explicit"


def test_aii_small_is_a_labelled_demo():
    cfg = load_config(None, "aii_small")
    assert cfg.env == "aii" and cfg.episodes == 20_000
    assert cfg.cg["env_kwargs"] == dict(n_hunters=6, n_invaders=2, n_landmarks=3, reward_mode="intercept_bonus")
    assert cfg.cg["n_clusters"] == 2
    text = config_file(None, "aii_small").read_text()
    assert text.startswith("# DEMO PRESET, not the paper's setting")
    # the command line still wins over the preset
    assert load_config(None, "aii_small", ["cg.n_clusters=3"], episodes=5).episodes == 5


def test_help_lists_every_preset_with_its_label(capsys):
    """``--help`` names each embedded preset and labels the ones whose first line marks them as not the paper's."""
    from cg_agent.cli import main

    listed = dict((part.split(" (")[0], part) for part in preset_help().split(", "))
    assert set(listed) == set(preset_names())
    assert listed["aii_small"] == "aii_small (a demo)" and listed["hct_entdecay"] == "hct_entdecay (an addition)"
    assert listed["aii"] == "aii" and listed["hct"] == "hct" and listed["hct_t15"] == "hct_t15"
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    shown = " ".join(capsys.readouterr().out.split())  # argparse wraps the help text
    assert all(part in shown for part in listed.values())


def test_a_file_wins_over_a_preset_name_and_env_is_needed_somewhere(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    Path("aii_small").write_text('env = "hct"\n')  # a file of that name in the working directory
    assert load_config(None, "aii_small").env == "hct"
    Path("noenv.toml").write_text("seed = 3\n")
    with pytest.raises(ValueError, match="names no env"):
        load_config(None, "noenv.toml")
    assert load_config("aii", "noenv.toml").seed == 3
    with pytest.raises(ValueError, match="--env"):
        load_config(None, None)


def test_train_a_preset_then_write_a_gif(tmp_path, monkeypatch, capsys):
    """``cg-agent train --config aii_small --gif``, shrunk to one tiny update: the run lands in
    ``runs/aii_small/cg_marl/seed0`` and the GIF of one evaluation episode is written from its best checkpoint."""
    from cg_agent.cli import main

    monkeypatch.chdir(tmp_path)
    gif = tmp_path / "demo.gif"
    argv = ["train", "--config", "aii_small", "--episodes", "1", "--no-progress", "--gif", str(gif),
            "--set", "n_envs=4", "--set", "ppo.batch_size=84", "--set", "eval_episodes=4",
            "--set", "cg.env_kwargs.max_cycles=12"]  # short episodes: a short GIF
    assert main(argv) == 0
    out = capsys.readouterr().out
    run = Path("runs/aii_small/cg_marl/seed0")
    env_kwargs = json.loads((run / "config.json").read_text())["cg"]["env_kwargs"]
    assert env_kwargs["n_hunters"] == 6 and env_kwargs["max_cycles"] == 12
    assert f"GIF written to {gif} (evaluation episode" in out
    from PIL import Image

    with Image.open(gif) as image:
        assert image.format == "GIF" and image.n_frames > 5


def _recorded_and_preset(results: str, preset: str, seed: int) -> tuple[dict, dict]:
    """A committed run's ``config.json`` (fields added since it was made read as ``run_setting`` reads them) and
    what ``--config PRESET --seed SEED`` resolves to with that run's budget."""
    recorded = json.loads((Path(__file__).parents[1] / results / f"seed{seed}" / "config.json").read_text())
    for key, value in ADDED_FIELDS.items():
        section, name = key.split(".")
        recorded[section].setdefault(name, value)
    return recorded, load_config(None, preset, seed=seed, minutes=recorded["minutes"]).to_dict()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_hct_entdecay_is_the_recorded_addition_runs(seed):
    """``--config hct_entdecay`` resolves to the config of each committed entropy-decay run (but its budget and
    seed), so the three seeds in ``results/hct/cg_marl_entdecay_t25/`` are one flag away; it is labelled."""
    recorded, preset = _recorded_and_preset("results/hct/cg_marl_entdecay_t25", "hct_entdecay", seed)
    assert preset == recorded
    assert preset["ppo"]["ent_final"] == 0.005 and preset["ppo"]["ent_coef"] == 0.05
    assert config_file(None, "hct_entdecay").read_text().startswith("# ADDITION PRESET, not the paper's setting")
    # everything but the decay and the no-op encoding of the runs is the paper-setting default of hct
    default = load_config("hct", None, seed=seed, minutes=recorded["minutes"]).to_dict()
    decay = {"ent_final", "lr_decay_on_success", "lr_decay_start", "lr_decay_end"}
    assert {k: v for k, v in preset["ppo"].items() if k not in decay} == \
        {k: v for k, v in default["ppo"].items() if k not in decay}
    assert (preset["policy"]["noop"], default["policy"]["noop"]) == ("explicit", "self_move")
    assert {**preset, "ppo": None, "policy": None} == {**default, "ppo": None, "policy": None}
    assert {**preset["policy"], "noop": None} == {**default["policy"], "noop": None}


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_hct_t15_is_the_recorded_paper_setting_runs(seed):
    """``--config hct_t15`` resolves to the config of each committed t_deg = 15 run (but its budget), the three
    seeds that met the paper's 99.71% (``results/hct/cg_marl_ent05_t15/``), explicit no-op included."""
    recorded, preset = _recorded_and_preset("results/hct/cg_marl_ent05_t15", "hct_t15", seed)
    assert preset == recorded


def test_a_config_file_can_start_from_a_base(tmp_path):
    """``base = NAME`` starts from an embedded preset or a file next to it; the file's keys win, tables merge."""
    mine = tmp_path / "mine.toml"
    mine.write_text('base = "hct"\nenv = "hct"\n[ppo]\nn_epochs = 8\n')
    cfg, hct = load_config(None, str(mine)).to_dict(), load_config("hct").to_dict()
    assert cfg["ppo"]["n_epochs"] == 8 and cfg["ppo"]["ent_coef"] == hct["ppo"]["ent_coef"]
    assert {k: v for k, v in cfg.items() if k != "ppo"} == {k: v for k, v in hct.items() if k != "ppo"}
    # a chain of files, relative to each other; the nearest file wins, then --set over all of them
    (tmp_path / "sub").mkdir()
    top = tmp_path / "sub" / "top.toml"
    top.write_text('base = "../mine.toml"\n[ppo]\nn_epochs = 2\n[cg]\nt_deg = 15\n')
    cfg = load_config(None, str(top), ["cg.n_clusters=4"]).to_dict()
    assert (cfg["ppo"]["n_epochs"], cfg["cg"]["t_deg"], cfg["cg"]["n_clusters"]) == (2, 15, 4)
    assert cfg["cg"]["head_start_moves"] == hct["cg"]["head_start_moves"]
    assert "base" not in cfg


def test_the_derived_presets_name_only_what_they_change():
    """``hct_t15`` and ``hct_entdecay`` are ``hct`` plus their own lines, so they cannot drift from it."""
    hct = load_config("hct").to_dict()
    t15 = load_config(None, "hct_t15").to_dict()
    assert t15["cg"] == {**hct["cg"], "t_deg": 15}
    assert t15["ppo"] == {**hct["ppo"], "n_steps": 21, "batch_size": 1344}
    assert t15["policy"] == {**hct["policy"], "noop": "explicit"}  # the encoding of its committed seeds
    assert config_file(None, "hct_t15").read_text().count("\n") < 20


@pytest.mark.parametrize("text, match", [
    ('base = 3\n', "base must be a file path or a preset name"),
    ('base = ""\n', "base must be a file path or a preset name"),
    ('base = "no_such_preset"\n',
     r"neither a file next to it nor an embedded preset \(aii, aii_bonus \(an addition\), "
     r"aii_intercept_first \(an addition\), aii_small"),
    ('base = "loop.toml"\n', "in a cycle"),
    ('base = "broken.toml"\n', "broken.toml is not valid TOML"),
])
def test_a_bad_base_is_a_clear_error(tmp_path, text, match):
    (tmp_path / "loop.toml").write_text('base = "mine.toml"\n')
    (tmp_path / "broken.toml").write_text("[ppo\n")
    mine = tmp_path / "mine.toml"
    mine.write_text('env = "hct"\n' + text)
    with pytest.raises(ValueError, match=match):
        load_config(None, str(mine))


def _check_recorded_addition(name: str, results: str, changed: dict[str, set[str]]):
    """Check that ``--config NAME`` resolves to every committed run's ``config.json`` under ``results`` (but its
    seed and budget), is labelled as an addition, and equals aii's default but for the keys in ``changed``
    (section -> keys). Returns the preset as resolved for the last run."""
    runs = sorted((Path(__file__).parents[1] / results).glob("seed*/config.json"))
    assert runs
    for run in runs:
        recorded = json.loads(run.read_text())
        preset = load_config(None, name, seed=recorded["seed"], episodes=recorded["episodes"])
        assert preset.to_dict() == recorded
    assert config_file(None, name).read_text().startswith("# ADDITION PRESET, not the paper's")
    default = load_config("aii", None, seed=recorded["seed"], episodes=recorded["episodes"]).to_dict()
    for section, keys in changed.items():
        ours = {k: v for k, v in preset.to_dict()[section].items() if k not in keys}
        assert ours == {k: v for k, v in default[section].items() if k not in keys}
    assert {**preset.to_dict(), "cg": None, "ppo": None} == {**default, "cg": None, "ppo": None}
    return preset


def test_aii_intercept_first_is_the_recorded_addition_run():
    """``--config aii_intercept_first`` resolves to the committed head-start-prior run's config (but its seed),
    so ``results/aii/cg_marl_hsonly/`` is one flag away; it is labelled, and it is aii's default but for its
    additions and the rollout shape that fits their 15-decision episodes."""
    changed = {"cg": {"t_deg", "head_start_dst", "head_start_noop"}, "ppo": {"n_steps", "batch_size"}}
    preset = _check_recorded_addition("aii_intercept_first", "results/aii/cg_marl_hsonly", changed)
    cg = preset.cg_config()
    assert (cg.t_deg, cg.head_start_dst, cg.head_start_noop) == (140, ("invader",), False)


def test_aii_bonus_is_the_recorded_addition_run():
    """``--config aii_bonus`` resolves to the committed runs' config (but their seed and budget), so
    ``results/aii/cg_marl_bonus_ent01/`` is one flag away; it is labelled, and it is aii's default but for the
    reference code's reward and entropy coefficient."""
    changed = {"cg": {"env_kwargs"}, "ppo": {"ent_coef"}}
    preset = _check_recorded_addition("aii_bonus", "results/aii/cg_marl_bonus_ent01", changed)
    assert preset.cg["env_kwargs"] == {"reward_mode": "intercept_bonus"} and preset.ppo.ent_coef == 0.01
