"""Soak test of the batched cores: 10M agent-steps per env and policy, watching memory and finiteness.

    python benchmarks/soak.py --out results/benchmarks/soak.md

For each env (AII, HCT) and policy (uniform random, the scripted controller) one batched core of ``--n-envs``
slots steps with auto-reset until ``--agent-steps`` agent-steps (env steps x agents) have been taken. Every
million agent-steps it prints the process's resident memory (RSS); after every step it checks the
observations, the state and the rewards for a non-finite value and counts any it finds. A leak shows as RSS
that keeps growing after the first million; a numerical fault as a non-zero count.
"""

from __future__ import annotations

import argparse
import platform
import resource
import time

import numpy as np

from cg_envs import get_entry
from cg_envs.policies import make_policy


def rss_mib() -> float:
    """The process's current resident memory in MiB (from /proc; the peak where /proc is missing)."""
    try:
        with open("/proc/self/statm") as f:
            pages = int(f.read().split()[1])
        return pages * resource.getpagesize() / 2**20
    except OSError:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def soak(env: str, policy_name: str, agent_steps: int, n_envs: int, seed: int = 0) -> dict:
    """Step one core until ``agent_steps`` agent-steps; return the RSS trace, non-finite count and outcomes."""
    sim = get_entry(env).load_sim_cls()(None, n_envs)
    policy = make_policy(env, policy_name, seed=seed)
    sim.reset(seed=seed)
    obs = np.empty((n_envs, sim.n_agents, sim.obs_dim), dtype=np.float32)
    done_steps, next_mark, trace = 0, 1_000_000, []
    nonfinite = episodes = successes = 0
    start = time.perf_counter()
    while done_steps < agent_steps:
        result = sim.step(policy.act(sim))
        sim.observations(out=obs)
        nonfinite += int((~np.isfinite(obs)).sum() + (~np.isfinite(sim.state())).sum()
                         + (~np.isfinite(result.reward)).sum())
        ended = result.terminated
        if ended.any():
            episodes += int(ended.sum())
            successes += int(result.success.sum())
            sim.reset_slots(np.flatnonzero(ended))
        done_steps += n_envs * sim.n_agents
        if done_steps >= next_mark:
            trace.append((done_steps, rss_mib()))
            print(f"{env} {policy_name}: {done_steps / 1e6:5.1f}M agent-steps, RSS {trace[-1][1]:7.1f} MiB, "
                  f"non-finite {nonfinite}", flush=True)
            next_mark += 1_000_000
    return {"env": env, "policy": policy_name, "agent_steps": done_steps, "seconds": time.perf_counter() - start,
            "trace": trace, "nonfinite": nonfinite, "episodes": episodes, "successes": successes}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agent-steps", type=int, default=10_000_000, help="agent-steps per env and policy")
    parser.add_argument("--n-envs", type=int, default=256, help="slots of the batched core")
    parser.add_argument("--out", default=None, help="also write the Markdown report here")
    args = parser.parse_args()
    results = [soak(env, policy, args.agent_steps, args.n_envs)
               for env in ("aii", "hct") for policy in ("random", "scripted")]
    lines = [
        "# Soak: batched cores, 10M agent-steps per env and policy",
        "",
        f"`python benchmarks/soak.py` ({args.n_envs} slots, auto-reset; {platform.processor() or platform.machine()}, "
        "a shared 2-core box). RSS is the whole process's resident memory after each million agent-steps;",
        "non-finite counts every NaN/inf found in observations, state and rewards after every step.",
        "",
        "| env | policy | agent-steps | episodes | success | non-finite | RSS at 1M (MiB) | RSS at end (MiB) "
        "| RSS growth after 1M | minutes |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        first, last = r["trace"][0][1], r["trace"][-1][1]
        lines.append(f"| {r['env']} | {r['policy']} | {r['agent_steps']:,} | {r['episodes']:,} | "
                     f"{r['successes'] / max(r['episodes'], 1):.3f} | {r['nonfinite']} | {first:.1f} | {last:.1f} | "
                     f"{last - first:+.1f} MiB | {r['seconds'] / 60:.1f} |")
    lines += ["", "RSS every million agent-steps (MiB):", ""]
    for r in results:
        lines.append(f"* {r['env']} {r['policy']}: " + ", ".join(f"{rss:.1f}" for _, rss in r["trace"]))
    report = "\n".join(lines) + "\n"
    print(report)
    if args.out:
        with open(args.out, "w") as f:
            f.write(report)


if __name__ == "__main__":
    main()
