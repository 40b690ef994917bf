"""Viewer-free rollouts: run a policy in a task, count events, optionally write a video."""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict, dataclass

import numpy as np

from modsoccer.errors import UsageError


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
    import modsoccer
    from modsoccer.io import atomic, video
    from modsoccer.policies import POLICIES
    from modsoccer.tasks.camera import camera, render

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

    overlay = _Overlay() if settings.overlay else None
    summary = {
        "task": settings.task,
        "seed": settings.seed,
        "policy": settings.policy,
        "steps": 0,
        "episodes": 1,
        "goals": 0,
        "collisions": 0,
        "return": 0.0,
    }

    def frames():
        timestep = first
        for _ in range(settings.steps):
            if timestep.last():
                timestep = env.reset()
                summary["episodes"] += 1
                if overlay is not None:
                    overlay.space.reset()  # the lost-side memory is per episode
            timestep = env.step(policy(timestep.observation))
            obs = timestep.observation
            summary["steps"] += 1
            summary["goals"] += int(obs["scored"])
            summary["collisions"] += int(env.task.collision_began)  # as the reward counts
            summary["return"] += float(timestep.reward)
            if overview is not None:
                frame = obs["camera"]
                if overlay is not None:
                    frame, caption = overlay(frame)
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


class _Overlay:
    """Vision's view of a frame: masks and blob boxes drawn on it, and its state in words."""

    def __init__(self) -> None:
        from modsoccer import states

        self.space = states.shoot_avoid_space()

    def __call__(self, frame: np.ndarray) -> tuple[np.ndarray, str]:
        from modsoccer import vision

        masks = vision.masks(frame)  # once: the percept is made from the same masks
        percept = vision.percept_from_masks(masks, frame.shape[1], frame.shape[0])
        text = self.space.describe(self.space.encode(percept))
        return vision.draw_overlay(frame, percept, masks), text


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
