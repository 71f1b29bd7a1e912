"""``CGEnv``: one Cooperation-Graph controller as a ``gymnasium.Env`` (a batch of one of :mod:`cg_agent.cg_core`).

``step(mu)`` is one graph adjustment; the env then runs until the next decision (Time Step Degeneration)
and returns the env reward summed over those steps. ``info["graph"]`` holds the current graph (plain lists,
for dashboards); ``info["is_success"]`` is set when the episode ends. There is no auto-reset: call
``reset()`` after ``terminated``. Episodes never truncate.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

from cg_agent.cg_core import CGConfig, CGCore, ResolvedCGConfig
from cg_envs import get_entry


class CGEnv(gymnasium.Env):
    """A single CG controller.

    Args:
        config: the CG configuration.
        render_mode: ``None`` or ``"rgb_array"`` (the benchmark's frame).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self, config: CGConfig | ResolvedCGConfig | None = None, render_mode: str | None = None
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.core = CGCore(config if config is not None else CGConfig(), 1)
        self.config = self.core.config
        self.render_mode = render_mode
        self.observation_space = self.core.observation_space
        self.action_space = self.core.action_space
        self._ended = True

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """Start an episode (``seed`` reseeds the env; ``options`` is unused)."""
        super().reset(seed=seed)
        if seed is not None:
            self.core.reset(seed=seed)
        else:
            self.core.reset()
        self._ended = False
        return self._obs(), {"graph": self.core.graph.snapshot(0)}

    def step(self, action: Any) -> tuple[dict, float, bool, bool, dict]:
        """One graph adjustment ``[ac_src, ac_dst, cd_src, cd_dst]``."""
        if self._ended:
            raise RuntimeError("step() called before reset() or after the episode ended; call reset()")
        mu = np.asarray(action)
        if mu.shape != (4,):
            raise ValueError(f"action must have shape (4,) = [ac_src, ac_dst, cd_src, cd_dst], got {mu.shape}")
        reward, ended, success = self.core.step(mu[None])
        info: dict[str, Any] = {"graph": self.core.graph.snapshot(0)}
        if ended[0]:
            info["is_success"] = bool(success[0])
            self._ended = True
        return self._obs(), float(reward[0]), bool(ended[0]), False, info

    def _obs(self) -> dict[str, np.ndarray]:
        return {k: v[0] for k, v in self.core.observe().items()}

    def render(self) -> np.ndarray | None:
        """The benchmark frame of the current state (``rgb_array``), else ``None``."""
        if self.render_mode != "rgb_array":
            return None
        return get_entry(self.config.env).load_renderer()(self.core.sim, 0)
