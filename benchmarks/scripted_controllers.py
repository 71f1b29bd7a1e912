"""Success of the scripted and random controllers, raw-action and Cooperation-Graph, on seeded episodes.

    python benchmarks/scripted_controllers.py --episodes 1000 --out results/benchmarks/scripted_controllers.md

Episode ``k`` uses seed ``k`` (one batch of ``--episodes`` slots). Rows: the raw-action scripted controllers
(AII also with other lead factors: 0.5-0.95 win, 1.0 collapses), random actions, the scripted
CG controllers and random adjustments, and the HCT CG controller across cluster counts K and decision
intervals t_deg (the paper's ablation axes, here for the scripted controller, not a learner).
"""

from __future__ import annotations

import argparse

import numpy as np

from cg_agent.cg_core import CGConfig
from cg_agent.evaluation import evaluate_controller, scripted_controller
from cg_agent.scripted_cg import RandomAdjustments, ScriptedCGAII, ScriptedCGHCT
from cg_envs.policies import RandomPolicy, ScriptedAII, ScriptedHCT
from cg_envs.rollout import RolloutSummary, evaluate_raw


def describe(label: str, s: RolloutSummary, max_cycles: int) -> str:
    """One Markdown row: success, by-time-limit share, return, lengths."""
    early = (s.success & (s.lengths < max_cycles)).mean()
    return (f"| {label} | {s.success.mean():.1%} | {early:.1%} | {s.returns.mean():.3f} | {s.lengths.mean():.1f} "
            f"| {np.median(s.lengths):.0f} | {s.lengths.max()} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--out", default=None, help="also write the table as Markdown to this path")
    args = parser.parse_args()
    n = args.episodes
    rows = []

    def add(label: str, summary: RolloutSummary, max_cycles: int) -> None:
        rows.append(describe(label, summary, max_cycles))
        print(rows[-1], flush=True)

    add("AII raw, scripted (lead 0.8)", evaluate_raw("aii", ScriptedAII(), n), 140)
    for lead in (0.0, 0.5, 0.95, 1.0):
        add(f"AII raw, scripted, lead {lead}", evaluate_raw("aii", ScriptedAII(lead=lead), n), 140)
    add("AII raw, random actions", evaluate_raw("aii", RandomPolicy(seed=0), n), 140)
    add("HCT raw, scripted", evaluate_raw("hct", ScriptedHCT(), n), 150)
    add("HCT raw, random actions", evaluate_raw("hct", RandomPolicy(seed=0), n), 150)
    for env, ctrl in (("aii", ScriptedCGAII()), ("hct", ScriptedCGHCT())):
        cycles = 140 if env == "aii" else 150
        add(f"{env.upper()} CG, scripted", evaluate_controller(scripted_controller(ctrl), CGConfig(env=env), n, 0),
            cycles)
        add(f"{env.upper()} CG, random adjustments",
            evaluate_controller(scripted_controller(RandomAdjustments(seed=0)), CGConfig(env=env), n, 0), cycles)
    for k in (4, 5, 8, 10):
        cfg = CGConfig(env="hct", n_clusters=k)
        add(f"HCT CG, scripted, K={k}, t_deg=25", evaluate_controller(scripted_controller(ScriptedCGHCT()), cfg, n, 0),
            150)
    for t in (5, 10, 15):
        cfg = CGConfig(env="hct", t_deg=t)
        add(f"HCT CG, scripted, K=6, t_deg={t}", evaluate_controller(scripted_controller(ScriptedCGHCT()), cfg, n, 0),
            150)
    if args.out:
        head = [
            "# Scripted and random controllers",
            "",
            f"Command: `python benchmarks/scripted_controllers.py --episodes {n} --out {args.out}`",
            "",
            f"{n} episodes each, episode k seeded k. 'Won early' is the share won before the time limit (AII: threat",
            "cleared; HCT: every success ends early). Lengths are env steps.",
            "",
            "| controller | success | won early | mean return | mean length | median length | max length |",
            "|---|---:|---:|---:|---:|---:|---:|",
        ]
        with open(args.out, "w") as f:
            f.write("\n".join(head + rows) + "\n")


if __name__ == "__main__":
    main()
