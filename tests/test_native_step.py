"""The compiled control step (``tasks/native.py``) against the Python loop and composer's own
step: the same physics, events, observations and states, step for step."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from dm_control import composer
from dm_control.rl import control

import modsoccer
from modsoccer import states
from modsoccer.perception.projection import Projector
from modsoccer.tasks import TASKS, StartSettings, build, native, settings_from_options
from modsoccer.tasks.environment import SoccerEnvironment

FORWARD = modsoccer.ACTIONS.index("forward")
STOP = modsoccer.ACTIONS.index("stop")


def _actions(seed: int) -> list[int]:
    """Random primitives, then scripted runs: straight ahead (into the ball, a wall or the
    keeper), turns held, and stops, so that contacts, goals and balls out all happen.
    """
    rng = np.random.default_rng(seed)
    scripted = []
    for action in rng.permutation(len(modsoccer.ACTIONS)).tolist() * 2:
        scripted += [FORWARD] * 25 + [action] * 12 + [STOP] * 3
    return rng.integers(len(modsoccer.ACTIONS), size=80).tolist() + scripted


def _trajectory(task: str, make) -> list[tuple]:
    """Everything a step changes, for each step of a seeded run of :func:`_actions`."""
    # Balls near the goal with the car behind them: driving straight on scores or shoots out.
    start = StartSettings(ball_goal_distance=(0.4, 0.9), car_behind_ball=(0.3, 0.5))
    settings = settings_from_options(time_limit=4.0, render_camera=False, start=start)
    env = make(
        build(task, settings),
        time_limit=settings.time_limit,
        random_state=5,
        strip_singleton_obs_buffer_dim=True,
        recompile_mjcf_every_episode=False,
    )
    space = states.shoot_avoid_space()
    timestep = env.reset()
    projector = Projector(env, lines=False)
    rows = []
    for action in _actions(3):
        timestep = env.step(action)
        if timestep.first():
            space.reset()
        data, t = env.physics.data, env.task
        rows.append(
            (
                data.qpos.tobytes(),
                data.qvel.tobytes(),
                timestep.step_type,
                timestep.reward,
                timestep.discount,
                {k: (v.dtype, v.shape, v.tobytes()) for k, v in timestep.observation.items()},
                (t.collision_began, t.keeper_chasing, t.keeper_sees_car),
                space.encode(projector.percept(env.physics)),
            )
        )
    return env, rows


@pytest.mark.skipif(not native.AVAILABLE, reason="the mujoco package's library is not found")
@pytest.mark.parametrize("task", sorted(TASKS))
def test_native_step_is_the_python_loop_and_composers_step(task):
    native_env, fast = _trajectory(task, SoccerEnvironment)
    python_env, loop = _trajectory(task, lambda *a, **k: SoccerEnvironment(*a, native=False, **k))
    _, plain = _trajectory(task, composer.Environment)
    assert native_env._native and not python_env._native
    # The runs hold what the comparison is about: episode ends, and contacts where there is
    # a keeper, goals or balls out where there is a ball.
    assert sum(row[2] == 2 for row in plain) >= 3
    with_ball, with_keeper = TASKS[task]
    if with_keeper:
        assert any(row[6][0] for row in plain) and any(row[6][1] for row in plain)
    if with_ball:
        assert any(row[2] == 2 and row[4] == 0.0 for row in plain)  # a terminal: goal or out
    for step, (a, b, c) in enumerate(zip(fast, loop, plain, strict=True)):
        assert a == b == c, f"step {step}"


def test_native_step_reports_invalid_physics_as_composer_does():
    messages = []
    for make in (SoccerEnvironment, composer.Environment):
        env = make(
            build("avoid", settings_from_options(render_camera=False)),
            random_state=0,
            strip_singleton_obs_buffer_dim=True,
            recompile_mjcf_every_episode=False,
        )
        env.reset()
        env.physics.data.qvel[:] = np.inf  # MuJoCo warns, and resets the data
        with pytest.raises(control.PhysicsError) as error:
            env.step(STOP)
        messages.append(str(error.value))
    assert messages[0] == messages[1]
    assert messages[0].startswith("Physics state is invalid. Warning(s) raised: mjWARN_")


@pytest.mark.skipif(not native.AVAILABLE, reason="the mujoco package's library is not found")
def test_native_goal_and_out_checks_are_the_tasks_on_a_grid_of_ball_positions():
    env = modsoccer.load("shoot", seed=0, render_camera=False)
    env.reset()
    task, physics = env.task, env.physics
    data = physics.data.ptr
    model = physics.model.ptr
    full = mujoco.mjtState.mjSTATE_INTEGRATION  # with the solver's warm start
    start = np.empty(mujoco.mj_stateSize(model, full))
    mujoco.mj_getState(model, data, start, full)
    placed = np.empty_like(start)
    seen = set()
    for x in np.linspace(-2.1, 2.1, 29):
        for y in np.linspace(-1.5, 1.5, 21):
            mujoco.mj_setState(model, data, start, full)
            task._ball.set_pose(physics, position=[x, y, task._ball_radius])
            mujoco.mj_forward(model, data)
            mujoco.mj_getState(model, data, placed, full)
            flags = []
            for fast in (True, False):
                mujoco.mj_setState(model, data, placed, full)
                mujoco.mj_forward(model, data)
                task._ball_out = False
                if fast:
                    task.native_step(STOP, np.random.RandomState(0), 1)
                else:
                    task.before_step(physics, STOP, np.random.RandomState(0))
                    mujoco.mj_step2(model, data)
                    mujoco.mj_step1(model, data)
                    task.after_substep(physics, None)
                flags.append((task._scored, task._ball_out, data.qpos.tobytes()))
            assert flags[0] == flags[1], (x, y)
            seen.add(flags[0][:2])
    assert seen == {(False, False), (True, False), (False, True)}
