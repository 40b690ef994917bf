"""Evaluation metrics and steps(i, s) on a hand-made chain whose answers are known."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from modsoccer.behaviours.evaluation import (
    EpisodeResult,
    episode_end,
    run_episode,
    steps_to_goal,
    summarise,
)
from modsoccer.control.episodes import macro_episode, scripted_episode


class Chain:
    """States 0 -> 1 -> 2 -> goal, each action taking 2, 3 and 4 primitives."""

    K = (2, 3, 4)

    def reset(self) -> int:
        self.s = 0
        return 0

    def step(self, action: int):
        k = self.K[self.s]
        self.s += 1
        done = self.s == 3
        return SimpleNamespace(
            state=min(self.s, 2),
            k=k,
            scored=done,
            collisions=0,
            first_collision=None,
            collision_bearings=(),
            contact_primitives=1 if self.s == 2 else 0,
            reward=float(done),
            last=done,
            discount=0.0 if done else 1.0,
        )


class Logged(Chain):
    """:class:`Chain` that logs every call into it."""

    def __init__(self, log: list) -> None:
        self.log = log

    def reset(self) -> int:
        self.log.append("reset")
        return super().reset()

    def step(self, action: int):
        self.log.append(("step", action))
        return super().step(action)


def test_macro_episode_decides_notes_and_steps_in_that_order_until_the_last_step():
    log: list = []

    class Remembering:
        def begin_episode(self):
            log.append("begin")

        def __call__(self, s):
            log.append(("act", s))
            return 10 + s

    decisions = list(
        macro_episode(Logged(log), Remembering(), lambda s, a: log.append(("before", s, a)))
    )
    assert [(d.state, d.action, d.step.k) for d in decisions] == [
        (0, 10, 2),
        (1, 11, 3),
        (2, 12, 4),
    ]
    assert decisions[-1].step.last and not any(d.step.last for d in decisions[:-1])
    assert log[:5] == ["reset", "begin", ("act", 0), ("before", 0, 10), ("step", 10)]
    assert log[-3:] == [("act", 2), ("before", 2, 12), ("step", 12)]
    log.clear()
    chain = Logged(log)
    start = chain.reset()
    list(macro_episode(chain, lambda s: 0, state=start))
    assert log.count("reset") == 1  # the caller's own reset: none more


def test_scripted_episode_yields_the_reset_then_each_primitive():
    class Env:
        def __init__(self):
            self.calls = []

        def reset(self):
            self.calls.append("reset")
            self.t = 0
            return SimpleNamespace(observation=0, last=lambda: False)

        def step(self, action):
            self.calls.append(("step", action))
            self.t += 1
            return SimpleNamespace(observation=self.t, last=lambda t=self.t: t == 3)

    env = Env()
    seen = []
    timesteps = list(scripted_episode(env, lambda obs: obs + 5, lambda ts, a: seen.append(a)))
    assert [ts.observation for ts in timesteps] == [0, 1, 2, 3]
    assert env.calls == ["reset", ("step", 5), ("step", 6), ("step", 7)] and seen == [5, 6, 7]
    first = env.reset()
    assert len(list(scripted_episode(env, lambda obs: 0, first=first))) == 4
    assert env.calls.count("reset") == 2


def test_steps_to_goal_are_the_primitives_left_from_each_state():
    steps = steps_to_goal(Chain(), lambda s: 0, episodes=3, n_states=4)
    assert steps[:3].tolist() == [9.0, 7.0, 4.0]  # 2+3+4, 3+4, 4
    assert np.isnan(steps[3])  # never visited


def test_run_episode_counts_primitives_and_goal():
    result = run_episode(Chain(), lambda s: 0)
    assert result == EpisodeResult(
        primitives=9,
        scored=True,
        first_collision=None,
        collisions=0,
        ret=1.0,
        contact_primitives=1,
        ended="goal",
    )


def test_steps_to_collision_is_primitives_per_collision_over_all_episodes():
    results = [EpisodeResult(100, False, 10, 2, -0.6), EpisodeResult(50, True, None, 0, 1.0)]
    m = summarise(results, keeper=True)
    assert m["mean_steps_to_collision"] == pytest.approx(150 / 2)
    assert m["mean_steps_to_first_collision"] == pytest.approx((10 + 50) / 2)  # censored at 50
    assert m["no_collision_pct"] == 50.0 and m["success_pct"] == 50.0
    assert m["mean_steps_to_shoot"] == 50.0


def test_episodes_are_split_by_how_they_ended_and_contact_is_a_share_of_all_primitives():
    results = [
        EpisodeResult(100, False, 10, 2, -0.6, contact_primitives=30, ended="time_limit"),
        EpisodeResult(50, True, None, 0, 1.0, ended="goal"),
        EpisodeResult(50, False, None, 0, 0.0, contact_primitives=10, ended="ball_out"),
        EpisodeResult(50, False, None, 0, 0.0, ended="ball_out"),
    ]
    m = summarise(results)
    assert (m["success_pct"], m["ball_out_pct"], m["time_limit_pct"]) == (25.0, 50.0, 25.0)
    assert m["contact_pct"] == pytest.approx(100 * 40 / 250)
    assert episode_end(SimpleNamespace(scored=True, discount=0.0)) == "goal"
    assert episode_end(SimpleNamespace(scored=False, discount=0.0)) == "ball_out"
    assert episode_end(SimpleNamespace(scored=False, discount=1.0)) == "time_limit"


def test_no_collision_figures_without_a_keeper():
    m = summarise([EpisodeResult(30, True, None, 0, 1.0)], keeper=False)
    assert "mean_steps_to_collision" not in m and m["success_pct"] == 100.0


def test_collisions_are_split_by_whether_the_camera_could_see_the_keeper():
    from modsoccer.control.macro import _keeper_bearing

    car = np.array([0.0, 0.0, np.pi / 2])  # at the origin, facing +y
    ahead = {"car_pose": car, "keeper_pose": np.array([0.1, 1.0, 0.0])}
    behind = {"car_pose": car, "keeper_pose": np.array([0.0, -0.5, 0.0])}
    beside = {"car_pose": car, "keeper_pose": np.array([-0.5, 0.2, 0.0])}
    assert abs(_keeper_bearing(ahead)) < np.radians(10)
    assert abs(abs(_keeper_bearing(behind)) - np.pi) < 1e-9
    # World direction atan2(0.2, -0.5) = 158 degrees, less the heading of 90: 68 to the left.
    assert _keeper_bearing(beside) == pytest.approx(np.arctan2(0.2, -0.5) - np.pi / 2)
    results = [EpisodeResult(100, False, 5, 3, -0.9, 2), EpisodeResult(50, True, None, 0, 1.0, 0)]
    summary = summarise(results)
    assert summary["collisions"] == 3 and summary["collisions_unseen_pct"] == pytest.approx(200 / 3)
    assert summarise([EpisodeResult(10, True, None, 0, 1.0)])["collisions_unseen_pct"] is None
