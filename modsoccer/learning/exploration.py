"""Action selection for tabular Q-learning: greedy, epsilon-greedy and Boltzmann (softmax).

Every random draw comes from a ``numpy.random.Generator`` passed in, so a run is reproduced by
its seed alone; nothing here seeds or reads global random state. Exploration rates and
temperatures are schedules: frozen dataclasses called with the step count (the number of
macro-actions taken so far, or whatever count the caller chooses).

Draw order is part of the contract, so that a resumed run continues bit for bit: ties cost one
``rng.integers`` only when there is a tie; epsilon-greedy always draws one ``rng.random()``
first; Boltzmann draws exactly one ``rng.random()``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike

from modsoccer.errors import UsageError


class Schedule(Protocol):
    """A value (an exploration rate, a temperature) as a function of the step count."""

    def __call__(self, step: int) -> float:
        """The value at ``step`` (0 for the first step)."""
        ...


@dataclass(frozen=True)
class Constant:
    """The same value at every step."""

    value: float
    """The value returned."""

    def __call__(self, step: int) -> float:
        """The value at ``step``: always :attr:`value`."""
        return float(self.value)


@dataclass(frozen=True)
class LinearDecay:
    """From ``start`` at step 0 to ``end`` at step ``steps`` in a straight line, then ``end``."""

    start: float
    """The value at step 0."""
    end: float
    """The value from step ``steps`` on."""
    steps: int
    """How many steps the decay lasts; at least 1."""

    def __post_init__(self) -> None:
        if self.steps < 1:
            raise UsageError(f"LinearDecay steps must be at least 1, got {self.steps!r}")

    def __call__(self, step: int) -> float:
        """The value at ``step``."""
        fraction = min(max(step, 0), self.steps) / self.steps
        return float(self.start + fraction * (self.end - self.start))


@dataclass(frozen=True)
class ExponentialDecay:
    """``start * rate**step``, never below ``end``."""

    start: float
    """The value at step 0."""
    rate: float
    """The factor applied each step, in ``(0, 1]``."""
    end: float = 0.0
    """The floor the value decays to."""

    def __post_init__(self) -> None:
        if not 0.0 < self.rate <= 1.0:
            raise UsageError(f"ExponentialDecay rate must be in (0, 1], got {self.rate!r}")

    def __call__(self, step: int) -> float:
        """The value at ``step``."""
        return float(max(self.end, self.start * self.rate ** max(step, 0)))


def greedy_action(q_row: ArrayLike, rng: np.random.Generator | None = None) -> int:
    """The action of highest value, ties broken uniformly at random.

    Args:
        q_row: The action values of one state, shape ``(n_actions,)``.
        rng: Breaks exact ties (one ``rng.integers`` draw, only when there is a tie). ``None``
            takes the lowest index among the tied, drawing nothing.

    Returns:
        The chosen action index.

    """
    # Pure Python over a short row is several times faster than numpy's reductions here.
    values = q_row.tolist() if isinstance(q_row, np.ndarray) else list(q_row)
    best = max(values)
    if rng is None:
        return values.index(best)
    ties = [i for i, v in enumerate(values) if v == best]
    if len(ties) == 1:
        return ties[0]
    return ties[int(rng.integers(len(ties)))]


def _check_epsilon(epsilon: float) -> None:
    if not 0.0 <= epsilon <= 1.0:
        raise UsageError(f"exploration rate epsilon must be in [0, 1], got {epsilon!r}")


def epsilon_greedy_probs(q_row: ArrayLike, epsilon: float) -> np.ndarray:
    """The probability of each action under :func:`epsilon_greedy`.

    Args:
        q_row: The action values of one state, shape ``(n_actions,)``.
        epsilon: The exploration rate, in ``[0, 1]``.

    Returns:
        ``epsilon / n`` for every action, plus ``(1 - epsilon)`` shared among the greedy ones.

    """
    _check_epsilon(epsilon)
    q_row = np.asarray(q_row, dtype=np.float64)
    best = q_row == q_row.max()
    return epsilon / q_row.size + (1.0 - epsilon) * best / best.sum()


def epsilon_greedy(q_row: ArrayLike, epsilon: float, rng: np.random.Generator) -> int:
    """With probability ``epsilon`` a uniformly random action, otherwise the greedy one.

    The random action is drawn from all actions, the greedy included, as is usual; ties among
    greedy actions are broken at random.

    Args:
        q_row: The action values of one state, shape ``(n_actions,)``.
        epsilon: The exploration rate, in ``[0, 1]``.
        rng: The source of every draw.

    Returns:
        The chosen action index.

    """
    _check_epsilon(epsilon)
    if rng.random() < epsilon:
        return int(rng.integers(len(q_row)))
    return greedy_action(q_row, rng)


def boltzmann_probs(q_row: ArrayLike, temperature: float) -> np.ndarray:
    """Softmax of the action values: ``P(a) = exp(Q(a) / T) / sum_b exp(Q(b) / T)``.

    Args:
        q_row: The action values of one state, shape ``(n_actions,)``.
        temperature: ``T > 0``; small values approach greedy, large ones uniform.

    Returns:
        The probabilities, float64 of shape ``(n_actions,)``, summing to 1.

    """
    if not temperature > 0.0:
        raise UsageError(f"Boltzmann temperature must be positive, got {temperature!r}")
    q_row = np.asarray(q_row, dtype=np.float64)
    # Subtracting the maximum keeps exp() from overflowing at low temperatures.
    weights = np.exp((q_row - q_row.max()) / temperature)
    return weights / weights.sum()


def boltzmann(q_row: ArrayLike, temperature: float, rng: np.random.Generator) -> int:
    """An action drawn from :func:`boltzmann_probs` with one ``rng.random()``.

    Args:
        q_row: The action values of one state, shape ``(n_actions,)``.
        temperature: ``T > 0``.
        rng: The source of the draw.

    Returns:
        The chosen action index.

    """
    if not temperature > 0.0:
        raise UsageError(f"Boltzmann temperature must be positive, got {temperature!r}")
    # The same distribution as boltzmann_probs, in pure Python: ~5x faster on a short row.
    values = q_row.tolist() if isinstance(q_row, np.ndarray) else list(q_row)
    best = max(values)
    weights = [math.exp((v - best) / temperature) for v in values]
    # Inverse CDF over the unnormalised weights, summed in the order they are walked.
    threshold = rng.random() * sum(weights)
    total = 0.0
    for index, weight in enumerate(weights):
        total += weight
        if threshold < total:
            return index
    # Only reached if rounding put the threshold on the total: the last action with weight.
    return max(i for i, w in enumerate(weights) if w > 0.0)


@dataclass(frozen=True)
class EpsilonGreedy:
    """Epsilon-greedy selection with a scheduled exploration rate."""

    epsilon: Schedule = Constant(0.1)
    """The exploration rate as a function of the step count."""

    def probs(self, q_row: ArrayLike, step: int) -> np.ndarray:
        """The probability of each action at ``step``."""
        return epsilon_greedy_probs(q_row, self.epsilon(step))

    def select(self, q_row: ArrayLike, step: int, rng: np.random.Generator) -> int:
        """An action for ``q_row`` at ``step``."""
        return epsilon_greedy(q_row, self.epsilon(step), rng)


@dataclass(frozen=True)
class Boltzmann:
    """Boltzmann (softmax) selection with a scheduled temperature."""

    temperature: Schedule = Constant(1.0)
    """The temperature as a function of the step count."""

    def probs(self, q_row: ArrayLike, step: int) -> np.ndarray:
        """The probability of each action at ``step``."""
        return boltzmann_probs(q_row, self.temperature(step))

    def select(self, q_row: ArrayLike, step: int, rng: np.random.Generator) -> int:
        """An action for ``q_row`` at ``step``."""
        return boltzmann(q_row, self.temperature(step), rng)
