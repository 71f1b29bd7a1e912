"""When runs first reach given evaluation success rates, and their learning curves.

Reads each run directory's ``eval.csv`` (the periodic deterministic evaluations) and prints one Markdown row
per run: episodes and training minutes at which the evaluation success first reached each threshold, the
best and last evaluation, ``evaluate_1000.json`` (the best checkpoint) and ``evaluate_1000_latest.json`` (the
last one) when present. ``--windows A B ...`` adds the mean (and range) of the evaluations in each episode window
[A, B), ..., [last edge, end of run): how settled a policy is, which one evaluation does not show. ``--png``
draws success against episodes (one line per run).

Usage::

    python benchmarks/learning_milestones.py results/hct/cg_marl_ar/seed* --png results/hct/curves.png
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path


def read_eval(run: Path) -> list[dict[str, float]]:
    """The rows of ``run/eval.csv`` as floats (empty cells skipped)."""
    with open(run / "eval.csv", newline="") as f:
        return [{k: float(v) for k, v in row.items() if v not in ("", None)} for row in csv.DictReader(f)]


def milestones(rows: list[dict[str, float]], thresholds: list[float]) -> dict[float, tuple[float, float] | None]:
    """First (episodes, training minutes) with ``eval/success_rate >= threshold``, or None."""
    out: dict[float, tuple[float, float] | None] = {}
    for threshold in thresholds:
        hit = next((r for r in rows if r.get("eval/success_rate", -1.0) >= threshold), None)
        out[threshold] = None if hit is None else (hit["episodes"], hit["wall_seconds"] / 60.0)
    return out


def window_means(rows: list[dict[str, float]], edges: list[float]) -> list[tuple[float, float, float] | None]:
    """(mean, min, max) of ``eval/success_rate`` over the evaluations in each window ``[edges[i], edges[i+1])``
    and ``[edges[-1], end)``, or None for a window without evaluations."""
    out: list[tuple[float, float, float] | None] = []
    for lo, hi in zip(edges, [*edges[1:], float("inf")], strict=True):
        values = [r["eval/success_rate"] for r in rows if lo <= r["episodes"] < hi and "eval/success_rate" in r]
        out.append((sum(values) / len(values), min(values), max(values)) if values else None)
    return out


def _edge(x: float) -> str:
    return f"{x / 1000:g}k"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run directories (each with eval.csv)")
    parser.add_argument("--thresholds", type=float, nargs="+", default=[0.8, 0.9, 0.95])
    parser.add_argument("--png", type=Path, help="write the learning curves here")
    parser.add_argument("--title", default="evaluation success", help="figure title")
    parser.add_argument("--windows", type=float, nargs="+", default=[], metavar="EPISODES",
                        help="window edges in training episodes (ascending): mean evaluation per window")
    args = parser.parse_args()
    pairs = list(zip(args.windows, args.windows[1:], strict=False))  # consecutive edges
    if any(b <= a for a, b in pairs):
        parser.error(f"--windows must ascend, got {args.windows}")

    header = ["run"] + [f"{100 * t:g}% at episodes (min)" for t in args.thresholds]
    header += [f"mean eval {_edge(a)}-{_edge(b)} (range)" for a, b in pairs]
    header += [f"mean eval from {_edge(args.windows[-1])} (range)"] if args.windows else []
    header += ["best eval", "last eval (episodes, min)", "1,000 evaluation episodes (best / latest checkpoint)"]
    print("| " + " | ".join(header) + " |")
    print("|" + "|".join("---" for _ in header) + "|")
    curves = {}
    for run in args.runs:
        rows = read_eval(run)
        curves[run] = rows
        cells = [str(run)]
        for hit in milestones(rows, args.thresholds).values():
            cells.append("not reached" if hit is None else f"{hit[0]:,.0f} ({hit[1]:.1f})")
        for w in window_means(rows, args.windows) if args.windows else []:
            cells.append("-" if w is None else f"{w[0]:.1%} ({w[1]:.1%}-{w[2]:.1%})")
        best = max((r.get("eval/success_rate", 0.0) for r in rows), default=float("nan"))
        last = rows[-1] if rows else {}
        cells.append(f"{best:.1%}")
        cells.append(f"{last.get('eval/success_rate', float('nan')):.1%} ({last.get('episodes', 0):,.0f}, "
                     f"{last.get('wall_seconds', 0) / 60:.1f})")
        finals = [run / "evaluate_1000.json", run / "evaluate_1000_latest.json"]
        cells.append(" / ".join(f"{json.loads(f.read_text())['success_rate']:.1%}" if f.exists() else "-"
                                for f in finals))
        print("| " + " | ".join(cells) + " |")

    if args.png:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 4))
        for run, rows in curves.items():
            ax.plot([r["episodes"] for r in rows], [r.get("eval/success_rate", 0.0) for r in rows], label=str(run))
        ax.set_xlabel("training episodes")
        ax.set_ylabel("evaluation success rate")
        ax.set_ylim(-0.02, 1.02)
        ax.set_title(args.title)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(args.png, dpi=100)
        print(f"wrote {args.png}")


if __name__ == "__main__":
    main()
