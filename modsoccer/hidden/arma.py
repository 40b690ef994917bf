"""ARMA(p, q) fits by the prediction-error method: the innovation variance of every order.

The paper (section 4, eq. 10) writes the model with its own signs,

    x_t + sum_i a_i x_{t-i} = e_t + sum_j b_j e_{t-j},

fits ``a, b`` by the prediction-error method and judges an order by the mean square of the
fitted model's one-step prediction errors ``e_t`` (eq. 12). Order selection
(:mod:`modsoccer.hidden.order`) needs that mean square for every ``p, q <= P``, over the same
points for every order (``t >= P``, so that the first ``P`` errors, which lack a past, count
for none). This module computes the grid two ways:

- :func:`fast_variances`: Hannan-Rissanen least squares (a long AR fit gives proxies of the
  innovations, then one linear regression per order) as the start of Gauss-Newton on the sum
  of squared prediction errors: the prediction-error method itself, kept stationary and
  invertible. Compiled with numba: about 0.5 ms of CPU a series of 200 points at
  ``P = 3``.
- :func:`statsmodels_variances`: statsmodels' exact Gaussian maximum likelihood (state space,
  Kalman filter), the reference, whose one-step prediction errors (``resid``) are averaged
  alike; 20-200 ms a fit.

Series are expected demeaned (the model has no constant).
"""

from __future__ import annotations

import warnings

import numpy as np
from numpy.typing import ArrayLike
from threadpoolctl import threadpool_limits

from modsoccer.hidden import _arma_kernels

# Gauss-Newton steps per start; most fits stop earlier, when a step gains nothing.
_REFINE_STEPS = 5


# The synthetic processes of known order the estimators are checked on (the white
# noise, AR(1), AR(2), MA(1), ARMA(1,1), ARMA(2,1)): name -> (AR, MA) coefficients in the
# paper's signs, all stationary and invertible.
KNOWN_PROCESSES: dict[str, tuple[list[float], list[float]]] = {
    "white": ([], []),
    "ar1": ([-0.6], []),
    "ar2": ([-0.75, 0.5], []),
    "ma1": ([], [0.6]),
    "arma11": ([-0.6], [0.4]),
    "arma21": ([-0.75, 0.5], [0.4]),
}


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
    ar = np.asarray(ar, dtype=np.float64)
    ma = np.asarray(ma, dtype=np.float64)
    e = rng.standard_normal(n + burn) * sigma
    # x_t = e_t + sum b_j e_{t-j} - sum a_i x_{t-i}: the prediction-error recursion with the
    # roles of the two polynomials swapped.
    x = np.empty_like(e)
    _arma_kernels.prediction_errors(e, ma, ar, x)
    return x[burn:]


def long_ar_order(n: int, max_order: int) -> int:
    """The order of the long autoregression whose residuals stand in for the innovations.

    ``ceil(2 ln n)`` (11 for 200 points), at least ``max_order + 1``: long enough to whiten an
    MA(q) of moderate roots, short enough to leave most of a short series for the regressions.
    """
    return max(max_order + 1, int(np.ceil(2.0 * np.log(max(n, 2)))))


def minimum_length(max_order: int) -> int:
    """The shortest series worth fitting: 10 points per parameter of the largest model.

    ``10 (2 P + 1)``, 70 for ``P = 3``; shorter ones are too short to tell an order.
    """
    return 10 * (2 * max_order + 1)


def fast_variances(x: ArrayLike, max_order: int) -> tuple[np.ndarray, int]:
    """Mean squared prediction error of every ARMA(p, q), ``p, q <= max_order``, fast.

    1. A long AR(m) fitted by least squares (:func:`long_ar_order`) gives residuals that
       stand in for the unobserved innovations.
    2. For each order, ``x_t`` is regressed on ``x_{t-1..t-p}`` and those residuals at
       ``t-1..t-q``: the Hannan-Rissanen estimate of ``a, b``.
    3. Gauss-Newton steps minimise the mean squared prediction error of eq. 12 itself,
       starting from the best of that estimate and the fits of the two nested orders
       (``p - 1, q`` and ``p, q - 1``) padded with a zero, so that a parameter more never
       fits worse.

    Args:
        x: The demeaned series, at least :func:`minimum_length` points.
        max_order: ``P``, the largest ``p`` and ``q``.

    Returns:
        ``(variances, n)``: a ``(P + 1, P + 1)`` array indexed ``[p, q]`` of mean squared
        prediction errors over ``x[P:]``, and ``n = len(x) - P``.

    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    grid = _arma_kernels.variance_grid(
        x, int(max_order), long_ar_order(x.size, max_order), _REFINE_STEPS
    )
    return grid, int(x.size - max_order)


def statsmodels_variances(
    x: ArrayLike, max_order: int, *, restarts: int = 0, seed: int = 0
) -> tuple[np.ndarray, int, int]:
    """Mean squared prediction error of every ARMA(p, q), fitted by exact Gaussian MLE.

    statsmodels' ``ARIMA(order=(p, 0, q), trend="n")`` (state space, Kalman filter, kept
    stationary and invertible); its one-step prediction errors ``resid`` are averaged over
    ``x[P:]`` as :func:`fast_variances` does. A fit whose optimiser reports no convergence
    (``mle_retvals["converged"]``; about 6 % at ``P = 3``) is refitted with up to 1000
    iterations. statsmodels' warnings are kept in: the flag is read instead.

    The likelihood of an over-fitted ARMA has several local maxima, and which one the
    optimiser climbs decides the paper's AIC among near-tied orders. ``restarts`` measures
    that: each order is also fitted from the two nested orders' fits padded with a zero, from
    white noise, and from ``restarts`` random stationary and invertible points, and the fit of
    the highest likelihood is kept.

    Args:
        x: The demeaned series.
        max_order: ``P``.
        restarts: Random starts beside statsmodels' own; 0 fits from statsmodels' own only.
        seed: Seed of the random starts.

    Returns:
        ``(variances, n, unconverged)``: the ``(P + 1, P + 1)`` grid, ``n = len(x) - P``, and
        how many kept fits still did not converge after the refit.

    """
    from statsmodels.tsa.arima.model import ARIMA  # noqa: PLC0415 - 1 s import, rarely needed

    x = np.asarray(x, dtype=np.float64)
    variances = np.empty((max_order + 1, max_order + 1))
    variances[0, 0] = float(np.mean(x[max_order:] ** 2))
    fitted = {(0, 0): np.array([np.var(x)])}
    rng = np.random.default_rng(seed)
    unconverged = 0
    # OpenBLAS threads only contend over matrices this small: one thread ran the 15 fits of a
    # series 60x faster on a busy 2-core machine (0.7 s against 40 s).
    with threadpool_limits(1, user_api="blas"):
        for p in range(max_order + 1):
            for q in range(max_order + 1):
                if p == q == 0:
                    continue
                model = ARIMA(x, order=(p, 0, q), trend="n")
                best = None
                for start in _starts(p, q, fitted, restarts, rng, float(np.var(x))):
                    result = _fit(model, start)
                    if result is not None and (best is None or result.llf > best.llf):
                        best = result
                fitted[p, q] = np.asarray(best.params)
                unconverged += not (best.mle_retvals or {}).get("converged", True)
                variances[p, q] = float(np.mean(np.asarray(best.resid)[max_order:] ** 2))
    return variances, int(x.size - max_order), unconverged


def _fit(model, start: np.ndarray | None):  # noqa: ANN202 - statsmodels' results class
    """One statsmodels fit from ``start`` (its own start if None), refitted longer if needed.

    A random start can make the optimiser fail outright; that start is then dropped (None),
    statsmodels' own start never is.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            result = model.fit(start_params=start)
            if not (result.mle_retvals or {}).get("converged", True):
                result = model.fit(start_params=start, method_kwargs={"maxiter": 1000})
        except (np.linalg.LinAlgError, ValueError):
            if start is None:
                raise
            return None
    return result


def _starts(
    p: int,
    q: int,
    fitted: dict[tuple[int, int], np.ndarray],
    restarts: int,
    rng: np.random.Generator,
    variance: float,
) -> list[np.ndarray | None]:
    """The starts of one order: statsmodels' own; with restarts, nested fits, zero, random.

    Parameters are statsmodels' ``[ar..., ma..., sigma2]``; a random point draws partial
    autocorrelations through statsmodels' own stationarity transform, so it is stationary
    (AR) and invertible (MA).
    """
    if not restarts:
        return [None]
    from statsmodels.tsa.statespace.tools import (  # noqa: PLC0415 - beside ARIMA's import
        constrain_stationary_univariate as constrain,
    )

    starts: list[np.ndarray | None] = [None]
    for lower_p, lower_q in ((p - 1, q), (p, q - 1)):
        if lower_p < 0 or lower_q < 0:
            continue
        lower = fitted[lower_p, lower_q]
        ar, ma = np.zeros(p), np.zeros(q)
        ar[:lower_p], ma[:lower_q] = lower[:lower_p], lower[lower_p : lower_p + lower_q]
        starts.append(np.concatenate([ar, ma, lower[-1:]]))
    starts.append(np.concatenate([np.zeros(p + q), [variance]]))
    for _ in range(restarts):
        u = rng.normal(0.0, 0.5, p + q)
        ar = constrain(u[:p]) if p else np.zeros(0)
        ma = -constrain(u[p:]) if q else np.zeros(0)
        starts.append(np.concatenate([ar, ma, [variance]]))
    return starts
