"""Stochastic rollouts against deterministic evaluations late in training, from runs' ``progress.csv``.

    python benchmarks/rollout_vs_eval.py RUN [RUN ...] --from EPISODES

Prints a Markdown table: per run, over the updates at or after ``EPISODES`` training episodes, the mean rollout
success (the training policy, sampled), the mean periodic evaluation success (its mode, on the fixed evaluation
seeds), the mean policy entropy (``-train/entropy_loss``) and the mean entropy coefficient where it was logged.
A large gap between the first two says the sampled policy is far noisier than its mode.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path


def _mean(values: list[float]) -> str:
    return f"{sum(values) / len(values):.3f}" if values else "-"


def row(run: Path, start: int) -> str:
    """The table row of ``run`` over its updates from ``start`` episodes on."""
    with (run / "progress.csv").open(newline="") as f:
        late = [r for r in csv.DictReader(f) if int(r["episodes"]) >= start]

    def col(key: str, sign: float = 1.0) -> list[float]:
        return [sign * float(r[key]) for r in late if r.get(key) not in (None, "", "nan")]

    return (f"| {run} | {len(late)} | {_mean(col('rollout/success_rate'))} | {_mean(col('eval/success_rate'))} "
            f"| {_mean(col('train/entropy_loss', -1.0))} | {_mean(col('train/ent_coef'))} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="run directories (each with progress.csv)")
    parser.add_argument("--from", dest="start", type=int, default=0, metavar="EPISODES",
                        help="only the updates at or after this many training episodes")
    args = parser.parse_args()
    print(f"Updates from {args.start:,} training episodes on.\n")
    print("| run | updates | rollout success | evaluation success | policy entropy (nats) | entropy coefficient |")
    print("|---|---|---|---|---|---|")
    for run in args.runs:
        print(row(run, args.start))


if __name__ == "__main__":
    main()
