"""``modsoccer bench --section hidden``: how long order selection takes over a table the size
of a composite-state run.

Shared by the benchmark and ``scripts/hidden_order.py``: the issue's figure is order selection
over every recorded series of a quick-preset run, on one core, for both estimators.
"""

from __future__ import annotations

import time

import numpy as np
from threadpoolctl import threadpool_limits

from modsoccer.experiments.bench.timing import Stopwatch
from modsoccer.hidden.arma import fast_variances, statsmodels_variances
from modsoccer.hidden.detection import DetectionSettings, fit_orders, prepare_series
from modsoccer.learning.qtable import QTable


def run_sized_table(rng: np.random.Generator, capacity: int = 300) -> QTable:
    """A 3,500 x 7 table whose pairs were updated a heavy-tailed number of times.

    Visits per pair are lognormal (median 30): about a quarter of the pairs keep 100 values
    or more, a tenth the full 300. Values follow noisy Q-learning updates, so series are
    neither constant nor trivially short.
    """
    q = QTable(3500, 7, history=capacity)
    visits = np.minimum(rng.lognormal(np.log(30.0), 1.5, size=3500 * 7).astype(int), 2000)
    order = np.repeat(np.arange(3500 * 7), visits)
    rng.shuffle(order)
    rewards = rng.normal(0.0, 0.1, size=order.size)
    nexts = rng.integers(3500, size=order.size)
    for pair, reward, s_next in zip(order.tolist(), rewards.tolist(), nexts.tolist(), strict=True):
        s, a = divmod(pair, 7)
        q.update(s, a, reward, 0.9, s_next, 0.05)
    return q


def order_selection_speed(rng: np.random.Generator, sample: int = 10) -> dict:
    """CPU seconds of order selection over every examined series of a run-sized table.

    The fast estimator runs over every series :func:`fit_orders` examines; statsmodels over
    ``sample`` of them, spread over the table, and is extrapolated. The worst case, every pair
    with a full 300-value series, is extrapolated from 1,000 white-noise series. Times are CPU
    seconds of this process (``time.process_time``), so other work on the machine does not
    inflate them.
    """
    with Stopwatch(time.process_time) as fill:
        q = run_sized_table(rng)
    settings = DetectionSettings()
    lengths = np.array([q.history(s, a)[1].size for s in range(q.n_states) for a in range(7)])
    with Stopwatch(time.process_time) as fast:
        orders = fit_orders(q, settings)
    examined = int((orders[..., 0] >= 0).sum())
    pairs = np.argwhere(orders[..., 0] >= 0)[:: max(1, examined // sample)][:sample]
    with Stopwatch(time.process_time) as slow:
        with threadpool_limits(1, user_api="blas"):
            for s, a in pairs:
                values = q.history(int(s), int(a))[1]
                x = prepare_series(values[settings.skip_visits :], settings.prepare)
                statsmodels_variances(x - x.mean(), settings.max_order)
    per_series = slow.seconds / max(len(pairs), 1)
    series = [rng.standard_normal(300) for _ in range(1000)]
    with Stopwatch(time.process_time) as full:
        for x in series:
            fast_variances(x - x.mean(), settings.max_order)
    full_seconds = full.seconds / len(series) * lengths.size
    return {
        "pairs": int(lengths.size),
        "pairs_with_100_values_or_more": int((lengths >= 100).sum()),
        "pairs_examined": examined,
        "fill_seconds": round(fill.seconds, 1),
        "fast_seconds": round(fast.seconds, 1),
        "fast_seconds_if_every_pair_had_300_values": round(full_seconds, 1),
        "statsmodels_seconds_per_series": round(per_series, 2),
        "statsmodels_seconds_extrapolated": round(per_series * examined),
    }


def bench_hidden(steps: int = 300, repeats: int = 3) -> dict:
    """Order selection over a run-sized table, both estimators (:func:`order_selection_speed`).

    ``steps`` and ``repeats`` do not apply: the figures are CPU seconds of one pass.
    """
    figures = order_selection_speed(np.random.default_rng(2024))
    return {f"hidden_{key}": value for key, value in figures.items()}
