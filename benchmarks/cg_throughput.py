"""CGVecEnv throughput (decisions/s, env-steps/s) against stepping the raw batched sim with the same actions.

    python benchmarks/cg_throughput.py --out results/benchmarks/cg_throughput.md

For each env (AII, HCT), batch size B and controller (the scripted CG controller, random adjustments):

* CG: ``CGVecEnv.step`` timed over ``--decisions`` decisions per slot (graph adjustment, cluster-action,
  the env steps up to the next decision on the active slots only, controller observation, auto-reset).
  The controller runs outside the timed region. An env-step is one step of one slot.
* raw: the same number of env-steps as full-batch ``sim.step`` calls (plus ``reset_slots`` on finished
  slots, which the CG run also pays), no observations, replaying the per-agent actions the CG run's
  cluster-action produced (recorded by reference during the CG run; subset steps are scattered into
  full-batch arrays before timing).

The overhead ratio is CG time / raw time per env-step (target <= 1.5x). Each figure is the best of
``--repeats`` runs, CG and raw interleaved, so that a busy machine hurts both alike.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from cg_agent.cg_core import CGConfig
from cg_agent.cg_vec_env import CGVecEnv
from cg_agent.scripted_cg import RandomAdjustments, ScriptedCGAII, ScriptedCGHCT
from cg_envs import get_entry

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from env_throughput import machine  # noqa: E402  (a sibling script, not a package)

SCRIPTED = {"aii": ScriptedCGAII, "hct": ScriptedCGHCT}


def time_cg(env: str, n_envs: int, controller_name: str, decisions: int):
    """Time ``decisions`` CGVecEnv steps.

    Returns:
        ``(seconds, env-steps, sim step calls, full-batch action arrays to replay)``.
    """
    venv = CGVecEnv(CGConfig(env=env), n_envs=n_envs)
    core = venv.core
    controller = SCRIPTED[env]() if controller_name == "scripted" else RandomAdjustments(seed=0)
    recorded: list[tuple[np.ndarray | None, np.ndarray]] = []
    compute = core.agent_actions

    def recording(sim, slots=None):
        actions = compute(sim, slots)
        recorded.append((slots, actions))  # by reference: a fresh array per call, nothing copied
        return actions

    core.agent_actions = recording
    venv.seed(0)
    venv.reset()
    elapsed = 0.0
    for _ in range(decisions):
        mu = controller.act(core)
        start = time.perf_counter()
        venv.step(mu)
        elapsed += time.perf_counter() - start
    env_steps = sum(n_envs if slots is None else len(slots) for slots, _ in recorded)
    return elapsed, env_steps, len(recorded), full_batch_actions(recorded, n_envs)


def full_batch_actions(recorded, n_envs: int) -> list[np.ndarray]:
    """Turn the recorded calls into ``(B, N, D)`` arrays: subset rows written over the last full batch."""
    out: list[np.ndarray] = []
    last = None
    for slots, actions in recorded:
        if slots is None:
            last = actions
        else:
            base = np.zeros((n_envs, *actions.shape[1:])) if last is None else last.copy()
            base[slots] = actions
            last = base
        out.append(last)
    return out


def time_raw(env: str, n_envs: int, actions: list[np.ndarray], env_steps: int) -> tuple[float, int]:
    """Time full-batch ``sim.step`` calls covering ``env_steps`` env-steps; return (seconds, env-steps)."""
    entry = get_entry(env)
    sim = entry.load_sim_cls()(entry.load_config_cls()(), n_envs=n_envs)
    sim.reset(seed=0)
    n_calls = max(1, round(env_steps / n_envs))
    elapsed = 0.0
    for i in range(n_calls):
        a = actions[i % len(actions)]
        start = time.perf_counter()
        sim.step(a)
        if sim.done.any():
            sim.reset_slots(sim.done)
        elapsed += time.perf_counter() - start
    return elapsed, n_calls * n_envs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--decisions", type=int, default=100, help="CGVecEnv steps timed per row")
    parser.add_argument("--repeats", type=int, default=3, help="runs per row; the fastest counts")
    parser.add_argument("--sizes", type=int, nargs="+", default=[64, 512], help="batch sizes B")
    parser.add_argument("--out", default=None, help="also write the table as Markdown to this path")
    args = parser.parse_args()
    rows = []
    print(f"{'env':<4} {'B':>4} {'controller':<10} {'decisions/s':>12} {'CG env-steps/s':>15} "
          f"{'slots/call':>10} {'raw env-steps/s':>16} {'overhead':>9}", flush=True)
    for env in ("aii", "hct"):
        for n_envs in args.sizes:
            for controller in ("scripted", "random"):
                best_cg, best_raw = np.inf, np.inf
                for _ in range(args.repeats):
                    cg_s, cg_steps, calls, actions = time_cg(env, n_envs, controller, args.decisions)
                    raw_s, raw_steps = time_raw(env, n_envs, actions, cg_steps)
                    del actions
                    best_cg = min(best_cg, cg_s / cg_steps)  # seconds per env-step
                    best_raw = min(best_raw, raw_s / raw_steps)
                row = dict(env=env, B=n_envs, controller=controller,
                           decisions=args.decisions * n_envs / (best_cg * cg_steps), cg=1 / best_cg,
                           slots=cg_steps / calls, raw=1 / best_raw, overhead=best_cg / best_raw)
                rows.append(row)
                print(f"{env:<4} {n_envs:>4} {controller:<10} {row['decisions']:>12,.0f} {row['cg']:>15,.0f} "
                      f"{row['slots']:>10.0f} {row['raw']:>16,.0f} {row['overhead']:>8.2f}x", flush=True)
    worst = max(r["overhead"] for r in rows)
    summary = f"worst overhead CG / raw: {worst:.2f}x (target <= 1.5x)"
    print(summary)
    if args.out:
        command = (f"python benchmarks/cg_throughput.py --decisions {args.decisions} "
                   f"--repeats {args.repeats} --sizes {' '.join(map(str, args.sizes))} --out {args.out}")
        lines = [
            "# CGVecEnv throughput",
            "",
            f"Command: `{command}`",
            "",
            f"Machine: {machine()}; load average {os.getloadavg()[0]:.1f} at the end (other processes shared "
            "the CPUs, so absolute rates are noisy; the ratio is measured CG and raw interleaved). "
            "One process, one thread. Decisions and env-steps count every slot; "
            f"{args.decisions} decisions per slot per run, best of {args.repeats}. Controller time excluded; "
            "raw = full-batch `sim.step` (no observations) over the same number of env-steps with the "
            "per-agent actions the CG run computed.",
            "",
            "| env | B | controller | decisions/s | CG env-steps/s | slots per sim step | raw env-steps/s "
            "| overhead CG / raw |",
            "|---|---:|---|---:|---:|---:|---:|---:|",
        ]
        lines += [
            f"| {r['env']} | {r['B']} | {r['controller']} | {r['decisions']:,.0f} | {r['cg']:,.0f} | "
            f"{r['slots']:.0f} | {r['raw']:,.0f} | {r['overhead']:.2f}x |"
            for r in rows
        ]
        lines += ["", f"* {summary}", ""]
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        with open(args.out, "w") as f:
            f.write("\n".join(lines))


if __name__ == "__main__":
    main()
