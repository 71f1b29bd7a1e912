"""When runs first reach given evaluation success rates, and their learning curves.

Reads each run directory's ``eval.csv`` (the periodic deterministic evaluations) and prints one Markdown row
per run: episodes and training minutes at which the evaluation success first reached each threshold, the
best and last evaluation, and ``evaluate_1000.json`` when present. ``--png`` draws success against episodes
(one line per run, one panel per ``--group``).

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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run directories (each with eval.csv)")
    parser.add_argument("--thresholds", type=float, nargs="+", default=[0.8, 0.9, 0.95])
    parser.add_argument("--png", type=Path, help="write the learning curves here")
    parser.add_argument("--title", default="evaluation success", help="figure title")
    args = parser.parse_args()

    header = ["run"] + [f"{t:.0%} at episodes (min)" for t in args.thresholds]
    header += ["best eval", "last eval (episodes, min)", "1,000 evaluation episodes"]
    print("| " + " | ".join(header) + " |")
    print("|" + "|".join("---" for _ in header) + "|")
    curves = {}
    for run in args.runs:
        rows = read_eval(run)
        curves[run] = rows
        cells = [str(run)]
        for hit in milestones(rows, args.thresholds).values():
            cells.append("not reached" if hit is None else f"{hit[0]:,.0f} ({hit[1]:.1f})")
        best = max((r.get("eval/success_rate", 0.0) for r in rows), default=float("nan"))
        last = rows[-1] if rows else {}
        cells.append(f"{best:.1%}")
        cells.append(f"{last.get('eval/success_rate', float('nan')):.1%} ({last.get('episodes', 0):,.0f}, "
                     f"{last.get('wall_seconds', 0) / 60:.1f})")
        final = run / "evaluate_1000.json"
        cells.append(f"{json.loads(final.read_text())['success_rate']:.1%}" if final.exists() else "-")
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
