"""Configuration of the raw-action baselines: ``BaselineConfig``, its embedded TOML files and the method names.

A baseline run's config is resolved like a CG-MARL run's (``cg_agent.train_config``): the embedded file
``baselines/configs/<env>.toml`` (or ``--config FILE``), then ``--set section.key=value`` overrides, then the
command line's method, budget and seed. The three learning methods share one file per env, so that they
differ only in the policy (``baselines.agent_policy``); the file's ``env_kwargs`` equal CG-MARL's, so every
method of a comparison trains on the same reward.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from cg_agent.train_config import PPOConfig, RunConfig, embedded_config_path, resolve_config_data
from cg_envs import get_entry
from cg_envs.core.checks import check_int, check_real

LEARNING_METHODS = ("ippo", "ippo_independent", "mappo")
"""Baselines trained with PPO on raw per-agent actions."""
FLOOR_METHODS = ("random", "random_cg", "scripted", "scripted_cg")
"""Non-learning references: random raw actions, random graph adjustments, the scripted raw-action and the
scripted CG controllers (``random``/``random_cg`` are floors, ``scripted``/``scripted_cg`` ceilings)."""
METHODS = LEARNING_METHODS + FLOOR_METHODS


@dataclass
class NetConfig:
    """Size of ``baselines.agent_policy.AgentMLPPolicy``."""

    hidden: list[int] = field(default_factory=lambda: [64, 64])
    """Hidden-layer widths of the actor and of the critic (SB3's default 64 x 64)."""
    log_std_init: float = 0.0
    """Initial log standard deviation of the Gaussian actions (SB3's default)."""

    def __post_init__(self) -> None:
        if not isinstance(self.hidden, list) or not self.hidden:
            raise ValueError(f"net.hidden must be a non-empty list of positive integers, got {self.hidden!r}")
        for h in self.hidden:
            check_int("net.hidden entries", h, 1)
        check_real("net.log_std_init", self.log_std_init, -20.0, 5.0)  # std from 2e-9 to 148


@dataclass
class BaselineConfig(RunConfig):
    """Everything a baseline run needs (the shared run fields of ``RunConfig`` and these); saved as
    ``config.json`` in the run directory. ``dual_clip = "none"`` in ``ppo`` is SB3's standard PPO loss."""

    SECTIONS: ClassVar[dict[str, type]] = {"ppo": PPOConfig, "net": NetConfig}

    method: str = "ippo"
    """One of ``METHODS``."""
    n_envs: int = 32
    """Envs stepped together; the VecEnv has ``n_envs * N`` agent slots."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Fields of the env's config (``AIIConfig`` / ``HCTConfig``)."""
    net: NetConfig = field(default_factory=NetConfig)
    """Network size."""

    def __post_init__(self) -> None:
        if not isinstance(self.method, str) or self.method not in METHODS:
            raise ValueError(f"unknown baseline {self.method!r}; known: {list(METHODS)}")
        super().__post_init__()
        if not isinstance(self.env_kwargs, dict):
            raise ValueError(f"env_kwargs must be a table of the env's settings, got {self.env_kwargs!r}")
        try:  # the env's own fields, before any env is built
            get_entry(self.env).load_config_cls().from_kwargs(**self.env_kwargs)
        except ValueError as exc:
            raise ValueError(f"env_kwargs: {exc}") from None

    @property
    def learning(self) -> bool:
        """Whether this method trains (False for the floors and ceilings, which are only evaluated)."""
        return self.method in LEARNING_METHODS


def default_baseline_config_path(env: str) -> Path:
    """The embedded baseline config file of ``env`` (``baselines/configs/<env>.toml``).

    Raises:
        ValueError: an unknown env, or one without an embedded baseline config.
    """
    get_entry(env)
    return embedded_config_path("baselines", env)


def load_baseline_config(
    method: str, env: str, path: str | None = None, overrides: list[str] | None = None, **top: Any
) -> BaselineConfig:
    """Resolve a baseline config: file (or the embedded default), ``--set`` overrides, then ``top`` fields.

    Raises:
        ValueError: an unknown method, key or value, or an unreadable file.
        FileNotFoundError: the config file does not exist.
    """
    return BaselineConfig.from_dict(baseline_config_data(method, env, path, overrides, **top))


def baseline_config_data(method: str, env: str | None, path: str | None = None,
                         overrides: list[str] | None = None, **top: Any) -> dict[str, Any]:
    """The resolved, not yet validated config dict that ``load_baseline_config`` validates.

    Raises:
        ValueError: an unknown method or env, an unreadable file, or a malformed override.
        FileNotFoundError: the config file does not exist.
    """
    if method not in METHODS:
        raise ValueError(f"unknown baseline {method!r}; known: {list(METHODS)}")
    if path is not None:
        file = Path(path)
    elif env is not None:
        file = default_baseline_config_path(env)
    else:
        raise ValueError("give --env or --config for a baseline run")
    return resolve_config_data(file, overrides, env=env, method=method, **top)
