"""Learning-curve PNG of a run: evaluation success and training return against episodes and wall-clock.

    python -m cg_agent.plots RUN [--png PATH]      # default RUN/eval_curve.png

``cg-agent train`` writes it at the end of every run.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path


def eval_curve_png(run: Path, path: Path | None = None) -> Path:
    """Plot ``RUN/eval.csv`` and ``RUN/progress.csv``; return the PNG path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = path or run / "eval_curve.png"
    with (run / "eval.csv").open() as f:
        evals = list(csv.DictReader(f))
    with (run / "progress.csv").open() as f:
        progress = list(csv.DictReader(f))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    ep = [int(r["episodes"]) for r in evals]
    minutes = [float(r["wall_seconds"]) / 60 for r in evals]
    success = [float(r["eval/success_rate"]) for r in evals]
    axes[0].plot(ep, success, marker=".", label="eval success (deterministic, fixed seeds)")
    train_ep = [int(r["episodes"]) for r in progress if r["rollout/success_rate"] != ""]
    train_sr = [float(r["rollout/success_rate"]) for r in progress if r["rollout/success_rate"] != ""]
    axes[0].plot(train_ep, train_sr, alpha=0.4, label="training episodes' success")
    axes[0].set_xlabel("training episodes")
    axes[0].set_ylabel("success rate")
    axes[0].set_ylim(-0.02, 1.02)
    axes[0].legend(loc="lower right", fontsize=8)
    axes[1].plot(minutes, success, marker=".", color="C0")
    axes[1].set_xlabel("wall-clock minutes")
    axes[1].set_ylabel("eval success rate")
    axes[1].set_ylim(-0.02, 1.02)
    ax2 = axes[1].twinx()
    ax2.plot([float(r["wall_seconds"]) / 60 for r in progress if r["rollout/ep_rew_mean"] != ""],
             [float(r["rollout/ep_rew_mean"]) for r in progress if r["rollout/ep_rew_mean"] != ""],
             color="C2", alpha=0.5)
    ax2.set_ylabel("training return (mean of last 100 episodes)", color="C2")
    fig.suptitle(f"{run}")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run")
    parser.add_argument("--png", default=None)
    args = parser.parse_args()
    print(eval_curve_png(Path(args.run), Path(args.png) if args.png else None))


if __name__ == "__main__":
    main()
