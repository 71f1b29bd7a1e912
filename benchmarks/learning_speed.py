"""Learning speed of CG-MARL: episodes and wall-clock until the evaluation success first reaches 80/90/95%.

    python benchmarks/learning_speed.py --case small --minutes 10     # the aii_small demo (the main job)
    python benchmarks/learning_speed.py --case full --minutes 60      # the paper's AII (cg_agent/configs/aii.toml)
    python benchmarks/learning_speed.py --runs runs/aii/cg_marl/seed0 # read finished runs, no training

Each case trains its embedded config (``CASES``) into ``--out-root/<case>_seed<S>`` and then reads that run's
``eval.csv``. Evaluations are deterministic, on the fixed evaluation seeds.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

CASES = {"small": "aii_small", "full": "aii"}
"""Case -> the embedded config (preset) it trains."""
THRESHOLDS = (0.8, 0.9, 0.95)


def first_crossings(run: Path) -> list[tuple[float, int | None, float | None]]:
    """``(threshold, episodes, wall_seconds)`` of the first evaluation at or above each threshold."""
    with (run / "eval.csv").open() as f:
        rows = list(csv.DictReader(f))
    out = []
    for th in THRESHOLDS:
        hit = next((r for r in rows if float(r["eval/success_rate"]) >= th), None)
        out.append((th, int(hit["episodes"]) if hit else None, float(hit["wall_seconds"]) if hit else None))
    return out


def report(name: str, run: Path) -> None:
    """Print the crossings of one run."""
    with (run / "eval.csv").open() as f:
        rows = list(csv.DictReader(f))
    last = rows[-1] if rows else None
    print(f"{name}: {run}")
    for th, episodes, wall in first_crossings(run):
        if episodes is None:
            print(f"  {th:.0%}: not reached")
        else:
            print(f"  {th:.0%}: {episodes:,} episodes, {wall / 60:.1f} min")
    if last:
        print(f"  last evaluation: {float(last['eval/success_rate']):.1%} after {int(last['episodes']):,} episodes, "
              f"{float(last['wall_seconds']) / 60:.1f} min")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", choices=sorted(CASES), action="append", default=[])
    parser.add_argument("--minutes", type=float, default=10.0, help="training budget per case")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out-root", default="runs/learning_speed")
    parser.add_argument("--runs", nargs="*", default=[], help="existing run directories to report instead")
    args = parser.parse_args()
    for run in args.runs:
        report(Path(run).name, Path(run))
    if not args.runs and not args.case:
        args.case = ["small"]
    if args.case:
        from cg_agent.train import train
        from cg_agent.train_config import load_config

        for case in args.case:
            run = Path(args.out_root) / f"{case}_seed{args.seed}"
            cfg = load_config(None, CASES[case], seed=args.seed, minutes=args.minutes, episodes=None)
            train(cfg, run, progress=False)
            report(case, run)


if __name__ == "__main__":
    main()
