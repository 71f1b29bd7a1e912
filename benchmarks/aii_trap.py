"""Why AII in the paper's setting (K=6, t_deg=5, +1/-1 only) gives a fresh controller nothing to learn from.

    python benchmarks/aii_trap.py --episodes 1000 --out results/aii/trap.md [--discount env_step] [--run RUN ...]

Simple Cooperation-Graph controllers, each over the same seeded episodes (episode ``k`` seeded ``k``), built
from two parts: a **head start** (the 15 decisions before the first env step) and a **continuation** (the 27
decisions at t = 5, 10, ..., 135).

* ``uniform``: what an untrained autoregressive policy does (its logits are near zero): each half is the
  no-op or one of its valid sources, uniformly, then a destination other than the source, uniformly.
* ``cover m``: scripted; it sizes five clusters to three hunters (as ``ScriptedCGAII``) and designates one
  of them to each of the invaders ``0 .. m-1`` only (clusters on other invaders are parked on the gathering
  point (0, 0, 0)). Which invaders those are is arbitrary: invader indices say nothing about who arrives
  first.
* ``no-op``: every half a no-op (as a head start: the initial graph kept as it is). ``eps e``: a ``uniform``
  decision with probability ``e``, else the no-op.

For each: success, the loss time (env steps), and ``G0``, the discounted return PPO's first decision sees
(``gamma ** d * r`` with ``d`` the index of the decision the final reward lands on; gamma = 0.99 per
decision, or with ``--discount env_step`` per env step: ``gamma ** s * r`` with ``s`` the env step of that
decision). Then, for the uniform head start held still, the loss time by how many invaders its graph covers.
The numbers say where the learning signal is: a win needs all five invaders held, and a loss comes from the
first invader nobody holds, so covering fewer than five barely moves the loss time (G0 changes by a few
hundredths while every return stays -1). A least-squares slope of ``G0`` on the invaders covered gives that
signal's size and the episodes it takes to see it; ``--run RUN`` (repeatable) sets a trained run's critic error
(the root of its mean ``train/value_loss``) and its rollout episode length beside it.
"""

from __future__ import annotations

import argparse
import csv
from collections.abc import Callable
from pathlib import Path

import numpy as np

from cg_agent.cg_core import CGConfig
from cg_agent.evaluation import evaluate_controller
from cg_agent.scripted_cg import ScriptedCGAII
from cg_agent.train_config import DISCOUNTS

GAMMA = 0.99  # the paper's PPO gamma, per decision

Part = Callable[..., np.ndarray]  # core -> (B, 4) adjustments


def uniform_mu(core, rng: np.random.Generator) -> np.ndarray:
    """``(B, 4)``: each half no-op or a valid source uniformly, then a destination other than the source."""
    B, K, T = core.n_envs, core.n_clusters, core.n_targets
    valid_ac, valid_cd = core.graph.valid_sources()  # (B, K), (B, T) bool
    mu = np.zeros((B, 4), dtype=np.int64)
    for half, valid, n in ((0, valid_ac, K), (2, valid_cd, T)):
        weights = np.concatenate([np.ones((B, 1)), valid.astype(float)], axis=1)  # column 0: the no-op
        draw = rng.random(B)[:, None] * weights.sum(1, keepdims=True)
        choice = (np.cumsum(weights, axis=1) < draw).sum(1)  # 0 = no-op, s + 1 = source s
        src = np.maximum(choice - 1, 0)
        dst = (src + 1 + rng.integers(0, n - 1, B)) % n
        mu[:, half] = np.where(choice > 0, src, 0)
        mu[:, half + 1] = np.where(choice > 0, dst, 0)
    return mu


def cover_mu(core, m: int) -> np.ndarray:
    """``(B, 4)``: clusters of three, one on each of the invaders ``0 .. m-1``, others parked."""
    mu = ScriptedCGAII().act(core)  # its ACG half sizes the clusters; its CDG half is replaced below
    graph, I, L = core.graph, core.sim.config.n_invaders, core.sim.config.n_landmarks  # noqa: E741
    served = graph.served()  # (B, T) non-empty clusters per target
    wanted = np.zeros(core.n_targets)
    wanted[:m] = 1
    short = served[:, :m] == 0  # (B, m) invaders still to cover
    has_short = short.any(1)
    # while an invader is short, take a cluster from any target with more than it should have (as the
    # scripted controller); afterwards park the clusters left on other invaders at the gathering point
    on_other_invader = served > wanted
    on_other_invader[:, I:] = False
    pull = np.where(has_short[:, None], served > wanted, on_other_invader)
    has_src, src = pull.any(1), pull.argmax(1)
    dst = np.where(has_short, short.argmax(1) if m else 0, I + L)  # I + L: the gathering point (0, 0, 0)
    mu[:, 2] = np.where(has_src, src, 0)
    mu[:, 3] = np.where(has_src, dst, 0)
    return mu


class TwoPart:
    """A controller: ``head(core)`` during the head start, ``then(core)`` afterwards; records each slot's
    invader coverage (designated hunters per invader, ``(B, I)``) at its first decision after the head start.
    """

    def __init__(self, head: Part, then: Part) -> None:
        self.head, self.then = head, then
        self.coverage: np.ndarray | None = None

    def __call__(self, obs, core) -> np.ndarray:
        in_head = core.sim.t == 0
        if self.coverage is None and not in_head.any():
            graph, I = core.graph, core.sim.config.n_invaders  # noqa: E741
            self.coverage = np.einsum("bk,bkt->bt", graph.counts(), graph.cluster_onehot())[:, :I]
        return np.where(in_head[:, None], self.head(core), self.then(core))


def discounted_first_return(success: np.ndarray, lengths: np.ndarray, t_deg: int, head_moves: int,
                            discount: str = "decision") -> np.ndarray:
    """``(E,)`` return of the first decision for end rewards ``r = +-1`` after ``lengths`` env steps.

    ``discount="decision"``: ``gamma ** d * r`` with ``d`` the index of the decision the reward lands on;
    ``"env_step"`` (``ppo.discount``): ``gamma ** s * r`` with ``s`` the env step at which that decision is taken
    (0 for the head start; the head start takes every move before the first env step).
    """
    k = (lengths - 1) // t_deg  # decision intervals after the head start before the one the reward lands in
    power = head_moves - 1 + k if discount == "decision" else k * t_deg
    return np.where(success, 1.0, -1.0) * GAMMA ** power


def slope_and_se(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Least-squares slope of ``y`` on ``x`` (both ``(E,)``) and its standard error, ``(nan, nan)`` if ``x`` is
    constant or ``E < 3``."""
    if len(x) < 3 or np.ptp(x) == 0:
        return float("nan"), float("nan")
    xc = x - x.mean()
    slope = float(xc @ (y - y.mean()) / (xc @ xc))
    resid = y - y.mean() - slope * xc
    se = float(np.sqrt(resid @ resid / (len(x) - 2) / (xc @ xc)))
    return slope, se


def critic_row(run: Path, max_episodes: int | None = None) -> str:
    """One Markdown row on a trained run's critic and episode length, from its ``progress.csv``.

    ``train/value_loss`` is the mean squared error of the value head against its return targets on each
    update, so its square root (averaged over the second half of the updates) is the size of the critic's
    error that every advantage carries; ``rollout/ep_len_mean`` (decisions) shows whether the policy learnt to
    delay the loss, which is what covering more invaders would do. ``max_episodes`` reads only the updates
    within that many training episodes, to set runs of different lengths side by side at one budget.
    """
    with (run / "progress.csv").open(newline="") as f:
        rows = [r for r in csv.DictReader(f) if max_episodes is None or int(r["episodes"]) <= max_episodes]
    if len(rows) < 10:
        raise SystemExit(f"{run}: progress.csv has {len(rows)} updates; at least 10 are needed")
    value = np.array([float(r["train/value_loss"]) for r in rows[len(rows) // 2:] if r["train/value_loss"]])
    length = np.array([float(r["rollout/ep_len_mean"]) for r in rows])
    tenth = max(1, len(rows) // 10)
    return (f"| {run} | {len(rows)} | {rows[-1]['episodes']} | {np.sqrt(value.mean()):.4f} "
            f"| {length[:tenth].mean():.2f} | {length[-tenth:].mean():.2f} |")


def noop_row(run: Path, max_episodes: int | None = None) -> str:
    """One Markdown row: a run's share of rollout decisions with both halves a no-op (``rollout/noop_fraction``)
    over its first and last tenth of updates (read as ``critic_row`` reads its updates)."""
    with (run / "progress.csv").open(newline="") as f:
        rows = [r for r in csv.DictReader(f) if max_episodes is None or int(r["episodes"]) <= max_episodes]
    share = np.array([float(r.get("rollout/noop_fraction") or "nan") for r in rows])
    tenth = max(1, len(rows) // 10)
    return f"| {run} | {np.nanmean(share[:tenth]):.4f} | {np.nanmean(share[-tenth:]):.4f} |"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0, help="seed of the random decisions")
    parser.add_argument("--out", default=None, help="also write the tables as Markdown to this path")
    parser.add_argument("--run", type=Path, action="append", default=[],
                        help="a trained paper-setting AII run directory (repeatable): set its critic's error "
                             "beside the signal's size")
    parser.add_argument("--discount", choices=DISCOUNTS, default="decision",
                        help="what gamma discounts in G0 (ppo.discount): per decision (default) or per env step")
    parser.add_argument("--run-episodes", type=int, default=None,
                        help="read each --run only up to this many training episodes (one equal budget)")
    args = parser.parse_args()
    cfg = CGConfig(env="aii")  # the embedded default: K=6, t_deg=5, +-1 reward
    spec = cfg.resolved()
    rng = np.random.default_rng(args.seed)

    def rand(core) -> np.ndarray:
        return uniform_mu(core, rng)

    def noop(core) -> np.ndarray:
        return np.zeros((core.n_envs, 4), dtype=np.int64)

    def cover(m: int) -> Part:
        return lambda core: cover_mu(core, m)

    def eps(e: float) -> Part:
        return lambda core: np.where((rng.random(core.n_envs) < e)[:, None], uniform_mu(core, rng), 0)

    rows: list[tuple[str, str, Part, Part]] = [("uniform", "uniform", rand, rand), ("uniform", "no-op", rand, noop),
                                               ("no-op", "no-op", noop, noop)]
    rows += [(f"cover {m}", "no-op", cover(m), noop) for m in range(6)]
    rows += [("cover 5", f"eps {e}", cover(5), eps(e)) for e in (0.02, 0.05, 0.1, 0.2)]
    rows += [("cover 5", "uniform", cover(5), rand)]
    lines = ["| head start | continuation | success | mean loss time (steps) | mean G0 | sd G0 |",
             "|---|---|---:|---:|---:|---:|"]
    held: TwoPart | None = None
    held_summary = None
    for head_name, then_name, head, then in rows:
        ctrl = TwoPart(head, then)
        s = evaluate_controller(ctrl, cfg, args.episodes, seed=0)
        success, lengths = np.asarray(s.success), np.asarray(s.lengths)
        g0 = discounted_first_return(success, lengths, spec.t_deg, spec.head_start_moves, args.discount)
        loss_time = f"{lengths[~success].mean():.1f}" if (~success).any() else "-"
        lines.append(f"| {head_name} | {then_name} | {success.mean():.1%} | {loss_time} | {g0.mean():+.3f} "
                     f"| {g0.std():.3f} |")
        print(lines[-1], flush=True)
        if (head_name, then_name) == ("uniform", "no-op"):
            held, held_summary = ctrl, (success, lengths, g0)
    assert held is not None and held.coverage is not None and held_summary is not None
    success, lengths, g0 = held_summary
    by = ["", "The uniform head start, then no-ops: episodes by the number of invaders with at least n designated "
          "hunters after the head start.", "",
          "| n | invaders covered | episodes | success | mean loss time (steps) | mean G0 | sd G0 |",
          "|---:|---:|---:|---:|---:|---:|---:|"]
    covered_by = {n: (held.coverage >= n).sum(1) for n in (2, 3)}  # (E,) invaders with >= n hunters
    for n, covered in covered_by.items():
        for c in range(held.coverage.shape[1] + 1):
            sel = covered == c
            if sel.any():
                lost = sel & ~success
                loss_time = f"{lengths[lost].mean():.1f}" if lost.any() else "-"
                by.append(f"| {n} | {c} | {int(sel.sum())} | {success[sel].mean():.1%} | {loss_time} "
                          f"| {g0[sel].mean():+.3f} | {g0[sel].std():.3f} |")
    by += ["", "How strong that signal is: the least-squares slope of G0 on the number of invaders covered (by the "
           "uniform head start, then no-ops), its standard error over these episodes, and how many such episodes "
           "a slope this size needs to stand 2 standard errors clear of zero (n_2 = E (2 se / slope)^2).", "",
           "| n | slope of G0 per invader covered | standard error | episodes for 2 se |", "|---:|---:|---:|---:|"]
    for n, covered in covered_by.items():
        slope, se = slope_and_se(covered.astype(float), g0)
        need = len(g0) * (2 * se / slope) ** 2 if slope else float("inf")
        by.append(f"| {n} | {slope:+.4f} | {se:.4f} | {need:,.0f} |")
    if args.run:
        by += ["", "The critic of trained runs against that signal: the root of the mean value loss over each run's "
               "second half of updates (the error every advantage carries), and the rollout episode length "
               "(decisions) over its first and last tenth of updates"
               + (f", each run read up to {args.run_episodes:,} training episodes" if args.run_episodes else "")
               + ".", "",
               "| run | updates | episodes | critic RMS error | episode length, first tenth | last tenth |",
               "|---|---:|---:|---:|---:|---:|"]
        by += [critic_row(run, args.run_episodes) for run in args.run]
        by += ["", "Their share of rollout decisions with both halves a no-op (`rollout/noop_fraction`), over the "
               "first and last tenth of updates.", "", "| run | no-op share, first tenth | last tenth |",
               "|---|---:|---:|"]
        by += [noop_row(run, args.run_episodes) for run in args.run]
    print("\n".join(by))
    if args.out:
        title = ["# AII in the paper's setting: where the learning signal is", "",
                f"Command: `python benchmarks/aii_trap.py --episodes {args.episodes} --seed {args.seed} "
                f"--out {args.out}{f' --discount {args.discount}' if args.discount != 'decision' else ''}"
                f"{''.join(f' --run {r}' for r in args.run)}"
                f"{f' --run-episodes {args.run_episodes}' if args.run_episodes else ''}`", "",
                f"K = {spec.n_clusters}, t_deg = {spec.t_deg}, +1/-1 reward only; {args.episodes} episodes per row, "
                "episode k seeded k. " + ("G0 = 0.99^d x r for the final reward r landing on decision d."
                                          if args.discount == "decision" else
                                          "G0 = 0.99^s x r for the final reward r landing on the decision taken at "
                                          "env step s (gamma per env step, ppo.discount = \"env_step\").")
                + " See the script's docstring for the controllers.", ""]
        with open(args.out, "w") as f:
            f.write("\n".join(title + lines + by) + "\n")


if __name__ == "__main__":
    main()
