"""Choose the order (p, q) of an ARMA model of a series: the paper's AIC, BIC, or a test.

The paper (section 4, eqs. 11-12) scores each order by

    AIC = N ln(sigma_e^2) + 2 (p + q),

``sigma_e^2`` the mean squared prediction error of the fitted model over ``N`` points, and
takes the order of least AIC. Beside it:

- ``"bic"``: ``N ln(sigma_e^2) + (p + q) ln N``, whose heavier penalty picks white noise for
  white noise far more often (measured: ``scripts/hidden_order.py``);
- ``"lrt"``: a likelihood-ratio test of white noise against every other order,
  ``N ln(sigma_0^2 / sigma_pq^2) ~ chi2(p + q)``, Bonferroni-corrected over the orders, so that
  white noise is called non-white with probability at most ``alpha``; when it is, the order of
  the most significant departure is returned.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from modsoccer.errors import UsageError
from modsoccer.hidden.arma import fast_variances, minimum_length, statsmodels_variances

CRITERIA: tuple[str, ...] = ("aic", "bic", "lrt")
ESTIMATORS: tuple[str, ...] = ("fast", "statsmodels")

# A series whose spread is below this fraction of its magnitude is constant (float noise).
_CONSTANT_RTOL = 1e-12


def paper_aic(sigma2: ArrayLike, n: int) -> np.ndarray:
    """The paper's eq. 11 over a grid of variances indexed ``[p, q]``: ``N ln s2 + 2(p+q)``."""
    sigma2 = np.asarray(sigma2, dtype=np.float64)
    p, q = np.indices(sigma2.shape)
    return n * np.log(sigma2) + 2.0 * (p + q)


def bic(sigma2: ArrayLike, n: int) -> np.ndarray:
    """Schwarz's criterion over the same grid: ``N ln s2 + (p + q) ln N``."""
    sigma2 = np.asarray(sigma2, dtype=np.float64)
    p, q = np.indices(sigma2.shape)
    return n * np.log(sigma2) + (p + q) * np.log(n)


def lrt_log_pvalues(sigma2: ArrayLike, n: int) -> np.ndarray:
    """Log p-values of the likelihood-ratio test of white noise (``[0, 0]``) against each order.

    ``[0, 0]`` itself gets 0 (p-value 1).
    """
    sigma2 = np.asarray(sigma2, dtype=np.float64)
    p, q = np.indices(sigma2.shape)
    statistic = np.maximum(n * np.log(sigma2[0, 0] / sigma2), 0.0)
    dof = np.maximum(p + q, 1)
    return np.where(p + q > 0, chi2_logsf(statistic, dof), 0.0)


def chi2_logsf(x: np.ndarray, dof: np.ndarray) -> np.ndarray:
    """``scipy.stats.chi2.logsf(x, dof)`` for ``x >= 0``, to the bit, from ``scipy.special``.

    The log of the upper tail above the median, of one minus the lower tail below it, as
    ``scipy.stats`` computes it; not ``scipy.stats`` itself, whose import costs every training
    process a few CPU seconds.
    """
    # Here, not at the top: SciPy's array-API layer costs every process a second, and only
    # the hidden-state test needs it.
    from scipy.special import chdtr, chdtrc, gammaincinv  # noqa: PLC0415

    median = 2.0 * gammaincinv(dof / 2.0, 0.5)
    with np.errstate(divide="ignore"):
        return np.where(x > median, np.log(chdtrc(dof, x)), np.log1p(-chdtr(dof, x)))


def _lowest(scores: np.ndarray) -> tuple[int, int]:
    """The ``(p, q)`` of the least score; ties go to fewer parameters, then smaller ``p``."""
    p, q = np.indices(scores.shape)
    order = np.lexsort(((p).ravel(), (p + q).ravel(), scores.ravel()))
    best = int(order[0])
    return int(p.ravel()[best]), int(q.ravel()[best])


def choose_order(
    sigma2: ArrayLike, n: int, criterion: str = "aic", alpha: float = 0.01
) -> tuple[int, int]:
    """The order a criterion picks from a grid of innovation variances.

    Args:
        sigma2: Mean squared prediction errors indexed ``[p, q]``, all over the same ``n``
            points.
        n: That number of points.
        criterion: ``"aic"`` (the paper's eq. 11), ``"bic"`` or ``"lrt"``.
        alpha: The level of the ``"lrt"`` test (ignored otherwise).

    Returns:
        ``(p, q)`` as ints.

    """
    # A perfect fit (zero variance) would give ln 0: floor it far below any real variance.
    sigma2 = np.maximum(np.asarray(sigma2, dtype=np.float64), 1e-300)
    if criterion == "aic":
        return _lowest(paper_aic(sigma2, n))
    if criterion == "bic":
        return _lowest(bic(sigma2, n))
    log_p = lrt_log_pvalues(sigma2, n)
    alternatives = sigma2.size - 1
    if log_p.min() >= np.log(alpha / alternatives):
        return 0, 0
    return _lowest(log_p)


def _check(
    series: ArrayLike, max_order: int, criterion: str, estimator: str, alpha: float
) -> np.ndarray:
    """The series as a float array, after refusing bad arguments with a UsageError."""
    if isinstance(max_order, bool) or not isinstance(max_order, int | np.integer):
        raise UsageError(f"max_order must be an integer, got {max_order!r}")
    if not 0 <= max_order <= 8:
        raise UsageError(f"max_order must be in 0..8, got {max_order}")
    if criterion not in CRITERIA:
        raise UsageError(f"criterion must be one of {', '.join(CRITERIA)}, got {criterion!r}")
    if estimator not in ESTIMATORS:
        raise UsageError(f"estimator must be one of {', '.join(ESTIMATORS)}, got {estimator!r}")
    if not 0.0 < alpha < 1.0:
        raise UsageError(f"alpha must be in (0, 1), got {alpha!r}")
    try:
        x = np.asarray(series, dtype=np.float64)
    except (TypeError, ValueError):
        raise UsageError("series must be a sequence of numbers") from None
    if x.ndim != 1:
        raise UsageError(f"series must be 1-D, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise UsageError("series must be finite (it holds NaN or inf)")
    return x


def select_order(
    series: ArrayLike,
    max_order: int = 3,
    criterion: str = "aic",
    estimator: str = "fast",
    *,
    alpha: float = 0.01,
) -> tuple[int, int]:
    """The ARMA order of a series, chosen by an information criterion or a test.

    The series is demeaned (eq. 10 has no constant) and every ``ARMA(p, q)``,
    ``0 <= p, q <= max_order``, is fitted by the prediction-error method. A series shorter than
    :func:`~modsoccer.hidden.arma.minimum_length` or constant (to float precision) is white by
    definition: ``(0, 0)``, with no fit and no warning.

    Args:
        series: The values, 1-D, finite.
        max_order: ``P``, the largest ``p`` and ``q`` tried (the paper's criterion needs at
            least 3 to see the orders its Table 3 reports with room above).
        criterion: ``"aic"`` (the paper's eq. 11), ``"bic"`` or ``"lrt"``
            (:func:`choose_order`).
        estimator: ``"fast"`` (Hannan-Rissanen and Gauss-Newton, about 1 ms for 200 points
            and ``P = 3``) or ``"statsmodels"`` (exact MLE, about 0.7 s).
        alpha: Level of the ``"lrt"`` test.

    Returns:
        ``(p, q)``.

    Raises:
        UsageError: A bad argument (the message says which).

    """
    x = _check(series, max_order, criterion, estimator, alpha)
    if max_order == 0 or x.size < minimum_length(max_order):
        return 0, 0
    if np.ptp(x) <= _CONSTANT_RTOL * float(np.abs(x).max()):
        return 0, 0
    x = x - x.mean()
    if estimator == "fast":
        variances, n = fast_variances(x, max_order)
    else:
        variances, n, _ = statsmodels_variances(x, max_order)
    return choose_order(variances, n, criterion, alpha)
