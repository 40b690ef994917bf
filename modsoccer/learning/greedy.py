"""The greedy policy of a table of action values, and the set-aside memory it shares with the
learner's behaviour policy.

A macro-action that ends in the state it started in (its primitive hit the cap or the stall
check: the car pushes against a wall, is pinned by the keeper, or stopped) would end there
again if repeated, deterministically, for ever. So while the state stays the same, the actions
that left it unchanged are set aside (:class:`UnchangedActions`); a new state forgets them,
and so does trying every action. Learners and their evaluation use the same memory, so that
training follows the policy that is evaluated.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from modsoccer.learning.exploration import greedy_action


class UnchangedActions:
    """The actions that have left the current state unchanged, to be set aside.

    Args:
        n_actions: Number of actions.
    """

    def __init__(self, n_actions: int) -> None:
        self.n_actions = n_actions
        self.tried: list[int] = []

    def observe(self, state: int, action: int, next_state: int) -> None:
        """Record that ``action`` in ``state`` led to ``next_state``."""
        if next_state != state:
            self.tried = []
            return
        self.tried.append(action)
        if len(self.tried) >= self.n_actions:
            self.tried = []

    def mask(self, row: np.ndarray) -> np.ndarray:
        """``row`` (the state's action values) with the set-aside actions at ``-inf``."""
        if not self.tried:
            return row
        row = row.copy()
        row[self.tried] = -np.inf
        return row


class GreedyPolicy:
    """The greedy policy of a table of action values that does not repeat an action that
    changed nothing (see :class:`UnchangedActions`). Ties are broken by a seeded generator.

    Args:
        values: Action values, ``(n_states, n_actions)``: an array, or anything with a
            ``values`` array (a :class:`~modsoccer.learning.qtable.QTable`). Read at every
            call, so a table that learns is followed as it changes.
        seed: Seeds the tie-breaking.
    """

    def __init__(self, values: ArrayLike, seed: int = 0) -> None:
        self.table = values
        self.rng = np.random.default_rng(seed)
        self._state: int | None = None
        self._action: int | None = None
        self._unchanged = UnchangedActions(self._values().shape[1])
        self.visits: dict[int, int] = {}  # decisions made in each state (the policy's occupancy)

    def _values(self) -> np.ndarray:
        values = getattr(self.table, "values", self.table)
        return values if isinstance(values, np.ndarray) else np.asarray(values)

    def reset(self) -> None:
        """Forget the last decision (call at an episode start)."""
        self._state = self._action = None
        self._unchanged.tried = []

    def __call__(self, s: int) -> int:
        """The action for state ``s``."""
        if self._state is not None:
            self._unchanged.observe(self._state, self._action, s)
        action = greedy_action(self._unchanged.mask(self._values()[s]), self.rng)
        self._state, self._action = s, action
        self.visits[s] = self.visits.get(s, 0) + 1
        return action


def greedy_policy(values: ArrayLike, seed: int = 0) -> GreedyPolicy:
    """The greedy policy of ``values`` (see :class:`GreedyPolicy`)."""
    return GreedyPolicy(values, seed)
