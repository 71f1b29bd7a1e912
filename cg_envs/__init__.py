"""cg_envs: the AII and HCT sparse-reward cooperative benchmarks (PettingZoo envs over batched numpy cores).

``REGISTRY`` maps the short names used by the CLI, tests and docs to the versioned env module and the
batched core of each benchmark; ``get_entry`` imports them on first use. Importing this package never
imports torch.

Example:
    >>> from cg_envs import aii_v0
    >>> env = aii_v0.parallel_env()
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from types import ModuleType


@dataclass(frozen=True)
class EnvEntry:
    """One benchmark in the registry."""

    module: str
    """The versioned PettingZoo module (``parallel_env``, ``env``, ``raw_env``)."""
    sim: str
    """``"module:Class"`` of the batched core."""
    config: str
    """``"module:Class"`` of the core's config dataclass."""
    renderer: str
    """``"module:function"`` drawing slot ``b`` of a core: ``f(sim, b) -> (H, W, 3) uint8``."""

    def load_module(self) -> ModuleType:
        """Import the versioned env module."""
        return importlib.import_module(self.module)

    def load_sim_cls(self) -> type:
        """Import the batched core class."""
        return _load(self.sim)

    def load_config_cls(self) -> type:
        """Import the config dataclass."""
        return _load(self.config)

    def load_renderer(self):
        """Import the scene renderer ``f(sim, b) -> frame``."""
        return _load(self.renderer)


def _load(spec: str):
    mod, name = spec.split(":")
    return getattr(importlib.import_module(mod), name)


REGISTRY: dict[str, EnvEntry] = {
    "aii": EnvEntry("cg_envs.aii_v0", "cg_envs.core.aii_sim:AIISim", "cg_envs.core.aii_sim:AIIConfig",
                    "cg_envs.render.aii_render:render_aii"),
    "hct": EnvEntry("cg_envs.hct_v0", "cg_envs.core.hct_sim:HCTSim", "cg_envs.core.hct_sim:HCTConfig",
                    "cg_envs.render.hct_render:render_hct"),
}


def get_entry(name: str) -> EnvEntry:
    """Registry lookup with an error that lists the known names."""
    if name not in REGISTRY:
        raise ValueError(f"unknown env {name!r}; known: {sorted(REGISTRY)}")
    return REGISTRY[name]


__all__ = ["REGISTRY", "EnvEntry", "get_entry"]
