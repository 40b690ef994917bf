"""Which module the summed values follow, worked out by hand on two tiny tables."""

from __future__ import annotations

import numpy as np
import pytest

from modsoccer.experiments.dominance import dominance


def test_the_summed_action_is_credited_to_the_modules_whose_own_choice_it_is():
    shoot = np.array([[1.0, 0.0], [0.0, 0.1]])  # two shooting states
    avoid = np.array([[0.0, 0.5]])  # one avoiding state
    parts = (np.array([0, 1, 1]), np.array([0, 0, 0]))  # composite 2 is never visited
    visits = np.array([1, 3, 0])
    # s0: sums [1, 0.5] -> action 0, the shooter's; s1: sums [0, 0.6] -> action 1, both's.
    figures = dominance((shoot, avoid), parts, visits)
    assert figures["follows_shooter"] == pytest.approx(1.0)
    assert figures["follows_avoider"] == pytest.approx(0.75)
    assert figures["shooter_spread"] == pytest.approx((1.0 + 3 * 0.1) / 4)
    assert figures["avoider_spread"] == pytest.approx(0.5)
    # The avoider's spread doubled: it now wins the first state too.
    louder = dominance((shoot, 2.2 * avoid), parts, visits)
    assert louder["follows_shooter"] == pytest.approx(0.75)
    assert louder["follows_avoider"] == pytest.approx(1.0)
