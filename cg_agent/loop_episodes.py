"""Counting episodes, successes and decisions during a rollout, and abandoning the rollout on a stop signal.

``EpisodeCounter`` is the SB3 callback the loop passes to every ``learn`` call. It imports SB3, so the loop
imports this module only when it runs (``cg_agent.loop`` stays importable without the ``agent`` extra).
"""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from cg_agent.loop_signals import StopSignals


class EpisodeCounter(BaseCallback):
    """Counts finished episodes, their successes and the decisions taken, from the VecEnv step results.

    ``_on_step`` returns False once ``stop`` has a signal, which makes SB3 abandon the rollout in progress
    without updating the model; ``aborted`` records that, and ``rewind`` puts the counts back to the last
    finished update.

    Args:
        stride: VecEnv slots that share one episode (an episode ends in all of them, so one slot in
            ``stride`` is counted).
        stop: the signal handler whose request abandons the rollout.
        state: the loop counters to start from (``episodes``, ``successes``, ``decisions``).

    Attributes:
        episodes: finished episodes so far (over the whole run, resumes included).
        successes: those of them that ended with ``info["is_success"]``.
        decisions: VecEnv slot steps so far (every slot of every step).
        aborted: a stop signal cut the last rollout short.
    """

    def __init__(self, stride: int, stop: StopSignals, state: dict) -> None:
        super().__init__()
        self.stride, self.stop = stride, stop
        self.aborted = False
        self.rewind(state)

    def stop_requested(self) -> bool:
        """Whether a stop signal has arrived (``DualClipPPO.train`` then abandons the update in progress)."""
        return self.stop.signum is not None

    def rewind(self, state: dict) -> None:
        """Put the counts back to ``state``'s (the last finished update: a partial rollout is discarded)."""
        self.episodes, self.successes, self.decisions = state["episodes"], state["successes"], state["decisions"]

    def _on_step(self) -> bool:
        dones = self.locals["dones"][::self.stride]  # one slot per episode
        if dones.any():
            infos = self.locals["infos"]
            idx = np.flatnonzero(dones) * self.stride
            self.episodes += idx.size
            self.successes += sum(bool(infos[i].get("is_success")) for i in idx)
        self.decisions += self.locals["dones"].size
        if self.stop.signum is not None:
            self.aborted = True
            return False
        return True
