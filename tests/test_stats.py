"""IQM, stratified-bootstrap intervals and probability of improvement, against answers computed by hand."""

from __future__ import annotations

import numpy as np
import pytest

from cg_agent.stats import (
    iqm,
    iqm_ci,
    iqm_ci_curves,
    probability_of_improvement,
    probability_of_improvement_ci,
)


def test_iqm_is_the_25_percent_trimmed_mean():
    assert iqm([8, 1, 7, 2, 6, 3, 5, 4]) == 4.5  # drop 1, 2 and 7, 8: mean of 3, 4, 5, 6
    assert iqm([0.0, 0.1, 0.5, 0.9, 1.0]) == pytest.approx(0.5)  # drop one at each end: (0.1 + 0.5 + 0.9) / 3
    assert iqm([0.0, 0.0, 0.9]) == pytest.approx(0.3)  # fewer than 4 values: nothing trimmed, the mean
    assert iqm([[0.0, 10.0], [1.0, 2.0]]) == 1.5  # runs x tasks pooled: drop 0 and 10, mean of 1 and 2
    assert iqm([0.0, 0.0, 0.0, 100.0]) == 0.0  # robust to one outlier, where the mean is 25


def test_bootstrap_interval_of_two_runs_by_hand():
    # resamples of [0, 1]: {0, 0} (1/4), {0, 1} (1/2), {1, 1} (1/4): IQM 0, 0.5, 1; 2.5% and 97.5% points 0 and 1
    point, lo, hi = iqm_ci([0.0, 1.0], reps=4_000)
    assert (point, lo, hi) == (0.5, 0.0, 1.0)
    assert iqm_ci([0.7]) == (0.7, 0.7, 0.7)
    assert iqm_ci([0.3, 0.3, 0.3]) == pytest.approx((0.3, 0.3, 0.3))


def test_bootstrap_is_stratified_by_task():
    # task 0 always 0, task 1 always 1: every stratified resample holds two 0s and two 1s (IQM 0.5), where a
    # bootstrap pooling the four values would also draw four 0s or four 1s
    point, lo, hi = iqm_ci([[0.0, 1.0], [0.0, 1.0]], reps=2_000)
    assert (point, lo, hi) == (0.5, 0.5, 0.5)


def test_interval_contains_the_iqm_and_is_reproducible():
    scores = np.random.default_rng(3).random((5, 2))
    point, lo, hi = iqm_ci(scores)
    assert lo < point < hi
    assert iqm_ci(scores) == (point, lo, hi)  # seeded draws
    assert iqm_ci(scores, seed=1) != (point, lo, hi)


def test_probability_of_improvement_by_hand():
    better, worse = [0.9, 0.8, 1.0], [0.1, 0.2]
    assert probability_of_improvement(better, worse) == 1.0
    assert probability_of_improvement(worse, better) == 0.0
    assert probability_of_improvement(better, better) == 0.5
    assert probability_of_improvement([0.0, 0.0], [0.0, 0.0, 0.0]) == 0.5  # all tied
    # pairs (2, 1), (2, 2.5), (3, 1), (3, 2.5): X wins three of four
    assert probability_of_improvement([2.0, 3.0], [1.0, 2.5]) == 0.75
    # ties count one half: 0 vs 1 loses, 1 vs 1 ties, 2 vs 1 wins
    assert probability_of_improvement([0.0, 1.0, 2.0], [1.0]) == 0.5
    # averaged over tasks: task 0 X always wins, task 1 always loses
    assert probability_of_improvement([[1.0, 0.0], [1.0, 0.0]], [[0.0, 1.0]]) == 0.5
    with pytest.raises(ValueError, match="tasks"):
        probability_of_improvement([[1.0, 0.0]], [[0.0]])


def test_probability_of_improvement_interval():
    assert probability_of_improvement_ci([0.9, 0.8, 1.0], [0.1, 0.2], reps=1_000) == (1.0, 1.0, 1.0)
    p, lo, hi = probability_of_improvement_ci([0.2, 0.6, 0.9], [0.1, 0.5, 0.7], reps=5_000)
    assert lo <= p <= hi and lo < hi
    assert p == pytest.approx(6 / 9)  # 0.2 > 0.1; 0.6 > 0.1, 0.5; 0.9 > all three


def test_curves_interval_per_point():
    curves = np.array([[0.0, 0.2, 0.4], [0.0, 0.4, 0.8], [0.0, 0.6, 1.0], [0.0, 0.8, 1.0]])
    point, lo, hi = iqm_ci_curves(curves, reps=500)
    np.testing.assert_allclose(point, [0.0, 0.5, 0.9])  # per point: mean of the middle two of four runs
    assert lo[0] == hi[0] == 0.0
    assert np.all(lo <= point) and np.all(point <= hi)
