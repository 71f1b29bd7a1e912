"""The start of a run: validate its config, then create and lock its directory, so a bad start leaves nothing.

A method's ``train`` goes through three steps: ``prepare_run`` resolves and validates the whole config (and, on
resume, checks the checkpoint exists); the method builds its env and model; ``claim_run`` then creates the run
directory and holds its lock (``cg_agent.run_lock``) while the loop runs. A second process on the same
directory is refused. ``fresh_state`` is the loop's counters of a new run.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from cg_agent.loop_signals import TrainingInterrupted
from cg_agent.run_dir import RunDirError, check_fresh, load_state, make_run_dir, read_config, write_json_atomic
from cg_agent.run_lock import LOCK_NAME, RunLock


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
