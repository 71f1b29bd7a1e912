"""Throughput of the CG attention policy: PPO train steps and rollout forwards, samples per second.

A train step is what ``DualClipPPO.train`` does per minibatch: ``evaluate_actions`` + dual-clip PPO loss +
value and entropy terms + backward + grad-norm clip + Adam step. A rollout forward is ``policy(obs)``
under ``no_grad`` (sampling included) at the batch of a vector env. Observations are random but valid
graphs (one-hot agent -> cluster with some empty clusters, one-hot cluster -> target).

Usage::

    python benchmarks/policy_speed.py                 # full table, fp32 and bf16 autocast
    python benchmarks/policy_speed.py --quick         # widths 32/64, one block, fewer repeats
    python benchmarks/policy_speed.py --threads 2     # two threads collapse when the other core is busy
    python benchmarks/policy_speed.py --quick --no-bf16 --heads autoregressive independent   # the heads A/B

The observation shapes are the real ones of the Cooperation Graph envs at their default configs (read off
``CGCore``), so the table follows the observation as it changes.
"""

from __future__ import annotations

import argparse
import contextlib
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass

import torch as th
from gymnasium import spaces
from torch.nn import functional as F

from cg_agent.policy import CGAttentionPolicy
from cg_agent.ppo import dual_clip_policy_loss

SHAPES = ("AII", "HCT")


def real_spaces(shape: str) -> tuple[spaces.Dict, spaces.MultiDiscrete]:
    """The observation and action spaces of the CG env of ``shape`` at its default config."""
    from cg_agent.cg_core import CGConfig, CGCore

    core = CGCore(CGConfig(env=shape.lower()), n_envs=1)
    return core.observation_space, core.action_space


@dataclass
class Row:
    shape: str
    heads: str
    width: int
    n_blocks: int
    params: int
    train: dict[tuple[str, int], float]
    forward: float


def random_batch(batch: int, obs_space: spaces.Dict, gen: th.Generator) -> dict[str, th.Tensor]:
    """Random valid CG observations, each a dict entry of shape (batch, ...)."""
    n, k = obs_space["agent_cluster"].shape
    t = obs_space["cluster_target"].shape[1]
    # agents use only the first k - 1 clusters, so at least one cluster is empty and masking is exercised
    cluster = F.one_hot(th.randint(0, max(k - 1, 1), (batch, n), generator=gen), k).float()
    target = F.one_hot(th.randint(0, t, (batch, k), generator=gen), t).float()
    agents = th.randn(batch, *obs_space["agents"].shape, generator=gen)
    agents[..., -1] = ((cluster.cumsum(1) * cluster) == 1).any(-1).float()  # FIFO head: lowest index
    clusters = th.rand(batch, *obs_space["clusters"].shape, generator=gen)
    clusters[..., 1] = ((target.cumsum(1) * target) == 1).any(-1).float()
    return {
        "agents": agents,
        "targets": th.randn(batch, *obs_space["targets"].shape, generator=gen),
        "clusters": clusters,
        "agent_cluster": cluster,
        "cluster_target": target,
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
    shape: str, heads: str, width: int, n_blocks: int, batches: list[int], precisions: list[str], repeats: int
) -> Row:
    """Time one configuration."""
    obs_space, act_space = real_spaces(shape)
    policy = CGAttentionPolicy(
        obs_space, act_space, lambda _: 3e-4, width=width, n_blocks=n_blocks, heads=heads
    )
    gen = th.Generator().manual_seed(0)
    train: dict[tuple[str, int], float] = {}
    for batch in batches:
        obs = random_batch(batch, obs_space, gen)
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
    obs = random_batch(rollout_batch, obs_space, gen)

    def forward() -> None:
        with th.no_grad():
            policy(obs)

    fwd = rollout_batch / time_calls(forward, 20, repeats)
    params = sum(p.numel() for p in policy.parameters())
    return Row(shape, heads, width, n_blocks, params, train, fwd)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=1, help="torch.set_num_threads value")
    parser.add_argument("--quick", action="store_true", help="widths 32/64, one block, 3 repeats")
    parser.add_argument("--repeats", type=int, default=5, help="timed repeats per cell (median is shown)")
    parser.add_argument("--no-bf16", action="store_true", help="skip the bf16 autocast columns")
    parser.add_argument("--shapes", nargs="+", default=list(SHAPES), choices=list(SHAPES))
    parser.add_argument("--heads", nargs="+", default=["autoregressive"], choices=["autoregressive", "independent"],
                        help="action heads to time (both: the A/B of the head designs)")
    args = parser.parse_args()

    th.set_num_threads(args.threads)
    th.manual_seed(0)
    widths, blocks, repeats = ([32, 64], [1], 3) if args.quick else ([32, 64, 128], [1, 2], args.repeats)
    batches = [512, 2048]
    precisions = ["fp32"] if args.no_bf16 else ["fp32", "bf16"]

    header = ["shape", "heads", "width", "blocks", "params"]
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
                for heads in args.heads:
                    row = bench(shape, heads, width, n_blocks, batches, precisions, repeats)
                    print_row(row, precisions, batches)


def print_row(row: Row, precisions: list[str], batches: list[int]) -> None:
    """One Markdown table row."""
    cells = [row.shape, row.heads, str(row.width), str(row.n_blocks), f"{row.params:,}"]
    cells += [f"{row.train[(p, b)]:,.0f}" for p in precisions for b in batches]
    cells.append(f"{row.forward:,.0f}")
    print("| " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
