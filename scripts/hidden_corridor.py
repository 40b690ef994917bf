"""Measure hidden-state detection on the aliased corridor: precision and recall over seeds.

Phase 1, one detection: for each seed, Q-learning runs on
:class:`modsoccer.hidden.AliasedCorridor` without splitting, then every detector configuration
(criterion x preparation x threshold) examines the same table. A state flagged is a true
positive if the corridor aliases it, a false positive otherwise; the aliased state missed is
a false negative.

Phase 2, learning with splits: for the configurations named by ``--split-configs`` each seed
learns three times as long, detecting and splitting every ``--episodes`` episodes. A state
flagged after the aliased one was split is a false positive (nothing else is hidden); the
corridor counts as solved when the greedy policy walks it without a penalty.

    .venv/bin/python scripts/hidden_corridor.py --seeds 20
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np

from modsoccer.hidden import (
    AliasedCorridor,
    CorridorLearning,
    DetectionSettings,
    detect_hidden,
    greedy_walk,
    learn_corridor,
)

CRITERIA = ("aic", "bic", "lrt")
PREPARATIONS = ("detrended", "increments", "values")
THRESHOLDS = (1, 2, 3)
# The likelihood-ratio test at other levels than the default 0.001.
LEVELS = ("lrt@0.05/increments/1", "lrt@0.01/increments/1", "lrt@0.0001/increments/1")


@dataclasses.dataclass(frozen=True)
class Args:
    """Command-line settings."""

    seeds: int = 20
    """Seeds 0 .. seeds - 1."""
    episodes: int = 3000
    """Episodes learned before a detection."""
    alpha_min: float = 0.02
    """The learning rate's floor (the soccer learner's; 0: it decays as 1 / visits for ever)."""
    slip: float = 0.2
    """The corridor's slip probability."""
    window: int = 300
    """Recorded values examined per series (the table's history length)."""
    split_configs: str = "lrt/detrended/1,bic/detrended/1,lrt/increments/1,aic/values/3"
    """Configurations (criterion/preparation/threshold) learned with splits in phase 2."""
    json: bool = False
    """Print one JSON object instead of tables."""


def parse() -> Args:
    """The settings from the command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    kinds = {"int": int, "float": float, "str": str}
    for f in dataclasses.fields(Args):
        flag = f"--{f.name.replace('_', '-')}"
        if f.type == "bool":
            parser.add_argument(flag, action="store_true")
        else:
            parser.add_argument(flag, type=kinds[f.type], default=f.default)
    return Args(**vars(parser.parse_args()))


def settings_of(name: str, window: int) -> DetectionSettings:
    """A detector from its ``criterion[@level]/preparation/threshold`` name."""
    criterion, prepare, threshold = name.split("/")
    criterion, _, level = criterion.partition("@")
    return DetectionSettings(
        criterion=criterion,
        prepare=prepare,
        min_order=int(threshold),
        window=window,
        alpha=float(level) if level else DetectionSettings().alpha,
    )


def rates(tp: int, fp: int, fn: int, healthy: int) -> dict:
    """Precision, recall and the false-positive rate per healthy state examined."""
    return {
        "precision": round(tp / (tp + fp), 3) if tp + fp else None,
        "recall": round(tp / (tp + fn), 3) if tp + fn else None,
        "false_positive_rate": round(fp / healthy, 4) if healthy else None,
        "tp": tp,
        "fp": fp,
        "fn": fn,
    }


def corridor(args: Args, seed: int) -> AliasedCorridor:
    """The corridor of a seed (its slips drawn from a stream of their own)."""
    return AliasedCorridor(np.random.default_rng([seed, 1]), slip=args.slip)


def one_detection(args: Args, learning: CorridorLearning, seconds: dict) -> list[dict]:
    """Phase 1: every configuration on the same tables."""
    names = [f"{c}/{p}/{k}" for c in CRITERIA for p in PREPARATIONS for k in THRESHOLDS]
    names += LEVELS
    counts = {name: [0, 0, 0, 0] for name in names}
    for seed in range(args.seeds):
        env = corridor(args, seed)
        start = time.perf_counter()
        run = learn_corridor(env, learning, np.random.default_rng(seed))
        seconds["learn"] += time.perf_counter() - start
        hidden = env.hidden_states
        ((_, since),) = run.windows
        for name in names:
            start = time.perf_counter()
            settings = settings_of(name, args.window)
            flagged = {h.state for h in detect_hidden(run.q, settings, since=since)}
            seconds["detect"] += time.perf_counter() - start
            tally = counts[name]
            tally[0] += len(flagged & hidden)
            tally[1] += len(flagged - hidden)
            tally[2] += len(hidden - flagged)
            tally[3] += run.q.n_states - len(hidden)
    return [{"config": name, **rates(*counts[name])} for name in names]


def with_splits(args: Args, learning: CorridorLearning, seconds: dict) -> list[dict]:
    """Phase 2: learning with detection and splitting, three detections a seed."""
    plain = AliasedCorridor(np.random.default_rng(0), slip=0.0)
    rows = []
    for name in args.split_configs.split(","):
        split_learning = dataclasses.replace(
            learning,
            episodes=3 * args.episodes,
            split=True,
            detection=settings_of(name, args.window),
        )
        tp = fp = fn = solved = solved_unsplit = 0
        for seed in range(args.seeds):
            env = corridor(args, seed)
            start = time.perf_counter()
            run = learn_corridor(env, split_learning, np.random.default_rng(seed))
            seconds["learn_with_splits"] += time.perf_counter() - start
            (hidden_state,) = env.hidden_states
            found_hidden = False
            for _, found in run.found:
                if found.state == hidden_state and not found_hidden:
                    tp, found_hidden = tp + 1, True
                else:
                    fp += 1
            fn += not found_hidden
            reached, penalties = greedy_walk(plain, run.q, run.mapper)
            solved += reached and penalties == 0
        for seed in range(args.seeds):
            env = corridor(args, seed)
            unsplit = dataclasses.replace(split_learning, split=False, detect_every=0)
            run = learn_corridor(env, unsplit, np.random.default_rng(seed))
            reached, penalties = greedy_walk(plain, run.q, run.mapper)
            solved_unsplit += reached and penalties == 0
        rows.append(
            {
                "config": name,
                **rates(tp, fp, fn, 0),
                "solved": solved,
                "solved_without_splits": solved_unsplit,
                "seeds": args.seeds,
            }
        )
    return rows


def main() -> None:
    """Run both phases and print them."""
    args = parse()
    learning = CorridorLearning(
        episodes=args.episodes,
        alpha_min=args.alpha_min,
        history=args.window,
        detect_every=args.episodes,
        settle=args.episodes // 2,
        split=False,
    )
    seconds = {"learn": 0.0, "detect": 0.0, "learn_with_splits": 0.0}
    phase1 = one_detection(args, learning, seconds)
    phase2 = with_splits(args, learning, seconds)
    report = {
        "args": dataclasses.asdict(args),
        "one_detection": phase1,
        "with_splits": phase2,
        "seconds": {k: round(v, 1) for k, v in seconds.items()},
    }
    if args.json:
        print(json.dumps(report, indent=1))
        return
    header = f"{'config':22} {'prec':>5} {'recall':>6} {'FPR':>6}"
    print("one detection after", args.episodes, "episodes,", args.seeds, "seeds")
    print(header)
    for row in phase1:
        print(
            f"{row['config']:22} {row['precision'] or float('nan'):5.2f} "
            f"{row['recall']:6.2f} {row['false_positive_rate']:6.3f}"
        )
    print("learning with splits (3 detections a seed)")
    print(header + "  solved (without splits)")
    for row in phase2:
        print(
            f"{row['config']:22} {row['precision'] or float('nan'):5.2f} "
            f"{row['recall']:6.2f} {'':6}  "
            f"{row['solved']}/{row['seeds']} ({row['solved_without_splits']}/{row['seeds']})"
        )
    print("seconds:", report["seconds"])


if __name__ == "__main__":
    main()
