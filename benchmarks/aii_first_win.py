"""How often an untrained controller wins the paper-setting AII by chance: the lottery before the first +1.

    python benchmarks/aii_first_win.py --episodes 1000000 --out results/aii/first_win.md

In the paper's AII setting (K=6, t_deg=5, +1/-1 only) every return is -1 until some training episode wins, and
a win needs all five invaders held (``aii_trap.py``). Before that first win the loss-time signal is all PPO has,
and it is weak; after it, one +1 among -1s is a large advantage. So when a run can first escape depends on how
often its exploring policy wins by chance. This script measures that rate for the policy every run starts
from, the untrained autoregressive controller, whose logits are near zero, under each no-op encoding:
``uniform`` (the explicit no-op, ``aii_trap.py``: each half the no-op or a valid source uniformly, then a
destination other than the source) and ``uniform self-move`` (the paper's ``src == dst``, today's default: each
half a valid source uniformly, then any destination uniformly, the source itself included, so a half does nothing
with probability ``1 / S``; no valid source is a no-op), at every decision, and with the head start's 15 moves
so and no-ops afterwards (the graph held still). Episodes are seeded ``--seed-base + k`` (far from the evaluation
seeds), run in chunks of ``--chunk`` slots, on the initial graph of ``--graph-seed`` (default 0, the embedded
configs').

It prints the wins, the rate with its exact (Clopper-Pearson) 95% interval, the expected episodes to the first
win (``1 / rate``) and the chance of at least one win within 100k and 200k episodes (the window in which the
paper's run escapes), for a policy that stayed this random. A trained policy's entropy falls, so this is the
rate at the start, not throughout.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

from cg_agent.cg_core import CGConfig
from cg_agent.evaluation import evaluate_controller

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from aii_trap import TwoPart, uniform_mu  # noqa: E402  (a sibling script, not a package)


def uniform_self_move_mu(core, rng: np.random.Generator) -> np.ndarray:
    """``(B, 4)``: each half a valid source uniformly, then a destination uniformly among all ``S`` (the
    source itself, a no-op, included); a half without a valid source is the no-op ``(0, 0)``."""
    B, K, T = core.n_envs, core.n_clusters, core.n_targets
    valid_ac, valid_cd = core.graph.valid_sources()  # (B, K), (B, T) bool
    mu = np.zeros((B, 4), dtype=np.int64)
    for half, valid, n in ((0, valid_ac, K), (2, valid_cd, T)):
        count = valid.sum(1)  # (B,)
        draw = np.floor(rng.random(B) * np.maximum(count, 1)).astype(np.int64)  # the draw-th valid source
        src = (np.cumsum(valid, axis=1) <= draw[:, None]).sum(1)
        dst = rng.integers(0, n, B)
        mu[:, half] = np.where(count > 0, src, 0)
        mu[:, half + 1] = np.where(count > 0, dst, 0)
    return mu


def binomial_tail(k: int, n: int, p: float) -> float:
    """``P(X <= k)`` for ``X ~ Binomial(n, p)``, summed in log space (fine for small ``k`` and large ``n``)."""
    if p <= 0.0:
        return 1.0
    if p >= 1.0:
        return 1.0 if k >= n else 0.0
    log_terms = [math.lgamma(n + 1) - math.lgamma(i + 1) - math.lgamma(n - i + 1) + i * math.log(p)
                 + (n - i) * math.log1p(-p) for i in range(k + 1)]
    top = max(log_terms)
    return min(1.0, math.exp(top) * sum(math.exp(t - top) for t in log_terms))


def clopper_pearson(k: int, n: int, alpha: float = 0.05) -> tuple[float, float]:
    """Exact two-sided ``1 - alpha`` interval of a binomial rate with ``k`` successes in ``n`` trials.

    The bounds solve ``P(X >= k; p_low) = alpha / 2`` and ``P(X <= k; p_high) = alpha / 2`` (bisection on the
    binomial tail, monotone in ``p``); ``p_low = 0`` when ``k = 0``.
    """
    if not 0 <= k <= n or n < 1:
        raise ValueError(f"need 0 <= k <= n and n >= 1, got k={k}, n={n}")

    def solve(f, target: float) -> float:  # f decreasing in p
        lo, hi = 0.0, 1.0
        for _ in range(200):
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if f(mid) > target else (lo, mid)
        return (lo + hi) / 2

    high = 1.0 if k == n else solve(lambda p: binomial_tail(k, n, p), alpha / 2)
    low = 0.0 if k == 0 else solve(lambda p: binomial_tail(k - 1, n, p), 1 - alpha / 2)
    return low, high


def run(controller_factory, episodes: int, chunk: int, seed_base: int, rng_seed: int,
        graph_seed: int = 0) -> tuple[int, int, float]:
    """Wins and episodes of a controller over ``episodes`` seeded episodes, and the seconds they took."""
    cfg, rng = CGConfig(env="aii", graph_seed=graph_seed), np.random.default_rng(rng_seed)
    wins = done = 0
    start = time.perf_counter()
    while done < episodes:
        n = min(chunk, episodes - done)
        summary = evaluate_controller(controller_factory(rng), cfg, n, seed=seed_base + done)
        wins += int(np.asarray(summary.success).sum())
        done += n
        print(f"  {done:,} episodes, {wins} wins, {time.perf_counter() - start:.0f} s", file=sys.stderr, flush=True)
    return wins, done, time.perf_counter() - start


def row(name: str, wins: int, n: int) -> str:
    """One Markdown row: the rate, its interval, the expected wait and the chance within the paper's window."""
    low, high = clopper_pearson(wins, n)
    rate = wins / n
    wait = f"{1 / rate:,.0f}" if wins else f"> {1 / high:,.0f}"
    within = [1 - (1 - rate) ** m for m in (100_000, 200_000)]
    return (f"| {name} | {n:,} | {wins} | {rate:.2e} | [{low:.2e}, {high:.2e}] | {wait} "
            f"| {within[0]:.0%} | {within[1]:.0%} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=1_000_000, help="episodes per controller")
    parser.add_argument("--chunk", type=int, default=20_000, help="episodes run together (one slot each)")
    parser.add_argument("--seed-base", type=int, default=10_000_000, help="episode k is seeded seed_base + k")
    parser.add_argument("--seed", type=int, default=0, help="seed of the controllers' random decisions")
    parser.add_argument("--graph-seed", type=int, default=0, help="seed of the initial graph (cg.graph_seed)")
    parser.add_argument("--out", default=None, help="also write the table as Markdown to this path")
    args = parser.parse_args()
    if args.episodes < 1 or args.chunk < 1:
        parser.error("--episodes and --chunk must be >= 1")

    def noop(core) -> np.ndarray:
        return np.zeros((core.n_envs, 4), dtype=np.int64)

    controllers = {
        "uniform at every decision": lambda rng: TwoPart(lambda c: uniform_mu(c, rng), lambda c: uniform_mu(c, rng)),
        "uniform head start, then no-ops": lambda rng: TwoPart(lambda c: uniform_mu(c, rng), noop),
        "uniform self-move at every decision": lambda rng: TwoPart(lambda c: uniform_self_move_mu(c, rng),
                                                                   lambda c: uniform_self_move_mu(c, rng)),
        "uniform self-move head start, then no-ops": lambda rng: TwoPart(lambda c: uniform_self_move_mu(c, rng),
                                                                         noop),
    }
    lines = ["| controller | episodes | wins | rate | 95% interval (exact) | episodes to the first win (expected) "
             "| P(a win within 100k) | within 200k |", "|---|---:|---:|---:|---|---:|---:|---:|"]
    seconds = []
    for name, factory in controllers.items():
        print(name, file=sys.stderr, flush=True)
        wins, n, took = run(factory, args.episodes, args.chunk, args.seed_base, args.seed, args.graph_seed)
        seconds.append(took)
        lines.append(row(name, wins, n))
        print(lines[-1], flush=True)
    print("\n".join(lines))
    if args.out:
        head = ["# AII in the paper's setting: how often an untrained controller wins by chance", "",
                f"Command: `python benchmarks/aii_first_win.py --episodes {args.episodes} --chunk {args.chunk} "
                f"--seed-base {args.seed_base} --seed {args.seed} --graph-seed {args.graph_seed} --out {args.out}`",
                "", f"K = 6, t_deg = 5, +1/-1 reward only, the initial graph of graph seed {args.graph_seed}; "
                "episode k seeded seed_base + k. "
                "The controllers and the columns are in the script's docstring; the last two columns assume the "
                f"policy stays this random. Took {', '.join(f'{s / 60:.1f}' for s in seconds)} min.", ""]
        with open(args.out, "w") as f:
            f.write("\n".join(head + lines) + "\n")


if __name__ == "__main__":
    main()
