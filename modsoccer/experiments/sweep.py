"""``modsoccer sweep``: runs over methods, seeds and settings, summarised over seeds.

Runs go to the cores of this machine (``--backend local``) or to a Ray cluster (``ray``).

A sweep is a TOML file: the base settings (the keys of a ``modsoccer reproduce`` preset, so
that a preset is a sweep of one setting), the methods, the seeds, and what to vary: a
``[grid]`` (every combination of its values) and/or ``[[points]]`` (a list of settings, each
point combined with each grid combination). Swept names are dotted and rooted where the
setting lives: ``coordination.NAME`` (every coordinator), ``method.METHOD.NAME`` (one
coordinator), ``module.shoot.NAME`` / ``module.avoid.NAME`` (a module's training).

A run is (method, seed, settings), made by the job functions ``modsoccer reproduce`` uses
(:mod:`.jobs`). Modules are trained once per (seed, module settings) and shared by every
coordinator of that seed that uses them, so a point that only changes coordinator settings
trains nothing. Each setting's folder is named by a short slug of its swept values and a hash
of its resolved settings (two spellings of one setting share a folder; a changed default makes
a new one), with the resolved settings beside the runs::

    DIR/sweep.json                                 the sweep as run
    DIR/modules/<module>/<slug>-<hash>/settings.json, seed<S>/   module runs
    DIR/runs/<method>/<slug>-<hash>/settings.json, seed<S>/      coordinator runs
    DIR/results.csv  summary.csv  summary.md  plot.png  summary.json

Finished runs are skipped on a rerun (also by a sweep of another grid that shares them), a
killed one resumes, a failed one is reported and does not sink the others.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import itertools
import json
import os
import re
import time
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from modsoccer.errors import UsageError
from modsoccer.experiments.reproduce import FIXED, JOBS, LEARNING, shipped_module
from modsoccer.experiments.runner import BACKENDS, Job, Outcome, run_jobs

MODULES = ("shoot", "avoid")
COORDINATORS = (*FIXED, *LEARNING)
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
        methods: Coordinators (Table 1's six) and modules (``shoot``, ``avoid``) to run.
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
    methods: tuple[str, ...] = COORDINATORS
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
        methods = (self.methods,) if isinstance(self.methods, str) else tuple(self.methods)
        unknown = [m for m in methods if m not in (*COORDINATORS, *MODULES)]
        if unknown or not methods:
            choices = ", ".join((*COORDINATORS, *MODULES))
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
        unknown = sorted(set(self.method) - set(COORDINATORS))
        if unknown:
            raise UsageError(f"[method] has tables for {', '.join(COORDINATORS)}, not {unknown}")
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
    if root == "method" and target in COORDINATORS and name:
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
    from modsoccer.experiments.presets import PRESETS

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
    return method in LEARNING or name in FIXED_FIELDS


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


@dataclass(frozen=True)
class Run:
    """One run of the sweep: (method, seed, setting).

    Attributes:
        name: Its folder, relative to the sweep's (``runs/modular/n_clusters=4-1a2b3c4d/seed0``).
        method: A coordinator or a module.
        seed: The run seed.
        setting: Its setting's folder name (``<slug>-<hash>``): the summary's row.
        values: The swept values that apply to it.
        job: The job whose outcome holds its summary.
        grouped: The job runs several runs; its summary is keyed by run name.
    """

    name: str
    method: str
    seed: int
    setting: str
    values: dict[str, Any]
    job: str
    grouped: bool = False


@dataclass(frozen=True)
class Plan:
    """The sweep's jobs, its runs, and the resolved settings to write beside each setting's
    runs (setting folder, relative to the sweep's -> record).
    """

    jobs: list[Job]
    runs: list[Run]
    settings: dict[str, dict]


def _resolved_module(config: SweepConfig, module: str, values: Mapping[str, Any]):
    from modsoccer.training import settings_for

    flat = flatten(config.module.get(module, {}))
    flat |= {
        split_key(k)[2]: v for k, v in values.items() if split_key(k)[:2] == ("module", module)
    }
    s = settings_for(module, flat, f"module.{module}.")
    s.check()
    return flat, s


def _resolved_coordinator(config: SweepConfig, method: str, values: Mapping[str, Any]):
    from modsoccer.config import override
    from modsoccer.coordination import CoordinationSettings

    flat = flatten(config.coordination) | flatten(config.method.get(method, {}))
    for key, value in values.items():
        root, target, name = split_key(key)
        if root == "coordination" or (root == "method" and target == method):
            flat[name] = value
    flat["method"] = method
    s = override(CoordinationSettings(), flat, "coordination.")
    s.check()
    flat = {k: v for k, v in flat.items() if reads(method, k.split(".")[0])}
    read = {k: v for k, v in dataclasses.asdict(s).items() if reads(method, k)}
    return flat, read


def plan(config: SweepConfig, out: str | Path) -> Plan:
    """The sweep's jobs and runs, every setting resolved (and so checked) before any runs."""
    out = Path(out)
    jobs: dict[str, Job] = {}
    runs: dict[str, Run] = {}
    records: dict[str, dict] = {}
    fixed_groups: dict[str, list[dict]] = {}  # group job name -> its runs' kwargs
    fixed_after: dict[str, tuple[str, ...]] = {}

    def add_job(job: Job) -> None:
        if job.name in jobs and jobs[job.name] != job:
            raise AssertionError(f"two different jobs named {job.name}")  # a planning bug
        jobs[job.name] = job

    for values in settings_points(config):
        modules: dict[str, dict] = {}  # module -> its identity at this setting
        for module in MODULES:
            mine = {k: v for k, v in values.items() if applies(k, module)}
            flat, s = _resolved_module(config, module, mine)
            resolved = dataclasses.asdict(s)
            setting = f"{slug(mine)}-{digest({'module': module, 'settings': resolved})}"
            shipped = config.modules == "shipped" and not flat and module not in config.methods
            modules[module] = {
                "setting": setting,
                "flat": flat,
                "shipped": shipped,
                "values": mine,
                "record": {"module": module, "swept": mine, "settings": resolved},
            }
        wanted = {m for m in config.methods if m in MODULES}
        wanted |= set(MODULES) if any(m in COORDINATORS for m in config.methods) else set()

        def module_run(module: str, seed: int, modules=modules) -> tuple[str, str | None]:
            """The run folder of ``module`` for ``seed``, and the job making it (if any)."""
            info = modules[module]
            if info["shipped"] and (path := shipped_module(module, seed)) is not None:
                return str(path), None
            where = f"modules/{module}/{info['setting']}"
            name = f"{where}/seed{seed}"
            records[where] = info["record"]
            kwargs = {"module": module, "seed": seed, "out": str(out / name)}
            add_job(Job(name, f"{JOBS}:train_module", {**kwargs, "overrides": info["flat"]}))
            return str(out / name), name

        for seed in config.seeds:
            paths, after = {}, []
            for module in MODULES:
                if module in wanted:
                    paths[module], job = module_run(module, seed)
                    after += [job] if job else []
            for module in (m for m in config.methods if m in MODULES):
                info = modules[module]
                name = f"modules/{module}/{info['setting']}/seed{seed}"
                runs[name] = Run(name, module, seed, info["setting"], info["values"], name)
            for method in (m for m in config.methods if m in COORDINATORS):
                mine = {k: v for k, v in values.items() if applies(k, method)}
                flat, resolved = _resolved_coordinator(config, method, mine)
                used = {
                    m: "shipped" if modules[m]["shipped"] else modules[m]["setting"]
                    for m in MODULES
                }
                identity = {
                    "method": method,
                    "settings": resolved,
                    "modules": used,
                    "eval_episodes": config.eval_episodes,
                    "eval_seed": config.eval_seed,
                }
                setting = f"{slug(mine)}-{digest(identity)}"
                where = f"runs/{method}/{setting}"
                records[where] = {
                    "method": method,
                    "swept": mine,
                    "settings": resolved,
                    "modules": {m: modules[m]["record"] | {"used": used[m]} for m in MODULES},
                    "eval_episodes": config.eval_episodes,
                    "eval_seed": f"{config.eval_seed} + run seed",
                }
                name = f"{where}/seed{seed}"
                kwargs = {
                    "method": method,
                    "shoot_run": paths["shoot"],
                    "avoid_run": paths["avoid"],
                    "settings": flat,
                    "eval_seed": config.eval_seed + seed,
                    "episodes": config.eval_episodes,
                    "out": str(out / name),
                }
                if method in LEARNING:
                    learn = {**kwargs, "seed": seed, "which": config.learner_table}
                    add_job(Job(name, f"{JOBS}:learn_method", learn, (*after,)))
                    runs[name] = Run(name, method, seed, setting, mine, name)
                    continue
                # The fixed methods of one seed and one pair of modules share one job: they
                # need the same modules, and one process is cheaper than several.
                group = f"fixed/seed{seed}/{used['shoot']}+{used['avoid']}"
                items = fixed_groups.setdefault(group, [])
                if all(item["name"] != name for item in items):
                    items.append({"name": name, **kwargs})
                fixed_after[group] = tuple(after)
                runs[name] = Run(name, method, seed, setting, mine, group, grouped=True)
    for group, items in fixed_groups.items():
        add_job(Job(group, f"{__name__}:evaluate_fixed_runs", {"runs": items}, fixed_after[group]))
    return Plan(list(jobs.values()), list(runs.values()), records)


def evaluate_fixed_runs(runs: list[dict]) -> dict:
    """The job of several fixed coordinators' runs: :func:`.jobs.evaluate_fixed` for each
    (``runs``: its keyword arguments, with ``name``); their summaries by name.
    """
    from modsoccer.experiments.jobs import evaluate_fixed

    return {
        run["name"]: evaluate_fixed(**{k: v for k, v in run.items() if k != "name"}) for run in runs
    }


def finished(plan: Plan, out: Path) -> tuple[list[Job], dict[str, dict]]:
    """Split ``plan``: the jobs still to run, and the summaries of the coordinator runs that
    have finished (their evaluation, read here, as the job would return it, so that a rerun
    starts no process for them). A module's job is left out once nothing still to run needs it.
    """
    from modsoccer.experiments.jobs import EVALUATION

    done = {}
    for run in plan.runs:
        summary = _read_json(out / run.name / EVALUATION) if run.method in COORDINATORS else None
        if isinstance(summary, dict):
            done[run.name] = summary
    jobs = []
    for job in plan.jobs:
        if job.function.endswith(":evaluate_fixed_runs"):
            items = [item for item in job.kwargs["runs"] if item["name"] not in done]
            job = dataclasses.replace(job, kwargs={"runs": items}) if items else None
        elif job.name in done:
            job = None
        if job is not None:
            jobs.append(job)
    needed = {a for job in jobs for a in job.after} | {
        r.job for r in plan.runs if r.method in MODULES
    }
    modules = f"{JOBS}:train_module"
    return [j for j in jobs if j.function != modules or j.name in needed], done


def run_summary(
    run: Run, outcomes: Mapping[str, Outcome], done: Mapping[str, dict] | None = None
) -> tuple[dict | None, str | None]:
    """A run's summary, or ``None`` and its error."""
    if done and run.name in done:
        return done[run.name], None
    outcome = outcomes.get(run.job)
    if outcome is None:
        return None, "not run"
    if not outcome.ok:
        return None, outcome.error
    return (outcome.summary[run.name] if run.grouped else outcome.summary), None


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def sweep(
    config: SweepConfig,
    out: str | Path,
    backend: str = "local",
    address: str | None = None,
    workers: int | None = None,
    progress: bool = True,
    plot: Mapping[str, str] | None = None,
) -> dict:
    """Run the sweep into ``out``; write its results, summary table and plot; return the
    summary (see the module docstring).
    """
    from modsoccer.experiments import sweep_summary
    from modsoccer.learning.runfolder import write_json

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out} is a file, not a folder")
    if backend not in BACKENDS:
        raise UsageError(f"--backend must be {' or '.join(BACKENDS)}, got {backend!r}")
    if address is not None and backend != "ray":
        raise UsageError("--address needs --backend ray")
    if workers is not None and workers < 1:
        raise UsageError(f"--workers must be at least 1, got {workers}")
    if workers is None and not (backend == "ray" and address):
        workers = os.cpu_count() or 1
    the_plan = plan(config, out)
    out.mkdir(parents=True, exist_ok=True)
    for where, record in the_plan.settings.items():
        path = out / where / "settings.json"
        if _read_json(path) != json.loads(json.dumps(record)):  # a rerun rewrites nothing
            path.parent.mkdir(parents=True, exist_ok=True)
            write_json(path, record)
    record = {"config": dataclasses.asdict(config), "backend": backend, "workers": workers}
    write_json(out / "sweep.json", record | {"runs": len(the_plan.runs)})
    jobs, done = finished(the_plan, out)
    start = time.perf_counter()
    outcomes = run_jobs(jobs, workers, progress, backend=backend, address=address) if jobs else {}
    seconds = time.perf_counter() - start
    summaries = {run.name: run_summary(run, outcomes, done) for run in the_plan.runs}
    return sweep_summary.write(
        config, out, the_plan.runs, summaries, seconds, plot or {}, backend, workers, len(done)
    )


def add_parser(subparsers) -> None:
    """Register ``modsoccer sweep``."""
    p = subparsers.add_parser(
        "sweep",
        help="many runs over methods, seeds and settings, locally or on Ray",
        description=__doc__.splitlines()[0],
        epilog=EXAMPLE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--config", required=True, help="the sweep's TOML file (or a preset's name)")
    p.add_argument("--out", required=True, help="the sweep's folder (shared, on a cluster)")
    p.add_argument("--backend", default="local", help="local (default) or ray")
    p.add_argument("--address", default=None, help="the Ray cluster (default: start one here)")
    p.add_argument("--workers", type=int, default=None, help="runs at once (default: all cores)")
    p.add_argument("--metric", default=None, help="plot this metric (default: the config's)")
    p.add_argument("--against", default=None, help="... against this swept setting")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Entry point of ``modsoccer sweep``."""
    config = load_config(args.config)
    plot = {**config.plot}
    plot |= {"metric": args.metric} if args.metric else {}
    plot |= {"against": args.against} if args.against else {}
    check_plot(config, plot)
    summary = sweep(
        config,
        args.out,
        args.backend,
        args.address,
        args.workers,
        progress=not args.no_progress,
        plot=plot,
    )
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"summary: {summary['markdown']}")
        for name, error in summary["errors"].items():
            print(f"failed: {name}: {error}")
    return 1 if summary["failed"] else 0
