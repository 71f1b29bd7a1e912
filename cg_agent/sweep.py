"""``cg-agent sweep``: a grid of settings x seeds, each trial an ordinary CG-MARL run directory, run on Ray.

Layout of ``SWEEP`` (``--sweep-dir``):

| path | content |
|---|---|
| ``sweep.json`` | the specification and command line of the latest invocation |
| ``<cell>/seed<S>/`` | one ordinary run directory per trial (``evaluate``, ``render``, ``compare`` read it) |
| ``sweep_summary.json``, ``sweep_summary.md`` | every trial's status and final/best success; per-cell IQM |
| ``errors/<cell>__seed<S>.txt`` | the traceback of a trial that failed |

With ``records_dir`` (``--records DIR``) every finished trial's records are also copied to
``DIR/<cell>/seed<S>/``, and restored from there where the sweep directory lacks them, so a sweep longer than
one machine's life goes on from a committed ``DIR`` on a fresh machine (``cg_agent.sweep_records``).

Each trial runs through ``cg_agent.train.train``, the code of ``cg-agent train`` and of its ``--resume``. What
a trial needs is read from its run directory alone (``trial_plan``), so re-running a sweep, after a kill or
with a larger budget, needs no bookkeeping of its own: an empty directory starts fresh; a run without a
checkpoint (killed in its first update) starts over; a run whose latest checkpoint has spent the budget and
whose ``summary.json`` matches it is done and skipped; so is a directory holding only a finished run's records
(config, summary, CSVs: ``--records``, ``cg_agent.sweep_records``); any other run resumes from its latest
checkpoint with the sweep's budget. Trials checkpoint after every update (``sweep_grid.SWEEP_DEFAULTS``) and
checkpoints are atomic, so a sweep killed at any moment loses at most one update per trial. A directory holding a run of
another config is never touched: that trial fails and says so.

Why Ray tasks and not Ray Tune: Tune owns its trials' state (its experiment directory, its own checkpoints
reported through ``tune.report``, ``Tuner.restore`` of the whole experiment), which would duplicate what our
run directories already hold and split "is this trial done, where does it resume" between two stores. A
grid needs no search algorithm or scheduler, so a plain ``@ray.remote`` task per trial (one CPU, one torch
thread), with the driver keeping at most ``max_concurrent`` in flight, is all the Ray this needs; the same
tasks run on an embedded local Ray or, with ``--address``, on an existing cluster (whose nodes must all see
the sweep directory, e.g. on NFS, and have cg-marl installed).
"""

from __future__ import annotations

import csv
import json
import logging
import os
import shutil
import sys
import traceback
from pathlib import Path
from typing import Any

from cg_agent.loop_schedule import Budget
from cg_agent.methods import DEFAULT_METHOD, get_method
from cg_agent.run_dir import RunDirError, load_state, read_config, write_json_atomic
from cg_agent.run_lock import LOCK_NAME, RunLock
from cg_agent.run_setting import flat_config
from cg_agent.stats import iqm_ci
from cg_agent.sweep_grid import SweepError, SweepSpec, Trial, expand
from cg_agent.sweep_records import has_records, holds_a_run, restore_records, save_records

POLL_SECONDS = 2.0
"""How often the driver refreshes the progress display while trials run."""

BUDGET_KEYS = ("episodes", "minutes")
"""Config keys a resumed trial may change (the sweep's budget)."""


# ---------------------------------------------------------------- the state of one trial, from its directory


def trial_plan(run: Path, config: dict[str, Any]) -> str:
    """What a trial's run directory needs: ``"fresh"``, ``"restart"`` (a run killed before its first
    checkpoint), ``"resume"`` or ``"done"``.

    Args:
        run: the trial's run directory.
        config: the trial's resolved config as a dict (with the sweep's budget).

    Raises:
        SweepError: the directory holds something else than a run of this config, or a corrupted checkpoint.
    """
    if not holds_a_run(run):
        return "fresh"
    try:
        saved = flat_config(_method_of(config).config_from_dict(read_config(run)).to_dict())
    except ValueError as exc:
        raise SweepError(f"{run} holds no run this sweep can continue ({exc}); remove it or use another "
                         "--sweep-dir") from None
    wanted = flat_config(config)
    differ = sorted(k for k in set(saved) | set(wanted)
                    if k not in BUDGET_KEYS and saved.get(k) != wanted.get(k))
    if differ:
        listing = ", ".join(f"{k}: {saved.get(k)!r} there, {wanted.get(k)!r} here" for k in differ)
        raise SweepError(f"{run} holds a run of another config ({listing}); remove it or use another --sweep-dir")
    ckpt = run / "checkpoints"
    if not (ckpt / "latest").exists() and not (ckpt / ".latest.old").exists():
        if not has_records(run):
            return "restart"  # killed before its first checkpoint
        kept = _read_json(run / "summary.json") or {}
        if Budget(config["episodes"], config["minutes"]).spent(kept):
            return "done"  # a finished run's records without its checkpoints (``cg_agent.sweep_records``)
        raise SweepError(f"{run} holds the records of a run that finished at {kept['episodes']} episodes, "
                         f"{kept['wall_seconds'] / 60:.1f} min, without its checkpoints (a trial carried by "
                         "--records): it cannot continue to this sweep's budget; remove that directory (and its "
                         "copy in the records directory) to train the trial again")
    try:
        _, state = load_state(run, "latest")
    except RunDirError as exc:
        raise SweepError(str(exc)) from None
    summary = _read_json(run / "summary.json")
    spent = Budget(config["episodes"], config["minutes"]).spent(state)  # the training loop's own stopping rule
    if spent and summary is not None and summary.get("updates") == state["update"]:
        return "done"
    return "resume"


def _read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None


def _eval_rows(run: Path) -> list[dict]:
    """The rows of a run's ``eval.csv`` that can be read (a running trial may be appending one)."""
    try:
        with (run / "eval.csv").open() as f:
            rows = list(csv.DictReader(f))
    except OSError:
        return []
    good = []
    for r in rows:
        try:
            float(r["eval/success_rate"]), float(r["eval/return"])
        except (KeyError, TypeError, ValueError):
            continue
        good.append(r)
    return good


# ---------------------------------------------------------------- one trial (runs in a Ray worker)


def _clear(run: Path) -> None:
    """Empty a run directory that holds no checkpoint, under its lock (a live run there is refused), keeping the
    lock file (``cg_agent.run_lock``: it is never deleted)."""
    with RunLock(run):
        for path in run.iterdir():
            if path.name == LOCK_NAME:
                continue
            if path.is_dir():
                shutil.rmtree(path)
            else:
                path.unlink()


def _method_of(config: dict[str, Any]):
    """The method a trial's config belongs to (its ``method`` field; CG-MARL's configs have none)."""
    return get_method(config.get("method", DEFAULT_METHOD))


def run_trial(run: str, config: dict[str, Any]) -> dict[str, Any]:
    """Run, resume or skip one trial in its run directory, with the code of ``cg-agent train --method``.

    Args:
        run: the trial's run directory (absolute when it runs on a cluster).
        config: the trial's resolved config as a dict.

    Returns:
        ``{"ran": plan, "summary": ...}``, or ``{"error": "Type: message", "traceback": ...}`` when the trial
        failed (its exception does not travel further: the other trials go on).
    """
    path = Path(run)
    try:
        method = _method_of(config)
        plan = trial_plan(path, config)
        if plan == "done":
            return {"ran": "skipped", "summary": _read_json(path / "summary.json")}
        if plan == "restart":  # killed before its first checkpoint: at most one update is lost
            _clear(path)
        if plan == "resume":
            summary = method.train(None, path, resume=True, episodes=config["episodes"], minutes=config["minutes"],
                                   progress=False, env=config["env"])
        else:
            summary = method.train(method.config_from_dict(config), path, progress=False)
        return {"ran": {"fresh": "fresh", "restart": "restarted", "resume": "resumed"}[plan], "summary": summary}
    except Exception as exc:  # reported in the sweep's summary; the other trials go on
        return {"error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc()}


# ---------------------------------------------------------------- records and the summary


def _record(trial: Trial) -> dict[str, Any]:
    return {"trial": trial.name, "cell": trial.cell, "settings": trial.settings, "seed": trial.seed,
            "status": "pending", "ran": None, "final_success": None, "best_success": None, "final_return": None,
            "updates": None, "episodes": None, "minutes": None, "error": None}


def _finish(record: dict[str, Any], run: Path, ran: str) -> None:
    """Fill a finished trial's record from its run directory."""
    summary = _read_json(run / "summary.json") or {}
    evals = _eval_rows(run)
    record.update(status="done", ran=ran, error=None, final_success=summary.get("final_eval_success_rate"),
                  best_success=summary.get("best_eval_success_rate"), updates=summary.get("updates"),
                  episodes=summary.get("episodes"),
                  minutes=round(summary["wall_seconds"] / 60, 2) if "wall_seconds" in summary else None,
                  final_return=float(evals[-1]["eval/return"]) if evals else None)


def _fail(record: dict[str, Any], sweep_dir: Path, error: str, tb: str | None) -> None:
    record.update(status="failed", error=error)
    if tb:
        errors = sweep_dir / "errors"
        errors.mkdir(exist_ok=True)
        (errors / (record["trial"].replace("/", "__") + ".txt")).write_text(tb)


def _pct(value: float | None) -> str:
    return "" if value is None else f"{value:.1%}"


def _mean_sd(values: list[float], fmt) -> str:
    """``mean +- sd`` (the sample standard deviation; the mean alone for one value)."""
    mean = sum(values) / len(values)
    if len(values) == 1:
        return fmt(mean)
    return f"{fmt(mean)} +- {fmt((sum((v - mean) ** 2 for v in values) / (len(values) - 1)) ** 0.5)}"


def summary_markdown(records: list[dict[str, Any]]) -> str:
    """The sweep's summary: one row per trial, then one per cell (IQM of the final success over its seeds)."""
    lines = ["| trial | status | final success | best success | final return | updates | episodes | minutes "
             "| note |", "|---|---|---:|---:|---:|---:|---:|---:|---|"]
    for r in records:
        note = r["error"] if r["error"] else (r["ran"] or "")
        note = note.splitlines()[0][:200].replace("|", "/") if note else ""
        ret = "" if r["final_return"] is None else f"{r['final_return']:.3f}"
        lines.append(f"| {r['trial']} | {r['status']} | {_pct(r['final_success'])} | {_pct(r['best_success'])} "
                     f"| {ret} | {r['updates'] or ''} | {r['episodes'] or ''} | {r['minutes'] or ''} | {note} |")
    lines += ["", "Per cell, over its finished seeds: final evaluation success as the interquartile mean with "
              "its 95% stratified-bootstrap interval and as mean +- sd, per seed, and the final evaluation "
              "return as mean +- sd.", "",
              "| cell | seeds done | final success IQM [95% CI] | mean +- sd | per seed | best success per seed "
              "| final return mean +- sd |", "|---|---:|---:|---:|---|---|---:|"]
    for cell in dict.fromkeys(r["cell"] for r in records):
        rows = [r for r in records if r["cell"] == cell]
        done = [r for r in rows if r["status"] == "done" and r["final_success"] is not None]
        if not done:
            lines.append(f"| {cell} | 0/{len(rows)} | | | | | |")
            continue
        finals = [r["final_success"] for r in done]
        point, lo, hi = iqm_ci(finals)
        per_seed = ", ".join(f"s{r['seed']} {_pct(r['final_success'])}" for r in done)
        best = ", ".join(f"s{r['seed']} {_pct(r['best_success'])}" for r in done)
        returns = [r["final_return"] for r in done if r["final_return"] is not None]
        ret = _mean_sd(returns, lambda v: f"{v:.3f}") if returns else ""
        lines.append(f"| {cell} | {len(done)}/{len(rows)} | {_pct(point)} [{_pct(lo)}, {_pct(hi)}] "
                     f"| {_mean_sd(finals, _pct)} | {per_seed} | {best} | {ret} |")
    return "\n".join(lines) + "\n"


def write_summary(sweep_dir: Path, records: list[dict[str, Any]]) -> dict[str, Any]:
    """Write ``sweep_summary.json`` and ``sweep_summary.md``; returns the JSON."""
    counts = {s: sum(r["status"] == s for r in records)
              for s in ("done", "failed", "running", "pending", "interrupted")}
    out = {"trials": len(records), **counts, "records": records}
    write_json_atomic(sweep_dir / "sweep_summary.json", out)
    tmp = sweep_dir / "sweep_summary.md.tmp"
    tmp.write_text("# Sweep summary\n\n" + summary_markdown(records))
    os.replace(tmp, sweep_dir / "sweep_summary.md")
    return out


# ---------------------------------------------------------------- the progress display


class _Display:
    """A tqdm bar over trials: done / running / pending / failed, and the best evaluation success so far."""

    def __init__(self, total: int, done: int, enabled: bool) -> None:
        self.bar = None
        if enabled and sys.stderr.isatty():  # a log file gets one line per finished trial instead
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=done, unit="trial", desc="sweep", dynamic_ncols=True)

    def refresh(self, records: list[dict[str, Any]], sweep_dir: Path, finished: int = 0) -> None:
        if self.bar is None:
            return
        self.bar.update(finished)
        self.bar.set_postfix_str(status_line(records, sweep_dir))

    def note(self, message: str) -> None:
        if self.bar is not None:
            self.bar.write(message, file=sys.stderr)
        else:
            print(message, file=sys.stderr)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def status_line(records: list[dict[str, Any]], sweep_dir: Path) -> str:
    """``done D running R pending P failed F best X% (trial)``: the best evaluation success of any trial so far,
    finished or running (read from its ``eval.csv``)."""
    counts = {s: sum(r["status"] == s for r in records) for s in ("done", "running", "pending", "failed")}
    best, best_trial = None, None
    for r in records:
        if r["status"] == "done":
            value = r["best_success"]
        elif r["status"] == "running":
            rows = _eval_rows(sweep_dir / r["trial"])
            value = max((float(e["eval/success_rate"]) for e in rows), default=None)
        else:
            continue
        if value is not None and (best is None or value > best):
            best, best_trial = value, r["trial"]
    text = " ".join(f"{k} {v}" for k, v in counts.items())
    return text + (f" best {best:.1%} ({best_trial})" if best is not None else "")


# ---------------------------------------------------------------- the driver


def _import_ray():
    try:
        import ray
    except ImportError:
        raise RuntimeError('cg-agent sweep runs its trials on Ray: ray is not installed; install the \'sweep\' '
                           'extra: pip install "cg-marl[sweep]" (from a clone: pip install -e ".[sweep]")') from None
    return ray


def run_sweep(spec: SweepSpec, sweep_dir: Path, address: str | None = None, max_concurrent: int | None = None,
              progress: bool = True, command: str | None = None,
              records_dir: Path | None = None) -> dict[str, Any]:
    """Run every trial of ``spec`` that is not done yet, at most ``max_concurrent`` at a time, on Ray.

    Args:
        spec: the sweep.
        sweep_dir: the sweep directory (trial run directories live under it).
        address: an existing Ray cluster to join (``ray.init(address=...)``); None starts an embedded local
            Ray with ``max_concurrent`` CPUs, unless Ray is already initialised in this process.
        max_concurrent: trials in flight at once (default: this machine's cores, or the cluster's CPUs).
        progress: show the progress display on a terminal (else, or off a terminal, one line per finished
            trial on stderr).
        command: the command line, recorded in ``sweep.json``.
        records_dir: where finished trials' records are kept across machines (``cg_agent.sweep_records``):
            trials ``sweep_dir`` lacks are restored from it first, and every finished trial is copied there.

    Returns:
        The sweep's summary (also in ``sweep_summary.json``): per trial its status (``done``, ``failed``, or
        ``pending`` / ``interrupted`` for a sweep that was stopped), how it ran this time (``skipped``,
        ``fresh``, ``resumed``, ``restarted``), final and best evaluation success, and the error of a failure.

    Raises:
        SweepError: a bad specification (nothing is run).
        RuntimeError: Ray is not installed.
    """
    if max_concurrent is not None and max_concurrent < 1:
        raise SweepError(f"--max-concurrent must be >= 1, got {max_concurrent}")
    trials = expand(spec)
    sweep_dir = sweep_dir.resolve()
    sweep_dir.mkdir(parents=True, exist_ok=True)
    write_json_atomic(sweep_dir / "sweep.json", {"command": command, "spec": spec.to_dict(),
                                                 "trials": [t.name for t in trials]})
    records = [_record(t) for t in trials]
    if records_dir is not None:
        records_dir = records_dir.resolve()
        restored = restore_records(records_dir, sweep_dir, [t.name for t in trials if t.config is not None])
        if restored:
            print(f"restored the records of {len(restored)} finished trial(s) from {records_dir}", file=sys.stderr)
    todo: list[tuple[Trial, dict]] = []
    for trial, record in zip(trials, records, strict=True):
        if trial.config is None:
            _fail(record, sweep_dir, trial.error or "invalid config", None)
            continue
        try:
            plan = trial_plan(sweep_dir / trial.name, trial.config)
        except SweepError as exc:
            _fail(record, sweep_dir, f"SweepError: {exc}", None)
            continue
        if plan == "done":
            _finish(record, sweep_dir / trial.name, "skipped")
            if records_dir is not None:
                save_records(sweep_dir, records_dir, trial.name)
        else:
            todo.append((trial, record))
    write_summary(sweep_dir, records)
    display = _Display(len(trials), sum(r["status"] in ("done", "failed") for r in records), progress)
    for r in records:
        if r["status"] == "failed":
            display.note(f"trial {r['trial']} failed: {r['error']}")
    try:
        if todo:
            _run_on_ray(todo, records, sweep_dir, address, max_concurrent, display, records_dir)
    finally:
        display.close()
    return write_summary(sweep_dir, records)


def _run_on_ray(todo: list[tuple[Trial, dict]], records: list[dict], sweep_dir: Path, address: str | None,
                max_concurrent: int | None, display: _Display, records_dir: Path | None = None) -> None:
    ray = _import_ray()
    started_here = not ray.is_initialized()
    if started_here:
        local = max_concurrent or os.cpu_count() or 1
        try:
            ray.init(address=address, num_cpus=None if address else local, include_dashboard=False,
                     log_to_driver=False, logging_level=logging.WARNING)
        except Exception as exc:  # Ray raises bare Exceptions (e.g. a raylet that does not start in time)
            where = f"join the Ray cluster at {address}" if address else "start a local Ray"
            # on a CPU-starved machine the raylet gives up waiting for its dashboard agent after a fixed timeout
            # and Ray reports only "timed out during startup" (ray-project/ray#65983): retrying later works
            raise RuntimeError(f"could not {where}: {exc} (on a busy machine, retry when it is less loaded); "
                               "the trials stay as they are") from None
    if max_concurrent is None:
        max_concurrent = max(1, int(ray.cluster_resources().get("CPU", 1)))
    remote = ray.remote(num_cpus=1, max_retries=0)(run_trial)
    pending = list(todo)
    in_flight: dict[Any, tuple[Trial, dict]] = {}
    try:
        while pending or in_flight:
            dispatched = False
            while pending and len(in_flight) < max_concurrent:
                trial, record = pending.pop(0)
                in_flight[remote.remote(str(sweep_dir / trial.name), trial.config)] = (trial, record)
                record["status"] = "running"
                dispatched = True
            if dispatched:  # the summary on disk says which trials are running while they run
                write_summary(sweep_dir, records)
            ready, _ = ray.wait(list(in_flight), num_returns=1, timeout=POLL_SECONDS)
            for ref in ready:
                trial, record = in_flight.pop(ref)
                try:
                    out = ray.get(ref)
                except Exception as exc:  # the worker itself died (killed, out of memory): a failed trial
                    out = {"error": f"{type(exc).__name__}: {exc}".splitlines()[0], "traceback": str(exc)}
                if "error" in out:
                    _fail(record, sweep_dir, out["error"], out.get("traceback"))
                    display.note(f"trial {trial.name} failed: {out['error']}")
                else:
                    _finish(record, sweep_dir / trial.name, out["ran"])
                    if records_dir is not None:
                        save_records(sweep_dir, records_dir, trial.name)
                    stale = sweep_dir / "errors" / (trial.name.replace("/", "__") + ".txt")
                    stale.unlink(missing_ok=True)
                    if display.bar is None:
                        display.note(f"trial {trial.name} {out['ran']}: final success "
                                     f"{_pct(record['final_success'])}, best {_pct(record['best_success'])}; "
                                     + status_line(records, sweep_dir))
                write_summary(sweep_dir, records)
            display.refresh(records, sweep_dir, finished=len(ready))
    finally:
        for ref, (_, record) in in_flight.items():  # interrupted: they resume from their checkpoints next time
            ray.cancel(ref, force=True)
            record["status"] = "interrupted"
        if started_here:
            ray.shutdown()
        write_summary(sweep_dir, records)

