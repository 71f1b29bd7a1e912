"""One iteration's learning: one SB3 ``learn`` call of one rollout and one update, and the counters it advances.

Each ``learn`` call collects exactly ``num_envs x n_steps`` samples and makes one update (SB3 keeps its own
counters across calls: ``reset_num_timesteps=False``). A stop signal during the rollout makes SB3 return
without updating; one during the update makes ``DualClipPPO.train`` put the model back to before it
(``stop_requested``). Either way the rollout is discarded and the loop counters stay at the last update.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the real imports would be circular (Job) or pull in SB3 (EpisodeCounter)
    from cg_agent.loop import Job
    from cg_agent.loop_episodes import EpisodeCounter


@dataclass(frozen=True)
class UpdateTook:
    """What one update took and brought.

    Attributes:
        started: ``time.perf_counter()`` when the update began (evaluation and logging time is counted from it).
        seconds: seconds of the rollout and the update (what ``wall_seconds`` and the budget count).
        samples: samples collected (``Job.samples_per_update``).
        env_steps: env steps taken by the training envs.
        episodes: episodes that finished during the rollout.
        successes: those of them that succeeded.
    """

    started: float
    seconds: float
    samples: int
    env_steps: int
    episodes: int
    successes: int


def set_learning_rate(model, learning_rate: float) -> None:
    """Make ``learning_rate`` the step size of ``model``'s next update (SB3 reads ``lr_schedule`` in ``train``).

    Args:
        model: an SB3 algorithm.
        learning_rate: the step size (> 0).
    """
    from stable_baselines3.common.utils import ConstantSchedule  # SB3: loaded only when training

    model.learning_rate = learning_rate
    model.lr_schedule = ConstantSchedule(learning_rate)


def learn_one_update(job: Job, counter: EpisodeCounter, state: dict, learning_rate: float,
                     ent_coef: float | None = None) -> UpdateTook | None:
    """Collect one rollout, make one update and advance the loop counters ``state`` by it.

    Args:
        job: the method's model and hooks.
        counter: the episode counter passed to ``learn`` as its callback (at ``state``'s counts).
        state: the loop counters (``update``, ``episodes``, ``successes``, ``decisions``, ``env_steps``,
            ``wall_seconds``), changed in place.
        learning_rate: the update's step size (``PPOConfig.learning_rate_at`` the episodes so far).
        ent_coef: the update's entropy coefficient (``PPOConfig.ent_coef_at``); None leaves the model's.

    Returns:
        What the update took, or None when a stop signal abandoned the rollout or the update (``state`` is
        unchanged and the counter is rewound to it).
    """
    set_learning_rate(job.model, learning_rate)
    if ent_coef is not None:
        job.model.ent_coef = ent_coef  # read by the loss in DualClipPPO.train (and SB3's PPO.train)
    start = time.perf_counter()
    episodes_before, successes_before = counter.episodes, counter.successes
    steps_before = job.env_steps()
    job.model.learn(total_timesteps=job.samples_per_update, reset_num_timesteps=False, callback=counter,
                    progress_bar=False, log_interval=None)
    if counter.aborted or getattr(job.model, "update_abandoned", False):
        counter.rewind(state)
        return None
    took = UpdateTook(started=start, seconds=time.perf_counter() - start, samples=job.samples_per_update,
                      env_steps=job.env_steps() - steps_before, episodes=counter.episodes - episodes_before,
                      successes=counter.successes - successes_before)
    state["update"] += 1
    state.update(episodes=counter.episodes, successes=counter.successes, decisions=counter.decisions)
    state["env_steps"] += took.env_steps
    state["wall_seconds"] += took.seconds
    return took
