"""Render speed: frames per second of the scene renderers and of the Cooperation Graph panel.

    python benchmarks/render_speed.py [--seconds 3] [--size 512]

Each scene row plays episodes of one env under its scripted policy (so hunters hold invaders and workers
carry cargo, as in a real replay) and times only the ``render_*`` call of every step, at the default frame
size; the graph row times ``graph_panel`` on a random graph of the AII defaults (15 agents, 5 clusters,
15 targets). Each row prints two figures, medians over five windows of ``--seconds / 5`` each: frames per
second of this process's CPU time (``time.process_time``: drawing is single-threaded, and this figure moves
least when other processes share the cores) and frames per second of wall-clock time.

Measured on the 2-core Xeon box shared with two training runs (load 6-8, so wall-clock figures meant
nothing; frames per CPU-second, the range over three interleaved runs of ``--seconds 5``), the hand-written
numpy rasteriser of commit e4d27fb (this script run on ``git archive e4d27fb``) against Pillow, which also
draws target labels and legends the old frames did not have:

| row | numpy rasteriser | Pillow |
|---|---|---|
| AII scene 512x1024 | 83-86 | 68-71 |
| HCT scene 512x512 | 125-137 | 177-188 |
| CG graph panel 512x360 | 76-88 | 277-319 |
| `cg-agent render` frame, AII (scene + panel) | ~42 | ~56 |
| `cg-agent render` frame, HCT (scene + panel) | ~51 | ~113 |

The last two rows are ``1 / (1/scene + 1/panel)`` from the rows above. About half of an AII frame's time
under Pillow (profiled) is copying whole 1024x512 images: the cached background in, the frame out to numpy.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from cg_envs.core.aii_sim import AIISim
from cg_envs.core.hct_sim import HCTSim
from cg_envs.policies import ScriptedAII, ScriptedHCT
from cg_envs.render import render_aii, render_hct


def scene_fps(sim, policy, render, seconds: float, size: int) -> tuple[float, float]:
    """Median (CPU, wall) frames/s of ``render(sim, 0, size)`` over five windows, stepping ``sim`` between
    frames (the steps are not timed)."""
    sim.reset(seed=0)
    cpu_rates, wall_rates = [], []
    for _ in range(5):  # five timing windows
        frames, cpu, wall = 0, 0.0, 0.0
        while wall < seconds / 5:
            c0, w0 = time.process_time(), time.perf_counter()
            render(sim, 0, size=size)
            cpu, wall = cpu + time.process_time() - c0, wall + time.perf_counter() - w0
            frames += 1
            sim.step(policy.act(sim))
            if sim.done[0]:
                sim.reset_slots(sim.done)
        cpu_rates.append(frames / max(cpu, 1e-9))
        wall_rates.append(frames / wall)
    return float(np.median(cpu_rates)), float(np.median(wall_rates))


def graph_fps(seconds: float, size: int) -> tuple[float, float] | None:
    """Median (CPU, wall) frames/s of the CG graph panel, or ``None`` when ``cg_agent`` is not installed."""
    try:
        from cg_agent.graph_render import graph_panel
    except ImportError:
        return None
    rng = np.random.default_rng(0)
    names = [f"invader_{k}" for k in range(5)] + [f"landmark_{k}" for k in range(6)]
    names += [f"gather_{k}" for k in range(4)]
    graphs = [(rng.integers(0, 5, 15), rng.integers(0, len(names), 5)) for _ in range(16)]
    cpu_rates, wall_rates = [], []
    for _ in range(5):  # five timing windows
        frames, c0, w0 = 0, time.process_time(), time.perf_counter()
        while time.perf_counter() - w0 < seconds / 5:
            cluster_of, target_of = graphs[frames % len(graphs)]
            graph_panel(cluster_of, target_of, names, size)
            frames += 1
        cpu_rates.append(frames / max(time.process_time() - c0, 1e-9))
        wall_rates.append(frames / (time.perf_counter() - w0))
    return float(np.median(cpu_rates)), float(np.median(wall_rates))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="timing budget per row")
    parser.add_argument("--size", type=int, default=512, help="frame height in pixels")
    args = parser.parse_args()
    rows = [
        (f"AII scene ({args.size}x{2 * args.size})",
         scene_fps(AIISim(n_envs=1), ScriptedAII(), render_aii, args.seconds, args.size)),
        (f"HCT scene ({args.size}x{args.size})",
         scene_fps(HCTSim(n_envs=1), ScriptedHCT(), render_hct, args.seconds, args.size)),
        (f"CG graph panel ({args.size}x360)", graph_fps(args.seconds, args.size)),
    ]
    print(f"{'':<28} {'frames/CPU-s':>12} {'frames/wall-s':>13}")
    for label, rates in rows:
        if rates is not None:
            print(f"{label:<28} {rates[0]:>12.1f} {rates[1]:>13.1f}", flush=True)

if __name__ == "__main__":
    main()
