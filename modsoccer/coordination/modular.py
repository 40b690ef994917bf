"""Modular reinforcement learning (paper, section 3): learn only where the modules compete.

**Kernel states** (eqs. 5, 6). Module ``i``'s kernel is the composite state where module ``i``
is at its most engaged and every other module at its least:

    s_i = argmax_{s_i} q_i(s_i),     s_j = argmin_{s_j} q_j(s_j) for all j != i,

with ``q_i(s_i) = max_a Q_i(s_i, a)``. The paper's modules both earn rewards, so a module's
``q_max`` is high where its behaviour matters and near 0 where it is idle. Our avoider earns
only penalties: its ``q_max`` is at most 0, near 0 where the keeper is harmless and most
negative where a collision is near. Read literally, eq. 6 would put the shooting kernel where
the keeper is most dangerous. What the equations mean is engagement, the size of what is at
stake, so they are applied to the sign-normalised values

    u_i(s_i) = sigma_i q_i(s_i),   sigma_i = +1 for a module of rewards (shoot),
                                              -1 for a module of penalties (avoid).

Then the shooting kernel is "ball and goal in the shooter's best state, keeper harmless" and
the avoiding kernel "keeper at its most dangerous, shooting at its lowest", as the paper's
Fig. 7 shows them (``measure="max"``).

**Engagement is what the module's choice is worth** (``measure="advantage"``, the default):
``u_i(s_i) = q_i(s_i) - mean_b Q_i(s_i, b)``, no sign to normalise. The paper's modules are
idle at value 0: a shooter far from any goal and a myopic avoider (its printed discount is
"-0.1") away from the keeper have ``q_max`` near 0 *and* all actions alike, so there ``q_max``
and the spread of the actions say the same. Our avoider discounts by 0.9 (``behaviours.spec``):
its ``q_max`` is the collisions it expects whatever it does, lowest of all where the keeper is
lost from view (run 0: -0.25 lost against -0.21 for the keeper large in front), where its
actions are nearly alike (``q_max - mean`` 0.04-0.06 against 0.13-0.16). By ``q_max`` the
lost keeper is the avoider's most engaged state, and the areas cover the field wherever the
keeper is out of view (Fig. 7 (d): 47-59 % re-learning where the paper draws almost only
shooting); by the advantage the avoider is engaged where the keeper is near and seen, as the
paper's Fig. 7 draws it.

**Areas.** Every composite state ``s = (s1, s2)`` becomes the vector ``(u_shoot(s1),
u_avoid(s2))``. The paper names two areas of "no more learning", one per module, where "one of
the learned behaviours is directly applicable", and a re-learning area "where learning is
necessary due to the competition of multiple behaviours"; its Fig. 7 draws the avoider's area
and the re-learning area around keeper and ball, and "the rest is the no more learning area for
shooting". Each module is either engaged or idle, so the composite space has four corners, and
the kernels (eqs. 5, 6) are two of them. The default rule (``rule="engagement"``) starts
ISODATA (:class:`~modsoccer.coordination.isodata.ISODATA`, Mahalanobis distance) from all four:

- the shooting kernel (shooting engaged, avoiding idle): its cluster is ``S_shoot``;
- the avoiding kernel (avoiding engaged, shooting idle): its cluster is ``S_avoid``;
- both modules at their most engaged: its cluster is where they compete, ``S_rl``;
- both at their least engaged: nothing is at stake, and the shooter, whose task it is, acts
  there ("the rest"): ``S_shoot``.

A cluster ISODATA splits off (``n_clusters > 4``) takes the area of the nearest of these. A
state of ``S_shoot`` or ``S_avoid`` about as near a competition cluster as its own (costs
within ``competition_margin``) re-learns too. Started from the two kernels alone (the earlier
rule, ``rule="kernels"``: the kernels' clusters are the modules' areas, every further cluster
and the band between the two kernels re-learn), ISODATA cannot tell "both engaged" from
"neither": both corners lie as far from either kernel. On the shipped modules its clusters
split the shooting values alone, every cluster holding all 11 keeper states, so the avoider's
area was "shooting idle", whatever the keeper (docs/decisions.md, "Modular learning's areas
against Fig. 7"). The areas are exclusive and cover the space.

**Learning** happens only in ``S_rl``, by Q-learning from the summed values (eq. 4). Rows of
``S_i`` hold module ``i``'s values, fixed: a macro-action from ``S_rl`` into ``S_i`` bootstraps
on them.

**Values at the border** (eq. 7, garbled in the text; Fig. 4 missing). Module values count
*their own* actions: the shooter's ``Q = 0.9^n`` for ``n`` shooting macro-actions to the goal.
In the composite space macro-actions are shorter (any change of the keeper's state ends one),
so discounting each of them by 0.9 discounts a second of driving more inside ``S_rl`` than the
modules did outside it. Fig. 3's failure follows: from C (re-learning) the robot prefers B
(middle) to A (near) when ``gamma_c^m q_near < gamma_c^n q_middle`` for the ``m > n`` short
actions it takes to reach A. The values agree on both sides of the border if both count the
same thing: physical steps. With ``steps(i, s)``, the primitives module ``i``'s greedy policy
takes from ``s`` to its goal (:func:`~modsoccer.behaviours.evaluation.steps_to_goal`), a
module value is ``q_i(s) = gamma_c^steps(i, s)`` for the per-primitive discount

    ln gamma_c = sum_s w_s steps(i, s) ln q_i(s) / sum_s w_s steps(i, s)^2,

the least-squares fit through the origin of ``ln q`` against steps (weighted by how often the
rollouts saw ``s``), clipped to at most 1 (the paper: "if gamma_c >= 1, adjusted to about
1.0"). Inside ``S_rl`` a macro-action of ``k`` primitives is then discounted by
``gamma_c^k``: a value crossing the border means "reward, discounted by the physical steps to
it" on both sides, and C's value through A exceeds its value through B whenever A is nearer
the goal in time. :func:`border_discount` computes ``gamma_c``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from modsoccer.behaviours.evaluation import steps_to_goal_counts
from modsoccer.behaviours.spec import MODULES, module_env
from modsoccer.coordination.base import Coordinator, ModuleTables
from modsoccer.errors import UsageError
from modsoccer.learning.greedy import greedy_policy

if TYPE_CHECKING:
    from modsoccer.coordination.isodata import ISODATA

SHOOT, AVOID, RELEARN = 0, 1, 2
AREA_NAMES = ("shoot", "avoid", "relearn")
SIGNS = {"shoot": 1.0, "avoid": -1.0}  # sigma_i: rewards (+1) or penalties (-1)
AREA_RULES = ("engagement", "kernels")
MEASURES = ("max", "advantage")
START_NAMES = ("shoot", "avoid", "compete", "idle")  # the four corners ISODATA starts from


@dataclass(frozen=True)
class ModularSettings:
    """How the composite space is divided, and how values cross the border.

    Attributes:
        rule: How ISODATA's clusters become areas (the module docstring): ``engagement``
            (default) starts from the four corners, kernels, "both engaged" and "both idle",
            and hands "both idle" to the shooter; ``kernels`` (the rule before issue 21) starts
            from the two kernels only and re-learns in every further cluster.
        measure: A module's engagement in a state (:func:`module_engagement`): ``advantage``
            (default), ``q_max`` less the mean action value, what the module's choice is worth
            there; or ``max``, the sign-normalised ``q_max`` as the paper words it (the module
            docstring says why they differ here).
        n_clusters: ISODATA's desired number of clusters ``K``. ``engagement``: the four
            corners' clusters, and ``K - 4`` more split off them (fewer than 4 is 4: ISODATA
            never merges here). ``kernels``: the two kernels' clusters and ``K - 2``
            re-learning ones (that rule's default was 2).
        competition_margin: A state of a module's area whose cost (squared Mahalanobis
            distance plus log-volume, i.e. -2 log-likelihood) to a competing cluster exceeds
            its cost to its own by at most this re-learns: 1.0 means its own cluster is no
            more than e^0.5 = 1.65 times as likely. The competing cluster is the re-learning
            clusters' nearest (``engagement``) or the other kernel's (``kernels``). 0: no band.
        distance: ISODATA's distance (``mahalanobis``, as in the paper, or ``euclidean``).
        min_cluster_size: ISODATA's ``theta_N``: fewer member states and a cluster is dropped.
        merge_distance: ISODATA's ``theta_C``, in standard deviations (0: never merge).
        max_iter: ISODATA's iterations ``I``.
        random_state: Seeds ISODATA (its splits); the areas are a function of the modules'
            tables and these settings.
        border: ``gamma_c``: the re-learning area discounts per primitive by ``gamma_c``, so
            that values mean the same on both sides of the border (the module docstring);
            ``per_action``: it discounts each macro-action by the modules' gamma, as
            re-learning does (the paper's "inadequate discount", for comparison).
        gamma_c: ``gamma_c`` itself; ``None``: estimated from the shooter's values and
            ``steps(shoot, s)`` (:func:`border_discount`). A shooter that never scores gives
            no estimate, and then the area discounts per action.
        steps_episodes: Rollouts of the shooter's greedy policy that measure ``steps``.
    """

    rule: str = "engagement"
    measure: str = "advantage"
    n_clusters: int = 4
    competition_margin: float = 1.0
    distance: str = "mahalanobis"
    min_cluster_size: int = 1
    merge_distance: float = 0.0
    max_iter: int = 50
    random_state: int = 0
    border: str = "gamma_c"
    gamma_c: float | None = None
    steps_episodes: int = 100

    def __post_init__(self) -> None:
        if self.rule not in AREA_RULES:
            raise UsageError(f"rule must be one of {AREA_RULES}, got {self.rule!r}")
        if self.measure not in MEASURES:
            raise UsageError(f"measure must be one of {MEASURES}, got {self.measure!r}")
        if self.competition_margin < 0:
            raise UsageError(f"competition_margin must be >= 0, got {self.competition_margin}")
        if self.n_clusters < 2:
            raise UsageError(f"n_clusters must be at least 2 (the kernels'), got {self.n_clusters}")
        if self.border not in ("gamma_c", "per_action"):
            raise UsageError(f"border must be gamma_c or per_action, got {self.border!r}")
        if self.gamma_c is not None and not 0.0 < self.gamma_c <= 1.0:
            raise UsageError(f"gamma_c must be in (0, 1], got {self.gamma_c}")


def module_engagement(modules: ModuleTables, measure: str = "max") -> tuple[np.ndarray, np.ndarray]:
    """``(u_shoot, u_avoid)``: each module's engagement in each of its own states.

    Args:
        modules: The modules' tables.
        measure: ``max``: the sign-normalised ``q_max`` (the paper's "maximum action values");
            ``advantage``: ``q_max - mean_a Q``, what following the module's greedy action is
            worth over an arbitrary one (no sign to normalise).
    """
    if measure == "advantage":
        return tuple(q.max(axis=1) - q.mean(axis=1) for q in (modules.shoot, modules.avoid))
    return SIGNS["shoot"] * modules.shoot.max(axis=1), SIGNS["avoid"] * modules.avoid.max(axis=1)


def engagement(modules: ModuleTables, measure: str = "max") -> np.ndarray:
    """``(u_shoot(s1), u_avoid(s2))`` of every composite state, ``(n_states, 2)``."""
    u_shoot, u_avoid = module_engagement(modules, measure)
    s1, s2 = modules.parts
    return np.column_stack([u_shoot[s1], u_avoid[s2]])


def kernel_states(modules: ModuleTables, measure: str = "max") -> tuple[int, int]:
    """The shooting and the avoiding kernel states (eqs. 5, 6, sign-normalised), as composite
    indices. Ties go to the lowest index.
    """
    shoot, avoid, _, _ = corner_states(modules, measure)
    return shoot, avoid


def corner_states(modules: ModuleTables, measure: str = "max") -> tuple[int, int, int, int]:
    """The four corners of the engagement space, as composite indices, in
    :data:`START_NAMES`' order: the shooting kernel, the avoiding kernel (eqs. 5, 6), both
    modules at their most engaged, both at their least. Ties go to the lowest index.
    """
    u_shoot, u_avoid = module_engagement(modules, measure)
    n2 = modules.avoid.shape[0]
    hi1, lo1 = int(np.argmax(u_shoot)), int(np.argmin(u_shoot))
    hi2, lo2 = int(np.argmax(u_avoid)), int(np.argmin(u_avoid))
    return hi1 * n2 + lo2, lo1 * n2 + hi2, hi1 * n2 + hi2, lo1 * n2 + lo2


def _isodata(settings: ModularSettings, init: np.ndarray, n_clusters: int) -> ISODATA:
    # Imported here: ISODATA is a scikit-learn estimator, and scikit-learn's import (SciPy's
    # statistics and pandas with it) would cost every process that coordinates seconds of CPU.
    from modsoccer.coordination.isodata import ISODATA  # noqa: PLC0415

    return ISODATA(
        n_clusters=n_clusters,
        distance=settings.distance,
        init=init,
        min_cluster_size=settings.min_cluster_size,
        merge_distance=settings.merge_distance,
        max_iter=settings.max_iter,
        random_state=settings.random_state,
    )


def areas(modules: ModuleTables, settings: ModularSettings | None = None) -> np.ndarray:
    """Each composite state's area: :data:`SHOOT`, :data:`AVOID` or :data:`RELEARN`, by
    ``settings.rule`` (the module docstring).
    """
    settings = settings or ModularSettings()
    x = engagement(modules, settings.measure)
    if settings.rule == "kernels":
        return _kernel_areas(x, modules, settings)
    starts = x[list(corner_states(modules, settings.measure))]
    fit = _isodata(settings, starts, max(settings.n_clusters, len(starts))).fit(x)
    start_cluster = fit.predict(starts)
    # Coinciding corners (a module whose values are all equal) share a cluster: the kernels'
    # areas come first, as the paper makes them, then the competition, then "the rest".
    cluster_area: dict[int, int] = {}
    for c, area in zip(start_cluster[[0, 1, 2, 3]], (SHOOT, AVOID, RELEARN, SHOOT), strict=True):
        cluster_area.setdefault(int(c), area)
    costs = fit.transform(x)
    if len(cluster_area) < fit.n_clusters_:
        # Clusters split off a corner's take the area of the corner cluster nearest them.
        corners = np.array(sorted(cluster_area))
        centre_costs = fit.transform(fit.cluster_centers_)[:, corners]
        for c in range(fit.n_clusters_):
            cluster_area.setdefault(c, cluster_area[int(corners[np.argmin(centre_costs[c])])])
    label = np.array([cluster_area[c] for c in range(fit.n_clusters_)])
    out = label[fit.labels_]
    compete = np.flatnonzero(label == RELEARN)
    if settings.competition_margin > 0 and len(compete):
        own = costs[np.arange(len(x)), fit.labels_]
        near = costs[:, compete].min(axis=1) - own <= settings.competition_margin
        out[(out != RELEARN) & near] = RELEARN
    return out


def _kernel_areas(x: np.ndarray, modules: ModuleTables, settings: ModularSettings) -> np.ndarray:
    """The rule before issue 21: ISODATA from the two kernels; their clusters are the modules'
    areas, every other cluster re-learns, and so does the band between the kernels' clusters.
    """
    kernels = x[list(kernel_states(modules, settings.measure))]
    fit = _isodata(settings, kernels, settings.n_clusters).fit(x)
    shoot_cluster, avoid_cluster = fit.predict(kernels)
    out = np.full(modules.n_states, RELEARN)
    out[fit.labels_ == avoid_cluster] = AVOID
    # A fit that put both kernels in one cluster leaves the shooter that cluster.
    out[fit.labels_ == shoot_cluster] = SHOOT
    if shoot_cluster != avoid_cluster and settings.competition_margin > 0:
        costs = fit.transform(x)
        close = np.abs(costs[:, shoot_cluster] - costs[:, avoid_cluster])
        out[(out != RELEARN) & (close <= settings.competition_margin)] = RELEARN
    return out


def border_discount(
    values: np.ndarray, steps: np.ndarray, weights: np.ndarray | None = None
) -> float:
    """``gamma_c``: the per-primitive discount under which a module's values are discounted
    physical steps to its goal, ``q(s) ~ gamma_c ** steps(s)`` (least squares through the
    origin of ``ln q`` on ``steps``; see the module docstring), clipped to at most 1.

    Args:
        values: ``q_max`` of each state, ``(n,)``; only positive values carry information.
        steps: ``steps(i, s)``, NaN where unknown.
        weights: How much each state counts (rollout visits); uniform if ``None``.

    Raises:
        UsageError: No state has both a positive value and a known number of steps.
    """
    values, steps = np.asarray(values, float), np.asarray(steps, float)
    weights = np.ones_like(values) if weights is None else np.asarray(weights, float)
    ok = (values > 0) & np.isfinite(steps) & (steps > 0) & (weights > 0)
    if not ok.any():
        raise UsageError("no state with a positive value and known steps to the goal")
    w, n, q = weights[ok], steps[ok], np.log(values[ok])
    log_gamma = float(np.sum(w * n * q) / np.sum(w * n * n))
    return float(min(1.0, np.exp(log_gamma)))


class Modular(Coordinator):
    """Modular learning: the modules' policies in their areas, learning in ``S_rl`` only.

    Args:
        modules: The modules' tables.
        settings: How the areas are made.
        area: The areas, if already computed (:func:`areas`), e.g. restored with a run.
    """

    name = "modular"
    learns_online = True

    def __init__(
        self,
        modules: ModuleTables,
        settings: ModularSettings | None = None,
        area: np.ndarray | None = None,
    ) -> None:
        super().__init__(modules)
        self.settings = settings or ModularSettings()
        self.area = areas(modules, self.settings) if area is None else np.asarray(area)

    def table(self) -> np.ndarray:
        """``Q_shoot`` rows in ``S_shoot``, ``Q_avoid`` rows in ``S_avoid``, the summed values
        (eq. 4) in ``S_rl``.
        """
        area = self.area[:, None]
        return np.where(
            area == SHOOT,
            self.modules.shoot_rows(),
            np.where(area == AVOID, self.modules.avoid_rows(), self.modules.summed()),
        )

    def learns(self) -> np.ndarray:  # noqa: D102
        return self.area == RELEARN

    def record(self) -> dict:  # noqa: D102
        counts = np.bincount(self.area, minlength=3)
        corners = corner_states(self.modules, self.settings.measure)
        return {
            "method": self.name,
            "rule": self.settings.rule,
            "areas": {name: int(c) for name, c in zip(AREA_NAMES, counts, strict=True)},
            "kernels": {
                "shoot": self.modules.describe(corners[0]),
                "avoid": self.modules.describe(corners[1]),
            },
            "corners": {
                name: self.modules.describe(s) for name, s in zip(START_NAMES, corners, strict=True)
            },
        }


def measure_border_discount(
    modules: ModuleTables, seed: int, episodes: int, perception: str = "projected", macro=None
) -> tuple[float | None, np.ndarray, np.ndarray]:
    """``gamma_c`` from the shooter's values and ``steps(shoot, s)``, measured by ``episodes``
    rollouts of its greedy policy in its own task (``shoot``).

    Returns:
        ``(gamma_c, steps, counts)``: the discount (``None`` if no rollout scored),
        ``steps(shoot, s)`` of every shooting state (NaN where no rollout passed on its way to
        a goal) and how many decisions each mean is of.
    """
    env = module_env(MODULES["shoot"], seed, perception, None, macro, states=modules.states)
    steps, counts = steps_to_goal_counts(
        env, greedy_policy(modules.shoot), episodes, modules.shoot.shape[0]
    )
    try:
        gamma_c = border_discount(modules.shoot.max(axis=1), steps, counts)
    except UsageError:
        gamma_c = None
    return gamma_c, steps, counts
