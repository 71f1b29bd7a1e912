"""A light core: the package metadata, what works without torch, and the hint a missing extra gives.

The fresh-venv check (``pip install .`` with no extras, then the envs and the CLI) is ``.ci/core_only.py``,
run by ``.ci/run``; here a subprocess hides the heavy modules from an interpreter instead.
"""

from __future__ import annotations

import re
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import pytest

from cg_agent.cli import EXTRA_OF_MODULE, missing_extra

ROOT = Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
HEAVY = ["torch", "stable_baselines3", "matplotlib", "imageio", "PIL", "tensorboard", "tqdm", "supersuit"]


def _name(requirement: str) -> str:
    return re.split(r"[\s<>=!~\[;]", requirement, maxsplit=1)[0].lower()


def test_core_dependencies_are_numpy_gymnasium_pettingzoo():
    assert sorted(_name(r) for r in PROJECT["dependencies"]) == ["gymnasium", "numpy", "pettingzoo"]


def test_torch_has_a_lower_bound_and_no_upper_bound():
    extras = PROJECT["optional-dependencies"]
    torch_reqs = [r for reqs in extras.values() for r in reqs if _name(r) == "torch"]
    assert torch_reqs == ["torch>=2.8"]  # only in the agent extra; CI's pin lives in .ci/constraints.txt
    assert "torch>=2.8" in extras["agent"]
    assert "torch==" in (ROOT / ".ci" / "constraints.txt").read_text()


def test_every_extra_the_cli_names_exists():
    extras = PROJECT["optional-dependencies"]
    for module, extra in EXTRA_OF_MODULE.items():
        assert extra in extras, (module, extra)
        # the extra (or one it includes) installs the distribution of that module
        closure = set(extras[extra])
        for req in list(closure):
            inner = re.fullmatch(r"cg-marl\[(.*)\]", req)
            if inner:
                closure |= {r for e in inner.group(1).split(",") for r in extras[e]}
        dist = {"PIL": "pillow", "stable_baselines3": "stable-baselines3"}.get(module, module)
        assert dist in {_name(r) for r in closure}, (module, extra)


def run_without(modules: list[str], code: str) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter in which importing any of ``modules`` fails as if not installed."""
    prelude = f"import sys\nfor _m in {modules!r}:\n    sys.modules[_m] = None\n"
    return subprocess.run([sys.executable, "-c", prelude + textwrap.dedent(code)], capture_output=True, text=True,
                          timeout=300, cwd=ROOT)


def test_envs_gymnasium_ids_and_rollout_work_without_torch():
    proc = run_without(HEAVY, """
        import numpy as np
        import gymnasium
        import cg_envs
        from cg_envs import aii_v0, hct_v0
        from cg_agent.cli import main

        for module in (aii_v0, hct_v0):
            env = module.parallel_env(render_mode="rgb_array")
            env.reset(seed=0)
            while env.agents:
                env.step({a: env.action_space(a).sample() for a in env.agents})
            try:  # frames are drawn with Pillow (the render extra) or, if it is missing, refused with a hint
                assert env.render().dtype == np.uint8
            except ImportError as exc:
                assert "pillow" in str(exc).lower(), exc
        env = gymnasium.make("cg_agent/HCT-CG-v0")
        env.reset(seed=0)
        env.step(env.action_space.sample())
        assert main(["rollout", "--env", "hct", "--episodes", "2"]) == 0
        assert "torch" not in [m for m, v in sys.modules.items() if v is not None]
        print("ok")
    """)
    assert proc.returncode == 0 and proc.stdout.strip().endswith("ok"), proc.stderr
    assert '"success_rate": 1.0' in proc.stdout


@pytest.mark.parametrize(
    "hidden, argv, extra",
    [
        (["torch"], ["train", "--env", "aii", "--episodes", "1"], "agent"),
        (["stable_baselines3"], ["evaluate", "runs/none"], None),  # a missing run is reported before any import
        (["imageio"], ["rollout", "--episodes", "1", "--gif", "GIF"], "render"),
    ],
)
def test_a_missing_extra_is_named(hidden, argv, extra, tmp_path):
    argv = [str(tmp_path / "x.gif") if a == "GIF" else a for a in argv]
    proc = run_without(hidden, f"""
        from cg_agent.cli import main
        sys.exit(main({argv!r}))
    """)
    assert proc.returncode == 2, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    if extra is not None:
        assert f'pip install "cg-marl[{extra}]"' in proc.stderr and hidden[0] in proc.stderr


def test_missing_extra_hint():
    assert "'agent' extra" in missing_extra(ModuleNotFoundError("No module named 'torch'", name="torch"))
    assert "'agent' extra" in missing_extra(ModuleNotFoundError("x", name="torch.nn"))
    wrapped = ImportError("the dashboard needs matplotlib")
    wrapped.__cause__ = ModuleNotFoundError("x", name="matplotlib")
    assert "'render' extra" in missing_extra(wrapped)
    assert missing_extra(ModuleNotFoundError("x", name="some_other_package")) is None
    assert missing_extra(ImportError("cannot import name 'x'")) is None
