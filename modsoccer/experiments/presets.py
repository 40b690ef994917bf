"""Experiment presets: TOML files (``presets/quick.toml``, ``presets/paper.toml``, or one of the
user's) read into a frozen :class:`ReproduceSettings`.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from modsoccer.coordination.methods import select_baselines, select_methods
from modsoccer.errors import UsageError
from modsoccer.perception import adaptive, profiles
from modsoccer.perception.switch import keeper_changes, world_changes

PRESETS = ("quick", "paper", "calibrated")


MODULE_SOURCES = ("shipped", "train", "shipped_shooter")
"""Where a preset's modules come from (:attr:`ReproduceSettings.modules`)."""

KEEPER_WORLD = (
    "collision_gap",
    "collision_rule",
    "collision_reward",
    "start.keeper_x",
    "start.keeper_y",
    "start.keeper_yaw_noise",
    "start.clearance",
)
"""The task settings only a task with a keeper reads: the shooter's (``shoot``) never does."""


@dataclass(frozen=True)
class ReproduceSettings:
    """What ``modsoccer reproduce`` runs.

    Attributes:
        name: The preset's name.
        seeds: How many runs (seeds ``0 .. seeds - 1``); the paper averages 10.
        modules: ``shipped`` (the package's module runs where it has one for the seed, trained
            here otherwise), ``train`` (every module trained from scratch) or
            ``shipped_shooter`` (the package's shooters, avoiders trained here: the shooter's
            task has no keeper, so a world that changes only the keeper and its collisions
            leaves the shooter's runs valid).
        eval_episodes: Held-out greedy episodes per method and run (Table 1's intervals
            narrow with them: docs/decisions.md, "Intervals and orderings").
        eval_seed: Their seed is ``eval_seed + run seed``: no learner ever sees them (learners'
            seeds are spawned from the run seed by ``SeedSequence``).
        convergence_tol_pct: The policy-settling rule of a sweep's ``convergence_steps``
            (``modsoccer sweep --config PRESET``): the first curve point after which the greedy
            policy never changes by more than this. Table 2 dates convergence by success
            instead (:func:`~modsoccer.experiments.statistics.final_level`).
        module: ``TrainSettings`` overrides per module (``{"avoid": {"eval_every": ...}}``),
            for modules trained here.
        coordination: ``CoordinationSettings`` overrides for every method.
        method: ``CoordinationSettings`` overrides per method, after ``coordination``.
        hidden_states: Also run re-learning and modular learning with hidden-state detection
            and splitting (``relearning_hidden``, ``modular_hidden``), for Table 3 and Fig. 8
            and the comparison with the plain learners.
        hidden: ``HiddenStateSettings`` overrides of those runs (``enabled`` is implied).
        keeper: Changes to the keeper's :class:`~modsoccer.tasks.KeeperSettings` (``{view_range
            = 1.5}``) for every module and method: the same world for all; its modules are
            trained (the shipped ones met the default keeper).
        world: Changes to the task's :class:`~modsoccer.tasks.TaskSettings` (dotted names:
            ``{collision_rule = "once", "start.keeper_x" = [0.8, 1.2]}``) for every module and
            method, like ``keeper``.
        methods: The coordination methods run: ``paper`` (the paper's six, the default),
            ``all`` (those and the later methods, issue 22), or a list of names (or one string
            of names separated by commas); stored as the tuple of names, in Table 1's order.
        baselines: The deep RL baselines run as further methods (issue 23, the optional
            extra ``modsoccer[baselines]``): none by default; ``all``, or names of
            :data:`~modsoccer.coordination.methods.BASELINES` (``dqn_state``, ...), as
            ``modsoccer reproduce --baselines`` chooses them.
        baseline_methods: The baselines ``--baselines`` without names runs.
        baseline: :class:`~modsoccer.baselines.settings.BaselineSettings` overrides of every
            baseline, and ``budget``: ``"parity"`` (what the modular pipeline spent in all:
            the modules' training and the coordination's) or primitives.
        learner_table: The learners' table that is evaluated: ``last`` (what learning ended
            with) or ``best`` (the best curve point's). ``last``: a best curve point is picked
            on 40 noisy episodes, and was often the table learning started from (quick preset,
            both runs of modular learning), which says nothing of learning.
        eval_world: The reality-gap profile of the held-out evaluations
            (:mod:`modsoccer.perception.profiles`): ``clean`` (the default) or, e.g., ``lab``
            or ``harsh``. Learning stays in the clean world (as the preset says); a profile
            other than clean evaluates with the camera (the projected path renders no image).
        eval_vision: The colour extraction of those evaluations: ``fixed``, ``adaptive`` or
            ``calibrated`` (:mod:`modsoccer.perception.adaptive`; not ``fixed``: with the
            camera).
    """

    name: str = "custom"
    seeds: int = 2
    modules: str = "shipped"
    eval_episodes: int = 100
    eval_seed: int = 900_000
    convergence_tol_pct: float = 2.0
    module: dict[str, dict] = field(default_factory=dict)
    coordination: dict[str, Any] = field(default_factory=dict)
    method: dict[str, dict] = field(default_factory=dict)
    hidden_states: bool = False
    hidden: dict[str, Any] = field(default_factory=dict)
    learner_table: str = "last"
    keeper: dict[str, Any] = field(default_factory=dict)
    world: dict[str, Any] = field(default_factory=dict)
    methods: tuple[str, ...] | str = "paper"
    eval_world: str = "clean"
    eval_vision: str = "fixed"
    baselines: tuple[str, ...] | str = ()
    baseline_methods: tuple[str, ...] | str = "dqn_state,ppo_state,dqn_features,ppo_features"
    baseline: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "methods", select_methods(self.methods))
        object.__setattr__(self, "eval_world", profiles.canonical(self.eval_world))
        adaptive.extractor(self.eval_vision)  # an unknown one is refused in one line
        object.__setattr__(self, "baselines", select_baselines(self.baselines))
        object.__setattr__(self, "baseline_methods", select_baselines(self.baseline_methods))
        object.__setattr__(self, "keeper", keeper_changes(self.keeper))
        object.__setattr__(self, "world", world_changes(self.world))
        if self.modules not in MODULE_SOURCES:
            raise UsageError(
                f"modules must be one of {', '.join(MODULE_SOURCES)}, got {self.modules!r}"
            )
        for name in ("keeper", "world"):
            if getattr(self, name) and self.modules == "shipped":
                raise UsageError(
                    f"a preset with a {name} of its own trains its modules: set modules = "
                    '"train" (or "shipped_shooter" for a world of the keeper only)'
                )
        shooters = [k for k in self.world if k not in KEEPER_WORLD]
        if self.modules == "shipped_shooter" and shooters:
            raise UsageError(
                f'world.{shooters[0]} changes the shooter\'s task too: set modules = "train"'
            )
        if self.seeds < 1:
            raise UsageError(f"seeds must be at least 1, got {self.seeds}")
        if self.learner_table not in ("last", "best"):
            raise UsageError(f"learner_table must be last or best, got {self.learner_table!r}")
        if self.eval_episodes < 1:
            raise UsageError(f"eval_episodes must be positive, got {self.eval_episodes}")

    def evaluation(self) -> dict:
        """The evaluation jobs' reality-gap arguments: none for the clean world with fixed
        vision (so that an experiment's jobs are those it always had).
        """
        out = {}
        if self.eval_world != "clean":
            out["profile"] = self.eval_world
        if self.eval_vision != "fixed":
            out["vision"] = self.eval_vision
        return out

    def ships(self, module: str) -> bool:
        """Whether ``module`` comes from the package's runs (where it has one for the seed)."""
        if self.modules == "shipped_shooter":
            return module == "shoot"
        return self.modules == "shipped"

    def method_settings(self, method: str) -> dict:
        """The ``CoordinationSettings`` overrides of ``method`` (``<learner>_hidden``: the
        learner's, with hidden states on).
        """
        base, hidden = method.removesuffix("_hidden"), method.endswith("_hidden")
        out = merge(merge(self.coordination, self.method.get(base, {})), {"method": base})
        out = merge(out, self._world())
        if hidden:
            out = merge(out, {"hidden": {**self.hidden, "enabled": True}})
        return out

    def module_settings(self, module: str) -> dict:
        """The ``TrainSettings`` overrides of ``module`` (with the preset's keeper and world)."""
        return merge(dict(self.module.get(module, {})), self._world())

    def _world(self) -> dict:
        """The preset's keeper and world, as overrides of every module and method."""
        return {name: getattr(self, name) for name in ("keeper", "world") if getattr(self, name)}


def merge(base: dict, changes: dict) -> dict:
    """``base`` with ``changes`` applied, nested tables merged key by key (a method's
    ``modular = {...}`` keeps the ``[coordination]`` table's other ``modular`` keys).
    """
    out = dict(base)
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out


def load_preset(name_or_path: str) -> ReproduceSettings:
    """A preset by name (:data:`PRESETS`) or a TOML file of the same form."""
    if name_or_path in PRESETS:
        text = resources.files("modsoccer.experiments") / "presets" / f"{name_or_path}.toml"
        raw = tomllib.loads(text.read_text())
        where = f"preset {name_or_path}"
    else:
        path = Path(name_or_path)
        if not path.is_file():
            raise UsageError(f"no preset {name_or_path!r}: choose {', '.join(PRESETS)} or a file")
        try:
            raw = tomllib.loads(path.read_text())
        except tomllib.TOMLDecodeError as error:
            raise UsageError(f"{path} is not valid TOML: {error}") from None
        where = str(path)
    known = {f.name for f in dataclasses.fields(ReproduceSettings)}
    unknown = set(raw) - known
    if unknown:
        raise UsageError(f"{where}: unknown keys {sorted(unknown)}; known are {sorted(known)}")
    return ReproduceSettings(**raw)
