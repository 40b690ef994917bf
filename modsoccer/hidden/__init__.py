"""Hidden states (paper section 4): takes Q-value time series, gives the states whose ARMA
order betrays a hidden state, split into ``(s_prev, a_prev, s)``; simulator-free.

``select_order`` chooses the ARMA order of a series (the paper's AIC, BIC or a
likelihood-ratio test; a fast Hannan-Rissanen estimator or statsmodels' MLE);
``detect_hidden`` applies it to every recorded ``Q(s, a)`` series of a
:class:`~modsoccer.learning.qtable.QTable`; ``SuffixTreeMapper`` maps a learner's recent
history to table rows and splits hidden rows into ``(s_prev, a_prev, s)`` tuples, recursively;
``AliasedCorridor`` is a small aliased problem to show them working.
"""

from modsoccer.hidden.arma import simulate_arma
from modsoccer.hidden.corridor import (
    AliasedCorridor,
    CorridorLearning,
    CorridorRun,
    greedy_walk,
    learn_corridor,
)
from modsoccer.hidden.detection import (
    PREPARATIONS,
    DetectionSettings,
    HiddenState,
    detect_hidden,
    fit_orders,
    prepare_series,
)
from modsoccer.hidden.order import CRITERIA, ESTIMATORS, choose_order, paper_aic, select_order
from modsoccer.hidden.suffix import START, SuffixTreeMapper

__all__ = [
    "CRITERIA",
    "ESTIMATORS",
    "PREPARATIONS",
    "START",
    "AliasedCorridor",
    "CorridorLearning",
    "CorridorRun",
    "DetectionSettings",
    "HiddenState",
    "SuffixTreeMapper",
    "choose_order",
    "detect_hidden",
    "fit_orders",
    "greedy_walk",
    "learn_corridor",
    "paper_aic",
    "prepare_series",
    "select_order",
    "simulate_arma",
]
