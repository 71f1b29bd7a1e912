"""The ``cg-agent`` command line.

Subcommands import their heavy dependencies (torch, SB3) only when they run, so ``cg-agent rollout`` starts
fast. Every user error prints one line and exits with status 2.
"""

from __future__ import annotations

import argparse
import json
import sys


def _cmd_rollout(args: argparse.Namespace) -> int:
    from cg_envs.policies import make_policy
    from cg_envs.rollout import evaluate_raw, record_gif

    policy = make_policy(args.env, args.policy, seed=args.seed)
    summary = evaluate_raw(args.env, policy, episodes=args.episodes, seed=args.seed).as_dict()
    summary.update(env=args.env, policy=args.policy, seed=args.seed)
    print(json.dumps(summary))
    if args.gif:
        n = record_gif(args.env, make_policy(args.env, args.policy, seed=args.seed), args.gif, seed=args.seed)
        print(f"wrote {n} frames to {args.gif}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``cg-agent`` (one subparser per subcommand)."""
    parser = argparse.ArgumentParser(prog="cg-agent", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("rollout", help="run a scripted or random raw-action policy and print its success rate")
    p.add_argument("--env", choices=["aii", "hct"], default="aii")
    p.add_argument("--policy", choices=["scripted", "random"], default="scripted")
    p.add_argument("--episodes", type=int, default=20, help="episodes, seeded seed, seed+1, ...")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--gif", default=None, help="also write episode 0 as an animated GIF to this path")
    p.set_defaults(func=_cmd_rollout)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``cg-agent`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError, RuntimeError) as exc:
        print(f"cg-agent {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
