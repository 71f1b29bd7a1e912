"""The layering of the packages: imports run one way and no code outside the registries branches on env names."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYERS = {"cg_envs": set(), "cg_agent": {"cg_envs"}, "baselines": {"cg_envs", "cg_agent"}}
"""Package -> the first-party packages it may import (``cg_envs`` <- ``cg_agent`` <- ``baselines``)."""


def _modules(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


def _imported(path: Path) -> set[str]:
    """Top-level names of every module ``path`` imports, at any depth (function-local imports included)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module.split(".")[0])
    return out


@pytest.mark.parametrize("package", list(LAYERS))
def test_imports_run_one_way(package):
    bad = {}
    for path in _modules(package):
        wrong = (_imported(path) & set(LAYERS)) - LAYERS[package] - {package}
        if wrong:
            bad[str(path.relative_to(ROOT))] = sorted(wrong)
    assert not bad, f"{package} may import only {sorted(LAYERS[package])}: {bad}"


def test_the_check_sees_imports():
    """The scan finds a local ``from baselines...`` import (so the test above can fail)."""
    tree = "def f():\n    from baselines.train import x\n    import cg_agent.loop\n"
    path = ROOT / "tests" / "_layering_probe.py"
    try:
        path.write_text(tree)
        assert _imported(path) == {"baselines", "cg_agent"}
    finally:
        path.unlink()


BRANCH = re.compile(r"""(==|!=)\s*["'](aii|hct)["']|["'](aii|hct)["']\s*(==|!=)|in\s*\(\s*["'](aii|hct)["']""")
"""A comparison with an env's name, or a membership test in a literal tuple of names."""
REGISTRY_ENTRIES = {"cg_envs/__init__.py", "cg_agent/env_specs.py"}
"""Where per-env facts live."""


def test_no_env_name_branches_outside_the_registries():
    hits = []
    for package in LAYERS:
        for path in _modules(package):
            rel = str(path.relative_to(ROOT))
            if rel in REGISTRY_ENTRIES:
                continue
            for n, line in enumerate(path.read_text().splitlines(), 1):
                code = line.split("#")[0]
                if BRANCH.search(code):
                    hits.append(f"{rel}:{n}: {line.strip()}")
    assert not hits, "env-name branches outside the registry entries:\n" + "\n".join(hits)
    assert BRANCH.search('if env == "aii":') and BRANCH.search("x in ('hct', 'aii')")


def test_the_cli_reaches_methods_through_the_registry():
    from cg_agent.cli import build_parser
    from cg_agent.methods import method_names

    parser = build_parser()
    train = next(a for a in parser._subparsers._actions if a.dest == "command").choices["train"]
    method = next(a for a in train._actions if a.dest == "method")
    assert set(method.choices) == set(method_names())
    assert {"cg_marl", "ippo", "mappo", "scripted_cg"} <= set(method_names())
