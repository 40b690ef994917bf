"""Each primitive moves the car the way its name says (about 1 s from rest)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import modsoccer
from tests.conftest import angle_diff, reset_clear

STEPS = 10  # 10 control steps of 0.1 s


def drive(env, action: str):
    reset_clear(env)
    start = env.task._car_pose().copy()
    for _ in range(STEPS):
        ts = env.step(modsoccer.ACTIONS.index(action))
    end = ts.observation["car_pose"]
    heading = np.array([math.cos(start[2]), math.sin(start[2])])
    advance = float(np.dot(end[:2] - start[:2], heading))
    return advance, angle_diff(end[2], start[2]), float(np.linalg.norm(end[:2] - start[:2]))


@pytest.mark.parametrize("action", ["forward", "forward_left", "forward_right"])
def test_forward_primitives_advance_along_heading(shoot_env, action):
    advance, _, _ = drive(shoot_env, action)
    assert advance > 0.25  # ~0.5 m/s for 1 s, less on a curve


@pytest.mark.parametrize("action", ["backward", "backward_left", "backward_right"])
def test_backward_primitives_reverse(shoot_env, action):
    advance, _, _ = drive(shoot_env, action)
    assert advance < -0.25


@pytest.mark.parametrize("action", ["forward_left", "backward_left"])
def test_left_raises_yaw(shoot_env, action):
    _, turn, _ = drive(shoot_env, action)
    assert turn > math.radians(20)


@pytest.mark.parametrize("action", ["forward_right", "backward_right"])
def test_right_lowers_yaw(shoot_env, action):
    _, turn, _ = drive(shoot_env, action)
    assert turn < -math.radians(20)


@pytest.mark.parametrize("action", ["forward", "backward"])
def test_straight_keeps_heading(shoot_env, action):
    _, turn, _ = drive(shoot_env, action)
    assert abs(turn) < math.radians(2)


def test_stop_stays_put(shoot_env):
    advance, turn, moved = drive(shoot_env, "stop")
    assert moved < 0.005 and abs(turn) < math.radians(0.5)


def test_wheels_do_not_crab():
    """Driving straight for 3 s drifts sideways by under 1 cm (MuJoCo issue #57)."""
    from tests.conftest import CENTRE_START

    env = modsoccer.load("shoot", seed=3, start=CENTRE_START)
    reset_clear(env)
    for _ in range(30):
        ts = env.step(modsoccer.ACTIONS.index("forward"))
    assert abs(ts.observation["car_pose"][1]) < 0.01
