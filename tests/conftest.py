"""Shared fixtures: environments are costly to build, so tests share them per module."""

from __future__ import annotations

import math

import numpy as np
import pytest

import modsoccer
from modsoccer.tasks import StartSettings

# A start with the car at the centre facing +x and the ball far away in a corner.
CENTRE_START = StartSettings(
    car_x=(0.0, 0.0),
    car_y=(0.0, 0.0),
    car_yaw=(0.0, 0.0),
    ball_distance=(3.0, 3.0),
    ball_bearing=(math.pi / 2, math.pi / 2),
)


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
