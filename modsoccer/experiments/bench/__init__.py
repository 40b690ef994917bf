"""``modsoccer bench``: throughput of physics, rendering and the environment on this machine.

Figures are best-of-``repeats`` rates over a fixed number of steps, so that a noisy, shared
machine reports what the code can do rather than what a neighbour took (all timed with
:mod:`~modsoccer.experiments.bench.timing`). Rendering runs with one llvmpipe thread
(``LP_NUM_THREADS=1``) unless the variable is already set: the targets are for one core.

Sections, one module each: ``world`` and ``backends`` (:mod:`.world`), ``perception``
(:mod:`.perception`), ``loop`` (:mod:`.loop`), ``sweep`` (:mod:`.sweep`), ``hidden``
(:mod:`.hidden`), ``outputs`` (:mod:`.outputs`) and ``calibration`` (:mod:`.calibration`).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
from collections.abc import Callable

from modsoccer.errors import UsageError
from modsoccer.experiments.bench.calibration import bench_calibration
from modsoccer.experiments.bench.hidden import bench_hidden
from modsoccer.experiments.bench.loop import bench_loop
from modsoccer.experiments.bench.outputs import bench_outputs
from modsoccer.experiments.bench.perception import bench_perception
from modsoccer.experiments.bench.sweep import bench_sweep
from modsoccer.experiments.bench.world import bench_backends, bench_world
from modsoccer.io.provenance import provenance

# Sections of the benchmark: name -> function returning a dict of figures.
SECTIONS: dict[str, Callable[..., dict]] = {
    "world": bench_world,
    "perception": bench_perception,
    "loop": bench_loop,
    "backends": bench_backends,
    "sweep": bench_sweep,
    "hidden": bench_hidden,
    "outputs": bench_outputs,
    "calibration": bench_calibration,
}
# Run unless --section names others; sweep and calibration take minutes, hidden about half of
# one, outputs tens of seconds.
DEFAULT_SECTIONS = ("world", "perception", "loop", "backends")


def run_bench(steps: int = 300, repeats: int = 3, sections: tuple[str, ...] | None = None) -> dict:
    """Run the benchmark sections and return one flat dict of figures plus context."""
    os.environ.setdefault("LP_NUM_THREADS", "1")
    out: dict = {
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "mujoco_gl": os.environ.get("MUJOCO_GL"),
        "lp_num_threads": os.environ.get("LP_NUM_THREADS"),
    }
    for name in sections or DEFAULT_SECTIONS:
        out.update(SECTIONS[name](steps=steps, repeats=repeats))
    if "projected_loop_steps_per_s" in out and "physics_raw_steps_per_s" in out:
        out["projected_over_raw_physics"] = (
            out["projected_loop_steps_per_s"] / out["physics_raw_steps_per_s"]
        )
    out = {k: (round(v, 3) if isinstance(v, float) else v) for k, v in out.items()}
    return {**out, "provenance": provenance()}


def add_parser(subparsers) -> None:
    """Register ``modsoccer bench``."""
    p = subparsers.add_parser(
        "bench",
        help="measure physics, rendering and env throughput",
        description=__doc__.splitlines()[0],
    )
    p.add_argument("--steps", type=int, default=300, help="steps a measurement")
    p.add_argument("--repeats", type=int, default=3, help="repeats; the best is reported")
    p.add_argument(
        "--section",
        action="append",
        choices=sorted(SECTIONS),
        help=f"run only this section (repeatable; default {', '.join(DEFAULT_SECTIONS)})",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Entry point of ``modsoccer bench``."""
    if args.steps < 1 or args.repeats < 1:
        raise UsageError("--steps and --repeats must be positive")
    result = run_bench(args.steps, args.repeats, tuple(args.section) if args.section else None)
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key:36s} {value}")
    return 0
