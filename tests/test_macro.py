"""Macro-actions: a primitive repeats until the discrete state changes, a cap or a stall."""

from __future__ import annotations

import math

import pytest

import modsoccer
from modsoccer.control.macro import MacroEnv, MacroSettings
from tests.conftest import CENTRE_START

FORWARD, STOP = modsoccer.ACTIONS.index("forward"), modsoccer.ACTIONS.index("stop")


class XBins:
    """A state space over the car's x position in 0.2 m bins (privileged, for the test)."""

    n = 40

    def reset(self) -> None:
        self.resets = getattr(self, "resets", 0) + 1

    def encode(self, x: float) -> int:
        return int(math.floor((x + 4.0) / 0.2))


def perceive_x(timestep) -> float:
    return round(float(timestep.observation["car_pose"][0]), 4)


@pytest.fixture(scope="module")
def macro():
    env = modsoccer.load("shoot", seed=0, start=CENTRE_START, render_camera=False)
    return MacroEnv(env, perceive_x, XBins(), MacroSettings(max_primitives=30, stall_primitives=4))


def test_action_lasts_until_the_state_changes(macro):
    s0 = macro.reset()
    step = macro.step(FORWARD)
    assert step.state != s0
    # 0.2 m bins at up to 0.05 m a primitive: several primitives, never one.
    assert 2 <= step.k <= 12
    again = macro.step(FORWARD)
    assert again.state == step.state + 1 and again.k >= 3


def test_stop_ends_by_the_stall_check(macro):
    macro.reset()
    macro.step(FORWARD)
    for _ in range(3):  # let the car come to rest
        step = macro.step(STOP)
    assert step.k <= 4 + 1 and step.state == macro.state


def test_cap_ends_a_long_action():
    env = modsoccer.load("shoot", seed=0, start=CENTRE_START, render_camera=False)
    coarse = XBins()
    coarse.encode = lambda x: 0  # the state never changes
    m = MacroEnv(env, perceive_x, coarse, MacroSettings(max_primitives=7, stall_primitives=100))
    m.reset()
    assert m.step(FORWARD).k == 7


def test_reset_resets_the_space_memory(macro):
    before = macro.space.resets
    macro.reset()
    assert macro.space.resets == before + 1 and macro.primitives == 0


def test_rewards_and_events_are_summed():
    env = modsoccer.load("shoot", seed=0, render_camera=False)
    m = MacroEnv(env, perceive_x, XBins(), MacroSettings())
    m.reset()
    env.task._ball.set_pose(env.physics, position=[1.95, 0.0, 0.1], quaternion=[1, 0, 0, 0])
    env.physics.forward()
    step = m.step(STOP)
    assert step.scored and step.reward == 1.0 and step.last and step.discount == 0.0


def test_contact_with_the_keeper_is_counted_per_primitive():
    from modsoccer.tasks import KeeperSettings, StartSettings
    from tests.conftest import set_car

    start = StartSettings(keeper_x=(1.0, 1.0), keeper_y=(0.0, 0.0), keeper_yaw_noise=0.0)
    env = modsoccer.load("avoid", seed=0, start=start, keeper=KeeperSettings(chase_probability=1.0))
    constant = XBins()
    constant.encode = lambda x: 0  # one long action
    m = MacroEnv(env, perceive_x, constant, MacroSettings(max_primitives=60, stall_primitives=100))
    m.reset()
    set_car(env, 0.2, 0.0, 0.0)  # 0.8 m in front of the keeper, which drives into the car
    touching = []
    primitive = env.step

    def step(action):
        ts = primitive(action)
        touching.append(bool(ts.observation["collided"]))
        return ts

    env.step = step
    result = m.step(STOP)
    assert result.k == 60 and sum(touching) > 10  # pushed for over a second
    assert result.contact_primitives == sum(touching)
    assert result.collisions >= 1 and touching.index(True) == result.first_collision
