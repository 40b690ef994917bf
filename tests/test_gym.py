"""The Gymnasium environments: Gymnasium's own checker, seeding against ``modsoccer.load``,
termination against truncation, the macro-action variant against ``MacroEnv``, bad input."""

from __future__ import annotations

import importlib
import sys
import warnings

import numpy as np
import pytest

import modsoccer
from modsoccer.control.macro import MacroEnv
from modsoccer.errors import UsageError
from modsoccer.perception.switch import open_env
from modsoccer.states import ShootingSpace
from tests.conftest import CENTRE_START

try:
    import gymnasium
    from gymnasium.utils.env_checker import check_env

    import modsoccer.gym as msgym
except ModuleNotFoundError as error:
    if error.name != "gymnasium":
        raise
    gymnasium = None

needs_gym = pytest.mark.skipif(
    gymnasium is None, reason="Gymnasium is not installed: pip install -e '.[gym]' (make setup)"
)

FORWARD, FORWARD_LEFT, STOP = (
    modsoccer.ACTIONS.index(a) for a in ("forward", "forward_left", "stop")
)
# Drives the car about (turns, straight runs, reversing): the episode's frames keep changing.
ACTIONS = [FORWARD, FORWARD_LEFT, FORWARD_LEFT, 3, 5, FORWARD, 2, STOP, FORWARD, 4] * 2


def check_without_warnings(env) -> list[str]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    return [f"{w.category.__name__}: {w.message}" for w in caught]


@needs_gym
@pytest.mark.parametrize("observation", ["image", "state"])
@pytest.mark.parametrize("env_id", sorted(msgym.ENV_IDS) if gymnasium else [])
def test_every_variant_passes_gymnasiums_checker_without_warnings(env_id, observation):
    # The state variants perceive by projection here; camera perception differs only in the
    # function that makes the percept (the seeding test below runs one).
    perception = "camera" if observation == "image" else "projected"
    env = gymnasium.make(
        env_id, render_mode="rgb_array", observation=observation, perception=perception
    )
    assert check_without_warnings(env) == []
    env.close()


def rollout(step, reset_obs, actions):
    """Observations, rewards and privileged poses of an episode, until it ends."""
    frames, rewards, poses = [reset_obs], [], []
    for action in actions:
        obs, reward, done, pose = step(action)
        frames.append(obs)
        rewards.append(reward)
        poses.append(pose)
        if done:
            break
    return frames, rewards, poses


def gym_rollout(env, actions, seed=None):
    obs, _ = env.reset(seed=seed)

    def step(action):
        obs, reward, terminated, truncated, info = env.step(action)
        return obs, reward, terminated or truncated, info["car_pose"]

    return rollout(step, obs, actions)


def dm_rollout(env, actions):
    ts = env.reset()

    def step(action):
        ts = env.step(action)
        return ts.observation["camera"], ts.reward, ts.last(), ts.observation["car_pose"]

    return rollout(step, ts.observation["camera"], actions)


def assert_same(a, b):
    for xs, ys in zip(a, b, strict=True):
        assert len(xs) == len(ys)
        for x, y in zip(xs, ys, strict=True):
            assert np.array_equal(x, y)  # bit for bit, not approximately


@needs_gym
def test_reset_with_a_seed_is_the_episode_of_load_with_that_seed():
    env = gymnasium.make("modsoccer/ShootAvoid-v0")
    gym_rollout(env, ACTIONS[:5], seed=99)  # another episode first: nothing may carry over
    first = gym_rollout(env, ACTIONS, seed=7)
    second = gym_rollout(env, ACTIONS)  # an unseeded reset continues the seeded stream
    env.close()
    reference = modsoccer.load("shoot_avoid", seed=7)
    assert_same(first, dm_rollout(reference, ACTIONS))
    assert_same(second, dm_rollout(reference, ACTIONS))
    reference.close()
    # The frames do change: the comparison above compares episodes, not one still image.
    assert not np.array_equal(first[0][0], first[0][-1])


@needs_gym
def test_the_same_seed_gives_the_same_observations_bit_for_bit():
    a = gymnasium.make("modsoccer/Shoot-v0", observation="state")
    b = gymnasium.make("modsoccer/Shoot-v0", observation="state")
    run_a, run_b = gym_rollout(a, ACTIONS, seed=3), gym_rollout(b, ACTIONS, seed=3)
    assert_same(run_a, run_b)
    assert_same(gym_rollout(a, ACTIONS, seed=3), run_a)  # and again on a used environment
    other = gym_rollout(b, ACTIONS, seed=4)[2]  # another seed, another episode
    assert not np.array_equal(other[0], run_b[2][0])
    a.close()
    b.close()


@needs_gym
def test_state_observation_is_the_module_state_of_what_the_camera_sees():
    env = gymnasium.make("modsoccer/Shoot-v0", observation="state")
    states, _, _ = gym_rollout(env, ACTIONS, seed=5)
    env.close()
    reference = modsoccer.load("shoot", seed=5)
    space = ShootingSpace()
    frames, _, _ = dm_rollout(reference, ACTIONS)
    reference.close()
    expected = [space.encode(modsoccer.perception.vision.extract(frame)) for frame in frames]
    assert states == expected
    assert len(set(states)) > 1


@needs_gym
def test_time_limit_truncates_and_a_goal_terminates():
    env = gymnasium.make("modsoccer/Shoot-v0", time_limit=0.5)
    env.reset(seed=0)
    ends = [env.step(STOP)[2:4] for _ in range(5)]
    assert ends == [(False, False)] * 4 + [(False, True)]  # 5 steps of 0.1 s: truncated
    with pytest.raises(UsageError, match="ended"):
        env.step(STOP)
    env.close()

    # The ball on the goal axis ahead of the car: driving straight scores.
    env = gymnasium.make("modsoccer/Shoot-v0", start=CENTRE_START)
    env.reset(seed=0)
    for _ in range(100):
        _, reward, terminated, truncated, info = env.step(FORWARD)
        if terminated or truncated:
            break
    assert (terminated, truncated, reward, info["scored"]) == (True, False, 1.0, True)
    assert set(info) == {"car_pose", "ball_pos", "scored", "collided", "collisions"}
    env.close()


@needs_gym
def test_macro_variant_steps_as_macro_env_does():
    kwargs = {"observation": "state", "perception": "projected", "start": CENTRE_START}
    env = gymnasium.make("modsoccer/ShootMacro-v0", **kwargs)
    state, info = env.reset(seed=2)
    assert info["k"] == 0
    got = [state]
    for action in ACTIONS:
        state, reward, terminated, truncated, info = env.step(action)
        got.append((state, reward, info["k"], info["scored"], terminated, truncated))
        if terminated or truncated:
            break
    env.close()

    dm, perceive = open_env("shoot", 2, "projected", start=CENTRE_START)
    macro = MacroEnv(dm, perceive, ShootingSpace())
    expected = [macro.reset()]
    for action in ACTIONS[: len(got) - 1]:
        step = macro.step(action)
        truncated = step.last and step.discount == 1.0
        expected.append(
            (step.state, step.reward, step.k, step.scored, step.last and not truncated, truncated)
        )
    dm.close()
    assert got == expected
    assert max(k for _, _, k, *_ in got[1:]) > 1  # a step held its primitive for several


@needs_gym
def test_render_gives_the_lit_overview():
    env = gymnasium.make("modsoccer/Avoid-v0", render_mode="rgb_array", render_width=160)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (280, 160, 3) and frame.dtype == np.uint8
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 5  # field, lines, walls, robot
    env.step(FORWARD)
    assert not np.array_equal(env.render(), frame)  # it shows the world as it moves
    env.close()
    env.close()  # closing twice is harmless


@needs_gym
@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"observation": "pixels"}, "unknown observation"),
        ({"perception": "projected"}, "perception='camera'"),
        ({"perception": "lidar", "observation": "state"}, "unknown perception"),
        ({"state_space": "keeper"}, "unknown state_space"),
        ({"render_mode": "human"}, "unknown render_mode"),
        ({"render_camera": False}, "render_camera"),
        ({"time_limt": 3.0}, "unknown task option"),
        ({"render_width": 5000}, "render_width"),
    ],
)
def test_bad_arguments_are_refused_in_one_line(kwargs, message):
    with pytest.raises(UsageError, match=message) as caught:
        msgym.SoccerEnv("shoot", **kwargs)
    assert "\n" not in str(caught.value)


@needs_gym
def test_bad_calls_are_refused_in_one_line():
    env = msgym.SoccerEnv("shoot")
    with pytest.raises(UsageError, match="reset"):
        env.step(STOP)
    with pytest.raises(UsageError, match="render_mode"):
        env.render()
    for seed in (-1, 2**32, 1.5):
        with pytest.raises(UsageError, match="seed"):
            env.reset(seed=seed)
    env.reset(seed=0)
    for action in (7, -1, "forward", True):
        with pytest.raises(UsageError, match="action"):
            env.step(action)
    with pytest.raises(UsageError, match="option"):
        env.reset(options={"start": CENTRE_START})
    env.close()
    with pytest.raises(UsageError, match="closed"):
        env.reset()


def test_import_without_gymnasium_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "gymnasium", None)  # None: "import gymnasium" fails
    monkeypatch.delitem(sys.modules, "modsoccer.gym", raising=False)
    with pytest.raises(ModuleNotFoundError, match=r"pip install 'modsoccer\[gym\]'") as caught:
        importlib.import_module("modsoccer.gym")
    assert "\n" not in str(caught.value)
