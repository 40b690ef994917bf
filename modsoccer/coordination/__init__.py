"""Coordination (paper, sections 2.2 and 3): takes the two modules' Q tables, gives one action
in ``shoot_avoid``'s composite state, by the method named in :data:`METHODS`.

One file a method: ``only_shooting``, ``summation`` (eq. 2), ``switching`` (eq. 3, both
priorities), ``relearning`` (eq. 4) and ``modular`` (section 3), which clusters the composite
state space with :class:`ISODATA`. Each is a :class:`Coordinator`: a table of action values over
the composite space whose greedy policy acts; the two that learn do so through the one
learning loop (:func:`learning_loop`).
"""

from modsoccer.coordination.base import Coordinator, ModuleTables
from modsoccer.coordination.factory import build, learning_loop
from modsoccer.coordination.learner import CoordinationSettings, Evaluator, composite_env
from modsoccer.coordination.methods import FIXED, LEARNERS, METHODS
from modsoccer.coordination.modular import Modular, ModularSettings
from modsoccer.coordination.switching import SwitchingSettings

__all__ = [
    "FIXED",
    "ISODATA",
    "LEARNERS",
    "METHODS",
    "CoordinationSettings",
    "Coordinator",
    "Evaluator",
    "Modular",
    "ModularSettings",
    "ModuleTables",
    "SwitchingSettings",
    "build",
    "composite_env",
    "learning_loop",
]


def __getattr__(name: str):
    """:class:`ISODATA` on first use (PEP 562): it is a scikit-learn estimator, and
    scikit-learn's import would cost every process that coordinates seconds of CPU.
    """
    if name == "ISODATA":
        from modsoccer.coordination.isodata import ISODATA  # noqa: PLC0415

        return ISODATA
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
