"""Helpers the tests share: the CLI in a subprocess, CSV rows, benchmark scripts as modules."""

from __future__ import annotations

import csv
import importlib.util
import subprocess
import sys
from pathlib import Path
from types import ModuleType


def cli(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    """Run ``cg-agent ARGS`` in a subprocess; with ``check``, fail the test on a non-zero exit."""
    proc = subprocess.run([sys.executable, "-m", "cg_agent.cli", *args], capture_output=True, text=True, timeout=300)
    if check and proc.returncode != 0:
        raise AssertionError(f"cg-agent {args} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    return proc


def rows(path: Path) -> list[dict]:
    """The rows of a CSV file as dicts."""
    with path.open() as f:
        return list(csv.DictReader(f))


def benchmark_module(name: str) -> ModuleType:
    """``benchmarks/NAME.py`` loaded as a module (the benchmarks folder is not a package)."""
    path = Path(__file__).resolve().parents[1] / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
