"""The loss a world of Table 1 is calibrated on: how far its four fixed rows are from the
paper's, on unit-free figures (issue 21, part 2).

The paper leaves the keeper's speed, range, force and start, the collision rule and the time
limit open. They are calibrated on the rows that learn nothing (only shooting, summation,
avoidance switching, shooting switching) and the learning rows are then predicted. The rows'
absolute steps depend on the paper's unknown step length and field, so the loss compares
each row's success of shooting (points) and its steps to collision and to shooting as ratios
to only shooting's. It was written down before any world was searched
(``docs/decisions.md``, "Calibrating the world on the fixed rows").
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from modsoccer.coordination.methods import FIXED
from modsoccer.experiments.report import PAPER_TABLE1

SUCCESS_SCALE = 10.0
"""Points of success that cost as much as a factor of e in a ratio."""
BASE = "only_shooting"
FIGURES = ("success_pct", "steps_to_collision", "steps_to_shoot")
"""A row's figures, in ``PAPER_TABLE1``'s order."""


def paper_rows() -> dict[str, dict[str, float]]:
    """The paper's fixed rows: success (%), steps to collision and to shooting."""
    return {method: dict(zip(FIGURES, PAPER_TABLE1[method], strict=True)) for method in FIXED}


def loss_terms(rows: Mapping[str, Mapping[str, float]]) -> dict[str, float]:
    """Each term of :func:`fixed_rows_loss`, named ``<method>/<figure>``.

    Args:
        rows: Per fixed method, ``success_pct``, ``steps_to_collision`` and
            ``steps_to_shoot`` (as ``table1.csv`` holds them).

    Returns:
        Squared success differences over :data:`SUCCESS_SCALE` for every row, and squared log
        differences of the two steps ratios to only shooting's for every other row.

    Raises:
        ValueError: A row is missing, or a steps figure is not positive (a method that never
            collided or never shot has no ratio to compare).
    """
    paper = paper_rows()
    missing = [m for m in FIXED if m not in rows]
    if missing:
        raise ValueError(f"the loss needs every fixed row; missing {', '.join(missing)}")
    terms = {}
    for method in FIXED:
        ours, theirs = rows[method], paper[method]
        terms[f"{method}/success"] = (
            (ours["success_pct"] - theirs["success_pct"]) / SUCCESS_SCALE
        ) ** 2
        if method == BASE:
            continue
        for figure in ("steps_to_collision", "steps_to_shoot"):
            values = (ours[figure], rows[BASE][figure])
            if not all(v is not None and v > 0 for v in values):
                raise ValueError(f"{method} {figure}: no positive value to take a ratio of")
            ratio = values[0] / values[1]
            target = theirs[figure] / paper[BASE][figure]
            terms[f"{method}/{figure}"] = math.log(ratio / target) ** 2
    return terms


def fixed_rows_loss(rows: Mapping[str, Mapping[str, float]]) -> float:
    """The calibration loss of a world: the sum of :func:`loss_terms` (0 is the paper's)."""
    return sum(loss_terms(rows).values())
