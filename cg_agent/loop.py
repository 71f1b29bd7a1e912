"""The training loop every learning method shares: budgets, progress rows, evaluation, checkpoints and resume.

CG-MARL (``cg_agent.train``) and the raw-action PPO baselines (``baselines.train``) differ only in the model,
the training VecEnv and how they evaluate; each hands this loop a ``Job`` and gets the same run directory
(``cg_agent.run_dir``), metric names, evaluation schedule, progress bar and resume semantics.

Each iteration calls SB3's ``learn`` for exactly one rollout of ``num_envs x n_steps`` samples and one update,
records one ``progress.csv`` row, evaluates every ``eval_every`` updates (deterministic policy, fixed
evaluation seeds) and checkpoints. It stops at an update boundary once the episode or wall-clock budget is
reached, so a finished run holds whole updates only.

A method's ``train`` goes through three steps, so that a bad start leaves nothing behind:
``prepare_run`` resolves and validates the whole config (and, on resume, checks the checkpoint exists); the
method builds its env and model; ``claim_run`` then creates the run directory and holds its lock
(``cg_agent.run_lock``) while the loop runs. A second process on the same directory is refused.

Resume: the caller loads the latest checkpoint into a model built from the saved config (weights only,
``cg_agent.checkpoint``) and restores its RNG states; the loop restores its counters (updates, episodes, env
steps, wall time, evaluation history) and drops rows that the killed run logged after that checkpoint, so no
update is counted twice or lost. Episodes in flight at checkpoint time are discarded: the envs start fresh
episodes from their restored generators.

Interrupts: SIGINT or SIGTERM abandons the rollout in progress (or lets the gradient step in progress
finish), writes the latest checkpoint and ``summary.json`` (with ``"interrupted"``) and raises
``TrainingInterrupted``; the CLI prints how to resume and exits 130 / 143. A second signal stops at once,
without writing.
"""

from __future__ import annotations

import shutil
import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cg_agent.run_dir import (
    EVAL_COLUMNS,
    PROGRESS_COLUMNS,
    CSVLog,
    RunDirError,
    check_fresh,
    load_state,
    make_run_dir,
    read_config,
    save_checkpoint,
    write_json_atomic,
)
from cg_agent.run_lock import LOCK_NAME, RunLock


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


def fresh_state(env: str) -> dict[str, Any]:
    """The loop's counters at the start of a run."""
    return {
        "env": env, "update": 0, "episodes": 0, "successes": 0, "decisions": 0, "env_steps": 0,
        "wall_seconds": 0.0, "best_success": -1.0, "eval_history": [],
    }


def prepare_run(run: Path, cfg, resume: bool, from_dict: Callable[[dict], Any], episodes: int | None,
                minutes: float | None, env: str | None, method: str | None = None) -> Any:
    """Resolve and check the config of a fresh or resumed run; nothing is created or locked yet.

    Args:
        run: the run directory.
        cfg: the config of a new run (None when resuming: the saved one is used).
        resume: continue from the latest checkpoint.
        from_dict: builds the config class from ``config.json`` (validating every field).
        episodes: when resuming, a new episode budget (total); None keeps the saved one.
        minutes: when resuming, a new wall-clock budget (total); None keeps the saved one.
        env: when resuming, the env the caller expects (a mismatch is an error).
        method: when resuming, the method the caller expects (a mismatch is an error; a config without a
            ``method`` field is a CG-MARL run).

    Returns:
        The run's config, with the new budgets of a resume applied.

    Raises:
        RunDirError: a fresh run over an existing one or where no directory can be made, a missing/corrupted
            run, or another env's or method's run.
        ValueError: no config for a new run, a bad value, or no budget.
    """
    if resume:
        data = read_config(run)
        saved_method = data.get("method", "cg_marl")  # checked first: another method's config has other keys
        if method is not None and method != saved_method:
            raise RunDirError(f"{run} is a {saved_method} run, not {method}")
        try:
            saved = from_dict(data)
        except ValueError as exc:
            raise RunDirError(f"{run / 'config.json'} is not a valid config: {exc}") from None
        expected = env if env is not None else saved.env
        if expected != saved.env:
            raise RunDirError(f"{run} is a run on {saved.env!r}, not {expected!r}")
        cfg = saved
        # a budget left out keeps the saved one
        if episodes is not None:
            cfg.episodes = episodes
        if minutes is not None:
            cfg.minutes = minutes
        cfg.__post_init__()
        load_state(run, "latest")  # fail now, before anything is built, if there is nothing to resume
    else:
        if cfg is None:
            raise ValueError("a config is needed for a new run")
        check_fresh(run)
    if cfg.episodes is None and cfg.minutes is None:
        raise ValueError("give a budget: --episodes N or --minutes M")
    return cfg


@contextmanager
def claim_run(run: Path, cfg, resume: bool,
              restore: Callable[[Path, dict], None] | None = None) -> Iterator[dict]:
    """Create (fresh) and lock the run directory for the life of the block; write ``config.json``.

    Call it once the config is validated and the env and model are built, so a start that fails leaves
    no directory behind. A fresh run that fails before its first checkpoint is removed again, so a retry
    is not refused.

    Args:
        run: the run directory.
        cfg: the resolved config (``prepare_run``).
        resume: continue from the latest checkpoint.
        restore: on resume, ``restore(model_path, state)`` loads the latest checkpoint into the caller's model;
            it runs under the lock and before ``config.json`` is rewritten, so a checkpoint that does not load
            changes nothing.

    Yields:
        The loop state: the latest checkpoint's, or ``fresh_state``.

    Raises:
        RunLockedError: another process trains in ``run`` (the message names its pid).
        RunDirError: the directory cannot be made, became non-empty, or its checkpoint is unusable.
    """
    created = not run.exists()
    if not resume:
        check_fresh(run)
        make_run_dir(run)
    try:
        lock = RunLock(run)
    except OSError as exc:
        raise RunDirError(f"cannot lock {run}: {exc.strerror or exc}") from None
    try:
        if resume:
            model_path, state = load_state(run, "latest")
            if state.get("env") != cfg.env:
                raise RunDirError(f"checkpoint in {run} is from env {state.get('env')!r}, config says {cfg.env!r}")
            if restore is not None:
                restore(model_path, state)
        else:
            check_fresh(run)  # again, under the lock: another start may have won the race
            state = fresh_state(cfg.env)
        write_json_atomic(run / "config.json", cfg.to_dict())
    except BaseException:
        lock.release()
        raise
    try:
        yield state
    except BaseException as exc:
        if not resume and not isinstance(exc, TrainingInterrupted) and load_state_or_none(run) is None:
            _remove_failed_start(run, created)
        raise
    finally:
        lock.release()


def load_state_or_none(run: Path) -> dict | None:
    """The latest checkpoint's state of ``run``, or None when it has no usable one."""
    try:
        return load_state(run, "latest")[1]
    except RunDirError:
        return None


def _remove_failed_start(run: Path, created: bool) -> None:
    """Remove what a fresh run wrote before failing (it was empty or absent: ``check_fresh``)."""
    if created:
        shutil.rmtree(run, ignore_errors=True)
        return
    for path in run.iterdir():
        if path.name != LOCK_NAME:
            if path.is_dir():
                shutil.rmtree(path, ignore_errors=True)
            else:
                path.unlink(missing_ok=True)


def rng_snapshot(sim) -> dict[str, Any]:
    """The RNG states a checkpoint needs: every env slot's generator and torch's."""
    import torch

    return {"env_rng": [rng.bit_generator.state for rng in sim.rngs], "torch_rng": torch.get_rng_state().tolist()}


def resume_model(model, model_path: Path, sim, state: dict) -> Any:
    """Load a checkpoint into ``model`` (built from the run's config) and put back the RNG states.

    Nothing is unpickled: the weights are read weights-only and SB3's counters come from ``state``
    (``cg_agent.checkpoint``).

    Args:
        model: a fresh model of the run's config, on the training VecEnv.
        model_path: the checkpoint's ``model.zip``.
        sim: the batched core under the model's env, whose per-slot generators are restored.
        state: the checkpoint's state (``env_rng``, ``torch_rng``, ``sb3``).

    Returns:
        The model, with no last observation: the next ``learn`` starts fresh episodes from the restored
        generators (episodes in flight at checkpoint time are discarded).

    Raises:
        RunDirError: unusable weights or RNG states.
    """
    import torch

    load_model(model, model_path, state)
    try:
        rngs = [np.random.Generator(np.random.PCG64()) for _ in range(sim.n_envs)]
        for rng, s in zip(rngs, state["env_rng"], strict=True):
            rng.bit_generator.state = s
        torch_rng = torch.tensor(state["torch_rng"], dtype=torch.uint8)
        torch.set_rng_state(torch_rng)
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        raise RunDirError(f"checkpoint {model_path.parent} has unusable RNG states: {exc}") from None
    sim.rngs = rngs
    model._last_obs = None
    return model


def load_model(model, model_path: Path, state: dict) -> None:
    """Put a checkpoint's weights (weights-only) and SB3 counters into a model built from the run's config.

    Raises:
        RunDirError: unusable weights (not weights-only, corrupted, or another config's shapes).
    """
    from cg_agent.checkpoint import CheckpointError, load_weights

    try:
        load_weights(model, model_path, state.get("sb3"))
    except CheckpointError as exc:
        raise RunDirError(str(exc)) from None
    if "sb3" not in state:  # a checkpoint from before SB3's counters were saved in state.json
        model.num_timesteps = int(state.get("decisions", 0))
        model._n_updates = int(state.get("update", 0)) * model.n_epochs


class TrainingInterrupted(Exception):  # noqa: N818 - it is a stop, not an error
    """Training stopped on SIGINT/SIGTERM (a checkpoint and ``summary.json`` are written unless abandoned).

    Attributes:
        signum: the signal (``signal.SIGINT`` or ``signal.SIGTERM``).
        started: False when the signal came before the run directory was claimed (nothing written).
        run: the run directory.
        update: the last finished update (the one the latest checkpoint holds when not ``abandoned``).
        abandoned: a second signal cut the stop short: nothing new was written; the run resumes from its
            last checkpoint.
    """

    def __init__(self, signum: int, run: Path, update: int, abandoned: bool = False, started: bool = True) -> None:
        self.signum, self.run, self.update, self.abandoned, self.started = signum, run, update, abandoned, started
        name = signal.Signals(signum).name
        if not started:
            what = "before training started, nothing written"
        elif abandoned:
            what = "a second time: stopped without writing, the last checkpoint is kept"
        else:
            what = f"checkpoint and summary.json written at update {update}"
        super().__init__(f"interrupted by {name} {what}")

    @property
    def exit_status(self) -> int:
        """The shell's status for a process stopped by this signal: 130 (SIGINT), 143 (SIGTERM)."""
        return 128 + self.signum


class StopSignals:
    """Turn SIGINT and SIGTERM into a stop request that the loop honours at a safe point.

    The first signal sets ``signum``; the loop abandons the rollout in progress (or finishes the gradient
    update in progress), writes a checkpoint and the summary, and raises ``TrainingInterrupted``. A second
    signal raises ``TrainingInterrupted(abandoned=True)`` at once, for a user who will not wait. Handlers are
    installed only in the main thread (Python allows no other) and restored on exit.
    """

    def __init__(self, run: Path) -> None:
        self.run = run
        self.signum: int | None = None
        self.update = 0
        self._old: dict[int, Any] = {}

    def _handle(self, signum: int, frame) -> None:
        if self.signum is not None:
            raise TrainingInterrupted(signum, self.run, self.update, abandoned=True)
        self.signum = signum

    def check_before_start(self) -> None:
        """Raise ``TrainingInterrupted`` if a signal came while the run was being set up (nothing written yet)."""
        if self.signum is not None:
            raise TrainingInterrupted(self.signum, self.run, self.update, started=False)

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._old[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._old.items():
            signal.signal(sig, handler)
        self._old.clear()


class _EpisodeCounter:
    """Counts finished episodes and successes from the VecEnv step results (an SB3 callback).

    The callback returns False once ``stop`` has a signal, which makes SB3 abandon the rollout in progress
    without updating the model; ``aborted`` records that.
    """

    def __init__(self, stride: int, stop: StopSignals) -> None:
        from stable_baselines3.common.callbacks import BaseCallback

        counter = self

        class _CB(BaseCallback):
            def _on_step(self) -> bool:
                dones = self.locals["dones"][::stride]  # one slot per episode
                if dones.any():
                    infos = self.locals["infos"]
                    idx = np.flatnonzero(dones) * stride
                    counter.episodes += idx.size
                    counter.successes += sum(bool(infos[i].get("is_success")) for i in idx)
                counter.decisions += self.locals["dones"].size
                if stop.signum is not None:
                    counter.aborted = True
                    return False
                return True

        self.callback = _CB()
        self.episodes = self.successes = self.decisions = 0
        self.aborted = False


class _ProgressBar:
    """The tqdm bar: episodes against the episode budget (never past it), or minutes against the time budget.

    A run stops at an update boundary, so it usually ends a few episodes past its budget; the bar stops at
    the budget and the true count is in ``summary.json``. The postfix shows the update, the last evaluation's
    success rate (``-`` before the first) and the samples per second as a whole number.
    """

    def __init__(self, cfg, desc: str, state: dict) -> None:
        from tqdm import tqdm

        self.cfg = cfg
        if cfg.episodes is not None:
            self.bar = tqdm(total=cfg.episodes, initial=min(state["episodes"], cfg.episodes), unit="ep", desc=desc,
                            dynamic_ncols=True)
        else:
            total = round(cfg.minutes, 2)
            self.bar = tqdm(total=total, initial=min(round(state["wall_seconds"] / 60, 2), total), unit="min",
                            desc=desc, dynamic_ncols=True, bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} min{postfix}")
        self.update(state, None)

    def update(self, state: dict, fps: float | None) -> None:
        """Show the state after an update."""
        if self.cfg.episodes is not None:
            self.bar.n = min(state["episodes"], self.cfg.episodes)
        else:
            self.bar.n = min(round(state["wall_seconds"] / 60, 2), self.bar.total)
        last_eval = state["eval_history"][-1]["eval/success_rate"] if state["eval_history"] else None
        self.bar.set_postfix_str(f"upd={state['update']}, ep={state['episodes']}, "
                                 f"eval={'-' if last_eval is None else f'{last_eval:.2f}'}, "
                                 f"fps={'-' if fps is None else f'{fps:.0f}'}", refresh=False)
        self.bar.refresh()

    def close(self) -> None:
        """Close the bar."""
        self.bar.close()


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
    from stable_baselines3.common.logger import configure

    model = job.model
    model.set_logger(configure(str(run / "tb"), ["tensorboard"]))
    keep = state["update"] if resume else None
    progress_log = CSVLog(run / "progress.csv", PROGRESS_COLUMNS, keep_through_update=keep)
    eval_log = CSVLog(run / "eval.csv", EVAL_COLUMNS, keep_through_update=keep)
    counter = _EpisodeCounter(job.slots_per_episode, stop)
    counter.episodes, counter.successes, counter.decisions = state["episodes"], state["successes"], state["decisions"]
    stop.update = state["update"]

    def budget_left() -> bool:
        if cfg.episodes is not None and counter.episodes >= cfg.episodes:
            return False
        return cfg.minutes is None or state["wall_seconds"] < 60.0 * cfg.minutes

    def snapshot() -> dict:
        return {**state, **job.snapshot()}

    bar = _ProgressBar(cfg, f"{job.method} {cfg.env}", state) if progress else None
    try:
        while budget_left() and stop.signum is None:
            start = time.perf_counter()
            episodes_before, successes_before = counter.episodes, counter.successes
            steps_before = job.env_steps()
            # collect one rollout and make one update (SB3 abandons the rollout if a stop signal arrives)
            model.learn(total_timesteps=job.samples_per_update, reset_num_timesteps=False,
                        callback=counter.callback, progress_bar=False, log_interval=None)
            if counter.aborted:  # the partial rollout is discarded: the counters go back to the last update
                counter.episodes, counter.successes = state["episodes"], state["successes"]
                counter.decisions = state["decisions"]
                break
            elapsed = time.perf_counter() - start
            steps = job.env_steps() - steps_before
            state["update"] += 1
            state.update(episodes=counter.episodes, successes=counter.successes, decisions=counter.decisions)
            state["env_steps"] += steps
            state["wall_seconds"] += elapsed
            logged = dict(model.logger.name_to_value)
            finished = counter.episodes - episodes_before
            row = {
                "update": state["update"], "episodes": state["episodes"], "decisions": state["decisions"],
                "env_steps": state["env_steps"], "wall_seconds": round(state["wall_seconds"], 3),
                "time/fps": round(job.samples_per_update / elapsed, 1),
                "time/env_steps_per_s": round(steps / elapsed, 1),
                "rollout/success_rate": (counter.successes - successes_before) / finished if finished else "",
                **job.extra_row(),
                **{k: v for k, v in logged.items() if k.startswith("train/")},
            }
            if len(model.ep_info_buffer):
                row["rollout/ep_rew_mean"] = float(np.mean([e["r"] for e in model.ep_info_buffer]))
                row["rollout/ep_len_mean"] = float(np.mean([e["l"] for e in model.ep_info_buffer]))
            last = not budget_left()
            # a stop request skips the evaluation (it can take longer than the update) but keeps the update
            if (state["update"] % cfg.eval_every == 0 or last) and stop.signum is None:
                result = job.evaluate()
                row.update(result)
                state["eval_history"].append({"update": state["update"], "episodes": state["episodes"],
                                              "env_steps": state["env_steps"], **result})
                eval_log.append({k: row[k] for k in EVAL_COLUMNS})
                if result["eval/success_rate"] > state["best_success"]:
                    state["best_success"] = result["eval/success_rate"]
                    save_checkpoint(run, "best", model, snapshot())
            for key in ("time/fps", "rollout/success_rate", "rollout/noop_fraction", "eval/success_rate",
                        "eval/return", "rollout/ep_rew_mean"):
                if row.get(key, "") != "":
                    model.logger.record(key, row[key])
            model.logger.record("rollout/episodes", state["episodes"])
            model.logger.dump(model.num_timesteps)
            # wall_seconds counts rollouts and updates (the budget); elapsed_seconds adds evaluations and logging
            state["elapsed_seconds"] = state.get("elapsed_seconds", 0.0) + time.perf_counter() - start
            row["elapsed_seconds"] = round(state["elapsed_seconds"], 3)
            progress_log.append(row)
            if (state["update"] % cfg.checkpoint_every == 0 or last) and stop.signum is None:
                save_checkpoint(run, "latest", model, snapshot())
            stop.update = state["update"]
            if bar is not None:
                bar.update(state, row["time/fps"])
        if stop.signum is not None:
            # the last finished update (or, if none finished since, the unchanged model) is the resume point
            save_checkpoint(run, "latest", model, snapshot())
            write_json_atomic(run / "summary.json",
                              {**run_summary(cfg, job.method, state), "interrupted": signal.Signals(stop.signum).name})
            raise TrainingInterrupted(stop.signum, run, state["update"])
    finally:
        if bar is not None:
            bar.close()
    summary = run_summary(cfg, job.method, state)
    write_json_atomic(run / "summary.json", summary)
    if state["eval_history"]:
        from cg_agent.plots import eval_curve_png

        eval_curve_png(run)
    return summary


def run_summary(cfg, method: str, state: dict) -> dict:
    """The ``summary.json`` of a run from its loop state (``compare`` reads it)."""
    return {
        "env": cfg.env,
        "method": method,
        "seed": cfg.seed,
        "updates": state["update"],
        "episodes": state["episodes"],
        "decisions": state["decisions"],
        "env_steps": state["env_steps"],
        "wall_seconds": round(state["wall_seconds"], 1),
        "elapsed_seconds": round(state["elapsed_seconds"], 1) if "elapsed_seconds" in state else None,
        "final_eval_success_rate": state["eval_history"][-1]["eval/success_rate"] if state["eval_history"] else None,
        "best_eval_success_rate": state["best_success"],
        "eval_episodes": cfg.eval_episodes,
    }


def load_checkpoint(run: Path, checkpoint: str, cfg, model) -> dict:
    """Load a run's checkpoint (``checkpoint``: "best" or "latest") into ``model``, built from the run's config.

    Returns:
        The checkpoint's state.

    Raises:
        RunDirError: a missing, corrupted or unsafe checkpoint, or one from another env than the run's.
    """
    model_path, state = load_state(run, checkpoint)
    if state.get("env") != cfg.env:
        raise RunDirError(f"checkpoint {model_path} is from env {state.get('env')!r}, the run says {cfg.env!r}")
    load_model(model, model_path, state)
    return state
