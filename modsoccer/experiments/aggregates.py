"""Table 1's aggregates over runs by rliable (Agarwal et al., NeurIPS 2021): the interquartile
mean (IQM) of each method and column with its stratified-bootstrap 95 % interval, the
probability that each method improves on only shooting's success, and performance profiles of
success; ``aggregates.csv`` and ``aggregates.png``.

A score is one run's figure of its held-out episodes (as Table 1's means are of them), and the
task is one: ``shoot_avoid``; rliable resamples runs. Its bootstrap draws from numpy's global
generator (``StratifiedBootstrap.update_indices`` calls ``np.random.choice``, whatever
``random_state`` says), so each call here seeds that generator with :data:`SEED` and puts its
state back afterwards: the same runs give the same file, byte for byte, and nothing else's
draws change.

rliable is part of the optional extra ``modsoccer[baselines]``; without it the report says so
and skips these.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np

from modsoccer.experiments.orderings import LABELS, METRICS
from modsoccer.experiments.statistics import CONFIDENCE, SEED
from modsoccer.io.atomic import atomic_path, write_csv

BASE = "only_shooting"  # the method every learner's probability of improvement is against
AGGREGATES_CSV = "aggregates.csv"
AGGREGATES_PNG = "aggregates.png"
TAUS = np.linspace(0.0, 100.0, 21)  # success thresholds of the performance profiles (%)
# rliable's bootstrap runs a Python call a resample; 1,000 resamples keep a bound's Monte Carlo
# error about 2 % of the interval's width. The statistics it calls are the ones below, which
# give rliable's own values bit for bit without scipy's per-call overhead (its trim_mean, its
# Mann-Whitney U and the np.vectorize of its profiles: 0.4-4 ms a call, 38 s of a tiny
# experiment's report of eleven methods, against a few seconds now).
RESAMPLES = 1000


def iqm(scores: np.ndarray) -> np.ndarray:
    """The interquartile mean as rliable's ``aggregate_iqm`` (scipy's ``trim_mean(scores,
    0.25, axis=None)``), computed as scipy does (the same partition and slice, so the same
    float), as a one-element array.
    """
    a = np.ravel(scores)
    low = int(0.25 * a.size)
    high = a.size - low
    return np.array([np.mean(np.partition(a, (low, high - 1))[low:high])])


def probability_of_improvement(scores_x: np.ndarray, scores_y: np.ndarray) -> float:
    """The probability of improvement as rliable's: P(X > Y) per task (ties count a half), the
    Mann-Whitney U of X over the pairs of runs, averaged over tasks. U is counted, where scipy
    sums ranks: both are exact in floats (whole numbers and halves), so the values are equal.
    """
    per_task = []
    for task in range(scores_x.shape[1]):
        x, y = scores_x[:, task], scores_y[:, task]
        if np.array_equal(x, y):
            per_task.append(0.5)
            continue
        greater = np.count_nonzero(x[:, None] > y[None, :])
        ties = np.count_nonzero(x[:, None] == y[None, :])
        per_task.append((greater + 0.5 * ties) / (x.size * y.size))
    return float(np.mean(per_task))


def score_distribution(scores: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """The run score distribution as rliable's: the fraction of scores above each threshold."""
    return np.mean(np.ravel(scores)[:, None] > np.asarray(taus)[None, :], axis=0)


@contextlib.contextmanager
def seeded(seed: int = SEED) -> Iterator[None]:
    """The global numpy generator seeded with ``seed`` inside the block, then restored."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


def scores(evals: Mapping[str, Sequence[dict | None]], key: str) -> dict[str, np.ndarray]:
    """Each method's runs' ``key`` as rliable's ``(runs, tasks=1)`` matrix, for the methods
    whose every run has it (a run without a success has no steps to shooting).
    """
    out = {}
    for method, runs in evals.items():
        values = [r.get(key) if r else None for r in runs]
        if values and all(v is not None and not math.isnan(v) for v in values):
            out[method] = np.asarray(values, float).reshape(-1, 1)
    return out


def aggregates(
    evals: Mapping[str, Sequence[dict | None]], resamples: int = RESAMPLES, seed: int = SEED
) -> dict:
    """IQMs with intervals per method and column, probabilities of improvement over only
    shooting (success) with intervals, and performance profiles of success.

    Args:
        evals: Each method's evaluations, one a run (``None`` where a run failed).
        resamples: Bootstrap resamples.
        seed: The global generator's seed for rliable's bootstrap.

    Returns:
        ``{"rows": [...], "profiles": {method: (fractions, (low, high))}}``: one row a method
        and figure (``iqm_<column>``, ``p_improve_<column>``), with ``value``, ``ci_low`` and
        ``ci_high``.
    """
    from rliable import library as rly

    rows = []
    for column, key in METRICS:
        by_method = scores(evals, key)
        if not by_method:
            continue
        with seeded(seed):
            points, intervals = rly.get_interval_estimates(
                by_method, iqm, reps=resamples, confidence_interval_size=CONFIDENCE
            )
        for method in by_method:
            low, high = (float(v) for v in np.ravel(intervals[method]))
            rows.append(_row(method, f"iqm_{column}", float(points[method][0]), low, high))
        if BASE not in by_method or column != "success_pct":  # improvement: of success
            continue
        # Lower steps to shooting is better: improvement is P(X < Y), P(-X > -Y).
        sign = -1.0 if column == "steps_to_shoot" else 1.0
        pairs = {m: (sign * by_method[m], sign * by_method[BASE]) for m in by_method if m != BASE}
        if not pairs:
            continue
        with seeded(seed):
            points, intervals = rly.get_interval_estimates(
                pairs,
                probability_of_improvement,
                reps=resamples,
                confidence_interval_size=CONFIDENCE,
            )
        for method in pairs:
            low, high = (float(v) for v in np.ravel(intervals[method]))
            rows.append(_row(method, f"p_improve_{column}", float(points[method]), low, high))
    profiles = {}
    success = scores(evals, "success_pct")
    if success:
        with seeded(seed):
            fractions, bands = rly.create_performance_profile(
                success, TAUS, custom_profile_func=score_distribution, reps=resamples
            )
        profiles = {m: (fractions[m], bands[m]) for m in success}
    return {"rows": rows, "profiles": profiles}


def _row(method: str, figure: str, value: float, low: float, high: float) -> dict:
    return {
        "method": method,
        "figure": figure,
        "value": round(value, 6),
        "ci_low": round(low, 6),
        "ci_high": round(high, 6),
    }


def write(evals: Mapping[str, Sequence[dict | None]], out: Path) -> tuple[list[str], list[dict]]:
    """Write ``aggregates.csv`` and ``aggregates.png`` into ``out``; the figures made (or one
    line saying why not: rliable missing) and the CSV's rows.
    """
    try:
        import rliable  # noqa: F401 - only whether the extra is there
    except ModuleNotFoundError:
        why = "rliable is not installed (make baselines, or pip install 'modsoccer[baselines]')"
        return [f"{AGGREGATES_PNG} not made: {why}"], []
    result = aggregates(evals)
    if not result["rows"]:
        return [], []
    write_csv(out / AGGREGATES_CSV, result["rows"])
    _figure(result, out / AGGREGATES_PNG)
    return [AGGREGATES_PNG], result["rows"]


def _figure(result: dict, path: Path) -> None:
    """The IQMs with their intervals (one panel a column), the probabilities of improvement
    over only shooting on success, and the performance profiles of success.
    """
    from matplotlib.figure import Figure

    rows = result["rows"]
    fig = Figure(figsize=(16, 5.5), layout="constrained")
    axes = fig.subplots(1, len(METRICS) + 2)
    for ax, (column, _) in zip(axes, METRICS, strict=False):
        _intervals(ax, [r for r in rows if r["figure"] == f"iqm_{column}"])
        ax.set_title(f"IQM: {LABELS[column]}", fontsize=9)
    _intervals(axes[-2], [r for r in rows if r["figure"] == "p_improve_success_pct"])
    axes[-2].axvline(0.5, color="grey", ls="--", lw=1)
    axes[-2].set_title(f"P(improves on {BASE}), success", fontsize=9)
    for method, (fraction, (low, high)) in result["profiles"].items():
        line = axes[-1].plot(TAUS, fraction, label=method)[0]
        axes[-1].fill_between(TAUS, low, high, color=line.get_color(), alpha=0.15)
    axes[-1].set_xlabel("success of shooting tau (%)")
    axes[-1].set_ylabel("fraction of runs with success > tau")
    axes[-1].set_title("performance profiles", fontsize=9)
    axes[-1].legend(fontsize=7)
    fig.suptitle(
        f"rliable over runs: 95 % stratified-bootstrap intervals ({RESAMPLES} resamples, seed "
        f"{SEED})",
        fontsize=10,
    )
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)


def _intervals(ax, rows: list[dict]) -> None:
    """One horizontal bar a method: its interval, its point."""
    for y, r in enumerate(rows):
        ax.plot([r["ci_low"], r["ci_high"]], [y, y], lw=6, alpha=0.4, color="tab:blue")
        ax.plot([r["value"]], [y], "|", ms=14, color="k")
    ax.set_yticks(range(len(rows)), [r["method"] for r in rows], fontsize=8)
    ax.invert_yaxis()
