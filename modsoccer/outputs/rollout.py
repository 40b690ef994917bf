"""Viewer-free rollouts: run a policy in a task, count events, optionally write a video."""

from __future__ import annotations

import argparse
import json
from collections.abc import Iterator
from dataclasses import asdict, dataclass

import dm_env
import numpy as np

import modsoccer
from modsoccer.control.episodes import scripted_episode
from modsoccer.control.scripted import POLICIES, ScriptedPolicy
from modsoccer.errors import UsageError
from modsoccer.io import atomic, video
from modsoccer.outputs.videos import vision_overlay
from modsoccer.states import shoot_avoid_space
from modsoccer.tasks.camera import camera, render


@dataclass(frozen=True)
class RolloutSettings:
    """What to roll out.

    Attributes:
        task: ``shoot``, ``avoid`` or ``shoot_avoid``.
        seed: Seeds the environment and the policy (one SeedSequence, spawned in two).
        steps: Control steps to run; an episode that ends is followed by a new one.
        policy: ``random`` or ``chase`` (scripted, drives the ball at the goal).
        video: MP4 path, or ``None`` for no video.
        overlay: Draw on the robot-camera frame what vision extracts (mask tints, blob boxes)
            and caption the video with the discrete state's ``describe()``.
        overview_height: Height of the overview camera's frame in the video, pixels.

    """

    task: str = "shoot_avoid"
    seed: int = 0
    steps: int = 300
    policy: str = "chase"
    video: str | None = None
    overlay: bool = False
    overview_height: int = 280


def rollout(settings: RolloutSettings) -> dict:
    """Run the rollout and return its summary (steps, episodes, goals, collisions, return)."""
    if settings.steps < 1:
        raise UsageError(
            f"--steps must be a positive number of control steps, got {settings.steps}"
        )
    if settings.policy not in POLICIES:
        raise UsageError(f"unknown policy {settings.policy!r}: choose one of {', '.join(POLICIES)}")
    if settings.video is not None:
        atomic.check_writable(settings.video)
    env_seed, policy_seed = np.random.SeedSequence(settings.seed).spawn(2)
    env = modsoccer.load(settings.task, seed=int(env_seed.generate_state(1)[0]))
    policy = POLICIES[settings.policy](np.random.default_rng(policy_seed))
    first = env.reset()  # compiles the physics: cameras must be made after it
    overview = None
    if settings.video is not None:
        h = settings.overview_height
        overview = camera(env.physics, "overview", h, round(h * 8 / 7) // 2 * 2, lit=True)

    space = shoot_avoid_space() if settings.overlay else None  # the caption's state
    summary = {
        "task": settings.task,
        "seed": settings.seed,
        "policy": settings.policy,
        "steps": 0,
        "episodes": 0,
        "goals": 0,
        "collisions": 0,
        "return": 0.0,
    }

    def frames():
        for timestep in _primitives(env, policy, first, settings.steps):
            if timestep.first():
                summary["episodes"] += 1
                if space is not None:
                    space.reset()  # the lost-side memory is per episode
                continue
            obs = timestep.observation
            summary["steps"] += 1
            summary["goals"] += int(obs["scored"])
            summary["collisions"] += int(env.task.collision_began)  # as the reward counts
            summary["return"] += float(timestep.reward)
            if overview is not None:
                frame = obs["camera"]
                if space is not None:
                    frame, percept = vision_overlay(frame)
                    caption = space.describe(space.encode(percept))
                    yield video.caption(video.side_by_side(frame, render(overview)), caption)
                else:
                    yield video.side_by_side(frame, render(overview))

    if settings.video is None:
        for _ in frames():
            pass
    else:
        fps = 1.0 / env.control_timestep()
        video.write_mp4(settings.video, frames(), fps=fps)
        summary["video"] = settings.video
    summary["return"] = round(summary["return"], 6)
    env.close()
    return summary


def _primitives(
    env: dm_env.Environment, policy: ScriptedPolicy, first: dm_env.TimeStep, steps: int
) -> Iterator[dm_env.TimeStep]:
    """``steps`` primitives of ``policy``, episode after episode (each from its reset, whose
    timestep comes first): the next episode starts only when a primitive is still to run.

    Args:
        env: The environment, reset once already.
        policy: The scripted policy.
        first: The first episode's reset timestep.
        steps: Primitives to run in all.
    """
    done = 0
    start: dm_env.TimeStep | None = first
    while True:
        for timestep in scripted_episode(env, policy, first=start):
            yield timestep
            if not timestep.first():
                done += 1
                if done == steps:
                    return
        start = None


def add_parser(subparsers) -> None:
    """Register ``modsoccer rollout``."""
    p = subparsers.add_parser(
        "rollout",
        help="run a policy in a task, optionally write an MP4",
        description=rollout.__doc__,
    )
    d = RolloutSettings()
    p.add_argument("--task", default=d.task, help="shoot, avoid or shoot_avoid")
    p.add_argument("--seed", type=int, default=d.seed, help="seed of environment and policy")
    p.add_argument("--steps", type=int, default=d.steps, help="control steps to run (0.1 s each)")
    p.add_argument("--policy", default=d.policy, help="random or chase (scripted)")
    p.add_argument("--video", default=None, help="write an H.264 MP4 here: robot camera | overview")
    p.add_argument(
        "--overlay",
        action="store_true",
        help="draw masks, blob boxes and the discrete state on the video",
    )
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Entry point of ``modsoccer rollout``."""
    summary = rollout(
        RolloutSettings(
            task=args.task,
            seed=args.seed,
            steps=args.steps,
            policy=args.policy,
            video=args.video,
            overlay=args.overlay,
        )
    )
    if args.json:
        print(json.dumps(summary))
    else:
        print(" ".join(f"{k}={v}" for k, v in summary.items()))
    return 0


__all__ = ["RolloutSettings", "add_parser", "asdict", "rollout", "run"]
