"""Find hidden states in a Q table from the time series of its action values (paper section 4).

For every recorded ``Q(s, a)`` series (:meth:`modsoccer.learning.qtable.QTable.history`) the
ARMA order is selected (:func:`modsoccer.hidden.order.select_order`); a state is hidden when
the order of the series of one of its actions reaches a threshold. The paper reasons that the
order of a non-hidden state's series should be 0 once learning converges, and that of a
hidden one not: its value is pulled in turn towards the targets of the places it stands for,
in the order the agent happens to visit them, and that order has memory.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from modsoccer.errors import UsageError
from modsoccer.hidden.arma import minimum_length
from modsoccer.hidden.order import CRITERIA, ESTIMATORS, select_order
from modsoccer.learning.qtable import QTable

PREPARATIONS: tuple[str, ...] = ("detrended", "increments", "values")
"""How a Q series is turned into the series fitted (:func:`prepare_series`)."""


@dataclass(frozen=True)
class DetectionSettings:
    """How hidden states are detected."""

    max_order: int = 3
    """``P``: every ``ARMA(p, q)`` with ``p, q <= P`` is fitted."""
    criterion: str = "lrt"
    """``"lrt"``, ``"bic"`` or ``"aic"`` (the paper's eq. 11): see :mod:`~.order`. On the
    aliased corridor (20 seeds) the test flagged no healthy state, BIC 5 %, AIC 53 %."""
    estimator: str = "fast"
    """``"fast"`` (Hannan-Rissanen) or ``"statsmodels"`` (exact MLE, ~1000x slower)."""
    min_order: int = 1
    """A series flags its state when its ``p + q`` is at least this. The paper's text says
    "more than 2" (3), its Table 3 lists orders 1 and 2."""
    alpha: float = 0.001
    """Level of the ``"lrt"`` test, per series (0.01 flagged 2 healthy states of 80)."""
    prepare: str = "increments"
    """``"increments"``: the changes ``Q_t - Q_{t-1}`` made by the updates; ``"detrended"``:
    those less their straight-line trend; ``"values"``: the values themselves (the paper's
    literal reading). See :func:`prepare_series`."""
    min_length: int = 100
    """Series with fewer recorded values (in the examined part) are not examined: too short
    to tell an order, so not hidden."""
    window: int | None = None
    """Examine only the last ``window`` recorded values of each series (``None``: all that
    the table keeps)."""
    skip_visits: int = 100
    """Values written by a pair's first ``skip_visits`` updates are not examined: they carry
    the transient of learning from the initial value, not the state's own dynamics."""
    tolerance: float = 1e-9
    """A series whose values span less than this is converged, hence not hidden."""

    def __post_init__(self) -> None:
        if not isinstance(self.max_order, int) or not 1 <= self.max_order <= 8:
            raise UsageError(f"max_order must be an integer in 1..8, got {self.max_order!r}")
        if self.criterion not in CRITERIA:
            raise UsageError(
                f"criterion must be one of {', '.join(CRITERIA)}, got {self.criterion!r}"
            )
        if self.estimator not in ESTIMATORS:
            raise UsageError(
                f"estimator must be one of {', '.join(ESTIMATORS)}, got {self.estimator!r}"
            )
        if not isinstance(self.min_order, int) or not 1 <= self.min_order <= 2 * self.max_order:
            raise UsageError(
                f"min_order must be in 1..{2 * self.max_order} (2 max_order), "
                f"got {self.min_order!r}"
            )
        if not 0.0 < self.alpha < 1.0:
            raise UsageError(f"alpha must be in (0, 1), got {self.alpha!r}")
        if self.prepare not in PREPARATIONS:
            raise UsageError(
                f"prepare must be one of {', '.join(PREPARATIONS)}, got {self.prepare!r}"
            )
        shortest = minimum_length(self.max_order) + 1
        if not isinstance(self.min_length, int) or self.min_length < shortest:
            raise UsageError(
                f"min_length must be an integer of at least {shortest} for max_order "
                f"{self.max_order}, got {self.min_length!r}"
            )
        if self.window is not None and (
            not isinstance(self.window, int) or self.window < self.min_length
        ):
            raise UsageError(
                f"window must be None or at least min_length ({self.min_length}), "
                f"got {self.window!r}"
            )
        if not isinstance(self.skip_visits, int) or self.skip_visits < 0:
            raise UsageError(
                f"skip_visits must be a non-negative integer, got {self.skip_visits!r}"
            )
        if not self.tolerance >= 0.0:
            raise UsageError(f"tolerance must be non-negative, got {self.tolerance!r}")


@dataclass(frozen=True)
class HiddenState:
    """A state found hidden."""

    state: int
    """The table's state index."""
    order: tuple[int, int]
    """``(p, q)`` of the flagging series of highest ``p + q`` (lowest action on ties)."""
    actions: tuple[int, ...]
    """The actions whose series flagged it, ascending."""
    orders: tuple[tuple[int, int], ...]
    """``(p, q)`` of each of :attr:`actions`."""
    found_at: int
    """The table's update count (:attr:`QTable.updates`) when it was found."""


def prepare_series(values: np.ndarray, how: str = "increments") -> np.ndarray:
    """The series an ARMA model is fitted to, made from recorded values of one ``Q(s, a)``.

    Q-learning's update is a low-pass filter of its targets: ``Q_t = (1 - alpha) Q_{t-1} +
    alpha y_t``. Even when the targets ``y_t`` of a non-hidden state are independent draws, the
    values are an AR(1) with coefficient ``1 - alpha`` (near a unit root), plus the trend of
    convergence, so fitting the values flags nearly every state that has any noise. The
    increments ``alpha_t (y_t - Q_{t-1})`` are the targets' deviations, whitened but for a
    lag correlation of about ``-alpha / 2`` (1 % at ``alpha = 0.02``), and a trend in the
    values becomes a level. Measured in ``scripts/hidden_corridor.py``.

    Args:
        values: The recorded values, oldest first.
        how: ``"detrended"`` (the increments less their least-squares line: a value still
            converging has increments that shrink, a trend, not memory), ``"increments"``
            (``np.diff``) or ``"values"``; the first two are one point shorter.

    Returns:
        The series to fit, float64.

    """
    values = np.asarray(values, dtype=np.float64)
    if how == "values":
        return values.copy()
    increments = np.diff(values)
    if how == "increments":
        return increments
    if how == "detrended":
        t = np.arange(increments.size, dtype=np.float64)
        t -= t.mean()
        slope = (t @ increments) / (t @ t) if increments.size > 1 else 0.0
        return increments - slope * t
    raise UsageError(f"prepare must be one of {', '.join(PREPARATIONS)}, got {how!r}")


def _examined(
    q: QTable, s: int, a: int, settings: DetectionSettings, since: int
) -> np.ndarray | None:
    """The part of ``Q(s, a)``'s history to examine, or ``None`` if it cannot be hidden."""
    when, values = q.history(s, a)
    # The visit count of the last value is the pair's visits; the record holds the latest.
    first_visit = int(q.visits[s, a]) - values.size + 1
    values = values[max(settings.skip_visits + 1 - first_visit, 0) :]
    when = when[-values.size :] if values.size else when[:0]
    if since:
        values = values[when > since]
    if settings.window is not None:
        values = values[-settings.window :]
    if values.size < settings.min_length or np.ptp(values) < settings.tolerance:
        return None
    return values


def _states(q: QTable, states: Iterable[int] | None) -> list[int]:
    if states is None:
        return list(range(q.n_states))
    chosen = sorted({int(s) for s in states})
    if chosen and (chosen[0] < 0 or chosen[-1] >= q.n_states):
        raise UsageError(f"states must be in [0, {q.n_states}), got {chosen[0]}..{chosen[-1]}")
    return chosen


def fit_orders(
    q: QTable,
    settings: DetectionSettings = DetectionSettings(),
    states: Iterable[int] | None = None,
    *,
    since: int = 0,
) -> np.ndarray:
    """The selected ARMA order of every examined ``Q(s, a)`` series.

    Args:
        q: A table recording history (``QTable(..., history=N)``).
        settings: How series are chosen, prepared and fitted.
        states: The states to examine (``None``: all). A state split away (no longer
            reachable) should be left out: its series ends with the split.
        since: Only values recorded after this update count are examined (for example the
            count at the last split, so that earlier behaviour is forgotten).

    Returns:
        ``(n_states, n_actions, 2)`` int64 of ``(p, q)``; ``-1`` where a series was not
        examined (a state not asked for, too short, converged).

    Raises:
        UsageError: ``q`` records no history, or a state is out of range.

    """
    if q.history_length == 0:
        raise UsageError("the Q table records no history: make it with QTable(..., history=N)")
    if q.history_length < settings.min_length:
        raise UsageError(
            f"the Q table keeps {q.history_length} values a pair, fewer than "
            f"min_length {settings.min_length}: nothing could be examined"
        )
    orders = np.full((q.n_states, q.n_actions, 2), -1, dtype=np.int64)
    for s in _states(q, states):
        for a in range(q.n_actions):
            values = _examined(q, s, a, settings, since)
            if values is None:
                continue
            orders[s, a] = select_order(
                prepare_series(values, settings.prepare),
                settings.max_order,
                settings.criterion,
                settings.estimator,
                alpha=settings.alpha,
            )
    return orders


def detect_hidden(
    q: QTable,
    settings: DetectionSettings = DetectionSettings(),
    states: Iterable[int] | None = None,
    *,
    since: int = 0,
) -> list[HiddenState]:
    """The hidden states of a table: those with a series of order ``p + q >= min_order``.

    Args:
        q: A table recording history.
        settings: The detection settings.
        states: The states to examine (``None``: all; after splits pass the reachable ones,
            ``SuffixTreeMapper.live_states()``).
        since: Only values recorded after this update count are examined.

    Returns:
        The hidden states, by ascending state index.

    """
    orders = fit_orders(q, settings, states, since=since)
    found = []
    for s in np.flatnonzero((orders.sum(axis=2) >= settings.min_order).any(axis=1)):
        actions = np.flatnonzero(orders[s].sum(axis=1) >= settings.min_order)
        pairs = tuple((int(orders[s, a, 0]), int(orders[s, a, 1])) for a in actions)
        top = max(pairs, key=lambda pq: pq[0] + pq[1])
        found.append(
            HiddenState(
                state=int(s),
                order=top,
                actions=tuple(int(a) for a in actions),
                orders=pairs,
                found_at=q.updates,
            )
        )
    return found
