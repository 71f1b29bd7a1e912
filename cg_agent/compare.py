"""``cg-agent compare``: the comparison table, learning curves and marl-eval JSON of finished runs.

Runs are grouped by ``(env, method, setting)``: env and method from their ``summary.json``, the setting from
their ``config.json`` (``cg_agent.run_setting``: the config fields that differ from the method's embedded
default on that env, or ``default``), so a run with an addition (a bonus reward, another ``n_clusters``, a
changed hyperparameter) is a separate, labelled row and never averaged with the paper's setting. Each group's
final evaluation success rate and return are reported as the interquartile mean (IQM) over seeds with a 95%
stratified-bootstrap confidence interval, and as mean +- standard deviation (descriptive, not an interval);
env steps, episodes and wall-clock as means. Each method is compared with a reference method of its env (``cg_marl`` by
default; its ``default`` setting, or its only setting on that env) by the probability of improvement
``P(reference > method)`` over seeds, with its bootstrap interval
(``cg_agent.stats``: rliable's estimators, Agarwal et al. 2021). A group with fewer than ``PER_SEED_BELOW``
seeds also has its per-seed values listed: an interval over 2-3 seeds of a bounded rate says little.
Curves (success against env steps and against wall-clock, return against wall-clock) interpolate each seed's
``eval.csv`` onto a common grid and draw the IQM over seeds with a 95% stratified-bootstrap band; runs that
do not learn (floors and ceilings: no update, one evaluation) are drawn as dashed levels. All runs of one env
must share the evaluation protocol (the same number of fixed evaluation episodes), or ``compare`` refuses
them. Outputs: ``comparison.md``, ``stats.json`` (the table's numbers), ``curves.png`` and
``marl_eval.json``, which follows marl-eval's layout:
``{env: {task: {algorithm: {"run_<seed>": {"step_<k>": {"step_count", "elapsed_time", "win_rate", "return"},
"absolute_metrics": {"win_rate": [...], "return": [...]}}}}}}`` with the task named after the env and the
algorithm named ``method`` (default setting) or ``method [setting]``.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cg_agent.run_setting import DEFAULT_SETTING, run_setting
from cg_agent.stats import iqm, iqm_ci, iqm_ci_curves, probability_of_improvement_ci

PER_SEED_BELOW = 5
"""Groups with fewer seeds than this have their per-seed values listed under the table."""


class CompareError(ValueError):
    """A run directory is missing or incomplete, or the runs cannot be compared."""


@dataclass
class Run:
    """One finished run: its summary, evaluation history and setting (``cg_agent.run_setting``)."""

    path: Path
    summary: dict
    evals: list[dict]
    setting: str = DEFAULT_SETTING

    @property
    def key(self) -> Key:
        return self.summary["env"], self.summary["method"], self.setting


Key = tuple[str, str, str]
"""A group of runs: ``(env, method, setting)``."""


def label(method: str, setting: str) -> str:
    """A group's name in legends and in marl-eval: the method, with its setting unless it is the default."""
    return method if setting == DEFAULT_SETTING else f"{method} [{setting}]"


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
    try:
        config = json.loads((path / "config.json").read_text())
    except (OSError, json.JSONDecodeError):
        setting = "unknown (no readable config.json)"
    else:
        setting = run_setting(config, summary["method"], summary["env"])
    return Run(path, summary, evals, setting)


def group_runs(paths: list[Path]) -> dict[Key, list[Run]]:
    """Runs grouped by (env, method, setting); two runs of one group with the same seed are an error."""
    groups: dict[Key, list[Run]] = {}
    for p in paths:
        run = load_run(Path(p))
        groups.setdefault(run.key, []).append(run)
    for key, runs in groups.items():
        seeds = [r.summary["seed"] for r in runs]
        if len(set(seeds)) != len(seeds):
            raise CompareError(f"{label(key[1], key[2])} on {key[0]} has duplicate seeds {sorted(seeds)}")
    for env in {key[0] for key in groups}:  # one evaluation protocol per env, or the rows are not comparable
        sizes = {(r.summary.get("eval_episodes"), str(r.path)) for (e, _, _), runs in groups.items() if e == env
                 for r in runs}
        if len({n for n, _ in sizes}) > 1:
            listing = ", ".join(f"{path}: {n}" for n, path in sorted(sizes, key=str))
            raise CompareError(f"runs on {env} were evaluated on different numbers of episodes ({listing})")
    return groups


def final_value(run: Run, key: str) -> float:
    """``key`` (e.g. ``"eval/success_rate"``) at the run's last periodic evaluation."""
    return float(run.evals[-1][key])


def reference_key(groups: dict[Key, list[Run]], env: str, reference: str) -> Key | None:
    """The group the other rows of ``env`` are compared with: ``reference``'s default setting, else its only
    setting on ``env``; None when ``reference`` did not run there or ran several non-default settings."""
    keys = [k for k in groups if k[0] == env and k[1] == reference]
    if (env, reference, DEFAULT_SETTING) in keys:
        return env, reference, DEFAULT_SETTING
    return keys[0] if len(keys) == 1 else None


def table_rows(groups: dict[Key, list[Run]], reference: str = "cg_marl") -> list[dict]:
    """One row per (env, method, setting), runs sorted by seed.

    Per metric ``m`` in ``success``, ``return`` (the final evaluation): ``m`` (mean), ``m_sd`` (standard
    deviation, None for one seed), ``m_iqm``, ``m_iqm_ci`` (``[low, high]``), ``m_per_seed`` (``{seed: value}``)
    and ``m_poi``: ``[P(reference > method), low, high]`` against ``reference_key``'s group (None when there is
    none, and for that group's own row). Budgets: ``env_steps``, ``episodes``, ``minutes`` (means).
    """
    rows = []
    for (env, method, setting), runs in sorted(groups.items()):
        runs = sorted(runs, key=lambda r: r.summary["seed"])
        ref = reference_key(groups, env, reference)
        ref_runs = groups[ref] if ref is not None and ref != (env, method, setting) else None
        row = {"env": env, "method": method, "setting": setting, "seeds": len(runs),
               "seed_list": [r.summary["seed"] for r in runs]}
        for name, key in (("success", "eval/success_rate"), ("return", "eval/return")):
            values = np.array([final_value(r, key) for r in runs])
            row[name] = float(values.mean())
            row[name + "_sd"] = float(values.std(ddof=1)) if values.size > 1 else None
            point, lo, hi = iqm_ci(values)
            row[name + "_iqm"], row[name + "_iqm_ci"] = point, [lo, hi]
            row[name + "_per_seed"] = {r.summary["seed"]: v for r, v in zip(runs, values.tolist(), strict=True)}
            row[name + "_poi"] = (list(probability_of_improvement_ci([final_value(r, key) for r in ref_runs], values))
                                  if ref_runs else None)
        row["env_steps"] = float(np.mean([float(r.summary["env_steps"]) for r in runs]))
        row["episodes"] = float(np.mean([float(r.summary["episodes"]) for r in runs]))
        row["minutes"] = float(np.mean([float(r.summary["wall_seconds"]) / 60 for r in runs]))
        rows.append(row)
    return rows


def _fmt(value: float, rate: bool) -> str:
    return f"{value:.1%}" if rate else f"{value:.3f}"


def _iqm_cell(row: dict, name: str, rate: bool) -> str:
    lo, hi = row[name + "_iqm_ci"]
    return f"{_fmt(row[name + '_iqm'], rate)} [{_fmt(lo, rate)}, {_fmt(hi, rate)}]"


def _mean_cell(row: dict, name: str, rate: bool) -> str:
    sd = row[name + "_sd"]
    return _fmt(row[name], rate) + ("" if sd is None else f" +- {_fmt(sd, rate)}")


def markdown_table(rows: list[dict], reference: str = "cg_marl") -> str:
    """The comparison as Markdown: the table, then the per-seed values of groups with fewer than
    ``PER_SEED_BELOW`` seeds."""
    lines = [f"| env | method | setting | seeds | success IQM [95% CI] | success mean +- sd | P({reference} > method) "
             "[95% CI] | return IQM [95% CI] | return mean +- sd | env steps (mean) | episodes (mean) "
             "| minutes (mean) |",
             "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        poi = r["success_poi"]
        poi_cell = "" if poi is None else f"{poi[0]:.2f} [{poi[1]:.2f}, {poi[2]:.2f}]"
        lines.append(
            f"| {r['env']} | {r['method']} | {r['setting']} | {r['seeds']} | {_iqm_cell(r, 'success', True)} "
            f"| {_mean_cell(r, 'success', True)} | {poi_cell} | {_iqm_cell(r, 'return', False)} "
            f"| {_mean_cell(r, 'return', False)} | {r['env_steps']:,.0f} | {r['episodes']:,.0f} "
            f"| {r['minutes']:.1f} |"
        )
    few = [r for r in rows if r["seeds"] < PER_SEED_BELOW]
    if few:
        lines += ["", f"Per-seed final values (groups with fewer than {PER_SEED_BELOW} seeds):", "",
                  "| env | method | setting | success per seed | return per seed |", "|---|---|---|---|---|"]
        for r in few:
            success = ", ".join(f"s{s} {_fmt(v, True)}" for s, v in r["success_per_seed"].items())
            ret = ", ".join(f"s{s} {_fmt(v, False)}" for s, v in r["return_per_seed"].items())
            lines.append(f"| {r['env']} | {r['method']} | {r['setting']} | {success} | {ret} |")
    return "\n".join(lines) + "\n"


def marl_eval_json(groups: dict[Key, list[Run]]) -> dict:
    """The evaluation histories in marl-eval's nested layout."""
    out: dict = {}
    for (env, method, setting), runs in groups.items():
        algo = out.setdefault(env, {}).setdefault(env, {}).setdefault(label(method, setting), {})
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


def curves_png(groups: dict[Key, list[Run]], path: Path, n_grid: int = 100) -> None:
    """Success against env steps and wall-clock, and return against wall-clock: IQM over seeds with a 95%
    stratified-bootstrap band, one row per env; floors and ceilings are dashed levels (IQM of their seeds)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    envs = sorted({key[0] for key in groups})
    fig, axes = plt.subplots(len(envs), len(PANELS), figsize=(5.5 * len(PANELS), 4 * len(envs)), squeeze=False)
    for row, env in enumerate(envs):
        for col, (xkey, scale, xlabel, ykey, ylabel) in enumerate(PANELS):
            ax = axes[row, col]
            learning = [r for (e, _, _), runs in groups.items() if e == env for r in runs if not _is_fixed(r)]
            x_end = max((float(r.evals[-1][xkey]) * scale for r in learning), default=1.0)
            for (e, method, setting), runs in sorted(groups.items()):
                name = label(method, setting)
                if e != env:
                    continue
                if all(_is_fixed(r) for r in runs):  # a floor or ceiling: one evaluation, drawn as a level
                    level = iqm([final_value(r, ykey) for r in runs])
                    value = f"{level:.0%}" if ykey == "eval/success_rate" else f"{level:.2f}"
                    ax.plot([0.0, x_end], [level, level], ls="--", lw=1, label=f"{name} (no training: {value})")
                    continue
                xs = [np.array([float(v[xkey]) * scale for v in r.evals]) for r in runs]
                ys = [np.array([float(v[ykey]) for v in r.evals]) for r in runs]
                grid = np.linspace(0, min(x[-1] for x in xs), n_grid)
                interp = np.array([np.interp(grid, x, y) for x, y in zip(xs, ys, strict=True)])
                middle, lo, hi = iqm_ci_curves(interp)
                ax.plot(grid, middle, lw=2, label=f"{name} ({len(runs)} seeds, IQM)")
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


def compare(paths: list[Path], out: Path, reference: str = "cg_marl") -> list[dict]:
    """Write ``comparison.md``, ``stats.json``, ``curves.png`` and ``marl_eval.json`` for the given runs into
    ``out``; returns the table rows (``table_rows``), each method compared with ``reference``."""
    if not paths:
        raise CompareError("give at least one run directory")
    groups = group_runs(paths)
    out.mkdir(parents=True, exist_ok=True)
    rows = table_rows(groups, reference)
    header = ("Final deterministic evaluation on the fixed evaluation seeds, over seeds: interquartile mean "
              "(IQM) with its 95% stratified-bootstrap confidence interval, mean +- standard deviation, and "
              f"the probability of improvement P({reference} > method) that a seed of {reference} beats a seed "
              "of the method (ties count one half), with its 95% bootstrap interval (rliable's estimators, "
              "Agarwal et al. 2021). A row's setting lists the config fields in which its runs differ from the "
              "method's embedded default on that env (`default`: none), so additions are separate rows.\n\n")
    (out / "comparison.md").write_text("# Comparison\n\n" + header + markdown_table(rows, reference))
    (out / "stats.json").write_text(json.dumps(rows, indent=1))
    (out / "marl_eval.json").write_text(json.dumps(marl_eval_json(groups), indent=1))
    curves_png(groups, out / "curves.png")
    return rows
