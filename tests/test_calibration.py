"""The calibration loss of Table 1's fixed rows, against values worked out by hand."""

from __future__ import annotations

import math

import pytest

from modsoccer.experiments.calibration import fixed_rows_loss, loss_terms, paper_rows


def test_the_papers_own_rows_cost_nothing():
    assert fixed_rows_loss(paper_rows()) == pytest.approx(0.0, abs=1e-12)


def test_a_world_off_by_ten_points_and_a_factor_of_e_costs_one_a_term():
    rows = paper_rows()
    rows["summation"]["success_pct"] += 10.0  # one success term of 1
    rows["summation"]["steps_to_collision"] *= math.e  # its collision ratio e times the paper's
    # Only shooting's steps scale every other row's ratios: twice as long to shoot divides
    # the three shooting ratios by 2.
    rows["only_shooting"]["steps_to_shoot"] *= 2.0
    terms = loss_terms(rows)
    assert terms["summation/success"] == pytest.approx(1.0)
    assert terms["summation/steps_to_collision"] == pytest.approx(1.0)
    for method in ("summation", "avoidance_switching", "shooting_switching"):
        assert terms[f"{method}/steps_to_shoot"] == pytest.approx(math.log(2.0) ** 2)
    assert fixed_rows_loss(rows) == pytest.approx(2.0 + 3 * math.log(2.0) ** 2)
    assert "only_shooting/steps_to_collision" not in terms  # its ratios are 1 by definition


def test_a_row_that_never_collided_is_refused():
    rows = paper_rows()
    rows["avoidance_switching"]["steps_to_collision"] = None
    with pytest.raises(ValueError, match="avoidance_switching steps_to_collision"):
        fixed_rows_loss(rows)
    del rows["summation"]
    with pytest.raises(ValueError, match="missing summation"):
        fixed_rows_loss(rows)
