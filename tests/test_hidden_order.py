import math
import warnings

import numpy as np
import pytest
from scipy.stats import chi2
from statsmodels.tsa.arima.model import ARIMA
from threadpoolctl import threadpool_limits

from modsoccer.errors import UsageError
from modsoccer.hidden import choose_order, paper_aic, select_order, simulate_arma
from modsoccer.hidden._arma_kernels import is_stable
from modsoccer.hidden.arma import KNOWN_PROCESSES as PROCESSES
from modsoccer.hidden.arma import fast_variances, minimum_length, statsmodels_variances
from modsoccer.hidden.order import chi2_logsf


def test_paper_aic_is_eq_11_worked_by_hand():
    sigma2 = np.array([[1.0, 0.97], [0.98, 0.96]])
    aic = paper_aic(sigma2, 100)
    by_hand = [
        [100 * math.log(1.0), 100 * math.log(0.97) + 2],
        [100 * math.log(0.98) + 2, 100 * math.log(0.96) + 4],
    ]
    np.testing.assert_allclose(aic, by_hand)  # -1.046 at (0, 1) is the least
    assert choose_order(sigma2, 100, "aic") == (0, 1)
    # BIC's penalty ln 100 = 4.6 a parameter outweighs the gain of 3.05: white noise.
    assert choose_order(sigma2, 100, "bic") == (0, 0)
    # The LR statistic 100 ln(1 / 0.97) = 3.05 on 1 dof has p = 0.081: not below 0.01 / 3.
    assert choose_order(sigma2, 100, "lrt", alpha=0.01) == (0, 0)
    assert choose_order(sigma2, 100, "lrt", alpha=0.3) == (0, 1)


def test_fast_variances_of_an_ar1_are_its_least_squares_residuals():
    rng = np.random.default_rng(3)
    x = simulate_arma([-0.5], [], 150, rng)
    x -= x.mean()
    grid, n = fast_variances(x, 2)
    assert n == 148  # scored over x[P:]
    assert grid[0, 0] == pytest.approx(np.mean(x[2:] ** 2))
    # An AR(1)'s prediction errors are linear in a_1: the minimum is ordinary least squares.
    slope = np.linalg.lstsq(x[1:-1, None], x[2:], rcond=None)[0]
    residuals = x[2:] - x[1:-1] * slope[0]
    assert grid[1, 0] == pytest.approx(np.mean(residuals**2), rel=1e-9)
    # Nested starts: a parameter more never fits worse.
    assert np.all(np.diff(grid, axis=0) <= 1e-12) and np.all(np.diff(grid, axis=1) <= 1e-12)


def test_fast_and_statsmodels_pick_the_same_order():
    rng = np.random.default_rng(11)
    same = {"bic": 0, "lrt": 0}
    total = 0
    for ar, ma in PROCESSES.values():
        for _ in range(3):
            x = simulate_arma(ar, ma, 200, rng)
            x -= x.mean()
            fast, n_fast = fast_variances(x, 3)
            reference, n_ref, _ = statsmodels_variances(x, 3)
            assert n_fast == n_ref == 197
            for criterion in same:
                picked = choose_order(fast, n_fast, criterion)
                same[criterion] += picked == choose_order(reference, n_ref, criterion)
            total += 1
    # Measured on 300 series (scripts/hidden_order.py): 97 % for both.
    assert same["bic"] / total >= 0.9
    assert same["lrt"] / total >= 0.9


def test_restarts_find_the_likelihood_maximum_statsmodels_own_start_misses():
    # White noise whose ARMA(2, 1) likelihood has two maxima: statsmodels' own start climbs the
    # lower one (mean squared error 1.152), a start from ARMA(1, 1) padded with a zero reaches
    # the higher (1.113). Orders whose own start is already best are unchanged.
    rng = np.random.default_rng(7)
    for _ in range(4):
        x = simulate_arma([], [], 200, rng)
    x -= x.mean()
    own, n, _ = statsmodels_variances(x, 2)
    restarted, n_restarted, _ = statsmodels_variances(x, 2, restarts=2)
    assert n == n_restarted == 198
    assert restarted[2, 1] < 0.98 * own[2, 1]
    assert np.all(restarted <= own * (1 + 1e-6))
    assert restarted[2, 2] == pytest.approx(own[2, 2], rel=1e-6)


@pytest.mark.parametrize(
    ("ar", "ma", "order"),
    [([], [], (0, 0)), ([-0.6], [], (1, 0)), ([], [0.7], (0, 1)), ([-0.75, 0.5], [], (2, 0))],
)
def test_clear_orders_are_found(ar, ma, order):
    x = simulate_arma(ar, ma, 400, np.random.default_rng(5))
    assert select_order(x, 3, "bic") == order
    assert select_order(x, 3, "lrt") == order


def test_lrt_keeps_white_noise_false_positives_below_its_level():
    rng = np.random.default_rng(8)
    flagged = sum(
        select_order(rng.standard_normal(200), 3, "lrt", alpha=0.05) != (0, 0) for _ in range(300)
    )
    # Bonferroni over the 15 alternatives bounds the rate by alpha; uncorrected it is ~25 %.
    assert flagged / 300 <= 0.05


def test_short_or_constant_series_are_white_without_a_warning():
    short = np.random.default_rng(0).standard_normal(minimum_length(3) - 1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for estimator in ("fast", "statsmodels"):
            for criterion in ("aic", "bic", "lrt"):
                assert select_order(short, 3, criterion, estimator) == (0, 0)
                assert select_order(np.full(200, 3.0), 3, criterion, estimator) == (0, 0)
                assert select_order(np.zeros(200), 3, criterion, estimator) == (0, 0)
                assert select_order([], 3, criterion, estimator) == (0, 0)
        # Float noise on a converged value is constant, not a process.
        assert select_order(0.7 + 1e-17 * np.arange(200) % 3, 3) == (0, 0)


def warning_series():
    """A short white-noise series whose ARMA(2, 2) fit makes statsmodels warn."""
    with threadpool_limits(1, user_api="blas"):  # as statsmodels_variances runs it
        for seed in range(40):
            x = np.random.default_rng(seed).standard_normal(80)
            x -= x.mean()
            with warnings.catch_warnings(record=True) as raw:
                warnings.simplefilter("always")
                ARIMA(x, order=(2, 0, 2), trend="n").fit()
            if raw:
                return x
    raise AssertionError("no series of 40 made statsmodels warn")


def test_statsmodels_convergence_warnings_do_not_leak():
    x = warning_series()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        select_order(x, 3, "aic", "statsmodels")


def test_stability_is_schur_cohn():
    rng = np.random.default_rng(1)
    for _ in range(300):
        c = rng.uniform(-1.5, 1.5, size=int(rng.integers(1, 5)))
        roots = np.roots(np.r_[c[::-1], 1.0])  # of 1 + c1 z + ... + ck z^k
        assert is_stable(c) == bool(np.all(np.abs(roots) > 1 / 0.9999)) or np.isclose(
            np.abs(roots).min(), 1.0, atol=1e-3
        )


def test_simulate_arma_uses_the_papers_signs():
    x = simulate_arma([-0.6], [], 20000, np.random.default_rng(2))
    assert np.corrcoef(x[1:], x[:-1])[0, 1] == pytest.approx(0.6, abs=0.03)
    y = simulate_arma([], [0.5], 20000, np.random.default_rng(2))
    assert np.corrcoef(y[1:], y[:-1])[0, 1] == pytest.approx(0.5 / 1.25, abs=0.03)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"criterion": "hqic"}, "criterion must be one of"),
        ({"estimator": "burg"}, "estimator must be one of"),
        ({"max_order": -1}, "max_order must be in"),
        ({"max_order": True}, "max_order must be an integer"),
        ({"alpha": 0.0}, "alpha must be in"),
    ],
)
def test_bad_arguments_are_refused(kwargs, message):
    with pytest.raises(UsageError, match=message):
        select_order(np.zeros(100), **kwargs)


def test_bad_series_are_refused():
    with pytest.raises(UsageError, match="1-D"):
        select_order(np.zeros((10, 10)))
    with pytest.raises(UsageError, match="finite"):
        select_order([0.0, np.nan] * 50)
    with pytest.raises(UsageError, match="numbers"):
        select_order(["a", "b"])


def test_the_chi2_tail_is_scipy_stats_to_the_bit():
    """The LRT's log tail, computed from ``scipy.special`` to spare the import of
    ``scipy.stats``, equals ``chi2.logsf`` exactly, on both sides of the median and far out.
    """
    x = np.concatenate([[0.0], np.geomspace(1e-6, 2e3, 400)])
    for dof in (1, 2, 3, 5, 8):
        ours = chi2_logsf(x, np.full_like(x, dof, dtype=np.int64))
        np.testing.assert_array_equal(ours, chi2.logsf(x, dof))
