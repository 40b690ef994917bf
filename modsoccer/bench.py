"""``modsoccer bench``: throughput of physics, rendering and the environment on this machine.

Figures are best-of-``repeats`` rates over a fixed number of steps, so that a noisy, shared
machine reports what the code can do rather than what a neighbour took. Rendering runs with
one llvmpipe thread (``LP_NUM_THREADS=1``) unless the variable is already set: the targets are
for one core.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections.abc import Callable

import numpy as np


def _best_rate(fn: Callable[[], None], count: int, repeats: int) -> float:
    """Best calls-per-second of ``fn`` over ``repeats`` runs of ``count`` calls."""
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(count):
            fn()
        best = min(best, time.perf_counter() - start)
    return count / best


def bench_world(steps: int = 300, repeats: int = 3) -> dict:
    """Physics, robot-camera rendering (ours and MuJoCo's defaults) and ``env.step``."""
    from dm_control import mjcf

    import modsoccer
    from modsoccer.tasks.camera import camera, render

    env = modsoccer.load("shoot_avoid", seed=0)
    env.reset()
    physics = env.physics
    substeps = round(env.control_timestep() / physics.timestep())
    rng = np.random.default_rng(0)
    actions = rng.integers(len(modsoccer.ACTIONS), size=steps)

    def physics_control_step() -> None:
        for _ in range(substeps):
            physics.step()

    result: dict = {"physics_substeps_per_control_step": substeps}
    result["physics_steps_per_s"] = _best_rate(physics_control_step, steps, repeats)

    settings = env.task.settings
    robot = camera(physics, env.task.car.camera, settings.camera_height, settings.camera_width)
    render(robot)
    result["render_ms"] = 1e3 / _best_rate(lambda: render(robot), steps, repeats)

    # The same frame as MuJoCo renders it by default: 4096 shadow map, 4x multisampling, lights.
    model = env.task.root_entity.mjcf_model
    quality = model.visual.quality
    ours = (quality.shadowsize, quality.offsamples)
    quality.shadowsize, quality.offsamples = 4096, 4
    default_physics = mjcf.Physics.from_mjcf_model(model)
    quality.shadowsize, quality.offsamples = ours
    default_physics.data.qpos[:] = physics.data.qpos
    default_physics.forward()
    default_cam = camera(
        default_physics, "car/eye", settings.camera_height, settings.camera_width, lit=True
    )
    render(default_cam)
    result["default_render_ms"] = 1e3 / _best_rate(lambda: render(default_cam), 20, repeats)
    result["default_over_ours"] = result["default_render_ms"] / result["render_ms"]

    counter = iter(range(10**12))

    def env_step() -> None:
        i = next(counter)
        if env.step(int(actions[i % steps])).last():
            env.reset()

    env.reset()
    result["env_steps_per_s"] = _best_rate(env_step, steps, repeats)
    result["camera"] = f"{settings.camera_width}x{settings.camera_height}"
    env.close()
    return result


def _perception_loop(perception: str, steps: int, repeats: int) -> float:
    """Steps/s of env step + percept + composite state encode, through one perception."""
    from modsoccer import states
    from modsoccer.perception import open_env

    env, perceive = open_env("shoot_avoid", 0, perception)
    space = states.shoot_avoid_space()
    actions = np.random.default_rng(0).integers(7, size=steps)
    counter = iter(range(10**12))

    def loop_step() -> None:
        i = next(counter)
        ts = env.step(int(actions[i % steps]))
        space.encode(perceive(ts))
        if ts.last():
            env.reset()
            space.reset()

    env.reset()
    rate = _best_rate(loop_step, steps, repeats)
    env.close()
    return rate


def bench_perception(steps: int = 300, repeats: int = 3) -> dict:
    """The learners' loops: camera (render + HSV extract) and projected (no rendering)."""
    camera = _perception_loop("camera", steps, repeats)
    projected = _perception_loop("projected", max(steps, 1000), repeats)
    return {"camera_loop_steps_per_s": camera, "projected_loop_steps_per_s": projected}


# Sections of the benchmark: name -> function returning a dict of figures.
SECTIONS: dict[str, Callable[..., dict]] = {"world": bench_world, "perception": bench_perception}


def run_bench(steps: int = 300, repeats: int = 3, sections: tuple[str, ...] | None = None) -> dict:
    """Run the benchmark sections and return one flat dict of figures plus context."""
    os.environ.setdefault("LP_NUM_THREADS", "1")
    out: dict = {
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
        "mujoco_gl": os.environ.get("MUJOCO_GL"),
        "lp_num_threads": os.environ.get("LP_NUM_THREADS"),
    }
    for name in sections or tuple(SECTIONS):
        out.update(SECTIONS[name](steps=steps, repeats=repeats))
    if "projected_loop_steps_per_s" in out and "physics_steps_per_s" in out:
        out["projected_over_physics"] = (
            out["projected_loop_steps_per_s"] / out["physics_steps_per_s"]
        )
    return {k: (round(v, 3) if isinstance(v, float) else v) for k, v in out.items()}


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
        help="run only this section (repeatable)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Entry point of ``modsoccer bench``."""
    from modsoccer.errors import UsageError

    if args.steps < 1 or args.repeats < 1:
        raise UsageError("--steps and --repeats must be positive")
    result = run_bench(args.steps, args.repeats, tuple(args.section) if args.section else None)
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key:36s} {value}")
    return 0
