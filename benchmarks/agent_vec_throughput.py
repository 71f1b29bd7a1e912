"""Agent-steps/s of ``AgentVecEnv`` against the SuperSuit recipe for the same envs, in one process.

    python benchmarks/agent_vec_throughput.py --out results/benchmarks/agent_vec_throughput.md

For AII and HCT (default configs) and each ``n_envs``, both vector envs expose ``n_envs * N`` agent slots to
SB3 and are stepped with uniform random actions, drawn before timing and cycled; observations are built
every step, auto-resets included. An agent-step is one step of one slot.

* AgentVecEnv: ``baselines.agent_vec_env.AgentVecEnv(env, n_envs)`` (one batched core).
* SuperSuit: ``baselines.supersuit_recipe.supersuit_vec_env(env, n)``, i.e.
  ``concat_vec_envs_v1(pettingzoo_env_to_vec_env_v1(black_death_v3(parallel_env())), n, num_cpus=0,
  base_class="stable_baselines3")``, the usual recipe for parameter-shared PPO on PettingZoo (``num_cpus`` 0
  and 1 both give SuperSuit's one-process ``ConcatVecEnv``). SuperSuit 3.11.0's ``black_death_v3`` computes
  "episode over" as ``(terminations & truncations).all()``, which never holds for envs that terminate without
  truncating (ours), so the vector env steps past the end and our env raises; upstream fixed it to ``|``
  after 3.11.0 (Farama-Foundation/SuperSuit#265). The recipe's black-death wrapper only adds the missing
  episode end, and its seeding wrapper only passes ``seed()`` on to the next reset; the per-step work is
  SuperSuit's.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import time

import numpy as np

from baselines.agent_vec_env import AgentVecEnv
from baselines.supersuit_recipe import supersuit_vec_env

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from env_throughput import machine  # noqa: E402  (a sibling script, not a package)


def time_vec_env(venv, seconds: float, pool_size: int = 8) -> float:
    """Agent-steps/s of an SB3 VecEnv under a pool of pre-drawn random actions."""
    rng = np.random.default_rng(0)
    pool = rng.uniform(-1, 1, (pool_size, venv.num_envs, *venv.action_space.shape)).astype(np.float32)
    venv.reset()
    venv.step(pool[0])  # warm-up: lazily built tables, first-call overheads
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        venv.step(pool[steps % pool_size])
        steps += 1
    return steps * venv.num_envs / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=3.0, help="timing window per row")
    parser.add_argument("--sizes", type=int, nargs="+", default=[16, 64], help="n_envs values")
    parser.add_argument("--envs", nargs="+", default=["aii", "hct"], choices=["aii", "hct"], help="benchmarks")
    parser.add_argument("--note", default="", help="a sentence on the conditions (e.g. other jobs on the box)")
    parser.add_argument("--out", default=None, help="also write the table as Markdown to this path")
    args = parser.parse_args()

    rows: list[tuple[str, int, int, float, float]] = []  # (env, n_envs, slots, ours, supersuit)
    header = f"{'env':<5} {'n_envs':>6} {'slots':>6} {'AgentVecEnv':>14} {'SuperSuit':>12} {'speed-up':>9}"
    print(header + "  (agent-steps/s)")
    for env in args.envs:
        for n in args.sizes:
            ours_env = AgentVecEnv(env, n_envs=n)
            ours = time_vec_env(ours_env, args.seconds)
            theirs_env = supersuit_vec_env(env, n)
            theirs = time_vec_env(theirs_env, args.seconds)
            theirs_env.close()
            rows.append((env, n, ours_env.num_envs, ours, theirs))
            print(f"{env:<5} {n:>6} {ours_env.num_envs:>6} {ours:>14,.0f} {theirs:>12,.0f} {ours / theirs:>8.1f}x",
                  flush=True)

    if args.out:
        command = shlex.join(["python", *sys.argv])
        lines = [
            "# AgentVecEnv throughput",
            "",
            f"Command: `{command}`",
            "",
            f"Machine: {machine()}. One process, one thread, default env configs, random actions, observations "
            "built every step, auto-resets included. Figures are agent-steps/s (vector-env steps x slots).",
            *(["", args.note] if args.note else []),
            "",
            "SuperSuit = `concat_vec_envs_v1(pettingzoo_env_to_vec_env_v1(black_death_v3(parallel_env())), n, "
            'num_cpus=0, base_class="stable_baselines3")`, with the episode-end fix of SuperSuit#265 '
            "(see the script's docstring).",
            "",
            "| env | n_envs | slots | AgentVecEnv | SuperSuit | speed-up |",
            "|---|---:|---:|---:|---:|---:|",
        ]
        lines += [f"| {e} | {n} | {s} | {a:,.0f} | {b:,.0f} | {a / b:.1f}x |" for e, n, s, a, b in rows]
        os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
        with open(args.out, "w") as f:
            f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
