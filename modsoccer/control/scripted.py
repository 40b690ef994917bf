"""Scripted policies for rollouts and baselines: not learners, and they may use privileged
observations (poses), which learners never do.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import numpy as np

from modsoccer.world.actions import ACTIONS

ScriptedPolicy = Callable[[Mapping[str, np.ndarray]], int]
"""A scripted policy: a timestep's observation (privileged poses included) -> a primitive."""

TARGET_GOAL_XY = (1.8, 0.0)


def random_policy(rng: np.random.Generator) -> ScriptedPolicy:
    """Uniformly random primitives."""
    return lambda observation: int(rng.integers(len(ACTIONS)))


def chase_policy(rng: np.random.Generator, turn_threshold: float = 0.25) -> ScriptedPolicy:
    """Drive at a point just behind the ball on the goal line's side, then through the ball.

    Falls back to random primitives in a task without a ball.
    """
    fallback = random_policy(rng)
    forward, left, right = (
        ACTIONS.index("forward"),
        ACTIONS.index("forward_left"),
        ACTIONS.index("forward_right"),
    )

    def act(observation: Mapping[str, np.ndarray]) -> int:
        ball = observation["ball_pos"]
        if np.isnan(ball).any():
            return fallback(observation)
        x, y, yaw = observation["car_pose"]
        gx, gy = TARGET_GOAL_XY
        to_goal = math.atan2(gy - ball[1], gx - ball[0])
        # Aim 0.25 m behind the ball until close to that line, then at the ball itself.
        behind = (ball[0] - 0.25 * math.cos(to_goal), ball[1] - 0.25 * math.sin(to_goal))
        target = behind if math.hypot(behind[0] - x, behind[1] - y) > 0.15 else tuple(ball)
        error = (math.atan2(target[1] - y, target[0] - x) - yaw + math.pi) % (2 * math.pi) - math.pi
        if error > turn_threshold:
            return left
        if error < -turn_threshold:
            return right
        return forward

    return act


POLICIES: dict[str, Callable[[np.random.Generator], ScriptedPolicy]] = {
    "random": random_policy,
    "chase": chase_policy,
}


def mixed_policy(rng: np.random.Generator, chase_share: float) -> ScriptedPolicy:
    """Each step :func:`chase_policy` with probability ``chase_share``, else a uniformly random
    primitive: seeded rollouts that visit both purposeful and arbitrary states (perception's
    diagnostics compare paths over them).
    """
    chase = chase_policy(rng)

    def act(observation: Mapping[str, np.ndarray]) -> int:
        chasing = rng.uniform() < chase_share
        return chase(observation) if chasing else int(rng.integers(len(ACTIONS)))

    return act
