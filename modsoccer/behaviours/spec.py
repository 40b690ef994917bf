"""The two behaviours learned separately (paper, section 5): what each module sees, in which
task it learns, and how it discounts.

Discounts: shooting uses the paper's 0.9. The paper prints "-0.1" for avoiding, which is no
discount (a discount lies in [0, 1]); we use 0.9 for avoiding too. A collision is foreseeable
several actions ahead (the keeper closes at 0.3 m/s), so the avoider needs a horizon of some
ten actions, not a myopic 0.1; and one gamma for both keeps the two modules' values on the
same time scale, which summation (eq. 2) and the modular learner's comparisons assume.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from modsoccer import states
from modsoccer.config import override
from modsoccer.control.macro import MacroEnv
from modsoccer.perception.switch import check_perception, open_env
from modsoccer.states import reads_lines

LEGACY_STATES: dict[str, Any] = {"shooting": "ball_goal"}
"""The state settings of a shooter's run made before its ``states`` were recorded (before
issue 21): the 319-state ball x goal space, which was the only one."""


@dataclass(frozen=True)
class ModuleSpec:
    """One behaviour module.

    Attributes:
        name: ``shoot`` or ``avoid``.
        task: The task it learns in.
        gamma: Its discount factor.
        space: Name of its state space in :mod:`modsoccer.states`.
        success_event: The event that ends an episode well (``scored``), or ``None``.
        episode_seconds: Episode time limit when learning and evaluating. Avoiding episodes
            are long (120 s): steps to collision is censored at the episode's length, and a
            good avoider must have room to be several times better than a random one.
    """

    name: str
    task: str
    gamma: float
    space: str
    success_event: str | None
    episode_seconds: float


MODULES: dict[str, ModuleSpec] = {
    "shoot": ModuleSpec("shoot", "shoot", 0.9, "ShootingSpace", "scored", 30.0),
    "avoid": ModuleSpec("avoid", "avoid", 0.9, "AvoidingSpace", None, 120.0),
}


def state_settings(changes: Mapping[str, Any] | None) -> states.StateSettings:
    """:class:`modsoccer.states.StateSettings` with ``changes`` (field -> value, as a run's
    ``states`` table holds them) applied to its defaults.

    Raises:
        UsageError: An unknown field, or a value of the wrong type or out of range, in one
            line.
    """
    return override(states.StateSettings(), dict(changes or {}), "states.")


def state_changes(changes: Mapping[str, Any] | None) -> dict[str, Any]:
    """``changes`` to the state settings checked and typed (``{"line_near": "0.7"}`` from the
    command line becomes ``{"line_near": 0.7}``), so that a run records what its states were.
    """
    if not changes:
        return {}
    settings = state_settings(changes)
    return {name: getattr(settings, name) for name in changes}


def run_states(settings: Mapping[str, Any]) -> dict[str, Any]:
    """The state changes of a module run from its recorded settings (``run.json``): a
    shooter's run that recorded none predates them and had the 319-state space.
    """
    if "states" in settings:
        return dict(settings["states"])
    return dict(LEGACY_STATES) if settings.get("module") == "shoot" else {}


def make_space(spec: ModuleSpec, changes: Mapping[str, Any] | None = None):
    """A fresh state space (with its own lost-side memory) for ``spec``, with ``changes`` to
    the default state settings (a run's ``states``).
    """
    return getattr(states, spec.space)(state_settings(changes))


LINE_SETTINGS = ("line_near", "line_margin")
"""The state settings only a space with a line image reads."""


def space_spec(space) -> dict:
    """A JSON-ready description of a state space, stored in checkpoints to refuse a mismatch."""
    from dataclasses import asdict, is_dataclass

    out = {"space": type(space).__name__, "n": int(space.n)}
    settings = getattr(space, "settings", None)
    if is_dataclass(settings):
        recorded = asdict(settings)
        # The settings of the line image came with it (issue 21): a space that reads no lines
        # records none of them, and the 319-state space not its name, so that runs made
        # before they existed (the avoiders, the old shooters) still resume.
        if not reads_lines(space):
            for name in LINE_SETTINGS:
                recorded.pop(name, None)
            if recorded.get("shooting") == LEGACY_STATES["shooting"] or not isinstance(
                space, states.ShootingSpace
            ):
                recorded.pop("shooting", None)
        out["settings"] = recorded
    return out


def module_env(
    spec: ModuleSpec,
    seed: int | None,
    perception: str,
    episode_seconds: float | None = None,
    macro=None,
    keeper: dict | None = None,
    states: Mapping[str, Any] | None = None,
    world: Mapping[str, Any] | None = None,
    profile: str | None = None,
    vision: str = "fixed",
):
    """The module's task seen through its state space, one macro-action a step.

    Args:
        spec: The module.
        seed: The environment's seed.
        perception: ``camera`` or ``projected``.
        episode_seconds: Episode time limit; ``None`` for the module's own.
        macro: :class:`modsoccer.control.macro.MacroSettings`, or ``None`` for the defaults.
        keeper: Changes to the keeper's settings (a run's ``keeper``).
        states: Changes to the state settings (a run's ``states``), e.g.
            ``{"shooting": "ball_goal"}``.
        world: Changes to the task's settings (a run's ``world``).
        profile: A reality-gap profile (:mod:`modsoccer.perception.profiles`).
        vision: ``fixed``, ``adaptive`` or ``calibrated`` colour thresholds (camera perception).

    Returns:
        A :class:`modsoccer.control.macro.MacroEnv` with a fresh state space.
    """
    space = make_space(spec, states)
    env, perceive = open_env(
        spec.task,
        seed,
        check_perception(perception),
        keeper=keeper,
        world=world,
        lines=reads_lines(space),
        time_limit=episode_seconds or spec.episode_seconds,
        profile=profile,
        vision=vision,
    )
    return MacroEnv(env, perceive, space, macro)
