"""Gymnasium ids of the single-controller Cooperation-Graph envs, registered on ``import cg_agent``.

| id | env |
|---|---|
| ``cg_agent/AII-CG-v0`` | :class:`cg_agent.cg_env.CGEnv` over AII (``CGConfig(env="aii")``) |
| ``cg_agent/HCT-CG-v0`` | :class:`cg_agent.cg_env.CGEnv` over HCT (``CGConfig(env="hct")``) |

The ids are the ``gym_id`` of each benchmark's ``CGEnvSpec`` (``cg_agent.env_specs``); a benchmark registered
later gets its id from ``register_envs()``.

Keyword arguments of ``gymnasium.make`` are the fields of :class:`cg_agent.cg_core.CGConfig` (besides
``env``) plus ``render_mode``; unknown ones raise ``ValueError``::

    import gymnasium
    import cg_agent  # registers the ids (or name the module in the id: "cg_agent:cg_agent/AII-CG-v0")

    env = gymnasium.make("cg_agent/HCT-CG-v0", n_clusters=6, t_deg=15, env_kwargs={"n_workers": 20})

Gymnasium 1.x loads no plugins by itself (its ``gymnasium.envs`` entry-point group went with 0.x), so the
ids exist once ``cg_agent`` is imported; ``gymnasium.make("cg_agent:cg_agent/AII-CG-v0")`` imports it.
``max_episode_steps`` is not set: every CG episode ends by the benchmark's own rules (``terminated``).
Importing this module does not import torch.
"""

from __future__ import annotations

from typing import Any

import gymnasium


def env_ids() -> dict[str, str]:
    """Benchmark name -> Gymnasium id of its single-controller env, for every env CG-MARL supports."""
    from cg_agent.env_specs import cg_env_names, cg_spec

    return {env: cg_spec(env).gym_id for env in cg_env_names()}


def make_cg_env(env: str, render_mode: str | None = None, **cg_fields: Any):
    """The entry point of the ids: a :class:`cg_agent.cg_env.CGEnv` over ``env`` built from ``cg_fields``.

    Args:
        env: benchmark name (fixed by the id).
        render_mode: ``None`` or ``"rgb_array"``.
        **cg_fields: fields of :class:`cg_agent.cg_core.CGConfig` (``n_clusters``, ``t_deg``, ``env_kwargs``, ...).

    Raises:
        ValueError: an unknown field or a bad value (the config's message).
    """
    from cg_agent.cg_core import CGConfig
    from cg_agent.cg_env import CGEnv

    return CGEnv(CGConfig.from_dict({"env": env, **cg_fields}), render_mode=render_mode)


def register_envs() -> None:
    """Register every id of ``env_ids()`` with Gymnasium (ids already registered are left as they are)."""
    for env, env_id in env_ids().items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="cg_agent.registration:make_cg_env", kwargs={"env": env})
