import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from modsoccer.errors import UsageError
from modsoccer.learning.exploration import (
    Boltzmann,
    Constant,
    EpsilonGreedy,
    ExponentialDecay,
    LinearDecay,
    boltzmann,
    boltzmann_probs,
    epsilon_greedy,
    epsilon_greedy_probs,
    greedy_action,
)


def frequencies(draw, n_actions, n):
    return np.bincount([draw() for _ in range(n)], minlength=n_actions) / n


def test_constant():
    assert Constant(0.2)(0) == 0.2
    assert Constant(0.2)(10**9) == 0.2


def test_linear_decay_values():
    # 1.0 -> 0.1 over 100 steps: step 50 is halfway, 1.0 - 0.5 * 0.9 = 0.55.
    schedule = LinearDecay(start=1.0, end=0.1, steps=100)
    assert schedule(0) == 1.0
    assert schedule(50) == pytest.approx(0.55)
    assert schedule(75) == pytest.approx(0.325)
    assert schedule(100) == pytest.approx(0.1)
    assert schedule(10_000) == pytest.approx(0.1)
    assert schedule(-5) == 1.0


def test_exponential_decay_values():
    # 1.0 * 0.5**step, floored at 0.1: 1, 0.5, 0.25, 0.125, then 0.0625 -> 0.1.
    schedule = ExponentialDecay(start=1.0, rate=0.5, end=0.1)
    assert [schedule(t) for t in range(5)] == [1.0, 0.5, 0.25, 0.125, 0.1]
    # 0.9 ** 10 = 0.3486784401.
    assert ExponentialDecay(1.0, 0.9)(10) == pytest.approx(0.3486784401)


def test_schedules_are_frozen_and_checked():
    with pytest.raises(dataclasses.FrozenInstanceError):
        LinearDecay(1.0, 0.0, 10).steps = 5
    with pytest.raises(UsageError):
        LinearDecay(1.0, 0.0, 0)
    for rate in (0.0, 1.5):
        with pytest.raises(UsageError):
            ExponentialDecay(1.0, rate)


def test_greedy_action():
    assert greedy_action(np.array([0.0, 2.0, 1.0])) == 1
    assert greedy_action([3.0, 3.0, 1.0]) == 0
    rng = np.random.default_rng(3)
    assert set(greedy_action([3.0, 3.0, 1.0], rng) for _ in range(200)) == {0, 1}


def test_epsilon_greedy_probs_by_hand():
    # epsilon 0.2, 4 actions, greedy action 1: 0.2 / 4 = 0.05 each, plus 0.8 on action 1.
    np.testing.assert_allclose(
        epsilon_greedy_probs([0.0, 1.0, 0.0, 0.0], 0.2), [0.05, 0.85, 0.05, 0.05]
    )
    # Two tied greedy actions share the 0.8: 0.05 + 0.4 = 0.45.
    np.testing.assert_allclose(
        epsilon_greedy_probs([1.0, 1.0, 0.0, 0.0], 0.2), [0.45, 0.45, 0.05, 0.05]
    )


def test_epsilon_greedy_explores_at_the_right_rate():
    q = np.array([0.0, 1.0, 0.0, 0.0])
    rng = np.random.default_rng(0)
    n = 40_000
    freq = frequencies(lambda: epsilon_greedy(q, 0.2, rng), 4, n)
    # 4 standard deviations of a frequency near 0.85 over 40000 draws: 4 * 0.0018 = 0.007.
    np.testing.assert_allclose(freq, [0.05, 0.85, 0.05, 0.05], atol=0.008)
    assert all(epsilon_greedy(q, 0.0, rng) == 1 for _ in range(500))
    np.testing.assert_allclose(
        frequencies(lambda: epsilon_greedy(q, 1.0, rng), 4, n), 0.25, atol=0.01
    )
    with pytest.raises(UsageError):
        epsilon_greedy(q, 1.5, rng)


def test_epsilon_greedy_draw_order():
    # Not exploring and no tie: exactly one rng.random(), so resumed runs stay in step.
    q = np.array([0.0, 1.0])
    rng, reference = np.random.default_rng(5), np.random.default_rng(5)
    epsilon_greedy(q, 0.0, rng)
    reference.random()
    assert rng.bit_generator.state == reference.bit_generator.state


def test_boltzmann_probs_by_hand():
    # Q = (0, ln 2, ln 3), T = 1: weights 1, 2, 3 -> 1/6, 1/3, 1/2.
    q = np.log([1.0, 2.0, 3.0])
    np.testing.assert_allclose(boltzmann_probs(q, 1.0), [1 / 6, 1 / 3, 1 / 2])
    # Q = (1, 0), T = 1: e / (e + 1) = 0.7310585786.
    assert boltzmann_probs([1.0, 0.0], 1.0)[0] == pytest.approx(0.7310585786)
    # T = 0.5 doubles the values: Q = (ln 2, 0) -> weights 4, 1 -> 0.8, 0.2.
    np.testing.assert_allclose(boltzmann_probs([math.log(2), 0.0], 0.5), [0.8, 0.2])
    # Large values and tiny temperatures do not overflow.
    np.testing.assert_allclose(
        boltzmann_probs([1000.0, 1001.0], 1.0), boltzmann_probs([0.0, 1.0], 1.0)
    )
    np.testing.assert_allclose(boltzmann_probs([0.0, 1.0], 1e-6), [0.0, 1.0])
    with pytest.raises(UsageError):
        boltzmann_probs([0.0, 1.0], 0.0)


def test_boltzmann_empirical_frequency():
    q = np.log([1.0, 2.0, 3.0])
    rng = np.random.default_rng(1)
    n = 60_000
    freq = frequencies(lambda: boltzmann(q, 1.0, rng), 3, n)
    # 4 standard deviations at p = 1/2 over 60000 draws: 4 * 0.002 = 0.008.
    np.testing.assert_allclose(freq, [1 / 6, 1 / 3, 1 / 2], atol=0.008)


@given(
    q=hnp.arrays(np.float64, st.integers(1, 8), elements=st.floats(-50, 50)),
    temperature=st.floats(0.01, 100),
)
def test_boltzmann_probs_are_a_distribution_ordered_like_q(q, temperature):
    p = boltzmann_probs(q, temperature)
    assert p.sum() == pytest.approx(1.0)
    assert (p >= 0).all()
    order = np.argsort(q, kind="stable")
    assert (np.diff(p[order]) >= -1e-15).all()


def test_policy_objects_follow_their_schedules():
    q = np.array([0.0, 1.0, 0.0, 0.0])
    explorer = EpsilonGreedy(LinearDecay(1.0, 0.0, 10))
    np.testing.assert_allclose(explorer.probs(q, 0), 0.25)
    np.testing.assert_allclose(explorer.probs(q, 10), [0.0, 1.0, 0.0, 0.0])
    softmax = Boltzmann(Constant(1.0))
    np.testing.assert_allclose(softmax.probs(q, 3), boltzmann_probs(q, 1.0))
    for policy in (explorer, softmax):
        a = [policy.select(q, t, np.random.default_rng(9)) for t in range(5)]
        b = [policy.select(q, t, np.random.default_rng(9)) for t in range(5)]
        assert a == b
