"""Budgets in primitives, the package's unit of experience: what the paper's modular pipeline
spent in all (its two modules' training and the coordination's learning), which a deep RL
baseline is given for budget parity (issue 23) and against which every learner's curve is
drawn.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from modsoccer.behaviours.spec import MODULES
from modsoccer.errors import UsageError
from modsoccer.learning.runfolder import read_run_json

PARITY = "parity"  # a budget of what the modular pipeline spent in all


def module_primitives(run: str | Path) -> int:
    """Primitives a module's training run spent in all (its ``run.json``'s ``steps``: its best
    table may be of fewer, but the run paid for them all).
    """
    return int(read_run_json(run)["steps"])


def pipeline_primitives(runs: Mapping[str, str | Path], coordination_steps: int) -> dict:
    """What a coordinator's pipeline spent: each module's training (``runs``, by module) and
    the coordination's ``coordination_steps``, and their sum (``total``).
    """
    modules = {m: module_primitives(runs[m]) for m in MODULES}
    return {
        "module_primitives": modules,
        "coordination_primitives": int(coordination_steps),
        "total": sum(modules.values()) + int(coordination_steps),
    }


def budget(spec: int | str, runs: Mapping[str, str | Path], coordination_steps: int) -> dict:
    """A baseline's budget in primitives: ``spec`` itself, or with :data:`PARITY` what the
    modular pipeline spent in all (:func:`pipeline_primitives`).

    Raises:
        UsageError: ``spec`` is neither :data:`PARITY` nor a positive int.
    """
    spent = pipeline_primitives(runs, coordination_steps)
    if spec == PARITY:
        primitives = spent["total"]
    elif isinstance(spec, int) and not isinstance(spec, bool) and spec > 0:
        primitives = spec
    else:
        raise UsageError(f"baseline budget must be {PARITY} or a positive int, got {spec!r}")
    return {
        "primitives": primitives,
        "parity_primitives": spent["total"],
        "module_primitives": spent["module_primitives"],
        "coordination_primitives": spent["coordination_primitives"],
    }
