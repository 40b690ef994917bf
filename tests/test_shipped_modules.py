"""The module runs the package ships load and score exactly as their provenance records.

An episode is chaotic: its collisions move with the mujoco and dm_control releases. So the
exact check holds only under the versions that recorded it, and those must be the versions
`requirements.lock` pins, which `make setup` installs: a refreshed lock fails the first test
until the modules are re-made (`modsoccer/data/modules/README.md`).
"""

from __future__ import annotations

import json
import re
from importlib import resources
from pathlib import Path

import pytest

from modsoccer.behaviours.evaluation import evaluate_run
from modsoccer.experiments.reproduce import shipped_module
from modsoccer.io.provenance import EPISODE_PACKAGES, provenance

FOLDER = Path(str(resources.files("modsoccer.data") / "modules"))
PROVENANCE = json.loads((FOLDER / "provenance.json").read_text())
LOCK = Path(__file__).resolve().parents[1] / "requirements.lock"


def _locked(package: str) -> str:
    """The version ``requirements.lock`` pins for ``package``."""
    name = package.replace("_", "-")
    found = re.search(rf"^{re.escape(name)}==([^\s;\\]+)", LOCK.read_text(), re.MULTILINE)
    assert found, f"{name} is not pinned in {LOCK.name}"
    return found.group(1)


@pytest.mark.parametrize("name", sorted(PROVENANCE))
def test_a_shipped_module_was_made_under_the_locked_versions(name):
    made = PROVENANCE[name]["versions"]
    run = json.loads((FOLDER / name / "run.json").read_text())
    assert run["provenance"]["mujoco"] == made["mujoco"]  # the record is the run's own
    for package in EPISODE_PACKAGES:
        assert made[package] == _locked(package), (
            f"{name} was made under {package} {made[package]}, the lock pins "
            f"{_locked(package)}: re-make it (modsoccer/data/modules/README.md)"
        )


@pytest.mark.parametrize("name", sorted(PROVENANCE))
def test_a_shipped_module_scores_as_recorded(name):
    """Exact under the versions that recorded the check, the locked ones (test above)."""
    made = PROVENANCE[name]["versions"]
    now = provenance()
    other = [f"{p} {now[p]} (recorded {made[p]})" for p in EPISODE_PACKAGES if now[p] != made[p]]
    if other:
        pytest.skip(f"episodes differ under {', '.join(other)}: install requirements.lock")
    module, seed = name.split("-seed")
    run = shipped_module(module, int(seed))
    assert run is not None and run.name == name
    check = {k: v for k, v in PROVENANCE[name]["check"].items() if k != "command"}
    result = evaluate_run(str(run), episodes=10, seed=12345, which="best")
    assert result["module"] == module
    assert {k: result[k] for k in check} == check
