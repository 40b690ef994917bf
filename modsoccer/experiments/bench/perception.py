"""``modsoccer bench`` section ``perception``: the learners' loops through each perception,
and the per-call costs of the projected path (:func:`projector_costs`).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

import modsoccer
from modsoccer import states
from modsoccer.experiments.bench.timing import Stopwatch, best_of
from modsoccer.experiments.bench.world import (
    loop_steps,
    record_controls,
    replay_rate,
    rollout_actions,
)
from modsoccer.perception import vision
from modsoccer.perception.projection import Projector
from modsoccer.perception.switch import open_env
from modsoccer.tasks.camera import camera, render


def _perception_loop(
    perception: str,
    steps: int,
    repeats: int,
    physics_too: bool = False,
    clock: Callable[[], float] = time.perf_counter,
    raw_physics: bool = False,
) -> tuple[float, float | None, float | None]:
    """Steps/s of env step + percept + composite state encode, through one perception.

    Each repeat runs the benchmark's rollout from the first reset, so that every repeat, and
    the physics replay of :func:`~modsoccer.experiments.bench.world.bench_world`, follows one
    trajectory.

    Args:
        perception: ``camera`` or ``projected``.
        steps: Control steps of the rollout.
        repeats: Repeats; the best is kept.
        physics_too: Also replay the rollout's controls on the physics alone (and, with the
            camera, render the rollout's frames), alternating with the loop's repeats, so
            that the loop and what it rides on are timed on one environment under one
            machine load (a shared machine's load drifts over a benchmark's minute).
        clock: What everything is timed with (see :class:`Stopwatch`).
        raw_physics: Replay with bare ``mj_step2`` + ``mj_step1`` calls rather than
            dm_control's ``physics.step`` (see :func:`replay_rate`).

    Returns:
        The loop's best steps/s, the physics replay's and the camera's best milliseconds a
        frame (each ``None`` unless timed).
    """
    env, perceive = open_env("shoot_avoid", 0, perception)
    space = states.shoot_avoid_space()
    actions = rollout_actions(steps)
    episodes = record_controls(env, actions) if physics_too else None
    substeps = round(env.control_timestep() / env.physics.timestep())
    settings = env.task.settings
    robot, visited = None, []
    if physics_too and perception == "camera":
        robot = camera(
            env.physics, env.task.car.camera, settings.camera_height, settings.camera_width
        )
        visited = _visited_states(env, actions)
    actions = actions.tolist()
    best, physics, frame = float("inf"), 0.0, float("inf")
    for _ in range(repeats):
        env.reset()
        space.reset()
        with Stopwatch(clock) as watch:
            for action in actions:
                timestep = env.step(action)
                space.encode(perceive(timestep))
                if timestep.last():
                    env.reset()
                    space.reset()
        best = min(best, watch.seconds)
        if episodes is not None:
            rate = replay_rate(env.physics, episodes, substeps, 1, raw_physics, clock)
            physics = max(physics, rate)
        if robot is not None:
            seconds = _render_seconds(env.physics, robot, visited, clock)
            frame = min(frame, seconds / len(visited))
    env.close()
    return (
        steps / best,
        physics if episodes is not None else None,
        1e3 * frame if robot is not None else None,
    )


def _visited_states(env, actions: np.ndarray) -> list[np.ndarray]:
    """The physics state after each of ``actions``, rolled out from a reset."""
    env.reset()
    visited = []
    for action in actions.tolist():
        last = env.step(action).last()
        visited.append(env.physics.get_state().copy())
        if last:
            env.reset()
    return visited


def _render_seconds(physics, robot, visited: list[np.ndarray], clock) -> float:
    """Seconds ``robot`` takes to render the frames of ``visited`` (states set untimed)."""
    watch = Stopwatch(clock)
    for state in visited:
        physics.set_state(state)
        physics.forward()
        with watch:
            render(robot)
    return watch.seconds


def vision_extract_us(calls: int = 200, repeats: int = 3, seed: int = 0) -> float:
    """CPU microseconds of one HSV extraction of a rendered robot-camera frame (best of
    ``repeats`` means over ``calls``): measured here, where ``tests/test_vision.py`` once timed
    a synthetic image, because a speed is a benchmark's figure, never a test's.
    """
    env = modsoccer.load("shoot_avoid", seed=seed)
    image = env.reset().observation["camera"]
    env.close()
    vision.extract(image)

    def run() -> float:
        watch = Stopwatch(time.thread_time)
        with watch:
            for _ in range(calls):
                vision.extract(image)
        return watch.seconds / calls

    return best_of(repeats, run) * 1e6


def bench_perception(steps: int = 300, repeats: int = 3) -> dict:
    """The learners' loops: camera (render + HSV extract) and projected (no rendering).

    ``projected_over_physics`` divides the projected loop's rate by that of the physics of
    its own rollout, replayed between its repeats (``projected_loop_physics_steps_per_s``).
    ``camera_over_limit`` divides the camera loop's rate by the most that physics and
    rendering allow, ``camera_limit_steps_per_s``: a control step's physics (its rollout's
    controls replayed between its repeats with bare MuJoCo calls, the floor under any loop)
    plus one robot frame (``camera_loop_render_ms``: the rollout's own frames, rendered
    there too). What it lacks of 1 is vision, state and the observation around them. All
    three are timed in the process's CPU time (llvmpipe's rasteriser thread included), which
    a shared machine's load inflates less than the wall clock.
    """
    camera_rate, camera_physics, frame_ms = _perception_loop(
        "camera", steps, max(repeats, 5), True, time.process_time, raw_physics=True
    )
    limit = 1.0 / (1.0 / camera_physics + frame_ms / 1e3)
    projected, physics, _ = _perception_loop(
        "projected", loop_steps(steps), max(repeats, 5), physics_too=True
    )
    return {
        "vision_extract_us": vision_extract_us(repeats=repeats),
        "camera_loop_steps_per_s": camera_rate,
        "camera_loop_physics_steps_per_s": camera_physics,
        "camera_loop_render_ms": frame_ms,
        "camera_limit_steps_per_s": limit,
        "camera_over_limit": camera_rate / limit,
        "projected_loop_steps_per_s": projected,
        "projected_loop_physics_steps_per_s": physics,
        "projected_over_physics": projected / physics,
    }


def projector_costs(
    steps: int = 500, seed: int = 0, repeats: int = 3, lines: bool = True
) -> dict[str, float]:
    """Per-call cost of the projected path, and the camera-free loop's throughput.

    Costs are best-of-``repeats`` means over the states of a random rollout, in microseconds
    of this process's CPU time (``time.thread_time``): a neighbour's load on a shared
    machine then inflates them less.

    Args:
        steps: Control steps of the random rollout.
        seed: Seeds the environment and the rollout.
        repeats: Repeats; the best is kept.
        lines: Draw the carpet lines.

    Returns:
        ``labels_us``, ``percept_us`` and ``percept_from_masks_us`` (a call each),
        ``env_step_us`` and ``loop_us`` (a control step without and with perception and
        state encoding), and ``loop_steps_per_s``.
    """
    env = modsoccer.load("shoot_avoid", seed=seed, render_camera=False)
    projector = Projector(env, lines=lines)
    rng = np.random.default_rng(seed)
    actions = rng.integers(7, size=steps).tolist()
    env.reset()  # compiles the physics
    physics = env.physics
    recorded = []
    for action in actions:
        if env.step(action).last():
            env.reset()
        recorded.append(physics.get_state().copy())

    def cost(fn) -> float:
        def run() -> float:
            watch = Stopwatch(time.thread_time)
            for state in recorded:
                physics.set_state(state)
                physics.forward()
                with watch:
                    fn(physics)
            return watch.seconds / len(recorded)

        return best_of(repeats, run) * 1e6

    masks = []
    for state in recorded:
        physics.set_state(state)
        physics.forward()
        masks.append(projector.masks(physics))
    with Stopwatch(time.thread_time) as watch:
        for m in masks:
            vision.percept_from_masks(m, projector.width, projector.height)
    from_masks = watch.seconds / len(masks) * 1e6
    space = states.shoot_avoid_space()

    def loop(perceive: bool) -> float:
        env.reset()
        space.reset()
        with Stopwatch(time.thread_time) as watch:
            for action in actions:
                timestep = env.step(action)
                if perceive:
                    space.encode(projector.percept(env.physics))
                if timestep.last():
                    env.reset()
                    space.reset()
        return watch.seconds / len(actions) * 1e6

    result = {"labels_us": cost(projector.labels), "percept_us": cost(projector.percept)}
    result["percept_from_masks_us"] = from_masks
    result["env_step_us"] = best_of(repeats, lambda: loop(False))
    result["loop_us"] = best_of(repeats, lambda: loop(True))
    result["loop_steps_per_s"] = 1e6 / result["loop_us"]
    env.close()
    return result
