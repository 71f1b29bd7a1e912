"""``cg-agent compare``: the comparison table, learning curves and marl-eval JSON of finished runs.

Runs are grouped by ``(env, method)`` from their ``summary.json``; every group reports the final evaluation
success rate, return, env steps, episodes and wall-clock as the mean and a 95% confidence interval over its
seeds (Student's t, ``mean +- t(0.975, n - 1) * sd / sqrt(n)``; a single seed has no interval). Curves
(success against env steps and against wall-clock, return against wall-clock) interpolate each seed's
``eval.csv`` onto a common grid and draw the mean with the same interval as a band; runs that do not learn
(floors and ceilings: no update, one evaluation) are drawn as dashed levels. All runs of one env must share
the evaluation protocol (the same number of fixed evaluation episodes), or ``compare`` refuses them. The JSON
follows marl-eval's layout:
``{env: {task: {algorithm: {"run_<seed>": {"step_<k>": {"step_count", "elapsed_time", "win_rate", "return"},
"absolute_metrics": {"win_rate": [...], "return": [...]}}}}}}`` with the task named after the env.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

# two-sided 95% Student-t quantiles t(0.975, df) for df = 1..30 (beyond: the normal 1.96)
T_975 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145,
         2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048,
         2.045, 2.042]


class CompareError(ValueError):
    """A run directory is missing or incomplete, or the runs cannot be compared."""


def mean_ci(values: list[float]) -> tuple[float, float]:
    """Mean and the half-width of its 95% confidence interval (0 for a single value)."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        raise CompareError("no values to average")
    if x.size == 1:
        return float(x[0]), 0.0
    t = T_975[x.size - 2] if x.size - 1 <= len(T_975) else 1.96
    return float(x.mean()), float(t * x.std(ddof=1) / math.sqrt(x.size))


@dataclass
class Run:
    """One finished run: its summary and evaluation history."""

    path: Path
    summary: dict
    evals: list[dict]

    @property
    def key(self) -> tuple[str, str]:
        return self.summary["env"], self.summary["method"]


def load_run(path: Path) -> Run:
    """Read ``summary.json`` and ``eval.csv`` of a run, with a clear error when they are missing."""
    summary_path, eval_path = path / "summary.json", path / "eval.csv"
    if not summary_path.is_file() or not eval_path.is_file():
        raise CompareError(f"{path} is not a finished run (needs summary.json and eval.csv)")
    try:
        summary = json.loads(summary_path.read_text())
    except json.JSONDecodeError as exc:
        raise CompareError(f"{summary_path} is corrupted: {exc}") from None
    for key in ("env", "method", "seed", "episodes", "env_steps", "wall_seconds"):
        if key not in summary:
            raise CompareError(f"{summary_path} lacks {key!r}")
    with eval_path.open() as f:
        evals = list(csv.DictReader(f))
    if not evals:
        raise CompareError(f"{eval_path} holds no evaluation")
    return Run(path, summary, evals)


def group_runs(paths: list[Path]) -> dict[tuple[str, str], list[Run]]:
    """Runs grouped by (env, method); two runs of one group with the same seed are an error."""
    groups: dict[tuple[str, str], list[Run]] = {}
    for p in paths:
        run = load_run(Path(p))
        groups.setdefault(run.key, []).append(run)
    for key, runs in groups.items():
        seeds = [r.summary["seed"] for r in runs]
        if len(set(seeds)) != len(seeds):
            raise CompareError(f"{key[1]} on {key[0]} has duplicate seeds {sorted(seeds)}")
    for env in {env for env, _ in groups}:  # one evaluation protocol per env, or the rows are not comparable
        sizes = {(r.summary.get("eval_episodes"), str(r.path)) for (e, _), runs in groups.items() if e == env
                 for r in runs}
        if len({n for n, _ in sizes}) > 1:
            listing = ", ".join(f"{path}: {n}" for n, path in sorted(sizes, key=str))
            raise CompareError(f"runs on {env} were evaluated on different numbers of episodes ({listing})")
    return groups


def table_rows(groups: dict[tuple[str, str], list[Run]]) -> list[dict]:
    """One row per (env, method): means and 95% CI half-widths of the final figures."""
    rows = []
    for (env, method), runs in sorted(groups.items()):
        last = [r.evals[-1] for r in runs]
        row = {"env": env, "method": method, "seeds": len(runs)}
        for name, values in (
            ("success", [float(e["eval/success_rate"]) for e in last]),
            ("return", [float(e["eval/return"]) for e in last]),
            ("env_steps", [float(r.summary["env_steps"]) for r in runs]),
            ("episodes", [float(r.summary["episodes"]) for r in runs]),
            ("minutes", [float(r.summary["wall_seconds"]) / 60 for r in runs]),
        ):
            row[name], row[name + "_ci"] = mean_ci(values)
        rows.append(row)
    return rows


def markdown_table(rows: list[dict]) -> str:
    """The comparison table as Markdown (mean +- 95% CI half-width)."""
    lines = ["| env | method | seeds | final eval success | eval return | env steps | episodes | minutes |",
             "|---|---|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(
            f"| {r['env']} | {r['method']} | {r['seeds']} | {r['success']:.1%} +- {r['success_ci']:.1%} "
            f"| {r['return']:.3f} +- {r['return_ci']:.3f} | {r['env_steps']:,.0f} +- {r['env_steps_ci']:,.0f} "
            f"| {r['episodes']:,.0f} +- {r['episodes_ci']:,.0f} | {r['minutes']:.1f} +- {r['minutes_ci']:.1f} |"
        )
    return "\n".join(lines) + "\n"


def marl_eval_json(groups: dict[tuple[str, str], list[Run]]) -> dict:
    """The evaluation histories in marl-eval's nested layout."""
    out: dict = {}
    for (env, method), runs in groups.items():
        algo = out.setdefault(env, {}).setdefault(env, {}).setdefault(method, {})
        for r in runs:
            steps = {
                f"step_{k}": {
                    "step_count": int(e["env_steps"]),
                    "elapsed_time": float(e["wall_seconds"]),
                    "win_rate": [float(e["eval/success_rate"])],
                    "return": [float(e["eval/return"])],
                }
                for k, e in enumerate(r.evals)
            }
            steps["absolute_metrics"] = {"win_rate": [float(r.evals[-1]["eval/success_rate"])],
                                         "return": [float(r.evals[-1]["eval/return"])]}
            algo[f"run_{r.summary['seed']}"] = steps
    return out


PANELS = (
    ("env_steps", 1.0, "env steps", "eval/success_rate", "eval success rate"),
    ("wall_seconds", 1 / 60, "wall-clock minutes", "eval/success_rate", "eval success rate"),
    ("wall_seconds", 1 / 60, "wall-clock minutes", "eval/return", "eval return"),
)
"""The curves of ``curves.png``, one column each: (x key, x scale, x label, y key, y label). The return panel
shows progress where no method succeeds yet (HCT's partial rewards)."""


def curves_png(groups: dict[tuple[str, str], list[Run]], path: Path, n_grid: int = 100) -> None:
    """Success against env steps and wall-clock, and return against wall-clock: mean over seeds with a 95% CI
    band, one row per env; floors and ceilings are dashed levels."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    envs = sorted({env for env, _ in groups})
    fig, axes = plt.subplots(len(envs), len(PANELS), figsize=(5.5 * len(PANELS), 4 * len(envs)), squeeze=False)
    for row, env in enumerate(envs):
        for col, (xkey, scale, xlabel, ykey, ylabel) in enumerate(PANELS):
            ax = axes[row, col]
            learning = [r for (e, _), runs in groups.items() if e == env for r in runs if not _is_fixed(r)]
            x_end = max((float(r.evals[-1][xkey]) * scale for r in learning), default=1.0)
            for (e, method), runs in sorted(groups.items()):
                if e != env:
                    continue
                if all(_is_fixed(r) for r in runs):  # a floor or ceiling: one evaluation, drawn as a level
                    mean, _ = mean_ci([float(r.evals[-1][ykey]) for r in runs])
                    value = f"{mean:.0%}" if ykey == "eval/success_rate" else f"{mean:.2f}"
                    ax.plot([0.0, x_end], [mean, mean], ls="--", lw=1, label=f"{method} (no training: {value})")
                    continue
                xs = [np.array([float(v[xkey]) * scale for v in r.evals]) for r in runs]
                ys = [np.array([float(v[ykey]) for v in r.evals]) for r in runs]
                grid = np.linspace(0, min(x[-1] for x in xs), n_grid)
                interp = np.array([np.interp(grid, x, y) for x, y in zip(xs, ys, strict=True)])
                stats = [mean_ci(list(interp[:, i])) for i in range(n_grid)]
                mean = np.array([m for m, _ in stats])
                half = np.array([h for _, h in stats])
                lo, hi = mean - half, mean + half
                if ykey == "eval/success_rate":
                    lo, hi = np.clip(lo, 0, 1), np.clip(hi, 0, 1)
                ax.plot(grid, mean, lw=2, label=f"{method} ({len(runs)} seeds)")
                ax.fill_between(grid, lo, hi, alpha=0.2)
            ax.set_xlabel(xlabel)
            ax.set_ylabel(ylabel)
            if ykey == "eval/success_rate":
                ax.set_ylim(-0.02, 1.02)
            ax.set_title(env)
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def _is_fixed(run: Run) -> bool:
    """A run that does not learn (a floor or ceiling): no updates, one evaluation at 0 env steps."""
    return int(run.summary.get("updates", 1) or 0) == 0 and len(run.evals) == 1


def compare(paths: list[Path], out: Path) -> list[dict]:
    """Write ``comparison.md``, ``curves.png`` and ``marl_eval.json`` for the given runs into ``out``."""
    if not paths:
        raise CompareError("give at least one run directory")
    groups = group_runs(paths)
    out.mkdir(parents=True, exist_ok=True)
    rows = table_rows(groups)
    header = ("Final deterministic evaluation on the fixed evaluation seeds; mean +- 95% confidence half-width "
              "over seeds (Student's t).\n\n")
    (out / "comparison.md").write_text("# Comparison\n\n" + header + markdown_table(rows))
    (out / "marl_eval.json").write_text(json.dumps(marl_eval_json(groups), indent=1))
    curves_png(groups, out / "curves.png")
    return rows
