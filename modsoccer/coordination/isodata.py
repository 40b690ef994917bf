"""ISODATA clustering (Tou and Gonzalez 1974) with a Euclidean or Mahalanobis distance.

The paper's modular learning (section 3) classifies the composite state space, each state
seen as the vector of the modules' maximum action values, by ISODATA with the Mahalanobis
distance to the modules' kernel states. No maintained Python ISODATA exists; this one is a
scikit-learn estimator built on numpy.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike
from sklearn.base import (
    BaseEstimator,
    ClassNamePrefixFeaturesOutMixin,
    ClusterMixin,
    TransformerMixin,
)
from sklearn.utils.validation import check_is_fitted, validate_data

from modsoccer.errors import UsageError

DISTANCES: tuple[str, ...] = ("euclidean", "mahalanobis", "mahalanobis_plain")

_AUTO_N_INIT = 10
"""Restarts from random data points when ``n_init="auto"``: on two long parallel clusters 76 %
of single starts found the partition, every fit of 3 or 10 (docs/decisions.md)."""


@dataclass(frozen=True)
class ClusterEvent:
    """One change of a fit's set of clusters, as :attr:`ISODATA.history_` lists them.

    Attributes:
        iteration: The iteration (from 1) it happened in.
        kind: ``"discard"`` (fewer members than ``min_cluster_size``), ``"split"`` or
            ``"merge"``.
        centres: The centres of the clusters it acted on, before it.
        value: The discarded cluster's number of members, the split cluster's spread (standard
            deviation along its principal axis), or the merged pair's centre distance.

    """

    iteration: int
    kind: Literal["discard", "split", "merge"]
    centres: tuple[tuple[float, ...], ...]
    value: float

    def __str__(self) -> str:
        where = " + ".join("(" + ", ".join(f"{c:.4g}" for c in z) + ")" for z in self.centres)
        what = {"discard": "members", "split": "spread", "merge": "distance"}[self.kind]
        return f"iteration {self.iteration}: {self.kind} {where}, {what} {self.value:.4g}"


class _Model(NamedTuple):
    """The clusters of one run: centres ``(m, d)`` and plain weighted covariances ``(m, d, d)``."""

    centres: np.ndarray
    covariances: np.ndarray


class _Run(NamedTuple):
    model: _Model
    labels: np.ndarray
    objective: float
    n_iter: int
    history: list[ClusterEvent]


class ISODATA(ClassNamePrefixFeaturesOutMixin, TransformerMixin, ClusterMixin, BaseEstimator):
    """ISODATA clustering (Tou and Gonzalez 1974, section 3.3.6) with a pluggable distance.

    ISODATA is k-means that also discards clusters that are too small, splits clusters that
    are too spread out and merges clusters whose centres are too close, so that the number of
    clusters moves towards ``n_clusters`` from whatever the start gave. With a Mahalanobis
    distance each cluster measures distance with its own (regularised) covariance, so long
    clusters stay whole where k-means cuts across them.

    Distances (the cost of a point ``x`` to cluster ``j`` of centre ``z`` and covariance ``C``):

    - ``"euclidean"``: ``|x - z|``.
    - ``"mahalanobis"`` (default): ``(x - z)' C^-1 (x - z) + ln det(2 pi C)``, the squared
      Mahalanobis distance plus the cluster's log-volume (``-2 ln`` of the Gaussian density).
      Without the volume term a wide cluster takes the points of its narrow neighbours: on
      three blobs of spreads 1, 1 and 3 the plain distance scored ARI 0.43-0.51, this one
      0.91-0.93 as a full-covariance Gaussian mixture did (docs/decisions.md).
    - ``"mahalanobis_plain"``: ``sqrt((x - z)' C^-1 (x - z))``, the distance alone.

    One run, from initial centres (``Nc`` of them, each with the whole data's covariance):

    1. Assign every point to its nearest centre (least cost).
    2. Discard clusters with fewer than ``min_cluster_size`` members (never the last one);
       their points go to their nearest remaining centre.
    3. Move each centre to its members' weighted mean; compute each cluster's weighted
       covariance, its members' mean cost ``D_j`` and the overall mean cost ``D``.
    4. On the last iteration stop. If ``Nc <= K / 2``, or on an odd iteration with
       ``Nc < 2 K``, try to split (5); otherwise merge (6).
    5. Split: a cluster's spread ``sigma_j`` is its standard deviation along its principal
       axis (the largest eigenvalue's root; T&G's largest per-coordinate deviation when the
       cluster is axis-aligned). Cluster ``j`` splits when ``sigma_j > split_std`` and either
       ``D_j > D`` with more than ``2 (min_cluster_size + 1)`` members, or ``Nc <= K / 2``;
       never one with fewer than ``2 min_cluster_size`` members, whose halves the next
       discard would undo.
       With ``split_std=None`` the widest clusters split instead, as many as ``Nc`` is short
       of ``K``. The halves start at ``z +- split_factor * sigma_j`` along that axis, each
       with the parent's covariance less the offset's share, so that the pair keeps the
       parent's covariance. If nothing split, merge (6); then go to 1.
    6. Merge: of the centre pairs closer than ``merge_distance`` take the ``max_merges``
       closest and merge them in increasing distance, each pair only if neither centre was
       merged already this iteration, into the weighted mean with the covariance of the
       union. Go to 1.

    A run also stops once two iterations in a row changed no label and no cluster. The final
    labels are the assignment to the final centres, so :meth:`predict` on the training points
    returns :attr:`labels_`. Of ``n_init`` runs the one whose number of clusters is nearest
    ``n_clusters`` wins, ties broken by the lower objective :attr:`inertia_`. Clusters keep
    the order of the centres they came from (a split's halves in its place, merges at the
    end); ``predict(init)`` gives the cluster each given start falls in at the end.

    Args:
        n_clusters: ``K``, the desired number of clusters.
        distance: ``"euclidean"``, ``"mahalanobis"`` or ``"mahalanobis_plain"`` (above).
        init: ``"random"`` (``min(K, distinct points)`` distinct data points, drawn with
            probability proportional to their weight), or an array ``(m, n_features)`` of
            initial centres; ``m`` may differ from ``K`` (ISODATA splits or merges towards
            ``K``).
        n_init: Runs from different random starts; the best is kept. ``"auto"``: 10. An
            array ``init`` is deterministic, so it always runs once.
        min_cluster_size: ``theta_N``, the fewest members (points of positive weight) a
            cluster may keep.
        split_std: ``theta_S``, the spread (a standard deviation, in data units) above which a
            cluster may split; ``None`` to split only while there are fewer than ``K``
            clusters.
        merge_distance: ``theta_C``, the centre distance below which two clusters may merge:
            in data units for ``"euclidean"``, else in standard deviations of the pair's
            pooled covariance (``sqrt(dz' C^-1 dz)``, ``C`` the pair's weighted mean
            covariance). 0 never merges.
        max_merges: ``L``, the most pairs merged in one iteration.
        max_iter: ``I``, the most iterations of a run.
        split_factor: ``k`` in ``(0, 1]``: a split's halves start ``k`` spreads either side of
            the parent's centre.
        reg_covar: Added to each Mahalanobis covariance, times the whole data's variance of
            each feature, so that clusters of few, identical or collinear points keep an
            invertible covariance.
        random_state: Seed (int), ``numpy.random.Generator`` or ``RandomState`` for the
            random starts; the same int gives the same result.

    Attributes:
        cluster_centers_: ``(n_clusters_, n_features)`` centres.
        covariances_: ``(n_clusters_, n_features, n_features)`` each cluster's weighted
            covariance: regularised, as the Mahalanobis distances use it; plain for
            ``"euclidean"`` (which does not use it).
        labels_: ``(n_samples,)`` the training points' clusters.
        inertia_: The objective, the weighted sum of each point's cost to its cluster
            (squared for ``"euclidean"``, as k-means' inertia; plain for the others, the
            squared Mahalanobis distances summing to ``n_features`` per unit weight whatever
            the partition).
        n_clusters_: The number of clusters found, which can differ from ``n_clusters``.
        n_iter_: Iterations of the kept run.
        history_: The kept run's discards, splits and merges, as :class:`ClusterEvent`.
        n_features_in_: Features seen by :meth:`fit`.

    """

    def __init__(
        self,
        n_clusters: int = 3,
        *,
        distance: str = "mahalanobis",
        init: str | ArrayLike = "random",
        n_init: int | str = "auto",
        min_cluster_size: int = 1,
        split_std: float | None = None,
        merge_distance: float = 0.0,
        max_merges: int = 1,
        max_iter: int = 50,
        split_factor: float = 0.5,
        reg_covar: float = 1e-3,
        random_state: int | np.random.Generator | np.random.RandomState | None = None,
    ) -> None:
        self.n_clusters = n_clusters
        self.distance = distance
        self.init = init
        self.n_init = n_init
        self.min_cluster_size = min_cluster_size
        self.split_std = split_std
        self.merge_distance = merge_distance
        self.max_merges = max_merges
        self.max_iter = max_iter
        self.split_factor = split_factor
        self.reg_covar = reg_covar
        self.random_state = random_state

    # -- scikit-learn API --------------------------------------------------------------------

    def fit(self, X: ArrayLike, y: None = None, sample_weight: ArrayLike | None = None) -> ISODATA:
        """Cluster ``X``.

        Args:
            X: ``(n_samples, n_features)`` finite points.
            y: Ignored.
            sample_weight: ``(n_samples,)`` non-negative weights (default 1 each), for example
                how often each state was visited; not all zero.

        Returns:
            self, fitted.

        Raises:
            UsageError: (a ``ValueError``) for a bad parameter, non-finite or empty ``X``, or
                bad weights.

        """
        self._check_params()
        X = self._validate(X, reset=True)
        w = _sample_weight(sample_weight, len(X))
        centres0 = self._initial_centres(X.shape[1])
        ridge = np.diag(self.reg_covar * _feature_scale(X, w))
        tiny = 1e-9 * float(np.sqrt(np.sum(_feature_scale(X, w))))
        global_cov = _weighted_covariance(X, w)

        rng = _generator(self.random_state)
        positive = w > 0
        points, inverse = np.unique(X[positive], axis=0, return_inverse=True)
        point_weight = np.bincount(inverse.ravel(), weights=w[positive])

        best: _Run | None = None
        for _ in range(self._n_runs()):
            if centres0 is None:
                m = min(self.n_clusters, len(points))
                pick = rng.choice(
                    len(points), size=m, replace=False, p=point_weight / point_weight.sum()
                )
                centres = points[pick]
            else:
                centres = centres0
            start = _Model(centres.copy(), np.repeat(global_cov[None], len(centres), axis=0))
            run = self._run(X, w, start, ridge, tiny)
            if best is None or self._better(run, best):
                best = run

        assert best is not None
        centres, covariances = best.model
        self.cluster_centers_ = centres
        self.covariances_ = covariances if self.distance == "euclidean" else covariances + ridge
        self.labels_ = best.labels
        self.inertia_ = best.objective
        self.n_clusters_ = len(centres)
        self.n_iter_ = best.n_iter
        self.history_ = best.history
        return self

    def predict(self, X: ArrayLike) -> np.ndarray:
        """``(n_samples,)`` each point's nearest cluster, by the fitted distance."""
        return np.argmin(self.transform(X), axis=1)

    def transform(self, X: ArrayLike) -> np.ndarray:
        """``(n_samples, n_clusters_)`` each point's cost to each cluster, which ``predict``
        minimises: the Euclidean or plain Mahalanobis distance (not squared), or for
        ``"mahalanobis"`` the squared distance plus ``ln det(2 pi covariance)``.
        """
        check_is_fitted(self)
        X = self._validate(X, reset=False)
        return _costs(X, self.cluster_centers_, self.covariances_, self.distance)

    @property
    def _n_features_out(self) -> int:
        """Output features of :meth:`transform` (scikit-learn's feature-names hook)."""
        return self.cluster_centers_.shape[0]

    # -- one run -----------------------------------------------------------------------------

    def _run(
        self, X: np.ndarray, w: np.ndarray, model: _Model, ridge: np.ndarray, tiny: float
    ) -> _Run:
        history: list[ClusterEvent] = []

        def costs(model: _Model) -> np.ndarray:
            return _costs(X, model.centres, model.covariances + ridge, self.distance)

        dist = costs(model)
        previous = None
        quiet = 0
        n_iter = 0
        for iteration in range(1, self.max_iter + 1):
            n_iter = iteration
            events_before = len(history)
            labels = np.argmin(dist, axis=1)
            # Step 2: discard clusters too small; their points go to the nearest remaining.
            counts = np.bincount(labels[w > 0], minlength=len(model.centres))
            keep = counts >= self.min_cluster_size
            if not keep.any():
                keep[np.argmax(counts)] = True
            if not keep.all():
                for j in np.flatnonzero(~keep):
                    history.append(_event(iteration, "discard", model.centres[[j]], counts[j]))
                model = _Model(model.centres[keep], model.covariances[keep])
                dist = dist[:, keep]
                labels = np.argmin(dist, axis=1)
            # Step 3: centres to the weighted means; spreads and mean distances.
            model, weight, counts = _moments(X, w, labels, len(model.centres))
            dist = costs(model)
            own = dist[np.arange(len(X)), labels]
            mean_dist = np.bincount(labels, weights=w * own, minlength=len(weight)) / weight
            overall = float(np.sum(w * own) / np.sum(w))
            unchanged = previous is not None and np.array_equal(labels, previous)
            previous = labels
            if iteration == self.max_iter:
                break
            # Steps 4-6: split or merge.
            n, k = len(model.centres), self.n_clusters
            changed = False
            if n <= k / 2 or (iteration % 2 == 1 and n < 2 * k):
                model, changed = self._split(
                    model, counts, mean_dist, overall, iteration, tiny, history
                )
            if not changed:
                model, changed = self._merge(model, weight, ridge, iteration, history)
            if changed:
                dist = costs(model)
            quiet = quiet + 1 if unchanged and len(history) == events_before else 0
            if quiet >= 2:
                break

        labels = np.argmin(dist, axis=1)
        # A run cut short by max_iter can leave a centre with no member: drop it.
        used = np.bincount(labels, minlength=len(model.centres)) > 0
        if not used.all():
            model = _Model(model.centres[used], model.covariances[used])
            dist = dist[:, used]
            labels = np.argmin(dist, axis=1)
        own = dist[np.arange(len(X)), labels]
        objective = float(np.sum(w * (own**2 if self.distance == "euclidean" else own)))
        return _Run(model, labels, objective, n_iter, history)

    def _split(
        self,
        model: _Model,
        counts: np.ndarray,
        mean_dist: np.ndarray,
        overall: float,
        iteration: int,
        tiny: float,
        history: list[ClusterEvent],
    ) -> tuple[_Model, bool]:
        eigenvalues, eigenvectors = np.linalg.eigh(model.covariances)
        variance = np.maximum(eigenvalues[:, -1], 0.0)
        axis = eigenvectors[:, :, -1]
        spread = np.sqrt(variance)
        n, k = len(model.centres), self.n_clusters
        # Only a cluster whose halves could both keep min_cluster_size members may split, so
        # that a split is never undone by the next discard.
        splittable = (spread > tiny) & (counts >= 2 * self.min_cluster_size)
        if self.split_std is None:
            widest = np.argsort(-np.where(splittable, spread, -1.0), kind="stable")
            split = np.zeros(n, dtype=bool)
            split[widest[: max(k - n, 0)]] = True
            split &= splittable
        else:
            big = (mean_dist > overall) & (counts > 2 * (self.min_cluster_size + 1))
            split = splittable & (spread > self.split_std) & (big | (n <= k / 2))
        if not split.any():
            return model, False
        centres, covariances = [], []
        for j in range(n):
            if not split[j]:
                centres.append(model.centres[j])
                covariances.append(model.covariances[j])
                continue
            history.append(_event(iteration, "split", model.centres[[j]], spread[j]))
            offset = self.split_factor * spread[j] * axis[j]
            # The halves' covariance plus their offsets' spread is the parent's covariance.
            child = model.covariances[j] - np.outer(offset, offset)
            centres += [model.centres[j] + offset, model.centres[j] - offset]
            covariances += [child, child]
        return _Model(np.array(centres), np.array(covariances)), True

    def _merge(
        self,
        model: _Model,
        weight: np.ndarray,
        ridge: np.ndarray,
        iteration: int,
        history: list[ClusterEvent],
    ) -> tuple[_Model, bool]:
        n = len(model.centres)
        if n < 2 or self.merge_distance <= 0 or self.max_merges < 1:
            return model, False
        i, j = np.triu_indices(n, k=1)
        delta = model.centres[i] - model.centres[j]
        if self.distance == "euclidean":
            pair_dist = np.sqrt(np.sum(delta**2, axis=1))
        else:
            share = (weight[i] / (weight[i] + weight[j]))[:, None, None]
            pooled = share * model.covariances[i] + (1 - share) * model.covariances[j]
            whiten = np.linalg.inv(np.linalg.cholesky(pooled + ridge))
            pair_dist = np.sqrt(np.sum(np.einsum("pij,pj->pi", whiten, delta) ** 2, axis=1))
        close = np.flatnonzero(pair_dist < self.merge_distance)
        close = close[np.argsort(pair_dist[close], kind="stable")][: self.max_merges]
        merged: set[int] = set()
        new_centres, new_covariances = [], []
        for p in close:
            a, b = int(i[p]), int(j[p])
            if a in merged or b in merged:
                continue
            merged |= {a, b}
            history.append(_event(iteration, "merge", model.centres[[a, b]], pair_dist[p]))
            wa, wb = weight[a], weight[b]
            total = wa + wb
            centre = (wa * model.centres[a] + wb * model.centres[b]) / total
            d = model.centres[a] - model.centres[b]
            covariance = (wa * model.covariances[a] + wb * model.covariances[b]) / total + (
                wa * wb / total**2
            ) * np.outer(d, d)
            new_centres.append(centre)
            new_covariances.append(covariance)
        if not merged:
            return model, False
        rest = [c for c in range(n) if c not in merged]
        centres = np.concatenate([model.centres[rest], np.array(new_centres)])
        covariances = np.concatenate([model.covariances[rest], np.array(new_covariances)])
        return _Model(centres, covariances), True

    # -- checks ------------------------------------------------------------------------------

    def _better(self, run: _Run, best: _Run) -> bool:
        def key(r: _Run) -> tuple[int, float]:
            return abs(len(r.model.centres) - self.n_clusters), r.objective

        return key(run) < key(best)

    def _n_runs(self) -> int:
        if not isinstance(self.init, str):
            return 1
        return _AUTO_N_INIT if self.n_init == "auto" else int(self.n_init)

    def _validate(self, X: ArrayLike, *, reset: bool) -> np.ndarray:
        try:
            X = validate_data(self, X, reset=reset, dtype=np.float64, ensure_all_finite=False)
        except ValueError as error:
            # One line, without the repr of the offending array that scikit-learn includes.
            lines = [ln for ln in str(error).splitlines() if not ln.startswith("array=")]
            raise UsageError("ISODATA: " + " ".join(ln.strip() for ln in lines)) from None
        if not np.isfinite(X).all():
            raise UsageError("ISODATA: X contains NaN or infinite values; it needs finite points")
        return X

    def _initial_centres(self, n_features: int) -> np.ndarray | None:
        if isinstance(self.init, str):
            if self.init != "random":
                raise UsageError(f"ISODATA: init must be 'random' or an array, not {self.init!r}")
            return None
        centres = np.asarray(self.init, dtype=np.float64)
        if centres.ndim != 2 or centres.shape[0] < 1 or centres.shape[1] != n_features:
            raise UsageError(
                f"ISODATA: init must have shape (m >= 1, {n_features}), not {centres.shape}"
            )
        if not np.isfinite(centres).all():
            raise UsageError("ISODATA: init contains NaN or infinite values")
        return centres

    def _check_params(self) -> None:
        def integer(name: str, low: int) -> None:
            value = getattr(self, name)
            if not isinstance(value, numbers.Integral) or isinstance(value, bool) or value < low:
                raise UsageError(f"ISODATA: {name} must be an integer >= {low}, not {value!r}")

        integer("n_clusters", 1)
        integer("min_cluster_size", 1)
        integer("max_merges", 0)
        integer("max_iter", 1)
        if self.n_init != "auto":
            integer("n_init", 1)
        if self.distance not in DISTANCES:
            raise UsageError(
                f"ISODATA: distance must be one of {', '.join(DISTANCES)}, not {self.distance!r}"
            )
        checks = [
            ("split_factor", self.split_factor, lambda v: 0 < v <= 1, "in (0, 1]"),
            ("merge_distance", self.merge_distance, lambda v: v >= 0, ">= 0"),
            ("reg_covar", self.reg_covar, lambda v: v > 0, "> 0"),
        ]
        if self.split_std is not None:
            checks.append(("split_std", self.split_std, lambda v: v >= 0, ">= 0 or None"))
        for name, value, ok, what in checks:
            if not isinstance(value, numbers.Real) or not np.isfinite(value) or not ok(value):
                raise UsageError(f"ISODATA: {name} must be a number {what}, not {value!r}")


# -- numerics ---------------------------------------------------------------------------------


def _costs(
    X: np.ndarray, centres: np.ndarray, covariances: np.ndarray, distance: str
) -> np.ndarray:
    """``(n, m)`` assignment costs; ``covariances`` positive definite unless ``"euclidean"``."""
    d = X.shape[1]
    # Feature by feature on (n, m) arrays: the fastest layout for the few features clustered.
    diff = [X[:, [a]] - centres[None, :, a] for a in range(d)]
    if distance == "euclidean":
        return np.sqrt(sum(da**2 for da in diff))
    chol = np.linalg.cholesky(covariances)
    whiten = np.linalg.inv(chol)  # lower triangular; |L^-1 (x - z)|^2 is the squared distance.
    squared = sum(sum(whiten[:, a, b] * diff[b] for b in range(a + 1)) ** 2 for a in range(d))
    if distance == "mahalanobis_plain":
        return np.sqrt(squared)
    # The log-volume term stops a wide cluster from taking its narrower neighbours' points.
    log_det = 2.0 * np.sum(np.log(np.diagonal(chol, axis1=1, axis2=2)), axis=1)
    return squared + log_det + X.shape[1] * np.log(2.0 * np.pi)


def _moments(
    X: np.ndarray, w: np.ndarray, labels: np.ndarray, m: int
) -> tuple[_Model, np.ndarray, np.ndarray]:
    """Weighted means and covariances of the ``m`` clusters, their weights and member counts."""

    # Sums by bincount rather than matrix products: BLAS threads only contend at these sizes.
    def per_cluster(values: np.ndarray) -> np.ndarray:
        return np.bincount(labels, weights=values, minlength=m)

    weight = per_cluster(w)
    d = X.shape[1]
    centres = np.column_stack([per_cluster(w * X[:, a]) for a in range(d)]) / weight[:, None]
    wdiff = w[:, None] * (X - centres[labels])
    diff = X - centres[labels]
    covariances = np.empty((m, d, d))
    for a in range(d):
        for b in range(a, d):
            covariances[:, a, b] = covariances[:, b, a] = per_cluster(wdiff[:, a] * diff[:, b])
    covariances /= weight[:, None, None]
    counts = np.bincount(labels[w > 0], minlength=m)
    return _Model(centres, covariances), weight, counts


def _weighted_covariance(X: np.ndarray, w: np.ndarray) -> np.ndarray:
    diff = X - np.average(X, axis=0, weights=w)
    return (w[:, None] * diff).T @ diff / np.sum(w)


def _feature_scale(X: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Each feature's weighted variance, 1 where it is 0 (any positive scale does there)."""
    variance = np.diagonal(_weighted_covariance(X, w)).copy()
    variance[variance <= 0] = 1.0
    return variance


def _sample_weight(sample_weight: ArrayLike | None, n: int) -> np.ndarray:
    if sample_weight is None:
        return np.ones(n)
    w = np.asarray(sample_weight, dtype=np.float64)
    if w.shape != (n,):
        raise UsageError(f"ISODATA: sample_weight must have shape ({n},), not {w.shape}")
    if not np.isfinite(w).all() or (w < 0).any() or not (w > 0).any():
        raise UsageError("ISODATA: sample_weight must be finite, non-negative and not all zero")
    return w


def _generator(
    random_state: int | np.random.Generator | np.random.RandomState | None,
) -> np.random.Generator:
    if isinstance(random_state, np.random.Generator):
        return random_state
    if isinstance(random_state, np.random.RandomState):
        return np.random.default_rng(random_state.randint(2**31))
    if random_state is None or isinstance(random_state, numbers.Integral):
        return np.random.default_rng(random_state)
    raise UsageError(
        f"ISODATA: random_state must be an int, a Generator or None, not {random_state!r}"
    )


def _event(iteration: int, kind: str, centres: np.ndarray, value: float) -> ClusterEvent:
    return ClusterEvent(iteration, kind, tuple(tuple(map(float, z)) for z in centres), float(value))
