"""Figures over runs: the mean and standard deviation the tables print, their 95 % intervals
by a stratified bootstrap over runs and episodes, and the interval of one curve point.

Table 1's figure of a method is the mean over runs of each run's figure of its held-out
episodes. Its interval comes from a stratified bootstrap (two-stage: resample the runs, then
the episodes within each drawn run), so that it holds both what the next set of training runs
and what the next set of episodes would change, and still has a width with one run. It errs
wide: a run's figure already carries its episodes' noise, which the second stage adds again
(for success the interval's variance is about ``((R-1)/R sb^2 + (2R-1)/R v/n) / R`` over R
runs of n episodes, sb^2 the between-run variance and v = p(1-p); docs/decisions.md). The
generator's seed is fixed: the same outcomes give the same interval, byte for byte.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from statistics import NormalDist  # the standard library's, not this module

import numpy as np

CONFIDENCE = 0.95
RESAMPLES = 4000  # a bound's Monte Carlo error: about 1 % of the interval's width
SEED = 21  # fixed, so that tables are reproducible


def mean_std(values: list[float | None]) -> tuple[float | None, float | None]:
    """Mean and standard deviation (``ddof=1``; 0 for one value) of the values present
    (``None`` and NaN left out); ``(None, None)`` when none is.
    """
    present = [v for v in values if v is not None and not math.isnan(v)]
    if not present:
        return None, None
    std = float(np.std(present, ddof=1)) if len(present) > 1 else 0.0
    return float(np.mean(present)), std


@dataclass(frozen=True)
class Episodes:
    """One run's held-out episodes of a method: what Table 1's columns are computed from.

    Attributes:
        scored: Whether each episode ended in a goal, ``(n,)`` bool.
        primitives: Its length in primitives, ``(n,)``; ``None`` where only the success
            count is known (an evaluation written before episodes were recorded).
        collisions: Its collisions, ``(n,)``; ``None`` likewise.
    """

    scored: np.ndarray
    primitives: np.ndarray | None = None
    collisions: np.ndarray | None = None

    @classmethod
    def of(cls, evaluation: Mapping) -> Episodes:
        """A run's episodes from its ``evaluation.json``: its ``per_episode`` record, or,
        for an older one without it, the success count alone (its order does not matter to
        a bootstrap).
        """
        per = evaluation.get("per_episode")
        if per is not None:
            return cls(
                np.asarray(per["scored"], bool),
                np.asarray(per["primitives"], float),
                np.asarray(per["collisions"], float),
            )
        n = int(evaluation["episodes"])
        goals = round(evaluation["success_pct"] * n / 100.0)
        return cls(np.arange(n) < goals)


def success_pct(run: Episodes, idx: np.ndarray) -> np.ndarray:
    """Success of shooting (%) of each resample, ``idx`` ``(m, n)`` indices of episodes."""
    return 100.0 * run.scored[idx].mean(axis=1)


def steps_to_collision(run: Episodes, idx: np.ndarray) -> np.ndarray:
    """All primitives over all collisions of each resample (the paper's definition); the
    primitives themselves where there was no collision, as the evaluation reports them.
    """
    if run.primitives is None or run.collisions is None:
        return np.full(len(idx), np.nan)
    total = run.primitives[idx].sum(axis=1)
    collisions = run.collisions[idx].sum(axis=1)
    return np.where(collisions > 0, total / np.maximum(collisions, 1), total)


def steps_to_shoot(run: Episodes, idx: np.ndarray) -> np.ndarray:
    """Mean primitives of the successful episodes of each resample (NaN without one)."""
    if run.primitives is None:
        return np.full(len(idx), np.nan)
    goals = run.scored[idx]
    n = goals.sum(axis=1)
    total = np.where(goals, run.primitives[idx], 0.0).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, total / n, np.nan)


STATISTICS: dict[str, Callable[[Episodes, np.ndarray], np.ndarray]] = {
    "success_pct": success_pct,
    "steps_to_collision": steps_to_collision,
    "steps_to_shoot": steps_to_shoot,
}


def stratified_bootstrap(
    runs: Sequence[Episodes],
    statistic: Callable[[Episodes, np.ndarray], np.ndarray],
    confidence: float = CONFIDENCE,
    resamples: int = RESAMPLES,
    seed: int = SEED,
) -> tuple[float, float] | None:
    """The percentile interval of the mean over runs of ``statistic``, resampling the runs
    and then, within each drawn run, its episodes (both with replacement).

    Args:
        runs: Each run's episodes.
        statistic: A run's figure for each row of episode indices (see :data:`STATISTICS`);
            NaN where it is undefined (a run left out of that resample's mean).
        confidence: The interval's coverage.
        resamples: Bootstrap resamples.
        seed: The generator's seed.

    Returns:
        ``(low, high)``, or ``None`` with no run, or where no resample defines the figure.
    """
    return percentile_interval(bootstrap_means(runs, statistic, resamples, seed), confidence)


def bootstrap_means(
    runs: Sequence[Episodes],
    statistic: Callable[[Episodes, np.ndarray], np.ndarray],
    resamples: int = RESAMPLES,
    seed: int = SEED,
) -> np.ndarray | None:
    """Each resample's mean over runs of ``statistic`` (:func:`stratified_bootstrap`'s
    draws), NaN where a resample defines it in no run; ``None`` with no run.

    The draws depend only on ``seed``, the number of runs and each run's episode count: two
    methods evaluated on the same held-out episodes get the same resamples, so the
    difference of their means is a paired bootstrap (:func:`paired_interval`).
    """
    if not runs:
        return None
    rng = np.random.default_rng(seed)
    picks = rng.integers(len(runs), size=(resamples, len(runs)))
    values = np.full(picks.shape, np.nan)
    for r, run in enumerate(runs):
        slots = np.nonzero(picks == r)
        n = len(run.scored)
        values[slots] = statistic(run, rng.integers(n, size=(len(slots[0]), n)))
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN resample stays NaN
        return np.nanmean(values, axis=1)


def percentile_interval(
    draws: np.ndarray | None, confidence: float = CONFIDENCE
) -> tuple[float, float] | None:
    """The percentile interval of bootstrap ``draws`` (NaN draws left out); ``None`` where
    none is defined.
    """
    if draws is None or np.isnan(draws).all():
        return None
    tail = 100.0 * (1.0 - confidence) / 2.0
    low, high = np.percentile(draws[~np.isnan(draws)], [tail, 100.0 - tail])
    return float(low), float(high)


def paired_interval(
    runs: Sequence[Episodes],
    base: Sequence[Episodes],
    statistic: Callable[[Episodes, np.ndarray], np.ndarray],
    relative: bool = False,
    confidence: float = CONFIDENCE,
) -> tuple[float, float] | None:
    """The interval of a method's figure against a base method's, evaluated on the same
    held-out episodes (the same runs, the same episode seeds): the difference of their means
    (``relative=False``) or their ratio, both methods resampled at the same episodes.

    Raises:
        ValueError: If the two do not have the same runs of the same episode counts.
    """
    if [len(r.scored) for r in runs] != [len(r.scored) for r in base]:
        raise ValueError("a paired interval needs the same runs and episodes of both methods")
    a, b = bootstrap_means(runs, statistic), bootstrap_means(base, statistic)
    if a is None or b is None:
        return None
    with np.errstate(invalid="ignore", divide="ignore"):
        return percentile_interval(a / b if relative else a - b, confidence)


def separated(a: tuple[float, float] | None, b: tuple[float, float] | None) -> int:
    """``1`` if interval ``a`` lies wholly above ``b``, ``-1`` wholly below, ``0`` if they
    overlap or either is missing: two methods are ordered only where their intervals are.
    """
    if a is None or b is None:
        return 0
    if a[0] > b[1]:
        return 1
    if a[1] < b[0]:
        return -1
    return 0


def proportion_interval(pct: float, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """The Wilson score interval (%) of a success rate ``pct`` measured on ``n`` episodes.

    One curve point is one binomial proportion, for which the interval has a closed form;
    Wilson's, unlike the normal one, stays inside 0-100 and is not empty at 0 or 100 %.
    """
    z = NormalDist().inv_cdf(0.5 + confidence / 2.0)
    p = pct / 100.0
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    # Wilson's interval always holds the measured rate, but at 0 % (or 100 %) centre and half
    # are equal only in exact arithmetic: rounding would put the rate outside its own interval.
    return min(pct, 100.0 * (centre - half)), max(pct, 100.0 * (centre + half))


CONVERGED, NOT_LEARNED, NOT_CONVERGED = "converged", "not learned", "not converged"


def final_level(
    success: Sequence[float | None], episodes: int, confidence: float = CONFIDENCE
) -> tuple[str, int | None]:
    """When a learning curve reached its final level: the first curve point from which every
    later point's success lies inside the last point's interval (:func:`proportion_interval`
    of ``episodes`` curve episodes).

    A rule both learners can meet and fail, and one that tells learning from its absence: a
    curve whose every point lies inside that interval never changed measurably, so it has
    not learned (rather than converged at its first point); a curve whose last point alone
    lies there was still moving at the end.

    Args:
        success: Success of shooting (%) at each curve point, in order (``None`` or NaN:
            not measured, left out).
        episodes: Curve episodes a point.
        confidence: The final interval's coverage.

    Returns:
        ``(status, index)``: :data:`CONVERGED` and the index into ``success`` of the point,
        or :data:`NOT_LEARNED` / :data:`NOT_CONVERGED` and ``None``.
    """
    points = [i for i, v in enumerate(success) if v is not None and not math.isnan(v)]
    if len(points) < 2:
        return NOT_CONVERGED, None
    low, high = proportion_interval(success[points[-1]], episodes, confidence)
    outside = [k for k, i in enumerate(points) if not low <= success[i] <= high]
    if not outside:
        return NOT_LEARNED, None
    first = outside[-1] + 1
    if first == len(points) - 1:
        return NOT_CONVERGED, None
    return CONVERGED, points[first]
