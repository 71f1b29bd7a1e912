"""``cg-agent ablation``: the paper's ablation table, from the run directories of a sweep.

The paper's ablations of a benchmark are facts on its env spec (``CGEnvSpec.ablations``: HCT's K in
{3, 4, 6, 8, 10} at ``t_deg = 25`` and ``t_deg`` in {5, 10, 15, 25} at K = 6, with the paper's success rates).
Given run directories (a sweep directory is searched for them), every finished CG-MARL run is placed in the
ablation whose fixed fields it has, in the cell of its value of the varied field. Per cell, over seeds, from
each run's final periodic evaluation (as ``cg-agent compare``): success rate and return as mean +- standard
deviation (the paper's layout), the success's interquartile mean with its 95% stratified-bootstrap interval,
the probability of improvement ``P(cell > main cell)`` against the cell of the paper's main setting with its
bootstrap interval (``cg_agent.stats``), every seed's value when a cell has fewer than ``PER_SEED_BELOW``
seeds, and the paper's success beside it. Below each table, each cell's trend is read against the paper's:
the paper's cell is above or below its main cell, and ours *agrees* when the interval of
``P(cell > main cell)`` lies wholly on the same side of 1/2, *differs* when it lies wholly on the other side,
and is *undecided* otherwise; a cell or main cell with fewer than ``TREND_MIN_SEEDS`` seeds is not read.
The paper's test rewards are not among the facts we hold, so only its success rates are shown.

Runs whose config differs from the default in anything besides the ablation's fields (an addition, a changed
hyperparameter) get their own table, labelled with those differences, never pooled with the paper's setting.
The rollout length is the one exception, because it follows ``t_deg``: the embedded configs collect one full
episode per env per update (``ppo.n_steps`` = the decisions per episode, ``CGCore.decisions_per_episode``) in
a fixed number of minibatches, so a run whose ``ppo.n_steps`` and ``ppo.batch_size`` keep that rule under its
own schedule (``examples/hct_ablation.toml``) is not labelled by them; any other rollout is.
Interrupted or unfinished runs (no ``summary.json``, or one that records an interruption) are left out and
counted in the table's notes. ``--at-episodes N`` / ``--at-minutes M`` read every run at one equal budget
instead of at its end: its first evaluation at or past N training episodes / M minutes of training
(``wall_seconds``), which is where a run given that budget ends (the loop stops after the update that
reaches its budget, then evaluates), so a trial of budget M read at M is read at its end; a run that stopped
short of the budget is left out and counted, so longer runs can stand in for trials of a shorter budget and
every cell is read at the same point. All runs must share one
evaluation protocol (the number of evaluation episodes). ``--cap-minutes M`` checks a cap on training time per
trial: the table's notes give the largest episode budget that every run reaches within M minutes of training
(``within_cap``: a reading ``--at-episodes`` at or below it is within the cap for every run) and name the cells
read past it.

Outputs in ``--out``: ``ablation.md``, ``ablation.json`` (the tables' numbers) and ``ablation_curves.png``
(success against training episodes, one panel per table: each cell's IQM over seeds with its 95% bootstrap
band, the paper's success as a dashed level in the cell's colour).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cg_agent.compare import PER_SEED_BELOW, CompareError, Run, final_value, load_run
from cg_agent.env_specs import PaperAblation, cg_spec
from cg_agent.run_dir import RunDirError, read_config
from cg_agent.run_setting import DEFAULT_SETTING, flat_config, setting_diff
from cg_agent.stats import iqm_ci, iqm_ci_curves, probability_of_improvement_ci
from cg_agent.sweep_records import has_records

METHOD = "cg_marl"
"""The method the paper's ablations are of."""

TREND_MIN_SEEDS = 3
"""Seeds a cell and the main cell each need before their trend is read (with fewer, a bootstrap interval of
``P(cell > main cell)`` can collapse to a point and look decisive)."""


class AblationError(ValueError):
    """The given runs cannot be laid out as the paper's ablation table."""


@dataclass(frozen=True)
class Budget:
    """Where each run is read: at its end (both None), or where a run given this budget would end."""

    episodes: int | None = None
    """Training episodes (> 0), or None."""
    minutes: float | None = None
    """Minutes of training (``wall_seconds`` / 60, > 0), or None."""

    def __post_init__(self) -> None:
        for name in ("episodes", "minutes"):
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise AblationError(f"--at-{name} must be > 0, got {value}")

    def reached(self, episodes: float, minutes: float) -> bool:
        """Whether a run at ``episodes`` training episodes and ``minutes`` of training has spent this budget
        (either part, as the training loop's own budget: whichever is reached first)."""
        return ((self.episodes is not None and episodes >= self.episodes) or
                (self.minutes is not None and minutes >= self.minutes))

    def read(self, run: Run) -> Run | None:
        """``run`` with its evaluations up to the first one at or past the budget, or None when it stopped short.

        That evaluation is where a run given this budget ends: the loop stops after the update that reaches
        its budget and evaluates then (``cg_agent.loop_schedule``), so a run trained with this budget is read
        at its end, and a longer run at the same point, or up to ``eval_every - 1`` updates later when no
        periodic evaluation fell on that update.
        """
        if self.episodes is None and self.minutes is None:
            return run if run.evals else None
        for i, e in enumerate(run.evals):
            if self.reached(float(e["episodes"]), float(e["wall_seconds"]) / 60):
                return Run(run.path, run.summary, run.evals[: i + 1], run.setting)
        return None  # no evaluation reached the budget: the run stopped short of it, no reading there

    def label(self) -> str:
        """``"at the end of each run"`` or ``"at 45 minutes of training"`` style text."""
        parts = ([f"{self.episodes:,} training episodes"] if self.episodes is not None else []) + (
            [f"{self.minutes:g} minutes of training"] if self.minutes is not None else [])
        return "at " + " and ".join(parts) if parts else "at the end of each run"


@dataclass
class Table:
    """One ablation over one setting: its cells' runs by the varied field's value."""

    ablation: PaperAblation
    setting: str
    """The config differences shared by the runs besides the ablation's own fields (``default``: none)."""
    cells: dict[int, list[Run]] = field(default_factory=dict)
    unfinished: dict[int, int] = field(default_factory=dict)
    """Runs of each cell left out because they are unfinished, interrupted or short of the budget."""


def find_runs(paths: list[Path]) -> list[Path]:
    """The run directories (those holding a ``config.json``) among ``paths`` and below them, sorted.

    Raises:
        AblationError: a path does not exist, or none holds a run.
    """
    found: set[Path] = set()
    for p in paths:
        if not p.is_dir():
            raise AblationError(f"{p} is not a directory (give run directories or a sweep directory)")
        found.update(c.parent for c in p.rglob("config.json"))
    if not found:
        raise AblationError(f"no run directory (with a config.json) in {', '.join(map(str, paths))}")
    return sorted(found)


def _read_config(run: Path) -> dict:
    try:
        return read_config(run)
    except RunDirError as exc:  # one error type for the command: its own
        raise AblationError(str(exc)) from None


def _default_config(env: str) -> dict:
    from cg_agent.methods import get_method

    m = get_method(METHOD)
    return m.load_config(env).to_dict()


ROLLOUT_KEYS = ("ppo.n_steps", "ppo.batch_size")
"""The config fields that follow the decision schedule under the embedded configs' rollout rule."""


def _episode_rollout(config: dict) -> tuple[int, float]:
    """``(decisions per full episode, minibatches per epoch)`` of a resolved config."""
    from cg_agent.cg_core import CGConfig, CGCore

    core = CGCore(CGConfig.from_dict({"env": config["env"], **config["cg"]}), n_envs=1)
    return core.decisions_per_episode(), config["n_envs"] * config["ppo"]["n_steps"] / config["ppo"]["batch_size"]


def follows_rollout_rule(config: dict, default: dict) -> bool:
    """Whether ``config``'s rollout keeps the rule of ``default``: one full episode per env per update if the
    default collects one, and the default's number of minibatches.

    Args:
        config: a run's resolved config.
        default: the method's default config on the same env.
    """
    try:
        (run_decisions, run_batches), (ref_decisions, ref_batches) = _episode_rollout(config), _episode_rollout(default)
    except (KeyError, TypeError, ValueError, ZeroDivisionError):
        return False  # a config the rule cannot be read from keeps its rollout in its label
    full = config["ppo"]["n_steps"] == run_decisions
    return full == (default["ppo"]["n_steps"] == ref_decisions) and abs(run_batches - ref_batches) < 1e-9


def build_tables(run_dirs: list[Path], budget: Budget | None = None) -> tuple[str, list[Table]]:
    """Place every CG-MARL run of ``run_dirs`` in its ablation table and cell.

    Args:
        run_dirs: run directories (``find_runs``).
        budget: where each run is read (default: at its end).

    Returns:
        The env and its tables, ordered by the env's ablations, then by setting (``default`` first).

    Raises:
        AblationError: the runs are of several envs or evaluation protocols, of an env without paper
            ablations, or none of them is a CG-MARL run of an ablation's cell.
    """
    configs = {r: _read_config(r) for r in run_dirs}
    runs = {r: c for r, c in configs.items() if c.get("method", METHOD) == METHOD}
    if not runs:
        raise AblationError(f"none of the {len(configs)} runs is a {METHOD} run")
    envs = sorted({str(c.get("env")) for c in runs.values()})
    if len(envs) != 1:
        raise AblationError(f"the runs are of several envs {envs}; give the runs of one env")
    env = envs[0]
    ablations = cg_spec(env).ablations
    if not ablations:
        raise AblationError(f"the paper reports no ablation on {env!r} (CGEnvSpec.ablations is empty)")
    protocols = sorted({int(c.get("eval_episodes", -1)) for c in runs.values()})
    if len(protocols) != 1:
        raise AblationError(f"the runs were evaluated on different numbers of episodes {protocols}; an ablation "
                            "table needs one evaluation protocol")
    default = _default_config(env)
    tables: dict[tuple[int, str], Table] = {}
    for run, config in runs.items():
        flat = flat_config(config)
        for i, abl in enumerate(ablations):
            if flat.get(abl.key) is None or any(flat.get(k) != v for k, v in abl.fixed.items()):
                continue
            follows = follows_rollout_rule(config, default)
            own = {abl.key, *abl.fixed, *(ROLLOUT_KEYS if follows else ())}
            other = [d for d in setting_diff(config, default) if d.split("=", 1)[0] not in own]
            if not follows:  # say so even where the values equal the default's (a bare t_deg grid)
                other.append(f"rollout not the embedded rule (ppo.n_steps={flat['ppo.n_steps']}, "
                             f"ppo.batch_size={flat['ppo.batch_size']})")
            setting = ", ".join(other) if other else DEFAULT_SETTING
            table = tables.setdefault((i, setting), Table(abl, setting))
            value = int(flat[abl.key])
            read = (budget or Budget()).read(_load(run)) if has_records(run) else None
            if read is not None:
                table.cells.setdefault(value, []).append(read)
            else:
                table.unfinished[value] = table.unfinished.get(value, 0) + 1
    if not tables:
        keys = ", ".join(f"{a.key} with {dict(a.fixed)}" for a in ablations)
        raise AblationError(f"no {env} run belongs to an ablation ({keys})")
    order = sorted(tables, key=lambda k: (k[0], k[1] != DEFAULT_SETTING, k[1]))
    return env, [tables[k] for k in order]


def _load(run: Path) -> Run:
    try:
        return load_run(run)
    except CompareError as exc:
        raise AblationError(str(exc)) from None


@dataclass(frozen=True)
class Cap:
    """A cap on training minutes per trial, and what the runs reached within it."""

    minutes: float
    episodes: int
    """The largest episode budget every run reaches within the cap: the least, over runs, of the episodes at
    a run's last evaluation within ``minutes`` (0 when some run has no evaluation within it)."""
    run: Path
    """The run that sets ``episodes``."""


def within_cap(run_dirs: list[Path], minutes: float) -> Cap:
    """The largest episode budget at which every finished CG-MARL run among ``run_dirs`` is read within
    ``minutes`` of training.

    Reading at N picks a run's first evaluation at or past N episodes (``Budget.read``); evaluations come in
    order, so that one is within the cap exactly when N is at most the episodes of the run's last evaluation
    within it.

    Raises:
        AblationError: ``minutes`` is not > 0, or no run has records.
    """
    if not minutes > 0:
        raise AblationError(f"--cap-minutes must be > 0, got {minutes}")
    reached: list[tuple[int, Path]] = []
    for run in run_dirs:
        if _read_config(run).get("method", METHOD) != METHOD or not has_records(run):
            continue
        inside = [e for e in _load(run).evals if float(e["wall_seconds"]) <= minutes * 60]
        reached.append((int(float(inside[-1]["episodes"])) if inside else 0, run))
    if not reached:
        raise AblationError("no finished run to check against --cap-minutes")
    episodes, run = min(reached, key=lambda er: (er[0], str(er[1])))
    return Cap(minutes, episodes, run)


def _mean_sd(values: np.ndarray) -> tuple[float, float | None]:
    return float(values.mean()), (float(values.std(ddof=1)) if values.size > 1 else None)


def trend(paper: float | None, paper_main: float | None, poi: list[float] | None, seeds: int = TREND_MIN_SEEDS,
          main_seeds: int = TREND_MIN_SEEDS) -> str:
    """Our trend against the paper's for one cell: ``agrees``, ``differs``, ``undecided``, ``too few seeds``
    or ``-`` (nothing to compare).

    Args:
        paper: the paper's success in the cell (None: the paper did not run it).
        paper_main: the paper's success in the main cell.
        poi: ``[P(cell > main cell), low, high]`` over our seeds (None: no comparison).
        seeds: our seeds in the cell.
        main_seeds: our seeds in the main cell.
    """
    if paper is None or paper_main is None or poi is None or paper == paper_main:
        return "-"
    if min(seeds, main_seeds) < TREND_MIN_SEEDS:
        return "too few seeds"
    _, lo, hi = poi
    if lo > 0.5 or hi < 0.5:
        return "agrees" if (lo > 0.5) == (paper > paper_main) else "differs"
    return "undecided"


def table_rows(table: Table) -> list[dict[str, Any]]:
    """The rows of one table, one per value (the paper's values and any other that ran), ascending.

    Each row: ``value``, ``paper_success`` (None where the paper has no figure), ``seeds``, ``seed_list``,
    ``unfinished``; for ``m`` in ``success``, ``return`` (final evaluation): ``m``, ``m_sd``, ``m_per_seed``;
    ``success_iqm``, ``success_iqm_ci``; ``success_poi``: ``[P(cell > main cell), low, high]`` (None for the
    main cell or when it did not run); ``trend`` (``trend``); ``episodes`` and ``minutes`` (means, at the
    evaluation read) and ``minutes_max`` (the longest run's training minutes there, to check a cap per
    trial). A value with no finished run has ``seeds`` 0 and None statistics.
    """
    abl = table.ablation
    main = table.cells.get(abl.default)
    main_success = None if main is None else [final_value(r, "eval/success_rate") for r in main]
    rows = []
    for value in sorted(set(abl.paper_success) | set(table.cells) | set(table.unfinished)):
        runs = sorted(table.cells.get(value, []), key=lambda r: r.summary["seed"])
        row: dict[str, Any] = {"value": value, "paper_success": abl.paper_success.get(value), "seeds": len(runs),
                               "seed_list": [r.summary["seed"] for r in runs],
                               "unfinished": table.unfinished.get(value, 0)}
        if not runs:
            rows.append({**row, "success": None, "return": None, "trend": "-"})
            continue
        for name, key in (("success", "eval/success_rate"), ("return", "eval/return")):
            values = np.array([final_value(r, key) for r in runs])
            row[name], row[name + "_sd"] = _mean_sd(values)
            row[name + "_per_seed"] = {r.summary["seed"]: v for r, v in zip(runs, values.tolist(), strict=True)}
        success = [final_value(r, "eval/success_rate") for r in runs]
        point, lo, hi = iqm_ci(success)
        row["success_iqm"], row["success_iqm_ci"] = point, [lo, hi]
        row["success_poi"] = (list(probability_of_improvement_ci(success, main_success))
                              if main_success is not None and value != abl.default else None)
        row["trend"] = trend(row["paper_success"], abl.paper_success.get(abl.default), row["success_poi"],
                             len(runs), 0 if main is None else len(main))
        row["episodes"] = float(np.mean([float(r.evals[-1]["episodes"]) for r in runs]))
        minutes = [float(r.evals[-1]["wall_seconds"]) / 60 for r in runs]
        row["minutes"], row["minutes_max"] = float(np.mean(minutes)), max(minutes)
        rows.append(row)
    return rows


def _short(key: str) -> str:
    return key.rsplit(".", 1)[-1]


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{x:.1%}"


def _pm(mean: float, sd: float | None, rate: bool) -> str:
    f = (lambda v: f"{v:.1%}") if rate else (lambda v: f"{v:.3f}")
    return f(mean) + ("" if sd is None else f" +- {f(sd)}")


def table_title(table: Table) -> str:
    """``cg.n_clusters at cg.t_deg=25, setting: default`` style title."""
    fixed = ", ".join(f"{k}={v}" for k, v in table.ablation.fixed.items())
    label = "default (the paper's)" if table.setting == DEFAULT_SETTING else f"{table.setting} (not the paper's)"
    return f"{table.ablation.key} at {fixed}; setting: {label}"


def cap_note(cap: Cap, tables: list[Table], rows: list[list[dict[str, Any]]]) -> str:
    """The cap's line under the title: the largest budget within it, and the cells read past it."""
    past = [f"{_short(t.ablation.key)}={r['value']} ({r['minutes_max']:.1f} min)"
            for t, table_rows_ in zip(tables, rows, strict=True) for r in table_rows_
            if r["seeds"] and r["minutes_max"] > cap.minutes]
    return (f"Cap: {cap.minutes:g} minutes of training per trial. The largest episode budget that every run "
            f"reaches within it: {cap.episodes:,} episodes (set by {cap.run.parent.name}/{cap.run.name}). "
            + (f"Read past the cap: {', '.join(past)}." if past else "Every run is read within the cap."))


def markdown(env: str, tables: list[Table], rows: list[list[dict[str, Any]]], budget: Budget | None = None,
             cap: Cap | None = None) -> str:
    """The tables as Markdown, each with its per-seed values and trend notes (and the cap's line, if any)."""
    out = [f"# The paper's ablations on {env}", "", f"Every run read {(budget or Budget()).label()}.", ""]
    if cap is not None:
        out += [cap_note(cap, tables, rows), ""]
    for table, table_rows_ in zip(tables, rows, strict=True):
        k, main = _short(table.ablation.key), table.ablation.default
        out += [f"## {table_title(table)}", "",
                f"| {k} | paper success | seeds | success mean +- sd | success IQM [95% CI] | "
                f"P(this > {k}={main}) [95% CI] | trend vs paper | return mean +- sd | episodes (mean) | "
                "minutes (mean / max) |",
                "|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|"]
        for r in table_rows_:
            if not r["seeds"]:
                note = f"not run ({r['unfinished']} unfinished)" if r["unfinished"] else "not run"
                out.append(f"| {r['value']} | {_pct(r['paper_success'])} | 0 | {note} | | | | | | |")
                continue
            lo, hi = r["success_iqm_ci"]
            poi = r["success_poi"]
            poi_cell = "(main cell)" if r["value"] == main else (
                "-" if poi is None else f"{poi[0]:.2f} [{poi[1]:.2f}, {poi[2]:.2f}]")
            out.append(f"| {r['value']} | {_pct(r['paper_success'])} | {r['seeds']} | "
                       f"{_pm(r['success'], r['success_sd'], True)} | {r['success_iqm']:.1%} [{lo:.1%}, {hi:.1%}] | "
                       f"{poi_cell} | {r['trend']} | {_pm(r['return'], r['return_sd'], False)} | "
                       f"{r['episodes']:,.0f} | {r['minutes']:.1f} / {r['minutes_max']:.1f} |")
        few = [r for r in table_rows_ if 0 < r["seeds"] < PER_SEED_BELOW]
        if few:
            out += ["", f"Per-seed final values (cells with fewer than {PER_SEED_BELOW} seeds): "
                    + "; ".join(f"{k}={r['value']}: " + ", ".join(
                        f"s{s} {v:.1%} ({r['return_per_seed'][s]:.3f})" for s, v in r["success_per_seed"].items())
                                for r in few) + " (success, return in brackets)."]
        unfinished = sum(r["unfinished"] for r in table_rows_)
        if unfinished:
            out += ["", f"{unfinished} unfinished, interrupted or short-of-budget run(s) left out."]
        out.append("")
    out += ["Success and return from each run's last periodic evaluation read (deterministic policy, fixed "
            "evaluation seeds). Trend: the paper's cell is above or below its main cell; ours agrees when the "
            "95% interval of P(this > main cell) lies wholly on the same side of 1/2, differs when wholly on the "
            f"other, undecided otherwise (read only with at least {TREND_MIN_SEEDS} seeds in both cells). The "
            "paper's test rewards are not shown (not among the figures we hold).",
            ""]
    return "\n".join(out)


def curves_png(tables: list[Table], path: Path, n_grid: int = 100) -> None:
    """Success against training episodes, one panel per table: per cell the IQM over seeds with a 95%
    stratified-bootstrap band (seeds interpolated onto a common grid up to the shortest), the paper's success
    as a dashed level in the same colour."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(tables), figsize=(6 * len(tables), 4.2), squeeze=False)
    for ax, table in zip(axes[0], tables, strict=True):
        k = _short(table.ablation.key)
        x_end = max((float(r.evals[-1]["episodes"]) for runs in table.cells.values() for r in runs), default=1.0)
        for i, value in enumerate(sorted(set(table.cells) | set(table.ablation.paper_success))):
            colour = f"C{i % 10}"
            runs = table.cells.get(value, [])
            if runs:
                xs = [np.array([float(e["episodes"]) for e in r.evals]) for r in runs]
                ys = [np.array([float(e["eval/success_rate"]) for e in r.evals]) for r in runs]
                grid = np.linspace(0, min(x[-1] for x in xs), n_grid)
                middle, lo, hi = iqm_ci_curves(np.array([np.interp(grid, x, y) for x, y in zip(xs, ys, strict=True)]))
                ax.plot(grid, middle, color=colour, lw=2, label=f"{k}={value} ({len(runs)} seeds, IQM)")
                ax.fill_between(grid, lo, hi, color=colour, alpha=0.2)
            paper = table.ablation.paper_success.get(value)
            if paper is not None:
                ax.plot([0, x_end], [paper, paper], color=colour, ls="--", lw=1,
                        label=f"{k}={value}: paper {paper:.1%}" + ("" if runs else " (not run)"))
        ax.set_xlabel("training episodes")
        ax.set_ylabel("eval success rate")
        ax.set_ylim(-0.02, 1.02)
        ax.set_title(table_title(table), fontsize=8)
        ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def ablation(paths: list[Path], out: Path, budget: Budget | None = None,
             cap_minutes: float | None = None) -> list[dict[str, Any]]:
    """Write ``ablation.md``, ``ablation.json`` and ``ablation_curves.png`` for the runs in ``paths`` into ``out``,
    each run read at ``budget`` (default: at its end), with the cap's line when ``cap_minutes`` is given.

    Returns:
        One record per table: ``ablation`` (the varied key), ``fixed``, ``setting`` and ``rows`` (``table_rows``);
        with a cap also ``cap`` (``minutes``, ``episodes_within``: ``Cap.episodes``).
    """
    run_dirs = find_runs(paths)
    cap = None if cap_minutes is None else within_cap(run_dirs, cap_minutes)
    env, tables = build_tables(run_dirs, budget)
    rows = [table_rows(t) for t in tables]
    out.mkdir(parents=True, exist_ok=True)
    (out / "ablation.md").write_text(markdown(env, tables, rows, budget, cap))
    read_at = (budget or Budget()).label()
    extra = {} if cap is None else {"cap": {"minutes": cap.minutes, "episodes_within": cap.episodes}}
    records = [{"env": env, "read": read_at, "ablation": t.ablation.key, "fixed": dict(t.ablation.fixed),
                "setting": t.setting, "rows": r, **extra} for t, r in zip(tables, rows, strict=True)]
    (out / "ablation.json").write_text(json.dumps(records, indent=1))
    curves_png(tables, out / "ablation_curves.png")
    return records
