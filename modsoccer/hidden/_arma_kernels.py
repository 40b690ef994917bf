"""Compiled loops of the fast ARMA estimator (numba, cached on disk after the first call).

Everything here follows the paper's sign convention (eq. 10),
``x_t + sum_i a_i x_{t-i} = e_t + sum_j b_j e_{t-j}``, with zero values before the series
starts. :func:`variance_grid` is the one entry point; :mod:`modsoccer.hidden.arma` explains
the method.
"""

from __future__ import annotations

import numba
import numpy as np

# Stability margin: a reflection coefficient this close to 1 counts as a root on the circle.
_EDGE = 0.9999


@numba.njit(cache=True)
def prediction_errors(x, ar, ma, out):  # pragma: no cover - compiled
    """``out[t] = x[t] + sum_i ar[i] x[t-1-i] - sum_j ma[j] out[t-1-j]`` (eq. 10's ``e_t``)."""
    p, q = ar.size, ma.size
    for t in range(x.size):
        v = x[t]
        for i in range(min(p, t)):
            v += ar[i] * x[t - 1 - i]
        for j in range(min(q, t)):
            v -= ma[j] * out[t - 1 - j]
        out[t] = v


@numba.njit(cache=True)
def _inverse_ma(y, ma, out):  # pragma: no cover - compiled
    """``out = y / B(L)``: ``out[t] = y[t] - sum_j ma[j] out[t-1-j]``."""
    q = ma.size
    for t in range(y.size):
        v = y[t]
        for j in range(min(q, t)):
            v -= ma[j] * out[t - 1 - j]
        out[t] = v


@numba.njit(cache=True)
def _mean_square(e, start):  # pragma: no cover - compiled
    total = 0.0
    for t in range(start, e.size):
        total += e[t] * e[t]
    return total / (e.size - start)


@numba.njit(cache=True)
def is_stable(c):  # pragma: no cover - compiled
    """Whether ``1 + c[0] z + ... + c[k-1] z^k`` has every root outside the unit circle.

    The Schur-Cohn step-down recursion: the polynomial's reflection coefficients must all be
    below 1 in size. For the AR part this is stationarity, for the MA part invertibility.
    """
    a = c.copy()
    k = a.size
    while k > 0:
        r = a[k - 1]
        if abs(r) >= _EDGE:
            return False
        lower = np.empty(k - 1)
        for i in range(k - 1):
            lower[i] = (a[i] - r * a[k - 2 - i]) / (1.0 - r * r)
        a = lower
        k -= 1
    return True


@numba.njit(cache=True)
def _shrunk_to_stable(c):  # pragma: no cover - compiled
    """``c`` scaled by ``0.9**k`` for the least ``k`` that makes it stable (roots move out)."""
    c = c.copy()
    for _ in range(60):
        if is_stable(c):
            return c
        scale = 0.9
        for i in range(c.size):
            c[i] *= scale
            scale *= 0.9
    return np.zeros(c.size)


@numba.njit(cache=True)
def _solve(gram, rhs):  # pragma: no cover - compiled
    """``gram^-1 rhs`` for a small symmetric positive semi-definite ``gram``.

    Cholesky by hand (LAPACK's call overhead is most of the cost at these sizes), with a tiny
    ridge so that a degenerate design gives a small step instead of a failure.
    """
    k = rhs.size
    ridge = 1e-12 * (np.trace(gram) / max(k, 1) + 1e-300)
    low = np.zeros((k, k))
    for i in range(k):
        for j in range(i + 1):
            total = gram[i, j] + (ridge if i == j else 0.0)
            for m in range(j):
                total -= low[i, m] * low[j, m]
            if i == j:
                low[i, i] = np.sqrt(max(total, 1e-300))
            else:
                low[i, j] = total / low[j, j]
    y = np.empty(k)
    for i in range(k):
        total = rhs[i]
        for m in range(i):
            total -= low[i, m] * y[m]
        y[i] = total / low[i, i]
    out = np.empty(k)
    for i in range(k - 1, -1, -1):
        total = y[i]
        for m in range(i + 1, k):
            total -= low[m, i] * out[m]
        out[i] = total / low[i, i]
    return out


@numba.njit(cache=True)
def refine(x, ar, ma, start, steps):  # pragma: no cover - compiled
    """Gauss-Newton on the mean squared prediction error over ``x[start:]``.

    ``de_t/da_i = (x / B(L))_{t-1-i}``, ``de_t/db_j = -(e / B(L))_{t-1-j}``. A step is halved
    up to twice if it does not lower the error or leaves the stable region; then the search
    stops. Returns ``(ar, ma, mean squared error)``.
    """
    p, q = ar.size, ma.size
    k = p + q
    n = x.size
    e = np.empty(n)
    prediction_errors(x, ar, ma, e)
    best = _mean_square(e, start)
    fx = np.empty(n)
    fe = np.empty(n)
    trial = np.empty(n)
    row = np.empty(k)
    gain = 0.0
    for _ in range(steps):
        _inverse_ma(x, ma, fx)
        _inverse_ma(e, ma, fe)
        gram = np.zeros((k, k))
        rhs = np.zeros(k)
        for t in range(start, n):
            for i in range(p):
                row[i] = fx[t - 1 - i] if t - 1 - i >= 0 else 0.0
            for j in range(q):
                row[p + j] = -fe[t - 1 - j] if t - 1 - j >= 0 else 0.0
            for u in range(k):
                rhs[u] -= row[u] * e[t]
                for v in range(k):
                    gram[u, v] += row[u] * row[v]
        delta = _solve(gram, rhs)
        improved = False
        shrink = 1.0
        for _attempt in range(3):
            new_ar = ar + shrink * delta[:p]
            new_ma = ma + shrink * delta[p:]
            if is_stable(new_ar) and is_stable(new_ma):
                prediction_errors(x, new_ar, new_ma, trial)
                value = _mean_square(trial, start)
                if value < best:
                    gain = best - value
                    ar, ma, best = new_ar, new_ma, value
                    e[:] = trial
                    improved = True
                    break
            shrink *= 0.5
        if not improved or gain <= 1e-6 * best:
            break
    return ar, ma, best


@numba.njit(cache=True)
def variance_grid(x, max_order, long_order, steps):  # pragma: no cover - compiled
    """Mean squared prediction error of every ARMA(p, q), ``p, q <= max_order``.

    Each order starts from the best of three: its Hannan-Rissanen estimate (a long
    AR(``long_order``) gives innovation proxies, then one regression over
    ``t >= long_order + max_order``) and the fits of the two nested orders padded with a zero
    (so that a parameter more never fits worse); :func:`refine` goes on from there. Every
    order is scored over ``x[max_order:]``.

    Returns:
        ``(max_order + 1, max_order + 1)`` float64 indexed ``[p, q]``.

    """
    n = x.size
    big_p = max_order
    m = long_order
    # 1. The long autoregression x_t = sum phi_i x_{t-i} + u_t by least squares.
    gram = np.zeros((m, m))
    rhs = np.zeros(m)
    for t in range(m, n):
        for u in range(m):
            rhs[u] += x[t - 1 - u] * x[t]
            for v in range(m):
                gram[u, v] += x[t - 1 - u] * x[t - 1 - v]
    phi = _solve(gram, rhs)
    proxy = np.zeros(n)
    for t in range(m, n):
        v = x[t]
        for i in range(m):
            v -= phi[i] * x[t - 1 - i]
        proxy[t] = v
    # 2. One Gram matrix of [x lags 1..P, proxy lags 1..P] serves every order's regression.
    first = m + big_p
    width = 2 * big_p
    full = np.zeros((width, width))
    cross = np.zeros(width)
    column = np.empty(width)
    for t in range(first, n):
        for i in range(big_p):
            column[i] = x[t - 1 - i]
            column[big_p + i] = proxy[t - 1 - i]
        for u in range(width):
            cross[u] += column[u] * x[t]
            for v in range(width):
                full[u, v] += column[u] * column[v]
    errors = np.empty(n)
    grid = np.empty((big_p + 1, big_p + 1))
    grid[0, 0] = _mean_square(x, big_p)
    fits_ar = np.zeros((big_p + 1, big_p + 1, big_p))
    fits_ma = np.zeros((big_p + 1, big_p + 1, big_p))
    for p in range(big_p + 1):
        for q in range(big_p + 1):
            if p == 0 and q == 0:
                continue
            index = np.empty(p + q, dtype=np.int64)
            for i in range(p):
                index[i] = i
            for j in range(q):
                index[p + j] = big_p + j
            sub = np.empty((p + q, p + q))
            sub_rhs = np.empty(p + q)
            for u in range(p + q):
                sub_rhs[u] = cross[index[u]]
                for v in range(p + q):
                    sub[u, v] = full[index[u], index[v]]
            beta = _solve(sub, sub_rhs)
            ar = _shrunk_to_stable(-beta[:p])
            ma = _shrunk_to_stable(beta[p:])
            prediction_errors(x, ar, ma, errors)
            value = _mean_square(errors, big_p)
            for nested in range(2):
                if nested == 0 and p == 0 or nested == 1 and q == 0:
                    continue
                start_ar = np.zeros(p)
                start_ma = np.zeros(q)
                lower_p, lower_q = (p - 1, q) if nested == 0 else (p, q - 1)
                start_ar[:lower_p] = fits_ar[lower_p, lower_q, :lower_p]
                start_ma[:lower_q] = fits_ma[lower_p, lower_q, :lower_q]
                prediction_errors(x, start_ar, start_ma, errors)
                other = _mean_square(errors, big_p)
                if other < value:
                    ar, ma, value = start_ar, start_ma, other
            ar, ma, value = refine(x, ar, ma, big_p, steps)
            fits_ar[p, q, :p] = ar
            fits_ma[p, q, :q] = ma
            grid[p, q] = value
    return grid
