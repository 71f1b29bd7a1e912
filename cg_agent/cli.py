"""The ``cg-agent`` command line.

Subcommands import their heavy dependencies (torch, SB3) only when they run, so ``cg-agent rollout`` starts
fast. Every user error prints one line and exits with status 2. ``train`` and ``baseline`` stopped by
SIGINT/SIGTERM save a checkpoint, print one line saying how to resume and exit 130/143.
"""

from __future__ import annotations

import argparse
import json
import re
import sys


class _PlainHelpFormatter(argparse.HelpFormatter):
    """Help text without the reST/Markdown quoting of the docstrings it comes from (````x```` and ```x``` -> 'x')."""

    @staticmethod
    def _plain(text: str) -> str:
        return re.sub(r"`{1,2}([^`]+)`{1,2}", r"'\1'", text)

    def _format_text(self, text: str) -> str:
        return super()._format_text(self._plain(text))

    def _expand_help(self, action: argparse.Action) -> str:
        return self._plain(super()._expand_help(action))


class _Parser(argparse.ArgumentParser):
    """``ArgumentParser`` with plain help text, whose usage errors are one line (exit status 2)."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", _PlainHelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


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

    from cg_agent.methods import get_method, method_of_run

    if args.env is None and args.config is None and not args.resume:
        raise ValueError("--env is required for a new run, unless --config names a file or preset")
    if args.resume and args.run_dir is None and args.env is None:
        raise ValueError("--resume needs --run-dir (or --env and --seed to find the default run directory)")
    if args.resume:
        # a resumed run continues with its own config.json; silently dropping a change would mislabel the rows
        changes = [f"--set {s}" for s in args.set] + ([f"--config {args.config}"] if args.config else [])
        if args.run_dir is not None and args.seed is not None:
            changes.append(f"--seed {args.seed}")  # with --run-dir the seed names no directory: a change
        if changes:
            raise ValueError(f"--resume continues a run with the config it was started with; {', '.join(changes)} "
                             "would change it. Only the budget (--episodes, --minutes) can be given on resume; "
                             "start a new run (a new --run-dir) for other settings")
        name = args.method or "cg_marl"
        run = Path(args.run_dir or _default_run(args.env, name, args.seed if args.seed is not None else 0))
        method = get_method(args.method) if args.method else method_of_run(run)
        if not method.learns:
            raise ValueError(f"{method.name} does not learn: nothing to resume")
        summary = method.train(None, run, resume=True, episodes=args.episodes, minutes=args.minutes,
                               progress=not args.no_progress, env=args.env)
    else:
        method = get_method(args.method or "cg_marl")
        cfg = method.load_config(args.env, args.config, args.set, seed=args.seed, episodes=args.episodes,
                                 minutes=args.minutes)
        run = Path(args.run_dir or _default_run(_run_name(args.config, cfg.env), method.name, cfg.seed))
        summary = method.train(cfg, run, progress=not args.no_progress)
    print(json.dumps(summary))
    print(f"results in {run}/ (config.json, eval.csv, summary.json" +
          (", progress.csv, tb/, checkpoints/)" if method.learns else ")"))
    if args.gif:
        if method.replay_graph is not None:
            from cg_agent.method_cg import write_success_gif

            print(write_success_gif(method, run, args.gif))
        else:
            print(method.record_gif(run, "best", args.gif, None))
    return 0


def _run_name(config: str | None, env: str) -> str:
    """First part of the default run directory: an embedded preset's name (``aii_small``), else the env."""
    from pathlib import Path

    from cg_agent.train_config import preset_names

    return config if config is not None and not Path(config).exists() and config in preset_names() else env


def _cmd_baseline(args: argparse.Namespace) -> int:
    """``cg-agent baseline NAME``: ``cg-agent train --method NAME`` (kept for its shorter spelling)."""
    args.method, args.gif = args.name, None
    return _cmd_train(args)


def _cmd_methods(args: argparse.Namespace) -> int:
    from cg_agent.methods import get_method, method_names

    for name in method_names():
        m = get_method(name)
        print(f"{name:18s} {'learns' if m.learns else 'reference':9s}  {m.summary}")
    return 0


def _graph_method(run, what: str):
    """The method of ``run``, which must have a Cooperation Graph for ``what``."""
    from cg_agent.methods import method_of_run

    method = method_of_run(run)
    if method.replay_graph is None:
        raise ValueError(f"{run} is a {method.name} run: it has no Cooperation Graph to {what}")
    return method


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from pathlib import Path

    from cg_agent.methods import method_of_run
    from cg_agent.run_dir import read_config

    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    run = Path(args.run)
    summary = method_of_run(run).evaluate(run, args.checkpoint, args.episodes)
    out = summary.as_dict()
    out.update(run=args.run, checkpoint=args.checkpoint, env=read_config(run).get("env"))
    print(json.dumps(out))
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    from pathlib import Path

    from cg_agent.methods import method_of_run

    out = Path(args.gif if args.command == "render" else args.png)
    if out.is_dir():  # matplotlib would silently write OUT.png beside it instead
        raise ValueError(f"{'--gif' if args.command == 'render' else '--png'} {out} is a directory, not a file path")
    if not out.parent.is_dir():  # fail before the replay, not after it
        raise ValueError(f"the directory of {out} does not exist")
    run = Path(args.run)
    if args.command == "render":
        print(method_of_run(run).record_gif(run, args.checkpoint, args.gif, args.seed))
        return 0
    from cg_agent.render_run import replay, write_dashboard

    cfg, model, graph_init = _graph_method(run, "draw").replay_graph(run, args.checkpoint)
    hist = replay(cfg, model, graph_init, frames=False, **({} if args.seed is None else {"seed": args.seed}))
    write_dashboard(hist, args.png, title=f"{cfg.env} {args.run} (return {hist['return']:.2f})")
    print(f"wrote {args.png} ({len(hist['cluster_of'])} env steps, {len(hist['decisions'])} decisions)")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from pathlib import Path

    from cg_agent.compare import compare, markdown_table

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} is a file, not a directory")
    rows = compare([Path(p) for p in args.runs], out, reference=args.reference)
    print(markdown_table(rows, reference=args.reference), end="")
    print(f"wrote {args.out}/comparison.md, stats.json, curves.png, marl_eval.json")
    return 0


def _cmd_ablation(args: argparse.Namespace) -> int:
    from pathlib import Path

    from cg_agent.ablation import Budget, ablation

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} is a file, not a directory")
    records = ablation([Path(p) for p in args.runs], out, Budget(args.at_episodes, args.at_minutes),
                       cap_minutes=args.cap_minutes)
    print((out / "ablation.md").read_text(), end="")
    print(f"wrote {args.out}/ablation.md, ablation.json, ablation_curves.png ({len(records)} tables)")
    return 0


def _sweep_command(args: argparse.Namespace) -> str:
    """The ``cg-agent sweep`` command line of ``args``, as recorded in ``sweep.json``."""
    import shlex

    words = ["cg-agent", "sweep"]
    for flag, value in (("--file", args.file), ("--method", args.method), ("--env", args.env),
                        ("--config", args.config),
                        ("--seeds", args.seeds), ("--episodes", args.episodes), ("--minutes", args.minutes),
                        ("--sweep-dir", args.sweep_dir), ("--address", args.address),
                        ("--max-concurrent", args.max_concurrent), ("--records", args.records)):
        if value is not None:
            words += [flag, str(value)]
    words += [w for g in args.grid for w in ("--grid", g)] + [w for s in args.set for w in ("--set", s)]
    return shlex.join(words)


def _cmd_sweep(args: argparse.Namespace) -> int:
    from pathlib import Path

    from cg_agent.sweep import run_sweep, summary_markdown
    from cg_agent.sweep_grid import spec_from_args

    spec = spec_from_args(args.env, args.grid, args.seeds, args.episodes, args.minutes, args.config, args.set,
                          file=args.file, method=args.method)
    summary = run_sweep(spec, Path(args.sweep_dir), address=args.address, max_concurrent=args.max_concurrent,
                        progress=not args.no_progress, command=_sweep_command(args),
                        records_dir=Path(args.records) if args.records else None)
    print(summary_markdown(summary["records"]), end="")
    print(f"{summary['done']} of {summary['trials']} trials done, {summary['failed']} failed; summary in "
          f"{args.sweep_dir}/sweep_summary.md and sweep_summary.json")
    return 1 if summary["failed"] else 0


def _cmd_view(args: argparse.Namespace) -> int:
    from pathlib import Path

    from cg_agent.cg_core import CGConfig
    from cg_agent.viewer.state import ViewerSession, make_act

    if (args.run is None) == (args.env is None):
        raise ValueError("give a run directory (RUN) or --env ENV (scripted and random controllers), not both")
    controller = args.controller or ("trained" if args.run is not None else "scripted")
    if not 0 <= args.port < 65536:
        raise ValueError(f"--port must be in [0, 65535], got {args.port}")
    model, graph_init = None, None
    if args.run is not None:
        run = Path(args.run)
        cfg, model, graph_init = _graph_method(run, "show").replay_graph(run, args.checkpoint)
        cg_config, env = cfg.cg_config(), cfg.env
    else:
        if controller == "trained":
            raise ValueError("--controller trained needs a run directory (RUN)")
        cg_config, env = CGConfig(env=args.env), args.env
    from cg_envs.rollout import EVAL_SEED_BASE

    seed = EVAL_SEED_BASE if args.seed is None else args.seed
    session = ViewerSession(cg_config, make_act(controller, env, model), seed=seed, graph_init=graph_init,
                            controller=controller)
    from cg_agent.viewer.server import make_server

    server = make_server(session, port=args.port, speed=args.speed, playing=not args.paused)
    print(f"cg-agent view: {env.upper()}, {controller} controller, seed {seed}: open http://127.0.0.1:{args.port}/ "
          "(Ctrl-C stops)", flush=True)
    try:
        server.run()  # on Ctrl-C uvicorn closes the pages' websockets, shuts down, then re-raises the interrupt
    except KeyboardInterrupt:  # Ctrl-C is how a person stops the viewer: a clean stop, not an error
        pass
    except SystemExit:  # uvicorn exits when it cannot bind
        server.started = False
    if not server.started:
        raise OSError(f"could not serve on 127.0.0.1:{args.port} (is the port in use?)")
    print("cg-agent view: stopped")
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
    from cg_agent.env_specs import cg_env_names
    from cg_agent.methods import method_names
    from cg_agent.train_config import preset_help
    from cg_envs import env_names

    parser = _Parser(prog="cg-agent", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("rollout", help="run a scripted or random raw-action policy and print its success rate")
    p.add_argument("--env", choices=env_names(), default="aii")
    p.add_argument("--policy", choices=["scripted", "random"], default="scripted")
    p.add_argument("--episodes", type=int, default=20, help="episodes, seeded seed, seed+1, ...")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--gif", default=None, help="also write episode 0 as an animated GIF to this path")
    p.set_defaults(func=_cmd_rollout)

    envs, methods = env_names(), method_names()
    cg_envs = cg_env_names()
    p = sub.add_parser("train", help="train a method on a benchmark (default CG-MARL: dual-clip PPO, attention policy)",
                       description="Train (or resume) any registered method (`cg-agent methods` lists them) "
                       "through the shared loop: budgets, progress.csv/eval.csv, evaluation on the fixed seeds, "
                       "TensorBoard, checkpoints, resume. Floors and ceilings are evaluated once instead.")
    p.add_argument("--method", choices=methods, default=None, help="method (default cg_marl; on --resume: the run's)")
    p.add_argument("--env", choices=envs, default=None, help="benchmark (required for a new run)")
    _add_run_args(p, "the method's ENV.toml (cg_marl: cg_agent/configs/ENV.toml; embedded presets by name: "
                  f"{preset_help()})",
                  "ppo.n_epochs=8 --set cg.t_deg=10", "runs/ENV/METHOD/seedS, runs/PRESET/... for a preset")
    p.add_argument("--gif", default=None, metavar="PATH",
                   help="after training, write an evaluation episode of the best checkpoint as a GIF (CG-MARL: "
                   "the first successful one of 20)")
    p.set_defaults(func=_cmd_train)

    p = sub.add_parser("baseline", help="train a baseline, or evaluate a floor/ceiling, as a run (= train --method)",
                       description="Learning baselines (ippo, ippo_independent, mappo) train with the budgets, "
                       "run directory, metrics, evaluation seeds, progress bar and resume of `cg-agent train`; "
                       "floors and ceilings (random, random_cg, scripted, scripted_cg) are evaluated once on the "
                       "evaluation seeds and written as a run directory for `cg-agent compare`. The same as "
                       "`cg-agent train --method NAME`.")
    p.add_argument("name", choices=[m for m in methods if m != "cg_marl"], help="baseline (any registered method)")
    p.add_argument("--env", choices=envs, required=True, help="benchmark")
    _add_run_args(p, "baselines/configs/ENV.toml", "ppo.n_epochs=8 --set net.hidden=[128,128]",
                  "runs/ENV/NAME/seedS")
    p.set_defaults(func=_cmd_baseline)

    p = sub.add_parser("methods", help="list the registered methods (built in, installed, registered in-process)")
    p.set_defaults(func=_cmd_methods)

    p = sub.add_parser("evaluate", help="evaluate a trained run on the fixed evaluation seeds")
    p.add_argument("run", help="run directory")
    p.add_argument("--episodes", type=int, default=200,
                   help="evaluation episodes, on the fixed evaluation seeds (default: %(default)s)")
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

    p = sub.add_parser("compare", help="table (IQM with bootstrap 95%% CIs, probability of improvement, per-seed "
                       "values under 5 seeds), curves and marl-eval JSON of runs")
    p.add_argument("runs", nargs="+", help="finished run directories (summary.json + eval.csv)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--reference", default="cg_marl",
                   help="method every other is compared with by P(reference > method) (default: %(default)s)")
    p.set_defaults(func=_cmd_compare)

    p = sub.add_parser("ablation", help="the paper's ablation table (mean +- sd, IQM with bootstrap 95%% CIs, "
                       "trend against the paper's figures) and curves, from a sweep's runs")
    p.add_argument("runs", nargs="+", help="sweep directories or run directories (searched for runs)")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--at-episodes", type=int, default=None,
                   help="read every run where a run of N training episodes would end: its first evaluation at or "
                   "past N (default: at its end)")
    p.add_argument("--at-minutes", type=float, default=None,
                   help="read every run where a run of M minutes of training would end: its first evaluation at or "
                   "past M (default: at its end)")
    p.add_argument("--cap-minutes", type=float, default=None,
                   help="a cap on training minutes per trial: the notes give the largest episode budget every run "
                   "reaches within it and the cells read past it")
    p.set_defaults(func=_cmd_ablation)

    p = sub.add_parser("sweep", help="train a grid of settings x seeds as CG-MARL runs on Ray (skips finished "
                       "trials, resumes unfinished ones)",
                       description="Each trial is an ordinary run directory SWEEP/<cell>/seed<S>, trained as "
                       "`cg-agent train` trains (checkpoint after every update); re-running the same command "
                       "skips finished trials and resumes the others. Needs the `sweep` extra (Ray).")
    p.add_argument("--method", choices=methods, default=None, help="method of every trial (default cg_marl, or "
                   "the sweep file's); it must be installed (Ray workers load it by its entry point)")
    p.add_argument("--env", choices=envs, default=None, help="benchmark (or the sweep file's)")
    p.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2,...",
                   help="a setting and its values (TOML literals), e.g. --grid cg.n_clusters=3,4,6; several "
                   "--grid make a product")
    p.add_argument("--file", default=None, help="TOML sweep file (env, seeds, budget, config, set, [[grid]])")
    p.add_argument("--seeds", default=None, help="seeds of every cell, e.g. 0-2 or 0,3,5 (default 0)")
    p.add_argument("--episodes", type=int, default=None, help="budget of each trial: completed training episodes")
    p.add_argument("--minutes", type=float, default=None, help="budget of each trial: wall-clock training minutes")
    p.add_argument("--config", default=None, help="base TOML config file or embedded preset (default: the env's)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config value in every trial, e.g. --set ppo.n_epochs=8")
    p.add_argument("--sweep-dir", required=True, help="directory of the sweep (one run directory per trial)")
    p.add_argument("--address", default=None,
                   help="join this Ray cluster (e.g. auto, or ray://HOST:10001) instead of starting a local Ray")
    p.add_argument("--max-concurrent", type=int, default=None,
                   help="trials at once (default: this machine's cores, or the cluster's CPUs)")
    p.add_argument("--records", default=None, metavar="DIR",
                   help="carry finished trials across machines: copy each finished trial's config, summary and "
                   "CSVs to DIR/<cell>/seed<S>/, and first restore from DIR the finished trials the sweep "
                   "directory lacks, which then count as done (commit DIR to go on from a fresh machine)")
    p.add_argument("--no-progress", action="store_true", help="one line per finished trial instead of a bar")
    p.set_defaults(func=_cmd_sweep)

    p = sub.add_parser("view", help="watch a CG controller play live in the browser and reroute its graph by hand",
                       description="Serve one page on http://127.0.0.1:PORT/ (this machine only; nothing is loaded "
                       "from the internet) where a controller plays AII or HCT live: the scene beside the "
                       "Cooperation Graph (agents -> clusters -> targets), updated every env step, with the "
                       "episode reward and outcome. Pause, step, play at a chosen speed, restart with a seed, and "
                       "reroute: click an agent then a cluster (the agent moves there), or a cluster then a target "
                       "(the cluster is designated to it); the override is applied at the next env step through "
                       "the graph's override methods and marked on the page, and the controller keeps playing from "
                       "the new graph. A bad index is answered on the page and the episode goes on. Ctrl-C stops "
                       "the server. Needs the `viewer` extra (Starlette, uvicorn, websockets).",
                       epilog="examples: cg-agent view --env aii (scripted controller); "
                       "cg-agent view --env hct --controller random --seed 3; "
                       "cg-agent view runs/aii/cg_marl/seed0 --port 8800 (the run's trained policy)")
    p.add_argument("run", nargs="?", default=None, help="CG-MARL run directory (its env, config and best checkpoint)")
    p.add_argument("--env", choices=cg_envs, default=None,
                   help="benchmark without a run (scripted or random controller, default CG settings)")
    p.add_argument("--controller", choices=["trained", "scripted", "random"], default=None,
                   help="who adjusts the graph: the run's trained policy (default with RUN), the scripted CG "
                   "controller (default with --env) or random adjustments")
    p.add_argument("--checkpoint", choices=["best", "latest"], default="best", help="checkpoint of RUN")
    p.add_argument("--port", type=int, default=8765, help="port on 127.0.0.1 (default: %(default)s)")
    p.add_argument("--seed", type=int, default=None, help="episode seed (default: evaluation episode 0's)")
    p.add_argument("--speed", type=float, default=10.0, help="env steps per second while playing (default: "
                   "%(default)s)")
    p.add_argument("--paused", action="store_true", help="start paused (press Play or Step on the page)")
    p.set_defaults(func=_cmd_view)
    return parser


EXTRA_OF_MODULE = {"torch": "agent", "stable_baselines3": "agent", "tqdm": "agent", "tensorboard": "agent",
                   "matplotlib": "render", "imageio": "render", "PIL": "render", "supersuit": "supersuit",
                   "ray": "sweep", "starlette": "viewer", "uvicorn": "viewer", "websockets": "viewer"}
"""Top-level module -> the extra of ``cg-marl`` that installs it (see ``pyproject.toml``)."""


def missing_extra(exc: ImportError) -> str | None:
    """The install hint for an ``ImportError`` caused by a module that one of our extras installs, else None."""
    cause: BaseException | None = exc  # the chain of causes holds any exception, not only ImportErrors
    while cause is not None:
        if isinstance(cause, ModuleNotFoundError) and cause.name:
            extra = EXTRA_OF_MODULE.get(cause.name.split(".")[0])
            if extra is not None:
                return (f"{cause.name} is not installed; install the '{extra}' extra: pip install \"cg-marl[{extra}]\" "
                        f"(from a clone: pip install -e \".[{extra}]\")")
        cause = cause.__cause__
    return None


def _resume_command(args: argparse.Namespace, run) -> str:
    """The command line that resumes the run an interrupted ``train``/``baseline`` was writing."""
    if args.command == "baseline":
        return f"cg-agent baseline {args.name} --env {args.env} --resume --run-dir {run}"
    return f"cg-agent train --resume --run-dir {run}"  # the run's config.json names its method


def _one_line(exc: BaseException) -> str:
    """An exception's message on one line (a multi-line message is joined)."""
    text = str(exc) if not isinstance(exc, KeyError) or not exc.args else str(exc.args[0])
    if isinstance(exc, OSError) and exc.strerror:
        text = f"{exc.strerror}: {exc.filename}" if exc.filename else exc.strerror
    return " ".join(text.split()) or type(exc).__name__


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``cg-agent`` console script."""
    from cg_agent.loop import TrainingInterrupted

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except TrainingInterrupted as exc:
        if exc.started or args.resume:
            print(f"cg-agent {args.command}: {exc}; resume with: {_resume_command(args, exc.run)}", file=sys.stderr)
        else:
            print(f"cg-agent {args.command}: {exc}", file=sys.stderr)
        return exc.exit_status
    except KeyboardInterrupt:  # Ctrl-C outside training (loading, evaluating, rendering): nothing to save
        print(f"cg-agent {args.command}: interrupted", file=sys.stderr)
        return 130
    except (ValueError, OSError, RuntimeError, KeyError) as exc:
        print(f"cg-agent {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except ImportError as exc:
        hint = missing_extra(exc)
        if hint is None:
            raise
        print(f"cg-agent {args.command}: error: {hint}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
