"""``"escort"``: a cluster-action for HCT that encodes task knowledge (an addition of ours, not the paper's).

The paper's controller steers a cargo only through the graph: the workers attached to a full cargo vote on its
direction, each with its cluster's target, so after a cargo fills the controller must designate that cluster
to *that cargo's own* destination, and any later move of one of its workers to another cluster pulls on the
cargo. ``escort`` takes that decision out of the controller's hands:

* a worker that is alive and attached to a cargo (``carrying``) acts ``unit(dest_c - p_c)``: it pushes its
  cargo straight to the cargo's own destination, whatever its cluster's target is;
* every other worker acts as ``lead_pursuit`` (its cluster's target), so the controller still decides which
  workers fill which cargo.

It is the "prior knowledge" example of the Cooperation Graph method's design (a cluster-action is where a
user injects what they know), off by default and reported in its own rows. After a complete allocation
nothing is left to decide: the scripted head-start allocation followed by no-ops only wins with it and
delivers nothing without it (``tests/test_cluster_action_escort.py``). An attached worker's action
before its cargo is full changes nothing (a cargo moves only once full), so pushing from the moment of
attachment is the same as pushing from the moment of filling.

Needs a core with cargos (``carrying``, ``attached_to``, ``cargo_to_dest``): HCT's. The env registry
makes it available on HCT only (``cg_agent.env_specs.HCT.cluster_actions``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cg_agent.cluster_actions import ClusterContext, lead_pursuit
from cg_envs.core.kinematics import unit


def escort(ctx: ClusterContext) -> np.ndarray:
    """Carrying workers push their cargo to its own destination; the others lead-pursue. Returns ``(B, N, D)``.

    Raises:
        ValueError: the core has no cargos (not an HCT core).
    """
    sim: Any = ctx.sim  # an HCT core (checked below); ClusterContext types it as any core
    needed = ("carrying", "attached_to", "cargo_to_dest")
    missing = [name for name in needed if not hasattr(sim, name)]
    if missing:
        raise ValueError(f"cluster_action 'escort' needs a core with cargos (HCT); {type(sim).__name__} lacks "
                         f"{missing}")
    actions = lead_pursuit(ctx)
    carrying = sim.carrying  # (B, N): alive and attached
    if carrying.any():
        rows = np.arange(carrying.shape[0])[:, None]
        heading = unit(sim.cargo_to_dest)  # (B, C, D), once per cargo
        actions = np.where(carrying[..., None], heading[rows, np.maximum(sim.attached_to, 0)], actions)
    return actions
