"""Training one behaviour module by Q-learning (paper, Fig. 1 and section 5), with learning
from easy missions for shooting, checkpoints that resume exactly, and learning curves.

Seeding: one ``numpy.random.SeedSequence(seed)`` is spawned into the training environment's
seed, the learner's generator and the evaluation seeds. A checkpoint holds the Q table, the
learner's generator, the environment's random state, the curriculum and the curve so far, and
is written only between episodes, so a resumed run replays exactly what the uninterrupted run
would have done.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from modsoccer.errors import UsageError
from modsoccer.learning.checkpoint import load_checkpoint, save_checkpoint
from modsoccer.learning.exploration import EpsilonGreedy, LinearDecay, greedy_action
from modsoccer.learning.qtable import QTable
from modsoccer.learning.td import discount_for
from modsoccer.macro import MacroSettings
from modsoccer.modules import MODULES, ModuleSpec, module_env, space_spec

CHECKPOINT = "checkpoint.npz"
BEST = "best.npz"  # the best Q table: of the curve evaluations so far, then the selected one
RUN_JSON = "run.json"
CURVE_CSV = "curve.csv"
CURVE_PNG = "curve.png"
CURVE_COLUMNS = (
    "env_steps",
    "wall_seconds",
    "episodes",
    "lem_stage",
    "success_pct",
    "mean_return",
    "mean_steps_to_shoot",
    "mean_steps_to_collision",
    "train_success_pct",
)
RECENT = 100  # training episodes in the curve's moving success rate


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
class TrainSettings:
    """A training run.

    Attributes:
        module: ``shoot`` or ``avoid``.
        steps: Budget in primitives (0.1 s control steps); the run stops at the first episode
            end past it.
        perception: ``projected`` (fast, no rendering) or ``camera``.
        alpha: Learning rate of a pair's first update. It decays with the pair's visits n as
            ``max(alpha_min, alpha / (1 + n / alpha_visits))`` (the paper's alpha_t): a
            constant rate kept the greedy policy of aliased states flapping between actions
            (evaluated success swung between 10 and 75 % from one 50,000-step point to the
            next), a decaying one settles it.
        alpha_min: Floor of the decaying learning rate.
        alpha_visits: Visits over which the learning rate halves.
        discount_mode: ``per_action`` (gamma per macro-action, as in the paper) or
            ``per_primitive`` (gamma ** k).
        epsilon_start: Exploration rate at the start (epsilon-greedy).
        epsilon_end: Exploration rate after ``epsilon_decay_steps`` primitives. 0: the last
            part of the run follows its own greedy policy, so that the values of the states it
            cycles through (which random actions used to break) are learned and unlearned:
            with 0.05 the greedy shooter scored 65-75 % while its training episodes scored 85.
        epsilon_decay_steps: Primitives over which epsilon decays linearly.
        retry_unchanged: While the state stays the same, the behaviour policy sets aside the
            actions that left it unchanged, as the greedy policy does (:class:`GreedyPolicy`),
            so that training follows the policy that is evaluated. It matters where an action
            stalls: an avoider pinned against a wall by a keeper it cannot see repeated its
            stalled action, and learned values of states it would never sit in when evaluated.
        episode_seconds: Episode time limit, seconds; ``None``: the module's own.
        checkpoint_every: Primitives between checkpoints.
        eval_every: Primitives between greedy evaluations for the learning curve.
        eval_episodes: Episodes a curve evaluation.
        select_candidates: Q tables of the best curve evaluations kept for a final selection:
            when the run ends each is evaluated again, on ``select_episodes`` episodes of seeds
            of their own (neither the training's nor the curve's), and the best of them becomes
            ``best.npz``. 0: ``best.npz`` is the table of the best curve evaluation. A best
            curve point is an optimistic pick where the score is noisy: the avoider's steps per
            collision over 40 episodes is mostly luck (seed 0's best curve point, 133, made 75
            and 85 on 100 fresh episodes each).
        select_episodes: Episodes each candidate of the final selection is evaluated on.
        lem: The easy-missions curriculum.
        macro: When a macro-action ends.
    """

    module: str = "shoot"
    steps: int = 500_000
    perception: str = "projected"
    alpha: float = 0.25
    alpha_min: float = 0.02
    alpha_visits: float = 50.0
    discount_mode: str = "per_action"
    epsilon_start: float = 0.3
    epsilon_end: float = 0.0
    epsilon_decay_steps: int = 400_000
    retry_unchanged: bool = True
    episode_seconds: float | None = None
    checkpoint_every: int = 50_000
    eval_every: int = 50_000
    eval_episodes: int = 20
    select_candidates: int = 0
    select_episodes: int = 100
    lem: LemSettings = field(default_factory=LemSettings)
    macro: MacroSettings = field(default_factory=MacroSettings)

    def comparable(self) -> dict:
        """The settings a resumed run must share (the budget may grow)."""
        out = dataclasses.asdict(self)
        out.pop("steps")
        return out


class UnchangedActions:
    """The actions that have left the current state unchanged, to be set aside.

    A macro-action that ends in the state it started in (its primitive hit the cap or the
    stall check: the car pushes against a wall, is pinned by the keeper, or stopped) would end
    there again if repeated, deterministically, for ever. So while the state stays the same,
    the actions that left it unchanged are set aside; a new state forgets them, and so does
    trying every action.

    Args:
        n_actions: Number of actions.
    """

    def __init__(self, n_actions: int) -> None:
        self.n_actions = n_actions
        self.tried: list[int] = []

    def observe(self, state: int, action: int, next_state: int) -> None:
        """Record that ``action`` in ``state`` led to ``next_state``."""
        if next_state != state:
            self.tried = []
            return
        self.tried.append(action)
        if len(self.tried) >= self.n_actions:
            self.tried = []

    def mask(self, row: np.ndarray) -> np.ndarray:
        """``row`` (the state's action values) with the set-aside actions at ``-inf``."""
        if not self.tried:
            return row
        row = row.copy()
        row[self.tried] = -np.inf
        return row


# Where a module's training differs from :class:`TrainSettings`' defaults. The avoider's score
# (primitives per collision) is heavy-tailed: one episode pinned against a wall holds dozens
# of collisions. So its greedy policy is evaluated twice as often, on twice the episodes, and
# the 8 best curve points are evaluated again on 100 episodes of their own before one becomes
# best.npz. Its greedy policies in aliased states keep flipping, and a longer run with a longer
# exploration phase gives more and better candidates. With 800,000 primitives (epsilon to 0
# over 600,000) the selected Q tables of seeds 0-7 make 2.9-5.2x (3.6x on average) a random
# policy's steps per collision (300 evaluation episodes on seeds neither training nor selection
# saw); the best curve point alone made 2.6x for seed 0 (and 2.8, 3.3, 1.8 and 2.1x for seeds
# 0-3 with 400,000 primitives). 1,200,000 primitives were no better (3.3, 2.9, 4.7x, seeds 0,
# 1 and 5).
MODULE_TRAINING: dict[str, dict] = {
    "shoot": {},
    "avoid": {
        "steps": 800_000,
        "epsilon_decay_steps": 600_000,
        "eval_every": 25_000,
        "eval_episodes": 40,
        "select_candidates": 8,
        "select_episodes": 100,
    },
}


def settings_for(module: str, **overrides) -> TrainSettings:
    """The training settings of ``module``: its own defaults, then ``overrides``."""
    if module not in MODULES:
        raise UsageError(f"unknown module {module!r}: choose shoot or avoid")
    return TrainSettings(module=module, **{**MODULE_TRAINING[module], **overrides})


class GreedyPolicy:
    """The greedy policy of a Q table that does not repeat an action that changed nothing
    (see :class:`UnchangedActions`). Ties are broken by a seeded generator.

    Args:
        q: The action values.
        seed: Seeds the tie-breaking.
    """

    def __init__(self, q: QTable, seed: int = 0) -> None:
        self.q = q
        self.rng = np.random.default_rng(seed)
        self._state: int | None = None
        self._action: int | None = None
        self._unchanged = UnchangedActions(q.n_actions)

    def __call__(self, s: int) -> int:
        """The action for state ``s``."""
        if self._state is not None:
            self._unchanged.observe(self._state, self._action, s)
        action = greedy_action(self._unchanged.mask(self.q.values[s]), self.rng)
        self._state, self._action = s, action
        return action


def greedy_policy(q: QTable, seed: int = 0) -> GreedyPolicy:
    """The greedy policy of ``q`` (see :class:`GreedyPolicy`)."""
    return GreedyPolicy(q, seed)


class Trainer:
    """Q-learning of one module; :meth:`run` trains up to a budget, resumable.

    Args:
        settings: The run's settings.
        seed: The run's seed.
        out: The run's folder (checkpoint, run.json, curve.csv, curve.png).
    """

    def __init__(self, settings: TrainSettings, seed: int, out: str | Path) -> None:
        from modsoccer.perception import check_perception

        if settings.module not in MODULES:
            raise UsageError(f"unknown module {settings.module!r}: choose shoot or avoid")
        check_perception(settings.perception)
        if settings.steps < 1:
            raise UsageError(f"--steps must be positive, got {settings.steps}")
        self.settings = settings
        self.seed = seed
        self.out = Path(out)
        self.spec: ModuleSpec = MODULES[settings.module]
        self.episode_seconds = settings.episode_seconds or self.spec.episode_seconds
        env_seq, learner_seq, eval_seq, select_seq = np.random.SeedSequence(seed).spawn(4)
        self._eval_seed = int(eval_seq.generate_state(1)[0])
        self._select_seed = int(select_seq.generate_state(1)[0])
        self.macro = module_env(
            self.spec,
            int(env_seq.generate_state(1)[0]),
            settings.perception,
            self.episode_seconds,
            settings.macro,
        )
        self.space = self.macro.space
        env = self.macro.env
        self.q = QTable(self.space.n, env.action_spec().num_values)
        self.rng = np.random.default_rng(learner_seq)
        self.explore = EpsilonGreedy(
            LinearDecay(settings.epsilon_start, settings.epsilon_end, settings.epsilon_decay_steps)
        )
        self.steps = self.episodes = self.updates = 0
        self.stage = 0 if self._lem_on else len(settings.lem.stages)
        self.window: list[bool] = []
        self.recent: list[bool] = []  # outcomes of the last RECENT training episodes
        self.curve: list[list[float]] = []
        self.wall = 0.0
        self.best_score = -np.inf
        # (curve score, steps, Q values, visits) of the best curve points, best first.
        self.candidates: list[tuple[float, int, np.ndarray, np.ndarray]] = []
        self.selection: list[dict] = []  # the final selection's scores, when it has run
        self.selection_seconds = 0.0
        self._eval_env = None
        self._apply_stage()

    # ------------------------------------------------------------------ curriculum
    @property
    def _lem_on(self) -> bool:
        return self.settings.lem.enabled and self.spec.success_event is not None

    def _apply_stage(self) -> None:
        from modsoccer.tasks import StartSettings

        task = self.macro.env.task
        stages = self.settings.lem.stages
        if self.stage < len(stages):
            task.set_start(
                StartSettings(ball_goal_distance=stages[self.stage], car_behind_ball=(0.3, 0.7))
            )
        else:
            task.set_start(StartSettings())

    def _end_of_episode(self, success: bool) -> None:
        lem = self.settings.lem
        if not self._lem_on or self.stage >= len(lem.stages):
            return
        self.window.append(success)
        self.window = self.window[-lem.window :]
        if len(self.window) == lem.window and np.mean(self.window) >= lem.advance_at:
            self.stage += 1
            self.window = []
            self._apply_stage()

    # ------------------------------------------------------------------ learning
    def _episode(self) -> None:
        s = self.macro.reset()
        settings, gamma = self.settings, self.spec.gamma
        q, rng, explore = self.q, self.rng, self.explore
        unchanged = UnchangedActions(q.n_actions)
        success = False
        while True:
            row = q.values[s]
            a = explore.select(
                unchanged.mask(row) if settings.retry_unchanged else row, self.steps, rng
            )
            step = self.macro.step(a)
            unchanged.observe(s, a, step.state)
            terminal = step.last and step.discount == 0.0
            discount = discount_for(step.k, gamma, settings.discount_mode, terminal)
            alpha = max(
                settings.alpha_min, settings.alpha / (1.0 + q.visits[s, a] / settings.alpha_visits)
            )
            q.update(s, a, step.reward, discount, step.state, alpha)
            self.steps += step.k
            self.updates += 1
            s = step.state
            success |= step.scored
            if step.last:
                break
        self.episodes += 1
        self.recent = [*self.recent[-(RECENT - 1) :], success]
        self._end_of_episode(success)

    def run(self, progress: bool = True) -> dict:
        """Train until the budget; checkpoint and evaluate at their intervals; return metrics."""
        from tqdm import tqdm

        s = self.settings
        bar = tqdm(
            total=s.steps,
            initial=min(self.steps, s.steps),
            unit="step",
            disable=not progress,
            desc=f"train {s.module}",
            leave=False,
        )
        next_ckpt = (self.steps // s.checkpoint_every + 1) * s.checkpoint_every
        next_eval = (self.steps // s.eval_every + 1) * s.eval_every if self.curve else 0
        start = time.perf_counter() - self.wall
        try:
            while self.steps < s.steps:
                if self.steps >= next_eval:
                    self.wall = time.perf_counter() - start
                    self._curve_point()
                    next_eval += s.eval_every
                before = self.steps
                self._episode()
                bar.update(min(self.steps, s.steps) - min(before, s.steps))
                if self.steps >= next_ckpt:
                    self.wall = time.perf_counter() - start
                    self.save()
                    next_ckpt += s.checkpoint_every
        finally:
            bar.close()
        self.wall = time.perf_counter() - start
        self._curve_point()
        if s.select_candidates:
            self._select()
        self.save(done=True)
        return self.curve_row(-1)

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, episodes: int, seed: int | None = None, q: QTable | None = None) -> dict:
        """Greedy evaluation of ``q`` (the table being learned if ``None``) on the module's
        task from its own (full-difficulty) start.
        """
        from modsoccer.evaluation import evaluate_policy

        if self._eval_env is None:
            self._eval_env = module_env(
                self.spec,
                self._eval_seed,
                self.settings.perception,
                self.episode_seconds,
                self.settings.macro,
            )
        # Re-seed per evaluation, so that every curve point sees the same episodes.
        self._eval_env.env.random_state.seed(self._eval_seed if seed is None else seed)
        return evaluate_policy(self._eval_env, greedy_policy(self.q if q is None else q), episodes)

    def _curve_point(self) -> None:
        m = self.evaluate(self.settings.eval_episodes)
        self.curve.append(
            [
                self.steps,
                round(self.wall, 3),
                self.episodes,
                self.stage,
                m["success_pct"],
                m["mean_return"],
                np.nan if m["mean_steps_to_shoot"] is None else m["mean_steps_to_shoot"],
                m.get("mean_steps_to_collision", np.nan),
                100.0 * float(np.mean(self.recent)) if self.recent else np.nan,
            ]
        )
        score = self._score(m)
        if score > self.best_score:
            self.best_score = score
            self._save_best(self.q, self.steps)
        if self.settings.select_candidates:
            entry = (score, self.steps, self.q.values.copy(), self.q.visits.copy())
            # A stable sort: of equal scores the earlier candidate ranks first.
            ranked = sorted([*self.candidates, entry], key=lambda c: -c[0])
            self.candidates = ranked[: self.settings.select_candidates]

    def _select(self) -> None:
        """Evaluate the candidates again on the selection's own seeds; the best is best.npz."""
        start = time.perf_counter()
        tables = [QTable.from_values(c[2], visits=c[3]) for c in self.candidates]
        self.selection = [
            {
                "steps": steps,
                "curve_score": curve_score,
                "score": self._score(
                    self.evaluate(self.settings.select_episodes, seed=self._select_seed, q=q)
                ),
            }
            for (curve_score, steps, _, _), q in zip(self.candidates, tables, strict=True)
        ]
        i = int(np.argmax([r["score"] for r in self.selection]))
        self.selection[i]["selected"] = True
        self._save_best(tables[i], self.selection[i]["steps"])
        self.selection_seconds = round(time.perf_counter() - start, 3)

    def _score(self, metrics: dict) -> float:
        """What "best" means for this module: success of shooting, or steps per collision."""
        if self.spec.success_event is not None:
            return float(metrics["success_pct"])
        return float(metrics["mean_steps_to_collision"])

    def _save_best(self, q: QTable, steps: int) -> None:
        """Keep ``q``, trained for ``steps`` primitives, as the run's best Q table."""
        self.out.mkdir(parents=True, exist_ok=True)
        meta = self._meta()
        save_checkpoint(
            self.out / BEST,
            q.to_arrays(),
            spec=meta["spec"],
            settings={**meta["settings"], "module": self.settings.module},
            seed=self.seed,
            steps=steps,
        )

    def curve_row(self, i: int) -> dict:
        """One curve point as a dict (NaN, for "never scored", as ``None``)."""
        return {
            k: (None if isinstance(v, float) and np.isnan(v) else v)
            for k, v in zip(CURVE_COLUMNS, self.curve[i], strict=True)
        }

    # ------------------------------------------------------------------ persistence
    def _meta(self) -> dict:
        return {
            "spec": space_spec(self.space),
            "settings": self.settings.comparable(),
            "seed": self.seed,
        }

    def save(self, done: bool = False) -> None:
        """Write the checkpoint, the curve (CSV, PNG) and run.json, each atomically."""
        from modsoccer.io.atomic import atomic_path

        self.out.mkdir(parents=True, exist_ok=True)
        env_state = self.macro.env.random_state.get_state()
        arrays = dict(self.q.to_arrays())
        arrays["env_rng/key"] = np.asarray(env_state[1])
        arrays["env_rng/misc"] = np.array([env_state[2], env_state[3]], np.int64)
        arrays["env_rng/gauss"] = np.array([env_state[4]])
        arrays["trainer/counters"] = np.array(
            [self.steps, self.episodes, self.updates, self.stage], np.int64
        )
        arrays["trainer/window"] = np.array(self.window, bool)
        arrays["trainer/recent"] = np.array(self.recent, bool)
        arrays["trainer/curve"] = np.array(self.curve, float).reshape(-1, len(CURVE_COLUMNS))
        arrays["trainer/wall"] = np.array([self.wall])
        arrays["trainer/best"] = np.array([self.best_score])
        shape = (-1, *self.q.values.shape)
        arrays["trainer/candidates/values"] = np.array([c[2] for c in self.candidates]).reshape(
            shape
        )
        arrays["trainer/candidates/visits"] = np.array(
            [c[3] for c in self.candidates], np.int64
        ).reshape(shape)
        arrays["trainer/candidates/meta"] = np.array(
            [c[:2] for c in self.candidates], float
        ).reshape(-1, 2)
        meta = self._meta()
        save_checkpoint(
            self.out / CHECKPOINT,
            arrays,
            spec=meta["spec"],
            settings={**meta["settings"], "module": self.settings.module},
            seed=self.seed,
            steps=self.steps,
            rng=self.rng,
        )
        with atomic_path(self.out / CURVE_CSV) as tmp, open(tmp, "w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(CURVE_COLUMNS)
            writer.writerows(self.curve)
        if self.curve:
            plot_curve(
                self.curve,
                self.out / CURVE_PNG,
                title=f"{self.settings.module}, seed {self.seed}",
                avoid=self.spec.success_event is None,
                selection=self.selection,
            )
        run = {
            "module": self.settings.module,
            "seed": self.seed,
            "done": done,
            "steps": self.steps,
            "episodes": self.episodes,
            "updates": self.updates,
            "lem_stage": self.stage,
            "wall_seconds": round(self.wall, 3),
            "settings": dataclasses.asdict(self.settings),
            "last": self.curve_row(-1) if self.curve else None,
            "selection": self.selection,
            "selection_seconds": self.selection_seconds,
        }
        with atomic_path(self.out / RUN_JSON) as tmp:
            tmp.write_text(json.dumps(run, indent=2, default=_json_default))

    def restore(self) -> None:
        """Continue from the checkpoint in ``out`` (refusing one of other settings or seed)."""
        meta = self._meta()
        path = self.out / CHECKPOINT
        if not path.is_file():
            raise UsageError(f"nothing to resume: {path} does not exist")
        ckpt = load_checkpoint(
            path,
            expect={
                "spec": meta["spec"],
                "seed": self.seed,
                "settings": {**meta["settings"], "module": self.settings.module},
            },
        )
        a = ckpt.arrays
        self.q = QTable.from_arrays(a)
        self.rng = ckpt.rng()
        misc = a["env_rng/misc"]
        self.macro.env.random_state.set_state(
            (
                "MT19937",
                a["env_rng/key"].astype(np.uint32),
                int(misc[0]),
                int(misc[1]),
                float(a["env_rng/gauss"][0]),
            )
        )
        self.steps, self.episodes, self.updates, self.stage = (
            int(v) for v in a["trainer/counters"]
        )
        self.window = [bool(v) for v in a["trainer/window"]]
        self.recent = [bool(v) for v in a["trainer/recent"]]
        self.curve = [list(map(float, row)) for row in a["trainer/curve"]]
        self.wall = float(a["trainer/wall"][0])
        self.best_score = float(a["trainer/best"][0])
        self.candidates = [
            (float(score), int(steps), values, visits)
            for (score, steps), values, visits in zip(
                a["trainer/candidates/meta"],
                a["trainer/candidates/values"],
                a["trainer/candidates/visits"],
                strict=True,
            )
        ]
        self._apply_stage()


def _json_default(value):
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def plot_curve(
    curve: list[list[float]],
    path: Path,
    title: str,
    avoid: bool = False,
    selection: list[dict] | None = None,
) -> None:
    """Success (steps per collision for the avoider) and mean return against environment
    steps and against wall seconds (PNG); the final selection's re-evaluated candidates, when
    given, are marked on the score against steps.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from modsoccer.io.atomic import atomic_path

    data = np.array(curve, float)
    fig, axes = plt.subplots(2, 2, figsize=(9, 6), sharey="row")
    for col, (x, label) in enumerate(
        [(data[:, 0], "environment steps (primitives)"), (data[:, 1], "wall seconds")]
    ):
        axes[0, col].plot(x, data[:, 7 if avoid else 4], marker="o")
        axes[1, col].plot(x, data[:, 5], marker="o", color="tab:orange")
        axes[1, col].set_xlabel(label)
    if selection:
        axes[0, 0].scatter(
            [r["steps"] for r in selection],
            [r["score"] for r in selection],
            marker="x",
            color="tab:red",
            zorder=3,
            label="re-evaluated for the selection",
        )
        chosen = [r for r in selection if r.get("selected")]
        axes[0, 0].scatter(
            [r["steps"] for r in chosen],
            [r["score"] for r in chosen],
            marker="*",
            s=160,
            color="tab:red",
            zorder=4,
            label="selected (best.npz)",
        )
        axes[0, 0].legend(fontsize="small")
    for ax in axes[:, 0]:  # primitives in thousands, so that tick labels do not collide
        ax.xaxis.set_major_formatter(plt.FuncFormatter(lambda x, _: f"{x / 1000:.0f}k"))
    axes[0, 0].set_ylabel("steps per collision" if avoid else "success of shooting (%)")
    axes[1, 0].set_ylabel("mean return")
    fig.suptitle(title)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=90)
    plt.close(fig)


def load_run(run_dir: str | Path, which: str = "last") -> tuple[TrainSettings, QTable, dict]:
    """The settings, Q table (``last`` or ``best``) and run.json of a training run folder."""
    from modsoccer.macro import MacroSettings as _Macro

    run_dir = Path(run_dir)
    run_json, ckpt = run_dir / RUN_JSON, run_dir / CHECKPOINT
    if not run_json.is_file() or not ckpt.is_file():
        raise UsageError(f"{run_dir} is not a training run: it needs {RUN_JSON} and {CHECKPOINT}")
    try:
        run = json.loads(run_json.read_text())
        raw = dict(run["settings"])
        raw["lem"] = LemSettings(
            **{k: tuple(map(tuple, v)) if k == "stages" else v for k, v in raw["lem"].items()}
        )
        raw["macro"] = _Macro(**raw["macro"])
        settings = TrainSettings(**raw)
    except (ValueError, KeyError, TypeError) as error:
        raise UsageError(f"{run_json} is damaged: {error}") from None
    if which not in ("last", "best"):
        raise UsageError(f"--which must be last or best, got {which!r}")
    path = ckpt if which == "last" else run_dir / BEST
    if not path.is_file():
        raise UsageError(f"{run_dir} holds no {path.name}")
    checkpoint = load_checkpoint(path, expect={"seed": run["seed"]})
    # The primitives trained when this Q table was saved (the best one may predate the end).
    return settings, QTable.from_arrays(checkpoint.arrays), {**run, "q_steps": checkpoint.steps}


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
    p.add_argument("--resume", action="store_true", help="continue from the checkpoint in --out")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the final metrics as JSON")
    p.set_defaults(handler=run)


def run(args) -> int:
    """Entry point of ``modsoccer train``."""
    options = {"perception": args.perception}
    if args.steps is not None:
        options["steps"] = args.steps
    settings = settings_for(args.module, **options)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out {out} is a file, not a folder")
    if not args.resume and (out / CHECKPOINT).exists():
        raise UsageError(
            f"{out} already holds a run: pass --resume to continue it, or another --out"
        )
    trainer = Trainer(settings, args.seed, out)
    if args.resume:
        trainer.restore()
    final = trainer.run(progress=not args.no_progress)
    result = {"module": args.module, "seed": args.seed, "out": str(out), **final}
    print(
        json.dumps(result, default=_json_default)
        if args.json
        else " ".join(f"{k}={v}" for k, v in result.items())
    )
    return 0
