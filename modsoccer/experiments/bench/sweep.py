"""``modsoccer bench --section sweep``: how a sweep scales with workers on this machine, and
what Ray costs beside local processes.

A sweep of ``runs`` short independent runs (the shooter trained for a small budget, seeds
``0 .. runs - 1``) is timed with 1 and with 2 local workers, each in a fresh folder, taking
turns repeat by repeat so that a shared machine's drifting load falls on both; the best
repeat of each is kept. With the ``ray`` extra the same runs are timed as Ray tasks on a
local instance of 2 CPUs (its start and shutdown timed apart), which gives Ray's overhead a
run beside local processes.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from modsoccer.experiments.bench.timing import Stopwatch
from modsoccer.experiments.job import Job
from modsoccer.experiments.ray_backend import RayEngine, overhead, start_ray
from modsoccer.experiments.runner import run_jobs, schedule

RUNS = 8


def sweep_jobs(out: Path, runs: int, steps: int) -> list[Job]:
    """``runs`` independent shooter trainings of ``steps`` primitives in ``out``."""
    budget = {"steps": steps, "eval_every": steps, "eval_episodes": 2, "checkpoint_every": steps}
    return [
        Job(
            f"shoot/seed{seed}",
            "modsoccer.experiments.jobs:train_module",
            {"module": "shoot", "seed": seed, "out": str(out / f"seed{seed}"), "overrides": budget},
        )
        for seed in range(runs)
    ]


def _timed(runs: int, steps: int, workers: int, backend: str = "local") -> float:
    """Wall seconds of one sweep of ``runs`` runs with ``workers`` workers, in a fresh folder.

    Raises:
        RuntimeError: A run failed.
    """
    with tempfile.TemporaryDirectory(prefix="modsoccer-bench-sweep-") as folder:
        jobs = sweep_jobs(Path(folder), runs, steps)
        with Stopwatch() as watch:
            outcomes = run_jobs(jobs, workers, progress=False, backend=backend)
    failed = [o.error for o in outcomes.values() if not o.ok]
    if failed:
        raise RuntimeError(f"a benchmark run failed: {failed[0]}")
    return watch.seconds


def _ray_timed(runs: int, steps: int, repeats: int) -> dict:
    """Ray's start, empty task and shutdown (:func:`~modsoccer.experiments.ray_backend.overhead`),
    then the best of ``repeats`` sweeps on one local 2-CPU instance (its workers stay up
    between repeats, as they do between the runs of one sweep).
    """
    import ray

    out = overhead(workers=2)
    start_ray(2, None)
    best = float("inf")
    try:
        for _ in range(repeats):
            with tempfile.TemporaryDirectory(prefix="modsoccer-bench-sweep-") as folder:
                jobs = sweep_jobs(Path(folder), runs, steps)
                with Stopwatch() as watch:
                    outcomes = schedule(jobs, RayEngine(2, None), progress=False)
                best = min(best, watch.seconds)
            if not all(o.ok for o in outcomes.values()):
                raise RuntimeError("a benchmark run failed on Ray")
    finally:
        ray.shutdown()
    return out | {"sweep_ray_2_workers_s": best}


def bench_sweep(steps: int = 300, repeats: int = 3) -> dict:
    """Wall seconds of a sweep of :data:`RUNS` runs of ``20 * steps`` primitives each with 1
    and 2 local workers (``sweep_speedup``: their ratio), and beside them Ray's (if
    installed).
    """
    budget = 20 * steps
    load = os.getloadavg()[0]  # others' load caps the speedup of a shared machine
    best = {1: float("inf"), 2: float("inf")}
    for _ in range(repeats):
        for workers in best:
            best[workers] = min(best[workers], _timed(RUNS, budget, workers))
    out: dict = {
        "sweep_runs": RUNS,
        "sweep_run_primitives": budget,
        "sweep_1_worker_s": best[1],
        "sweep_2_workers_s": best[2],
        "sweep_speedup": best[1] / best[2],
        "sweep_load_before": load,
        "sweep_load_after": os.getloadavg()[0],
    }
    try:
        import ray  # noqa: F401
    except ImportError:
        out["sweep_ray"] = "not installed"
        return out
    out |= _ray_timed(RUNS, budget, repeats)
    out["ray_over_local_per_run_s"] = (out["sweep_ray_2_workers_s"] - best[2]) / RUNS
    return out
