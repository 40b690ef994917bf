"""The jobs of an experiment, as functions a worker process calls (:mod:`.runner`): train a
module, evaluate a fixed coordinator, learn and evaluate a learning one.

Each works in its own folder, returns a small JSON-ready summary, and is idempotent: complete
outputs are returned as they are, a run killed half-way resumes from its checkpoint, and every
file is written atomically. The same seeds give the same outputs in any process, on any
backend (local processes or Ray).
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np

import modsoccer
from modsoccer.behaviours.spec import MODULES
from modsoccer.behaviours.training import Trainer, settings_for
from modsoccer.coordination import (
    Evaluator,
    build,
    learning_loop,
)
from modsoccer.coordination.modular import measure_border_discount
from modsoccer.coordination.runs import (
    EVALUATION,
    coordination_settings,
    module_tables,
    read_result,
)
from modsoccer.io.atomic import atomic_path, write_json
from modsoccer.learning.runfolder import CHECKPOINT, load_run

AREAS = "areas.npz"  # modular learning's areas and border discount, in its run folder


def _write(path: Path, record: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, record)


def _portable(runs: dict[str, str], out: str) -> dict[str, str]:
    """Module run paths as written in a method's folder ``out``: relative to it (so that an
    experiment's or a sweep's folder can move), but absolute for the runs the package ships.
    """
    package = Path(modsoccer.__file__).resolve().parent
    base = Path(out).resolve()
    return {
        m: str(Path(p).resolve())
        if Path(p).resolve().is_relative_to(package)
        else os.path.relpath(Path(p).resolve(), base)
        for m, p in runs.items()
    }


def _gap(profile: str | None, vision: str) -> dict:
    """What an evaluation records of its reality gap: nothing for the clean world."""
    out = {"world_profile": profile} if profile and profile != "clean" else {}
    return out | ({"vision": vision} if vision != "fixed" else {})


def train_module(module: str, seed: int, out: str, overrides: dict | None = None) -> dict:
    """Train (or resume, or return) a behaviour module's run in ``out``."""
    settings = settings_for(module, overrides or {})
    trainer = Trainer(settings, seed, out)
    if (Path(out) / CHECKPOINT).exists():
        trainer.restore()
    return {"module": module, "seed": seed, "out": out, **trainer.run(progress=False)}


def evaluate_fixed(
    method: str,
    shoot_run: str,
    avoid_run: str,
    settings: dict,
    eval_seed: int,
    episodes: int,
    out: str,
    profile: str | None = None,
    vision: str = "fixed",
) -> dict:
    """Evaluate a coordinator that does not learn, greedily, on held-out episodes (in the
    reality-gap ``profile``, seen by ``vision``); the result is ``out/evaluation.json``.
    """
    path = Path(out) / EVALUATION
    done = read_result(path)
    if done is not None:
        return done
    s = coordination_settings({**settings, "method": method})
    s.check()
    modules = module_tables(shoot_run, avoid_run)
    coordinator = build(method, modules, s)
    # Each episode's outcome too: Table 1's intervals resample episodes within runs.
    evaluator = Evaluator.of(s, modules, profile, vision)
    metrics = evaluator(coordinator.table(), episodes, eval_seed, per_episode=True)
    result = {
        **coordinator.record(),
        **_gap(profile, vision),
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
    profile: str | None = None,
    vision: str = "fixed",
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
            profile,
            vision,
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
    profile: str | None = None,
    vision: str = "fixed",
) -> dict:
    """Learn a coordinator (re-learning or modular learning) in ``out``, then evaluate its
    ``which`` table (``last``: what learning ended with; ``best``: the best curve point's) on
    held-out episodes (``out/evaluation.json``), in the reality-gap ``profile`` seen by
    ``vision`` (learning itself stays in the clean world).
    """
    out_dir = Path(out)
    path = out_dir / EVALUATION
    done = read_result(path)
    if done is not None:
        return done
    s = coordination_settings({**settings, "method": method})
    modules = module_tables(shoot_run, avoid_run)
    coordinator = build(method, modules, s)
    record = {"module_steps": {m: modules.source[m]["q_steps"] for m in MODULES}}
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
    evaluator = Evaluator.of(s, modules, profile, vision)
    metrics = evaluator(run.q, episodes, eval_seed, run.context, per_episode=True)
    result = {
        **coordinator.record(),
        **_gap(profile, vision),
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
