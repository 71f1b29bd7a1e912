"""How often a trained CG-MARL controller does nothing, in the head start and after it, per half.

    python benchmarks/noop_by_phase.py RUN [RUN ...] [--checkpoint latest] [--episodes 256] [--out FILE]

A win of the paper-setting AII needs the graph set in the head start (15 decisions before the first env step) and
then held still (``aii_trap.py``: a perfect head start loses a fifth of its wins to 2% random decisions after it;
``aii_first_win.py``: a uniform head start followed by no-ops wins one episode in 12,500). ``rollout/noop_fraction``
in ``progress.csv`` mixes the two phases and needs both halves to do nothing; this script separates them. For each
run it plays ``--episodes`` fresh episodes (seeded from ``--seed``, far from the evaluation seeds) with the
run's policy, sampled as in training (``stochastic``) and deterministic (as evaluated), and counts, over every
decision of those episodes, the share whose agent half (ACG) and whose designation half (CDG) is a no-op
(``src == dst``), separately for the head start (the decisions before env step ``head_start_steps``) and after
it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from cg_agent.cg_core import CGCore


def noop_shares(model, cfg, graph_init, episodes: int, seed: int, deterministic: bool) -> dict[str, tuple]:
    """``{"head start": (decisions, ACG share, CDG share), "after": (...)}`` over ``episodes`` episodes.

    Each slot plays one episode; a slot whose episode has ended is reset (the batch keeps its shape) and its
    later decisions are not counted.
    """
    core = CGCore(cfg.cg_config(), episodes)
    core.graph.set_init(*graph_init)
    core.reset(seed=seed)
    head_steps = core.config.head_start_steps
    tally = {"head start": np.zeros(3), "after": np.zeros(3)}
    counting = np.ones(episodes, dtype=bool)
    while counting.any():
        actions, _ = model.predict(core.observe(), deterministic=deterministic)
        actions = np.asarray(actions)
        in_head = core.sim.t < head_steps
        for phase, rows in (("head start", counting & in_head), ("after", counting & ~in_head)):
            tally[phase] += [rows.sum(), (actions[rows, 0] == actions[rows, 1]).sum(),
                             (actions[rows, 2] == actions[rows, 3]).sum()]
        _, ended, _ = core.step(actions)
        counting &= ~ended
        if ended.any():
            core.reset_slots(np.flatnonzero(ended))
    return {phase: (int(n), a / max(n, 1), c / max(n, 1)) for phase, (n, a, c) in tally.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path, help="CG-MARL run directories")
    parser.add_argument("--checkpoint", default="latest", choices=("latest", "best"))
    parser.add_argument("--episodes", type=int, default=256, help="episodes per run and mode")
    parser.add_argument("--seed", type=int, default=5_000_000, help="episode k is seeded seed + k")
    parser.add_argument("--out", default=None, help="also write the table as Markdown to this path")
    args = parser.parse_args()
    if args.episodes < 1:
        parser.error("--episodes must be >= 1")
    import torch

    from cg_agent.train import load_run_model

    torch.set_num_threads(1)
    lines = ["| run | policy | phase | decisions | ACG no-op | CDG no-op |", "|---|---|---|---:|---:|---:|"]
    for run in args.runs:
        cfg, model, graph_init = load_run_model(run, args.checkpoint)
        for mode, deterministic in (("stochastic", False), ("deterministic", True)):
            for phase, (n, ac, cd) in noop_shares(model, cfg, graph_init, args.episodes, args.seed,
                                                   deterministic).items():
                lines.append(f"| {run} | {mode} | {phase} | {n:,} | {ac:.1%} | {cd:.1%} |")
                print(lines[-1], flush=True)
    if args.out:
        head = ["# No-op shares by phase", "",
                f"Command: `python benchmarks/noop_by_phase.py {' '.join(map(str, args.runs))} --checkpoint "
                f"{args.checkpoint} --episodes {args.episodes} --seed {args.seed} --out {args.out}`", "",
                "Share of each half's decisions that do nothing (src == dst), in the head start and after it, over "
                f"{args.episodes} fresh episodes per run and policy (the script's docstring).", ""]
        with open(args.out, "w") as f:
            f.write("\n".join(head + lines) + "\n")


if __name__ == "__main__":
    main()
