import dataclasses

import numpy as np
import pytest

from modsoccer.errors import UsageError
from modsoccer.hidden import (
    AliasedCorridor,
    CorridorLearning,
    DetectionSettings,
    detect_hidden,
    greedy_walk,
    learn_corridor,
)

LEARNING = CorridorLearning(episodes=3000, detect_every=3000, settle=1500)


def corridor(seed, slip=0.2):
    return AliasedCorridor(np.random.default_rng([seed, 1]), slip=slip)


def test_the_two_aliased_cells_show_one_state_and_want_different_ways():
    env = corridor(0, slip=0.0)
    assert [env.state_of(c) for c in range(6)] == [0, 1, 2, 3, 1, 4]
    assert env.n_states == 5 and env.hidden_states == frozenset({1})
    assert env.door(1) != env.door(4)
    assert env.reset() == 0
    # Doors of cells 0..5 are 0, 1, 0, 1, 0, 1; taking 1 everywhere pays at cells 0, 2, 4.
    steps = [env.step(1) for _ in range(6)]
    assert [s for s, _, _ in steps] == [1, 2, 3, 1, 4, 4]
    assert [r for _, r, _ in steps] == [-0.5, 0.0, -0.5, 0.0, -0.5, 1.0]
    assert [d for _, _, d in steps] == [False] * 5 + [True] and env.reached_goal
    assert env.reset(4) == 1 and env.cell == 4


def test_slips_take_the_other_way():
    env = corridor(3, slip=0.5)
    env.reset()
    rewards = [env.step(0)[1] for _ in range(5)]
    # With the same draws (a fresh corridor of the same seed), choosing the other way each
    # time gives the other outcome each time.
    twin = corridor(3, slip=0.5)
    twin.reset()
    flipped = [twin.step(1)[1] for _ in range(5)]
    assert [a + b for a, b in zip(rewards, flipped, strict=True)] == [-0.5] * 5
    assert -0.5 in rewards and 0.0 in rewards


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"length": 2}, "at least 3 cells"),
        ({"aliased": (1, 2)}, "non-adjacent"),
        ({"aliased": (1, 5)}, "same door"),
        ({"slip": 1.0}, "slip"),
        ({"penalty": 0.0}, "penalty"),
    ],
)
def test_bad_corridors_are_refused(kwargs, message):
    with pytest.raises(UsageError, match=message):
        AliasedCorridor(np.random.default_rng(0), **kwargs)


def test_q_learning_with_the_detector_finds_the_aliased_state():
    # Measured over 20 seeds (scripts/hidden_corridor.py): precision and recall 1.0.
    flagged = hidden = 0
    true_positives = 0
    no_split = dataclasses.replace(LEARNING, split=False)
    for seed in range(4):
        env = corridor(seed)
        run = learn_corridor(env, no_split, np.random.default_rng(seed))
        found = {h.state for _, h in run.found}
        flagged += len(found)
        hidden += len(env.hidden_states)
        true_positives += len(found & env.hidden_states)
    assert true_positives / flagged >= 0.9  # precision
    assert true_positives / hidden >= 0.9  # recall


def test_after_the_split_the_greedy_policy_solves_the_corridor():
    plain = corridor(0, slip=0.0)
    for seed in range(2):
        unsplit = learn_corridor(
            corridor(seed),
            dataclasses.replace(LEARNING, episodes=6000, split=False),
            np.random.default_rng(seed),
        )
        reached, penalties = greedy_walk(plain, unsplit.q, unsplit.mapper)
        assert reached and penalties >= 1  # no policy of the state alone avoids both
        run = learn_corridor(
            corridor(seed),
            dataclasses.replace(LEARNING, episodes=6000),
            np.random.default_rng(seed),
        )
        assert [h.state for _, h in run.found] == [1]
        assert greedy_walk(plain, run.q, run.mapper) == (True, 0)
        # The split rows tell the two places apart by the state before them.
        names = {run.mapper.describe(r) for r in run.mapper.live_states()}
        assert {"1 <- a0 <- 0", "1 <- a1 <- 3"} <= names


def test_fitting_the_values_flags_every_state_of_the_corridor():
    env = corridor(0)
    run = learn_corridor(env, dataclasses.replace(LEARNING, split=False), np.random.default_rng(0))
    ((_, since),) = run.windows
    values = DetectionSettings(prepare="values")
    assert len(detect_hidden(run.q, values, since=since)) == env.n_states
