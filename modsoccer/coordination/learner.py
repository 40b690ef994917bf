"""Coordinators in ``shoot_avoid``: their settings, the environment they act in, evaluating
their greedy policy, and what a learning coordinator learns (built by name, with its learning
loop, in :mod:`modsoccer.coordination.factory`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from modsoccer.behaviours.evaluation import evaluate_policy
from modsoccer.behaviours.spec import space_spec, state_settings
from modsoccer.control.macro import MacroEnv, MacroSettings
from modsoccer.coordination.base import Coordinator, ModuleTables
from modsoccer.coordination.methods import ALL_METHODS
from modsoccer.coordination.modular import ModularSettings
from modsoccer.coordination.switching import SwitchingSettings
from modsoccer.errors import UsageError
from modsoccer.hidden.refine import HiddenStates, HiddenStateSettings, table_policy
from modsoccer.learning.loop import Learner, LoopSettings, Seeds
from modsoccer.learning.qtable import QTable
from modsoccer.perception import profiles
from modsoccer.perception.switch import (
    check_perception,
    check_profile,
    keeper_changes,
    open_env,
    randomise_changes,
    world_changes,
)
from modsoccer.states import reads_lines, shoot_avoid_space
from modsoccer.world.actions import ACTIONS


@dataclass(frozen=True)
class CoordinationSettings(LoopSettings):
    """A coordinator in ``shoot_avoid``: how it is built, evaluated and (if it learns) learns.

    The fields of :class:`~modsoccer.learning.loop.LoopSettings`, with a coordinator's
    defaults: exploration is *conservative* (the paper's word, section 2.2(c)): 0.1 at the
    start, since the modules' values already act sensibly almost everywhere, down to 0; and:

    Attributes:
        method: One of :data:`~modsoccer.coordination.methods.ALL_METHODS`.
        perception: ``projected`` or ``camera``.
        episode_seconds: ``shoot_avoid``'s episode time limit.
        gamma: The discount of re-learning (per macro-action, as the modules').
        macro: When a macro-action ends.
        switching: The situations of the two switching methods.
        modular: How modular learning divides the space and discounts in ``S_rl``.
        hidden: Hidden-state detection and splitting while learning (off by default).
        keeper: Changes to the keeper's :class:`~modsoccer.tasks.KeeperSettings` in
            ``shoot_avoid`` (``{"view_range": 1.5}``); empty: the task's own keeper. The
            modules should have learned against the same keeper.
        world: Changes to ``shoot_avoid``'s :class:`~modsoccer.tasks.TaskSettings` (dotted
            names, :func:`~modsoccer.perception.switch.world_settings`); empty: its own.
        randomise: Domain randomisation of the learning episodes (issue 24): perturbation ->
            ``[low, high]`` (:mod:`modsoccer.perception.profiles`), drawn per episode; with
            ``projected`` perception only those it can take (the world's, the camera's pose
            and field of view, latency). The curve's and the held-out evaluations are not
            randomised. Empty: none.
    """

    steps: int = 300_000
    epsilon_start: float = 0.1
    epsilon_end: float = 0.0
    epsilon_decay_steps: int = 240_000
    eval_every: int = 25_000
    eval_episodes: int = 40
    checkpoint_every: int = 25_000
    method: str = "relearning"
    perception: str = "projected"
    episode_seconds: float = 60.0
    gamma: float = 0.9
    macro: MacroSettings = field(default_factory=MacroSettings)
    switching: SwitchingSettings = field(default_factory=SwitchingSettings)
    modular: ModularSettings = field(default_factory=ModularSettings)
    hidden: HiddenStateSettings = field(default_factory=HiddenStateSettings)
    keeper: dict[str, Any] = field(default_factory=dict)
    world: dict[str, Any] = field(default_factory=dict)
    randomise: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "keeper", keeper_changes(self.keeper))
        object.__setattr__(self, "world", world_changes(self.world))
        # Checked and typed, as a run records it: an unknown name is refused here.
        object.__setattr__(self, "randomise", randomise_changes(self.randomise))

    def check(self) -> None:  # noqa: D102
        super().check()
        if self.method not in ALL_METHODS:
            raise UsageError(
                f"unknown method {self.method!r}: choose one of {', '.join(ALL_METHODS)}"
            )

        check_perception(self.perception)
        check_profile(self.perception, profiles.from_ranges(self.randomise))


def composite_env(
    seed: int,
    perception: str,
    episode_seconds: float,
    macro: MacroSettings | None = None,
    keeper: dict | None = None,
    states: dict | None = None,
    world: dict | None = None,
    profile: str | None = None,
    vision: str = "fixed",
):
    """``shoot_avoid`` seen through the composite state space (of the default state settings
    with ``states``' changes: the shooter run's), one macro-action a step, in the reality-gap
    ``profile`` (:func:`~modsoccer.perception.switch.open_env`) seen by ``vision``.
    """
    space = shoot_avoid_space(state_settings(states))
    env, perceive = open_env(
        "shoot_avoid",
        seed,
        perception,
        keeper=keeper,
        time_limit=episode_seconds,
        lines=reads_lines(space),
        world=world,
        profile=profile,
        vision=vision,
    )
    return MacroEnv(env, perceive, space, macro)


class Evaluator:
    """Greedy evaluation of composite tables in ``shoot_avoid``: one environment, re-seeded
    for every evaluation, so that every call with one seed sees the same episodes.
    """

    def __init__(
        self,
        perception: str,
        episode_seconds: float,
        macro: MacroSettings,
        keeper: dict | None = None,
        states: dict | None = None,
        world: dict | None = None,
        profile: str | None = None,
        vision: str = "fixed",
    ) -> None:
        self.perception, self.episode_seconds, self.macro = perception, episode_seconds, macro
        self.keeper, self.states, self.world = keeper, states, world
        self.profile, self.vision = profile, vision
        self._env = None

    @classmethod
    def of(
        cls,
        settings: CoordinationSettings,
        modules: ModuleTables,
        profile: str | None = None,
        vision: str = "fixed",
    ) -> Evaluator:
        """The evaluator of ``settings``' perception, episodes, macro-actions and keeper, in
        the composite space of ``modules``; in a reality-gap ``profile`` other than clean, or
        with another ``vision``, through the camera whatever ``settings`` say (the projected
        path has no image to perturb).
        """
        clean = profiles.profile(profile).clean and vision == "fixed"
        return cls(
            settings.perception if clean else "camera",
            settings.episode_seconds,
            settings.macro,
            settings.keeper,
            modules.states,
            settings.world,
            profile,
            vision,
        )

    def __call__(
        self,
        table: np.ndarray | QTable,
        episodes: int,
        seed: int,
        context: dict | None = None,
        occupancy: bool = False,
        per_episode: bool = False,
    ) -> dict:
        """Table 1's metrics of the greedy policy of ``table`` on ``episodes`` of ``seed``
        (through the mapper in ``context`` for a table whose hidden states were split); with
        ``per_episode``, each episode's outcome too (:func:`evaluate_policy`).
        """
        if self._env is None:
            self._env = composite_env(
                seed,
                self.perception,
                self.episode_seconds,
                self.macro,
                self.keeper,
                self.states,
                self.world,
                self.profile,
                self.vision,
            )
        self._env.env.random_state.seed(seed)
        if isinstance(table, np.ndarray):
            table = QTable.from_values(table)
        policy = table_policy(table, context=context)
        return evaluate_policy(self._env, policy, episodes, occupancy, per_episode)


class CoordinationLearner(Learner):
    """What a learning coordinator learns: its table over the composite space, learned in
    ``shoot_avoid`` where :meth:`Coordinator.learns` says, acting greedily (no exploration)
    elsewhere.

    Args:
        coordinator: Re-learning or modular learning.
        settings: The run's settings.
        seeds: The run's seeds.
        gamma: The update's discount (with ``settings.discount_mode``).
    """

    def __init__(
        self,
        coordinator: Coordinator,
        settings: CoordinationSettings,
        seeds: Seeds,
        gamma: float,
    ) -> None:
        self.coordinator = coordinator
        self.settings = settings
        self.name = coordinator.name
        self.gamma = gamma
        self.macro = composite_env(
            seeds.env,
            settings.perception,
            settings.episode_seconds,
            settings.macro,
            settings.keeper,
            coordinator.modules.states,
            settings.world,
            profiles.from_ranges(settings.randomise),
        )
        h = settings.hidden
        self.q = QTable.from_values(coordinator.table(), history=h.history if h.enabled else 0)
        # A list of bools: indexed once per macro-action, faster than a numpy array.
        self._base_learns = coordinator.learns()
        self._learns = self._base_learns.tolist()
        if h.enabled:
            space = self.macro.space
            self.hidden = HiddenStates(h, space.n, self.q.n_actions, space.describe, ACTIONS)
        self._evaluate = Evaluator.of(settings, coordinator.modules)

    def spec(self) -> dict:  # noqa: D102

        return space_spec(self.macro.space)

    def learns(self, s: int) -> bool:  # noqa: D102
        return self._learns[s]

    def epsilon(self, s: int, epsilon: float) -> float:
        """Explore only where it learns: elsewhere a module's greedy policy acts."""
        return epsilon if self._learns[s] else 0.0

    def evaluate(  # noqa: D102
        self, q: QTable, episodes: int, seed: int, context: dict | None = None
    ) -> dict:
        if context is None and self.hidden is not None:
            context = self.snapshot()
        return self._evaluate(q, episodes, seed, context, occupancy=True)

    def grew(self, splits: list[dict]) -> None:
        """A split row's sub-states learn where it did (its area is theirs)."""
        for split in splits:
            self._learns += [self._learns[split["row"]]] * len(split["new_rows"])

    def restore_state(self, arrays: dict[str, np.ndarray]) -> None:  # noqa: D102
        if self.hidden is not None:
            self._learns = self._base_learns[self.hidden.base_states()].tolist()

    def score(self, metrics: dict) -> float:
        """Success of shooting."""
        return float(metrics["success_pct"])

    def record(self) -> dict:  # noqa: D102
        return {
            **self.coordinator.record(),
            "states_learned": int(self._base_learns.sum()),
            "states_total": len(self._base_learns),
            "gamma": self.gamma,
        }
