"""A tabular action-value function: the Q table of one module, with visit counts.

The table can grow: the paper's hidden-state detection (section 4) replaces a state ``s`` by
tuples ``(s_prev, a_prev, s)``, each a new state initialised to the old ``Q(s, .)``;
:meth:`QTable.add_states` appends such rows. Which index stands for which tuple is the state
space's business, not the table's.

On request the table also keeps, for every ``(s, a)`` it updates, the most recent values of
``Q(s, a)`` after each update, with the update count at which each was written: the time series
to which the hidden-state detector fits ARMA models.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from modsoccer.learning.exploration import greedy_action


class QTable:
    """Action values ``Q(s, a)`` of shape ``(n_states, n_actions)``, float64.

    Attributes:
        updates: How many updates were made, over all pairs; the clock of the recorded series.

    """

    def __init__(
        self, n_states: int, n_actions: int, *, initial: float = 0.0, history: int = 0
    ) -> None:
        """Make a table with every value set to ``initial`` (0, as in the paper's Fig. 1).

        Args:
            n_states: The number of discrete states, at least 1.
            n_actions: The number of actions, at least 1.
            initial: The initial value of every ``Q(s, a)``.
            history: Keep the last ``history`` values of each ``Q(s, a)`` that is updated (0:
                keep none). Memory is ``16 * history`` bytes per pair updated at least once.

        """
        if n_states < 1 or n_actions < 1:
            raise ValueError(
                f"a Q table needs at least 1 state and 1 action, got {n_states} x {n_actions}"
            )
        if history < 0:
            raise ValueError(f"history must be 0 (off) or a positive length, got {history}")
        self._q = np.full((n_states, n_actions), float(initial), dtype=np.float64)
        self._visits = np.zeros((n_states, n_actions), dtype=np.int64)
        self.updates = 0
        self._capacity = int(history)
        # Flat pair index s * n_actions + a -> [values ring, update-count ring, records made].
        self._history: dict[int, list] = {}

    @classmethod
    def from_values(
        cls, values: ArrayLike, *, visits: ArrayLike | None = None, history: int = 0
    ) -> QTable:
        """A table holding a copy of ``values`` (for example summed module values, eq. 4).

        Args:
            values: The initial action values, shape ``(n_states, n_actions)``.
            visits: Visit counts to start from (zeros if ``None``), the same shape.
            history: As in :class:`QTable`.

        Returns:
            The new table; ``updates`` starts at 0.

        """
        values = np.asarray(values, dtype=np.float64)
        if values.ndim != 2:
            raise ValueError(f"Q values must be 2-D (states x actions), got shape {values.shape}")
        table = cls(*values.shape, history=history)
        table._q[...] = values
        if visits is not None:
            visits = np.asarray(visits)
            if visits.shape != values.shape:
                raise ValueError(
                    f"visit counts of shape {visits.shape} do not match values {values.shape}"
                )
            table._visits[...] = visits
        return table

    @property
    def values(self) -> np.ndarray:
        """The table itself, ``(n_states, n_actions)`` float64 (writes go into the table)."""
        return self._q

    @property
    def visits(self) -> np.ndarray:
        """How many times each ``(s, a)`` was updated, ``(n_states, n_actions)`` int64."""
        return self._visits

    @property
    def n_states(self) -> int:
        """The number of states, counting those added."""
        return self._q.shape[0]

    @property
    def n_actions(self) -> int:
        """The number of actions."""
        return self._q.shape[1]

    @property
    def history_length(self) -> int:
        """How many values of each ``Q(s, a)`` are kept (0: recording is off)."""
        return self._capacity

    def __repr__(self) -> str:
        return (
            f"QTable(n_states={self.n_states}, n_actions={self.n_actions}, "
            f"updates={self.updates}, history={self._capacity})"
        )

    def update(
        self, s: int, a: int, r: float, discount: float, s_next: int | None, alpha: float
    ) -> float:
        """One Q-learning update of ``Q(s, a)`` (paper eq. 1) for one macro-action.

        ``Q(s, a) += alpha * (r + discount * max_a' Q(s_next, a') - Q(s, a))``, the TD error of
        :func:`modsoccer.learning.td.q_learning`, written out here because it runs once per
        macro-action while training. Indices are not checked (a negative one counts from the
        end, as in numpy).

        Args:
            s: The state the macro-action started in.
            a: The action taken.
            r: The reward it earned.
            discount: Its discount (:func:`modsoccer.learning.td.discount_for`); 0 when it
                ended the episode.
            s_next: The state it led to; ``None`` for a terminal transition (target ``r``).
            alpha: The learning rate.

        Returns:
            The TD error, before scaling by ``alpha``.

        """
        q = self._q
        old = q.item(s, a)
        if discount and s_next is not None:
            # max over a Python list beats ndarray.max() by ~0.5 us on a 7-action row.
            td = r + discount * max(q[s_next].tolist()) - old
        else:
            td = r - old
        new = old + alpha * td
        q[s, a] = new
        self._visits[s, a] += 1
        self.updates += 1
        if self._capacity:
            self._record(s, a, new)
        return td

    def _record(self, s: int, a: int, value: float) -> None:
        key = int(s) * self._q.shape[1] + int(a)
        entry = self._history.get(key)
        if entry is None:
            # Zeros, not empty: slots not yet written are saved too, and equal runs must save
            # equal bytes.
            entry = self._history[key] = [
                np.zeros(self._capacity, dtype=np.float64),
                np.zeros(self._capacity, dtype=np.int64),
                0,
            ]
        slot = entry[2] % self._capacity
        entry[0][slot] = value
        entry[1][slot] = self.updates
        entry[2] += 1

    def history(self, s: int, a: int) -> tuple[np.ndarray, np.ndarray]:
        """The recorded series of ``Q(s, a)``, oldest first.

        Args:
            s: The state.
            a: The action.

        Returns:
            ``(when, values)``: the value of :attr:`updates` just after each recorded update
            (int64), and ``Q(s, a)`` after it (float64); at most :attr:`history_length` of
            each, empty if the pair was never updated or recording is off.

        """
        entry = self._history.get(int(s) * self.n_actions + int(a))
        if entry is None:
            return np.empty(0, dtype=np.int64), np.empty(0, dtype=np.float64)
        values, when, count = entry
        n = min(count, self._capacity)
        order = (np.arange(count - n, count)) % self._capacity
        return when[order].copy(), values[order].copy()

    def greedy(self, s: int, rng: np.random.Generator | None = None) -> int:
        """The action of highest value in ``s``.

        Args:
            s: The state.
            rng: Breaks exact ties uniformly at random, drawing only when there is a tie;
                ``None`` takes the lowest tied index.

        Returns:
            The action index.

        """
        return greedy_action(self._q[s], rng)

    def max_values(self) -> np.ndarray:
        """``max_a Q(s, a)`` of every state, shape ``(n_states,)`` (``q_max`` of section 3.1)."""
        return self._q.max(axis=1)

    def greedy_actions(self) -> np.ndarray:
        """The greedy action of every state, lowest index on ties, shape ``(n_states,)``."""
        return self._q.argmax(axis=1)

    def add_states(self, sources: int | ArrayLike) -> np.ndarray:
        """Append states whose values start as copies of existing rows.

        For a hidden state ``s`` split into ``(s_prev, a_prev, s)`` tuples, pass ``s`` once per
        tuple: each new state starts at the old ``Q(s, .)`` (paper section 4, eq. 4). New states
        have no visits and no recorded history.

        Args:
            sources: The state (or states) whose rows initialise the new states.

        Returns:
            The indices of the new states, int64, in the order of ``sources``.

        """
        sources = np.atleast_1d(np.asarray(sources))
        if sources.ndim != 1 or not np.issubdtype(sources.dtype, np.integer):
            raise ValueError(f"sources must be state indices, got {sources!r}")
        n = self.n_states
        if sources.size and (sources.min() < 0 or sources.max() >= n):
            raise ValueError(f"sources must be states in [0, {n}), got {sources.tolist()}")
        self._q = np.concatenate([self._q, self._q[sources]])
        self._visits = np.concatenate(
            [self._visits, np.zeros((sources.size, self.n_actions), np.int64)]
        )
        return np.arange(n, n + sources.size, dtype=np.int64)

    def to_arrays(self, prefix: str = "q") -> dict[str, np.ndarray]:
        """Everything needed to rebuild this table, as named arrays (for a checkpoint).

        Args:
            prefix: Prepended, with ``"/"``, to each name, so several tables share a file.

        Returns:
            ``{prefix}/values``, ``{prefix}/visits``, ``{prefix}/updates``,
            ``{prefix}/history_length`` and, when recording, the packed history.

        """
        arrays = {
            "values": self._q.copy(),
            "visits": self._visits.copy(),
            "updates": np.int64(self.updates),
            "history_length": np.int64(self._capacity),
        }
        if self._capacity:
            keys = sorted(self._history)
            arrays["history_keys"] = np.asarray(keys, dtype=np.int64)
            arrays["history_counts"] = np.asarray(
                [self._history[k][2] for k in keys], dtype=np.int64
            )
            shape = (len(keys), self._capacity)
            arrays["history_values"] = np.asarray(
                [self._history[k][0] for k in keys], dtype=np.float64
            ).reshape(shape)
            arrays["history_when"] = np.asarray(
                [self._history[k][1] for k in keys], dtype=np.int64
            ).reshape(shape)
        return {f"{prefix}/{name}": np.asarray(value) for name, value in arrays.items()}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], prefix: str = "q") -> QTable:
        """Rebuild a table from :meth:`to_arrays` output, exactly.

        Args:
            arrays: The named arrays (other names are ignored).
            prefix: The prefix they were saved under.

        Returns:
            The table, with the same values, visits, update count and history.

        Raises:
            KeyError: A required array is missing.

        """

        def get(name: str) -> np.ndarray:
            return np.asarray(arrays[f"{prefix}/{name}"])

        table = cls.from_values(
            get("values"), visits=get("visits"), history=int(get("history_length"))
        )
        table.updates = int(get("updates"))
        if table._capacity:
            for key, count, values, when in zip(
                get("history_keys").tolist(),
                get("history_counts").tolist(),
                get("history_values"),
                get("history_when"),
                strict=True,
            ):
                table._history[key] = [values.astype(np.float64), when.astype(np.int64), count]
        return table
