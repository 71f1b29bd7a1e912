"""CG-MARL as a registered method (``cg_agent.methods``), and ``cg_method``, which makes a method of any other
policy on the Cooperation Graph env the same way.

The functions behind ``cg-agent train / evaluate / render`` for CG runs; ``dashboard`` and ``view`` use
``replay_graph`` (the run's config, model and fixed graph init). torch is imported only when one of them runs.
A method built by ``cg_method`` differs from CG-MARL only in its config class and model factory: it trains
through ``cg_agent.train.train`` (the shared loop, the ``CGVecEnv``, evaluation of the deterministic
controller on the fixed evaluation seeds, checkpoints, resume). ``docs/extending.md`` shows one.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cg_agent.methods import Method
from cg_agent.train_config import preset_help

if TYPE_CHECKING:
    from cg_agent.train_config import TrainConfig

SUCCESS_GIF_TRIES = 20
"""Evaluation episodes ``cg-agent train --gif`` tries for a successful one to draw."""


def cg_method(name: str, summary: str, *, config_cls: type[TrainConfig] | None = None,
              model_factory: Callable | None = None, config_help: str = "cg_agent/configs/ENV.toml") -> Method:
    """A ``Method`` training ``model_factory``'s SB3 algorithm on the Cooperation Graph env.

    Args:
        name: the method's name.
        summary: one line for ``cg-agent methods``.
        config_cls: its config class, ``TrainConfig`` (the default) or a subclass with a ``method`` field
            whose default is ``name`` (so that ``config.json`` names the run's method).
        model_factory: ``f(cfg, env) -> SB3 on-policy algorithm`` (default CG-MARL's ``make_model``).
        config_help: what ``--config`` defaults to, for ``--help``.

    Raises:
        ValueError: a config class other than ``TrainConfig`` without a ``method`` field defaulting to ``name``.
    """
    from cg_agent.train_config import TrainConfig

    cls = config_cls or TrainConfig
    if cls is not TrainConfig:
        field = {f.name: f for f in dataclasses.fields(cls)}.get("method")
        if field is None or field.default != name:
            raise ValueError(f"config class {cls.__name__} needs a field method: str = {name!r}")
    named = {"method": name} if cls is not TrainConfig else {}

    def config_data(env: str | None, path: str | None = None, overrides: list[str] | None = None,
                    **top: Any) -> dict[str, Any]:
        from cg_agent.train_config import config_data as cg_config_data

        return {**cg_config_data(env, path, overrides, **top), **named}

    def train(cfg, run: Path, resume: bool = False, episodes: int | None = None, minutes: float | None = None,
              progress: bool = True, env: str | None = None) -> dict[str, Any]:
        from cg_agent.train import train as cg_train

        return cg_train(cfg, run, resume=resume, episodes=episodes, minutes=minutes, progress=progress, env=env,
                        method=name, config_cls=cls, model_factory=model_factory)

    def replay_graph(run: Path, checkpoint: str = "best"):
        from cg_agent.train import load_run_model

        return load_run_model(run, checkpoint, method=name, config_cls=cls, model_factory=model_factory)

    def evaluate(run: Path, checkpoint: str, episodes: int):
        from cg_agent.evaluation import evaluate_controller, model_controller

        cfg, model, graph_init = replay_graph(run, checkpoint)
        return evaluate_controller(model_controller(model), cfg.cg_config(), episodes, graph_init=graph_init)

    def record_gif(run: Path, checkpoint: str, path: str, seed: int | None) -> str:
        from cg_agent.render_run import replay, write_gif

        cfg, model, graph_init = replay_graph(run, checkpoint)
        out = replay(cfg, model, graph_init) if seed is None else replay(cfg, model, graph_init, seed)
        write_gif(out["frames"], path)
        return f"wrote {len(out['frames'])} frames to {path} (return {out['return']:.2f}, success {out['success']})"

    return Method(name=name, summary=summary, config_data=config_data, config_from_dict=cls.from_dict, train=train,
                  evaluate=evaluate, record_gif=record_gif, replay_graph=replay_graph, config_help=config_help)


def write_success_gif(method: Method, run: Path, path: str, tries: int = SUCCESS_GIF_TRIES) -> str:
    """Write the first successful one of the run's first ``tries`` evaluation episodes (best checkpoint) as a
    GIF (``cg-agent render``'s frames), or evaluation episode 0 when none succeeds; say which and where.

    Args:
        method: a method with a Cooperation Graph (``replay_graph``).
        run: its run directory.
        path: the GIF's path.
        tries: evaluation episodes to try.
    """
    from cg_agent.render_run import replay, write_gif
    from cg_envs.rollout import eval_seeds

    if method.replay_graph is None:
        raise ValueError(f"{method.name} has no Cooperation Graph to replay")
    cfg, model, graph_init = method.replay_graph(run, "best")
    seeds = eval_seeds(tries)
    chosen = next((k for k, s in enumerate(seeds) if replay(cfg, model, graph_init, s, frames=False)["success"]), None)
    out = replay(cfg, model, graph_init, seeds[chosen or 0])
    write_gif(out["frames"], path)
    what = (f"evaluation episode {chosen}, a success" if chosen is not None
            else f"evaluation episode 0: none of the first {tries} succeeded")
    return f"GIF written to {path} ({what}, return {out['return']:.2f}, best checkpoint)"


CG_MARL = cg_method(
    "cg_marl",
    "CG-MARL: dual-clip PPO with the attention policy adjusting the Cooperation Graph",
    config_help=f"cg_agent/configs/ENV.toml; embedded presets by name: {preset_help()}",
)
"""The method of this package (``cg-agent train``'s default)."""
