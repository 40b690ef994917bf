"""Which module a summed-values arbitrator follows, before and after its modules learned on
(issue 22: why Q-decomposition collapses).

Q-decomposition starts from the trained modules' tables and goes on learning each of them
on-policy; its arbitrator takes ``argmax_a Q_shoot(s_1, a) + Q_avoid(s_2, a)``. This compares
the modules at the start (the shipped tables) and at the end of a run (its checkpoint's
``learner/modules/<i>``) over the composite states the run visited, weighted by its visits:
how often the summed action is the shooter's own greedy action and how often the avoider's,
and each module's spread (``max_a Q - min_a Q``), which decides who wins the sum.

    python -m modsoccer.experiments.diagnostics dominance --run DIR/seed0/q_decomposition
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from modsoccer.coordination.base import ModuleTables
from modsoccer.coordination.runs import EVALUATION, read_result
from modsoccer.learning.checkpoint import load_checkpoint
from modsoccer.learning.runfolder import CHECKPOINT


def dominance(
    tables: tuple[np.ndarray, np.ndarray],
    parts: tuple[np.ndarray, np.ndarray],
    visits: np.ndarray,
) -> dict[str, float]:
    """How the summed values decide over the visited composite states.

    Args:
        tables: The shooter's and the avoider's Q tables.
        parts: Each composite state's shooting and avoiding state.
        visits: Visits of each composite state (the weights; unvisited states left out).

    Returns:
        ``follows_shooter`` and ``follows_avoider`` (visit-weighted shares of the states where
        the summed greedy action is that module's own greedy action; both where they agree),
        and ``shooter_spread`` and ``avoider_spread`` (visit-weighted mean spreads).
    """
    seen = visits > 0
    weights = visits[seen]
    shoot, avoid = tables[0][parts[0][seen]], tables[1][parts[1][seen]]
    summed = (shoot + avoid).argmax(axis=1)
    return {
        "follows_shooter": float(np.average(summed == shoot.argmax(axis=1), weights=weights)),
        "follows_avoider": float(np.average(summed == avoid.argmax(axis=1), weights=weights)),
        "shooter_spread": float(np.average(np.ptp(shoot, axis=1), weights=weights)),
        "avoider_spread": float(np.average(np.ptp(avoid, axis=1), weights=weights)),
    }


def run_dominance(run: str | Path) -> dict[str, dict[str, float]]:
    """:func:`dominance` of a learner's run folder at its start and at its end.

    Raises:
        ValueError: If the run keeps no module tables of its own (only the later learners
            that learn their modules do: Q-decomposition, W-learning's Q-tables are fixed).
    """
    run = Path(run)
    evaluation = read_result(run / EVALUATION)
    if evaluation is None:
        raise ValueError(f"{run} has no {EVALUATION}: not a finished learner run")
    where = {m: (run / p).resolve() for m, p in evaluation["modules"].items()}
    start = ModuleTables.from_runs(where["shoot"], where["avoid"])
    arrays = load_checkpoint(run / CHECKPOINT).arrays
    if "learner/modules/0" not in arrays:
        raise ValueError(f"{run}'s learner keeps no module tables of its own")
    end = (arrays["learner/modules/0"], arrays["learner/modules/1"])
    visits = arrays["q/visits"].sum(axis=1)
    return {
        "start": dominance((start.shoot, start.avoid), start.parts, visits),
        "end": dominance(end, start.parts, visits),
    }


def print_dominance(args: argparse.Namespace) -> None:
    """The ``dominance`` command: each run's figures, one JSON line a run."""
    for run in args.run:
        print(json.dumps({"run": run, **run_dominance(run)}, sort_keys=True))
