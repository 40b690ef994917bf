import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from modsoccer.learning.exploration import epsilon_greedy
from modsoccer.learning.qtable import QTable
from modsoccer.learning.td import discount_for, q_learning

GAMMA = 0.9
LEFT, RIGHT = 0, 1
GOAL = 4


def chain_step(s, a):
    """A 5-state chain: 0..3 are live, 4 the goal. Right moves on, left moves back (0 stays)."""
    return s + 1 if a == RIGHT else max(s - 1, 0)


def chain_optimal_q(gamma, right_len=1):
    """Optimal Q of the chain when 'right' lasts right_len primitives, per-primitive discount.

    Reward 1 on reaching the goal, discount 0 there. Going right from s reaches the goal after
    3 - s more rights: V*(s) = Q*(s, right) = gamma**(right_len * (3 - s)).
    Q*(s, left) = gamma * V*(max(s - 1, 0)): one primitive back, then optimal.
    """
    v = np.array([gamma ** (right_len * (3 - s)) for s in range(4)])
    q = np.zeros((5, 2))
    q[:4, RIGHT] = v
    q[:4, LEFT] = gamma * v[[0, 0, 1, 2]]
    return q


def run_chain(table, rng, steps, *, s=0, alpha=0.5, epsilon=0.3, right_len=1, mode="per_action"):
    for _ in range(steps):
        a = epsilon_greedy(table.values[s], epsilon, rng)
        s_next = chain_step(s, a)
        done = s_next == GOAL
        k = right_len if a == RIGHT else 1
        discount = discount_for(k, GAMMA, mode, terminal=done)
        table.update(s, a, 1.0 if done else 0.0, discount, None if done else s_next, alpha)
        s = int(rng.integers(4)) if done else s_next
    return s


def test_update_by_hand():
    # Q(0, 1) = 0.5, r = 1, gamma = 0.9, max Q(1, .) = 0.2:
    # td = 1 + 0.18 - 0.5 = 0.68; alpha 0.1 -> 0.5 + 0.068 = 0.568.
    table = QTable.from_values([[0.0, 0.5], [0.2, -0.4]])
    td = table.update(0, 1, 1.0, 0.9, 1, 0.1)
    assert td == pytest.approx(0.68)
    assert table.values[0, 1] == pytest.approx(0.568)
    assert table.values[1].tolist() == [0.2, -0.4]
    assert table.visits.tolist() == [[0, 1], [0, 0]]
    assert table.updates == 1


def test_terminal_update():
    # Terminal: target = r = 1; Q = 0.5 -> td 0.5, alpha 0.5 -> 0.75, next state ignored.
    table = QTable.from_values([[0.0, 0.5], [9.0, 9.0]])
    assert table.update(0, 1, 1.0, 0.0, None, 0.5) == pytest.approx(0.5)
    assert table.values[0, 1] == pytest.approx(0.75)
    assert table.update(0, 1, 1.0, 0.0, 1, 0.5) == pytest.approx(0.25)


@given(
    values=hnp.arrays(np.float64, (3, 4), elements=st.floats(-5, 5)),
    s=st.integers(0, 2),
    a=st.integers(0, 3),
    s_next=st.integers(0, 2),
    r=st.floats(-1, 1),
    discount=st.floats(0, 1),
    alpha=st.floats(0, 1),
)
def test_update_is_eq1(values, s, a, s_next, r, discount, alpha):
    table = QTable.from_values(values)
    expected_td = q_learning(values[s], a, r, discount, values[s_next])
    td = table.update(s, a, r, discount, s_next, alpha)
    assert td == pytest.approx(expected_td, abs=1e-12)
    assert table.values[s, a] == pytest.approx(values[s, a] + alpha * expected_td, abs=1e-12)


def test_shape_dtype_and_refusals():
    table = QTable(3, 7)
    assert table.values.shape == (3, 7) and table.values.dtype == np.float64
    assert table.visits.dtype == np.int64 and not table.visits.any()
    assert QTable(2, 2, initial=0.25).values.tolist() == [[0.25, 0.25], [0.25, 0.25]]
    with pytest.raises(ValueError):
        QTable(0, 7)
    with pytest.raises(ValueError):
        QTable.from_values(np.zeros(3))


def test_greedy_tie_breaking_is_seeded():
    table = QTable.from_values([[1.0, 3.0, 3.0, 0.0, 3.0], [0.0, 2.0, 0.0, 0.0, 0.0]])
    assert table.greedy(0) == 1  # no generator: lowest tied index
    picks = [table.greedy(0, np.random.default_rng(7)) for _ in range(3)]
    assert len(set(picks)) == 1  # same seed, same pick
    rng = np.random.default_rng(0)
    many = [table.greedy(0, rng) for _ in range(3000)]
    assert set(many) == {1, 2, 4}
    assert all(abs(many.count(i) / 3000 - 1 / 3) < 0.04 for i in (1, 2, 4))
    rng = np.random.default_rng(0)
    before = rng.bit_generator.state
    assert table.greedy(1, rng) == 1
    assert rng.bit_generator.state == before  # no tie, no draw


def test_max_values_and_greedy_actions():
    table = QTable.from_values([[1.0, 3.0, 3.0], [-1.0, -2.0, -0.5]])
    assert table.max_values().tolist() == [3.0, -0.5]
    assert table.greedy_actions().tolist() == [1, 2]


def test_add_states_copies_rows():
    # Splitting hidden state 1 into two (s_prev, a_prev, 1) tuples: both start at old Q(1, .).
    table = QTable.from_values([[0.0, 1.0], [0.3, 0.7], [0.5, 0.5]])
    table.update(1, 0, 1.0, 0.0, None, 1.0)
    old_row = table.values[1].copy()
    new = table.add_states([1, 1])
    assert new.tolist() == [3, 4]
    assert table.n_states == 5
    np.testing.assert_array_equal(table.values[3], old_row)
    np.testing.assert_array_equal(table.values[4], old_row)
    assert not table.visits[3:].any()
    assert table.visits[1, 0] == 1
    # The new rows are copies, and they learn like any other.
    table.update(3, 1, 0.0, 0.9, 0, 0.5)
    assert table.values[1, 1] == old_row[1] and table.values[3, 1] != old_row[1]
    assert table.add_states(2).tolist() == [5]
    with pytest.raises(ValueError):
        table.add_states([6])
    with pytest.raises(ValueError):
        table.add_states([0.5])


def test_history_is_bounded_and_ordered():
    table = QTable(2, 2, history=3)
    assert table.history(0, 0)[0].size == 0
    for _ in range(5):
        table.update(0, 1, 1.0, 0.0, None, 0.5)  # Q: 0.5, 0.75, 0.875, 0.9375, 0.96875
        table.update(1, 0, 0.0, 0.0, None, 0.5)
    when, values = table.history(0, 1)
    assert values.tolist() == [0.875, 0.9375, 0.96875]  # last 3 of 5, oldest first
    assert when.tolist() == [5, 7, 9]  # the update count just after each (odd updates)
    assert table.history(1, 0)[0].tolist() == [6, 8, 10]
    off = QTable(2, 2)
    off.update(0, 1, 1.0, 0.0, None, 0.5)
    assert off.history(0, 1)[1].size == 0


def test_arrays_round_trip():
    table = QTable(4, 2, history=4)
    run_chain(table, np.random.default_rng(1), 50)
    table.add_states([2])
    copy = QTable.from_arrays(table.to_arrays("m"), "m")
    np.testing.assert_array_equal(copy.values, table.values)
    np.testing.assert_array_equal(copy.visits, table.visits)
    assert copy.updates == table.updates and copy.history_length == 4
    for s in range(4):
        for a in range(2):
            for got, want in zip(copy.history(s, a), table.history(s, a), strict=True):
                np.testing.assert_array_equal(got, want)
    # And they go on identically.
    run_chain(table, np.random.default_rng(2), 30)
    run_chain(copy, np.random.default_rng(2), 30)
    np.testing.assert_array_equal(copy.values, table.values)
    np.testing.assert_array_equal(copy.history(1, 1)[1], table.history(1, 1)[1])


def test_chain_converges_to_closed_form():
    table = QTable(5, 2)
    run_chain(table, np.random.default_rng(0), 4000)
    np.testing.assert_allclose(table.values, chain_optimal_q(GAMMA), atol=1e-9)
    assert table.visits[:4].all() and not table.visits[GOAL].any()


def test_chain_with_macro_actions_converges_to_gamma_to_the_k():
    # 'right' lasts 2 primitives and is discounted gamma**2: Q*(s, right) = gamma**(2 (3 - s)).
    table = QTable(5, 2)
    run_chain(table, np.random.default_rng(0), 4000, right_len=2, mode="per_primitive")
    np.testing.assert_allclose(table.values, chain_optimal_q(GAMMA, right_len=2), atol=1e-9)


def test_same_seed_same_table():
    a, b, c = QTable(5, 2), QTable(5, 2), QTable(5, 2)
    run_chain(a, np.random.default_rng(42), 300, alpha=0.1)
    run_chain(b, np.random.default_rng(42), 300, alpha=0.1)
    run_chain(c, np.random.default_rng(43), 300, alpha=0.1)
    np.testing.assert_array_equal(a.values, b.values)
    np.testing.assert_array_equal(a.visits, b.visits)
    assert not np.array_equal(a.values, c.values)
