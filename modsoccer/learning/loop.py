"""The one learning loop: tabular Q-learning over macro-actions, checkpointed so that a run
killed at any moment resumes to exactly the outputs of a run that was not.

It serves every learner of the package: a behaviour module (:mod:`modsoccer.behaviours.training`),
and the coordinators that learn (re-learning and modular learning, :mod:`modsoccer.coordination`).
What differs between them is a :class:`Learner`: its environment and table, where it learns
and explores, how it is evaluated. What is the same is here: action selection, the update,
schedules, the learning curve, the best table, the final selection, checkpoints and outputs.

One rule orders everything, at episode boundaries only (never inside an episode):

1. at the first boundary at or past each multiple of ``eval_every`` primitives: a curve point
   (a greedy evaluation; the best and the candidate tables are updated from it);
2. then, at the first boundary at or past each multiple of ``checkpoint_every``: a checkpoint;
3. when the budget is reached: a last curve point, a checkpoint, then the final selection
   (a checkpoint after each candidate), then the finished run's checkpoint. A finished run
   whose budget grows (``--resume --steps`` more) learns on from there; its last curve point
   stays in its curve, so its curve has one point more than an uninterrupted run's unless
   that point was due anyway.

The checkpoint holds every counter the rule reads (the next curve point and checkpoint due,
the phase, the selection's progress), and every other file of the run folder is written from
the checkpoint's state right after it. A kill between two checkpoints replays the episodes
since the last one, and evaluations are deterministic (each re-seeds its environment), so the
replay reproduces the same curve points, best table and candidates: no ordering loses one.

Seeding: one ``numpy.random.SeedSequence(seed)`` is spawned into four children: the training
environment's seed, the learner's generator, the curve evaluations' seed and the final
selection's seed (:class:`Seeds`).
"""

from __future__ import annotations

import dataclasses
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from modsoccer.errors import UsageError
from modsoccer.io.atomic import write_json
from modsoccer.io.faults import crash_point
from modsoccer.io.provenance import provenance
from modsoccer.learning import runfolder
from modsoccer.learning.checkpoint import load_checkpoint, save_checkpoint
from modsoccer.learning.exploration import LinearDecay, epsilon_greedy
from modsoccer.learning.greedy import UnchangedActions
from modsoccer.learning.loop_state import TableSnapshot, loop_arrays, restore_loop
from modsoccer.learning.qtable import QTable
from modsoccer.learning.td import DISCOUNT_MODES, discount_for

RECENT = 100  # training episodes in the curve's moving success rate

TRAIN, SELECT, DONE = 0, 1, 2

PHASES = ("train", "select", "done")


@dataclass(frozen=True)
class LoopSettings:
    """How a learner learns, and when the loop evaluates, checkpoints and selects.

    Attributes:
        steps: Budget in primitives (0.1 s control steps); the run stops at the first episode
            end past it.
        alpha: Learning rate of a pair's first update. It decays with the pair's visits n as
            ``max(alpha_min, alpha / (1 + n / alpha_visits))`` (the paper's alpha_t).
        alpha_min: Floor of the decaying learning rate.
        alpha_visits: Visits over which the learning rate halves.
        discount_mode: ``per_action`` (gamma per macro-action, as in the paper) or
            ``per_primitive`` (gamma ** k).
        epsilon_start: Exploration rate at the start (epsilon-greedy).
        epsilon_end: Exploration rate after ``epsilon_decay_steps`` primitives.
        epsilon_decay_steps: Primitives over which epsilon decays linearly.
        retry_unchanged: While the state stays the same, the behaviour policy sets aside the
            actions that left it unchanged, as the greedy policy does, so that training
            follows the policy that is evaluated.
        checkpoint_every: Primitives between checkpoints.
        eval_every: Primitives between greedy evaluations for the learning curve.
        eval_episodes: Episodes a curve evaluation.
        select_candidates: Q tables of the best curve evaluations kept for a final selection:
            when the run ends each is evaluated again, on ``select_episodes`` episodes of seeds
            of their own, and the best of them becomes ``best.npz``. 0: ``best.npz`` is the
            table of the best curve evaluation.
        select_episodes: Episodes each candidate of the final selection is evaluated on.
    """

    steps: int = 500_000
    alpha: float = 0.25
    alpha_min: float = 0.02
    alpha_visits: float = 50.0
    discount_mode: str = "per_action"
    epsilon_start: float = 0.3
    epsilon_end: float = 0.0
    epsilon_decay_steps: int = 400_000
    retry_unchanged: bool = True
    checkpoint_every: int = 50_000
    eval_every: int = 50_000
    eval_episodes: int = 20
    select_candidates: int = 0
    select_episodes: int = 100

    def check(self) -> None:
        """Refuse settings a run cannot use, in one line."""
        if self.steps < 1:
            raise UsageError(f"--steps must be positive, got {self.steps}")
        for name in ("checkpoint_every", "eval_every", "eval_episodes", "select_episodes"):
            if getattr(self, name) < 1:
                raise UsageError(f"{name} must be positive, got {getattr(self, name)}")
        if self.discount_mode not in DISCOUNT_MODES:
            raise UsageError(
                f"discount_mode must be one of {', '.join(DISCOUNT_MODES)}, "
                f"got {self.discount_mode!r}"
            )

    def comparable(self) -> dict:
        """The settings a resumed run must share (the budget may grow). An empty table of
        changes (``keeper``, ``world``, ``states``: the defaults) is left out, so that a table
        added later keeps the runs made before it resumable.
        """
        out = dataclasses.asdict(self)
        out.pop("steps")
        return {k: v for k, v in out.items() if not (isinstance(v, dict) and not v)}


@dataclass(frozen=True)
class Seeds:
    """The seeds of one run, spawned from its seed.

    Attributes:
        env: The training environment's seed.
        learner: Seeds the learner's generator (exploration, ties).
        eval: The curve evaluations' episodes.
        select: The final selection's episodes (neither training's nor the curve's).
    """

    env: int
    learner: np.random.SeedSequence
    eval: int
    select: int

    @classmethod
    def of(cls, seed: int) -> Seeds:
        """The seeds of run ``seed``. ``spawn(4)[:3] == spawn(3)``: adding the selection's
        child left the first three, and so every earlier run, as they were.
        """
        env, learner, evaluation, select = np.random.SeedSequence(seed).spawn(4)
        return cls(
            env=int(env.generate_state(1)[0]),
            learner=learner,
            eval=int(evaluation.generate_state(1)[0]),
            select=int(select.generate_state(1)[0]),
        )


class Learner(ABC):
    """What one run learns, and where; :class:`LearningLoop` does the learning.

    Attributes:
        name: Shown in progress bars and plot titles.
        macro: The training environment, one macro-action a step (``reset() -> state``,
            ``step(action) -> MacroStep``, ``env.random_state``).
        q: The table being learned. Rows the learner never learns in may hold fixed values
            that its greedy policy acts on (a coordinator's no-more-learning areas).
        gamma: The discount factor of the update.
        scores_collisions: Its score is steps per collision (higher is better), not success
            of shooting: how the curve is plotted.
    """

    name: str
    macro: object
    q: QTable
    gamma: float
    scores_collisions: bool = False

    @abstractmethod
    def spec(self) -> dict:
        """A JSON description of the table's state space; a checkpoint of another is refused."""

    hidden: object | None = None
    """Hidden-state splitting (:class:`modsoccer.hidden.refine.HiddenStates`), or ``None``:
    then the table's rows are the observed states."""

    @abstractmethod
    def evaluate(
        self, q: QTable, episodes: int, seed: int, context: dict[str, np.ndarray] | None = None
    ) -> dict:
        """Greedy evaluation of ``q`` on the learner's task: :func:`evaluation.summarise`'s
        metrics, on ``episodes`` episodes of ``seed``. ``context`` is :meth:`snapshot`'s, taken
        with ``q`` (``None``: the learner as it is now).
        """

    def snapshot(self) -> dict[str, np.ndarray]:
        """What evaluating a copy of the table later needs besides the table (the mapper of
        a split table), as named arrays.
        """
        return {} if self.hidden is None else self.hidden.mapper.to_arrays("mapper")

    def at_boundary(self, q: QTable, steps: int) -> None:
        """Between episodes, after a curve point and before a checkpoint: detect and split
        hidden states when due.
        """
        if self.hidden is not None:
            self.grew(self.hidden.at_boundary(q, steps))

    def grew(self, splits: list[dict]) -> None:  # noqa: B027 - a hook, no-op by default
        """Rows were added by ``splits`` (each with ``row`` and ``new_rows``)."""

    @abstractmethod
    def score(self, metrics: dict) -> float:
        """What "best" means (higher is better), from :meth:`evaluate`'s metrics."""

    def learns(self, s: int) -> bool:
        """Whether the table learns in state ``s``."""
        return True

    def chose(self, s: int, a: int) -> None:  # noqa: B027 - a hook, no-op by default
        """Action ``a`` was chosen in ``s`` (an on-policy learner's next action)."""

    def update(
        self, q: QTable, s: int, a: int, step, discount: float, s_next: int, alpha: float
    ) -> None:
        """Learn from one macro-action (``step``) where :meth:`learns` says: Q-learning of
        ``q`` (paper eq. 1) by default; a learner with tables of its own learns those, and
        keeps ``q`` (what it acts on) in step with them.
        """
        q.update(s, a, step.reward, discount, s_next, alpha)

    def epsilon(self, s: int, epsilon: float) -> float:
        """The exploration rate in ``s`` when the schedule says ``epsilon``."""
        return epsilon

    def end_episode(self, success: bool) -> None:  # noqa: B027 - a hook, no-op by default
        """Called after each training episode (a curriculum moves here)."""

    def stage(self) -> int:
        """The curriculum stage, for the curve (0 without one)."""
        return 0

    def state_arrays(self) -> dict[str, np.ndarray]:
        """The learner's own state to checkpoint (a curriculum's), as named arrays."""
        return {}

    def restore_state(self, arrays: dict[str, np.ndarray]) -> None:  # noqa: B027 - a hook
        """Restore :meth:`state_arrays`."""

    def record(self) -> dict:
        """Extra fields for ``run.json``."""
        return {}


class LearningLoop:
    """Q-learning of a :class:`Learner` up to a budget; :meth:`run` resumes where it stopped.

    Args:
        learner: What is learned.
        settings: How, and when to evaluate, checkpoint and select.
        seed: The run's seed (its :class:`Seeds` made the learner's environment).
        out: The run folder (:mod:`modsoccer.learning.runfolder`).
        settings_record: The settings stored with the run, a JSON object; a resumed run's must
            equal the checkpoint's but for ``steps``. Default: ``settings.comparable()``.
        record: Extra fields for ``run.json`` (for example the full settings).
    """

    def __init__(
        self,
        learner: Learner,
        settings: LoopSettings,
        seed: int,
        out: str | Path,
        settings_record: dict | None = None,
        record: dict | None = None,
    ) -> None:
        settings.check()
        self.learner = learner
        self.settings = settings
        self.seed = seed
        self.seeds = Seeds.of(seed)
        self.out = Path(out)
        self.settings_record = settings_record or settings.comparable()
        self.extra_record = record or {}
        self.q = learner.q
        self.rng = np.random.default_rng(self.seeds.learner)
        self.schedule = LinearDecay(
            settings.epsilon_start, settings.epsilon_end, settings.epsilon_decay_steps
        )
        self.steps = self.episodes = self.updates = self.saves = 0
        self.phase = TRAIN
        self.next_eval = 0  # a curve point at 0 primitives, before any learning
        self.next_checkpoint = settings.checkpoint_every
        self.recent: list[bool] = []  # outcomes of the last RECENT training episodes
        self.curve: list[list[float]] = []
        self.wall = 0.0
        self.best: TableSnapshot | None = None
        self.candidates: list[TableSnapshot] = []  # the best curve points, best first
        self.selection: list[dict] = []  # the final selection's scores, as they come
        self.selection_seconds = 0.0
        self._last_greedy: np.ndarray | None = None  # the greedy actions at the last curve point

    # ------------------------------------------------------------------ learning
    def _episode(self) -> None:
        learner, settings, q, rng = self.learner, self.settings, self.q, self.rng
        macro, gamma, mode = learner.macro, learner.gamma, settings.discount_mode
        alpha0, alpha_min, alpha_visits = settings.alpha, settings.alpha_min, settings.alpha_visits
        unchanged = UnchangedActions(q.n_actions)
        hidden = learner.hidden  # rows through its suffix tree, or the observed states
        s = macro.reset()
        if hidden is not None:
            s = hidden.start(s)
        success = False
        while True:
            crash_point("decision")
            row = q.values[s]
            if settings.retry_unchanged:
                row = unchanged.mask(row)
            epsilon = learner.epsilon(s, self.schedule(self.steps))
            if hidden is not None:
                epsilon = hidden.epsilon(s, epsilon, q)
            a = epsilon_greedy(row, epsilon, rng)
            learner.chose(s, a)
            step = macro.step(a)
            s_next = step.state if hidden is None else hidden.observe(step.state, a)
            unchanged.observe(s, a, s_next)
            if learner.learns(s):
                terminal = step.last and step.discount == 0.0
                discount = discount_for(step.k, gamma, mode, terminal)
                alpha = max(alpha_min, alpha0 / (1.0 + q.visits[s, a] / alpha_visits))
                learner.update(q, s, a, step, discount, s_next, alpha)
                self.updates += 1
            self.steps += step.k
            s = s_next
            success |= step.scored
            if step.last:
                break
        self.episodes += 1
        self.recent = [*self.recent[-(RECENT - 1) :], success]
        learner.end_episode(success)
        crash_point("episode")

    def run(self, progress: bool = True) -> dict:
        """Learn until the budget, then select; return the last curve point.

        A finished run (restored from its checkpoint, its folder complete) is not redone and
        nothing is written; one whose last save a kill interrupted writes its outputs again.
        """
        from tqdm import tqdm

        s = self.settings
        if self.phase == DONE:
            if not runfolder.is_finished(self.out):
                # A kill interrupted the last save (run.json behind its checkpoint): write that
                # save's outputs again, as they were, so the folder is an uninterrupted run's.
                self.save(again=True)
            return self.curve_row(-1)  # finished: never redone, not even rewritten
        start = time.perf_counter() - self.wall
        if self.phase == TRAIN:
            bar = tqdm(
                total=s.steps,
                initial=min(self.steps, s.steps),
                unit="step",
                disable=not progress,
                desc=f"train {self.learner.name}",
                leave=False,
            )
            try:
                while self.steps < s.steps:
                    self._boundary(start)
                    before = self.steps
                    self._episode()
                    bar.update(min(self.steps, s.steps) - min(before, s.steps))
            finally:
                bar.close()
            self.wall = time.perf_counter() - start
            self._curve_point()
            # Due or not, it counts as this boundary's point: a run whose budget grows later
            # goes on to the next multiple, as an uninterrupted one does from here.
            self.next_eval = (self.steps // s.eval_every + 1) * s.eval_every
            self.phase = SELECT if s.select_candidates and self.candidates else DONE
            self.wall = time.perf_counter() - start  # the last curve point's time included
            self.save()
        if self.phase == SELECT:
            self._select()
            self.wall = time.perf_counter() - start
            self.save()
        # A DONE checkpoint is always the run's last save: a resume can tell it is complete.
        return self.curve_row(-1)

    def _boundary(self, start: float) -> None:
        """Between episodes: the curve point, then the checkpoint, when due (see the module)."""
        s = self.settings
        if self.steps >= self.next_eval:
            self.wall = time.perf_counter() - start
            self._curve_point()
            self.next_eval = (self.steps // s.eval_every + 1) * s.eval_every
        self.learner.at_boundary(self.q, self.steps)
        if self.steps >= self.next_checkpoint:
            self.next_checkpoint = (self.steps // s.checkpoint_every + 1) * s.checkpoint_every
            self.wall = time.perf_counter() - start
            self.save()

    # ------------------------------------------------------------------ evaluation
    def _curve_point(self) -> None:
        m = self.learner.evaluate(self.q, self.settings.eval_episodes, self.seeds.eval)
        occupancy = m.pop("visits", None)
        self.curve.append(
            [
                self.steps,
                round(self.wall, 3),
                self.episodes,
                self.learner.stage(),
                m["success_pct"],
                m["mean_return"],
                _nan(m["mean_steps_to_shoot"]),
                _nan(m.get("mean_steps_to_collision")),
                100.0 * float(np.mean(self.recent)) if self.recent else np.nan,
                self._policy_change(occupancy),
            ]
        )
        score = self.learner.score(m)
        if self.best is None or score > self.best.score:
            self.best = self._snapshot(score)
        if self.settings.select_candidates:
            # A stable sort: of equal scores the earlier candidate ranks first.
            ranked = sorted([*self.candidates, self._snapshot(score)], key=lambda c: -c.score)
            self.candidates = ranked[: self.settings.select_candidates]
        crash_point("curve")

    def _policy_change(self, occupancy: dict[int, int] | None = None) -> float:
        """How much of the greedy policy changed since the last curve point: the share of the
        curve evaluation's decisions (``occupancy``: decisions per state of the greedy policy
        just evaluated) made in states whose greedy action is another than at the last point,
        in percent; NaN at the first point. It measures the policy as it acts, so that states
        the policy never visits, however often their values move, do not hold convergence
        back. Without an occupancy, states count by their training updates.
        """
        greedy = self.q.values.argmax(axis=1)
        last, self._last_greedy = self._last_greedy, greedy
        if last is None:
            return np.nan
        n = min(len(last), len(greedy))  # a table grown by splitting states: the old part
        if occupancy:
            weights = np.zeros(n)
            for s, count in occupancy.items():
                if s < n:
                    weights[s] = count
        else:
            weights = self.q.visits[:n].sum(axis=1)
        if not weights.sum():
            return 0.0
        return 100.0 * float(weights[greedy[:n] != last[:n]].sum() / weights.sum())

    def _snapshot(self, score: float) -> TableSnapshot:
        return TableSnapshot(
            score, self.steps, self.q.values.copy(), self.q.visits.copy(), self.learner.snapshot()
        )

    def _select(self) -> None:
        """Evaluate the candidates again on the selection's own seeds; the best is best.npz.
        A checkpoint after each candidate: a resumed selection goes on where it stopped.
        """
        for candidate in self.candidates[len(self.selection) :]:
            begin = time.perf_counter()
            q = QTable.from_values(candidate.values, visits=candidate.visits)
            metrics = self.learner.evaluate(
                q, self.settings.select_episodes, self.seeds.select, candidate.context
            )
            self.selection.append(
                {
                    "steps": candidate.steps,
                    "curve_score": candidate.score,
                    "score": self.learner.score(metrics),
                }
            )
            self.selection_seconds = round(self.selection_seconds + time.perf_counter() - begin, 3)
            self.save()
            crash_point("select")
        i = int(np.argmax([r["score"] for r in self.selection]))
        self.selection[i]["selected"] = True
        chosen = self.candidates[i]
        self.best = TableSnapshot(
            self.selection[i]["score"], chosen.steps, chosen.values, chosen.visits, chosen.context
        )
        self.phase = DONE

    def curve_row(self, i: int) -> dict:
        """One curve point as a dict of typed values (``None`` for "never scored")."""
        return runfolder.curve_row(self.curve[i])

    # ------------------------------------------------------------------ persistence
    def _meta(self) -> dict:
        # In this order, so that a refusal names the seed before any setting.
        return {"spec": self.learner.spec(), "seed": self.seed, "settings": self.settings_record}

    def save(self, again: bool = False) -> None:
        """Write the checkpoint, then best.npz, the curve and run.json from its state; with
        ``again``, the last save once more (not counted as another).
        """
        self.out.mkdir(parents=True, exist_ok=True)
        self.saves += 0 if again else 1
        arrays = loop_arrays(self)
        meta = self._meta()
        save_checkpoint(
            self.out / runfolder.CHECKPOINT,
            arrays,
            spec=meta["spec"],
            settings=meta["settings"],
            seed=self.seed,
            steps=self.steps,
            rng=self.rng,
        )
        if self.best is not None:
            best = QTable.from_values(self.best.values, visits=self.best.visits)
            save_checkpoint(
                self.out / runfolder.BEST,
                {**best.to_arrays(), **self.best.context},
                spec=meta["spec"],
                settings=meta["settings"],
                seed=self.seed,
                steps=self.best.steps,
            )
        runfolder.write_curve_csv(self.out / runfolder.CURVE_CSV, self.curve)
        if self.curve:
            runfolder.plot_curve(
                self.curve,
                self.out / runfolder.CURVE_PNG,
                title=f"{self.learner.name}, seed {self.seed}",
                avoid=self.learner.scores_collisions,
                selection=self.selection,
            )
        write_json(self.out / runfolder.RUN_JSON, self.run_record())

    def run_record(self) -> dict:
        """The ``run.json`` of the run as it stands."""
        return {
            **self.extra_record,
            "seed": self.seed,
            "done": self.phase == DONE,
            "phase": PHASES[self.phase],
            "steps": self.steps,
            "saves": self.saves,
            "episodes": self.episodes,
            "updates": self.updates,
            "wall_seconds": round(self.wall, 3),
            "settings": self.extra_record.get("settings", self.settings_record),
            "last": self.curve_row(-1) if self.curve else None,
            "best_steps": self.best.steps if self.best else None,
            "selection": self.selection,
            "selection_seconds": self.selection_seconds,
            **(
                {
                    "hidden_states": self.learner.hidden.found,
                    "rows": self.q.n_states,
                    "detection_cpu_seconds": round(self.learner.hidden.detection_seconds, 3),
                }
                if self.learner.hidden is not None
                else {}
            ),
            **self.learner.record(),
            "provenance": provenance(),
        }

    def restore(self) -> None:
        """Continue from the checkpoint in ``out`` (refusing one of other settings or seed)."""
        meta = self._meta()
        path = self.out / runfolder.CHECKPOINT
        if not path.is_file():
            raise UsageError(f"nothing to resume: {path} does not exist")
        ckpt = load_checkpoint(path, expect=meta)
        a = ckpt.arrays
        if "loop/counters" not in a:
            raise UsageError(
                f"checkpoint {path} was written by an older modsoccer: start a new run"
            )
        restore_loop(self, a)
        self.rng = ckpt.rng()
        if self.phase == DONE and self.steps < self.settings.steps:
            # The budget grew: learning goes on, and the selection is made again at its end.
            self.phase, self.selection, self.selection_seconds = TRAIN, [], 0.0


def _nan(value: float | None) -> float:
    return np.nan if value is None else float(value)
