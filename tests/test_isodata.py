"""ISODATA: recovers known partitions, splits and merges when it must, and is a well-behaved
scikit-learn estimator on tiny and degenerate input."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.stats import multivariate_normal
from sklearn.cluster import KMeans
from sklearn.metrics import adjusted_rand_score
from sklearn.utils.estimator_checks import check_estimator
from threadpoolctl import threadpool_limits

from modsoccer.coordination import ISODATA
from modsoccer.coordination.isodata import DISTANCES
from modsoccer.errors import UsageError

BLOB_CENTRES = np.array([[0.0, 0.0], [8.0, 0.0], [4.0, 7.0]])


def round_blobs(seed: int = 0, spreads=(1.0, 1.0, 1.0), n: int = 200):
    rng = np.random.default_rng(seed)
    X = np.concatenate(
        [rng.normal(c, s, (n, 2)) for c, s in zip(BLOB_CENTRES, spreads, strict=True)]
    )
    return X, np.repeat(np.arange(3), n)


def parallel_clusters(seed: int = 0, n: int = 300):
    """Two long clusters side by side: 5 along x, 0.3 across, their axes 2 apart in y."""
    rng = np.random.default_rng(seed)
    lower = np.c_[rng.normal(0, 5, n), rng.normal(-1, 0.3, n)]
    upper = np.c_[rng.normal(0, 5, n), rng.normal(1, 0.3, n)]
    return np.r_[lower, upper], np.repeat([0, 1], n)


# -- known partitions -------------------------------------------------------------------------


@pytest.mark.parametrize("distance", DISTANCES)
def test_three_round_blobs_are_found(distance):
    X, y = round_blobs()
    model = ISODATA(3, distance=distance, random_state=0).fit(X)
    assert model.n_clusters_ == 3
    assert adjusted_rand_score(y, model.labels_) >= 0.95


def test_parallel_clusters_stay_whole_under_mahalanobis_where_euclidean_cuts_across():
    X, y = parallel_clusters()
    with threadpool_limits(1):  # OpenMP threads on a shared 2-core machine take seconds
        kmeans = KMeans(2, n_init=10, random_state=0).fit_predict(X)
    euclidean = ISODATA(2, distance="euclidean", random_state=0).fit_predict(X)
    # Cutting across the long axis halves the squared error: the Euclidean optimum is wrong.
    assert adjusted_rand_score(y, kmeans) < 0.1
    assert adjusted_rand_score(y, euclidean) < 0.1
    for distance in ("mahalanobis", "mahalanobis_plain"):
        model = ISODATA(2, distance=distance, random_state=0).fit(X)
        assert adjusted_rand_score(y, model.labels_) >= 0.95, distance


def test_restarts_keep_the_best_run():
    """The first of n_init runs is the single run of the same seed, so the best is no worse,
    and on the parallel clusters some single starts end cut across."""
    X, y = parallel_clusters()
    singles = [ISODATA(2, n_init=1, random_state=s).fit(X) for s in range(8)]
    assert min(adjusted_rand_score(y, m.labels_) for m in singles) < 0.5
    for seed, single in enumerate(singles):
        best = ISODATA(2, n_init=10, random_state=seed).fit(X)
        assert best.inertia_ <= single.inertia_
        assert adjusted_rand_score(y, best.labels_) >= 0.95


def test_log_volume_term_keeps_a_wide_cluster_from_taking_its_neighbours():
    X, y = round_blobs(spreads=(1.0, 1.0, 3.0))
    with_volume = ISODATA(3, distance="mahalanobis", random_state=0).fit_predict(X)
    plain = ISODATA(3, distance="mahalanobis_plain", random_state=0).fit_predict(X)
    assert adjusted_rand_score(y, with_volume) >= 0.9
    assert adjusted_rand_score(y, plain) < 0.7


# -- the cost, objective and covariances against independent references ------------------------


def test_mahalanobis_cost_is_minus_twice_the_gaussian_log_density():
    X, _ = round_blobs(spreads=(0.5, 1.0, 2.0))
    model = ISODATA(3, random_state=0).fit(X)
    log_pdf = np.column_stack(
        [
            multivariate_normal(mean, cov).logpdf(X)
            for mean, cov in zip(model.cluster_centers_, model.covariances_, strict=True)
        ]
    )
    np.testing.assert_allclose(model.transform(X), -2 * log_pdf, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(model.labels_, np.argmax(log_pdf, axis=1))
    best = -2 * log_pdf[np.arange(len(X)), model.labels_]
    assert model.inertia_ == pytest.approx(best.sum())


def test_covariances_are_the_members_weighted_covariances_plus_the_ridge():
    X, _ = round_blobs(spreads=(0.5, 1.0, 2.0))
    w = np.random.default_rng(1).uniform(0.5, 2.0, len(X))
    ridge = np.diag(1e-2 * np.cov(X.T, aweights=w, bias=True).diagonal())
    maha = ISODATA(3, reg_covar=1e-2, random_state=0).fit(X, sample_weight=w)
    eucl = ISODATA(3, distance="euclidean", random_state=0).fit(X, sample_weight=w)
    for model, extra in ((maha, ridge), (eucl, 0.0)):
        for j in range(model.n_clusters_):
            members = model.labels_ == j
            mean = np.average(X[members], axis=0, weights=w[members])
            cov = np.cov(X[members].T, aweights=w[members], bias=True)
            np.testing.assert_allclose(model.cluster_centers_[j], mean, atol=1e-9)
            np.testing.assert_allclose(model.covariances_[j], cov + extra, atol=1e-9)
    squared = np.sum((X - eucl.cluster_centers_[eucl.labels_]) ** 2, axis=1)
    assert eucl.inertia_ == pytest.approx(np.sum(w * squared))


# -- splitting and merging --------------------------------------------------------------------


def two_modes(seed: int = 0, n: int = 200):
    """One elongated cloud with modes at x = -3 and 3 (spread 3.04 along x, 0.5 across)."""
    rng = np.random.default_rng(seed)
    X = np.r_[rng.normal([-3, 0], 0.5, (n, 2)), rng.normal([3, 0], 0.5, (n, 2))]
    return X, np.repeat([0, 1], n)


@pytest.mark.parametrize("distance", DISTANCES)
def test_a_cluster_spread_above_split_std_splits_into_its_modes(distance):
    X, y = two_modes()
    start = X.mean(axis=0, keepdims=True)
    model = ISODATA(2, distance=distance, init=start, split_std=1.5).fit(X)
    assert model.n_clusters_ == 2
    assert adjusted_rand_score(y, model.labels_) >= 0.95
    (split,) = [e for e in model.history_ if e.kind == "split"]
    # The one cluster is all the data: its spread is the root of the covariance's top
    # eigenvalue, worked out here on its own.
    assert split.iteration == 1
    np.testing.assert_allclose(split.centres[0], X.mean(axis=0), atol=1e-12)
    assert split.value == pytest.approx(np.sqrt(np.linalg.eigvalsh(np.cov(X.T, bias=True))[-1]))
    assert split.value > 1.5
    assert "split" in str(split)
    kept = ISODATA(2, distance=distance, init=start, split_std=split.value + 0.1).fit(X)
    assert kept.n_clusters_ == 1 and not kept.history_


def test_more_clusters_asked_than_initial_centres_splits_the_widest():
    """The modular learner's case: the kernel states' vectors start it, K is one more."""
    X, y = round_blobs()
    model = ISODATA(3, init=BLOB_CENTRES[:2] + 0.5).fit(X)
    assert model.n_clusters_ == 3
    assert [e.kind for e in model.history_] == ["split"]
    assert adjusted_rand_score(y, model.labels_) >= 0.95


@pytest.mark.parametrize(("distance", "merge_distance"), [("euclidean", 3.0), ("mahalanobis", 5.0)])
def test_centres_closer_than_merge_distance_become_one(distance, merge_distance):
    rng = np.random.default_rng(0)
    X = np.r_[rng.normal([0, 0], 1.0, (200, 2)), rng.normal([10, 0], 1.0, (200, 2))]
    y = np.repeat([0, 1], 200)
    # Two centres share the second blob, halving it (their means ~1.6 apart, ~2.7 of the
    # halves' spread across the cut); the blobs are 10 apart, 10 spreads.
    start = np.array([[0.0, 0.0], [10.0, -0.1], [10.0, 0.1]])
    apart = ISODATA(2, distance=distance, init=start).fit(X)
    assert apart.n_clusters_ == 3 and not apart.history_
    merged = ISODATA(2, distance=distance, init=start, merge_distance=merge_distance).fit(X)
    assert merged.n_clusters_ == 2
    assert [e.kind for e in merged.history_] == ["merge"]
    assert adjusted_rand_score(y, merged.labels_) == 1.0


def test_max_merges_caps_the_merges_of_one_iteration():
    rng = np.random.default_rng(0)
    blobs = [rng.normal(c, 1.0, (100, 2)) for c in ([0, 0], [20, 0])]
    X = np.concatenate(blobs)
    start = np.array([[0, -0.1], [0, 0.1], [20, -0.1], [20, 0.1]])
    model = ISODATA(2, distance="euclidean", init=start, merge_distance=3.0, max_merges=1)
    model.fit(X)
    merges = [e.iteration for e in model.history_ if e.kind == "merge"]
    assert len(merges) == 2 and merges[0] != merges[1]
    both = ISODATA(2, distance="euclidean", init=start, merge_distance=3.0, max_merges=2).fit(X)
    assert [e.iteration for e in both.history_ if e.kind == "merge"] == [1, 1]


def test_only_clusters_whose_halves_could_keep_min_cluster_size_split():
    pairs = np.array([[0.0, 0.0], [0.1, 0.0], [10.0, 0.0], [10.1, 0.0]])
    model = ISODATA(2, split_std=0.0, min_cluster_size=2, init=pairs.mean(0, keepdims=True))
    model.fit(pairs)
    assert model.n_clusters_ == 2 and [e.kind for e in model.history_] == ["split"]
    three = pairs[:3]  # a split would leave one half with one member, to be discarded
    model = ISODATA(2, split_std=0.0, min_cluster_size=2, init=three.mean(0, keepdims=True))
    model.fit(three)
    assert model.n_clusters_ == 1 and not model.history_


def test_clusters_below_min_cluster_size_are_discarded():
    X, _ = round_blobs(n=50)
    start = np.r_[BLOB_CENTRES, [[30.0, 30.0]]]  # a centre far from every point
    model = ISODATA(3, init=start, min_cluster_size=5).fit(X)
    assert model.n_clusters_ == 3
    assert [(e.kind, e.value) for e in model.history_] == [("discard", 0.0)]


# -- estimator behaviour ----------------------------------------------------------------------


@pytest.mark.parametrize("distance", DISTANCES)
def test_predict_agrees_with_labels_on_the_training_points(distance):
    X, _ = round_blobs(spreads=(0.5, 1.0, 2.0))
    model = ISODATA(3, distance=distance, random_state=0).fit(X)
    np.testing.assert_array_equal(model.predict(X), model.labels_)
    assert model.transform(X).shape == (len(X), model.n_clusters_)
    short = ISODATA(3, distance=distance, random_state=0, max_iter=1).fit(X)
    np.testing.assert_array_equal(short.predict(X), short.labels_)


def test_same_seed_same_result_and_a_generator_seeds_as_its_int():
    X, _ = parallel_clusters()
    a = ISODATA(2, random_state=3).fit(X)
    b = ISODATA(2, random_state=3).fit(X)
    c = ISODATA(2, random_state=np.random.default_rng(3)).fit(X)
    for other in (b, c):
        np.testing.assert_array_equal(a.labels_, other.labels_)
        np.testing.assert_array_equal(a.cluster_centers_, other.cluster_centers_)
        assert a.inertia_ == other.inertia_


def test_integer_weights_equal_repeated_points():
    X, _ = round_blobs(n=40)
    counts = np.random.default_rng(0).integers(1, 4, len(X))
    weighted = ISODATA(3, random_state=0).fit(X, sample_weight=counts)
    repeated = ISODATA(3, random_state=0).fit(np.repeat(X, counts, axis=0))
    np.testing.assert_array_equal(np.repeat(weighted.labels_, counts), repeated.labels_)
    np.testing.assert_allclose(weighted.cluster_centers_, repeated.cluster_centers_)
    assert weighted.inertia_ == pytest.approx(repeated.inertia_)
    labels = ISODATA(3, random_state=0).fit_predict(X, sample_weight=counts)
    np.testing.assert_array_equal(labels, weighted.labels_)


def test_zero_weight_points_are_labelled_but_move_nothing():
    X, _ = round_blobs(n=40)
    outliers = np.array([[100.0, 100.0], [-50.0, 3.0]])
    w = np.r_[np.ones(len(X)), 0.0, 0.0]
    with_outliers = ISODATA(3, random_state=0).fit(np.r_[X, outliers], sample_weight=w)
    without = ISODATA(3, random_state=0).fit(X)
    np.testing.assert_allclose(with_outliers.cluster_centers_, without.cluster_centers_)
    np.testing.assert_array_equal(with_outliers.labels_[: len(X)], without.labels_)
    assert with_outliers.labels_.shape == (len(X) + 2,)


def test_passes_scikit_learns_estimator_checks():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # checks skipped for want of optional array APIs
        check_estimator(ISODATA(n_init=2, random_state=0))


# -- tiny, degenerate and bad input -----------------------------------------------------------


@pytest.mark.parametrize("distance", DISTANCES)
@pytest.mark.parametrize(
    ("X", "n_found"),
    [
        (np.array([[1.0, 2.0]]), 1),  # one point
        (np.ones((10, 2)), 1),  # identical points
        (np.r_[np.zeros((5, 2)), np.ones((5, 2))], 2),  # two piles of identical points
        (np.array([[0.0, 0.0], [1.0, 1.0]]), 2),  # fewer points than clusters
        (np.r_[np.zeros(20), np.full(20, 5.0)][:, None] + np.linspace(0, 0.1, 40)[:, None], 3),
        (np.c_[np.arange(20.0), 2 * np.arange(20.0)], 3),  # collinear
    ],
    ids=["one-point", "identical", "two-piles", "fewer-than-K", "one-feature", "collinear"],
)
def test_tiny_and_degenerate_input_gives_a_clear_result_without_warnings(distance, X, n_found):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model = ISODATA(3, distance=distance, random_state=0).fit(X)
        assert model.n_clusters_ == n_found
        assert set(model.labels_) == set(range(n_found))
        np.testing.assert_array_equal(model.predict(X), model.labels_)
        assert np.isfinite(model.inertia_)
        # Thresholds that would split for ever on such data still end.
        tg = ISODATA(3, distance=distance, split_std=0.0, merge_distance=1.0, min_cluster_size=2)
        tg.fit(X)
        np.testing.assert_array_equal(tg.predict(X), tg.labels_)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_input_raises_a_clear_value_error(bad):
    X = np.array([[0.0, 1.0], [bad, 2.0], [3.0, 4.0]])
    with pytest.raises(ValueError, match="NaN or infinite"):
        ISODATA(2).fit(X)
    model = ISODATA(2, random_state=0).fit(np.nan_to_num(X, posinf=0.0))
    with pytest.raises(ValueError, match="NaN or infinite"):
        model.predict(X)


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"n_clusters": 0}, "n_clusters must be an integer >= 1"),
        ({"distance": "cosine"}, "distance must be one of euclidean, mahalanobis"),
        ({"init": "k-means++"}, "init must be 'random' or an array"),
        ({"init": np.zeros((2, 3))}, r"init must have shape \(m >= 1, 2\)"),
        ({"init": np.array([[np.nan, 0.0]])}, "init contains NaN"),
        ({"n_init": 0}, "n_init must be an integer >= 1"),
        ({"min_cluster_size": 0}, "min_cluster_size must be an integer >= 1"),
        ({"split_std": -1.0}, "split_std must be a number >= 0"),
        ({"merge_distance": -1.0}, "merge_distance must be a number >= 0"),
        ({"split_factor": 1.5}, r"split_factor must be a number in \(0, 1\]"),
        ({"reg_covar": 0.0}, "reg_covar must be a number > 0"),
        ({"max_iter": 1.5}, "max_iter must be an integer >= 1"),
        ({"random_state": "seed"}, "random_state must be an int"),
    ],
)
def test_bad_parameters_raise_usage_errors(params, message):
    with pytest.raises(UsageError, match=message):
        ISODATA(**{"n_clusters": 2, **params}).fit(np.zeros((3, 2)))


@pytest.mark.parametrize(
    "weights", [[1.0, 1.0], [0.0, 0.0, 0.0], [1.0, -1.0, 1.0], [1.0, np.nan, 1.0]]
)
def test_bad_sample_weights_raise_usage_errors(weights):
    with pytest.raises(UsageError, match="sample_weight"):
        ISODATA(2).fit(np.zeros((3, 2)), sample_weight=weights)


def test_bad_shapes_raise_one_line_usage_errors():
    for X in (np.zeros(3), np.zeros((0, 2))):
        with pytest.raises(UsageError) as error:
            ISODATA(2).fit(X)
        assert "\n" not in str(error.value)
    model = ISODATA(2, random_state=0).fit(np.random.default_rng(0).normal(size=(20, 2)))
    with pytest.raises(UsageError, match="3 features"):
        model.predict(np.zeros((4, 3)))
