"""Greedy evaluation of learned behaviours (the paper's Table 1 columns) and ``steps(i, s)``.

What is counted:
- Steps are *primitives* (0.1 s control steps), not macro-actions: a macro-action's length
  depends on the state space, primitives are physical time.
- Success of shooting: the share of episodes that end in a goal within the time limit.
- Steps to shooting: mean primitives from the start to the goal, over successful episodes.
- Steps to collision: the mean number of primitives between collisions, over all evaluation
  episodes together (all primitives / all collisions), as the paper's Table 1 reports it
  (there it exceeds the steps to shooting, so it spans episodes). A collision is a contact
  that begins. With no collision at all, the total is reported and flagged as censored.
  Steps to the *first* collision of each episode, censored at the episode's length, are
  reported beside it.
- Where the other episodes went (the ball out of the field, or the time limit) and the share
  of primitives with car and keeper touching: what explains a method's two figures.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

from modsoccer.behaviours.spec import MODULES, module_env, run_states
from modsoccer.control.episodes import StatePolicy, macro_episode
from modsoccer.control.macro import MacroEnv, MacroSettings
from modsoccer.errors import UsageError
from modsoccer.hidden.refine import table_policy
from modsoccer.io.provenance import warn_versions
from modsoccer.learning.runfolder import load_run, read_run_json
from modsoccer.perception import profiles

HALF_VIEW = math.radians(67.0) / 2  # half the car camera's horizontal field of view


@dataclass(frozen=True)
class EpisodeResult:
    """One evaluation episode."""

    primitives: int
    scored: bool
    first_collision: int | None
    collisions: int
    ret: float
    collisions_unseen: int = 0  # collisions with the keeper outside the car camera's view
    contact_primitives: int = 0  # primitives with car and keeper touching
    ended: str = ""  # "goal", "ball_out" or "time_limit" (see :func:`episode_end`)


ENDS = ("goal", "ball_out", "time_limit")


def episode_end(step) -> str:
    """How an episode ended, from its last macro-step: a goal, the ball out of the field (a
    true terminal without a goal), or the time limit (the episode cut with discount 1).
    """
    if step.scored:
        return "goal"
    return "ball_out" if step.discount == 0.0 else "time_limit"


def run_episode(macro: MacroEnv, policy: StatePolicy, trace: list | None = None) -> EpisodeResult:
    """One episode of ``policy`` through macro-actions (:func:`macro_episode`), counted.

    Args:
        macro: The environment, seen through the policy's state space.
        policy: Chooses an action for a state.
        trace: When given, ``(state, primitives so far)`` is appended at every decision.
    """
    primitives = collisions = unseen = contact = 0
    first = None
    ret = 0.0
    for decision in macro_episode(macro, policy):
        if trace is not None:
            trace.append((decision.state, primitives))
        step = decision.step
        if step.first_collision is not None and first is None:
            first = primitives + step.first_collision
        primitives += step.k
        collisions += step.collisions
        unseen += sum(abs(b) > HALF_VIEW for b in step.collision_bearings)
        contact += step.contact_primitives
        ret += step.reward
    return EpisodeResult(
        primitives, step.scored, first, collisions, ret, unseen, contact, episode_end(step)
    )


def summarise(results: list[EpisodeResult], keeper: bool = True) -> dict:
    """The Table 1 metrics of a list of episodes (collision figures only with a keeper)."""
    n = len(results)
    goals = [r for r in results if r.scored]
    out = {
        "episodes": n,
        "success_pct": 100.0 * len(goals) / n if n else float("nan"),
        "mean_steps_to_shoot": float(np.mean([r.primitives for r in goals])) if goals else None,
        "mean_return": float(np.mean([r.ret for r in results])),
        "mean_primitives": float(np.mean([r.primitives for r in results])),
        # Where the episodes that did not score went: the ball out, or the clock.
        **{
            f"{end}_pct": 100.0 * sum(r.ended == end for r in results) / n if n else float("nan")
            for end in ENDS[1:]
        },
    }
    if keeper:
        total = sum(r.primitives for r in results)
        collisions = sum(r.collisions for r in results)
        first = [
            r.first_collision if r.first_collision is not None else r.primitives for r in results
        ]
        out |= {
            "mean_steps_to_collision": total / collisions if collisions else float(total),
            "collisions_censored": collisions == 0,
            "collisions": collisions,
            "mean_steps_to_first_collision": float(np.mean(first)),
            "no_collision_pct": 100.0 * sum(r.first_collision is None for r in results) / n,
            # Where the keeper hit from: outside the camera's 67 degrees, the car saw nothing.
            "collisions_unseen_pct": (
                100.0 * sum(r.collisions_unseen for r in results) / collisions
                if collisions
                else None
            ),
            # A pinned car touches the keeper for seconds: a collision every collision gap.
            "contact_pct": 100.0 * sum(r.contact_primitives for r in results) / total
            if total
            else 0.0,
        }
    return out


def evaluate_policy(
    macro: MacroEnv,
    policy: StatePolicy,
    episodes: int,
    occupancy: bool = False,
    per_episode: bool = False,
) -> dict:
    """Run ``episodes`` episodes and summarise them. With ``occupancy``, a policy that counts
    its decisions per state (``policy.visits``, as
    :class:`~modsoccer.learning.greedy.GreedyPolicy` does) adds them under ``"visits"``. With
    ``per_episode``, each episode's goal, primitives and collisions are added under
    ``"per_episode"`` (lists), from which intervals over episodes are bootstrapped.
    """
    results = [run_episode(macro, policy) for _ in range(episodes)]
    out = summarise(results, keeper=macro.env.task.has_keeper)
    if per_episode:
        out["per_episode"] = {
            "scored": [int(r.scored) for r in results],
            "primitives": [r.primitives for r in results],
            "collisions": [r.collisions for r in results],
        }
    visits = getattr(policy, "visits", None) if occupancy else None
    if visits is not None:
        out["visits"] = dict(visits)
    return out


def steps_to_goal(macro: MacroEnv, policy: StatePolicy, episodes: int, n_states: int) -> np.ndarray:
    """``steps(i, s)`` of the paper (section 3.2): mean primitives to the goal from each state.

    Measured by rollouts of the (learned, greedy) policy: every decision point of a successful
    episode contributes the primitives left until its goal. States never seen on the way to a
    goal get NaN.
    """
    return steps_to_goal_counts(macro, policy, episodes, n_states)[0]


def steps_to_goal_counts(
    macro: MacroEnv, policy: StatePolicy, episodes: int, n_states: int
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`steps_to_goal`, and how many decisions on the way to a goal each mean is of."""
    total = np.zeros(n_states)
    count = np.zeros(n_states)
    for _ in range(episodes):
        trace: list = []
        result = run_episode(macro, policy, trace)
        if not result.scored:
            continue
        for s, t in trace:
            total[s] += result.primitives - t
            count[s] += 1
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1), np.nan), count


def evaluate_run(
    run_dir: str,
    episodes: int,
    perception: str | None = None,
    seed: int = 12345,
    which: str = "last",
    profile: str | None = None,
    vision: str = "fixed",
) -> dict:
    """Greedy evaluation of a training run's Q table on its module's task, in the reality-gap
    ``profile`` (:mod:`modsoccer.perception.profiles`) seen by ``vision``: both other than
    their defaults evaluate with the camera unless ``perception`` says otherwise (and a
    profile that perturbs the image refuses ``projected``, which renders none).
    """
    if episodes < 1:
        raise UsageError(f"--episodes must be positive, got {episodes}")
    run = load_run(run_dir, which)
    if run.record.get("kind", "module") != "module":
        raise UsageError(f"{run_dir} is not a module's training run: evaluate it with its own tool")
    settings = run.settings
    gap = not profiles.profile(profile).clean or vision != "fixed"
    perception = perception or ("camera" if gap else settings["perception"])
    macro = module_env(
        MODULES[settings["module"]],
        seed,
        perception,
        settings["episode_seconds"],
        MacroSettings(**settings["macro"]),
        keeper=settings.get("keeper"),  # runs made before the keeper was a setting have none
        states=run_states(settings),
        world=settings.get("world"),
        profile=profile,
        vision=vision,
    )
    metrics = evaluate_policy(macro, table_policy(run.q, context=run.context), episodes)
    return {
        "module": settings["module"],
        "run": str(run_dir),
        "which": which,
        "perception": perception,
        "world_profile": profiles.canonical(profile),
        "vision": vision,
        "seed": seed,
        "train_steps": run.record["q_steps"],
        **metrics,
    }


def evaluate_random(
    module: str,
    episodes: int,
    perception: str = "projected",
    seed: int = 12345,
) -> dict:
    """The baseline: uniformly random actions (through macro-actions) on a module's task."""
    if module not in MODULES:
        raise UsageError(f"unknown module {module!r}: choose shoot or avoid")
    if episodes < 1:
        raise UsageError(f"--episodes must be positive, got {episodes}")
    macro = module_env(MODULES[module], seed, perception)
    rng = np.random.default_rng(seed)
    n_actions = macro.env.action_spec().num_values
    metrics = evaluate_policy(macro, lambda s: int(rng.integers(n_actions)), episodes)
    return {"module": module, "policy": "random", "perception": perception, "seed": seed, **metrics}


def add_parser(subparsers) -> None:
    """Register ``modsoccer evaluate``."""
    p = subparsers.add_parser(
        "evaluate", help="greedy evaluation of a training run", description=__doc__.splitlines()[0]
    )
    p.add_argument("--run", dest="run_dir", help="the training run folder")
    p.add_argument(
        "--baseline",
        choices=("random",),
        help="evaluate a baseline policy instead of a run (needs --module)",
    )
    p.add_argument("--module", help="with --baseline: shoot or avoid")
    p.add_argument("--episodes", type=int, default=100, help="evaluation episodes")
    p.add_argument("--perception", default=None, help="projected or camera (default: as trained)")
    p.add_argument("--seed", type=int, default=12345, help="seed of the evaluation episodes")
    p.add_argument(
        "--world",
        default=None,
        help="a reality-gap profile: clean (default), lab, harsh, then name=low:high changes "
        "(modsoccer gap profiles lists them); with the camera: projected has no image",
    )
    p.add_argument(
        "--vision", default="fixed", help="fixed, adaptive or calibrated colour thresholds"
    )
    p.add_argument(
        "--which",
        default="last",
        choices=("last", "best"),
        help="the run's final Q table, or its best one (best.npz: see modsoccer train)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=run)


def run(args) -> int:
    """Entry point of ``modsoccer evaluate``."""
    if args.baseline:
        if not args.module:
            raise UsageError("--baseline needs --module shoot or --module avoid")
        result = evaluate_random(
            args.module, args.episodes, args.perception or "projected", args.seed
        )
    elif args.run_dir:
        warn_versions(read_run_json(args.run_dir).get("provenance"), args.run_dir)
        result = evaluate_run(
            args.run_dir,
            args.episodes,
            args.perception,
            args.seed,
            args.which,
            args.world,
            args.vision,
        )
    else:
        raise UsageError("give --run DIR, or --baseline random --module NAME")
    print(json.dumps(result) if args.json else " ".join(f"{k}={v}" for k, v in result.items()))
    return 0
