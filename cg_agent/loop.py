"""The training loop every learning method shares: budgets, progress rows, evaluation, checkpoints and resume.

CG-MARL (``cg_agent.train``) and the raw-action PPO baselines (``baselines.train``) differ only in the model,
the training VecEnv and how they evaluate; each hands this loop a ``Job`` and gets the same run directory
(``cg_agent.run_dir``), metric names, evaluation schedule, progress bar and resume semantics.

Each iteration calls SB3's ``learn`` for exactly one rollout of ``num_envs x n_steps`` samples and one update,
records one ``progress.csv`` row, evaluates every ``eval_every`` updates (deterministic policy, fixed
evaluation seeds) and checkpoints. Each update's step size is ``cfg.ppo.learning_rate_at`` the episodes
and evaluations before it (both kept in the checkpoint), so a decay continues across a resume. It stops at an
update boundary once the episode or wall-clock budget is reached, so a finished run holds whole updates only.

A method's ``train`` goes through three steps, so that a bad start leaves nothing behind:
``prepare_run`` resolves and validates the whole config (and, on resume, checks the checkpoint exists); the
method builds its env and model; ``claim_run`` then creates the run directory and holds its lock
(``cg_agent.run_lock``) while the loop runs. A second process on the same directory is refused.

Resume: the caller loads the latest checkpoint into a model built from the saved config (weights only,
``cg_agent.checkpoint``) and restores its RNG states; the loop restores its counters (updates, episodes, env
steps, wall time, evaluation history) and drops rows that the killed run logged after that checkpoint, so no
update is counted twice or lost. Episodes in flight at checkpoint time are discarded: the envs start fresh
episodes from their restored generators.

Interrupts: SIGINT or SIGTERM abandons the rollout in progress, or the update in progress once its current
minibatch step is done (``DualClipPPO.train`` puts the weights and optimiser back to before it), writes the
latest checkpoint and ``summary.json`` (with ``"interrupted"``) and raises ``TrainingInterrupted``; the CLI
prints how to resume and exits 130 / 143. A second signal stops at once, without writing.

The pieces (every public name is importable from here too):

| module | owns |
|---|---|
| ``cg_agent.loop`` | ``Job`` (what a method hands over) and ``run_loop``, which calls the pieces below in order |
| ``cg_agent.loop_start`` | ``prepare_run``, ``claim_run``, ``fresh_state``: validating, creating and locking a run |
| ``cg_agent.loop_resume`` | ``resume_model``, ``load_checkpoint``, ``rng_snapshot``: checkpoints into models |
| ``cg_agent.loop_signals`` | ``StopSignals``, ``TrainingInterrupted``: SIGINT/SIGTERM as a stop request |
| ``cg_agent.loop_schedule`` | ``Budget`` (when to stop), ``Every`` (when to evaluate and checkpoint) |
| ``cg_agent.loop_episodes`` | ``EpisodeCounter``: the SB3 callback counting episodes, abandoning a rollout on a stop |
| ``cg_agent.loop_update`` | ``learn_one_update``: one ``learn`` call and the counters it advances |
| ``cg_agent.loop_records`` | ``progress_row``, ``RunRecords``: ``progress.csv``, ``eval.csv``, TensorBoard |
| ``cg_agent.loop_eval`` | ``evaluate_update``: an evaluation, the evaluation history, the best-checkpoint rule |
| ``cg_agent.loop_progress`` | ``ProgressBar``: the tqdm bar and its postfix |
| ``cg_agent.loop_summary`` | ``run_summary``, ``write_summary``, ``plot_eval_curve``: what a run leaves at its end |
| ``cg_agent.loop_machine`` | ``note_machine``: the machine of each start or resume (``summary.json``'s ``machines``) |
"""

from __future__ import annotations

import signal
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cg_agent.loop_eval import evaluate_update
from cg_agent.loop_machine import note_machine
from cg_agent.loop_progress import ProgressBar
from cg_agent.loop_records import RunRecords, progress_row
from cg_agent.loop_resume import load_checkpoint, load_model, resume_model, rng_snapshot
from cg_agent.loop_schedule import Budget, Every
from cg_agent.loop_signals import StopSignals, TrainingInterrupted
from cg_agent.loop_start import claim_run, fresh_state, load_state_or_none, prepare_run
from cg_agent.loop_summary import plot_eval_curve, run_summary, write_summary
from cg_agent.loop_update import learn_one_update
from cg_agent.run_dir import save_checkpoint

__all__ = [
    "Job", "StopSignals", "TrainingInterrupted", "claim_run", "fresh_state", "load_checkpoint", "load_model",
    "load_state_or_none", "prepare_run", "resume_model", "rng_snapshot", "run_loop", "run_summary",
]


@dataclass
class Job:
    """What a method gives the shared loop.

    ``model`` is an SB3 on-policy algorithm whose env is (a ``VecMonitor`` over) the training VecEnv.
    """

    method: str
    """Method name written to ``summary.json`` (the ``compare`` group key), e.g. ``"cg_marl"``, ``"ippo"``."""
    model: Any
    """The SB3 algorithm (``DualClipPPO``)."""
    samples_per_update: int
    """``num_envs * n_steps``: what one ``learn`` call collects."""
    env_steps: Callable[[], int]
    """Cumulative env steps taken by the training envs (each env step counts once, whatever its N agents)."""
    evaluate: Callable[[], dict[str, float]]
    """Deterministic evaluation: ``eval/success_rate``, ``eval/return``, ``eval/ep_length``."""
    snapshot: Callable[[], dict[str, Any]]
    """Extra checkpoint state (RNG states, graph init), JSON-ready."""
    slots_per_episode: int = 1
    """VecEnv slots that share one episode (N for one-slot-per-agent envs): an episode ends in all of them."""
    extra_row: Callable[[], dict[str, Any]] = field(default=dict)
    """Extra ``progress.csv`` fields of the update just made (e.g. the no-op share of CG decisions)."""

    def checkpoint(self, run: Path, name: str, state: dict) -> None:
        """Write checkpoint ``name`` ("latest" or "best") of the model, with the loop counters and ``snapshot``."""
        save_checkpoint(run, name, self.model, {**state, **self.snapshot()})


def run_loop(cfg, run: Path, job: Job, state: dict, resume: bool, progress: bool = True,
             stop: StopSignals | None = None) -> dict:
    """Train until the budget of ``cfg`` is spent; write ``summary.json`` and the evaluation curve.

    Args:
        cfg: the run config (fields ``env``, ``seed``, ``episodes``, ``minutes``, ``eval_every``,
            ``eval_episodes``, ``checkpoint_every``).
        run: the run directory (already claimed by ``claim_run``).
        job: the method's model and hooks.
        state: the loop counters (``fresh_state`` or a checkpoint's, already restored into the job).
        resume: whether ``state`` comes from a checkpoint (rows logged after it are dropped).
        progress: show a tqdm progress bar.
        stop: the caller's signal handler (one is installed for the loop when None).

    Returns:
        The run's summary.

    Raises:
        TrainingInterrupted: SIGINT or SIGTERM arrived; the checkpoint and summary of the last finished
            update are written first.
    """
    if stop is None:
        with StopSignals(run) as own:
            return run_loop(cfg, run, job, state, resume, progress, own)
    from cg_agent.loop_episodes import EpisodeCounter  # SB3: loaded only when training

    note_machine(state)
    records = RunRecords(run, job.model, keep_through_update=state["update"] if resume else None)
    counter = EpisodeCounter(job.slots_per_episode, stop, state)
    job.model.stop_requested = counter.stop_requested  # DualClipPPO.train asks it before each gradient step
    budget, evaluations, checkpoints = Budget.of(cfg), Every(cfg.eval_every), Every(cfg.checkpoint_every)
    stop.update = state["update"]
    bar = ProgressBar(cfg, f"{job.method} {cfg.env}", state) if progress else None
    try:
        while not budget.spent(state) and stop.signum is None:
            took = learn_one_update(job, counter, state,
                                    cfg.ppo.learning_rate_at(state["episodes"], state["eval_history"]),
                                    cfg.ppo.ent_coef_at(state["episodes"], state["eval_history"]))
            if took is None:  # a stop signal abandoned the rollout or the update: nothing of it is kept
                break
            row = progress_row(state, took, job.model, job.extra_row())
            last = budget.spent(state)
            # a stop request skips the evaluation (it can take longer than the update) but keeps the update
            if evaluations.due(state["update"], last) and stop.signum is None:
                result, best = evaluate_update(job.evaluate, state)
                row.update(result)
                records.evaluation(row)
                if best:
                    job.checkpoint(run, "best", state)
            records.tensorboard(row, state["episodes"])
            records.progress_update(row, state, took)
            if checkpoints.due(state["update"], last) and stop.signum is None:
                job.checkpoint(run, "latest", state)
            stop.update = state["update"]
            if bar is not None:
                bar.update(state, row["time/fps"])
        if stop.signum is not None:
            # the last finished update (or, if none finished since, the unchanged model) is the resume point
            job.checkpoint(run, "latest", state)
            write_summary(run, cfg, job.method, state, interrupted=signal.Signals(stop.signum).name)
            raise TrainingInterrupted(stop.signum, run, state["update"])
    finally:
        job.model.stop_requested = None  # the model outlives the loop; its signals do not
        if bar is not None:
            bar.close()
    summary = write_summary(run, cfg, job.method, state)
    plot_eval_curve(run, state)
    return summary
