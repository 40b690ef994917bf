import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from modsoccer.errors import UsageError
from modsoccer.learning.td import DISCOUNT_MODES, batch_q_learning, discount_for, q_learning

finite = st.floats(-10, 10, allow_nan=False)


def test_q_learning_by_hand():
    # Q(s, a) = 0.5, r = 1, gamma = 0.9, max_a' Q(s', a') = 0.2:
    # td = 1 + 0.9 * 0.2 - 0.5 = 1 + 0.18 - 0.5 = 0.68.
    q_tm1 = np.array([0.0, 0.5, -1.0])
    q_t = np.array([0.1, 0.2, -0.3])
    td = q_learning(q_tm1, 1, 1.0, 0.9, q_t)
    assert td == pytest.approx(0.68)
    # With alpha = 0.1 the new value is 0.5 + 0.1 * 0.68 = 0.568 (eq. 1: 0.9 * 0.5 + 0.1 * 1.18).
    assert q_tm1[1] + 0.1 * td == pytest.approx(0.568)
    assert 0.9 * 0.5 + 0.1 * (1.0 + 0.9 * 0.2) == pytest.approx(0.568)


def test_q_learning_terminal_ignores_next_values():
    # Discount 0 at the end of an episode: td = r - Q(s, a) = -0.3 - 0.25 = -0.55.
    td = q_learning(np.array([0.25, 0.0]), 0, -0.3, 0.0, np.array([100.0, 7.0]))
    assert td == pytest.approx(-0.55)


def test_q_learning_uses_the_max_not_the_action_taken():
    # Off-policy: the target uses max Q(s', .) = 2, whatever is done next.
    # td = 0 + 0.5 * 2 - 0 = 1.
    assert q_learning(np.zeros(3), 2, 0.0, 0.5, np.array([-5.0, 2.0, 1.0])) == pytest.approx(1.0)


@given(
    q=hnp.arrays(np.float64, (6, 4), elements=finite),
    a=hnp.arrays(np.int64, 6, elements=st.integers(0, 3)),
    r=hnp.arrays(np.float64, 6, elements=finite),
    d=hnp.arrays(np.float64, 6, elements=st.floats(0, 1)),
    q_next=hnp.arrays(np.float64, (6, 4), elements=finite),
)
def test_batch_matches_single(q, a, r, d, q_next):
    batch = batch_q_learning(q, a, r, d, q_next)
    single = [q_learning(q[i], a[i], r[i], d[i], q_next[i]) for i in range(6)]
    assert batch.shape == (6,)
    np.testing.assert_allclose(batch, single, rtol=0, atol=1e-12)


def test_discount_per_action_ignores_length():
    assert discount_for(1, 0.9) == 0.9
    assert discount_for(7, 0.9, "per_action") == 0.9


def test_discount_per_primitive_is_gamma_to_the_k():
    # 3 primitives at gamma 0.9: 0.9 ** 3 = 0.729.
    assert discount_for(3, 0.9, "per_primitive") == pytest.approx(0.729)
    assert discount_for(1, 0.9, "per_primitive") == pytest.approx(0.9)


@pytest.mark.parametrize("mode", DISCOUNT_MODES)
def test_discount_terminal_is_zero(mode):
    assert discount_for(4, 0.9, mode, terminal=True) == 0.0


def test_discount_vectorised():
    k = np.array([1, 2, 3])
    done = np.array([False, False, True])
    np.testing.assert_allclose(discount_for(k, 0.5, "per_primitive", done), [0.5, 0.25, 0.0])
    np.testing.assert_allclose(discount_for(k, 0.5, "per_action", done), [0.5, 0.5, 0.0])


@pytest.mark.parametrize(
    ("k", "gamma", "mode"),
    [(0, 0.9, "per_action"), (2, 1.1, "per_action"), (2, -0.1, "per_primitive"), (2, 0.9, "x")],
)
def test_discount_refuses_bad_input(k, gamma, mode):
    with pytest.raises(UsageError):
        discount_for(k, gamma, mode)


def test_macro_action_update_by_hand():
    # A macro-action of k = 2 primitives, gamma = 0.9, per primitive: discount 0.81.
    # Q = 0, r = 0, max next = 1: td = 0.81; alpha 0.5 -> Q = 0.405.
    q = np.zeros(2)
    td = q_learning(q, 0, 0.0, discount_for(2, 0.9, "per_primitive"), np.array([1.0, 0.0]))
    assert td == pytest.approx(0.81)
    assert 0.5 * td == pytest.approx(0.405)
