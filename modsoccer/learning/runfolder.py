"""A learning run's folder: its file names, what each holds, and how it is read back.

The learning loop (:mod:`modsoccer.learning.loop`) writes a run folder; evaluation,
coordination and experiments read it. Nothing else knows the layout.

- ``checkpoint.npz``: everything the run needs to continue bit for bit (Q table, random
  states, counters, curve, candidates, best table), :mod:`modsoccer.learning.checkpoint` format.
  It is the one source of truth: every other file is written from it, right after it.
- ``best.npz``: the best Q table (of the curve evaluations, or of the final selection).
- ``run.json``: what the run is and where it stands (settings, counters, last curve point,
  selection), for people and scripts; ``done`` once the run is complete.
- ``curve.csv`` / ``curve.png``: the learning curve.

Each file is written under a temporary name and renamed when complete, so a kill leaves the
old file or the new one. A kill between two renames can leave ``run.json`` one save behind the
checkpoint; :func:`load_run` refuses such a folder in one line (resume it first), so that no
reader takes a mixed folder for a consistent one.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from modsoccer.errors import UsageError
from modsoccer.io.atomic import atomic_path
from modsoccer.learning.checkpoint import load_checkpoint
from modsoccer.learning.qtable import QTable

CHECKPOINT = "checkpoint.npz"
BEST = "best.npz"
RUN_JSON = "run.json"
CURVE_CSV = "curve.csv"
CURVE_PNG = "curve.png"

# The curve's columns and their types (ints are written as ints, NaN as an empty cell).
CURVE_COLUMNS: tuple[tuple[str, type], ...] = (
    ("env_steps", int),
    ("wall_seconds", float),
    ("episodes", int),
    ("lem_stage", int),
    ("success_pct", float),
    ("mean_return", float),
    ("mean_steps_to_shoot", float),
    ("mean_steps_to_collision", float),
    ("train_success_pct", float),
    ("policy_change_pct", float),
)
CURVE_NAMES = tuple(name for name, _ in CURVE_COLUMNS)
WALL_COLUMNS = ("wall_seconds",)  # the columns that differ between equal runs
SAVES_ARRAY = "loop/saves"  # the checkpoint's count of saves, which run.json repeats


def curve_row(values: list[float]) -> dict[str, Any]:
    """One curve point as a dict of typed values (``None`` for NaN: never scored)."""
    out: dict[str, Any] = {}
    for (name, kind), value in zip(CURVE_COLUMNS, values, strict=True):
        value = float(value)
        out[name] = None if math.isnan(value) else kind(value)
    return out


def write_curve_csv(path: Path, curve: list[list[float]]) -> None:
    """Write the curve as CSV, atomically: a header, then one typed row per point."""
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(CURVE_NAMES)
        for values in curve:
            writer.writerow(["" if v is None else v for v in curve_row(values).values()])


def read_curve_csv(path: str | Path) -> list[dict[str, Any]]:
    """The rows of a ``curve.csv`` as typed dicts (``None`` where a cell is empty)."""
    kinds = dict(CURVE_COLUMNS)
    with open(path, newline="") as f:
        return [
            {k: (None if v == "" else kinds.get(k, float)(float(v))) for k, v in row.items()}
            for row in csv.DictReader(f)
        ]


def read_run_json(run_dir: str | Path) -> dict:
    """The ``run.json`` of a run folder, or a one-line :class:`UsageError`."""
    path = Path(run_dir) / RUN_JSON
    if not path.is_file():
        raise UsageError(f"{run_dir} is not a learning run: it has no {RUN_JSON}")
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise UsageError(f"{path} is damaged: {error}") from None
    if not isinstance(record, dict) or "settings" not in record or "seed" not in record:
        raise UsageError(f"{path} is damaged: it lacks settings or seed")
    return record


def is_finished(run_dir: str | Path) -> bool:
    """Whether ``run_dir`` holds a complete run (its run.json says done, and agrees with its
    checkpoint): a finished run is never redone.
    """
    try:
        record = read_run_json(run_dir)
        checkpoint = load_checkpoint(Path(run_dir) / CHECKPOINT)
    except UsageError:
        return False
    return bool(record.get("done")) and record.get("saves") == _saves(checkpoint)


def _saves(checkpoint) -> int | None:
    """How many times the run had saved when ``checkpoint`` was written (``run.json`` records
    the same count when it is written from that checkpoint's state).
    """
    saves = checkpoint.arrays.get(SAVES_ARRAY)
    return None if saves is None else int(saves)


@dataclass(frozen=True)
class Run:
    """A run folder read back.

    Attributes:
        settings: The run's settings, as stored (a JSON object).
        q: The Q table asked for (``last`` or ``best``).
        record: Its ``run.json``, with ``q_steps``: the primitives the table was trained for
            (the best table may predate the end).
        folder: Where it was read from.
    """

    settings: dict
    q: QTable
    record: dict
    folder: Path
    context: dict[str, np.ndarray]
    """What acting on ``q`` needs besides it: the mapper of a split table (``mapper/...``
    arrays), or nothing."""


def load_run(run_dir: str | Path, which: str = "last") -> Run:
    """Read a run folder's settings and its ``last`` (checkpoint) or ``best`` Q table.

    Raises:
        UsageError: The folder holds no run, a damaged one, or one interrupted between two of
            its files' writes (``run.json`` behind the checkpoint: resume it to mend).
    """
    run_dir = Path(run_dir)
    if which not in ("last", "best"):
        raise UsageError(f"--which must be last or best, got {which!r}")
    if not (run_dir / CHECKPOINT).is_file() or not (run_dir / RUN_JSON).is_file():
        raise UsageError(f"{run_dir} is not a learning run: it needs {RUN_JSON} and {CHECKPOINT}")
    record = read_run_json(run_dir)
    last = load_checkpoint(run_dir / CHECKPOINT, expect={"seed": record["seed"]})
    if record.get("saves") != _saves(last):
        raise UsageError(
            f"{run_dir} was interrupted while saving (its run.json is older than its "
            f"checkpoint): resume it to mend the folder"
        )
    checkpoint = last
    if which == "best":
        if not (run_dir / BEST).is_file():
            raise UsageError(f"{run_dir} holds no {BEST}")
        checkpoint = load_checkpoint(run_dir / BEST, expect={"seed": record["seed"]})
    q = QTable.from_arrays(checkpoint.arrays)
    # best.npz keeps its mapper as mapper/...; the checkpoint as the learner's hidden/mapper/...
    prefix = "mapper/" if which == "best" else "hidden/mapper/"
    context = {
        "mapper/" + k.removeprefix(prefix): v
        for k, v in checkpoint.arrays.items()
        if k.startswith(prefix)
    }
    return Run(record["settings"], q, {**record, "q_steps": checkpoint.steps}, run_dir, context)


def plot_curve(
    curve: list[list[float]],
    path: Path,
    title: str,
    avoid: bool = False,
    selection: list[dict] | None = None,
) -> None:
    """Success (steps per collision for the avoider) and mean return against environment
    steps and against wall seconds (PNG); the final selection's re-evaluated candidates, when
    given, are marked on the score against steps.
    """
    # A Figure of its own, not pyplot's: drawing here must not switch the caller's backend
    # (a notebook's inline figures).
    from matplotlib.figure import Figure
    from matplotlib.ticker import FuncFormatter

    data = np.array(curve, float)
    score = CURVE_NAMES.index("mean_steps_to_collision" if avoid else "success_pct")
    ret = CURVE_NAMES.index("mean_return")
    fig = Figure(figsize=(9, 6))
    axes = fig.subplots(2, 2, sharey="row")
    for col, (x, label) in enumerate(
        [(data[:, 0], "environment steps (primitives)"), (data[:, 1], "wall seconds")]
    ):
        axes[0, col].plot(x, data[:, score], marker="o")
        axes[1, col].plot(x, data[:, ret], marker="o", color="tab:orange")
        axes[1, col].set_xlabel(label)
    if selection:
        axes[0, 0].scatter(
            [r["steps"] for r in selection if "score" in r],
            [r["score"] for r in selection if "score" in r],
            marker="x",
            color="tab:red",
            zorder=3,
            label="re-evaluated for the selection",
        )
        chosen = [r for r in selection if r.get("selected")]
        axes[0, 0].scatter(
            [r["steps"] for r in chosen],
            [r["score"] for r in chosen],
            marker="*",
            s=160,
            color="tab:red",
            zorder=4,
            label="selected (best.npz)",
        )
        axes[0, 0].legend(fontsize="small")
    for ax in axes[:, 0]:  # primitives in thousands, so that tick labels do not collide
        ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x / 1000:.0f}k"))
    axes[0, 0].set_ylabel("steps per collision" if avoid else "success of shooting (%)")
    axes[1, 0].set_ylabel("mean return")
    fig.suptitle(title)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=90)
