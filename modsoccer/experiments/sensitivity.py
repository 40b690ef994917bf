"""``modsoccer sensitivity``: in which worlds learning the coordination pays (issue 21).

Re-learning's and modular learning's success and steps to collision against only shooting's,
over a grid of the two keeper settings the paper leaves open and that decide how dangerous it
is: its chasing ``speed`` and its ``view_range``. Each cell of the grid is one experiment of
``modsoccer reproduce`` (a preset's budgets; the package's shooters, which meet no keeper; an
avoider trained in the cell's world with the calibration's recipe; only shooting, re-learning
and modular learning on the same held-out episodes), so each cell has its own report and
resumes like any experiment. The learners are compared with only shooting by a paired
bootstrap over those episodes (:func:`~modsoccer.experiments.statistics.paired_interval`).

The folder it writes::

    DIR/sensitivity.json                     the grid as run
    DIR/speed=S_view=V/                      one cell: a reproduce folder (report.md, ...)
    DIR/sensitivity.csv                      every cell and method: figures, intervals, gains
    DIR/sensitivity.png                      the gains over the grid
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import json
import math
import os
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from modsoccer.coordination.runs import EVALUATION, read_result
from modsoccer.errors import UsageError
from modsoccer.experiments import report
from modsoccer.experiments.calibrate import AVOIDER_RECIPE
from modsoccer.experiments.presets import PRESETS, ReproduceSettings, load_preset
from modsoccer.experiments.reproduce import plan, record_settings, stored_settings
from modsoccer.experiments.runner import Job, run_jobs
from modsoccer.experiments.statistics import (
    Episodes,
    paired_interval,
    separated,
    steps_to_collision,
    stratified_bootstrap,
    success_pct,
)
from modsoccer.io.atomic import atomic_path, write_json

SPEEDS = (0.15, 0.3, 0.45)
"""The keeper's chasing speeds, m/s: slow, today's 0.3, nearly the car's 0.5."""
VIEW_RANGES = (0.75, 1.5, 3.0)
"""How far it sees the car, m: only near it, half the field, the whole field (today's)."""
BASE = "only_shooting"
LEARNERS = ("relearning", "modular")
METHODS = (BASE, *LEARNERS)


def cell_name(speed: float, view_range: float) -> str:
    """A cell's folder: ``speed=0.3_view=3.0``."""
    return f"speed={speed:g}_view={view_range:g}"


def cell_settings(base: ReproduceSettings, speed: float, view_range: float) -> ReproduceSettings:
    """The experiment of one cell: ``base``'s budgets and episodes, its keeper at ``speed``
    and ``view_range``, the package's shooters and an avoider trained in that world (the
    calibration's recipe unless ``base`` gives the avoider's), the three methods compared.
    """
    avoid = {**AVOIDER_RECIPE, **base.module.get("avoid", {})}
    return dataclasses.replace(
        base,
        name=f"{base.name}-{cell_name(speed, view_range)}",
        keeper={**base.keeper, "speed": speed, "view_range": view_range},
        modules="shipped_shooter",
        module={**base.module, "avoid": avoid},
        methods=METHODS,
    )


def _prefixed(jobs: Sequence[Job], prefix: str) -> list[Job]:
    return [
        dataclasses.replace(
            j, name=f"{prefix}/{j.name}", after=tuple(f"{prefix}/{a}" for a in j.after)
        )
        for j in jobs
    ]


def cell_episodes(folder: Path, seeds: int) -> dict[str, list[Episodes]] | None:
    """Each method's runs of held-out episodes in a cell; ``None`` until all are in."""
    out: dict[str, list[Episodes]] = {}
    for method in METHODS:
        runs = []
        for seed in range(seeds):
            result = read_result(folder / f"seed{seed}" / method / EVALUATION)
            if result is None:
                return None
            runs.append(Episodes.of(result))
        out[method] = runs
    return out


def _pooled(runs: Sequence[Episodes], statistic) -> float:
    """The mean over runs of a run's figure over all its episodes."""
    values = [float(statistic(r, np.arange(len(r.scored))[None, :])[0]) for r in runs]
    return float(np.mean(values))


def cell_rows(speed: float, view_range: float, episodes: dict[str, list[Episodes]]) -> list[dict]:
    """The figures of one cell: each method's success and steps to collision with their
    intervals, and each learner's gain over only shooting (points of success, and the ratio
    of steps to collision), paired intervals, and whether they separate from no gain.
    """
    rows = []
    base = episodes[BASE]
    for method in METHODS:
        runs = episodes[method]
        row: dict = {"speed": speed, "view_range": view_range, "method": method}
        for name, statistic in (
            ("success_pct", success_pct),
            ("steps_to_collision", steps_to_collision),
        ):
            row[name] = _pooled(runs, statistic)
            row[f"{name}_ci"] = stratified_bootstrap(runs, statistic)
        if method != BASE:
            gain = paired_interval(runs, base, success_pct)
            ratio = paired_interval(runs, base, steps_to_collision, relative=True)
            row["success_gain"] = row["success_pct"] - _pooled(base, success_pct)
            row["success_gain_ci"] = gain
            row["success_gain_separated"] = separated(gain, (0.0, 0.0))
            row["collision_ratio"] = row["steps_to_collision"] / _pooled(base, steps_to_collision)
            row["collision_ratio_ci"] = ratio
            row["collision_ratio_separated"] = separated(ratio, (1.0, 1.0))
        rows.append(row)
    return rows


COLUMNS = (
    "speed",
    "view_range",
    "method",
    "success_pct",
    "success_pct_ci",
    "steps_to_collision",
    "steps_to_collision_ci",
    "success_gain",
    "success_gain_ci",
    "success_gain_separated",
    "collision_ratio",
    "collision_ratio_ci",
    "collision_ratio_separated",
)


def to_csv(rows: Sequence[dict]) -> str:
    """The rows as CSV, each interval as two columns ``*_low``, ``*_high``."""
    header = []
    for c in COLUMNS:
        header += [f"{c}_low", f"{c}_high"] if c.endswith("_ci") else [c]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    for row in rows:
        cells = []
        for c in COLUMNS:
            value = row.get(c)
            if c.endswith("_ci"):
                cells += ["", ""] if value is None else [f"{v:.4g}" for v in value]
            elif isinstance(value, float):
                cells.append("" if math.isnan(value) else f"{value:.4g}")
            else:
                cells.append("" if value is None else str(value))
        writer.writerow(cells)
    return buffer.getvalue()


def draw(rows: Sequence[dict], path: Path) -> None:
    """``sensitivity.png``: for each learner, its success gain (points) and its ratio of steps
    to collision over only shooting's, over the grid; each cell printed with its 95 %
    interval, framed where the interval excludes no gain.
    """
    from matplotlib.colors import TwoSlopeNorm
    from matplotlib.figure import Figure

    speeds = sorted({r["speed"] for r in rows})
    views = sorted({r["view_range"] for r in rows})
    fig = Figure(figsize=(11, 8.5), layout="constrained")
    axes = fig.subplots(len(LEARNERS), 2, squeeze=False)
    panels = (
        ("success_gain", "success gain over only shooting (points)", lambda v: v, 0.0),
        ("collision_ratio", "steps to collision / only shooting's (log2)", np.log2, 0.0),
    )
    for i, learner in enumerate(LEARNERS):
        for j, (key, title, scale, centre) in enumerate(panels):
            grid = np.full((len(views), len(speeds)), np.nan)
            ax = axes[i][j]
            for r in (r for r in rows if r["method"] == learner):
                y, x = views.index(r["view_range"]), speeds.index(r["speed"])
                grid[y, x] = scale(r[key])
                ci = r[f"{key}_ci"]
                text = f"{r[key]:.3g}" + ("" if ci is None else f"\n[{ci[0]:.3g}, {ci[1]:.3g}]")
                bold = r[f"{key}_separated"] != 0
                ax.text(
                    x,
                    y,
                    text,
                    ha="center",
                    va="center",
                    fontsize=9,
                    fontweight="bold" if bold else "normal",
                )
            # Paler than the extremes, so that the printed figures stay legible.
            bound = 1.5 * max(1.0, float(np.nanmax(np.abs(grid - centre))))
            norm = TwoSlopeNorm(centre, centre - bound, centre + bound)
            image = ax.imshow(grid, origin="lower", cmap="RdBu", norm=norm, aspect="auto")
            fig.colorbar(image, ax=ax, shrink=0.8)
            ax.set_xticks(range(len(speeds)), [f"{s:g}" for s in speeds])
            ax.set_yticks(range(len(views)), [f"{v:g}" for v in views])
            ax.set_xlabel("keeper speed (m/s)")
            ax.set_ylabel("keeper view range (m)")
            ax.set_title(f"{learner}: {title}", fontsize=10)
    fig.suptitle("Where learning the coordination pays (bold: 95 % interval excludes no gain)")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=90)


def sensitivity(
    base: ReproduceSettings,
    out: str | Path,
    speeds: Sequence[float] = SPEEDS,
    view_ranges: Sequence[float] = VIEW_RANGES,
    workers: int = 1,
    progress: bool = True,
) -> dict:
    """Run (or resume) the grid in ``out``; write its CSV and figure; return a summary."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    record = {
        "base": dataclasses.asdict(base),
        "speeds": list(speeds),
        "view_ranges": list(view_ranges),
    }
    path = out / "sensitivity.json"
    if path.is_file():
        stored, current = json.loads(path.read_text()), json.loads(json.dumps(record))
        stored["base"] = stored_settings(stored["base"], current["base"])
        if stored != current:
            raise UsageError(f"{out} holds another grid: use another --out")
    write_json(path, record)
    cells = [(s, v, cell_settings(base, s, v)) for s in speeds for v in view_ranges]
    jobs = []
    for speed, view, settings in cells:
        name = cell_name(speed, view)
        record_settings(settings, out / name, workers)
        jobs += _prefixed(plan(settings, out / name), name)
    # Every cell's jobs at once (an avoider first, then its three methods), so that the
    # workers stay busy; then each cell's report from its finished runs' outcomes.
    start = time.perf_counter()
    outcomes = run_jobs(jobs, workers, progress)
    seconds = time.perf_counter() - start
    failed = sorted(n for n, o in outcomes.items() if not o.ok)
    rows = []
    for speed, view, settings in cells:
        name = cell_name(speed, view)
        episodes = cell_episodes(out / name, settings.seeds)
        if episodes is None:
            continue
        mine = {k.split("/", 1)[1]: o for k, o in outcomes.items() if k.startswith(f"{name}/")}
        report.write(settings, out / name, mine, seconds, workers)
        rows += cell_rows(speed, view, episodes)
    with atomic_path(out / "sensitivity.csv") as tmp:
        Path(tmp).write_text(to_csv(rows))
    if rows:
        draw(rows, out / "sensitivity.png")
    return {"cells": len(cells), "finished": len(rows) // len(METHODS), "failed": failed}


def _floats(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise UsageError(f"not a list of numbers separated by commas: {text!r}") from None
    if not values or min(values) <= 0:
        raise UsageError(f"expected positive numbers, got {text!r}")
    return values


def add_parser(subparsers) -> None:
    """Register ``modsoccer sensitivity``."""
    p = subparsers.add_parser(
        "sensitivity",
        help="the learners against only shooting over a grid of keeper speed and view range",
        description=__doc__.splitlines()[0],
    )
    p.add_argument("--preset", default="quick", help=f"budgets and episodes: {PRESETS} or a file")
    p.add_argument("--seeds", type=int, default=1, help="runs per cell (default 1)")
    p.add_argument("--speeds", default=",".join(f"{s:g}" for s in SPEEDS), help="m/s, commas")
    p.add_argument(
        "--view-ranges", default=",".join(f"{v:g}" for v in VIEW_RANGES), help="m, commas"
    )
    p.add_argument("--out", required=True, help="the grid's folder")
    p.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Entry point of ``modsoccer sensitivity``."""
    base = dataclasses.replace(load_preset(args.preset), seeds=args.seeds)
    summary = sensitivity(
        base,
        args.out,
        _floats(args.speeds),
        _floats(args.view_ranges),
        workers=args.workers or (os.cpu_count() or 1),
        progress=not args.no_progress,
    )
    print(
        f"{summary['finished']} of {summary['cells']} cells: {Path(args.out) / 'sensitivity.csv'}"
    )
    if summary["failed"]:
        print(f"failed: {', '.join(summary['failed'])}")
    return 1 if summary["failed"] else 0
