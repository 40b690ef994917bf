"""A learning loop's state as named arrays, and back: the checkpoint's codec.

:func:`loop_arrays` and :func:`restore_loop` mirror each other key by key, so that a run
restored from its checkpoint goes on exactly as the run that wrote it would have: the Q table,
the learner's own state and hidden-state splits, the training environment's random state, the
loop's counters, its curve (wall seconds apart, since equal runs share the rest bit for bit),
the selection so far, the best table and the candidates.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from modsoccer.learning import runfolder
from modsoccer.learning.qtable import QTable

if TYPE_CHECKING:  # the loop imports this module: its type only, for annotations
    from modsoccer.learning.loop import LearningLoop

WALL = runfolder.CURVE_NAMES.index("wall_seconds")
COUNTERS = ("steps", "episodes", "updates", "phase", "next_eval", "next_checkpoint")


@dataclass
class TableSnapshot:
    """A snapshot of a Q table: the best one, or a candidate of the final selection."""

    score: float
    steps: int
    values: np.ndarray
    visits: np.ndarray
    context: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)


def loop_arrays(loop: LearningLoop) -> dict[str, np.ndarray]:
    """Everything :func:`restore_loop` needs to continue ``loop``, as named arrays."""
    learner = loop.learner
    arrays = dict(loop.q.to_arrays())
    arrays |= {f"learner/{k}": v for k, v in learner.state_arrays().items()}
    if learner.hidden is not None:
        arrays |= learner.hidden.to_arrays()
    arrays |= _env_rng_arrays(learner.macro.env.random_state)
    curve = np.array(loop.curve, float).reshape(-1, len(runfolder.CURVE_COLUMNS))
    arrays |= {
        "loop/counters": np.array([getattr(loop, name) for name in COUNTERS], np.int64),
        runfolder.SAVES_ARRAY: np.int64(loop.saves),
        "loop/last_greedy": np.array(
            [] if loop._last_greedy is None else loop._last_greedy, np.int64
        ),
        "loop/recent": np.array(loop.recent, bool),
        "loop/curve": np.delete(curve, WALL, axis=1),
        "loop/curve_wall": curve[:, WALL],
        "loop/times": np.array([loop.wall, loop.selection_seconds]),
        "loop/selection": np.array(
            [[r["steps"], r["curve_score"], r["score"]] for r in loop.selection], float
        ).reshape(-1, 3),
    }
    arrays |= _tables("loop/best", [loop.best] if loop.best else [])
    arrays |= _tables("loop/candidates", loop.candidates)
    return arrays


def restore_loop(loop: LearningLoop, a: dict[str, np.ndarray]) -> None:
    """Set ``loop`` (and its learner) to the state :func:`loop_arrays` wrote into ``a``."""
    learner = loop.learner
    loop.q = learner.q = QTable.from_arrays(a)
    if learner.hidden is not None:
        learner.hidden.restore(a)
    learner.restore_state(
        {k.removeprefix("learner/"): v for k, v in a.items() if k.startswith("learner/")}
    )
    _set_env_rng(learner.macro.env.random_state, a)
    for name, value in zip(COUNTERS, a["loop/counters"], strict=True):
        setattr(loop, name, int(value))
    loop.saves = int(a[runfolder.SAVES_ARRAY])
    loop._last_greedy = a["loop/last_greedy"] if len(a["loop/curve"]) else None
    loop.recent = [bool(v) for v in a["loop/recent"]]
    curve = np.insert(a["loop/curve"], WALL, a["loop/curve_wall"], axis=1)
    loop.curve = [list(map(float, row)) for row in curve]
    loop.wall, loop.selection_seconds = (float(v) for v in a["loop/times"])
    loop.selection = [
        {"steps": int(steps), "curve_score": float(curve), "score": float(score)}
        for steps, curve, score in a["loop/selection"]
    ]
    best = _untables(a, "loop/best")
    loop.best = best[0] if best else None
    loop.candidates = _untables(a, "loop/candidates")


def _env_rng_arrays(random_state: np.random.RandomState) -> dict[str, np.ndarray]:
    state = random_state.get_state()
    return {
        "env_rng/key": np.asarray(state[1]),
        "env_rng/misc": np.array([state[2], state[3]], np.int64),
        "env_rng/gauss": np.array([state[4]]),
    }


def _set_env_rng(random_state: np.random.RandomState, a: dict[str, np.ndarray]) -> None:
    misc = a["env_rng/misc"]
    random_state.set_state(
        (
            "MT19937",
            a["env_rng/key"].astype(np.uint32),
            int(misc[0]),
            int(misc[1]),
            float(a["env_rng/gauss"][0]),
        )
    )


def _tables(prefix: str, tables: list[TableSnapshot]) -> dict[str, np.ndarray]:
    """Snapshots as named arrays, one set each (a table that grows by splitting states has
    snapshots of different sizes).
    """
    out = {f"{prefix}/count": np.int64(len(tables))}
    for i, t in enumerate(tables):
        out |= {
            f"{prefix}/{i}/values": t.values,
            f"{prefix}/{i}/visits": t.visits,
            f"{prefix}/{i}/meta": np.array([t.score, t.steps], float),
            **{f"{prefix}/{i}/context/{k}": v for k, v in t.context.items()},
        }
    return out


def _untables(arrays: dict[str, np.ndarray], prefix: str) -> list[TableSnapshot]:
    tables = []
    for i in range(int(arrays[f"{prefix}/count"])):
        score, steps = arrays[f"{prefix}/{i}/meta"]
        context = f"{prefix}/{i}/context/"
        tables.append(
            TableSnapshot(
                float(score),
                int(steps),
                arrays[f"{prefix}/{i}/values"],
                arrays[f"{prefix}/{i}/visits"],
                {k.removeprefix(context): v for k, v in arrays.items() if k.startswith(context)},
            )
        )
    return tables
