"""Cluster-actions: how a cluster's members act on the target their cluster is designated to.

A cluster-action is any function ``f(ctx: ClusterContext) -> actions`` of shape ``(B, N, D)``: it sees every
member's state, the state of its cluster's target, the graph and the batched core (for anything else), so
users can inject prior knowledge by registering their own with :func:`register_cluster_action`.

Shipped:

* ``"lead_pursuit"`` (default; the configs use ``lead = 0.8``):
  ``u = unit(unit(p_target - p_agent) + lead * unit(v_target))``, zero-safe. Against a moving invader the
  lead turns a tail chase (hopeless: equal terminal speeds) into a head-on interception; against a static
  target it is plain pursuit.
* ``"arrive_together"`` (the worked example of prior knowledge, after the paper's "arrive simultaneously by
  speed control"): the lead-pursuit direction, but each member's thrust is scaled by its distance to the
  target over the largest such distance in its cluster, so the farthest member goes full speed and the
  others wait for it, and the cluster reaches its target as a group (three hunters arriving together hold
  an invader at once instead of one by one).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from cg_envs.core.kinematics import unit


@dataclass
class ClusterContext:
    """Everything a cluster-action may read, for the ``B`` slots it acts in."""

    agent_pos: np.ndarray
    """Agent positions, ``(B, N, D)``."""
    agent_vel: np.ndarray
    """Agent velocities, ``(B, N, D)``."""
    target_pos: np.ndarray
    """Position of each agent's target (its cluster's designation), ``(B, N, D)``."""
    target_vel: np.ndarray
    """Velocity of each agent's target, ``(B, N, D)``."""
    target_heading: np.ndarray
    """Unit velocity of each agent's target (zero for a resting target), ``(B, N, D)``; computed once per
    target, not once per agent."""
    cluster_of: np.ndarray
    """Cluster of each agent, ``(B, N)`` int."""
    target_of_agent: np.ndarray
    """Target index of each agent, ``(B, N)`` int."""
    n_clusters: int
    """Number of clusters K."""
    lead: float
    """Lead factor on the target's velocity."""
    sim: object
    """The batched core (or the subset of it being stepped)."""


ClusterAction = Callable[[ClusterContext], np.ndarray]


def lead_pursuit(ctx: ClusterContext) -> np.ndarray:
    """Default primitive: head for the target with a lead on its velocity. Returns ``(B, N, D)``."""
    return unit(unit(ctx.target_pos - ctx.agent_pos) + ctx.lead * ctx.target_heading)


def arrive_together(ctx: ClusterContext) -> np.ndarray:
    """Lead pursuit whose thrust is scaled so a cluster's members reach its target together. ``(B, N, D)``."""
    direction = lead_pursuit(ctx)
    dist = np.sqrt(((ctx.target_pos - ctx.agent_pos) ** 2).sum(-1))  # (B, N)
    member = ctx.cluster_of[..., None] == np.arange(ctx.n_clusters)  # (B, N, K)
    farthest = np.where(member, dist[..., None], 0.0).max(1)  # (B, K)
    mine = np.take_along_axis(farthest, ctx.cluster_of, axis=1)  # (B, N)
    scale = np.where(mine > 1e-9, dist / np.maximum(mine, 1e-9), 1.0)
    return direction * scale[..., None]


CLUSTER_ACTIONS: dict[str, ClusterAction] = {"lead_pursuit": lead_pursuit, "arrive_together": arrive_together}


def register_cluster_action(name: str, fn: ClusterAction) -> None:
    """Add a cluster-action under ``name`` (then use it with ``CGConfig(cluster_action=name)``)."""
    if not callable(fn):
        raise ValueError(f"cluster-action {name!r} must be callable, got {type(fn).__name__}")
    if name in CLUSTER_ACTIONS:
        raise ValueError(f"a cluster-action named {name!r} is already registered")
    CLUSTER_ACTIONS[name] = fn


def get_cluster_action(name: str) -> ClusterAction:
    """Look up a registered cluster-action, with an error listing the known names."""
    if name not in CLUSTER_ACTIONS:
        raise ValueError(f"unknown cluster_action {name!r}; known: {sorted(CLUSTER_ACTIONS)}")
    return CLUSTER_ACTIONS[name]
