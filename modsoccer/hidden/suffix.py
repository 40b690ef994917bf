"""Split hidden states by the recent past: a suffix tree from (state, action) history to rows.

The paper (section 4) replaces a hidden state ``s`` by tuples ``(s_prev, a_prev, s)``, one per
way of entering it, each a new row of the Q table starting at the old ``Q(s, .)`` (eq. 4), and
repeats detection, so that a tuple found hidden in turn is split again. Splitting
``(s_prev, a_prev, s)`` must then look further back than ``s_prev``, or it adds nothing. A
suffix tree over the history does that, as in McCallum's utile suffix memory (1995):

- the root has one node per observed state ``s_t``, whose row is ``s_t`` itself (an unsplit
  table is the plain table);
- a node at depth ``d`` stands for the last ``d`` observations and the ``d - 1`` actions
  between them; splitting it gives it one child per ``(s_{t-d}, a_{t-d+1})`` seen in its
  context, each a new row, and a *rest* row for contexts not seen before the split;
- a decision's row is found by walking from ``s_t`` down the tree along the history, as far
  as the tree goes.

A split row is deleted (it is never reached again); its values and history stay in the table
but :meth:`SuffixTreeMapper.live_states` leaves it out. The episode's start is a context of
its own, ``(start)``, which cannot be split further.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from modsoccer.errors import UsageError
from modsoccer.learning.qtable import QTable

START = (-1, -1)
"""The key of a context that reaches back to the episode's start: no state, no action."""


class SuffixTreeMapper:
    """Maps what a learner observes (its last states and actions) to a row of its Q table.

    Use::

        mapper = SuffixTreeMapper(n_states, n_actions)
        mapper.reset()                                # at each episode start
        row = mapper.observe(state, None)             # the first decision
        row = mapper.observe(next_state, action)      # each later one
        for found in detect_hidden(q, settings, mapper.live_states()):
            mapper.split(found.state, q)              # between episodes

    """

    def __init__(self, n_states: int, n_actions: int, *, max_depth: int = 4) -> None:
        """A tree with no split: row ``s`` for state ``s``.

        Args:
            n_states: The number of observed (base) states; the table starts with as many rows.
            n_actions: The number of actions.
            max_depth: The longest context, in states: a row of depth ``max_depth`` (the state
                and ``max_depth - 1`` before it) is not split further. Bounds the history kept.

        """
        for name, value, low in (
            ("n_states", n_states, 1),
            ("n_actions", n_actions, 1),
            ("max_depth", max_depth, 2),
        ):
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
                raise UsageError(f"{name} must be an integer of at least {low}, got {value!r}")
        self.n_base = int(n_states)
        self.n_actions = int(n_actions)
        self.max_depth = int(max_depth)
        # Nodes: depth-1 nodes are 0 .. n_base - 1, one per state.
        self._parent: list[int] = [-1] * self.n_base
        self._key: list[tuple[int, int]] = [START] * self.n_base
        self._depth: list[int] = [1] * self.n_base
        self._children: list[dict[tuple[int, int], int]] = [{} for _ in range(self.n_base)]
        self._node_row: list[int] = list(range(self.n_base))
        # Rows: the node each serves, whether as its rest row, whether still reachable, and the
        # next-deeper keys seen in its context (what a split would tell apart), with counts.
        self._row_node: list[int] = list(range(self.n_base))
        self._row_rest: list[bool] = [False] * self.n_base
        self._row_live: list[bool] = [True] * self.n_base
        self._seen: list[dict[tuple[int, int], int]] = [{} for _ in range(self.n_base)]
        # This episode's last max_depth entries (state, action that led to it; -1 at start).
        self._history: list[tuple[int, int]] = []

    @property
    def n_rows(self) -> int:
        """The number of table rows the mapper knows, live or split (the table's ``n_states``)."""
        return len(self._row_node)

    def __repr__(self) -> str:
        return (
            f"SuffixTreeMapper(n_states={self.n_base}, n_actions={self.n_actions}, "
            f"rows={self.n_rows}, live={sum(self._row_live)}, max_depth={self.max_depth})"
        )

    def reset(self) -> None:
        """Forget the history: call at each episode's start."""
        self._history.clear()

    def _next_key(self, depth: int) -> tuple[int, int]:
        """The key below a node of ``depth`` for the current history."""
        history = self._history
        back = len(history) - 1 - depth  # index of s_{t-depth}
        if back < 0:
            return START
        return history[back][0], history[back + 1][1]

    def _splittable(self, node: int) -> bool:
        # A context reaching back to the episode's start has nothing further back.
        at_start = self._parent[node] >= 0 and self._key[node] == START
        return self._depth[node] < self.max_depth and not at_start

    def observe(self, state: int, prev_action: int | None) -> int:
        """Record one decision point and return its row in the Q table.

        Args:
            state: The observed (base) state.
            prev_action: The action whose outcome ``state`` is; ``None`` at the episode's first
                decision.

        Returns:
            The row of the table to read and update for this decision.

        Raises:
            UsageError: ``state`` or ``prev_action`` out of range.

        """
        if not 0 <= state < self.n_base:
            raise UsageError(f"state must be in [0, {self.n_base}), got {state!r}")
        if prev_action is None:
            prev_action = -1
        elif not 0 <= prev_action < self.n_actions:
            raise UsageError(f"prev_action must be in [0, {self.n_actions}), got {prev_action!r}")
        history = self._history
        history.append((int(state), int(prev_action)))
        if len(history) > self.max_depth:
            del history[0]
        node = int(state)
        key = self._next_key(1)
        while self._children[node]:
            child = self._children[node].get(key)
            if child is None:
                break
            node = child
            key = self._next_key(self._depth[node])
        row = self._node_row[node]
        if self._splittable(node):
            seen = self._seen[row]
            seen[key] = seen.get(key, 0) + 1
        return row

    def _check_row(self, row: int) -> int:
        if isinstance(row, bool) or not isinstance(row, int | np.integer):
            raise UsageError(f"a row must be an integer, got {row!r}")
        if not 0 <= row < self.n_rows:
            raise UsageError(f"row must be in [0, {self.n_rows}), got {row}")
        return int(row)

    def can_split(self, row: int) -> bool:
        """Whether :meth:`split` would add rows: live, short enough, and seen in a context."""
        row = self._check_row(row)
        node = self._row_node[row]
        return self._row_live[row] and self._splittable(node) and bool(self._seen[row])

    def split(self, row: int, q: QTable) -> np.ndarray:
        """Replace a hidden row by one row per context seen in it, and a rest row.

        A row of a node with no split yet makes the node an inner one; a node's rest row adds
        the contexts it has seen as further children. Each new row starts as a copy of the old
        one (paper eq. 4); the old row is no longer reached.

        Args:
            row: The hidden row (a live one).
            q: The table whose rows these are; it grows by ``add_states``.

        Returns:
            The new rows (the rest row last), int64; empty when the row cannot be split
            (:meth:`can_split`), and then nothing changes.

        Raises:
            UsageError: The row is out of range or was split already, or ``q`` does not have
                one row per row of the mapper.

        """
        row = self._check_row(row)
        if q.n_states != self.n_rows:
            raise UsageError(
                f"the Q table has {q.n_states} states but the mapper {self.n_rows} rows: "
                "split the table that the mapper indexes"
            )
        if not self._row_live[row]:
            raise UsageError(f"row {row} was split already")
        if not self.can_split(row):
            return np.empty(0, dtype=np.int64)
        node = self._row_node[row]
        keys = sorted(self._seen[row])
        new_rows = q.add_states(np.full(len(keys) + 1, row, dtype=np.int64))
        for key, new_row in zip(keys, new_rows[:-1].tolist(), strict=True):
            child = len(self._parent)
            self._parent.append(node)
            self._key.append(key)
            self._depth.append(self._depth[node] + 1)
            self._children.append({})
            self._node_row.append(new_row)
            self._children[node][key] = child
            self._add_row(child, rest=False)
        rest = int(new_rows[-1])
        self._node_row[node] = rest
        self._add_row(node, rest=True)
        self._row_live[row] = False
        self._seen[row] = {}
        return new_rows

    def _add_row(self, node: int, *, rest: bool) -> None:
        self._row_node.append(node)
        self._row_rest.append(rest)
        self._row_live.append(True)
        self._seen.append({})

    def live_states(self) -> np.ndarray:
        """The rows still reached (not split), ascending: the states to examine for hidden ones."""
        return np.flatnonzero(np.asarray(self._row_live, dtype=bool))

    def is_sub_state(self, row: int) -> bool:
        """Whether a row was made by a split (paper section 2.2(c): explore more there)."""
        return self._check_row(row) >= self.n_base

    def depth(self, row: int) -> int:
        """How many states the row's context spans (1 for a plain state)."""
        return self._depth[self._row_node[self._check_row(row)]]

    def describe(
        self,
        row: int,
        describe_state: Callable[[int], str] = str,
        action_names: Sequence[str] | None = None,
    ) -> str:
        """A row's context in words, the latest state first.

        ``keeper=lost-left <- forward_left <- keeper=left/large`` reads "in keeper=lost-left,
        reached by forward_left from keeper=left/large". A rest row ends ``<- (other)``, a
        context reaching the episode start ``<- (start)``, and a split row is marked
        ``(split)``.

        Args:
            row: The row.
            describe_state: Names a base state (for example a state space's ``describe``).
            action_names: Names of the actions (for example ``modsoccer.ACTIONS`` joined);
                ``None``: ``a<index>``.

        Returns:
            The description.

        """
        row = self._check_row(row)
        node = self._row_node[row]
        path = []
        while self._parent[node] >= 0:
            path.append(self._key[node])
            node = self._parent[node]
        words = [describe_state(node)]
        for state, action in reversed(path):
            if (action, state) == START:
                words.append("(start)")
            else:
                name = action_names[action] if action_names is not None else f"a{action}"
                words += [str(name), describe_state(state)]
        if self._row_rest[row]:
            words.append("(other)")
        text = " <- ".join(words)
        return text if self._row_live[row] else text + " (split)"

    def to_arrays(self, prefix: str = "mapper") -> dict[str, np.ndarray]:
        """Everything needed to rebuild the mapper, this episode's history included.

        Args:
            prefix: Prepended, with ``"/"``, to each name (as :meth:`QTable.to_arrays`).

        Returns:
            Named int64 and bool arrays (no objects, no pickling).

        """
        seen = sorted(
            (row, state, action, count)
            for row, counts in enumerate(self._seen)
            for (state, action), count in counts.items()
        )
        arrays = {
            "shape": np.asarray([self.n_base, self.n_actions, self.max_depth], dtype=np.int64),
            "node_parent": np.asarray(self._parent, dtype=np.int64),
            "node_key": np.asarray(self._key, dtype=np.int64).reshape(-1, 2),
            "node_row": np.asarray(self._node_row, dtype=np.int64),
            "row_node": np.asarray(self._row_node, dtype=np.int64),
            "row_rest": np.asarray(self._row_rest, dtype=bool),
            "row_live": np.asarray(self._row_live, dtype=bool),
            "seen": np.asarray(seen, dtype=np.int64).reshape(-1, 4),
            "history": np.asarray(self._history, dtype=np.int64).reshape(-1, 2),
        }
        return {f"{prefix}/{name}": value for name, value in arrays.items()}

    @classmethod
    def from_arrays(
        cls, arrays: Mapping[str, np.ndarray], prefix: str = "mapper"
    ) -> SuffixTreeMapper:
        """Rebuild a mapper from :meth:`to_arrays` output, exactly.

        Args:
            arrays: The named arrays (other names are ignored).
            prefix: The prefix they were saved under.

        Returns:
            A mapper that maps every future history as the saved one would have.

        Raises:
            UsageError: An array is missing or the arrays do not fit together.

        """
        try:
            get = {
                name: np.asarray(arrays[f"{prefix}/{name}"])
                for name in (
                    "shape",
                    "node_parent",
                    "node_key",
                    "node_row",
                    "row_node",
                    "row_rest",
                    "row_live",
                    "seen",
                    "history",
                )
            }
        except KeyError as error:
            raise UsageError(f"no suffix-tree mapper saved under {prefix!r}: {error}") from None
        n_base, n_actions, max_depth = (int(v) for v in get["shape"])
        mapper = cls(n_base, n_actions, max_depth=max_depth)
        parents = get["node_parent"].tolist()
        rows = get["row_node"].tolist()
        if len(parents) < n_base or len(rows) < n_base or len(get["node_row"]) != len(parents):
            raise UsageError(f"the suffix-tree mapper saved under {prefix!r} is inconsistent")
        mapper._parent = parents
        mapper._key = [tuple(k) for k in get["node_key"].tolist()]
        mapper._node_row = get["node_row"].tolist()
        mapper._children = [{} for _ in parents]
        mapper._depth = [1] * len(parents)
        for node, parent in enumerate(parents):
            if parent >= 0:  # parents precede their children
                mapper._children[parent][mapper._key[node]] = node
                mapper._depth[node] = mapper._depth[parent] + 1
        mapper._row_node = rows
        mapper._row_rest = get["row_rest"].tolist()
        mapper._row_live = get["row_live"].tolist()
        mapper._seen = [{} for _ in rows]
        for row, state, action, count in get["seen"].tolist():
            mapper._seen[row][(state, action)] = count
        mapper._history = [tuple(entry) for entry in get["history"].tolist()]
        return mapper
