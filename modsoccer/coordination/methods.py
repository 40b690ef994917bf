"""The names of the coordination methods, defined once: Table 1's six, in its order, then the
methods later work built for the same problem (issue 22).
"""

from modsoccer.errors import UsageError

FIXED = ("only_shooting", "summation", "avoidance_switching", "shooting_switching")
"""The methods that coordinate the modules by a fixed rule: nothing to learn."""

LEARNERS = ("relearning", "modular")
"""The methods that learn the coordination (re-learning, eq. 4; modular learning, section 3)."""

METHODS = (*FIXED, *LEARNERS)
"""The paper's six methods, in Table 1's order."""

LATER_FIXED = ("top_q", "min_unhappiness", "negotiated_w")
"""Later fixed rules: Top-Q (W = Q), minimise the worst unhappiness, negotiated W-learning
(Humphrys 1997)."""

LATER_LEARNERS = ("w_learning", "q_decomposition", "decomposed_relearning")
"""Later learners: W-learning (Humphrys 1995), Q-decomposition (Russell and Zimdars 2003),
decomposed re-learning (Laroche et al. 2017; Juozapaitis et al. 2019)."""

LATER = (*LATER_FIXED, *LATER_LEARNERS)
"""The later methods, in their table's order."""

ALL_FIXED = (*FIXED, *LATER_FIXED)
"""Every fixed method."""

ALL_LEARNERS = (*LEARNERS, *LATER_LEARNERS)
"""Every learning method."""

ALL_METHODS = (*METHODS, *LATER)
"""Every coordination method: the paper's six, then the later ones."""


def select_methods(spec: str | list | tuple) -> tuple[str, ...]:
    """The methods a ``--methods`` value names: ``paper`` (the six), ``all``, or names
    separated by commas (or a list of names), in :data:`ALL_METHODS`' order.

    Raises:
        UsageError: An unknown name, or none.
    """
    if isinstance(spec, str):
        if spec == "paper":
            return METHODS
        if spec == "all":
            return ALL_METHODS
        spec = [name.strip() for name in spec.split(",") if name.strip()]
    names = list(spec)
    unknown = [name for name in names if name not in ALL_METHODS]
    if unknown or not names:
        raise UsageError(
            f"unknown methods {unknown}: choose paper, all, or names from {', '.join(ALL_METHODS)}"
        )
    return tuple(m for m in ALL_METHODS if m in names)


BASELINE_ALGORITHMS = ("dqn", "ppo")
"""The deep RL baselines' algorithms (Stable-Baselines3, issue 23)."""

BASELINE_OBSERVATIONS = ("state", "features", "pixels")
"""What a baseline sees: the factored state (one-hot), the percept's features, the camera."""

BASELINES = tuple(f"{a}_{o}" for o in BASELINE_OBSERVATIONS for a in BASELINE_ALGORITHMS)
"""The baselines as further methods of Table 1: ``<algorithm>_<observation>``."""


def select_baselines(spec: str | list | tuple) -> tuple[str, ...]:
    """The baselines a ``--baselines`` value names: ``all``, or names separated by commas (or
    a list), in :data:`BASELINES`' order; ``none`` or empty: none.

    Raises:
        UsageError: An unknown name.
    """
    if isinstance(spec, str):
        if spec == "all":
            return BASELINES
        spec = [] if spec == "none" else [n.strip() for n in spec.split(",") if n.strip()]
    unknown = [name for name in spec if name not in BASELINES]
    if unknown:
        raise UsageError(
            f"unknown baselines {unknown}: choose all, none, or names from {', '.join(BASELINES)}"
        )
    return tuple(b for b in BASELINES if b in spec)


DEVICES = ("auto", "cpu", "cuda")
"""torch's devices a baseline may name (``cuda:N`` too): ``auto`` takes a GPU where torch sees
one."""


def check_device(device: str) -> str:
    """``device`` if torch's device names allow it (:data:`DEVICES`, ``cuda:N``), else a
    one-line UsageError.
    """
    index = device.removeprefix("cuda:")
    if device in DEVICES or (device.startswith("cuda:") and index.isdigit()):
        return device
    raise UsageError(f"--device must be auto, cpu, cuda or cuda:N, got {device!r}")
