"""Env-steps/s of MPE2's ``simple_spread`` as the positive control trains on it: batched numpy copy vs mpe2.

    python benchmarks/spread_throughput.py --seconds 2 --batch-sizes 1 8 64 256

For each batch size ``B``, two SB3 VecEnvs with one slot per agent of ``B`` envs (N=3, local_ratio 0.5,
max_cycles 25, continuous actions), the two training backends of ``benchmarks/positive_control_spread.py``:

* batched: ``baselines.spread_batched.BatchedSpreadVecEnv(B)``, all worlds as numpy arrays;
* mpe2: ``baselines.pz_vec_env.ParallelAgentVecEnv`` over ``B`` copies of mpe2's ``parallel_env``.

Both are stepped with uniform random actions in ``[-1, 1]``, drawn before timing and cycled; observations,
rewards, info dicts and auto-resets are timed, action sampling is not. An env step moves all N agents of one
env, so a ``step`` of the VecEnv is ``B`` env steps. Needs ``pip install mpe2``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from baselines.pz_vec_env import ParallelAgentVecEnv
from baselines.spread_batched import BatchedSpreadVecEnv, import_mpe2_spread

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from env_throughput import machine  # noqa: E402  (a sibling script, not a package)

N_AGENTS = 3


def env_steps_per_second(venv, n_envs: int, seconds: float, pool_size: int = 8) -> tuple[float, float]:
    """Env steps per second of wall time and per CPU-second of this process, of an agent-slot VecEnv of
    ``n_envs`` envs under pre-drawn random actions (the CPU figure is what an idle core would give where
    other processes share the machine)."""
    rng = np.random.default_rng(0)
    pool = rng.uniform(-1, 1, (pool_size, venv.num_envs, *venv.action_space.shape)).astype(np.float32)
    venv.seed(0)
    venv.reset()
    venv.step(pool[0])  # warm-up: first-call overheads
    steps, start, cpu = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - start < seconds:
        venv.step(pool[steps % pool_size])
        steps += 1
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    return steps * n_envs / wall, steps * n_envs / max(cpu, 1e-9)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="timing window per row and backend")
    parser.add_argument("--batch-sizes", type=int, nargs="+", default=[1, 8, 64, 256])
    args = parser.parse_args(argv)

    spread = import_mpe2_spread()
    name = spread.__name__.rsplit(".", 1)[-1]

    def factory():
        return spread.parallel_env(N=N_AGENTS, local_ratio=0.5, max_cycles=25, continuous_actions=True)

    print(f"simple_spread N={N_AGENTS}, continuous, random actions; {machine()}")
    print(f"env-steps/s (per second of wall time / per CPU-second of this process); mpe2 is mpe2.{name}")
    print(f"{'B':>6} {'batched wall':>13} {'batched CPU':>12} {'mpe2 wall':>10} {'mpe2 CPU':>9} {'ratio (CPU)':>12}")
    for B in args.batch_sizes:
        batched = env_steps_per_second(BatchedSpreadVecEnv(n_envs=B, n_agents=N_AGENTS), B, args.seconds)
        mpe = env_steps_per_second(ParallelAgentVecEnv(factory, n_envs=B), B, args.seconds)
        print(f"{B:>6} {batched[0]:>13,.0f} {batched[1]:>12,.0f} {mpe[0]:>10,.0f} {mpe[1]:>9,.0f} "
              f"{batched[1] / mpe[1]:>11,.0f}x", flush=True)

if __name__ == "__main__":
    main()
