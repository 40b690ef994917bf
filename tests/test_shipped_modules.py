"""The module runs the package ships load and score exactly as their provenance records."""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import pytest

from modsoccer.evaluation import evaluate_run
from modsoccer.experiments.reproduce import shipped_module

FOLDER = Path(str(resources.files("modsoccer.data") / "modules"))
PROVENANCE = json.loads((FOLDER / "provenance.json").read_text())


@pytest.mark.parametrize("name", sorted(PROVENANCE))
def test_a_shipped_module_scores_as_recorded(name):
    module, seed = name.split("-seed")
    run = shipped_module(module, int(seed))
    assert run is not None and run.name == name
    check = {k: v for k, v in PROVENANCE[name]["check"].items() if k != "command"}
    result = evaluate_run(str(run), episodes=10, seed=12345, which="best")
    assert result["module"] == module
    assert {k: result[k] for k in check} == check
