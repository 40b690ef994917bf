"""``modsoccer bench``: throughput of physics, rendering and the environment on this machine.

Figures are best-of-``repeats`` rates over a fixed number of steps, so that a noisy, shared
machine reports what the code can do rather than what a neighbour took. Rendering runs with
one llvmpipe thread (``LP_NUM_THREADS=1``) unless the variable is already set: the targets are
for one core.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable

import numpy as np

from modsoccer.io.provenance import provenance


def _best_rate(fn: Callable[[], None], count: int, repeats: int) -> float:
    """Best calls-per-second of ``fn`` over ``repeats`` runs of ``count`` calls."""
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(count):
            fn()
        best = min(best, time.perf_counter() - start)
    return count / best


def _loop_steps(steps: int) -> int:
    """Length of the rollout the learner loops and the physics they ride on are timed over."""
    return max(steps, 1000)


def _rollout_actions(count: int) -> np.ndarray:
    """The benchmark's random primitives: the same for every loop, so the same trajectory."""
    return np.random.default_rng(0).integers(7, size=count)


def _record_controls(env, actions: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Roll ``actions`` out through ``env``: per episode, its start state and the actuator
    controls of each of its control steps.
    """
    env.reset()  # before taking the physics: the first reset compiles a new one
    physics = env.physics
    episodes, ctrls = [], []
    start = physics.get_state().copy()
    for action in actions.tolist():
        last = env.step(action).last()
        ctrls.append(physics.data.ctrl.copy())
        if last:
            episodes.append((start, np.array(ctrls)))
            env.reset()
            start, ctrls = physics.get_state().copy(), []
    if ctrls:
        episodes.append((start, np.array(ctrls)))
    return episodes


def _replay_rate(physics, episodes, substeps: int, repeats: int, raw: bool = False) -> float:
    """Best control steps/s of physics alone replaying recorded controls: the physics of the
    very trajectory a loop drives, contacts and all, with no Python around it but the actuator
    writes. Episode starts are set untimed.

    Args:
        physics: The environment's physics.
        episodes: From :func:`_record_controls`.
        substeps: Physics steps a control step.
        repeats: Replays; the best is kept.
        raw: Step with MuJoCo's own ``mj_step2`` + ``mj_step1`` instead of dm_control's
            ``physics.step`` (which checks for divergence every substep).
    """
    import mujoco

    model, data = physics.model.ptr, physics.data.ptr
    ctrl = data.ctrl
    count = sum(len(c) for _, c in episodes)
    best = float("inf")
    for _ in range(repeats):
        total = 0.0
        for state, ctrls in episodes:
            physics.set_state(state)
            physics.forward()
            start = time.perf_counter()
            for c in ctrls:
                ctrl[:] = c
                if raw:
                    for _ in range(substeps):
                        mujoco.mj_step2(model, data)
                        mujoco.mj_step1(model, data)
                else:
                    for _ in range(substeps):
                        physics.step()
            total += time.perf_counter() - start
        best = min(best, total)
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
    # The world at rest after a reset: the cheapest physics there is (few, settled contacts).
    result["physics_idle_steps_per_s"] = _best_rate(physics_control_step, steps, repeats)
    # The physics the learner loops ride on: their own random rollout, car driving, recorded
    # on a fresh environment of the same seed (this one's resets have moved its start poses).
    fresh = modsoccer.load("shoot_avoid", seed=0, render_camera=False)
    episodes = _record_controls(fresh, _rollout_actions(_loop_steps(steps)))
    result["physics_steps_per_s"] = _replay_rate(fresh.physics, episodes, substeps, repeats)
    # The same with bare MuJoCo calls: the floor under any dm_control loop.
    result["physics_raw_steps_per_s"] = _replay_rate(
        fresh.physics, episodes, substeps, repeats, True
    )
    fresh.close()
    env.reset()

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


def _perception_loop(
    perception: str, steps: int, repeats: int, physics_too: bool = False
) -> tuple[float, float | None]:
    """Steps/s of env step + percept + composite state encode, through one perception.

    Each repeat runs the benchmark's rollout from the first reset, so that every repeat, and
    the physics replay of :func:`bench_world`, follows one trajectory.

    Args:
        perception: ``camera`` or ``projected``.
        steps: Control steps of the rollout.
        repeats: Repeats; the best is kept.
        physics_too: Also replay the rollout's controls on the physics alone, alternating
            with the loop's repeats, so that the loop and the physics it rides on are timed
            on one environment under one machine load (a shared machine's load drifts over
            a benchmark's minute).

    Returns:
        The loop's best steps/s, and the physics replay's (``None`` without ``physics_too``).
    """
    from modsoccer import states
    from modsoccer.perception import open_env

    env, perceive = open_env("shoot_avoid", 0, perception)
    space = states.shoot_avoid_space()
    actions = _rollout_actions(steps)
    episodes = _record_controls(env, actions) if physics_too else None
    substeps = round(env.control_timestep() / env.physics.timestep())
    actions = actions.tolist()
    best, physics = float("inf"), 0.0
    for _ in range(repeats):
        env.reset()
        space.reset()
        start = time.perf_counter()
        for action in actions:
            timestep = env.step(action)
            space.encode(perceive(timestep))
            if timestep.last():
                env.reset()
                space.reset()
        best = min(best, time.perf_counter() - start)
        if episodes is not None:
            physics = max(physics, _replay_rate(env.physics, episodes, substeps, 1))
    env.close()
    return steps / best, (physics if episodes is not None else None)


def bench_perception(steps: int = 300, repeats: int = 3) -> dict:
    """The learners' loops: camera (render + HSV extract) and projected (no rendering).

    ``projected_over_physics`` divides the projected loop's rate by that of the physics of
    its own rollout, replayed between its repeats (``projected_loop_physics_steps_per_s``).
    """
    camera, _ = _perception_loop("camera", steps, repeats)
    projected, physics = _perception_loop(
        "projected", _loop_steps(steps), max(repeats, 5), physics_too=True
    )
    return {
        "camera_loop_steps_per_s": camera,
        "projected_loop_steps_per_s": projected,
        "projected_loop_physics_steps_per_s": physics,
        "projected_over_physics": projected / physics,
    }


def _render_worker(steps: int) -> None:
    """Once ready (a first line out), time ``steps`` robot-camera frames for each line read
    from stdin, printing milliseconds a frame, until stdin closes: :func:`bench_backends` runs
    one under each backend.
    """
    import modsoccer
    from modsoccer.tasks.camera import camera, render

    env = modsoccer.load("shoot_avoid", seed=0, render_camera=False)
    env.reset()
    settings = env.task.settings
    robot = camera(env.physics, env.task.car.camera, settings.camera_height, settings.camera_width)
    render(robot)
    print("ready", flush=True)
    for _ in sys.stdin:
        start = time.perf_counter()
        for _ in range(steps):
            render(robot)
        print(1e3 * (time.perf_counter() - start) / steps, flush=True)
    env.close()


def bench_backends(steps: int = 300, repeats: int = 3) -> dict:
    """``render_ms_<backend>``: the 128 x 112 robot frame under each installed backend.

    A process renders through one backend only, so each backend's frames are timed in a
    process of its own; the processes take turns, repeat by repeat, so that a shared machine's
    drifting load falls on both alike, and the best repeat of each is kept.
    """
    from modsoccer import _gl

    workers = {}
    try:
        for backend in _gl.installed_backends():
            env = dict(os.environ, MUJOCO_GL=backend)
            env.pop("PYOPENGL_PLATFORM", None)  # set to this process's backend
            workers[backend] = subprocess.Popen(
                [
                    sys.executable,
                    "-c",
                    f"from modsoccer import bench; bench._render_worker({steps})",
                ],
                env=env,
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )

        def reply(backend: str, ask: bool) -> str:
            worker = workers[backend]
            try:
                if ask:
                    worker.stdin.write("\n")
                    worker.stdin.flush()
                line = worker.stdout.readline()
            except BrokenPipeError:  # the worker has died
                line = ""
            if not line:
                last = (worker.stderr.read().strip().splitlines() or ["no message"])[-1]
                raise RuntimeError(f"rendering under MUJOCO_GL={backend} failed: {last}")
            return line

        for backend in workers:  # all built and warm before any is timed
            reply(backend, ask=False)
        best = dict.fromkeys(workers, float("inf"))
        for _ in range(repeats):
            for backend in workers:
                best[backend] = min(best[backend], float(reply(backend, ask=True)))
    finally:
        for worker in workers.values():
            with contextlib.suppress(BrokenPipeError):
                worker.stdin.close()
            worker.wait(timeout=60)
    return {f"render_ms_{backend}": ms for backend, ms in best.items()}


def bench_sweep(steps: int = 300, repeats: int = 3) -> dict:
    """A sweep with 1 and 2 workers, and on Ray (:mod:`modsoccer.experiments.sweep_bench`)."""
    from modsoccer.experiments.sweep_bench import bench_sweep as sweep

    return sweep(steps=steps, repeats=repeats)


def bench_hidden(steps: int = 300, repeats: int = 3) -> dict:
    """Order selection over a run-sized table, both estimators (:mod:`modsoccer.hidden.speed`).

    ``steps`` and ``repeats`` do not apply: the figures are CPU seconds of one pass.
    """
    from modsoccer.hidden.speed import order_selection_speed

    figures = order_selection_speed(np.random.default_rng(2024))
    return {f"hidden_{key}": value for key, value in figures.items()}


# Sections of the benchmark: name -> function returning a dict of figures.
SECTIONS: dict[str, Callable[..., dict]] = {
    "world": bench_world,
    "perception": bench_perception,
    "backends": bench_backends,
    "sweep": bench_sweep,
    "hidden": bench_hidden,
}
# Run unless --section names others; sweep takes minutes, hidden about half of one.
DEFAULT_SECTIONS = ("world", "perception", "backends")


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
