"""``modsoccer calibrate``: search the worlds the paper leaves open for the one whose four
fixed rows of Table 1 come nearest the paper's (issue 21, part 2).

A *world* is what the paper does not fix: the keeper's speed, view range and force
(``keeper.*``), the task's collision rule and the keeper's start (``world.*``), and the
episode's time limit (``episode_seconds``). A world costs one avoider trained in it (the
shooter meets no keeper: the shipped shooters serve every world) and the four fixed
coordinators evaluated in it; worlds that differ only in their time limit share the avoider.
Each world is scored by :func:`~modsoccer.experiments.calibration.fixed_rows_loss`, written
down before the search, with a 95 % interval from a bootstrap over its episodes.

A search is a TOML file (``modsoccer calibrate --config FILE``, or a shipped one by name:
``coarse``): worlds drawn by a Latin hypercube over ``[ranges]`` (a range of a pair-valued
setting, such as ``world.start.keeper_x``, draws the pair's centre and keeps its default
half-width) and ``[choices]``, each at every ``episode_seconds``, plus the explicit
``[[points]]`` (today's default world is always one). Coarse to fine is two files: the
second's ranges narrowed around the first's best worlds.

The folder it writes::

    DIR/calibration.json                  the search as run
    DIR/avoiders/<slug>-<hash>/seed<S>/   each world's avoider
    DIR/worlds/<slug>-<hash>/seed<S>/<method>/evaluation.json
    DIR/calibration.csv                   every world: settings, rows, loss terms, loss
    DIR/calibration.md                    the worlds by loss, against the paper's rows

Finished runs are kept and skipped on a rerun, a killed one resumes (the runner's rules).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import io
import json
import math
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from modsoccer.config import lookup
from modsoccer.coordination.learner import CoordinationSettings
from modsoccer.coordination.methods import FIXED
from modsoccer.coordination.runs import EVALUATION
from modsoccer.errors import UsageError
from modsoccer.experiments.calibration import (
    BASE,
    FIGURES,
    fixed_rows_loss,
    loss_terms,
    paper_rows,
)
from modsoccer.experiments.reproduce import JOBS, shipped_module
from modsoccer.experiments.runner import BACKENDS, Job, run_jobs
from modsoccer.experiments.sweep_config import digest, flatten
from modsoccer.io.atomic import atomic_path, write_json
from modsoccer.perception.switch import keeper_changes, world_changes
from modsoccer.tasks import KeeperSettings, TaskSettings

SEARCHES = ("coarse", "fine")
"""The searches the package ships (``modsoccer/experiments/calibrations/<name>.toml``)."""

AVOIDER_RECIPE: dict[str, Any] = {
    "steps": 150_000,
    "epsilon_decay_steps": 110_000,
    "eval_every": 50_000,
    "eval_episodes": 10,
    "select_candidates": 2,
    "select_episodes": 25,
}
"""The avoider's training in a candidate world: under a fifth of its default (800,000 primitives,
:data:`~modsoccer.behaviours.training.MODULE_TRAINING`), with a lighter curve and selection,
so that a world costs minutes, not twenty CPU-minutes."""

ROOTS = ("keeper", "world")
DEFAULT_WORLD = {"episode_seconds": CoordinationSettings().episode_seconds}
"""Today's world: every default, the coordinators' own time limit."""


@dataclass(frozen=True)
class SearchConfig:
    """A calibration search.

    Attributes:
        name: For the report.
        samples: Worlds drawn from ``ranges`` and ``choices`` (Latin hypercube).
        seed: Seeds the draw.
        seeds: Runs per world (shipped shooter and a fresh avoider of each seed).
        eval_episodes: Held-out episodes per fixed method and run.
        eval_seed: Their seed is ``eval_seed + run seed`` (Table 1's).
        episode_seconds: Every drawn world at each of these time limits.
        ranges: ``keeper.NAME`` / ``world.NAME`` -> ``[low, high]``.
        choices: ``keeper.NAME`` / ``world.NAME`` -> the values drawn from, in turn.
        points: Explicit worlds (dotted names, ``episode_seconds`` among them).
        avoider: The avoider's training recipe (``TrainSettings`` fields).
        bootstrap: Resamples of the loss's interval.
    """

    name: str = "custom"
    samples: int = 0
    seed: int = 0
    seeds: int = 1
    eval_episodes: int = 200
    eval_seed: int = 900_000
    episode_seconds: tuple[float, ...] = (60.0,)
    ranges: dict[str, list[float]] = field(default_factory=dict)
    choices: dict[str, list[Any]] = field(default_factory=dict)
    points: tuple[dict[str, Any], ...] = ()
    avoider: dict[str, Any] = field(default_factory=lambda: dict(AVOIDER_RECIPE))
    bootstrap: int = 200

    def __post_init__(self) -> None:
        for number in ("samples", "seeds", "eval_episodes", "bootstrap"):
            if getattr(self, number) < (0 if number == "samples" else 1):
                raise UsageError(f"{number} must be positive, got {getattr(self, number)}")
        for key, bounds in self.ranges.items():
            _check_key(key)
            if len(bounds) != 2 or not bounds[0] <= bounds[1]:
                raise UsageError(f"ranges.{key} must be [low, high], got {bounds}")
        for key, values in self.choices.items():
            _check_key(key)
            if not values:
                raise UsageError(f"choices.{key} is empty")
        if not self.episode_seconds or min(self.episode_seconds) <= 0:
            raise UsageError("episode_seconds must be positive times")


def _check_key(key: str) -> None:
    if key.partition(".")[0] not in ROOTS:
        raise UsageError(f"a searched setting is keeper.NAME or world.NAME, not {key!r}")


def load_search(name_or_path: str) -> SearchConfig:
    """A search file, or a shipped search by name (:data:`SEARCHES`)."""
    if name_or_path in SEARCHES:
        path = resources.files("modsoccer.experiments") / "calibrations" / f"{name_or_path}.toml"
        text = path.read_text()
    else:
        path = Path(name_or_path)
        if not path.is_file():
            raise UsageError(f"no calibration search {name_or_path!r}: a file or {SEARCHES}")
        text = path.read_text()
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise UsageError(f"{name_or_path}: not TOML ({error})") from None
    known = {f.name for f in dataclasses.fields(SearchConfig)}
    unknown = sorted(set(raw) - known)
    if unknown:
        raise UsageError(f"{name_or_path}: unknown key(s) {', '.join(unknown)}")
    raw.setdefault("name", Path(str(name_or_path)).stem)
    if "episode_seconds" in raw:
        raw["episode_seconds"] = tuple(float(t) for t in raw["episode_seconds"])
    raw["points"] = tuple(flatten(p) for p in raw.get("points", ()))
    raw["avoider"] = {**AVOIDER_RECIPE, **raw.get("avoider", {})}
    return SearchConfig(**raw)


def _default(key: str) -> Any:
    """The default value of ``keeper.NAME`` or ``world.NAME``."""
    root, _, name = key.partition(".")
    return lookup(KeeperSettings() if root == "keeper" else TaskSettings(), name)


def draw_worlds(config: SearchConfig) -> list[dict[str, Any]]:
    """The worlds of the search, each ``{dotted name: value}`` with ``episode_seconds``:
    today's default first, then ``points``, then the drawn ones at every time limit.
    """
    from scipy.stats import qmc

    worlds: list[dict[str, Any]] = [dict(DEFAULT_WORLD)]
    for point in config.points:
        worlds.append({**DEFAULT_WORLD, **point})
    names = [*config.ranges, *config.choices]
    if config.samples and names:
        unit = qmc.LatinHypercube(d=len(names), seed=config.seed).random(config.samples)
        for row in unit:
            world: dict[str, Any] = {}
            for u, key in zip(row, names, strict=True):
                if key in config.ranges:
                    low, high = config.ranges[key]
                    value = round(float(low + u * (high - low)), 3)
                    default = _default(key)
                    if isinstance(default, tuple):  # a range: its centre, its half-width kept
                        half = (default[1] - default[0]) / 2
                        value = [round(value - half, 3), round(value + half, 3)]
                    world[key] = value
                else:
                    values = config.choices[key]
                    world[key] = values[min(int(u * len(values)), len(values) - 1)]
            for seconds in config.episode_seconds:
                worlds.append({**world, "episode_seconds": float(seconds)})
    unique = {}
    for world in worlds:
        unique.setdefault(json.dumps(world, sort_keys=True), world)
    return list(unique.values())


def split(world: Mapping[str, Any]) -> tuple[dict, dict, float]:
    """``(keeper, world, episode_seconds)`` changes of one world, checked and typed."""
    keeper = {k.partition(".")[2]: v for k, v in world.items() if k.startswith("keeper.")}
    task = {k.partition(".")[2]: v for k, v in world.items() if k.startswith("world.")}
    return keeper_changes(keeper), world_changes(task), float(world["episode_seconds"])


def _name(values: Mapping[str, Any], recipe: Mapping[str, Any]) -> str:
    """A folder name: the world's values, short, and a hash of them and of how it is run
    (the avoider's recipe; for a world's evaluations, their episodes too).
    """
    short = "_".join(f"{k.rpartition('.')[2]}={_text(v)}" for k, v in sorted(values.items()))
    short = "".join(c if c.isalnum() or c in "._=-" else "-" for c in short)[:60] or "default"
    return f"{short}-{digest({'world': dict(values), 'avoider': dict(recipe)})}"


def plan(config: SearchConfig, out: Path) -> tuple[list[Job], list[dict]]:
    """The search's jobs, and each world's record (its folders and settings)."""
    jobs: dict[str, Job] = {}
    records = []
    for world in draw_worlds(config):
        keeper, task, seconds = split(world)
        avoider_values = {f"keeper.{k}": v for k, v in keeper.items()}
        avoider_values |= {f"world.{k}": v for k, v in task.items()}
        avoider_dir = out / "avoiders" / _name(avoider_values, config.avoider)
        # The evaluation's episodes are part of what a world's folder holds.
        evaluation = {"eval_episodes": config.eval_episodes, "eval_seed": config.eval_seed}
        world_dir = out / "worlds" / _name(world, {**config.avoider, **evaluation})
        for seed in range(config.seeds):
            train = f"avoiders/{avoider_dir.name}/seed{seed}"
            overrides = {**config.avoider, "perception": "projected"}
            overrides |= {"keeper": keeper} if keeper else {}
            overrides |= {"world": task} if task else {}
            jobs.setdefault(
                train,
                Job(
                    train,
                    f"{JOBS}:train_module",
                    {
                        "module": "avoid",
                        "seed": seed,
                        "out": str(avoider_dir / f"seed{seed}"),
                        "overrides": overrides,
                    },
                ),
            )
            shooter = shipped_module("shoot", seed)
            if shooter is None:
                raise UsageError(f"the package ships no shooter of seed {seed}: use fewer seeds")
            method_settings = {"perception": "projected", "episode_seconds": seconds}
            method_settings |= {"keeper": keeper} if keeper else {}
            method_settings |= {"world": task} if task else {}
            name = f"worlds/{world_dir.name}/seed{seed}"
            jobs[name] = Job(
                name,
                f"{JOBS}:evaluate_fixed_methods",
                {
                    "methods": list(FIXED),
                    "shoot_run": str(shooter),
                    "avoid_run": str(avoider_dir / f"seed{seed}"),
                    "settings": {method: method_settings for method in FIXED},
                    "eval_seed": config.eval_seed + seed,
                    "episodes": config.eval_episodes,
                    "out": str(world_dir / f"seed{seed}"),
                },
                after=(train,),
                done=tuple(str(world_dir / f"seed{seed}" / m / EVALUATION) for m in FIXED),
            )
        records.append({"world": world, "dir": str(world_dir), "avoider": str(avoider_dir)})
    return list(jobs.values()), records


def pooled_rows(episodes: Mapping[str, Mapping[str, list]]) -> dict[str, dict[str, float]]:
    """Table 1's three figures of each method from its episodes (pooled over runs):
    success (%), primitives per collision (all primitives if none: censored) and mean
    primitives of the scoring episodes.
    """
    rows = {}
    for method, e in episodes.items():
        scored = np.asarray(e["scored"], bool)
        primitives = np.asarray(e["primitives"], float)
        collisions = float(np.sum(e["collisions"]))
        rows[method] = {
            "success_pct": 100.0 * scored.mean(),
            "steps_to_collision": primitives.sum() / max(collisions, 1.0),
            "steps_to_shoot": float(primitives[scored].mean()) if scored.any() else math.nan,
            "censored": collisions == 0,
        }
    return rows


def loss_interval(
    episodes: Mapping[str, Mapping[str, list]], resamples: int, seed: int = 0
) -> tuple[float, float]:
    """A 95 % interval of the loss: episodes resampled with replacement within each method."""
    rng = np.random.default_rng(seed)
    losses = []
    for _ in range(resamples):
        sample = {}
        for method, e in episodes.items():
            pick = rng.integers(len(e["scored"]), size=len(e["scored"]))
            sample[method] = {k: np.asarray(v)[pick] for k, v in e.items()}
        try:
            losses.append(fixed_rows_loss(pooled_rows(sample)))
        except ValueError:  # a resample without a goal has no steps to shooting
            losses.append(math.inf)
    # Quantiles of the sample itself (no interpolation: an infinite loss stays infinite).
    low, high = np.quantile(losses, [0.025, 0.975], method="inverted_cdf")
    return float(low), float(high)


def world_result(record: dict, seeds: int, resamples: int) -> dict | None:
    """The rows, loss terms, loss and interval of one world; ``None`` until every run is in."""
    episodes: dict[str, dict[str, list]] = {m: {} for m in FIXED}
    extra: dict[str, dict[str, float]] = {m: {} for m in FIXED}
    for seed in range(seeds):
        for method in FIXED:
            path = Path(record["dir"]) / f"seed{seed}" / method / "evaluation.json"
            try:
                result = json.loads(path.read_text())
            except (OSError, ValueError):
                return None
            for key, values in result["per_episode"].items():
                episodes[method].setdefault(key, []).extend(values)
            for key in ("time_limit_pct", "collisions_unseen_pct"):
                if result.get(key) is not None:
                    extra[method][key] = extra[method].get(key, 0.0) + result[key] / seeds
    rows = pooled_rows(episodes)
    try:
        terms = loss_terms(rows)
        loss = sum(terms.values())
    except ValueError:
        terms, loss = {}, math.inf
    low, high = loss_interval(episodes, resamples)
    return {
        **record,
        "rows": {m: {**rows[m], **extra[m]} for m in FIXED},
        "terms": terms,
        "loss": loss,
        "loss_ci": [low, high],
    }


def _csv(results: list[dict]) -> str:
    keys = sorted({k for r in results for k in r["world"]})
    header = ["rank", "loss", "loss_ci_low", "loss_ci_high", *keys]
    for method in FIXED:
        header += [f"{method}_{f}" for f in FIGURES]
        header += [f"{method}_time_limit_pct"]
    terms = sorted({t for r in results for t in r["terms"]})
    header += [f"term_{t}" for t in terms]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    for rank, r in enumerate(results, 1):
        row = [rank, _num(r["loss"]), _num(r["loss_ci"][0]), _num(r["loss_ci"][1])]
        row += [_text(r["world"][k]) if k in r["world"] else "" for k in keys]
        for method in FIXED:
            figures = r["rows"][method]
            row += [_num(figures[f]) for f in FIGURES]
            row += [_num(figures.get("time_limit_pct"))]
        row += [_num(r["terms"].get(t)) for t in terms]
        writer.writerow(row)
    return buffer.getvalue()


def _text(value: Any) -> str:
    return value if isinstance(value, str) else json.dumps(value)


def _num(value: Any) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _markdown(config: SearchConfig, results: list[dict], top: int = 10) -> str:
    paper = paper_rows()
    lines = [
        f"# Calibration search `{config.name}`",
        "",
        f"{len(results)} worlds, {config.seeds} run(s) each, {config.eval_episodes} held-out "
        "episodes per fixed method and run; avoider recipe "
        f"{json.dumps(config.avoider, sort_keys=True)}. Loss: "
        "`modsoccer.experiments.calibration.fixed_rows_loss` (0 is the paper's rows), its 95 % "
        "interval from a bootstrap over episodes.",
        "",
        "| rank | world | loss (95 % interval) | "
        + " | ".join(f"{m}: success / collision x / shoot x" for m in FIXED)
        + " |",
        "| --- | --- | --- | " + " | ".join("---" for _ in FIXED) + " |",
    ]

    def cells(rows: Mapping[str, Mapping[str, float]]) -> list[str]:
        out = []
        base = rows[BASE]
        for m in FIXED:
            r = rows[m]
            c = r["steps_to_collision"] / base["steps_to_collision"]
            s = r["steps_to_shoot"] / base["steps_to_shoot"]
            out.append(f"{r['success_pct']:.1f} / {c:.3g} / {s:.3g}")
        return out

    lines.append("| paper | | 0 | " + " | ".join(cells(paper)) + " |")
    for rank, r in enumerate(results[:top], 1):
        world = ", ".join(f"{k}={v}" for k, v in sorted(r["world"].items()))
        loss = f"{r['loss']:.2f} ({r['loss_ci'][0]:.2f}-{r['loss_ci'][1]:.2f})"
        lines.append(f"| {rank} | {world} | {loss} | " + " | ".join(cells(r["rows"])) + " |")
    default = next((r for r in results if r["world"] == DEFAULT_WORLD), None)
    if default is not None:
        lines += [
            "",
            f"Today's default world: loss {default['loss']:.2f}, rank "
            f"{results.index(default) + 1} of {len(results)}.",
        ]
    return "\n".join(lines) + "\n"


def calibrate(
    config: SearchConfig,
    out: str | Path,
    backend: str = "local",
    address: str | None = None,
    workers: int | None = None,
    progress: bool = True,
) -> dict:
    """Run (or resume) the search in ``out``; returns its worlds by loss and the best one."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    record = {"config": dataclasses.asdict(config)}
    path = out / "calibration.json"
    if path.is_file():
        previous = json.loads(path.read_text())
        if previous != json.loads(json.dumps(record)):
            raise UsageError(f"{out} holds another search: use another --out")
    else:
        write_json(path, record)
    jobs, records = plan(config, out)
    outcomes = run_jobs(
        jobs,
        workers=workers or (os.cpu_count() or 1),
        progress=progress,
        backend=backend,
        address=address,
    )
    failed = sorted(name for name, o in outcomes.items() if not o.ok)
    results = [
        r for r in (world_result(rec, config.seeds, config.bootstrap) for rec in records) if r
    ]
    results.sort(key=lambda r: r["loss"])
    with atomic_path(out / "calibration.csv") as tmp:
        Path(tmp).write_text(_csv(results))
    with atomic_path(out / "calibration.md") as tmp:
        Path(tmp).write_text(_markdown(config, results))
    return {
        "worlds": len(records),
        "finished": len(results),
        "failed": failed,
        "best": results[0] if results else None,
        "table": str(out / "calibration.md"),
    }


def add_parser(subparsers) -> None:
    """Register ``modsoccer calibrate``."""
    p = subparsers.add_parser(
        "calibrate",
        help="search the keeper and world the paper leaves open, on Table 1's fixed rows",
        description=__doc__.splitlines()[0],
    )
    p.add_argument("--config", required=True, help=f"a search file, or one of {SEARCHES}")
    p.add_argument("--out", required=True, help="the search's folder")
    p.add_argument("--backend", default="local", help=f"{' or '.join(BACKENDS)}")
    p.add_argument("--address", default=None, help="the Ray cluster (default: start one here)")
    p.add_argument("--workers", type=int, default=None, help="runs at once (default: all cores)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Entry point of ``modsoccer calibrate``."""
    summary = calibrate(
        load_search(args.config),
        args.out,
        args.backend,
        args.address,
        args.workers,
        progress=not args.no_progress,
    )
    print(f"{summary['finished']} of {summary['worlds']} worlds scored: {summary['table']}")
    if summary["failed"]:
        print(f"failed: {', '.join(summary['failed'])}")
    return 1 if summary["failed"] else 0
