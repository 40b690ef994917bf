"""Measure hidden-state detection on the aliased corridor: precision and recall over seeds.

For each seed, Q-learning runs on :class:`modsoccer.hidden.AliasedCorridor` without splitting;
then every detector configuration (criterion x preparation x threshold) examines the same
table. A state flagged is a true positive if the corridor aliases it, a false positive
otherwise; the aliased state missed is a false negative. Then, per seed, one run with the
default detector and splitting checks that the greedy policy solves the corridor.

    .venv/bin/python scripts/hidden_corridor.py --seeds 20 --json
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


@dataclasses.dataclass(frozen=True)
class Args:
    """Command-line settings."""

    seeds: int = 20
    """Seeds 0 .. seeds - 1."""
    episodes: int = 3000
    """Episodes learned before the detection is measured."""
    alpha_min: float = 0.0
    """The learning rate's floor (0: it decays as 1 / visits for ever)."""
    slip: float = 0.2
    """The corridor's slip probability."""
    window: int = 300
    """Recorded values examined per series."""
    json: bool = False
    """Print one JSON object instead of a table."""


def parse() -> Args:
    """The settings from the command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for f in dataclasses.fields(Args):
        if f.type == "bool":
            parser.add_argument(f"--{f.name.replace('_', '-')}", action="store_true")
        else:
            kind = {"int": int, "float": float}[f.type]
            parser.add_argument(f"--{f.name.replace('_', '-')}", type=kind, default=f.default)
    return Args(**vars(parser.parse_args()))


def main() -> None:
    """Run the measurement and print it."""
    args = parse()
    learning = CorridorLearning(
        episodes=args.episodes,
        alpha_min=args.alpha_min,
        history=args.window,
        detect_every=0,
    )
    configs = [
        DetectionSettings(criterion=c, prepare=p, min_order=k, window=args.window)
        for c in ("aic", "bic", "lrt")
        for p in ("increments", "values")
        for k in (1, 2, 3)
    ]
    counts = {i: [0, 0, 0, 0] for i in range(len(configs))}  # tp, fp, fn, examined healthy
    seconds = {"learn": 0.0, "detect": 0.0}
    for seed in range(args.seeds):
        env = AliasedCorridor(np.random.default_rng([seed, 1]), slip=args.slip)
        start = time.perf_counter()
        run = learn_corridor(env, learning, np.random.default_rng(seed))
        seconds["learn"] += time.perf_counter() - start
        hidden = env.hidden_states
        for i, settings in enumerate(configs):
            start = time.perf_counter()
            flagged = {h.state for h in detect_hidden(run.q, settings)}
            seconds["detect"] += time.perf_counter() - start
            counts[i][0] += len(flagged & hidden)
            counts[i][1] += len(flagged - hidden)
            counts[i][2] += len(hidden - flagged)
            counts[i][3] += run.q.n_states - len(hidden)
    rows = []
    for i, settings in enumerate(configs):
        tp, fp, fn, healthy = counts[i]
        rows.append(
            {
                "criterion": settings.criterion,
                "prepare": settings.prepare,
                "min_order": settings.min_order,
                "precision": tp / (tp + fp) if tp + fp else float("nan"),
                "recall": tp / (tp + fn),
                "false_positive_rate": fp / healthy,
                "tp": tp,
                "fp": fp,
                "fn": fn,
            }
        )
    solved = solve_after_split(args, learning)
    report = {
        "args": dataclasses.asdict(args),
        "configs": rows,
        "solved_after_split": solved,
        "seconds": seconds,
    }
    if args.json:
        print(json.dumps(report, indent=1))
        return
    print(f"{'criterion':9} {'prepare':10} {'k':>2} {'prec':>5} {'recall':>6} {'FPR':>5}")
    for row in rows:
        print(
            f"{row['criterion']:9} {row['prepare']:10} {row['min_order']:2d} "
            f"{row['precision']:5.2f} {row['recall']:6.2f} {row['false_positive_rate']:5.3f}"
        )
    print("solved after split:", solved)
    print("seconds:", {k: round(v, 1) for k, v in seconds.items()})


def solve_after_split(args: Args, learning: CorridorLearning) -> dict:
    """With the default detector: how many seeds' greedy policies solve the corridor before
    and after learning with splits.
    """
    before = after = 0
    with_splits = dataclasses.replace(
        learning,
        episodes=2 * args.episodes,
        detect_every=args.episodes,
        detection=dataclasses.replace(DetectionSettings(), window=args.window),
    )
    for seed in range(args.seeds):
        env = AliasedCorridor(np.random.default_rng([seed, 1]), slip=args.slip)
        plain = AliasedCorridor(np.random.default_rng(0), slip=0.0)
        run = learn_corridor(env, dataclasses.replace(learning), np.random.default_rng(seed))
        reached, penalties = greedy_walk(plain, run.q, run.mapper)
        before += reached and penalties == 0
        run = learn_corridor(env, with_splits, np.random.default_rng(seed))
        reached, penalties = greedy_walk(plain, run.q, run.mapper)
        after += reached and penalties == 0
    return {"seeds": args.seeds, "before": before, "after": after}


if __name__ == "__main__":
    main()
