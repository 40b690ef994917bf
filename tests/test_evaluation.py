"""Evaluation metrics and steps(i, s) on a hand-made chain whose answers are known."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from modsoccer.evaluation import (
    EpisodeResult,
    episode_end,
    run_episode,
    steps_to_goal,
    summarise,
)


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
    from modsoccer.macro import _keeper_bearing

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
