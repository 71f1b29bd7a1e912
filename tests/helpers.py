"""Helpers the CLI and run-directory tests share."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path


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
