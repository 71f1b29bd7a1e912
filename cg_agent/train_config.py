"""Training configuration: dataclasses, the embedded per-env TOML files, and ``--set key=value`` overrides.

A run's config is resolved in this order: the embedded file ``cg_agent/configs/<env>.toml`` (or ``--config
FILE``), then each ``--set section.key=value`` (values parsed as TOML literals: ``ppo.n_epochs=8``,
``cg.cluster_action="arrive_together"``, ``ppo.dual_clip="none"``), then the command-line budget and seed.
Unknown keys fail with the list of allowed ones.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, ClassVar

from cg_agent.cg_core import CGConfig


@dataclass
class PPOConfig:
    """Hyper-parameters of the dual-clip PPO (``cg_agent.ppo.DualClipPPO``)."""

    learning_rate: float = 5e-4
    """Adam step size (paper table 5e-4; paper text and reference 1e-4)."""
    n_steps: int = 42
    """Decisions collected per slot per update."""
    batch_size: int = 1792
    """Minibatch size."""
    n_epochs: int = 4
    """Passes over each rollout (paper 16)."""
    gamma: float = 0.99
    """Discount per decision."""
    gae_lambda: float = 0.95
    """GAE lambda."""
    clip_range: float = 0.2
    """PPO ratio clip epsilon."""
    ent_coef: float = 0.05
    """Entropy bonus (paper table 0.05; reference 0.01)."""
    vf_coef: float = 0.5
    """Value-loss weight."""
    max_grad_norm: float = 0.5
    """Gradient-norm clip."""
    dual_clip: float | None = 3.0
    """Dual-clip bound c (Ye et al. 2020); None (``"none"`` in files) is standard PPO."""
    target_kl: float | None = None
    """Early-stop an update's epochs past this KL (None: never)."""

    def algorithm_kwargs(self) -> dict[str, Any]:
        """These values as keyword arguments of ``cg_agent.ppo.DualClipPPO``."""
        return dataclasses.asdict(self)


@dataclass
class PolicyConfig:
    """Size of the attention policy (``cg_agent.policy.CGAttentionPolicy``)."""

    width: int = 64
    """Token width (reference 128)."""
    n_blocks: int = 1
    """Extraction modules h."""
    token_ids: bool = True
    """Learned per-token id embeddings in the encoders (DESIGN.md); False makes the encoders permutation-
    equivariant, so exchangeable entities (invaders, cargos) share what is learnt about them."""


@dataclass
class RunConfig:
    """The fields and checks every training run shares (CG-MARL's ``TrainConfig``, the baselines'
    ``baselines.config.BaselineConfig``); a subclass adds its own sections and checks."""

    SECTIONS: ClassVar[dict[str, type]] = {"ppo": PPOConfig}
    """Nested sections (TOML tables) and their dataclasses."""

    env: str = "aii"
    """Benchmark: "aii" or "hct"."""
    seed: int = 0
    """Seed of the training envs (slot b gets seed + b), the policy initialisation and sampling."""
    n_envs: int = 128
    """Envs (slots) stepped together."""
    episodes: int | None = None
    """Budget in completed training episodes (None: no episode limit)."""
    minutes: float | None = None
    """Budget in wall-clock minutes of training (None: no time limit)."""
    eval_every: int = 2
    """Updates between deterministic evaluations."""
    eval_episodes: int = 200
    """Evaluation episodes (the fixed evaluation seeds of ``cg_envs.rollout.eval_seeds``, shared by every method)."""
    checkpoint_every: int = 2
    """Updates between checkpoints of the latest state."""
    torch_threads: int = 1
    """torch intra-op threads."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """PPO hyper-parameters."""

    def __post_init__(self) -> None:
        if self.env not in ("aii", "hct"):
            raise ValueError(f"env must be 'aii' or 'hct', got {self.env!r}")
        for name in ("n_envs", "eval_every", "eval_episodes", "checkpoint_every", "torch_threads"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if self.episodes is not None and (not isinstance(self.episodes, int) or self.episodes < 1):
            raise ValueError(f"episodes must be a positive integer, got {self.episodes!r}")
        if self.minutes is not None and not (isinstance(self.minutes, (int, float)) and self.minutes > 0):
            raise ValueError(f"minutes must be a positive number, got {self.minutes!r}")
        if self.ppo.n_steps < 1 or self.ppo.batch_size < 2 or self.ppo.n_epochs < 1:
            raise ValueError("ppo.n_steps and ppo.n_epochs must be >= 1 and ppo.batch_size >= 2")

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (JSON-ready)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]):
        """Build from a plain dict, rejecting unknown keys at every level (``"none"`` in ``ppo`` is None)."""
        d = dict(d)
        reject_unknown(cls, d, "")
        sections = {}
        for name, section_cls in cls.SECTIONS.items():
            values = d.pop(name, {})
            reject_unknown(section_cls, values, name + ".")
            if name == "ppo":
                values = {k: (None if isinstance(v, str) and v.lower() == "none" else v) for k, v in values.items()}
            sections[name] = section_cls(**values)
        return cls(**sections, **d)


@dataclass
class TrainConfig(RunConfig):
    """Everything a CG-MARL training run needs; saved as ``config.json`` in the run directory."""

    SECTIONS: ClassVar[dict[str, type]] = {"ppo": PPOConfig, "policy": PolicyConfig}

    n_envs: int = 128
    """Controller slots stepped together."""
    cg: dict[str, Any] = field(default_factory=dict)
    """Fields of ``CGConfig`` (besides ``env``)."""
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    """Policy size."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self.cg_config()  # validates the cg section

    def cg_config(self) -> CGConfig:
        """The resolved CG configuration of this run."""
        return CGConfig.from_dict({"env": self.env, **self.cg}).resolved()


SMALL_AII_OVERRIDES = [
    'cg.env_kwargs={n_hunters=6, n_invaders=2, n_landmarks=3, reward_mode="intercept_bonus"}',
    "cg.n_clusters=2",
    "n_envs=64",
    "ppo.batch_size=1344",
]
"""``--set`` overrides of the small AII config (6 hunters, 2 invaders, 3 landmarks, one cluster per invader)
used by ``benchmarks/learning_speed.py --case small`` and the slow learning test."""


def reject_unknown(cls: type, d: dict, prefix: str) -> None:
    """Raise ``ValueError`` naming the keys of ``d`` that are not fields of the dataclass ``cls``."""
    allowed = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(d) - allowed)
    if unknown:
        raise ValueError(f"unknown config key(s) {[prefix + k for k in unknown]}; allowed: {sorted(allowed)}")


def default_config_path(env: str) -> Path:
    """The embedded config file of ``env``."""
    if env not in ("aii", "hct"):
        raise ValueError(f"unknown env {env!r}; known: ['aii', 'hct']")
    return Path(str(resources.files("cg_agent") / "configs" / f"{env}.toml"))


def parse_override(text: str) -> tuple[list[str], Any]:
    """Parse ``section.key=value`` (value as a TOML literal, bare words as strings)."""
    if "=" not in text:
        raise ValueError(f"--set expects key=value, got {text!r}")
    key, raw = text.split("=", 1)
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key.strip().split("."), value


def load_config(
    env: str, path: str | None = None, overrides: list[str] | None = None, **top: Any
) -> TrainConfig:
    """Resolve a run config: file (or the embedded default), then ``--set`` overrides, then ``top`` fields.

    Args:
        env: benchmark name.
        path: a TOML config file, or None for the embedded default of ``env``.
        overrides: ``section.key=value`` strings.
        **top: top-level fields given on the command line (``None`` values are ignored).

    Raises:
        ValueError: unknown keys, bad values, or an unreadable file.
        FileNotFoundError: the config file does not exist.
    """
    file = Path(path) if path is not None else default_config_path(env)
    return TrainConfig.from_dict(resolve_config_data(file, overrides, env=env, **top))


def resolve_config_data(file: Path, overrides: list[str] | None, **top: Any) -> dict[str, Any]:
    """A TOML config file as a dict, with ``--set`` overrides applied, then ``top`` fields (None ignored).

    Raises:
        ValueError: invalid TOML, or an override that descends into a non-section.
        FileNotFoundError: the file does not exist.
    """
    try:
        data = tomllib.loads(file.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"config file {file} is not valid TOML: {exc}") from None
    for key in ("env", "method"):  # what the command line names wins over the file
        if top.get(key) is not None:
            data[key] = top.pop(key)
    for text in overrides or []:
        keys, value = parse_override(text)
        node = data
        for k in keys[:-1]:
            node = node.setdefault(k, {})
            if not isinstance(node, dict):
                raise ValueError(f"--set {text!r}: {k!r} is not a section")
        node[keys[-1]] = value
    data.update({k: v for k, v in top.items() if v is not None})
    return data
