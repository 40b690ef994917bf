"""``modsoccer bench`` sections ``world`` and ``backends``: physics, robot-camera rendering
and ``env.step``, and the robot frame under each installed GL backend.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import time

import mujoco
import numpy as np
from dm_control import mjcf

import modsoccer
from modsoccer.experiments.bench.timing import Stopwatch, best_of, best_rate
from modsoccer.tasks.camera import camera, render
from modsoccer.world import gl


def loop_steps(steps: int) -> int:
    """Length of the rollout the learner loops and the physics they ride on are timed over."""
    return max(steps, 1000)


def rollout_actions(count: int) -> np.ndarray:
    """The benchmark's random primitives: the same for every loop, so the same trajectory."""
    return np.random.default_rng(0).integers(7, size=count)


def record_controls(env, actions: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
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


def replay_rate(
    physics, episodes, substeps: int, repeats: int, raw: bool = False, clock=time.perf_counter
) -> float:
    """Best control steps/s of physics alone replaying recorded controls: the physics of the
    very trajectory a loop drives, contacts and all, with no Python around it but the actuator
    writes. Episode starts are set untimed.

    Args:
        physics: The environment's physics.
        episodes: From :func:`record_controls`.
        substeps: Physics steps a control step.
        repeats: Replays; the best is kept.
        raw: Step with MuJoCo's own ``mj_step2`` + ``mj_step1`` instead of dm_control's
            ``physics.step`` (which checks for divergence every substep).
        clock: What the replay is timed with (see :class:`Stopwatch`).

    Returns:
        Control steps a second.
    """
    model, data = physics.model.ptr, physics.data.ptr
    ctrl = data.ctrl
    count = sum(len(c) for _, c in episodes)

    def replay() -> float:
        watch = Stopwatch(clock)
        for state, ctrls in episodes:
            physics.set_state(state)
            physics.forward()
            with watch:
                for c in ctrls:
                    ctrl[:] = c
                    if raw:
                        for _ in range(substeps):
                            mujoco.mj_step2(model, data)
                            mujoco.mj_step1(model, data)
                    else:
                        for _ in range(substeps):
                            physics.step()
        return watch.seconds

    return count / best_of(repeats, replay)


def bench_world(steps: int = 300, repeats: int = 3) -> dict:
    """Physics, robot-camera rendering (ours and MuJoCo's defaults) and ``env.step``."""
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
    result["physics_idle_steps_per_s"] = best_rate(physics_control_step, steps, repeats)
    # The physics the learner loops ride on: their own random rollout, car driving, recorded
    # on a fresh environment of the same seed (this one's resets have moved its start poses).
    fresh = modsoccer.load("shoot_avoid", seed=0, render_camera=False)
    episodes = record_controls(fresh, rollout_actions(loop_steps(steps)))
    result["physics_steps_per_s"] = replay_rate(fresh.physics, episodes, substeps, repeats)
    # The same with bare MuJoCo calls: the floor under any dm_control loop.
    result["physics_raw_steps_per_s"] = replay_rate(
        fresh.physics, episodes, substeps, repeats, True
    )
    fresh.close()
    env.reset()

    settings = env.task.settings
    robot = camera(physics, env.task.car.camera, settings.camera_height, settings.camera_width)
    render(robot)
    result["render_ms"] = 1e3 / best_rate(lambda: render(robot), steps, repeats)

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
    result["default_render_ms"] = 1e3 / best_rate(lambda: render(default_cam), 20, repeats)
    result["default_over_ours"] = result["default_render_ms"] / result["render_ms"]

    counter = iter(range(10**12))

    def env_step() -> None:
        i = next(counter)
        if env.step(int(actions[i % steps])).last():
            env.reset()

    env.reset()
    result["env_steps_per_s"] = best_rate(env_step, steps, repeats)
    result["camera"] = f"{settings.camera_width}x{settings.camera_height}"
    env.close()
    return result


def render_worker(steps: int) -> None:
    """Once ready (a first line out), time ``steps`` robot-camera frames for each line read
    from stdin, printing milliseconds a frame, until stdin closes: :func:`bench_backends` runs
    one under each backend.
    """
    env = modsoccer.load("shoot_avoid", seed=0, render_camera=False)
    env.reset()
    settings = env.task.settings
    robot = camera(env.physics, env.task.car.camera, settings.camera_height, settings.camera_width)
    render(robot)
    print("ready", flush=True)
    for _ in sys.stdin:
        with Stopwatch() as watch:
            for _ in range(steps):
                render(robot)
        print(1e3 * watch.seconds / steps, flush=True)
    env.close()


def bench_backends(steps: int = 300, repeats: int = 3) -> dict:
    """``render_ms_<backend>``: the 128 x 112 robot frame under each installed backend.

    A process renders through one backend only, so each backend's frames are timed in a
    process of its own; the processes take turns, repeat by repeat, so that a shared machine's
    drifting load falls on both alike, and the best repeat of each is kept.
    """
    workers = {}
    try:
        for backend in gl.installed_backends():
            env = dict(os.environ, MUJOCO_GL=backend)
            env.pop("PYOPENGL_PLATFORM", None)  # set to this process's backend
            workers[backend] = subprocess.Popen(
                [
                    sys.executable,
                    "-c",
                    f"from modsoccer.experiments.bench import world; world.render_worker({steps})",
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
