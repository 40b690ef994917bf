"""Table 1's intervals (a stratified bootstrap over runs and episodes), the orderings they
allow, and Table 2's convergence rule, on made-up outcomes worked out by hand."""

from __future__ import annotations

import numpy as np
import pytest

from modsoccer.experiments.orderings import order, orderings
from modsoccer.experiments.report import PAPER_TABLE1
from modsoccer.experiments.statistics import (
    CONVERGED,
    NOT_CONVERGED,
    NOT_LEARNED,
    Episodes,
    final_level,
    proportion_interval,
    separated,
    steps_to_collision,
    steps_to_shoot,
    stratified_bootstrap,
    success_pct,
)

PAPER_COLUMNS = ("paper_success_pct", "paper_steps_to_collision", "paper_steps_to_shoot")


def run(goals: int, n: int, primitives: float = 100.0, collisions: float = 2.0) -> Episodes:
    return Episodes(np.arange(n) < goals, np.full(n, primitives), np.full(n, collisions))


def test_one_run_of_half_goals_gives_the_binomial_interval():
    # Resampling 100 episodes of 50 goals draws Binomial(100, 0.5) goals: its 2.5 and 97.5 %
    # quantiles are 40 and 60.
    low, high = stratified_bootstrap([run(50, 100)], success_pct)
    assert low == pytest.approx(40, abs=1.5) and high == pytest.approx(60, abs=1.5)
    assert low < 50 < high


def test_runs_are_resampled_as_well_as_episodes():
    # Two runs, one all goals and one none: episodes within each never vary, and the mean
    # of two runs drawn is 0, 50 or 100 % with chances 1/4, 1/2, 1/4.
    assert stratified_bootstrap([run(10, 10), run(0, 10)], success_pct) == (0.0, 100.0)
    # Ten such runs, five each way: 10 x Binomial(10, 0.5), whose 95 % interval is 20-80.
    runs = [run(10, 10)] * 5 + [run(0, 10)] * 5
    assert stratified_bootstrap(runs, success_pct) == (20.0, 80.0)


def test_steps_are_resampled_as_the_table_computes_them():
    # 100 primitives and 2 collisions an episode: 50 steps to collision whatever is drawn.
    assert stratified_bootstrap([run(50, 100)], steps_to_collision) == (50.0, 50.0)
    assert stratified_bootstrap([run(50, 100, collisions=0.0)], steps_to_collision) == (
        10_000.0,
        10_000.0,
    )  # no collision: the primitives themselves, as the evaluation reports it
    assert stratified_bootstrap([run(50, 100)], steps_to_shoot) == (100.0, 100.0)
    # No goal in any resample: no steps to shooting, and no interval.
    assert stratified_bootstrap([run(0, 10)], steps_to_shoot) is None
    assert stratified_bootstrap([], success_pct) is None


def test_the_interval_is_reproducible():
    runs = [Episodes(np.random.default_rng(s).random(50) < 0.4) for s in range(4)]
    first = stratified_bootstrap(runs, success_pct)
    assert stratified_bootstrap(runs, success_pct) == first
    assert stratified_bootstrap(runs, success_pct, seed=1) != first


def test_an_evaluation_without_episodes_keeps_its_success_count():
    episodes = Episodes.of({"episodes": 40, "success_pct": 25.0})
    assert episodes.scored.sum() == 10 and len(episodes.scored) == 40
    assert np.isnan(steps_to_collision(episodes, np.zeros((1, 40), int))).all()
    recorded = Episodes.of(
        {"per_episode": {"scored": [1, 0], "primitives": [30, 600], "collisions": [0, 3]}}
    )
    assert steps_to_collision(recorded, np.array([[0, 1]])).tolist() == [210.0]


def test_methods_are_ordered_only_where_their_intervals_separate():
    assert separated((50, 60), (40, 49)) == 1 and separated((40, 49), (50, 60)) == -1
    assert separated((40, 55), (50, 60)) == 0 and separated(None, (1, 2)) == 0
    assert order("relearning", "only_shooting", (40, 55), (50, 60)) == "not separated"
    assert order("relearning", "only_shooting", (30, 45), (50, 60)) == "relearning < only_shooting"
    # Success intervals made up (the other columns have none); the paper's Table 1 values.
    rows = [
        {"method": m, **dict(zip(PAPER_COLUMNS, paper, strict=True))}
        for m, paper in PAPER_TABLE1.items()
    ]
    by = {r["method"]: r for r in rows}
    by["only_shooting"] |= {"success_pct_ci_low": 45.0, "success_pct_ci_high": 52.0}
    by["relearning"] |= {"success_pct_ci_low": 53.0, "success_pct_ci_high": 60.0}
    by["modular"] |= {"success_pct_ci_low": 50.0, "success_pct_ci_high": 58.0}
    lines = {line.split(" | ")[0]: line for line in orderings(rows) if line.startswith("| ")}
    assert lines["| relearning vs only_shooting"].split(" | ")[1] == (
        "relearning > only_shooting, as the paper"
    )
    assert lines["| modular vs only_shooting"].split(" | ")[1] == (
        "not separated; the paper: modular > only_shooting"
    )


def test_wilson_interval_by_hand():
    # 20 goals of 40: centre 0.5, half-width 1.96 sqrt(1/160 + 1.96^2/6400) / (1 + 1.96^2/40).
    low, high = proportion_interval(50.0, 40)
    assert (low, high) == pytest.approx((35.20, 64.80), abs=0.01)
    assert proportion_interval(0.0, 40)[1] == pytest.approx(8.76, abs=0.01)  # not empty at 0


def test_a_flat_curve_has_not_learned():
    # 80 episodes a point: the last point's interval is about 38.1-59.5 %.
    assert final_level([48.75, 50.0, 47.5, 50.0, 48.75], 80) == (NOT_LEARNED, None)


def test_a_curve_that_rises_then_stays_converged_where_it_entered_its_final_interval():
    curve = [35.0, 40.0, 55.0, 62.5, 60.0, 61.25]  # final interval about 50.3-71.2 %
    assert final_level(curve, 80) == (CONVERGED, 2)
    # A dip out of the interval later moves the date to after it.
    assert final_level([35.0, 55.0, 45.0, 60.0, 62.5, 61.25], 80) == (CONVERGED, 3)
    # A curve that reaches its level only at its last point was still moving.
    assert final_level([35.0, 40.0, 42.5, 61.25], 80) == (NOT_CONVERGED, None)
    # A rise of 20 points resolved on 80 episodes a point (final interval 49.0-70.0 %), not
    # on 10 (31.3-83.2 %): there the same curve has not measurably learned.
    assert final_level([40.0, 45.0, 60.0, 60.0, 60.0], 80) == (CONVERGED, 2)
    assert final_level([40.0, 45.0, 60.0, 60.0, 60.0], 10) == (NOT_LEARNED, None)
    # Unmeasured points are left out.
    assert final_level([None, 35.0, float("nan"), 60.0, 61.25], 80) == (CONVERGED, 3)


def test_a_curve_that_falls_to_zero_is_dated_like_any_other():
    # Q-decomposition's curves in the paper preset end at 0 %: in floating point the Wilson
    # bound at 0 came out 3e-16, so the last point fell outside its own interval and the
    # report failed with an IndexError. The interval at 0 % (80 episodes) is 0-4.6 %.
    assert proportion_interval(0.0, 80)[0] == 0.0
    assert proportion_interval(100.0, 80)[1] == 100.0
    assert final_level([40.0, 20.0, 2.5, 0.0, 1.25, 0.0], 80) == (CONVERGED, 2)
    assert final_level([40.0, 20.0, 10.0, 0.0], 80) == (NOT_CONVERGED, None)
