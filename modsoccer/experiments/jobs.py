"""The jobs of an experiment, as functions a worker process calls (:mod:`.runner`): train a
module, evaluate a fixed coordinator, learn and evaluate a learning one.

Each works in its own folder, returns a small JSON-ready summary, and is idempotent: complete
outputs are returned as they are, a run killed half-way resumes from its checkpoint, and every
file is written atomically. The same seeds give the same outputs in any process, on any
backend (local processes or Ray).
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import numpy as np

from modsoccer.errors import UsageError

EVALUATION = "evaluation.json"  # a coordinator's held-out evaluation, in its folder
AREAS = "areas.npz"  # modular learning's areas and border discount, in its run folder


def _write(path: Path, record: dict) -> None:
    from modsoccer.learning.runfolder import write_json

    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, record)


def _read(path: Path) -> dict | None:
    """A complete result written by :func:`_write`, or ``None`` if there is none yet."""
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _portable(runs: dict[str, str], out: str) -> dict[str, str]:
    """Module run paths as written in a method's folder ``out``: relative to it (so that an
    experiment's or a sweep's folder can move), but absolute for the runs the package ships.
    """
    import modsoccer

    package = Path(modsoccer.__file__).resolve().parent
    base = Path(out).resolve()
    return {
        m: str(Path(p).resolve())
        if Path(p).resolve().is_relative_to(package)
        else os.path.relpath(Path(p).resolve(), base)
        for m, p in runs.items()
    }


def coordination_settings(overrides: dict):
    """:class:`~modsoccer.coordination.CoordinationSettings` with ``overrides`` (nested dicts
    or dotted names).
    """
    from modsoccer.config import override
    from modsoccer.coordination import CoordinationSettings

    return override(CoordinationSettings(), overrides)


def train_module(module: str, seed: int, out: str, overrides: dict | None = None) -> dict:
    """Train (or resume, or return) a behaviour module's run in ``out``."""
    from modsoccer.learning.runfolder import CHECKPOINT
    from modsoccer.training import Trainer, settings_for

    settings = settings_for(module, overrides or {})
    trainer = Trainer(settings, seed, out)
    if (Path(out) / CHECKPOINT).exists():
        trainer.restore()
    return {"module": module, "seed": seed, "out": out, **trainer.run(progress=False)}


def _modules(shoot_run: str, avoid_run: str):
    from modsoccer.coordination import ModuleTables

    return ModuleTables.from_runs(shoot_run, avoid_run, "best")


def evaluate_fixed(
    method: str,
    shoot_run: str,
    avoid_run: str,
    settings: dict,
    eval_seed: int,
    episodes: int,
    out: str,
) -> dict:
    """Evaluate a coordinator that does not learn, greedily, on held-out episodes; the result
    is ``out/evaluation.json``.
    """
    from modsoccer.coordination import Evaluator, build

    path = Path(out) / EVALUATION
    done = _read(path)
    if done is not None:
        return done
    s = coordination_settings({**settings, "method": method})
    s.check()
    coordinator = build(method, _modules(shoot_run, avoid_run), s)
    metrics = Evaluator.of(s)(coordinator.table(), episodes, eval_seed)
    result = {
        **coordinator.record(),
        "modules": _portable({"shoot": shoot_run, "avoid": avoid_run}, out),
        "settings": settings,
        "eval_seed": eval_seed,
        **metrics,
    }
    _write(path, result)
    return result


def evaluate_fixed_methods(
    methods: list[str],
    shoot_run: str,
    avoid_run: str,
    settings: dict[str, dict],
    eval_seed: int,
    episodes: int,
    out: str,
) -> dict:
    """:func:`evaluate_fixed` for several methods in one job (``out/<method>`` each): they
    share the modules and the episodes, and one process is cheaper than four.
    """
    return {
        method: evaluate_fixed(
            method,
            shoot_run,
            avoid_run,
            settings[method],
            eval_seed,
            episodes,
            str(Path(out) / method),
        )
        for method in methods
    }


def learn_method(
    method: str,
    shoot_run: str,
    avoid_run: str,
    settings: dict,
    seed: int,
    eval_seed: int,
    episodes: int,
    out: str,
    which: str = "last",
) -> dict:
    """Learn a coordinator (re-learning or modular learning) in ``out``, then evaluate its
    ``which`` table (``last``: what learning ended with; ``best``: the best curve point's) on
    held-out episodes (``out/evaluation.json``).
    """
    from modsoccer.coordination import Evaluator, build, learning_loop
    from modsoccer.coordination.modular import measure_border_discount
    from modsoccer.io.atomic import atomic_path
    from modsoccer.learning.runfolder import CHECKPOINT, load_run

    out_dir = Path(out)
    path = out_dir / EVALUATION
    done = _read(path)
    if done is not None:
        return done
    s = coordination_settings({**settings, "method": method})
    modules = _modules(shoot_run, avoid_run)
    coordinator = build(method, modules, s)
    record = {"module_steps": {m: modules.source[m]["q_steps"] for m in ("shoot", "avoid")}}
    gamma = None
    if method == "modular":
        gamma_c, steps, counts = s.modular.gamma_c, None, None
        if s.modular.border == "gamma_c" and gamma_c is None:
            # Seeded by the run's seed: the same gamma_c whenever the run resumes.
            gamma_c, steps, counts = measure_border_discount(
                modules, seed, s.modular.steps_episodes, s.perception, s.macro
            )
        if s.modular.border == "gamma_c" and gamma_c is not None:
            s = dataclasses.replace(s, discount_mode="per_primitive")
            gamma = gamma_c
        nan = np.full(modules.shoot.shape[0], np.nan)
        out_dir.mkdir(parents=True, exist_ok=True)
        with atomic_path(out_dir / AREAS) as tmp, open(tmp, "wb") as f:
            np.savez(
                f,
                area=coordinator.area,
                steps=nan if steps is None else steps,
                counts=nan if counts is None else counts,
                gamma_c=np.nan if gamma_c is None else gamma_c,
            )
        record["gamma_c"] = gamma_c
        record["discount_mode"] = s.discount_mode
    loop = learning_loop(coordinator, s, seed, out_dir, gamma=gamma, record=record)
    if (out_dir / CHECKPOINT).exists():
        loop.restore()
    last = loop.run(progress=False)
    run = load_run(out_dir, which)
    metrics = Evaluator.of(s)(run.q, episodes, eval_seed, run.context)
    result = {
        **coordinator.record(),
        **record,
        "modules": _portable({"shoot": shoot_run, "avoid": avoid_run}, out),
        "settings": settings,
        "eval_seed": eval_seed,
        "table": which,
        "table_steps": run.record["q_steps"],
        "states_learned": int(coordinator.learns().sum()),
        "states_total": modules.n_states,
        "learned_steps": last["env_steps"],
        "learning_wall_seconds": run.record["wall_seconds"],
        **metrics,
    }
    _write(path, result)
    return result


def load_coordinator(method_dir: str | Path, which: str = "best"):
    """A coordinator of a reproduce run (``DIR/seed<S>/<method>``), as it acts: the
    coordinator, the table its greedy policy acts on (a learner's ``best`` or ``last`` one),
    its settings, and the mapper of a table whose hidden states were split (else ``None``).
    """
    from modsoccer.coordination import build
    from modsoccer.learning.runfolder import load_run

    method_dir = Path(method_dir)
    result = _read(method_dir / EVALUATION)
    if result is None or "modules" not in result:
        raise UsageError(f"{method_dir} holds no finished coordinator ({EVALUATION})")
    method = result["method"]
    s = coordination_settings({**result["settings"], "method": method})
    runs = {m: method_dir / p for m, p in result["modules"].items()}  # absolute paths stay
    modules = _modules(str(runs["shoot"]), str(runs["avoid"]))
    coordinator = build(method, modules, s)
    table, mapper = coordinator.table(), None
    if coordinator.learns_online:
        run = load_run(method_dir, which)
        table = run.q.values
        if run.context:
            from modsoccer.hidden.suffix import SuffixTreeMapper

            mapper = SuffixTreeMapper.from_arrays(run.context, "mapper")
    return coordinator, table, s, mapper


def check_run_folder(path: str, module: str) -> None:
    """Refuse, in one line, a module run that is missing or of the wrong module."""
    from modsoccer.learning.runfolder import load_run

    run = load_run(path, "best")
    if run.settings.get("module") != module:
        raise UsageError(f"{path} is not a {module} module's run")
