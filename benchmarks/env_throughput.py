"""Env throughput, side by side in one process: MPE2 simple_spread, our ParallelEnvs, our batched cores.

    python benchmarks/env_throughput.py --out results/benchmarks/env_throughput.md

Every figure is env-steps/s and agent-steps/s (env-steps x agents) with observations built. Actions are
uniform random, drawn before timing and cycled, so that action sampling is not timed for anyone. HCT is
also timed under the scripted policy (random actions never attach a worker, so they understate HCT's
cost); there only the env step and the observations are timed, not the policy. Needs ``pip install mpe2``
for the reference rows (they are skipped with a note otherwise).
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from baselines.spread_batched import import_mpe2_spread
from cg_agent.loop_machine import cpu_model
from cg_envs import aii_v0, hct_v0
from cg_envs.core.aii_sim import AIISim
from cg_envs.core.hct_sim import HCTSim
from cg_envs.policies import ScriptedHCT


def time_parallel(env, seconds: float, pool_size: int = 64) -> float:
    """Env-steps/s of a PettingZoo ParallelEnv under a pool of pre-drawn random action dicts."""
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    pool = []
    for _ in range(pool_size):
        actions = {}
        for a in env.possible_agents:
            space = env.action_space(a)
            if hasattr(space, "n"):
                actions[a] = int(rng.integers(space.n))
            else:
                actions[a] = rng.uniform(space.low, space.high).astype(space.dtype)
        pool.append(actions)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        acts = pool[steps % pool_size]
        env.step({a: acts[a] for a in env.agents} if len(env.agents) != len(acts) else acts)
        steps += 1
        if not env.agents:
            env.reset()
    return steps / (time.perf_counter() - start)


def time_batched(sim, seconds: float, policy=None, reuse: bool = False) -> float:
    """Batch-steps/s of a batched core (step + observations; auto-reset of finished slots included).

    ``reuse=True`` writes the observations into one preallocated buffer (``observations(out=...)``) instead of
    a fresh array each step.
    """
    sim.reset(seed=0)
    buf = np.empty((sim.n_envs, sim.n_agents, sim.obs_dim), dtype=np.float32) if reuse else None
    rng = np.random.default_rng(0)
    pool = rng.uniform(-1, 1, (8, sim.n_envs, sim.n_agents, sim.act_dim))
    steps, timed, wall = 0, 0.0, time.perf_counter()
    while time.perf_counter() - wall < seconds:
        actions = policy.act(sim) if policy is not None else pool[steps % len(pool)]
        start = time.perf_counter()
        sim.step(actions)
        sim.observations(out=buf)
        if sim.done.any():
            sim.reset_slots(sim.done)
        timed += time.perf_counter() - start
        steps += 1
    return steps / timed


def machine() -> str:
    """One line describing this machine."""
    return (f"{cpu_model()} x {os.cpu_count()}; {os.cpu_count()} logical CPUs; Python {platform.python_version()}; "
            f"numpy {np.__version__}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="timing window per row")
    parser.add_argument("--out", default=None, help="also write the table as Markdown to this path")
    args = parser.parse_args()
    rows: list[tuple[str, int, float]] = []  # (label, agents per env-step, env-steps/s)

    def add(label: str, n_agents: int, env_steps: float) -> None:
        rows.append((label, n_agents, env_steps))
        print(f"{label:<48} {env_steps:>12,.0f} env-steps/s {env_steps * n_agents:>14,.0f} agent-steps/s", flush=True)

    mpe = {}
    try:
        # mpe2 1.1 ships simple_spread_v3; 1.2 renamed it simple_spread_v4 (the same env by default)
        spread = import_mpe2_spread()  # ImportError: not installed
        version = spread.__name__.rsplit(".", 1)[-1]
        for n in (15, 50):
            rate = time_parallel(spread.parallel_env(N=n, max_cycles=25), args.seconds)
            mpe[n] = rate
            add(f"MPE2 {version} ParallelEnv N={n}", n, rate)
    except ImportError:
        print("mpe2 not installed (pip install mpe2): reference rows skipped")
    aii_rate = time_parallel(aii_v0.parallel_env(), args.seconds)
    add("AII ParallelEnv (N=15)", 15, aii_rate)
    hct_rate = time_parallel(hct_v0.parallel_env(), args.seconds)
    add("HCT ParallelEnv (N=50), random actions", 50, hct_rate)
    best = {"aii": 0.0, "aii-reuse": 0.0, "hct-random": 0.0, "hct-scripted": 0.0}
    for B in (1, 64, 256, 1024):
        rate = time_batched(AIISim(n_envs=B), args.seconds)
        add(f"AII batched core B={B}", 15 * B, rate)
        best["aii"] = max(best["aii"], rate * 15 * B)
        rate = time_batched(AIISim(n_envs=B), args.seconds, reuse=True)
        add(f"AII batched core B={B}, obs into a reused buffer", 15 * B, rate)
        best["aii-reuse"] = max(best["aii-reuse"], rate * 15 * B)
    for B in (1, 64, 256, 1024):
        rate = time_batched(HCTSim(n_envs=B), args.seconds)
        add(f"HCT batched core B={B}, random actions", 50 * B, rate)
        best["hct-random"] = max(best["hct-random"], rate * 50 * B)
        rate = time_batched(HCTSim(n_envs=B), args.seconds, policy=ScriptedHCT())
        add(f"HCT batched core B={B}, scripted policy", 50 * B, rate)
        best["hct-scripted"] = max(best["hct-scripted"], rate * 50 * B)

    summary = [
        f"best AII batched: {best['aii']:,.0f} agent-steps/s with a fresh observation array per step, "
        f"{best['aii-reuse']:,.0f} with observations(out=buffer) (target >= 2,000,000)",
        f"best HCT batched: {best['hct-random']:,.0f} (random) / {best['hct-scripted']:,.0f} (scripted) "
        "agent-steps/s (target >= 1,500,000)",
    ]
    if mpe:
        summary += [
            f"AII ParallelEnv / MPE2 N=15: {aii_rate / mpe[15]:.1f}x (target >= 20x)",
            f"HCT ParallelEnv / MPE2 N=50: {hct_rate / mpe[50]:.1f}x (target >= 100x)",
        ]
    print("\n".join(summary))
    if args.out:
        lines = [
            "# Env throughput",
            "",
            f"Command: `python benchmarks/env_throughput.py --seconds {args.seconds:g} --out {args.out}`",
            "",
            f"Machine: {machine()}. One process, one thread, observations built every step.",
            "",
            "| what | env-steps/s | agent-steps/s |",
            "|---|---:|---:|",
        ]
        lines += [f"| {label} | {rate:,.0f} | {rate * n:,.0f} |" for label, n, rate in rows]
        lines += ["", *[f"* {s}" for s in summary], ""]
        with open(args.out, "w") as f:
            f.write("\n".join(lines))


if __name__ == "__main__":
    main()
