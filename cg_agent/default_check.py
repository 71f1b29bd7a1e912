"""Check that finished runs are what today's default command would make: ``python -m cg_agent.default_check``.

``benchmarks/run_comparison.sh`` skips a run that has finished and resumes one that has a checkpoint, so a run
made under an older default (another no-op encoding, another reward) or another budget would silently stand in
for today's. Before it starts anything, the script passes those runs to this check, which names each one whose
setting (``cg_agent.run_setting``: its config against its method's embedded default on its env) is not
``"default"`` or, for finished runs, whose ``--minutes`` budget is not the comparison's, and exits 1 if there
is any. Reading a run's files never runs code: ``config.json`` and ``summary.json`` are parsed as JSON.

    python -m cg_agent.default_check [--minutes M] RUN_DIR...
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from cg_agent.run_setting import DEFAULT_SETTING, run_setting


def _read(path: Path) -> dict[str, Any]:
    """A JSON object from ``path``; ``ValueError`` naming the file when it is missing or not an object."""
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"{path}: missing (every run writes its config.json when it starts)") from None
    except json.JSONDecodeError as err:
        raise ValueError(f"{path}: not JSON ({err})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a JSON object, got {type(data).__name__}")
    return data


def problems(run_dir: Path, minutes: float | None = None) -> list[str]:
    """Why ``run_dir`` is not a run of today's default command (empty when it is).

    Args:
        run_dir: a run directory: ``config.json``, and ``summary.json`` once it has finished or stopped (its
            ``method`` and ``env`` are read from there, else from the config; a config without ``method`` is
            CG-MARL's, as ``cg-agent train`` writes it).
        minutes: the budget the run should have had (``--minutes``); None checks the setting only (the floors
            and ceilings have no budget).

    Returns:
        One line per problem, each starting with ``run_dir``.
    """
    try:
        config = _read(run_dir / "config.json")
        summary = _read(run_dir / "summary.json") if (run_dir / "summary.json").exists() else {}
    except ValueError as err:
        return [str(err)]
    method = summary.get("method", config.get("method", "cg_marl"))
    env = summary.get("env", config.get("env"))
    if not isinstance(env, str):
        return [f"{run_dir}: no env in summary.json or config.json"]
    out = []
    setting = run_setting(config, str(method), env)
    if setting != DEFAULT_SETTING:
        out.append(f"{run_dir}: made with a setting other than today's default {method} on {env}: {setting}")
    if minutes is not None and config.get("minutes") != minutes:
        out.append(f"{run_dir}: budget {config.get('minutes')!r} minutes, this comparison's is {minutes:g}")
    return out


def main(argv: list[str] | None = None) -> int:
    """Print the problems of every run given; 0 when there are none, 1 otherwise."""
    parser = argparse.ArgumentParser(prog="python -m cg_agent.default_check", description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=None, help="the budget every run should have had")
    parser.add_argument("runs", nargs="+", type=Path, help="run directories")
    args = parser.parse_args(argv)
    found = [line for run in args.runs for line in problems(run, args.minutes)]
    for line in found:
        print(line, file=sys.stderr)
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
