"""A corridor with two places that look alike: a small aliased problem for hidden-state tests.

Pure numpy, no simulator: the hidden-state detector and the suffix-tree splitting are shown
to work here (tests, docs, ``scripts/hidden_corridor.py``) before they meet the soccer task.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from modsoccer.errors import UsageError
from modsoccer.hidden.detection import DetectionSettings, HiddenState, detect_hidden
from modsoccer.hidden.suffix import SuffixTreeMapper
from modsoccer.learning.exploration import epsilon_greedy
from modsoccer.learning.qtable import QTable


class AliasedCorridor:
    """A row of cells, each with a right and a wrong way on, two of them seen as one state.

    The agent walks from cell 0 through cells ``0 .. length - 1`` to a goal past the last one,
    seeing each cell's state. Both actions move it on to the next cell, but only the cell's
    *door* (action ``cell % 2``) does so freely: the other way costs a penalty. The two
    ``aliased`` cells have different doors but show the same state, so a policy of the state
    alone pays the penalty at one of them on every walk, while the state before each (the
    cell before it) tells them apart.

    Each walk passes both aliased cells in turn, so the values of their shared state are
    pulled towards two different targets alternately: the memory in that series is what the
    detector looks for. Slips make every state's values noisy (as the keeper's motion makes
    the soccer states'), so that the detector must tell noise from aliasing.

    Action Space:
        ``Discrete(2)``: 0 and 1; the door of cell ``c`` is ``c % 2``.

    Observation Space:
        ``Discrete(length - 1)``: the cell's state. Cells before the second aliased cell have
        states ``0, 1, ...`` in order; the second aliased cell shows the first one's state;
        the cells after it continue the numbering.

    Reward:
        ``-penalty`` for an action that is not the cell's door, plus 1 on reaching the goal.

    Episode End:
        On reaching the goal (after ``length`` actions), or after ``max_steps`` actions. With
        probability ``slip`` the agent slips and goes the other way than it chose, paying the
        penalty if that is the wrong way.

    Starting State:
        Cell 0, or a given cell (:meth:`reset`).

    """

    n_actions = 2

    def __init__(
        self,
        rng: np.random.Generator,
        *,
        length: int = 6,
        aliased: tuple[int, int] = (1, 4),
        penalty: float = 0.5,
        slip: float = 0.2,
        max_steps: int = 100,
    ) -> None:
        """Make the corridor.

        Args:
            rng: The source of the slips.
            length: The number of cells, at least 3.
            aliased: The two cells that look alike, ascending, not adjacent, an odd number of
                cells apart (so that their doors differ).
            penalty: The cost of the wrong way on, positive.
            slip: Probability that the agent goes the other way than chosen, in ``[0, 1)``.
            max_steps: Actions before an episode is cut off.

        """
        if length < 3:
            raise UsageError(f"the corridor needs at least 3 cells, got {length}")
        first, second = aliased
        if not (0 <= first < second < length and second - first >= 2):
            raise UsageError(
                f"aliased cells must be two non-adjacent cells of 0..{length - 1}, got {aliased}"
            )
        if (second - first) % 2 == 0:
            raise UsageError(f"aliased cells {aliased} have the same door: make them an odd gap")
        if not penalty > 0.0:
            raise UsageError(f"penalty must be positive, got {penalty!r}")
        if not 0.0 <= slip < 1.0:
            raise UsageError(f"slip must be in [0, 1), got {slip!r}")
        if max_steps < 1:
            raise UsageError(f"max_steps must be at least 1, got {max_steps}")
        self._rng = rng
        self.length = int(length)
        self.aliased = (int(first), int(second))
        self.penalty = float(penalty)
        self.slip = float(slip)
        self.max_steps = int(max_steps)
        states = [c - (c > second) for c in range(length)]
        states[second] = first
        self._state_of_cell = states
        self.n_states = length - 1
        self.cell = 0
        self.steps = 0
        self.reached_goal = False

    @property
    def hidden_states(self) -> frozenset[int]:
        """The states that stand for more than one cell (the aliased one)."""
        return frozenset({self._state_of_cell[self.aliased[0]]})

    def door(self, cell: int) -> int:
        """The action that passes ``cell`` at no cost."""
        return cell % 2

    def state_of(self, cell: int) -> int:
        """The state a cell shows."""
        return self._state_of_cell[cell]

    def reset(self, cell: int = 0) -> int:
        """Start an episode in ``cell``.

        Returns:
            The first state.

        """
        if not 0 <= cell < self.length:
            raise UsageError(f"cell must be in [0, {self.length}), got {cell!r}")
        self.cell = int(cell)
        self.steps = 0
        self.reached_goal = False
        return self._state_of_cell[self.cell]

    def step(self, action: int) -> tuple[int, float, bool]:
        """Take an action.

        Args:
            action: 0 or 1.

        Returns:
            ``(state, reward, done)``: the state reached (the last one at the goal), the
            reward and whether the episode ended.

        """
        if action not in (0, 1):
            raise UsageError(f"action must be 0 or 1, got {action!r}")
        self.steps += 1
        cut = self.steps >= self.max_steps
        if self.slip and self._rng.random() < self.slip:
            action = 1 - action
        reward = 0.0 if action == self.door(self.cell) else -self.penalty
        if self.cell == self.length - 1:
            self.reached_goal = True
            return self._state_of_cell[self.cell], reward + 1.0, True
        self.cell += 1
        return self._state_of_cell[self.cell], reward, cut


@dataclass(frozen=True)
class CorridorLearning:
    """Q-learning on the corridor with hidden-state detection and splitting."""

    episodes: int = 3000
    """Episodes to learn for."""
    gamma: float = 0.9
    """Discount per action."""
    alpha: float = 0.25
    """Learning rate of a pair's first update, decaying with its visits ``n`` as
    ``max(alpha_min, alpha / (1 + n / alpha_visits))`` (as the soccer learner's)."""
    alpha_min: float = 0.02
    """Floor of the learning rate."""
    alpha_visits: float = 50.0
    """Visits over which the learning rate halves."""
    epsilon: float = 0.1
    """Exploration rate in plain states (conservative, paper section 2.2(c))."""
    sub_state_epsilon: float = 0.3
    """Exploration rate in states made by a split (high, section 2.2(c))."""
    history: int = 300
    """Values of each ``Q(s, a)`` the table keeps for the detector."""
    detect_every: int = 3000
    """Episodes between detections; 0: never detect."""
    settle: int = 1500
    """Episodes at the start of each interval between detections whose values the detection
    ignores: after a split (or the start) values move to new levels, a trend, not memory."""
    split: bool = True
    """Split the states found hidden (else only record them)."""
    detection: DetectionSettings = field(default_factory=DetectionSettings)
    """How hidden states are detected."""


@dataclass
class CorridorRun:
    """The outcome of :func:`learn_corridor`."""

    q: QTable
    """The learned table (grown by the splits)."""
    mapper: SuffixTreeMapper
    """The mapper from histories to the table's rows."""
    found: list[tuple[int, HiddenState]] = field(default_factory=list)
    """Each detection's finds, with the number of episodes done when it ran."""
    windows: list[tuple[int, int]] = field(default_factory=list)
    """Each detection's episode count and the update count after which it examined values."""


def learn_corridor(
    env: AliasedCorridor,
    settings: CorridorLearning,
    rng: np.random.Generator,
    *,
    max_depth: int = 4,
) -> CorridorRun:
    """Learn the corridor by Q-learning, detecting hidden states and splitting them.

    This is the loop the soccer learners follow: reset the mapper at each episode's start,
    map each decision through it, explore more in sub-states, and between episodes detect
    hidden states among the live rows, over the values recorded once the last interval
    has settled (``settle``), then split them.

    Args:
        env: The corridor.
        settings: The learning settings.
        rng: The source of the exploration draws (the corridor has its own).
        max_depth: The mapper's longest context.

    Returns:
        The run: table, mapper and finds.

    """
    q = QTable(env.n_states, env.n_actions, history=settings.history)
    mapper = SuffixTreeMapper(env.n_states, env.n_actions, max_depth=max_depth)
    run = CorridorRun(q, mapper)
    if settings.detect_every and not 0 <= settings.settle < settings.detect_every:
        raise UsageError(
            f"settle must be in [0, detect_every {settings.detect_every}), got {settings.settle}"
        )
    since = 0
    for episode in range(1, settings.episodes + 1):
        mapper.reset()
        row = mapper.observe(env.reset(), None)
        done = False
        while not done:
            epsilon = settings.sub_state_epsilon if mapper.is_sub_state(row) else settings.epsilon
            action = epsilon_greedy(q.values[row], epsilon, rng)
            state, reward, done = env.step(action)
            row_next = None if done else mapper.observe(state, action)
            alpha = max(
                settings.alpha_min,
                settings.alpha / (1.0 + q.visits[row, action] / settings.alpha_visits),
            )
            q.update(row, action, reward, 0.0 if done else settings.gamma, row_next, alpha)
            row = row_next
        if not settings.detect_every:
            continue
        if episode % settings.detect_every == 0:
            found = detect_hidden(q, settings.detection, mapper.live_states(), since=since)
            run.windows.append((episode, since))
            run.found += [(episode, hidden) for hidden in found]
            if settings.split:
                for hidden in found:
                    mapper.split(hidden.state, q)
        if episode % settings.detect_every == settings.settle:
            since = q.updates
    return run


def greedy_walk(env: AliasedCorridor, q: QTable, mapper: SuffixTreeMapper) -> tuple[bool, int]:
    """Walk the corridor from cell 0 by the greedy policy (lowest action on ties).

    Run it on a corridor without slips for a deterministic answer.

    Returns:
        ``(reached_goal, penalties)``: whether it reached the goal within the step limit,
        and how many penalties it paid. The corridor is solved when it reaches the goal
        with none.

    """
    mapper.reset()
    row = mapper.observe(env.reset(), None)
    penalties = 0
    while True:
        action = q.greedy(row)
        penalties += action != env.door(env.cell)
        state, reward, done = env.step(action)
        if done:
            return env.reached_goal, penalties
        row = mapper.observe(state, action)
