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


def _default_run(env: str, method: str, seed: int) -> str:
    return f"runs/{env}/{method}/seed{seed}"


def _cmd_train(args: argparse.Namespace) -> int:
    from pathlib import Path

    from cg_agent.train import train
    from cg_agent.train_config import load_config

    if args.env is None and not args.resume:
        raise ValueError("--env is required for a new run (aii or hct)")
    if args.resume and args.run_dir is None and args.env is None:
        raise ValueError("--resume needs --run-dir (or --env and --seed to find the default run directory)")
    run = Path(args.run_dir or _default_run(args.env, "cg_marl", args.seed if args.seed is not None else 0))
    if args.resume:
        summary = train(None, run, resume=True, episodes=args.episodes, minutes=args.minutes,
                        progress=not args.no_progress, env=args.env)
    else:
        cfg = load_config(args.env, args.config, args.set, seed=args.seed, episodes=args.episodes,
                          minutes=args.minutes)
        summary = train(cfg, run, progress=not args.no_progress)
    print(json.dumps(summary))
    print(f"results in {run}/ (config.json, progress.csv, eval.csv, summary.json, tb/, checkpoints/)")
    return 0


def _cmd_baseline(args: argparse.Namespace) -> int:
    from pathlib import Path

    from baselines.config import LEARNING_METHODS, load_baseline_config
    from baselines.train import train_baseline

    if args.resume and args.name not in LEARNING_METHODS:
        raise ValueError(f"{args.name} does not learn: nothing to resume (learning: {list(LEARNING_METHODS)})")
    run = Path(args.run_dir or _default_run(args.env, args.name, args.seed if args.seed is not None else 0))
    if args.resume:
        summary = train_baseline(None, run, resume=True, episodes=args.episodes, minutes=args.minutes,
                                 progress=not args.no_progress, env=args.env, method=args.name)
    else:
        cfg = load_baseline_config(args.name, args.env, args.config, args.set, seed=args.seed,
                                   episodes=args.episodes, minutes=args.minutes)
        summary = train_baseline(cfg, run, progress=not args.no_progress)
    print(json.dumps(summary))
    print(f"results in {run}/")
    return 0


def _is_baseline_run(run) -> bool:
    """Whether a run directory holds a ``cg-agent baseline`` run (its config names a method)."""
    from cg_agent.run_dir import read_config

    return "method" in read_config(run)


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from pathlib import Path

    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    run = Path(args.run)
    if _is_baseline_run(run):
        from baselines.train import load_baseline_run
        from cg_envs.rollout import EVAL_SEED_BASE, evaluate_raw

        cfg, policy = load_baseline_run(run, args.checkpoint)
        summary = evaluate_raw(cfg.env, policy, args.episodes, seed=EVAL_SEED_BASE, **cfg.env_kwargs)
    else:
        from cg_agent.evaluation import evaluate_controller, model_controller
        from cg_agent.train import load_run_model

        cfg, model, graph_init = load_run_model(run, args.checkpoint)
        summary = evaluate_controller(model_controller(model), cfg.cg_config(), args.episodes,
                                      graph_init=graph_init)
    out = summary.as_dict()
    out.update(run=args.run, checkpoint=args.checkpoint, env=cfg.env)
    print(json.dumps(out))
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    from pathlib import Path

    from cg_agent.render_run import replay, write_dashboard, write_gif
    from cg_agent.train import load_run_model

    if _is_baseline_run(Path(args.run)):
        return _render_baseline(args)
    cfg, model, graph_init = load_run_model(Path(args.run), args.checkpoint)
    kwargs = {} if args.seed is None else {"seed": args.seed}
    if args.command == "render":
        out = replay(cfg, model, graph_init, **kwargs)
        write_gif(out["frames"], args.gif)
        print(f"wrote {len(out['frames'])} frames to {args.gif} (return {out['return']:.2f}, success {out['success']})")
    else:
        out = replay(cfg, model, graph_init, frames=False, **kwargs)
        write_dashboard(out, args.png, title=f"{cfg.env} {args.run} (return {out['return']:.2f})")
        print(f"wrote {args.png} ({len(out['cluster_of'])} env steps, {len(out['decisions'])} decisions)")
    return 0


def _render_baseline(args: argparse.Namespace) -> int:
    from pathlib import Path

    from baselines.train import load_baseline_run
    from cg_envs.rollout import EVAL_SEED_BASE, record_gif

    if args.command == "dashboard":
        raise ValueError(f"{args.run} is a raw-action baseline run: it has no Cooperation Graph to draw")
    cfg, policy = load_baseline_run(Path(args.run), args.checkpoint)
    seed = EVAL_SEED_BASE if args.seed is None else args.seed
    n = record_gif(cfg.env, policy, args.gif, seed=seed, **cfg.env_kwargs)
    print(f"wrote {n} frames to {args.gif}")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from pathlib import Path

    from cg_agent.compare import compare, markdown_table

    rows = compare([Path(p) for p in args.runs], Path(args.out))
    print(markdown_table(rows), end="")
    print(f"wrote {args.out}/comparison.md, curves.png, marl_eval.json")
    return 0


def _add_run_args(p: argparse.ArgumentParser, config_file: str, set_example: str, default_run: str) -> None:
    """The config, budget, run-directory, resume and progress flags ``train`` and ``baseline`` share."""
    p.add_argument("--config", default=None, help=f"TOML config file (default: the embedded {config_file})")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help=f"override a config value, e.g. --set {set_example}")
    p.add_argument("--seed", type=int, default=None, help="run seed (default: the config's)")
    p.add_argument("--episodes", type=int, default=None, help="budget: completed training episodes")
    p.add_argument("--minutes", type=float, default=None,
                   help="budget: wall-clock minutes of rollouts and updates (evaluations not counted)")
    p.add_argument("--run-dir", default=None, help=f"run directory (default {default_run})")
    p.add_argument("--resume", action="store_true", help="continue the run in --run-dir from its latest checkpoint")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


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

    p = sub.add_parser("train", help="train CG-MARL (dual-clip PPO, attention policy) on a benchmark")
    p.add_argument("--env", choices=["aii", "hct"], default=None, help="benchmark (required for a new run)")
    _add_run_args(p, "cg_agent/configs/ENV.toml", "ppo.n_epochs=8 --set cg.t_deg=10", "runs/ENV/cg_marl/seedS")
    p.set_defaults(func=_cmd_train)

    from baselines.config import METHODS

    p = sub.add_parser("baseline", help="train a raw-action PPO baseline, or evaluate a floor/ceiling, as a run",
                       description="Learning baselines (ippo, ippo_independent, mappo) train with the budgets, "
                       "run directory, metrics, evaluation seeds, progress bar and resume of `cg-agent train`; "
                       "floors and ceilings (random, random_cg, scripted, scripted_cg) are evaluated once on the "
                       "evaluation seeds and written as a run directory for `cg-agent compare`.")
    p.add_argument("name", choices=list(METHODS), help="baseline")
    p.add_argument("--env", choices=["aii", "hct"], required=True, help="benchmark")
    _add_run_args(p, "baselines/configs/ENV.toml", "ppo.n_epochs=8 --set net.hidden=[128,128]",
                  "runs/ENV/NAME/seedS")
    p.set_defaults(func=_cmd_baseline)

    p = sub.add_parser("evaluate", help="evaluate a trained run on the fixed evaluation seeds")
    p.add_argument("run", help="run directory")
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--checkpoint", choices=["best", "latest"], default="best")
    p.set_defaults(func=_cmd_evaluate)

    for name, flag, what in (("render", "--gif", "a GIF of the scene beside the Cooperation Graph"),
                             ("dashboard", "--png", "a PNG of cluster membership and designations over time")):
        p = sub.add_parser(name, help=f"replay one evaluation episode of a run as {what}")
        p.add_argument("run", help="run directory")
        p.add_argument(flag, required=True, help="output path")
        p.add_argument("--checkpoint", choices=["best", "latest"], default="best")
        p.add_argument("--seed", type=int, default=None, help="episode seed (default: evaluation episode 0)")
        p.set_defaults(func=_cmd_render)

    p = sub.add_parser("compare", help="table (mean and 95%% CI over seeds), curves and marl-eval JSON of runs")
    p.add_argument("runs", nargs="+", help="finished run directories (summary.json + eval.csv)")
    p.add_argument("--out", required=True, help="output directory")
    p.set_defaults(func=_cmd_compare)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``cg-agent`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError, RuntimeError, KeyError) as exc:
        print(f"cg-agent {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
