"""``modsoccer bench`` section ``calibration``: what one candidate world of Table 1's
calibration costs, at a tenth of its size.

A world costs an avoider trained in it (its default recipe: training, its learning curve and
its final selection) and the four fixed coordinators evaluated in it. Here every count of that
recipe (primitives, curve and selection episodes, evaluation episodes) is divided by
:data:`SCALE`, and the CPU seconds of this one process are reported, with the full size's
estimate (times :data:`SCALE`; the counts scale alike). Minutes, so not in the default run.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from modsoccer.behaviours.training import MODULE_TRAINING
from modsoccer.coordination.methods import FIXED
from modsoccer.experiments import jobs
from modsoccer.experiments.reproduce import shipped_module

SCALE = 10
EVAL_EPISODES = 500  # the figure: each fixed coordinator on 500 held-out episodes


def bench_calibration(steps: int = 300, repeats: int = 1) -> dict:
    """CPU seconds of one world at 1/:data:`SCALE` (``steps`` and ``repeats`` unused: the
    recipe fixes the work, and one pass takes minutes).
    """
    del steps, repeats
    avoid = MODULE_TRAINING["avoid"]
    recipe = {
        "steps": avoid["steps"] // SCALE,
        "epsilon_decay_steps": avoid["epsilon_decay_steps"] // SCALE,
        "eval_every": avoid["eval_every"] // SCALE,
        "eval_episodes": avoid["eval_episodes"] // SCALE,
        "select_candidates": avoid["select_candidates"],
        "select_episodes": avoid["select_episodes"] // SCALE,
    }
    settings = {method: {"perception": "projected"} for method in FIXED}
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder)
        start = time.process_time()
        jobs.train_module("avoid", 0, str(out / "avoid"), recipe)
        trained = time.process_time()
        results = jobs.evaluate_fixed_methods(
            list(FIXED),
            str(shipped_module("shoot", 0)),
            str(out / "avoid"),
            settings,
            900_000,
            EVAL_EPISODES // SCALE,
            str(out / "fixed"),
        )
        done = time.process_time()
    return {
        "calibration_scale": SCALE,
        "calibration_avoider_cpu_s": trained - start,
        "calibration_fixed_cpu_s": done - trained,
        "calibration_world_cpu_s": done - start,
        "calibration_full_world_cpu_min_estimate": (done - start) * SCALE / 60,
        **{f"calibration_{m}_success_pct": r["success_pct"] for m, r in results.items()},
    }
