"""Robust aggregate statistics over a few training runs (Agarwal et al. 2021, "Deep RL at the edge of the
statistical precipice"): the interquartile mean, stratified-bootstrap confidence intervals and the
probability of improvement.

These are the estimators of rliable (``rliable.metrics.aggregate_iqm``, ``probability_of_improvement`` and
``rliable.library.get_interval_estimates`` with its default percentile method), written with numpy alone:
rliable 1.2.0 does not import next to pandas 3 (its dependency ``arch`` 7.2.0 fails at import with a
``deprecate_kwarg`` TypeError), and it would pull pandas, scipy, statsmodels and seaborn into a package that
needs none of them. The bootstrap draws come from a seeded generator, so a table is reproducible.

Scores are arrays shaped ``(runs, tasks)`` (a 1-D array is one task): ``scores[n, m]`` is run ``n`` on task
``m``; here a run is a seed and a task an env (or one ablation cell).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

BOOTSTRAP_REPS = 50_000
"""Bootstrap resamples (rliable's default)."""


def as_scores(scores: ArrayLike) -> np.ndarray:
    """``scores`` as a float array shaped ``(runs, tasks)``; a 1-D array is one task.

    Raises:
        ValueError: no runs, or more than two dimensions.
    """
    x = np.asarray(scores, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or x.shape[0] == 0 or x.shape[1] == 0:
        raise ValueError(f"scores must be a non-empty (runs, tasks) array, got shape {x.shape}")
    return x


def _iqm_rows(samples: np.ndarray) -> np.ndarray:
    """IQM of each row of ``samples`` ``(B, k)`` -> ``(B,)``: sort, drop ``floor(k / 4)`` values at each end
    (``scipy.stats.trim_mean(..., 0.25)``, which rliable calls), average the rest."""
    k = samples.shape[1]
    cut = int(0.25 * k)
    return np.sort(samples, axis=1)[:, cut:k - cut].mean(axis=1)


def iqm(scores: ArrayLike) -> float:
    """Interquartile mean over all runs and tasks (the 25% trimmed mean; with fewer than 4 values it is the mean).

    Args:
        scores: ``(runs, tasks)`` or ``(runs,)``.
    """
    x = as_scores(scores)
    return float(_iqm_rows(x.reshape(1, -1))[0])


def _resample(x: np.ndarray, reps: int, rng: np.random.Generator) -> np.ndarray:
    """Stratified bootstrap resamples of ``x`` ``(runs, tasks)`` -> ``(reps, runs, tasks)``: the runs of each
    task are drawn with replacement from that task's own runs (rliable's ``StratifiedBootstrap``)."""
    runs, tasks = x.shape
    idx = rng.integers(0, runs, size=(reps, runs, tasks))
    return x[idx, np.arange(tasks)]


def _percentile_interval(values: np.ndarray, size: float) -> tuple[float, float]:
    """The percentile bootstrap interval of ``values`` ``(reps,)`` (numpy's linear interpolation, as arch)."""
    alpha = 100 * (1 - size) / 2
    lo, hi = np.percentile(values, [alpha, 100 - alpha])
    return float(lo), float(hi)


def iqm_ci(scores: ArrayLike, reps: int = BOOTSTRAP_REPS, size: float = 0.95,
           seed: int = 0) -> tuple[float, float, float]:
    """IQM and its stratified-bootstrap percentile confidence interval.

    Args:
        scores: ``(runs, tasks)`` or ``(runs,)``.
        reps: bootstrap resamples.
        size: coverage of the interval.
        seed: seed of the bootstrap draws.

    Returns:
        ``(iqm, low, high)``; a single run gives the degenerate interval ``(x, x, x)``.
    """
    x = as_scores(scores)
    boot = _resample(x, reps, np.random.default_rng(seed)).reshape(reps, -1)
    return (iqm(x), *_percentile_interval(_iqm_rows(boot), size))


def iqm_ci_curves(curves: ArrayLike, reps: int = 2_000, size: float = 0.95,
                  seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """IQM over runs at every point of a learning curve, with a per-point stratified-bootstrap interval.

    Args:
        curves: ``(runs, points)``: each run's curve on a common grid (one task).
        reps, size, seed: as ``iqm_ci``; the same run resamples serve every point.

    Returns:
        ``(iqm, low, high)``, each shaped ``(points,)``.
    """
    y = np.asarray(curves, dtype=float)
    if y.ndim != 2 or y.shape[0] == 0:
        raise ValueError(f"curves must be a non-empty (runs, points) array, got shape {y.shape}")
    idx = np.random.default_rng(seed).integers(0, y.shape[0], size=(reps, y.shape[0]))
    boot = np.sort(y[idx], axis=1)  # (reps, runs, points)
    cut = int(0.25 * y.shape[0])
    boot_iqm = boot[:, cut:y.shape[0] - cut].mean(axis=1)  # (reps, points)
    point = np.sort(y, axis=0)[cut:y.shape[0] - cut].mean(axis=0)
    alpha = 100 * (1 - size) / 2
    lo, hi = np.percentile(boot_iqm, [alpha, 100 - alpha], axis=0)
    return point, lo, hi


def _poi(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) + P(X = Y) / 2 per batch: ``x`` ``(B, n, tasks)``, ``y`` ``(B, m, tasks)`` -> ``(B,)``, the
    Mann-Whitney U statistic of each task over ``n * m``, averaged over tasks."""
    gt = (x[:, :, None, :] > y[:, None, :, :]).mean(axis=(1, 2))
    eq = (x[:, :, None, :] == y[:, None, :, :]).mean(axis=(1, 2))
    return (gt + 0.5 * eq).mean(axis=1)


def probability_of_improvement(scores_x: ArrayLike, scores_y: ArrayLike) -> float:
    """Probability that a run of X scores above a run of Y on the same task (ties count one half), averaged
    over tasks (rliable's ``probability_of_improvement``).

    Args:
        scores_x: ``(runs_x, tasks)`` or ``(runs_x,)``.
        scores_y: ``(runs_y, tasks)`` or ``(runs_y,)``; the same tasks, any number of runs.

    Raises:
        ValueError: the two score arrays have different numbers of tasks.
    """
    x, y = as_scores(scores_x), as_scores(scores_y)
    if x.shape[1] != y.shape[1]:
        raise ValueError(f"X has {x.shape[1]} tasks and Y {y.shape[1]}")
    return float(_poi(x[None], y[None])[0])


def probability_of_improvement_ci(scores_x: ArrayLike, scores_y: ArrayLike, reps: int = BOOTSTRAP_REPS,
                                  size: float = 0.95, seed: int = 0) -> tuple[float, float, float]:
    """Probability of improvement of X over Y and its bootstrap interval: X's and Y's runs are resampled
    independently, each within its tasks (rliable's ``StratifiedIndependentBootstrap``).

    Returns:
        ``(probability, low, high)``.
    """
    x, y = as_scores(scores_x), as_scores(scores_y)
    point = probability_of_improvement(x, y)
    rng = np.random.default_rng(seed)
    chunks = []
    for start in range(0, reps, 5_000):  # chunks keep the (reps, n, m, tasks) comparison small
        n = min(5_000, reps - start)
        chunks.append(_poi(_resample(x, n, rng), _resample(y, n, rng)))
    return (point, *_percentile_interval(np.concatenate(chunks), size))
