"""A sweep's configuration: the TOML file of ``modsoccer sweep`` read and checked
(:class:`SweepConfig`), the points it expands to, which swept setting each method reads, and
the names and hashes that a setting's folders are made of.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from modsoccer.behaviours.spec import MODULES
from modsoccer.coordination.methods import ALL_LEARNERS, ALL_METHODS, METHODS
from modsoccer.errors import UsageError
from modsoccer.experiments.presets import PRESETS

METRICS = ("success_pct", "mean_steps_to_collision", "mean_steps_to_shoot")

EXAMPLE_TOML = """\
name = "isodata-clusters"
seeds = 3                    # runs 0..2, or a list such as [0, 4, 7]
methods = ["modular", "relearning", "summation"]  # Table 1's; "shoot"/"avoid": modules
modules = "train"            # or "shipped": the package's runs where settings are default
eval_episodes = 100          # held-out greedy episodes a coordinator run
eval_seed = 900_000          # their seed: eval_seed + run seed

[coordination]               # CoordinationSettings of every coordinator
perception = "projected"
[method.modular]             # ... of one
steps = 150_000
[module.avoid]               # TrainSettings of a module
steps = 400_000

[grid]                       # every combination of these
"coordination.modular.n_clusters" = [3, 4, 6]
"method.modular.modular.merge_distance" = [0.0, 1.0]

[[points]]                   # and/or a list of settings, each with every grid combination
"coordination.perception" = "projected"
[[points]]                   # (settings that go together: modules and coordinators see alike)
"coordination.perception" = "camera"
"module.shoot.perception" = "camera"
"module.avoid.perception" = "camera"

[plot]                       # one metric against one swept setting (plot.png)
metric = "success_pct"
against = "coordination.modular.n_clusters"
"""

EXAMPLE = (
    "example (isodata.toml):\n\n"
    + "".join(f"  {line}\n" if line else "\n" for line in EXAMPLE_TOML.splitlines())
    + """
  modsoccer sweep --config isodata.toml --out sweeps/isodata
  modsoccer sweep --config isodata.toml --out /shared/isodata --backend ray --address HEAD:6379

With --backend ray each run is one Ray task and writes into --out itself: on a cluster that
folder must be shared by every node (the same path everywhere), and every node needs
modsoccer[ray] installed. Only the runs' small summaries travel back through Ray.
"""
)


@dataclass(frozen=True)
class SweepConfig:
    """What ``modsoccer sweep`` runs (the module docstring and ``--help`` show a file).

    Attributes:
        name: The sweep's name.
        seeds: The run seeds (an int ``n`` in TOML: ``0 .. n - 1``).
        methods: Coordinators (Table 1's six, the later ones of issue 22) and modules
            (``shoot``, ``avoid``) to run; ``paper`` (the six, the default) or ``all`` as a
            preset's ``methods`` names them.
        modules: ``shipped``: a module with no settings of its own, for a seed the package
            ships a run of, is that run (unless the module is one of ``methods``); ``train``:
            every module is trained here.
        eval_episodes: Held-out greedy episodes of a coordinator run.
        eval_seed: Their seed is ``eval_seed + run seed`` (as in ``modsoccer reproduce``).
        learner_table: The learners' table evaluated, ``last`` or ``best`` (as in
            ``modsoccer reproduce``).
        convergence_tol_pct: A learner has converged from the first curve point after which
            its greedy policy never changes by more than this (``convergence_steps``).
        module: Base ``TrainSettings`` overrides per module.
        coordination: Base ``CoordinationSettings`` overrides of every coordinator.
        method: Base ``CoordinationSettings`` overrides per coordinator.
        grid: Swept name -> values; every combination is a setting.
        points: Settings (swept name -> value), each combined with every grid combination.
        metrics: The summary's markdown columns (the CSV holds every numeric result).
        plot: ``metric`` and ``against`` (a swept name) of ``plot.png``.
    """

    name: str = "sweep"
    seeds: tuple[int, ...] = (0, 1)
    methods: tuple[str, ...] = METHODS
    modules: str = "shipped"
    eval_episodes: int = 100
    eval_seed: int = 900_000
    convergence_tol_pct: float = 2.0
    learner_table: str = "last"
    module: dict[str, dict] = field(default_factory=dict)
    coordination: dict[str, Any] = field(default_factory=dict)
    method: dict[str, dict] = field(default_factory=dict)
    grid: dict[str, list] = field(default_factory=dict)
    points: tuple[dict, ...] = ()
    metrics: tuple[str, ...] = METRICS
    plot: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        seeds = self.seeds
        if isinstance(seeds, int) and not isinstance(seeds, bool):
            if seeds < 1:
                raise UsageError(f"seeds must be at least 1, got {seeds}")
            seeds = range(seeds)
        if not isinstance(seeds, list | tuple | range) or not seeds:
            raise UsageError(f"seeds must be a count or a non-empty list, got {self.seeds!r}")
        if any(not isinstance(s, int) or isinstance(s, bool) or s < 0 for s in seeds):
            raise UsageError(f"seeds must be non-negative integers, got {list(seeds)}")
        if len(set(seeds)) != len(seeds):
            raise UsageError(f"seeds repeat: {list(seeds)}")
        object.__setattr__(self, "seeds", tuple(seeds))
        methods = self.methods
        if isinstance(methods, str):  # a preset's "paper" or "all", or names with commas
            methods = {"paper": METHODS, "all": ALL_METHODS}.get(methods, methods.split(","))
        methods = tuple(m.strip() for m in methods)
        unknown = [m for m in methods if m not in (*ALL_METHODS, *MODULES)]
        if unknown or not methods:
            choices = ", ".join((*ALL_METHODS, *MODULES))
            raise UsageError(f"unknown methods {unknown}: choose from {choices}")
        object.__setattr__(self, "methods", tuple(dict.fromkeys(methods)))
        if self.modules not in ("shipped", "train"):
            raise UsageError(f"modules must be shipped or train, got {self.modules!r}")
        if self.eval_episodes < 1:
            raise UsageError(f"eval_episodes must be positive, got {self.eval_episodes}")
        for name in ("module", "coordination", "method", "grid", "plot"):
            if not isinstance(getattr(self, name), Mapping):
                raise UsageError(f"{name} must be a table, got {getattr(self, name)!r}")
        unknown = sorted(set(self.module) - set(MODULES))
        if unknown:
            raise UsageError(f"[module] has tables for shoot and avoid only, not {unknown}")
        unknown = sorted(set(self.method) - set(ALL_METHODS))
        if unknown:
            raise UsageError(f"[method] has tables for {', '.join(ALL_METHODS)}, not {unknown}")
        # Unquoted dotted TOML keys arrive as nested tables: the same names, flattened.
        object.__setattr__(self, "grid", flatten(self.grid))
        for key, values in self.grid.items():
            split_key(key)
            if not isinstance(values, list) or not values:
                raise UsageError(f"grid {key!r} must be a non-empty list of values")
        points = (self.points,) if isinstance(self.points, Mapping) else tuple(self.points)
        if any(not isinstance(point, Mapping) for point in points):
            raise UsageError(f"each of points must be a table, got {list(points)!r}")
        points = tuple(flatten(point) for point in points)
        for point in points:
            for key in point:
                split_key(key)
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "metrics", tuple(self.metrics))
        unknown = sorted(set(self.plot) - {"metric", "against"})
        if unknown:
            raise UsageError(f"[plot] takes metric and against, not {unknown}")
        check_plot(self, self.plot)

    @property
    def swept(self) -> tuple[str, ...]:
        """Every swept name, grid first, in the file's order."""
        names = dict.fromkeys(self.grid)
        for point in self.points:
            names.update(dict.fromkeys(point))
        return tuple(names)


def check_plot(config: SweepConfig, plot: Mapping[str, str]) -> None:
    """Refuse a plot against a setting the sweep does not sweep."""
    against = plot.get("against")
    if against is not None and against not in config.swept:
        swept = ", ".join(config.swept) or "nothing"
        raise UsageError(f"plot against {against!r}: the sweep sweeps {swept}")


def split_key(key: str) -> tuple[str, str | None, str]:
    """``(root, target, name)`` of a swept name: ``coordination.X`` -> ``("coordination",
    None, "X")``, ``method.M.X`` -> ``("method", M, "X")``, ``module.m.X`` ->
    ``("module", m, "X")``; anything else is refused in one line.
    """
    root, _, rest = key.partition(".")
    if root == "coordination" and rest:
        return root, None, rest
    target, _, name = rest.partition(".")
    if root == "method" and target in ALL_METHODS and name:
        return root, target, name
    if root == "module" and target in MODULES and name:
        return root, target, name
    raise UsageError(
        f"swept setting {key!r}: name it coordination.NAME, method.METHOD.NAME or "
        "module.shoot.NAME / module.avoid.NAME"
    )


def load_config(name_or_path: str) -> SweepConfig:
    """A sweep file, or a ``modsoccer reproduce`` preset (by name or file): a sweep of one
    setting over the preset's seeds and Table 1's six methods.
    """
    if name_or_path in PRESETS:
        from importlib import resources

        path = resources.files("modsoccer.experiments") / "presets" / f"{name_or_path}.toml"
        where = f"preset {name_or_path}"
    else:
        path = Path(name_or_path)
        if not path.is_file():
            raise UsageError(f"no sweep file {name_or_path!r}")
        where = str(path)
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as error:
        raise UsageError(f"{where} is not valid TOML: {error}") from None
    # A reproduce preset's hidden states (the learners again, splitting) as a swept setting.
    if raw.pop("hidden_states", False):
        grid = raw.setdefault("grid", {})
        grid["coordination.hidden.enabled"] = [False, True]
    hidden = raw.pop("hidden", {})
    if hidden:
        coordination = raw.setdefault("coordination", {})
        coordination["hidden"] = {**coordination.get("hidden", {}), **hidden}
    # A preset's deep RL baselines (issue 23) are run by reproduce alone: their settings are
    # read only when they run, so a preset that merely describes them sweeps as it is.
    if raw.pop("baselines", ()):
        raise UsageError(f"{where}: a sweep does not run the deep RL baselines: use reproduce")
    raw.pop("baseline_methods", None)
    raw.pop("baseline", None)
    known = {f.name for f in dataclasses.fields(SweepConfig)}
    unknown = sorted(set(raw) - known)
    if unknown:
        raise UsageError(f"{where}: unknown keys {unknown}; known are {sorted(known)}")
    return SweepConfig(**raw)


def flatten(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested tables as dotted names: ``{"modular": {"n_clusters": 4}}`` ->
    ``{"modular.n_clusters": 4}`` (so that a later table changes fields, not whole groups).
    """
    out: dict[str, Any] = {}
    for key, value in table.items():
        if isinstance(value, Mapping):
            out |= flatten(value, f"{prefix}{key}.")
        else:
            out[prefix + key] = value
    return out


def settings_points(config: SweepConfig) -> list[dict[str, Any]]:
    """The sweep's settings, each a dict of swept name -> value: every grid combination with
    every point (one empty setting when nothing is swept).
    """
    keys = list(config.grid)
    combos = [
        dict(zip(keys, values, strict=True)) for values in itertools.product(*config.grid.values())
    ]
    points = [dict(p) for p in config.points] or [{}]
    return [{**combo, **point} for point in points for combo in combos]


# The CoordinationSettings fields a fixed coordinator's run reads (jobs.evaluate_fixed builds
# it, then evaluates it with these), and the groups only some methods read: a field outside a
# method's share neither names nor changes its runs, so that sweeping modular learning's
# settings evaluates summation once.
FIXED_FIELDS = ("method", "perception", "episode_seconds", "macro")
GROUP_METHODS = {
    "switching": ("avoidance_switching", "shooting_switching"),
    "modular": ("modular",),
}


def reads(method: str, name: str) -> bool:
    """Whether coordinator ``method``'s runs read ``CoordinationSettings`` field ``name``."""
    if name in GROUP_METHODS:
        return method in GROUP_METHODS[name]
    return method in ALL_LEARNERS or name in FIXED_FIELDS


def applies(key: str, method: str) -> bool:
    """Whether swept ``key`` changes ``method``'s runs (coordinators use both modules)."""
    root, target, name = split_key(key)
    if method in MODULES:
        return root == "module" and target == method
    if root == "module":
        return True
    return (root == "coordination" or target == method) and reads(method, name.split(".")[0])


def _value_text(value: Any) -> str:
    if isinstance(value, list | tuple):
        return "+".join(_value_text(v) for v in value)
    return str(value).lower() if isinstance(value, bool) else str(value)


def slug(values: Mapping[str, Any], limit: int = 60) -> str:
    """A short readable folder name of swept values (``n_clusters=4_steps=1500``)."""
    parts = []
    for key, value in values.items():
        root, target, name = split_key(key)
        short = f"{target}.{name}" if root == "module" else name
        parts.append(f"{short}={_value_text(value)}")
    text = re.sub(r"[^A-Za-z0-9._+=-]+", "-", "_".join(parts))[:limit].strip("-_")
    return text or "base"


def digest(record: Any) -> str:
    """8 hex digits of a JSON-ready record (keys sorted: the same settings, the same hash)."""
    text = json.dumps(record, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:8]
