"""``modsoccer sensitivity``: the paired intervals of a learner against only shooting, one
cell's figures, the grid's plan, and bad input."""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from modsoccer.cli import main
from modsoccer.experiments.presets import load_preset
from modsoccer.experiments.reproduce import plan
from modsoccer.experiments.sensitivity import (
    METHODS,
    _prefixed,
    cell_name,
    cell_rows,
    cell_settings,
    draw,
    to_csv,
)
from modsoccer.experiments.statistics import (
    Episodes,
    paired_interval,
    stratified_bootstrap,
    success_pct,
)


def episodes(scored, collisions=None, primitives=100.0) -> Episodes:
    scored = np.asarray(scored, bool)
    hits = np.zeros(len(scored)) if collisions is None else np.asarray(collisions, float)
    return Episodes(scored, np.full(len(scored), primitives), hits)


def test_a_paired_interval_resamples_both_methods_at_the_same_episodes():
    rng = np.random.default_rng(0)
    base = rng.random(60) < 0.5
    better = base.copy()
    better[np.flatnonzero(~base)[:6]] = True  # scores wherever the base does, and 6 more
    a, b = [episodes(better)], [episodes(base)]
    # Paired, the gain is the share of those 6 episodes in each resample: never below 0.
    low, high = paired_interval(a, b, success_pct)
    assert 0.0 <= low < 10.0 < high
    # Unpaired intervals of the two overlap: only the pairing orders them.
    ia, ib = stratified_bootstrap(a, success_pct), stratified_bootstrap(b, success_pct)
    assert ia[0] < ib[1]
    assert paired_interval(b, b, success_pct) == (0.0, 0.0)
    with pytest.raises(ValueError, match="same runs"):
        paired_interval([episodes(better[:50])], b, success_pct)


def test_a_cell_gives_each_learner_its_gain_and_collision_ratio():
    n = 100
    base = np.arange(n) < 40  # 40 % success, a collision every episode
    learner = np.arange(n) < 70  # 70 %, half as many collisions
    cell = {
        "only_shooting": [episodes(base, np.ones(n))],
        "relearning": [episodes(learner, np.arange(n) % 2)],
        "modular": [episodes(base, np.ones(n))],  # only shooting's very episodes
    }
    rows = {r["method"]: r for r in cell_rows(0.3, 1.5, cell)}
    assert [r["method"] for r in cell_rows(0.3, 1.5, cell)] == list(METHODS)
    relearning, modular = rows["relearning"], rows["modular"]
    assert relearning["success_gain"] == pytest.approx(30.0)
    assert relearning["success_gain_separated"] == 1
    assert relearning["collision_ratio"] == pytest.approx(2.0)
    assert relearning["collision_ratio_separated"] == 1
    assert modular["success_gain"] == 0.0 and modular["success_gain_separated"] == 0
    assert modular["collision_ratio_ci"] == (1.0, 1.0)
    table = list(csv.DictReader(io.StringIO(to_csv(list(rows.values())))))
    assert table[1]["success_gain_ci_low"] != "" and table[0]["success_gain_ci_low"] == ""
    assert float(table[1]["collision_ratio"]) == pytest.approx(2.0)


def test_the_grid_is_one_experiment_a_cell_of_its_keeper(tmp_path):
    quick = load_preset("quick")
    settings = cell_settings(quick, 0.15, 0.75)
    assert settings.keeper == {"speed": 0.15, "view_range": 0.75}
    assert settings.methods == METHODS and settings.modules == "shipped_shooter"
    assert settings.module["avoid"]["steps"] == 150_000  # the calibration's avoider
    jobs = []
    for speed, view in ((0.15, 0.75), (0.3, 3.0)):
        jobs += _prefixed(plan(cell_settings(quick, speed, view), tmp_path), cell_name(speed, view))
    names = [j.name for j in jobs]
    assert len(set(names)) == len(names)
    assert all(a in names for j in jobs for a in j.after)  # each cell waits for its avoider
    assert {a.split("/")[0] for j in jobs for a in j.after} == {
        "speed=0.15_view=0.75",
        "speed=0.3_view=3",
    }


def test_the_figure_is_drawn_from_the_rows(tmp_path):
    n = 40
    rows = []
    for speed in (0.15, 0.3):
        base = np.arange(n) < 20
        cell = {m: [episodes(base, np.ones(n))] for m in METHODS}
        rows += cell_rows(speed, 1.5, cell)
    draw(rows, tmp_path / "sensitivity.png")
    assert (tmp_path / "sensitivity.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    "args",
    [["--speeds", "fast"], ["--view-ranges", "0,1"], ["--preset", "nowhere.toml"]],
)
def test_bad_grids_are_one_line_errors(tmp_path, capsys, args):
    assert main(["sensitivity", "--out", str(tmp_path / "grid"), *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error:")
    assert not (tmp_path / "grid").exists()  # nothing written for a grid it refused
