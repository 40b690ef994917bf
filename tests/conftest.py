"""Shared fixtures: environments are costly to build, so tests share them per module."""

from __future__ import annotations

import math

import numpy as np
import pytest

import modsoccer
from modsoccer.tasks import StartSettings

# The files that take minutes, slowest first (measured: `pytest --durations`, summed by file):
# `make test` runs one file a worker in collection order, so a long file that starts last holds
# the suite's end while the other worker idles. Longest first keeps the end even.
SLOWEST_FIRST = (
    "test_reproduce.py",
    "test_resume_after_kill.py",
    "test_notebooks.py",
    "test_sweep.py",
    "test_bench.py",
    "test_hidden_order.py",
    "test_training.py",
    "test_later_methods.py",
)


def pytest_collection_modifyitems(config, items):
    """Order the slowest files first, the others after them as collected (a stable sort)."""
    rank = {name: i for i, name in enumerate(SLOWEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))


# The ball on the goal axis 1.5 m ahead of a car at the centre, which faces the target goal.
CENTRE_START = StartSettings(
    ball_goal_distance=(0.3, 0.3),
    ball_goal_angle=(0.0, 0.0),
    car_behind_ball=(1.5, 1.5),
    car_heading_noise=0.0,
)


def reset_clear(env):
    """Reset, then move the ball out of the car's way (behind it, in a corner)."""
    timestep = env.reset()
    if env.task.has_ball:
        env.task._ball.set_pose(env.physics, position=[-1.5, -1.0, 0.1], quaternion=[1, 0, 0, 0])
        env.physics.forward()
    return timestep


@pytest.fixture(scope="module")
def shoot_env():
    env = modsoccer.load("shoot", seed=0, start=CENTRE_START)
    yield env
    env.close()


def set_car(env, x: float, y: float, yaw: float) -> None:
    """Place the car at a pose (after a reset) and recompute positions."""
    task = env.task
    task.car.set_pose(
        env.physics, position=[x, y, 0.0], quaternion=[math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]
    )
    env.physics.forward()


def angle_diff(a: float, b: float) -> float:
    return float((a - b + np.pi) % (2 * np.pi) - np.pi)
