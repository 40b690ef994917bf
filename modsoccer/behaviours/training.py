"""Training one behaviour module by Q-learning (paper, Fig. 1 and section 5), with learning
from easy missions for shooting: ``modsoccer train``.

The learning itself (exploration, updates, curve, best table, final selection, checkpoints
that resume exactly) is the one learning loop of :mod:`modsoccer.learning.loop`; this module
says what a module learns: its task, state space, discount, curriculum and score.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from modsoccer.behaviours.evaluation import evaluate_policy
from modsoccer.behaviours.spec import (
    MODULES,
    ModuleSpec,
    module_env,
    run_states,
    space_spec,
    state_changes,
)
from modsoccer.config import override, parse_assignments
from modsoccer.control.macro import MacroSettings
from modsoccer.errors import UsageError
from modsoccer.hidden.refine import (
    HiddenStates,
    HiddenStateSettings,
    hidden_settings_from_dict,
    table_policy,
)
from modsoccer.io.atomic import json_default
from modsoccer.learning import runfolder
from modsoccer.learning.loop import Learner, LearningLoop, LoopSettings, Seeds
from modsoccer.learning.qtable import QTable
from modsoccer.perception import profiles
from modsoccer.perception.switch import (
    check_perception,
    check_profile,
    keeper_changes,
    randomise_changes,
    world_changes,
)
from modsoccer.states import StateSettings
from modsoccer.tasks import StartSettings
from modsoccer.world.actions import ACTIONS


@dataclass(frozen=True)
class LemSettings:
    """Learning from easy missions (Asada et al. 1996): start near the goal, move the start
    farther as learning converges.

    Attributes:
        enabled: Use the curriculum (shooting only; the avoider starts as the task does).
        stages: Ball-to-goal distance ranges, metres, easiest first. After the last stage
            comes the task's own start (anywhere in the car's half).
        window: Episodes over which a stage's success rate is measured.
        advance_at: Success rate over the window at which the start moves farther: learning
            at this distance has converged enough.
    """

    enabled: bool = True
    stages: tuple[tuple[float, float], ...] = ((0.3, 0.6), (0.5, 1.0), (0.8, 1.6), (1.2, 2.2))
    window: int = 30
    advance_at: float = 0.7


@dataclass(frozen=True)
class TrainSettings(LoopSettings):
    """A module's training run.

    The fields of :class:`~modsoccer.learning.loop.LoopSettings` (budget, learning rate,
    exploration, evaluation, checkpoints, selection), and:

    Attributes:
        module: ``shoot`` or ``avoid``.
        perception: ``projected`` (fast, no rendering) or ``camera``.
        episode_seconds: Episode time limit, seconds; ``None``: the module's own.
        lem: The easy-missions curriculum.
        macro: When a macro-action ends.
        hidden: Hidden-state detection and splitting (off by default).
        keeper: Changes to the keeper's :class:`~modsoccer.tasks.KeeperSettings` in the
            module's task (``{"view_range": 1.5}``); empty: the task's own keeper.
        world: Changes to the task's :class:`~modsoccer.tasks.TaskSettings` (dotted names:
            ``{"collision_rule": "once", "start.keeper_x": [0.8, 1.2]}``); empty: the task's
            own world.
        states: Changes to the module's :class:`~modsoccer.states.StateSettings`
            (``--set states.shooting=ball_goal``). A shooter's run records its shooting space
            (``shooting``) even when it is the default's, so that a later default does not
            change what the run means.
        randomise: Domain randomisation of the learning episodes (issue 24): perturbation ->
            ``[low, high]`` (:mod:`modsoccer.perception.profiles`), drawn per episode; with
            ``projected`` perception only those it can take (the world's, the camera's pose
            and field of view, latency). The curve's and the selection's evaluations are not
            randomised. Empty: none.

    Why the defaults are what they are (a decaying learning rate, exploration down to 0, the
    set-aside of stalled actions, the modules' final selection): ``docs/decisions.md``.
    """

    module: str = "shoot"
    perception: str = "projected"
    episode_seconds: float | None = None
    lem: LemSettings = field(default_factory=LemSettings)
    macro: MacroSettings = field(default_factory=MacroSettings)
    hidden: HiddenStateSettings = field(default_factory=HiddenStateSettings)
    keeper: dict[str, Any] = field(default_factory=dict)
    world: dict[str, Any] = field(default_factory=dict)
    states: dict[str, Any] = field(default_factory=dict)
    randomise: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "keeper", keeper_changes(self.keeper))
        object.__setattr__(self, "world", world_changes(self.world))
        object.__setattr__(self, "randomise", randomise_changes(self.randomise))
        changes = state_changes(self.states)
        if self.module == "shoot" and "shooting" not in changes:
            changes = {"shooting": StateSettings().shooting, **changes}
        object.__setattr__(self, "states", changes)

    @classmethod
    def from_dict(cls, raw: dict) -> TrainSettings:
        """The settings stored in a run folder (``run.json``), as a :class:`TrainSettings`."""
        raw = dict(raw)
        raw["lem"] = LemSettings(
            **{k: tuple(map(tuple, v)) if k == "stages" else v for k, v in raw["lem"].items()}
        )
        raw["macro"] = MacroSettings(**raw["macro"])
        if "hidden" in raw:  # runs made before hidden states existed have none
            raw["hidden"] = hidden_settings_from_dict(raw["hidden"])
        raw["states"] = run_states(raw)  # runs made before the line image have none
        return cls(**raw)

    def check(self) -> None:  # noqa: D102
        super().check()
        check_profile(check_perception(self.perception), profiles.from_ranges(self.randomise))


# Where a module's training differs from :class:`TrainSettings`' defaults. The avoider's score
# (primitives per collision) is heavy-tailed, so it is evaluated more often, on more episodes,
# and its best curve points are evaluated again before one becomes best.npz (the figures:
# docs/decisions.md, "The avoider's budget and final selection"). The shooter's space with the
# line image has 1,012 states, 3.2 times the 319 of ball x goal: in 500,000 primitives it made
# 62-79 % (4 runs), in twice as many with 4 candidates selected on 100 episodes 89 and 82 %
# (docs/decisions.md, "The line image in the shooting state").
MODULE_TRAINING: dict[str, dict] = {
    "shoot": {
        "steps": 1_000_000,
        "epsilon_decay_steps": 800_000,
        "select_candidates": 4,
        "select_episodes": 100,
    },
    "avoid": {
        "steps": 800_000,
        "epsilon_decay_steps": 600_000,
        "eval_every": 25_000,
        "eval_episodes": 40,
        "select_candidates": 8,
        "select_episodes": 100,
    },
}


# Where a module's training differs again when it splits hidden states. The avoider's learning
# rate decays to zero instead of to a floor, so that the values of the split rows settle: over
# seeds 0-7 its last table made 4.7x random on average (6 of 8 seeds at least 3x) against 3.4x
# (3 of 8) with the floor, and 2.0x without splitting; its best curve point 5.1x (8 of 8)
# (docs/decisions.md, "The avoider with splitting").
SPLITTING_TRAINING: dict[str, dict] = {"shoot": {}, "avoid": {"alpha_min": 0.0}}


def settings_for(
    module: str, assignments: Mapping[str, Any] | None = None, prefix: str = "", **overrides
) -> TrainSettings:
    """The training settings of ``module``.

    In order: :class:`TrainSettings`' defaults, the module's own (:data:`MODULE_TRAINING`),
    those of splitting (:data:`SPLITTING_TRAINING`) if the result splits hidden states, then
    ``overrides`` (typed fields), then ``assignments`` (dotted names, as ``--set`` gives them),
    so that what a user names always wins.

    Args:
        module: ``shoot`` or ``avoid``.
        assignments: Dotted field names and values (:func:`modsoccer.config.override`).
        prefix: Prepended to field names in messages about ``assignments``.
        **overrides: Fields of :class:`TrainSettings`.

    Raises:
        UsageError: An unknown module, or a bad assignment.
    """
    if module not in MODULES:
        raise UsageError(f"unknown module {module!r}: choose shoot or avoid")

    def resolve(splitting: bool) -> TrainSettings:
        own = {**MODULE_TRAINING[module], **(SPLITTING_TRAINING[module] if splitting else {})}
        settings = TrainSettings(module=module, **{**own, **overrides})
        return override(settings, assignments or {}, prefix)

    settings = resolve(splitting=False)
    return resolve(splitting=True) if settings.hidden.enabled else settings


class ModuleLearner(Learner):
    """What a behaviour module learns: its own task, state space and discount, with learning
    from easy missions for shooting.

    Args:
        settings: The run's settings.
        seeds: The run's seeds (the environments' come from them).
    """

    def __init__(self, settings: TrainSettings, seeds: Seeds) -> None:
        if settings.module not in MODULES:
            raise UsageError(f"unknown module {settings.module!r}: choose shoot or avoid")
        check_perception(settings.perception)
        self.settings = settings
        self.module: ModuleSpec = MODULES[settings.module]
        self.name = settings.module
        self.gamma = self.module.gamma
        self.scores_collisions = self.module.success_event is None
        self.episode_seconds = settings.episode_seconds or self.module.episode_seconds
        self.macro = self._env(seeds.env, randomised=True)
        n, n_actions = self.macro.space.n, self.macro.env.action_spec().num_values
        h = settings.hidden
        self.q = QTable(n, n_actions, history=h.history if h.enabled else 0)
        if h.enabled:
            self.hidden = HiddenStates(h, n, n_actions, self.macro.space.describe, ACTIONS)
        self._eval_env = None
        self.lem_stage = 0 if self._lem_on else len(settings.lem.stages)
        self.window: list[bool] = []
        self._apply_stage()

    def _env(self, seed: int, randomised: bool = False):
        """The module's environment; ``randomised``: the learning one, whose episodes draw
        the run's domain randomisation (evaluations see the world as it is).
        """
        s = self.settings
        return module_env(
            self.module,
            seed,
            s.perception,
            self.episode_seconds,
            s.macro,
            keeper=s.keeper,
            states=s.states,
            world=s.world,
            profile=profiles.from_ranges(s.randomise) if randomised and s.randomise else None,
        )

    def spec(self) -> dict:  # noqa: D102
        return space_spec(self.macro.space)

    # ------------------------------------------------------------------ curriculum
    @property
    def _lem_on(self) -> bool:
        return self.settings.lem.enabled and self.module.success_event is not None

    def _apply_stage(self) -> None:
        task = self.macro.env.task
        stages = self.settings.lem.stages
        if self.lem_stage < len(stages):
            task.set_start(
                StartSettings(ball_goal_distance=stages[self.lem_stage], car_behind_ball=(0.3, 0.7))
            )
        else:
            task.set_start(StartSettings())

    def end_episode(self, success: bool) -> None:  # noqa: D102
        lem = self.settings.lem
        if not self._lem_on or self.lem_stage >= len(lem.stages):
            return
        self.window = [*self.window, success][-lem.window :]
        if len(self.window) == lem.window and np.mean(self.window) >= lem.advance_at:
            self.lem_stage += 1
            self.window = []
            self._apply_stage()

    def stage(self) -> int:  # noqa: D102
        return self.lem_stage

    def state_arrays(self) -> dict[str, np.ndarray]:  # noqa: D102
        return {"lem_stage": np.int64(self.lem_stage), "lem_window": np.array(self.window, bool)}

    def restore_state(self, arrays: dict[str, np.ndarray]) -> None:  # noqa: D102
        self.lem_stage = int(arrays["lem_stage"])
        self.window = [bool(v) for v in arrays["lem_window"]]
        self._apply_stage()

    def record(self) -> dict:  # noqa: D102
        return {"module": self.settings.module, "lem_stage": self.lem_stage}

    # ------------------------------------------------------------------ evaluation
    def evaluate(
        self, q: QTable, episodes: int, seed: int, context: dict[str, np.ndarray] | None = None
    ) -> dict:
        """Greedy evaluation of ``q`` on the module's task from its own (full-difficulty)
        start; the environment is re-seeded each time, so every call with one seed sees the
        same episodes.
        """
        if self._eval_env is None:
            self._eval_env = self._env(seed)
        self._eval_env.env.random_state.seed(seed)
        policy = table_policy(q, self.hidden, context)
        return evaluate_policy(self._eval_env, policy, episodes, occupancy=True)

    def score(self, metrics: dict) -> float:
        """Success of shooting, or steps per collision for the avoider."""
        if self.module.success_event is not None:
            return float(metrics["success_pct"])
        return float(metrics["mean_steps_to_collision"])


class Trainer(LearningLoop):
    """Q-learning of one module; :meth:`run` trains up to a budget, :meth:`restore` resumes.

    Args:
        settings: The run's settings.
        seed: The run's seed.
        out: The run folder (:mod:`modsoccer.learning.runfolder`).
    """

    def __init__(self, settings: TrainSettings, seed: int, out: str | Path) -> None:
        settings.check()
        learner = ModuleLearner(settings, Seeds.of(seed))
        super().__init__(
            learner,
            settings,
            seed,
            out,
            record={"kind": "module", "settings": dataclasses.asdict(settings)},
        )

    def evaluate(self, episodes: int, seed: int | None = None, q: QTable | None = None) -> dict:
        """Greedy evaluation of ``q`` (the table being learned if ``None``) on the curve's
        episodes, or on those of ``seed``.
        """
        return self.learner.evaluate(
            self.q if q is None else q, episodes, self.seeds.eval if seed is None else seed
        )


class ModuleRun(NamedTuple):
    """A behaviour module's training run, as :func:`load_module_run` reads it.

    Attributes:
        settings: How it was trained.
        q: Its ``last`` or ``best`` Q table.
        record: Its ``run.json``.
    """

    settings: TrainSettings
    q: QTable
    record: dict


def load_module_run(run_dir: str | Path, which: str = "last") -> ModuleRun:
    """A module's run folder (:func:`~modsoccer.learning.runfolder.load_run`, refusing one
    that is no module's), with its settings typed.
    """
    run = runfolder.load_run(run_dir, which)
    if run.record.get("kind", "module") != "module":
        raise UsageError(f"{run_dir} is not a module's training run ({run.record['kind']})")
    try:
        settings = TrainSettings.from_dict(run.settings)
    except (KeyError, TypeError, ValueError) as error:
        raise UsageError(f"{run_dir}/{runfolder.RUN_JSON} is damaged: {error}") from None
    return ModuleRun(settings, run.q, run.record)


def add_parser(subparsers) -> None:
    """Register ``modsoccer train``."""
    d = TrainSettings()
    p = subparsers.add_parser(
        "train",
        help="learn one behaviour module by Q-learning",
        description=__doc__.splitlines()[0],
    )
    p.add_argument("--module", required=True, choices=sorted(MODULES), help="shoot or avoid")
    p.add_argument("--seed", type=int, default=0, help="seed of the run")
    budgets = ", ".join(f"{m} {settings_for(m).steps:,}" for m in sorted(MODULE_TRAINING))
    p.add_argument(
        "--steps", type=int, default=None, help=f"budget in primitives (0.1 s); default {budgets}"
    )
    p.add_argument("--out", required=True, help="run folder (checkpoint, curves, run.json)")
    p.add_argument("--perception", default=d.perception, help="projected or camera")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="change a training setting (repeatable): e.g. --set eval_every=10000 "
        "--set macro.max_primitives=20; the names are TrainSettings' fields",
    )
    p.add_argument(
        "--hidden-states",
        action="store_true",
        help="detect hidden states from the Q-value series (ARMA orders) and split them into "
        "(s_prev, a_prev, s) tuples while learning (same as --set hidden.enabled=true); the "
        "avoider's learning rate then decays to 0 (--set alpha_min=X changes it)",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --out from its checkpoint, or start it if it has none yet "
        "(a finished run is not redone)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the final metrics as JSON")
    p.set_defaults(handler=run)


def run(args) -> int:
    """Entry point of ``modsoccer train``."""
    options = {"perception": args.perception}
    if args.steps is not None:
        options["steps"] = args.steps
    if args.hidden_states:
        options["hidden"] = HiddenStateSettings(enabled=True)
    settings = settings_for(args.module, parse_assignments(args.set), **options)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out} is a file, not a folder")
    if not args.resume and (out / runfolder.CHECKPOINT).exists():
        raise UsageError(
            f"{out} already holds a run: pass --resume to continue it, or another --out"
        )
    trainer = Trainer(settings, args.seed, out)
    if args.resume and (out / runfolder.CHECKPOINT).exists():
        trainer.restore()
    final = trainer.run(progress=not args.no_progress)
    result = {"module": args.module, "seed": args.seed, "out": str(out), **final}
    print(
        json.dumps(result, default=json_default)
        if args.json
        else " ".join(f"{k}={v}" for k, v in result.items())
    )
    return 0
