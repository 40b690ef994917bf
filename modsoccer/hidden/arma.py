"""ARMA(p, q) fits by the prediction-error method: the innovation variance of every order.

The paper (section 4, eq. 10) writes the model with its own signs,

    x_t + sum_i a_i x_{t-i} = e_t + sum_j b_j e_{t-j},

and judges an order by the variance of the one-step prediction errors ``e_t`` of the fitted
model (eq. 12). Order selection (:mod:`modsoccer.hidden.order`) needs that variance for every
``p, q <= P``; this module computes the grid two ways:

- :func:`fast_variances`: Hannan-Rissanen least squares (a long AR fit gives proxies of the
  innovations, then one linear regression per order), followed by Gauss-Newton steps on the
  sum of squared prediction errors, which is the prediction-error method itself. numpy and one
  ``scipy.signal.lfilter`` per filter pass; about 1 ms a series for ``P = 3``.
- :func:`statsmodels_variances`: statsmodels' exact Gaussian maximum likelihood (state space,
  Kalman filter), the reference; 20-100 ms a fit.

Series are expected demeaned (the model has no constant).
"""

from __future__ import annotations

import warnings

import numpy as np
from numpy.typing import ArrayLike
from scipy.signal import lfilter


def simulate_arma(
    ar: ArrayLike,
    ma: ArrayLike,
    n: int,
    rng: np.random.Generator,
    *,
    sigma: float = 1.0,
    burn: int = 200,
) -> np.ndarray:
    """A sample path of an ARMA process in the paper's sign convention (eq. 10).

    Args:
        ar: ``a_1 .. a_p`` (``x_t + a_1 x_{t-1} + ... = ...``: ``a_1 = -0.6`` is an AR(1)
            with positive correlation 0.6).
        ma: ``b_1 .. b_q``.
        n: Number of points returned.
        rng: The source of the white noise.
        sigma: Standard deviation of the noise ``e_t``.
        burn: Points simulated and dropped first, so the path starts near stationarity.

    Returns:
        ``n`` float64 values.

    """
    e = rng.standard_normal(n + burn) * sigma
    x = lfilter(np.r_[1.0, np.asarray(ma, float)], np.r_[1.0, np.asarray(ar, float)], e)
    return x[burn:]


def long_ar_order(n: int, max_order: int) -> int:
    """The order of the long autoregression whose residuals stand in for the innovations.

    ``ceil(2 ln n)`` (11 for 200 points), at least ``max_order + 1``: long enough to whiten an
    MA(q) of moderate roots, short enough to leave most of a short series for the regressions.
    """
    return max(max_order + 1, int(np.ceil(2.0 * np.log(max(n, 2)))))


def minimum_length(max_order: int) -> int:
    """The shortest series worth fitting: 10 points per parameter of the largest model,
    ``10 (2 P + 1)`` (70 for ``P = 3``); shorter ones are too short to tell an order.
    """
    return 10 * (2 * max_order + 1)


def _lags(x: np.ndarray, count: int, start: int) -> np.ndarray:
    """Columns ``x[t-1], ..., x[t-count]`` for rows ``t = start .. len(x) - 1``."""
    n = x.size
    return np.column_stack([x[start - k : n - k] for k in range(1, count + 1)])


def _prediction_errors(x: np.ndarray, ar: np.ndarray, ma: np.ndarray) -> np.ndarray:
    """``e_t`` of eq. 10 run forward from zero initial errors: ``e = A(B) / B(B) x``."""
    return lfilter(np.r_[1.0, ar], np.r_[1.0, ma], x)


def _invertible(ma: np.ndarray) -> np.ndarray:
    """``ma`` with any root of ``1 + b_1 z + ...`` inside the unit circle reflected outside.

    The reflected polynomial has the same autocovariances up to scale, and its inverse filter
    (the prediction-error filter) is stable.
    """
    if ma.size == 0:
        return ma
    # Roots of z^q + b_1 z^(q-1) + ... + b_q are the inverses of those of 1 + b_1 z + ...
    roots = np.roots(np.r_[1.0, ma])
    outside = np.abs(roots) >= 1.0
    if not outside.any():
        return ma
    roots = np.where(outside, 1.0 / np.conj(roots), roots) * np.where(outside, 0.999, 1.0)
    return np.real(np.poly(roots))[1:]


def _gauss_newton(
    x: np.ndarray, ar: np.ndarray, ma: np.ndarray, start: int, steps: int
) -> tuple[np.ndarray, np.ndarray, float]:
    """Refine ``ar, ma`` by Gauss-Newton on the mean squared prediction error over ``start:``.

    Each step linearises ``e_t`` in the parameters: ``de_t/da_i = x_{t-i} / B(B)`` and
    ``de_t/db_j = -e_{t-j} / B(B)``; a step that does not lower the error is halved, twice,
    then dropped.
    """
    p, q = ar.size, ma.size
    e = _prediction_errors(x, ar, ma)
    best = float(np.mean(e[start:] ** 2))
    for _ in range(steps):
        denominator = np.r_[1.0, ma]
        columns = []
        if p:
            fx = lfilter([1.0], denominator, x)
            columns += [np.r_[np.zeros(i), fx[: x.size - i]] for i in range(1, p + 1)]
        if q:
            fe = lfilter([1.0], denominator, e)
            columns += [-np.r_[np.zeros(j), fe[: x.size - j]] for j in range(1, q + 1)]
        jacobian = np.column_stack(columns)[start:]
        delta = np.linalg.lstsq(jacobian, -e[start:], rcond=None)[0]
        for shrink in (1.0, 0.5, 0.25):
            new_ar = ar + shrink * delta[:p]
            new_ma = _invertible(ma + shrink * delta[p:])
            new_e = _prediction_errors(x, new_ar, new_ma)
            value = float(np.mean(new_e[start:] ** 2))
            if np.isfinite(value) and value < best:
                ar, ma, e, best = new_ar, new_ma, new_e, value
                break
        else:
            break
    return ar, ma, best


def fast_variances(x: ArrayLike, max_order: int, *, refine: int = 2) -> tuple[np.ndarray, int]:
    """Innovation variance of every ARMA(p, q), ``p, q <= max_order``, by Hannan-Rissanen.

    1. A long AR(m) fitted by least squares (:func:`long_ar_order`) gives residuals that
       stand in for the unobserved innovations.
    2. For each order, ``x_t`` is regressed on ``x_{t-1..t-p}`` and those residuals at
       ``t-1..t-q``: the Hannan-Rissanen estimate of ``a, b``.
    3. ``refine`` Gauss-Newton steps (:func:`_gauss_newton`) then minimise the mean squared
       prediction error of eq. 12 itself (the prediction-error method).

    Every order is scored on the same points, ``t >= m + max_order``, so that the variances
    compare.

    Args:
        x: The demeaned series, at least :func:`minimum_length` points.
        max_order: ``P``, the largest ``p`` and ``q``.
        refine: Gauss-Newton steps per order with an MA part (pure AR orders are exact
            least squares already).

    Returns:
        ``(variances, n)``: a ``(P + 1, P + 1)`` array indexed ``[p, q]`` of mean squared
        prediction errors, and the number of points ``n`` they average over.

    """
    x = np.asarray(x, dtype=np.float64)
    m = long_ar_order(x.size, max_order)
    start = m + max_order
    target = x[start:]
    ar_long = np.linalg.lstsq(_lags(x, m, m), x[m:], rcond=None)[0]
    proxies = np.r_[np.zeros(m), x[m:] - _lags(x, m, m) @ ar_long]
    x_lags = _lags(x, max_order, start)
    e_lags = _lags(proxies, max_order, start)
    variances = np.empty((max_order + 1, max_order + 1))
    variances[0, 0] = float(np.mean(target**2))
    for p in range(max_order + 1):
        for q in range(max_order + 1):
            if p == q == 0:
                continue
            design = np.hstack([x_lags[:, :p], e_lags[:, :q]])
            beta = np.linalg.lstsq(design, target, rcond=None)[0]
            ar, ma = -beta[:p], _invertible(beta[p:])
            if q == 0:
                variances[p, q] = float(np.mean((target - design @ beta) ** 2))
                continue
            ar, ma, variances[p, q] = _gauss_newton(x, ar, ma, start, refine)
    return variances, int(target.size)


def statsmodels_variances(x: ArrayLike, max_order: int) -> tuple[np.ndarray, int, int]:
    """Innovation variance of every ARMA(p, q), ``p, q <= max_order``, by exact Gaussian MLE.

    statsmodels' ``ARIMA(order=(p, 0, q), trend="n")`` (state space, Kalman filter); its
    ``sigma2`` is the estimate of eq. 12's ``sigma_e^2``. Its warnings are kept in (they
    concern the optimiser, whose ``mle_retvals["converged"]`` is read instead).

    Args:
        x: The demeaned series.
        max_order: ``P``.

    Returns:
        ``(variances, n, unconverged)``: the ``(P + 1, P + 1)`` grid, the number of points
        (the whole series) and how many of the fits did not report convergence.

    """
    from statsmodels.tsa.arima.model import ARIMA  # noqa: PLC0415 - 1 s import, rarely needed

    x = np.asarray(x, dtype=np.float64)
    variances = np.empty((max_order + 1, max_order + 1))
    unconverged = 0
    for p in range(max_order + 1):
        for q in range(max_order + 1):
            if p == q == 0:
                variances[0, 0] = float(np.mean(x**2))
                continue
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                result = ARIMA(x, order=(p, 0, q), trend="n").fit()
            retvals = result.mle_retvals or {}
            unconverged += not retvals.get("converged", True)
            variances[p, q] = float(np.asarray(result.params)[-1])
    return variances, int(x.size), unconverged
