"""A decider over a table whose hidden states were split finds each decision's row through the
run's suffix tree, as the learner's evaluation does."""

from __future__ import annotations

from modsoccer.hidden.refine import base_states
from modsoccer.hidden.suffix import SuffixTreeMapper
from modsoccer.learning.qtable import QTable
from modsoccer.outputs.deciders import MappedTableDecider
from modsoccer.states import AvoidingSpace


def test_rows_follow_the_history_and_reset_each_episode():
    space = AvoidingSpace()
    q = QTable(space.n, 7)
    mapper = SuffixTreeMapper(space.n, 7)
    lost = space.n - 2  # keeper=lost-left
    for prev_state, prev_action in ((3, 1), (0, 2)):  # two ways into lost-left, seen once each
        mapper.reset()
        mapper.observe(prev_state, None)
        mapper.observe(lost, prev_action)
    new_rows = mapper.split(lost, q)
    assert len(new_rows) == 3  # one a context, and the rest row
    q.values[new_rows[0], 5] = 1.0  # reached from state 0 by action 2: act 5
    q.values[new_rows[1], 6] = 1.0  # reached from state 3 by action 1: act 6
    q.values[3, 1] = 1.0  # in state 3, take action 1
    q.values[0, 2] = 1.0
    decider = MappedTableDecider(
        mapper, name="t", space=space, table=q.values, rows=lambda row: {"q": q.values[row]}
    )
    decider.reset()
    assert decider.act(3) == 1 and decider.act(lost) == 6
    assert decider.values(lost)["q"][6] == 1.0 and base_states(mapper)[decider._row] == lost
    decider.reset()
    assert decider.act(0) == 2 and decider.act(lost) == 5
