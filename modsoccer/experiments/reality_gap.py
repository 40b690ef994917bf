"""The reality gap measured (issue 24): vision's per-object state agreement with the
privileged poses' ground truth under a profile, and the paper's methods, trained clean,
evaluated under one (``modsoccer gap agreement|methods|profiles``).

``agreement`` rolls out seeded episodes of ``shoot_avoid`` with the camera on, in a profile,
and compares each object's discrete state as vision reads it from the (perturbed) frame with
the state the projected path gives from the poses through the camera as mounted this episode
(tilt and field of view included: a wrong camera pose is the policy's problem, which domain
randomisation addresses, not vision's): the ground truth. A frame is compared with the truth
of the moment it shows: with latency, the poses of ``latency`` steps before (vision cannot
see what has not arrived; what latency costs shows in the methods' drop).

``methods`` re-evaluates the coordinators of a ``modsoccer reproduce`` folder under profiles,
with the camera, each on the first episodes of its own held-out seed. The profile's draws are
seeded by the episode, so an episode under ``lab`` is the ``clean`` one perturbed, and each
method's share of its clean figures gets a paired bootstrap interval.
"""

from __future__ import annotations

import json
import os
from collections import deque
from pathlib import Path

import numpy as np
from dm_control.rl.control import PhysicsError

import modsoccer
from modsoccer import states
from modsoccer.control.scripted import mixed_policy
from modsoccer.coordination.learner import Evaluator
from modsoccer.coordination.runs import EVALUATION, load_coordinator, read_result
from modsoccer.errors import UsageError
from modsoccer.experiments.job import Job, Outcome
from modsoccer.experiments.runner import run_jobs
from modsoccer.experiments.statistics import RESAMPLES, SEED, STATISTICS, Episodes
from modsoccer.io.atomic import write_json
from modsoccer.learning.runfolder import RUN_JSON
from modsoccer.perception import adaptive, profiles, reality
from modsoccer.perception.projection import Projector

OBJECTS = ("ball", "goal", "lines", "keeper")


def object_spaces() -> dict[str, states.StateSpace]:
    """Fresh state spaces of each object, as the composite (the paper's 11 x 23 x 4 x 11)
    reads them, keyed by :data:`OBJECTS`.
    """
    shooting, avoiding = states.shoot_avoid_space().spaces
    return dict(zip(OBJECTS, (*shooting.spaces, avoiding), strict=True))


def agreement(
    prof: str | profiles.Profile,
    seeds: tuple[int, ...] = (0, 1, 2),
    episodes: int = 2,
    steps: int = 100,
    vision: str = "fixed",
    chase_share: float = 0.5,
    fit_goal: bool = False,
) -> dict:
    """Per-object state agreement (%) of vision under ``prof`` with the ground truth.

    Each step follows the scripted chase policy with probability ``chase_share`` and a random
    primitive otherwise (as :func:`modsoccer.experiments.diagnostics.compare` does).
    ``fit_goal``: the goal's blob from its fitted pose (:mod:`modsoccer.perception.goal_pose`).

    Returns:
        ``{"profile", "vision", "frames", "agreement": {object: %}, "all": %}``; with
        ``fit_goal``, also ``"goal_fit"``: frames fitted, and those that kept the mask's blob,
        by reason.
    """
    prof = profiles.profile(prof)
    same = dict.fromkeys(OBJECTS, 0)
    together = frames = 0
    fits = {"fitted": 0, "fallback": {}}
    for seed in seeds:
        env = modsoccer.load("shoot_avoid", seed=seed)
        gap = reality.attach(env, prof)
        perceive = adaptive.perceiver(vision, env, fit_goal=fit_goal)
        projector = Projector(env)
        policy = mixed_policy(np.random.default_rng(seed), chase_share)
        for _ in range(episodes):
            timestep = env.reset()
            projector.follow_camera(env.physics)
            latency = gap.draw.get("latency", 0) if gap is not None else 0
            seen_spaces, true_spaces = object_spaces(), object_spaces()
            truths: deque = deque()
            for _ in range(steps):
                seen = perceive(timestep)
                truth = projector.percept(env.physics)
                if not truths:
                    truths.extend([truth] * latency)
                truths.append(truth)
                shown = truths.popleft()
                agree = [
                    seen_spaces[k].encode(seen) == true_spaces[k].encode(shown) for k in OBJECTS
                ]
                for k, ok in zip(OBJECTS, agree, strict=True):
                    same[k] += ok
                together += all(agree)
                frames += 1
                if timestep.last():
                    break
                timestep = env.step(policy(timestep.observation))
        env.close()
        stats = getattr(getattr(perceive, "goal_fit", None), "stats", None)
        if stats is not None:
            fits["fitted"] += stats.fitted
            for why, n in stats.fallback.items():
                fits["fallback"][why] = fits["fallback"].get(why, 0) + n
    pct = {k: 100.0 * v / frames for k, v in same.items()}
    result = {
        "profile": prof.name,
        "vision": vision,
        "frames": frames,
        "agreement": pct,
        "all": 100.0 * together / frames,
    }
    if fit_goal:
        result["goal_fit"] = fits
    return result


def method_folders(experiment: str | Path, methods: tuple[str, ...] | None = None) -> list[Path]:
    """The finished coordinators of a reproduce folder (``seed<S>/<method>``), in order."""
    root = Path(experiment)
    found = sorted(p.parent for p in root.glob(f"seed*/*/{EVALUATION}"))
    found = [p for p in found if methods is None or p.name in methods]
    if not found:
        raise UsageError(f"{root} holds no finished coordinator (seed*/METHOD/{EVALUATION})")
    return found


def learned_randomised(folder: Path, result: dict | None = None) -> bool:
    """Whether the coordinator in ``folder`` (its ``evaluation.json``, ``result`` if given)
    or one of the modules it coordinates learned with domain randomisation (``randomise``).

    A module is read where the evaluation names it, else in the experiment's own
    ``seed<S>/modules/<module>`` (where it moved with the folder).
    """
    result = read_result(folder / EVALUATION) if result is None else result
    if (result or {}).get("settings", {}).get("randomise"):
        return True
    for name, path in (result or {}).get("modules", {}).items():
        for run in (Path(path) / RUN_JSON, folder.parent / "modules" / name / RUN_JSON):
            if run.is_file():
                if json.loads(run.read_text()).get("settings", {}).get("randomise"):
                    return True
                break
    return False


def evaluate_folder(
    folder: Path, prof: str | None, episodes: int, vision: str = "fixed", perception=None
) -> dict:
    """One coordinator greedily on its own held-out episodes (the first ``episodes``), under
    ``prof``; the camera unless ``perception`` says otherwise for a clean profile.
    """
    result = read_result(folder / EVALUATION) or {}
    # The table the experiment's own held-out evaluation used (a learner's last or best).
    coordinator, table, s, mapper = load_coordinator(folder, result.get("table", "best"))
    if mapper is not None:
        raise UsageError(f"{folder}: a table with split hidden states is not evaluated here")
    evaluator = Evaluator(
        perception or "camera",
        s.episode_seconds,
        s.macro,
        s.keeper,
        coordinator.modules.states,
        s.world,
        prof,
        vision,
    )
    return evaluator(table, episodes, int(result["eval_seed"]), per_episode=True)


def paired_ratio(
    clean: list[Episodes], other: list[Episodes], statistic: str, confidence: float = 0.95
) -> tuple[float, float, float]:
    """``other``'s figure over ``clean``'s (means over runs), and its interval by a paired
    bootstrap over episodes: within each run the same resampled episodes for both (the
    profile's episodes are the clean ones, perturbed). The runs stay as they are: the
    question is what these trained tables lose, and with two runs a bootstrap over runs
    says little but that there are two.
    """
    fn = STATISTICS[statistic]

    def mean(runs: list[Episodes]) -> float:
        return float(np.nanmean([fn(r, np.arange(len(r.scored))[None])[0] for r in runs]))

    rng = np.random.default_rng(SEED)
    idx = [rng.integers(len(r.scored), size=(RESAMPLES, len(r.scored))) for r in clean]
    c = np.stack([fn(r, i) for r, i in zip(clean, idx, strict=True)], axis=1)
    o = np.stack([fn(r, i) for r, i in zip(other, idx, strict=True)], axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratios = np.nanmean(o, axis=1) / np.nanmean(c, axis=1)
    tail = 100.0 * (1.0 - confidence) / 2.0
    low, high = np.nanpercentile(ratios[np.isfinite(ratios)], [tail, 100.0 - tail])
    return mean(other) / mean(clean), float(low), float(high)


def evaluate_job(folder: str, world: str, episodes: int, vision: str = "fixed") -> dict:
    """One coordinator under one profile, a job of :func:`evaluate_methods`: ``{"metrics":
    ...}``, or ``{"failed": message}`` where a world draw made the physics diverge (one the
    simulation cannot hold, docs/decisions.md: reported, and the others still measured).
    """
    try:
        return {"metrics": evaluate_folder(Path(folder), world, episodes, vision)}
    except PhysicsError as error:
        return {"failed": str(error)}


def evaluate_methods(
    experiment: str | Path,
    worlds: list[str],
    episodes: int,
    vision: str = "fixed",
    methods: tuple[str, ...] | None = None,
    progress=None,
    workers: int = 1,
) -> dict:
    """Every finished coordinator of ``experiment`` under each profile of ``worlds``, with the
    camera, on the first ``episodes`` of its held-out episodes.

    Each (profile, coordinator) is seeded by its own held-out episodes, so ``workers``
    processes give the sequential results, in the same order.

    Args:
        experiment: A ``modsoccer reproduce`` folder.
        worlds: Profile specs.
        episodes: Held-out episodes a coordinator.
        vision: ``fixed``, ``adaptive`` or ``calibrated``.
        methods: The methods to evaluate; ``None``: all.
        progress: ``(world, folder, metrics)`` called as each evaluation ends.
        workers: Evaluations at once, each in a process of its own; 1 runs them here.

    Returns:
        ``{"episodes", "vision", "worlds", "runs": {world: {method: [per-run metrics]}}}``,
        each run's metrics as :func:`~modsoccer.behaviours.evaluation.evaluate_policy` gives
        them (with ``per_episode``), and ``failed`` (world, folder, error) where one failed.
    """
    if episodes < 1:
        raise UsageError(f"--episodes must be positive, got {episodes}")
    if workers < 1:
        raise UsageError(f"--workers must be at least 1, got {workers}")
    worlds = [profiles.canonical(w) for w in worlds]
    folders = method_folders(experiment, methods)
    tasks = [(world, folder) for world in worlds for folder in folders]
    done: dict[tuple[str, Path], dict] = {}

    def finish(world: str, folder: Path, result: dict) -> None:
        done[world, folder] = result
        if progress is not None and "metrics" in result:
            progress(world, folder, result["metrics"])

    if workers == 1:
        for world, folder in tasks:
            finish(world, folder, evaluate_job(str(folder), world, episodes, vision))
    else:
        jobs = {
            f"{world} {folder}": Job(
                f"{world} {folder}",
                "modsoccer.experiments.reality_gap:evaluate_job",
                {"folder": str(folder), "world": world, "episodes": episodes, "vision": vision},
            )
            for world, folder in tasks
        }
        by_name = {name: task for name, task in zip(jobs, tasks, strict=True)}

        def collected(outcome: Outcome) -> None:
            result = outcome.summary if outcome.ok else {"failed": outcome.error}
            finish(*by_name[outcome.name], result)

        run_jobs(list(jobs.values()), workers, progress=False, on_done=collected)
    runs: dict = {w: {} for w in worlds}
    failed = []
    for world, folder in tasks:  # in the sequential order, whatever order they ended in
        result = done[world, folder]
        if "failed" in result:
            failed.append({"world": world, "folder": str(folder), "error": result["failed"]})
        else:
            runs[world].setdefault(folder.name, []).append(result["metrics"])
    out = {"episodes": episodes, "vision": vision, "worlds": worlds, "runs": runs}
    # Tables learned with domain randomisation are told apart from those learned clean.
    randomised = sorted({f.name for f in folders if learned_randomised(f)})
    out |= {"randomised": randomised} if randomised else {}
    return out | ({"failed": failed} if failed else {})


def drops(runs: dict, baseline: str = "clean") -> list[dict]:
    """Each method's figures under each label of ``runs`` (label -> method -> per-run
    metrics, in seed order), and their share of ``baseline``'s (the camera in the clean world)
    with paired bootstrap intervals over the runs and episodes both have (the first ones: a
    profile's episodes are the clean ones perturbed): one row per (label, method).
    """
    rows = []
    for label, methods in runs.items():
        for method, metrics in methods.items():
            row = {"world": label, "method": method, "runs": len(metrics)}
            eps = [Episodes.of(m) for m in metrics]
            row["episodes"] = int(sum(len(e.scored) for e in eps))
            base = runs.get(baseline, {}).get(method)
            if base is not None:
                base, paired = _common([Episodes.of(m) for m in base], eps)
            for stat in ("success_pct", "steps_to_collision"):
                fn = STATISTICS[stat]
                row[stat] = float(
                    np.nanmean([fn(e, np.arange(len(e.scored))[None])[0] for e in eps])
                )
                if base is not None:
                    ratio, lo, hi = paired_ratio(base, paired, stat)
                    row[f"{stat}_share"] = ratio
                    row[f"{stat}_share_ci"] = [lo, hi]
            rows.append(row)
    return rows


def closed_gaps(runs: dict, baseline: str = "clean", confidence: float = 0.95) -> list[dict]:
    """How much of each world's gap each remedy closes: for a label ``W`` of ``runs`` (label
    -> method -> per-run metrics) and each label ``W / ...`` (a remedy under ``W``: another
    vision, tables learned randomised), the share ``(remedy - W) / (baseline - W)`` of the six
    methods' mean figure, with a paired bootstrap interval (every method's runs resampled by
    the same episodes under the three labels: they are the same held-out episodes).

    Only methods all three labels have count, each run cut to the episodes all three have.
    Returns one row per (world, remedy, statistic).
    """
    rows = []
    for world in sorted(runs):
        if world == baseline or " / " in world or baseline not in runs:
            continue
        for remedy in sorted(label for label in runs if label.startswith(f"{world} / ")):
            labels = (baseline, world, remedy)
            methods = sorted(set.intersection(*(set(runs[label]) for label in labels)))
            if not methods:
                continue
            triples = []  # per method, per run: its three labels' episodes, cut alike
            for method in methods:
                per_label = [[Episodes.of(m) for m in runs[label][method]] for label in labels]
                triples.append([list(run) for run in zip(*_common(*per_label), strict=True)])
            rng = np.random.default_rng(SEED)
            draws = [[rng.integers(len(c[0].scored), size=(RESAMPLES, len(c[0].scored)))
                      for c in cut] for cut in triples]  # fmt: skip
            for stat in ("success_pct", "steps_to_collision"):
                fn = STATISTICS[stat]
                c, w, r = (_mean_level(triples, None, i, fn)[0] for i in range(3))
                cs, ws, rs = (_mean_level(triples, draws, i, fn) for i in range(3))
                with np.errstate(invalid="ignore", divide="ignore"):
                    shares = (rs - ws) / (cs - ws)
                tail = 100.0 * (1.0 - confidence) / 2.0
                finite = shares[np.isfinite(shares)]
                # No gap in any resample (the world costs nothing here): nothing to close.
                low, high = np.percentile(finite, [tail, 100.0 - tail]) if finite.size else (
                    np.nan, np.nan)  # fmt: skip
                rows.append(
                    {
                        "world": world,
                        "remedy": remedy,
                        "statistic": stat,
                        "methods": methods,
                        "clean": float(c),
                        "gap": float(w),
                        "remedied": float(r),
                        "closed": float((r - w) / (c - w)) if c != w else float("nan"),
                        "closed_ci": [float(low), float(high)],
                    }
                )
    return rows


def _mean_level(triples: list, draws: list | None, i: int, fn) -> np.ndarray:
    """The ``i``-th label's figure ``fn`` of :func:`closed_gaps`' runs, the mean over methods
    of their runs' mean: on the resampled episodes ``draws``, or on all of them (``None``).
    """
    per_method = []
    for m, cut in enumerate(triples):
        per_run = [
            fn(c[i], np.arange(len(c[i].scored))[None] if draws is None else draws[m][k])
            for k, c in enumerate(cut)
        ]
        per_method.append(np.nanmean(np.stack(per_run), axis=0))
    return np.nanmean(np.stack(per_method), axis=0)


def _common(*labels: list[Episodes]) -> list[list[Episodes]]:
    """Several labels' runs paired for comparison: runs are in seed order in every source, so
    a label with fewer runs (seed 0 alone) is paired with the others' first ones, and each
    run is cut to the episodes all labels have (a profile's episodes are the clean ones,
    perturbed). One list of runs per label.
    """
    runs = list(zip(*labels, strict=False))
    cut = [[_first(r, min(len(x.scored) for x in run)) for r in run] for run in runs]
    return [[run[i] for run in cut] for i in range(len(labels))]


def _first(run: Episodes, n: int) -> Episodes:
    """A run's first ``n`` episodes."""
    cut = (None if a is None else a[:n] for a in (run.primitives, run.collisions))
    return Episodes(run.scored[:n], *cut)


def merge(sources: list[str | Path]) -> dict:
    """Results to compare, label -> method -> per-run metrics: each source a ``gap methods``
    result (its worlds, labelled ``WORLD`` or ``WORLD / VISION``) or a ``modsoccer
    reproduce`` folder (its held-out evaluations, labelled by its evaluation world, vision,
    and ``randomised`` where a method learned with domain randomisation; a clean world's by
    the perception it was evaluated with, as the coordinator learned).
    """
    runs: dict = {}
    for source in sources:
        path = Path(source)
        if path.is_dir():
            for folder in method_folders(path):
                result = read_result(folder / EVALUATION)
                label = result.get("world_profile", "clean")
                if label == "clean" and "vision" not in result:  # evaluated as it learned
                    label += f" / {result.get('settings', {}).get('perception', 'projected')}"
                if result.get("vision", "fixed") != "fixed":
                    label += f" / {result['vision']}"
                if learned_randomised(folder, result):
                    label += " / randomised"
                runs.setdefault(label, {}).setdefault(folder.name, []).append(result)
            continue
        try:
            result = json.loads(path.read_text())
        except (OSError, ValueError):
            raise UsageError(
                f"{path}: not a gap methods result (JSON) or a reproduce folder"
            ) from None
        randomised = set(result.get("randomised", ()))
        for world, methods in result["runs"].items():
            label = world if result["vision"] == "fixed" else f"{world} / {result['vision']}"
            for method, metrics in methods.items():
                own = f"{label} / randomised" if method in randomised else label
                runs.setdefault(own, {}).setdefault(method, []).extend(metrics)
    return runs


# ------------------------------------------------------------------------------- command
def add_parser(subparsers) -> None:
    """Register ``modsoccer gap``."""
    p = subparsers.add_parser(
        "gap",
        help="the reality gap: vision's agreement and the methods' drop under a world profile",
        description=__doc__.splitlines()[0],
    )
    p.add_argument(
        "what",
        choices=("agreement", "methods", "table", "profiles"),
        help="agreement or methods: measure; table: the drops of --result files; profiles: list",
    )
    p.add_argument(
        "--world",
        action="append",
        default=None,
        help="a world profile (clean, lab, harsh, then name=low:high changes); repeat for "
        "several (methods: add clean for the shares)",
    )
    p.add_argument(
        "--vision",
        default="fixed",
        help="fixed, adaptive, or calibrated (per episode, from its first labelled frames)",
    )
    p.add_argument(
        "--fit-goal",
        action="store_true",
        help="agreement, adaptive or calibrated vision: the goal's blob from its pose fitted "
        "to the frame (perception/goal_pose.py)",
    )
    p.add_argument("--experiment", help="methods: a modsoccer reproduce folder")
    p.add_argument("--methods", default=None, help="methods: names separated by commas")
    p.add_argument("--episodes", type=int, default=None, help="episodes (a run, or a seed)")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1], help="agreement: seeds")
    p.add_argument("--steps", type=int, default=80, help="agreement: steps an episode")
    p.add_argument(
        "--each", action="store_true", help="agreement: also each perturbation of the profile alone"
    )
    p.add_argument(
        "--result",
        action="append",
        default=None,
        help="table: a gap methods result (JSON) or a reproduce folder; repeat",
    )
    p.add_argument(
        "--workers", type=int, default=None, help="methods: processes (default: all cores)"
    )
    p.add_argument("--out", default=None, help="write the result as JSON here")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=run)


def run(args) -> int:
    """Entry point of ``modsoccer gap``."""
    worlds = args.world or ["lab"]
    adaptive.extractor(args.vision)  # an unknown vision is refused before any work
    for world in worlds:
        profiles.profile(world)
    if args.what == "profiles":
        print("\n".join(profiles.describe()))
        return 0
    if args.what == "agreement":
        result = _agreement_command(args, worlds)
    elif args.what == "table":
        if not args.result:
            raise UsageError("gap table needs --result FILE (repeat for several)")
        merged = merge(args.result)
        result = {"rows": drops(merged), "closed": closed_gaps(merged)}
        if not args.json:
            for row in result["rows"]:
                print(_row_line(row))
            for row in result["closed"]:
                print(_closed_line(row))
    else:
        if not args.experiment:
            raise UsageError("gap methods needs --experiment DIR (a modsoccer reproduce folder)")
        methods = tuple(args.methods.split(",")) if args.methods else None
        result = evaluate_methods(
            args.experiment,
            worlds,
            args.episodes or 30,
            args.vision,
            methods,
            progress=None if args.json else _progress,
            workers=args.workers or os.cpu_count() or 1,
        )
        result["rows"] = drops(result["runs"])
        if not args.json:
            for row in result["rows"]:
                print(_row_line(row))
            for fail in result.get("failed", []):
                print(f"failed: {fail['world']} {fail['folder']}: {fail['error']}")
    if args.out:
        write_json(Path(args.out), result)
    if args.json:
        print(json.dumps(result))
    return 0


def _agreement_command(args, worlds: list[str]) -> dict:
    rows = []
    for world in worlds:
        prof = profiles.profile(world)
        parts = [prof] + ([prof.only(n) for n in prof.names()] if args.each else [])
        for part in parts:
            r = agreement(
                part,
                tuple(args.seeds),
                args.episodes or 2,
                args.steps,
                args.vision,
                fit_goal=args.fit_goal,
            )
            r["of"] = prof.name
            rows.append(r)
            if not args.json:
                cells = " ".join(f"{k}={v:.1f}" for k, v in r["agreement"].items())
                print(f"{r['profile']}: {cells} all={r['all']:.1f} ({r['frames']} frames)")
                if "goal_fit" in r:
                    print(f"  goal fit: {r['goal_fit']}")
    return {"vision": args.vision, "rows": rows}


def _progress(world: str, folder: Path, metrics: dict) -> None:
    print(
        f"  {world} {folder.parent.name}/{folder.name}: success {metrics['success_pct']:.1f} %, "
        f"steps to collision {metrics.get('mean_steps_to_collision', float('nan')):.1f}",
        flush=True,
    )


def _closed_line(row: dict) -> str:
    lo, hi = row["closed_ci"]
    return (
        f"{row['remedy']} closes {100 * row['closed']:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}] of "
        f"{row['world']}'s gap in {row['statistic']} (mean of {len(row['methods'])} methods: "
        f"clean {row['clean']:.1f}, {row['world']} {row['gap']:.1f}, with it {row['remedied']:.1f})"
    )


def _row_line(row: dict) -> str:
    out = f"{row['world']} {row['method']}: success {row['success_pct']:.1f} %"
    if "success_pct_share" in row:
        lo, hi = row["success_pct_share_ci"]
        out += f" ({100 * row['success_pct_share']:.0f} % of clean, {100 * lo:.0f}-{100 * hi:.0f})"
    out += f", steps to collision {row['steps_to_collision']:.1f}"
    if "steps_to_collision_share" in row:
        lo, hi = row["steps_to_collision_share_ci"]
        out += f" ({100 * row['steps_to_collision_share']:.0f} %, {100 * lo:.0f}-{100 * hi:.0f})"
    return out
