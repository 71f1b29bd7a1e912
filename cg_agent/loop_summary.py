"""What a run leaves at its end: ``summary.json`` (``compare`` reads it) and ``eval_curve.png``.

A finished run writes both; an interrupted one writes ``summary.json`` with ``"interrupted"`` (the signal's
name) and no curve. Resuming a run rewrites them when it ends.
"""

from __future__ import annotations

from pathlib import Path

from cg_agent.run_dir import write_json_atomic


def run_summary(cfg, method: str, state: dict) -> dict:
    """The ``summary.json`` of a run from its loop state (``compare`` reads it)."""
    return {
        "env": cfg.env,
        "method": method,
        "seed": cfg.seed,
        "updates": state["update"],
        "episodes": state["episodes"],
        "decisions": state["decisions"],
        "env_steps": state["env_steps"],
        "wall_seconds": round(state["wall_seconds"], 1),
        "elapsed_seconds": round(state["elapsed_seconds"], 1) if "elapsed_seconds" in state else None,
        "final_eval_success_rate": state["eval_history"][-1]["eval/success_rate"] if state["eval_history"] else None,
        "best_eval_success_rate": state["best_success"],
        "eval_episodes": cfg.eval_episodes,
        "machines": state.get("machines", []),
    }


def write_summary(run: Path, cfg, method: str, state: dict, interrupted: str | None = None) -> dict:
    """Write ``run/summary.json`` atomically; ``interrupted`` names the signal that stopped the run.

    Returns:
        What was written.
    """
    summary = run_summary(cfg, method, state)
    if interrupted is not None:
        summary["interrupted"] = interrupted
    write_json_atomic(run / "summary.json", summary)
    return summary


def plot_eval_curve(run: Path, state: dict) -> None:
    """Draw ``run/eval_curve.png`` (``cg_agent.plots``) if the run has evaluations; matplotlib loads only then."""
    if state["eval_history"]:
        from cg_agent.plots import eval_curve_png

        eval_curve_png(run)
