"""``modsoccer reproduce``: the paper's Tables 1 and 2 (and Fig. 7), side by side with its
numbers.

For each run (seed): the two modules (trained here, or the package's shipped runs), the six
coordinators of Table 1 on ``shoot_avoid`` with the chasing keeper (the four fixed ones
evaluated, re-learning and modular learning learned then evaluated), and with ``--methods
all`` the later methods beside them (issue 22), each greedy on held-out episodes no learner
saw. One seed's modules are shared by that seed's coordinators. Runs are
processes on all cores (:mod:`.runner`); finished runs are kept and skipped on a rerun, a
killed one resumes, a failed one is reported and does not sink the others.

The folder it writes::

    DIR/settings.json                 the preset as run
    DIR/seed<S>/modules/{shoot,avoid}  module runs trained here
    DIR/seed<S>/<method>/              evaluation.json; a learning run folder for learners
    DIR/table1.csv  DIR/table2.csv  DIR/report.md  DIR/fig7.png  DIR/curves.png
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import time
from importlib import resources
from pathlib import Path

from modsoccer.behaviours.spec import MODULES
from modsoccer.coordination.methods import (
    ALL_LEARNERS,
    FIXED,
    LATER_FIXED,
    LEARNERS,
    METHODS,
    check_device,
)
from modsoccer.coordination.runs import EVALUATION
from modsoccer.errors import UsageError
from modsoccer.experiments import report
from modsoccer.experiments.presets import PRESETS, ReproduceSettings, load_preset
from modsoccer.experiments.runner import Job, Outcome, run_jobs
from modsoccer.experiments.timings import Timings
from modsoccer.io.atomic import write_json
from modsoccer.io.provenance import warn_versions
from modsoccer.learning.runfolder import read_run_json
from modsoccer.perception.switch import check_perception

JOBS = "modsoccer.experiments.jobs"
# By its path, imported in the worker only: the baselines are an optional extra, and a later
# stage than the experiments (they train through the Gymnasium environments).
BASELINE_JOB = "modsoccer.baselines.jobs:learn_baseline"
BASELINE_MODULES = ("stable_baselines3", "torch", "gymnasium")


def shipped_module(module: str, seed: int) -> Path | None:
    """The package's own run of ``module`` for ``seed`` (``modsoccer/data/modules``), if any."""
    folder = resources.files("modsoccer.data") / "modules" / f"{module}-seed{seed}"
    path = Path(str(folder))
    return path if (path / "run.json").is_file() else None


def plan(settings: ReproduceSettings, out: Path) -> list[Job]:
    """The jobs of the experiment, with their dependencies."""
    jobs = []
    for seed in range(settings.seeds):
        where = out / f"seed{seed}"
        runs, after = {}, []
        for module in MODULES:
            shipped = shipped_module(module, seed) if settings.ships(module) else None
            if shipped is not None:
                runs[module] = str(shipped)
                continue
            runs[module] = str(where / "modules" / module)
            name = f"seed{seed}/modules/{module}"
            after.append(name)
            jobs.append(
                Job(
                    name,
                    f"{JOBS}:train_module",
                    {
                        "module": module,
                        "seed": seed,
                        "out": runs[module],
                        "overrides": settings.module_settings(module),
                    },
                )
            )
        common = {
            "shoot_run": runs["shoot"],
            "avoid_run": runs["avoid"],
            "eval_seed": settings.eval_seed + seed,
            "episodes": settings.eval_episodes,
            **settings.evaluation(),
        }
        # The paper's fixed methods and the later ones in jobs of their own, so that each
        # group's seconds are its own (timings.json; issue 22's time ratio).
        for group, among in (("fixed", FIXED), ("later_fixed", LATER_FIXED)):
            chosen = [m for m in among if m in settings.methods]
            if not chosen:
                continue
            fixed = {
                **common,
                "methods": chosen,
                "settings": {m: settings.method_settings(m) for m in chosen},
                "out": str(where),
            }
            done = tuple(str(where / m / EVALUATION) for m in chosen)
            name = f"seed{seed}/{group}"
            jobs.append(Job(name, f"{JOBS}:evaluate_fixed_methods", fixed, tuple(after), done))
        for method in learners(settings):
            kwargs = {
                **common,
                "method": method.removesuffix("_hidden"),
                "settings": settings.method_settings(method),
                "seed": seed,
                "out": str(where / method),
                "which": settings.learner_table,
            }
            done = (str(where / method / EVALUATION),)
            name = f"seed{seed}/{method}"
            jobs.append(Job(name, f"{JOBS}:learn_method", kwargs, tuple(after), done))
        for name in settings.baselines:
            kwargs = {
                **common,
                "name": name,
                # The modular learner's world, perception and budget: the one it competes with.
                "coordination": settings.method_settings("modular"),
                "baseline": settings.baseline,
                "seed": seed,
                "out": str(where / name),
            }
            done = (str(where / name / EVALUATION),)
            jobs.append(Job(f"seed{seed}/{name}", BASELINE_JOB, kwargs, tuple(after), done))
    return jobs


def learners(settings: ReproduceSettings) -> tuple[str, ...]:
    """The learning runs of a seed: the chosen learners (re-learning and modular learning, the
    later ones), and with hidden states the paper's learners' ``_hidden`` twins.
    """
    chosen = tuple(m for m in ALL_LEARNERS if m in settings.methods)
    twins = (f"{m}_hidden" for m in LEARNERS if m in chosen and settings.hidden_states)
    return (*chosen, *twins)


def reproduce(
    settings: ReproduceSettings, out: str | Path, workers: int = 1, progress: bool = True
) -> dict:
    """Run the experiment into ``out`` and write its tables, report and figures."""
    out = Path(out)
    record_settings(settings, out, workers)
    start = time.perf_counter()
    timings = Timings(out)
    outcomes: dict[str, Outcome] = run_jobs(plan(settings, out), workers, progress, timings)
    seconds = time.perf_counter() - start
    return report.write(settings, out, outcomes, seconds, workers)


def record_settings(settings: ReproduceSettings, out: Path, workers: int) -> None:
    """Write ``out/settings.json``, refusing a folder that holds an experiment of others.

    Raises:
        UsageError: ``out`` is a file, or its experiment was run with other settings.
    """
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out} is a file, not a folder")
    out.mkdir(parents=True, exist_ok=True)
    record = {"settings": dataclasses.asdict(settings), "workers": workers}
    previous = out / "settings.json"
    if previous.is_file():
        stored = json.loads(previous.read_text()).get("settings")
        current = json.loads(json.dumps(record["settings"]))
        if stored is not None and not _same_experiment(stored_settings(stored, current), current):
            raise UsageError(
                f"{out} holds an experiment of other settings: use another --out, or the same "
                "preset and options"
            )
    write_json(previous, record)


def _same_experiment(stored: dict, current: dict) -> bool:
    """Whether ``current`` runs the experiment ``stored`` was, perhaps with methods added: a
    method's jobs do not depend on which others run beside it, so ``--methods all`` over a
    ``--methods paper`` folder reuses its six and runs only the later ones.
    """
    grown = {**stored, "methods": current["methods"]}
    return set(stored["methods"]) <= set(current["methods"]) and grown == current


def stored_settings(stored: dict, current: dict) -> dict:
    """An experiment's stored settings (JSON) with the fields added since it was run filled
    in as they were then, so that it compares equal to the same settings today.

    Args:
        stored: The settings an experiment recorded.
        current: Today's settings (JSON), for the fields whose value then changes no run.
    """
    stored = dict(stored)
    stored.setdefault("methods", list(METHODS))  # before --methods: the paper's six
    stored.setdefault("eval_world", "clean")  # before issue 24's profiles
    stored.setdefault("eval_vision", "fixed")
    # Before the baselines (issue 23): they change none of its runs.
    for key in ("baselines", "baseline_methods", "baseline"):
        stored.setdefault(key, current[key])
    return stored


def add_parser(subparsers) -> None:
    """Register ``modsoccer reproduce``."""
    p = subparsers.add_parser(
        "reproduce",
        help="reproduce the paper's Tables 1 and 2 (and Fig. 7)",
        description=__doc__.splitlines()[0],
    )
    p.add_argument(
        "--preset",
        default="quick",
        help=f"{' or '.join(PRESETS)} (default quick), or a TOML file of the same form",
    )
    p.add_argument("--seeds", type=int, default=None, help="runs (default: the preset's)")
    p.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    p.add_argument("--perception", default=None, help="projected or camera (default: preset's)")
    p.add_argument(
        "--hidden-states",
        action="store_true",
        help="also run re-learning and modular learning with hidden-state detection (ARMA on "
        "their Q-value series) and splitting; the report adds Table 3, Fig. 8 and the "
        "comparison with the plain learners",
    )
    p.add_argument(
        "--methods",
        default=None,
        help="paper (the paper's six), all (and the later methods), or names separated by "
        "commas (default: the preset's, paper)",
    )
    p.add_argument(
        "--world",
        default=None,
        help="evaluate every method in this reality-gap profile (clean, lab, harsh, then "
        "name=low:high changes): learned clean, evaluated with the camera (default: preset's)",
    )
    p.add_argument(
        "--vision",
        default=None,
        help="fixed, adaptive or calibrated colour thresholds in the evaluations",
    )
    p.add_argument(
        "--baselines",
        nargs="?",
        const="preset",
        default=None,
        help="also run the deep RL baselines (Stable-Baselines3 DQN and PPO, the extra "
        "modsoccer[baselines]) as further methods: the preset's (state and features), all, "
        "or names separated by commas (dqn_state, ppo_features, dqn_pixels, ...)",
    )
    p.add_argument(
        "--device", default=None, help="the baselines' torch device: auto (default), cpu, cuda"
    )
    p.add_argument("--out", required=True, help="the experiment's folder")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Entry point of ``modsoccer reproduce``."""
    import os

    settings = load_preset(args.preset)
    changes: dict = {}
    if args.seeds is not None:
        changes["seeds"] = args.seeds
    if args.perception is not None:
        check_perception(args.perception)
        changes["coordination"] = {**settings.coordination, "perception": args.perception}
        changes["module"] = {
            m: {**settings.module.get(m, {}), "perception": args.perception} for m in MODULES
        }
    if args.hidden_states:
        changes["hidden_states"] = True
    if args.methods is not None:
        changes["methods"] = args.methods
    if args.world is not None:
        changes["eval_world"] = args.world
    if args.vision is not None:
        changes["eval_vision"] = args.vision

    if args.baselines is not None:
        chosen = settings.baseline_methods if args.baselines == "preset" else args.baselines
        changes["baselines"] = chosen
        missing = [m for m in BASELINE_MODULES if importlib.util.find_spec(m) is None]
        if missing:
            raise UsageError(
                f"--baselines needs {', '.join(missing)}: install the extra with make "
                "baselines (or pip install 'modsoccer[baselines]')"
            )
    if args.device is not None:
        check_device(args.device)
        changes["baseline"] = {**settings.baseline, "device": args.device}
    settings = dataclasses.replace(settings, **changes)
    if settings.modules != "train":
        for seed in range(settings.seeds):
            for module in MODULES:
                shipped = shipped_module(module, seed) if settings.ships(module) else None
                if shipped is not None:
                    warn_versions(
                        read_run_json(shipped).get("provenance"), f"the shipped {shipped.name}"
                    )
    workers = args.workers or os.cpu_count() or 1
    summary = reproduce(settings, args.out, workers, progress=not args.no_progress)
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"report: {summary['report']}")
        if summary["failed"]:
            print(f"failed runs: {', '.join(summary['failed'])}")
    return 1 if summary["failed"] else 0
