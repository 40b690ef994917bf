import numpy as np
import pytest

from modsoccer.errors import UsageError
from modsoccer.hidden import START, SuffixTreeMapper
from modsoccer.learning.checkpoint import load_checkpoint, save_checkpoint
from modsoccer.learning.qtable import QTable

N_STATES, N_ACTIONS = 4, 3


def walk(mapper, states, actions):
    """Observe an episode: states[0] at the start, then states[k] reached by actions[k-1]."""
    mapper.reset()
    rows = [mapper.observe(states[0], None)]
    for state, action in zip(states[1:], actions, strict=True):
        rows.append(mapper.observe(state, action))
    return rows


def table():
    return QTable.from_values(np.arange(N_STATES * N_ACTIONS, dtype=float).reshape(N_STATES, -1))


def test_an_unsplit_mapper_is_the_plain_table():
    mapper = SuffixTreeMapper(N_STATES, N_ACTIONS)
    assert walk(mapper, [0, 1, 3, 3, 2], [2, 0, 1, 1]) == [0, 1, 3, 3, 2]
    assert mapper.live_states().tolist() == [0, 1, 2, 3]
    assert not any(mapper.is_sub_state(r) for r in range(N_STATES))
    assert mapper.depth(2) == 1 and mapper.n_rows == N_STATES


def test_split_gives_each_way_in_its_own_row_initialised_to_the_old_values():
    mapper, q = SuffixTreeMapper(N_STATES, N_ACTIONS), table()
    walk(mapper, [0, 2], [1])  # 2 reached from 0 by action 1
    walk(mapper, [1, 2], [0])  # 2 reached from 1 by action 0
    walk(mapper, [2], [])  # 2 at the episode's start
    new = mapper.split(2, q)
    # A row per (s_prev, a_prev) seen, in order (start, (0, 1), (1, 0)), then the rest row.
    assert new.tolist() == [4, 5, 6, 7]
    assert q.n_states == 8 and mapper.n_rows == 8
    np.testing.assert_array_equal(q.values[4:], np.tile(q.values[2], (4, 1)))  # eq. 4
    assert walk(mapper, [2], []) == [4]
    assert walk(mapper, [0, 2], [1])[-1] == 5
    assert walk(mapper, [1, 2], [0])[-1] == 6
    assert walk(mapper, [3, 2], [1])[-1] == 7  # a way in never seen: the rest row
    assert walk(mapper, [0, 2], [2])[-1] == 7
    assert mapper.live_states().tolist() == [0, 1, 3, 4, 5, 6, 7]
    assert [mapper.is_sub_state(r) for r in (3, 4, 7)] == [False, True, True]
    assert [mapper.depth(r) for r in (3, 4, 5, 7)] == [1, 2, 2, 1]


def test_splitting_a_tuple_looks_one_step_further_back():
    mapper, q = SuffixTreeMapper(N_STATES, N_ACTIONS), table()
    # (0, a1, 2) is entered from 3 and from 1 two steps back.
    walk(mapper, [3, 0, 2], [0, 1])
    walk(mapper, [1, 0, 2], [2, 1])
    mapper.split(2, q)
    row = walk(mapper, [3, 0, 2], [0, 1])[-1]
    assert row == walk(mapper, [1, 0, 2], [2, 1])[-1]  # the same tuple (0, 1, 2)
    deeper = mapper.split(row, q)
    assert deeper.size == 3  # (1, a2), (3, a0) and the rest
    from_3 = walk(mapper, [3, 0, 2], [0, 1])[-1]
    from_1 = walk(mapper, [1, 0, 2], [2, 1])[-1]
    assert from_3 != from_1 and {from_3, from_1} < set(deeper.tolist())
    assert mapper.depth(from_3) == 3
    # The same two steps reached differently three steps back share a row.
    assert walk(mapper, [2, 3, 0, 2], [1, 0, 1])[-1] == from_3
    # A rest row's contexts seen since can be split off in turn.
    rest = int(deeper[-1])
    assert walk(mapper, [2, 0, 2], [1, 1])[-1] == rest
    extra = mapper.split(rest, q)
    assert walk(mapper, [2, 0, 2], [1, 1])[-1] == extra[0]
    assert walk(mapper, [3, 0, 2], [0, 1])[-1] == from_3


def test_the_episode_start_and_the_depth_limit_end_the_recursion():
    mapper, q = SuffixTreeMapper(N_STATES, N_ACTIONS, max_depth=2), table()
    walk(mapper, [2], [])
    walk(mapper, [0, 2], [1])
    start_row, tuple_row, _ = mapper.split(2, q).tolist()
    walk(mapper, [2], [])
    walk(mapper, [1, 0, 2], [0, 1])
    assert not mapper.can_split(start_row)  # nothing is before the start
    assert not mapper.can_split(tuple_row)  # depth 2 is the limit here
    before = q.n_states
    assert mapper.split(tuple_row, q).size == 0 and q.n_states == before
    assert mapper.split(start_row, q).size == 0
    assert not mapper.can_split(3)  # never observed: no context to split by


def test_describe_names_the_context_latest_first():
    mapper, q = SuffixTreeMapper(N_STATES, N_ACTIONS), table()
    walk(mapper, [0, 2], [1])
    walk(mapper, [2], [])
    start_row, tuple_row, rest_row = mapper.split(2, q).tolist()
    names = ["forward", "forward_left", "stop"]
    state_names = {0: "keeper=left/large", 2: "keeper=lost-left"}.get
    assert (
        mapper.describe(tuple_row, state_names, names)
        == "keeper=lost-left <- forward_left <- keeper=left/large"
    )
    assert mapper.describe(start_row) == "2 <- (start)"
    assert mapper.describe(rest_row) == "2 <- (other)"
    assert mapper.describe(2) == "2 (split)"
    assert mapper.describe(1) == "1"
    walk(mapper, [0, 2], [1])
    deeper = mapper.split(tuple_row, q)
    assert mapper.describe(int(deeper[0])) == "2 <- a1 <- 0 <- (start)"


def test_arrays_resume_bit_for_bit_mid_episode(tmp_path):
    rng = np.random.default_rng(7)
    mapper, q = SuffixTreeMapper(N_STATES, N_ACTIONS), table()

    def episode_steps(mapper, n):
        rows = []
        for _ in range(n):
            rows.append(mapper.observe(int(rng.integers(N_STATES)), int(rng.integers(N_ACTIONS))))
        return rows

    mapper.reset()
    episode_steps(mapper, 200)
    mapper.split(1, q)
    episode_steps(mapper, 100)
    arrays = mapper.to_arrays("m")
    assert all(not a.dtype.hasobject for a in arrays.values())
    path = save_checkpoint(tmp_path / "c.npz", {**arrays, **q.to_arrays()}, spec={}, settings={})
    loaded = load_checkpoint(path)
    copy = SuffixTreeMapper.from_arrays(loaded.arrays, "m")
    q_copy = QTable.from_arrays(loaded.arrays)
    state = rng.bit_generator.state
    rows = episode_steps(mapper, 50)
    rng.bit_generator.state = state
    assert episode_steps(copy, 50) == rows  # the history carried over: same rows
    for row in (int(mapper.live_states()[-2]), 3):
        assert mapper.split(row, q).tolist() == copy.split(row, q_copy).tolist()
    for name, value in mapper.to_arrays().items():
        np.testing.assert_array_equal(copy.to_arrays()[name], value)
    assert repr(copy) == repr(mapper)


def test_bad_input_is_refused():
    mapper, q = SuffixTreeMapper(N_STATES, N_ACTIONS), table()
    with pytest.raises(UsageError, match="state must be in"):
        mapper.observe(N_STATES, None)
    with pytest.raises(UsageError, match="prev_action"):
        mapper.observe(0, N_ACTIONS)
    with pytest.raises(UsageError, match="max_depth"):
        SuffixTreeMapper(3, 2, max_depth=1)
    walk(mapper, [0, 2], [1])
    with pytest.raises(UsageError, match="the Q table has"):
        mapper.split(2, QTable(3, N_ACTIONS))
    mapper.split(2, q)
    with pytest.raises(UsageError, match="split already"):
        mapper.split(2, q)
    with pytest.raises(UsageError, match="row must be in"):
        mapper.describe(99)
    with pytest.raises(UsageError, match="no suffix-tree mapper"):
        SuffixTreeMapper.from_arrays({}, "m")
    assert START == (-1, -1)
