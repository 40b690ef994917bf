"""Temporal-difference errors for tabular Q-learning, as pure functions over arrays.

Written in the style of rlax's ``value_learning.py``: ``_tm1`` names the state an action was
taken in, ``_t`` the state it led to, and the functions return the TD error, leaving the
learning rate to the caller. Paper eq. 1,

    Q(s, a) <- (1 - alpha) Q(s, a) + alpha (r + gamma max_a' Q(s', a')),

is ``Q(s, a) += alpha * q_learning(Q[s], a, r, gamma, Q[s'])``.

One *action* of the paper is a macro-action: a primitive repeated ``k`` times until the discrete
state changes, followed by one update. :func:`discount_for` gives the discount of that update.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from modsoccer.errors import UsageError

DiscountMode = Literal["per_action", "per_primitive"]
"""How a macro-action of ``k`` primitives is discounted.

``"per_action"`` (the default): ``gamma`` once per macro-action, whatever ``k`` is. This is the
paper's algorithm as printed (Fig. 1 with "action" redefined in section 5.2 as the whole
sequence of primitives): values count decisions, not time. ``"per_primitive"``: ``gamma**k``,
so values count physical steps (the semi-MDP discount); it is what section 3.2's
``steps(i, s)`` reasons in, and makes values of modules with different macro-action lengths
comparable.
"""

DISCOUNT_MODES: tuple[str, ...] = ("per_action", "per_primitive")


def q_learning(
    q_tm1: ArrayLike, a_tm1: int, r_t: float, discount_t: float, q_t: ArrayLike
) -> float:
    """The Q-learning TD error of one transition (paper eq. 1).

    Args:
        q_tm1: Action values of the state the action was taken in, shape ``(n_actions,)``.
        a_tm1: The action taken.
        r_t: The reward received for it.
        discount_t: Its discount: ``gamma`` (or ``gamma**k``), and 0 when the episode ended
            with it, so that ``q_t`` is ignored.
        q_t: Action values of the state it led to, shape ``(n_actions,)``.

    Returns:
        ``r_t + discount_t * max(q_t) - q_tm1[a_tm1]``.

    """
    target_tm1 = r_t + discount_t * np.max(q_t)
    return float(target_tm1 - np.asarray(q_tm1)[a_tm1])


def batch_q_learning(
    q_tm1: ArrayLike, a_tm1: ArrayLike, r_t: ArrayLike, discount_t: ArrayLike, q_t: ArrayLike
) -> np.ndarray:
    """:func:`q_learning` over a batch of transitions at once.

    Args:
        q_tm1: Action values of the states acted in, shape ``(B, n_actions)``.
        a_tm1: The actions taken, integers of shape ``(B,)``.
        r_t: The rewards, shape ``(B,)``.
        discount_t: The discounts, shape ``(B,)`` (0 where an episode ended).
        q_t: Action values of the states reached, shape ``(B, n_actions)``.

    Returns:
        The TD errors, float64 of shape ``(B,)``.

    """
    q_tm1 = np.asarray(q_tm1, dtype=np.float64)
    a_tm1 = np.asarray(a_tm1, dtype=np.intp)
    target_tm1 = np.asarray(r_t, np.float64) + np.asarray(discount_t, np.float64) * np.max(
        np.asarray(q_t, np.float64), axis=-1
    )
    return target_tm1 - np.take_along_axis(q_tm1, a_tm1[:, None], axis=-1)[:, 0]


def discount_for(
    k: int | ArrayLike,
    gamma: float,
    mode: DiscountMode = "per_action",
    terminal: bool | ArrayLike = False,
) -> float | np.ndarray:
    """The discount of one update made after a macro-action of ``k`` primitives.

    Args:
        k: How many primitives the macro-action lasted (at least 1); an array for a batch.
        gamma: The discount factor, in ``[0, 1]``.
        mode: ``"per_action"`` (``gamma``) or ``"per_primitive"`` (``gamma**k``); see
            :data:`DiscountMode`.
        terminal: True where the macro-action ended the episode: the discount is then 0, since
            nothing follows a terminal state.

    Returns:
        A float, or an array shaped like ``k`` and ``terminal`` broadcast together.

    Raises:
        UsageError: ``gamma`` outside ``[0, 1]``, ``k`` below 1, or an unknown ``mode``.

    """
    if not 0.0 <= gamma <= 1.0:
        raise UsageError(f"discount gamma must be in [0, 1], got {gamma!r}")
    if mode not in DISCOUNT_MODES:
        raise UsageError(f"discount mode must be one of {', '.join(DISCOUNT_MODES)}, got {mode!r}")
    if isinstance(k, int | np.integer) and isinstance(terminal, bool | np.bool_):
        # Scalar path: plain floats, called once per macro-action while training.
        if k < 1:
            raise UsageError(f"a macro-action lasts at least 1 primitive, got k={k!r}")
        if terminal:
            return 0.0
        return float(gamma) if mode == "per_action" else float(gamma) ** int(k)
    k = np.asarray(k)
    if np.any(k < 1):
        raise UsageError("a macro-action lasts at least 1 primitive, got k < 1")
    discount = np.full(k.shape, float(gamma)) if mode == "per_action" else float(gamma) ** k
    return np.where(np.asarray(terminal, dtype=bool), 0.0, discount)
