"""Throughput of the CG attention policy: PPO train steps and rollout forwards, samples per second.

A train step is what ``DualClipPPO.train`` does per minibatch: ``evaluate_actions`` + dual-clip PPO loss +
value and entropy terms + backward + grad-norm clip + Adam step. A rollout forward is ``policy(obs)``
under ``no_grad`` (sampling included) at the batch of a vector env. Observations are random but valid
graphs (one-hot agent -> cluster with some empty clusters, one-hot cluster -> target).

Usage::

    python benchmarks/policy_speed.py                 # full table, fp32 and bf16 autocast
    python benchmarks/policy_speed.py --quick         # widths 32/64, one block, fewer repeats
    python benchmarks/policy_speed.py --threads 2     # see DESIGN.md section 6 before trusting 2 threads
"""

from __future__ import annotations

import argparse
import contextlib
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch as th
from gymnasium import spaces
from torch.nn import functional as F

from cg_agent.policy import CGAttentionPolicy
from cg_agent.ppo import dual_clip_policy_loss

SHAPES = {
    # name: (N agents, K clusters, T targets, Fa, Ft)
    "AII": (15, 6, 15, 6, 7),
    "HCT": (50, 6, 8, 8, 8),
}


@dataclass
class Row:
    shape: str
    width: int
    n_blocks: int
    params: int
    train: dict[tuple[str, int], float]
    forward: float


def make_spaces(n: int, k: int, t: int, fa: int, ft: int) -> tuple[spaces.Dict, spaces.MultiDiscrete]:
    """The CG observation and action spaces for the given sizes."""
    box = spaces.Box
    obs_space = spaces.Dict(
        {
            "agents": box(-np.inf, np.inf, (n, fa), np.float32),
            "targets": box(-np.inf, np.inf, (t, ft), np.float32),
            "agent_cluster": box(0, 1, (n, k), np.float32),
            "cluster_target": box(0, 1, (k, t), np.float32),
            "time": box(0, 1, (1,), np.float32),
        }
    )
    return obs_space, spaces.MultiDiscrete([k, k, t, t])


def random_batch(
    batch: int, n: int, k: int, t: int, fa: int, ft: int, gen: th.Generator
) -> dict[str, th.Tensor]:
    """Random valid CG observations, each a dict entry of shape (batch, ...)."""
    # agents use only the first k - 1 clusters, so at least one cluster is empty and masking is exercised
    cluster = th.randint(0, max(k - 1, 1), (batch, n), generator=gen)
    target = th.randint(0, t, (batch, k), generator=gen)
    return {
        "agents": th.randn(batch, n, fa, generator=gen),
        "targets": th.randn(batch, t, ft, generator=gen),
        "agent_cluster": F.one_hot(cluster, k).float(),
        "cluster_target": F.one_hot(target, t).float(),
        "time": th.rand(batch, 1, generator=gen),
    }


def time_calls(fn: Callable[[], None], n_calls: int, repeats: int) -> float:
    """Median seconds per call of ``fn`` over ``repeats`` runs of ``n_calls`` calls, after a warm-up."""
    for _ in range(max(1, n_calls // 2)):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(n_calls):
            fn()
        times.append((time.perf_counter() - start) / n_calls)
    return statistics.median(times)


def bench(
    shape: str, width: int, n_blocks: int, batches: list[int], precisions: list[str], repeats: int
) -> Row:
    """Time one configuration."""
    n, k, t, fa, ft = SHAPES[shape]
    obs_space, act_space = make_spaces(n, k, t, fa, ft)
    policy = CGAttentionPolicy(obs_space, act_space, lambda _: 3e-4, width=width, n_blocks=n_blocks)
    gen = th.Generator().manual_seed(0)
    train: dict[tuple[str, int], float] = {}
    for batch in batches:
        obs = random_batch(batch, n, k, t, fa, ft, gen)
        with th.no_grad():
            actions, _, old_log_prob = policy(obs)
        actions = actions.float()
        advantages = th.randn(batch, generator=gen)
        returns = th.randn(batch, generator=gen)
        for precision in precisions:

            def step(obs=obs, actions=actions, old_log_prob=old_log_prob, adv=advantages, ret=returns,
                     precision=precision) -> None:
                autocast = (
                    th.autocast("cpu", dtype=th.bfloat16) if precision == "bf16" else contextlib.nullcontext()
                )
                with autocast:
                    values, log_prob, entropy = policy.evaluate_actions(obs, actions)
                    ratio = th.exp(log_prob - old_log_prob)
                    pg_loss, _ = dual_clip_policy_loss(ratio, adv, 0.2, 3.0)
                    loss = pg_loss - 0.01 * entropy.mean() + 0.5 * F.mse_loss(ret, values.flatten().float())
                policy.optimizer.zero_grad()
                loss.backward()
                th.nn.utils.clip_grad_norm_(policy.parameters(), 0.5)
                policy.optimizer.step()

            n_calls = max(2, 8192 // batch)
            train[(precision, batch)] = batch / time_calls(step, n_calls, repeats)

    rollout_batch = 256
    obs = random_batch(rollout_batch, n, k, t, fa, ft, gen)

    def forward() -> None:
        with th.no_grad():
            policy(obs)

    fwd = rollout_batch / time_calls(forward, 20, repeats)
    params = sum(p.numel() for p in policy.parameters())
    return Row(shape, width, n_blocks, params, train, fwd)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=1, help="torch.set_num_threads value")
    parser.add_argument("--quick", action="store_true", help="widths 32/64, one block, 3 repeats")
    parser.add_argument("--repeats", type=int, default=5, help="timed repeats per cell (median is shown)")
    parser.add_argument("--no-bf16", action="store_true", help="skip the bf16 autocast columns")
    parser.add_argument("--shapes", nargs="+", default=list(SHAPES), choices=list(SHAPES))
    args = parser.parse_args()

    th.set_num_threads(args.threads)
    th.manual_seed(0)
    widths, blocks, repeats = ([32, 64], [1], 3) if args.quick else ([32, 64, 128], [1, 2], args.repeats)
    batches = [512, 2048]
    precisions = ["fp32"] if args.no_bf16 else ["fp32", "bf16"]

    header = ["shape", "width", "blocks", "params"]
    header += [f"{p} mb{b}" for p in precisions for b in batches] + ["rollout B256"]
    print(
        f"torch {th.__version__}, {th.get_num_threads()} thread(s), samples/s (median of {repeats}); "
        "fp32/bf16 mbX: train step at minibatch X; rollout B256: no-grad forward at batch 256"
    )
    print("| " + " | ".join(header) + " |")
    print("|" + "|".join("---" for _ in header) + "|")
    for shape in args.shapes:
        for n_blocks in blocks:
            for width in widths:
                row = bench(shape, width, n_blocks, batches, precisions, repeats)
                cells = [row.shape, str(row.width), str(row.n_blocks), f"{row.params:,}"]
                cells += [f"{row.train[(p, b)]:,.0f}" for p in precisions for b in batches]
                cells.append(f"{row.forward:,.0f}")
                print("| " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
