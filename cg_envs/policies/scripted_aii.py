"""Scripted AII controller: three hunters per invader, head-on interception with a velocity lead.

At the start of each episode hunters are assigned to invaders greedily by distance (the closest free
hunter-invader pair first) until every invader has three; spare hunters (``H > 3I``) join their nearest
invader. Each hunter then steers ``u = unit(unit(p_inv - p_hunter) + lead * unit(v_inv))``. Hunters and
invaders share a terminal speed, so an invader cannot be caught from behind; the lead turns pursuit into a
head-on interception (lead 0.5-0.95 wins >= 99.7%, 1.0 collapses to 2%, pure pursuit 89.5%; see
``results/benchmarks/scripted_controllers.md``).
"""

from __future__ import annotations

import numpy as np

from cg_envs.core.kinematics import unit


def greedy_assignment(dist: np.ndarray, capacity: int) -> np.ndarray:
    """Assign agents to objects greedily by distance, at most ``capacity`` agents per object.

    Args:
        dist: agent-object distances, shape ``(B, N, M)``.
        capacity: seats per object; agents left over once all seats are taken go to their nearest object.

    Returns:
        Object of every agent, shape ``(B, N)`` int64.
    """
    B, N, M = dist.shape
    rows = np.arange(B)
    assigned = np.full((B, N), -1, dtype=np.int64)
    seats = np.full((B, M), capacity, dtype=np.int64)
    d = dist.copy()
    for _ in range(min(N, capacity * M)):  # one seat filled per round in every slot at once (vectorised over B)
        flat = d.reshape(B, N * M).argmin(1)
        agent, obj = np.divmod(flat, M)
        assigned[rows, agent] = obj
        seats[rows, obj] -= 1
        d[rows, agent, :] = np.inf
        full = seats[rows, obj] == 0
        d[rows[full], :, obj[full]] = np.inf
    spare = assigned < 0
    if spare.any():
        assigned = np.where(spare, dist.argmin(2), assigned)
    return assigned


class ScriptedAII:
    """Three hunters per invader with a lead on the invader's velocity.

    Args:
        lead: weight of the invader's velocity direction in the steering sum.
    """

    def __init__(self, lead: float = 0.8) -> None:
        self.lead = lead
        self.assignment: np.ndarray | None = None

    def act(self, sim) -> np.ndarray:
        """Actions of shape ``(B, H, 3)`` for an :class:`~cg_envs.core.aii_sim.AIISim`."""
        fresh = sim.t == 0
        if self.assignment is None or self.assignment.shape[0] != sim.n_envs:
            self.assignment = np.zeros((sim.n_envs, sim.n_agents), dtype=np.int64)
            fresh = np.ones(sim.n_envs, dtype=bool)
        if fresh.any():
            diff = sim.hunter_pos[fresh][:, :, None, :] - sim.invader_pos[fresh][:, None, :, :]
            self.assignment[fresh] = greedy_assignment(np.sqrt((diff**2).sum(-1)), capacity=3)
        rows = np.arange(sim.n_envs)[:, None]
        target_pos = sim.invader_pos[rows, self.assignment]
        target_vel = sim.invader_vel[rows, self.assignment]
        return unit(unit(target_pos - sim.hunter_pos) + self.lead * unit(target_vel))
