"""When the training loop stops, evaluates and checkpoints, counted in updates.

The loop asks between updates only, so a run stops at an update boundary and usually ends a few episodes (or
seconds) past its budget: a finished run holds whole updates only. Evaluations and checkpoints come every
``n`` updates and after the last update of the budget, so a finished run always ends with both.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Budget:
    """An episode budget, a wall-clock budget, or both (whichever is reached first stops the run).

    Attributes:
        episodes: finished training episodes to reach (total over resumes), or None.
        minutes: minutes of ``wall_seconds`` to reach (total over resumes), or None. ``wall_seconds`` counts
            rollouts and updates only, not evaluations or logging.
    """

    episodes: int | None
    minutes: float | None

    @classmethod
    def of(cls, cfg) -> Budget:
        """The budget of a run config (fields ``episodes`` and ``minutes``)."""
        return cls(cfg.episodes, cfg.minutes)

    def spent(self, state: dict) -> bool:
        """Whether the loop counters ``state`` (``episodes``, ``wall_seconds``) have reached the budget."""
        if self.episodes is not None and state["episodes"] >= self.episodes:
            return True
        return self.minutes is not None and state["wall_seconds"] >= 60.0 * self.minutes


@dataclass(frozen=True)
class Every:
    """Something done every ``n`` updates and after the last one (an evaluation, a checkpoint).

    Attributes:
        n: the period in updates (>= 1).
    """

    n: int

    def due(self, update: int, last: bool) -> bool:
        """Whether it is due after update ``update`` (``last``: the budget is spent, the run ends with it)."""
        return update % self.n == 0 or last
