"""Measure ARMA order selection: fast against statsmodels, white-noise false positives, speed.

Phase 1, agreement: synthetic series of known order (white noise, AR(1), AR(2), MA(1),
ARMA(1,1), ARMA(2,1); 200 points), every ``ARMA(p, q)`` with ``p, q <= P`` fitted by both
estimators; for each criterion, how often they pick the same order and how often each picks
the true one. With ``--restarts K``, statsmodels also fits each order from K random starts,
the nested orders' fits and white noise, keeping the highest likelihood: how often its
own-start pick agrees with that one says how well the reference itself is determined.

Phase 2, false positives: on white-noise series (fast estimator), how often each criterion
gives an order ``p + q >= k`` for ``k = 1, 2, 3``, the thresholds a detector may use.

Phase 3, speed: a Q table the size of a composite-state run (3,500 states x 7 actions, 300
values kept a pair, most pairs updated far fewer times), every series examined by
``fit_orders``; statsmodels timed on a sample and extrapolated.

Times are CPU seconds of this process (``time.process_time``), one core, so that other
work on the machine does not inflate them.

    .venv/bin/python scripts/hidden_order.py --series 50 --json
    .venv/bin/python scripts/hidden_order.py --series 10 --restarts 6 --white 0 --no-speed
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np
from threadpoolctl import threadpool_limits

from modsoccer.experiments.bench.hidden import order_selection_speed
from modsoccer.hidden import DetectionSettings, simulate_arma
from modsoccer.hidden.arma import KNOWN_PROCESSES as PROCESSES
from modsoccer.hidden.arma import fast_variances, statsmodels_variances
from modsoccer.hidden.order import CRITERIA, choose_order


@dataclasses.dataclass(frozen=True)
class Args:
    """Command-line settings."""

    series: int = 50
    """Series per process in phase 1 (statsmodels costs about 0.7 s a series)."""
    white: int = 2000
    """White-noise series in phase 2."""
    length: int = 200
    """Points a series."""
    max_order: int = 3
    """``P``."""
    restarts: int = 0
    """Phase 1 also fits statsmodels from this many random starts (and the nested fits and
    white noise), keeping the highest likelihood, and reports how often its own-start pick
    agrees with that one: how well the reference itself is determined."""
    seed: int = 2024
    """Seed of every draw."""
    speed: bool = True
    """Run phase 3."""
    json: bool = False
    """Print one JSON object."""


def parse() -> Args:
    """The settings from the command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for f in dataclasses.fields(Args):
        flag = f"--{f.name.replace('_', '-')}"
        if f.type == "bool":
            parser.add_argument(flag, action=argparse.BooleanOptionalAction, default=f.default)
        else:
            parser.add_argument(flag, type={"int": int}[f.type], default=f.default)
    return Args(**vars(parser.parse_args()))


def hit_rate(picked: list, truth: list) -> float:
    """The fraction of series whose picked order is the true one."""
    return round(float(np.mean([a == t for a, t in zip(picked, truth, strict=True)])), 3)


def agreement(args: Args, rng: np.random.Generator) -> dict:
    """Phase 1."""
    paths = ["fast", "statsmodels"] + (["statsmodels_restarts"] if args.restarts else [])
    picks = {c: {path: [] for path in paths} for c in CRITERIA}
    truth, names = [], []
    seconds = {"fast": 0.0, "statsmodels": 0.0}
    unconverged = 0
    for name, (ar, ma) in PROCESSES.items():
        for _ in range(args.series):
            x = simulate_arma(ar, ma, args.length, rng)
            x = x - x.mean()
            start = time.process_time()
            fast, n_fast = fast_variances(x, args.max_order)
            seconds["fast"] += time.process_time() - start
            start = time.process_time()
            with threadpool_limits(1, user_api="blas"):
                reference, n_ref, bad = statsmodels_variances(x, args.max_order)
            seconds["statsmodels"] += time.process_time() - start
            unconverged += bad
            grids = {"fast": (fast, n_fast), "statsmodels": (reference, n_ref)}
            if args.restarts:
                restarted, n_restarted, _ = statsmodels_variances(
                    x, args.max_order, restarts=args.restarts, seed=len(truth)
                )
                grids["statsmodels_restarts"] = (restarted, n_restarted)
            for criterion in CRITERIA:
                for path, (grid, n) in grids.items():
                    picks[criterion][path].append(choose_order(grid, n, criterion))
            truth.append((len(ar), len(ma)))
            names.append(name)
    names = np.asarray(names)
    out = {}
    for criterion, by in picks.items():
        same = np.array([a == b for a, b in zip(by["fast"], by["statsmodels"], strict=True)])
        out[criterion] = {
            "agreement": round(float(same.mean()), 3),
            "agreement_by_process": {
                p: round(float(same[names == p].mean()), 2) for p in PROCESSES
            },
            **{f"true_order_{path}": hit_rate(by[path], truth) for path in paths},
        }
        if args.restarts:
            restarted = by["statsmodels_restarts"]
            for path in ("fast", "statsmodels"):
                out[criterion][f"agreement_{path}_with_statsmodels_restarts"] = hit_rate(
                    by[path], restarted
                )
    fits = len(truth) * ((args.max_order + 1) ** 2 - 1)
    return {
        "series": len(truth),
        "criteria": out,
        "ms_per_series": {k: round(1e3 * v / len(truth), 2) for k, v in seconds.items()},
        "statsmodels_unconverged_after_refit": f"{unconverged} of {fits} fits",
    }


def white_noise(args: Args, rng: np.random.Generator) -> dict:
    """Phase 2."""
    orders = {c: [] for c in CRITERIA}
    for _ in range(args.white):
        x = rng.standard_normal(args.length)
        grid, n = fast_variances(x - x.mean(), args.max_order)
        for criterion in CRITERIA:
            p, q = choose_order(grid, n, criterion, alpha=DetectionSettings().alpha)
            orders[criterion].append(p + q)
    return {
        "series": args.white,
        "rate_order_at_least": {
            c: {k: round(float(np.mean(np.asarray(v) >= k)), 4) for k in (1, 2, 3)}
            for c, v in orders.items()
        },
    }


def speed(args: Args, rng: np.random.Generator) -> dict:
    """Phase 3 (:func:`modsoccer.experiments.bench.hidden.order_selection_speed`)."""
    return order_selection_speed(rng)


def main() -> None:
    """Run the phases and print them."""
    args = parse()
    rng = np.random.default_rng(args.seed)
    report = {"args": dataclasses.asdict(args)}
    if args.series:
        report["agreement"] = agreement(args, rng)
    if args.white:
        report["white_noise"] = white_noise(args, rng)
    if args.speed:
        report["speed"] = speed(args, rng)
    print(json.dumps(report, indent=None if args.json else 1))


if __name__ == "__main__":
    main()
