"""A baseline as a further method of ``modsoccer reproduce``: a job function
(:mod:`modsoccer.experiments.runner`) that trains one baseline run in the experiment's world
and evaluates it greedily on the run's held-out episodes of Table 1, into the same
``evaluation.json`` the coordinators write.

Idempotent like the coordinators' jobs: a finished evaluation is returned as it is, a run
killed half-way resumes from its last saved model.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from modsoccer.baselines.settings import BaselineSettings
from modsoccer.baselines.training import train
from modsoccer.behaviours.spec import run_states
from modsoccer.config import override
from modsoccer.coordination.runs import EVALUATION, coordination_settings, read_result
from modsoccer.experiments.budget import PARITY, budget
from modsoccer.io.atomic import write_json
from modsoccer.learning.runfolder import read_run_json


def learn_baseline(
    name: str,
    shoot_run: str,
    avoid_run: str,
    coordination: dict,
    baseline: dict,
    seed: int,
    eval_seed: int,
    episodes: int,
    out: str,
) -> dict:
    """Train baseline ``name`` (``<algorithm>_<observation>``) in ``out`` and evaluate its
    greedy policy on ``episodes`` held-out episodes of ``eval_seed`` (``out/evaluation.json``).

    Args:
        name: The baseline, e.g. ``dqn_state``.
        shoot_run: The shooter's run of this seed: its state settings (the state observation
            and the macro-action's end) and its primitives (the budget's parity).
        avoid_run: The avoider's run (its primitives).
        coordination: The experiment's ``CoordinationSettings`` overrides for the modular
            learner (its world, perception, episodes, macro-actions, budget).
        baseline: :class:`BaselineSettings` overrides, with ``budget`` (:func:`budget`).
        seed: The run's seed.
        eval_seed: The held-out episodes' seed.
        episodes: Held-out episodes.
        out: The baseline's folder.
    """
    path = Path(out) / EVALUATION
    done = read_result(path)
    if done is not None:
        return done
    c = coordination_settings(coordination)
    algorithm, observation = name.split("_", 1)
    changes = dict(baseline)
    spend = budget(changes.pop("budget", PARITY), {"shoot": shoot_run, "avoid": avoid_run}, c.steps)
    states = run_states(read_run_json(shoot_run)["settings"])  # the shooter's state space
    settings = override(
        BaselineSettings(
            algorithm=algorithm,
            observation=observation,
            perception=c.perception,
            episode_seconds=c.episode_seconds,
            gamma=c.gamma,
            macro=c.macro,
            keeper=c.keeper,
            world=c.world,
            states=states,
            primitives=spend["primitives"],
        ),
        changes,
    )
    run = train(settings, seed, out)
    metrics = run.evaluate(episodes, eval_seed, per_episode=True)
    record = run.record()
    result = {
        "method": name,
        "algorithm": algorithm,
        "observation": observation,
        "settings": json.loads(json.dumps(dataclasses.asdict(settings))),
        "eval_seed": eval_seed,
        "budget": spend,
        "learned_steps": record["primitives"],
        "algorithm_steps": record["algorithm_steps"],
        "learning_wall_seconds": record["wall_seconds"],
        "learning_cpu_seconds": record["cpu_seconds"],
        "device": record["device"],
        **metrics,
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, result)
    return result
