"""What made a figure is recorded with it, and a run of other versions is warned about."""

from __future__ import annotations

import mujoco

from modsoccer.io.provenance import describe, provenance, version_warning


def test_provenance_names_the_versions_running_now():
    record = provenance()
    assert record["mujoco"] == mujoco.__version__
    assert set(record) >= {"modsoccer", "commit", "dirty", "python", "dm_control", "numpy"}
    assert record["gl"] in ("egl", "osmesa")
    assert f"mujoco {mujoco.__version__}" in describe(record)


def test_a_run_of_the_same_versions_is_not_warned_about():
    assert version_warning(provenance(), "runs/x") is None


def test_a_run_of_another_mujoco_is_warned_about_in_one_line():
    made = {**provenance(), "mujoco": "3.2.0"}
    line = version_warning(made, "runs/x")
    assert line is not None and "\n" not in line
    assert "runs/x" in line and "mujoco 3.2.0" in line and mujoco.__version__ in line
    assert "dm_control" not in line


def test_a_run_that_recorded_no_versions_is_warned_about():
    assert "records no versions" in version_warning(None, "runs/old")
