"""The benchmark's one timing helper: a stopwatch, and best-of-repeats built on it.

Every figure of ``modsoccer bench`` (and of the diagnostics that time something) is taken
with :class:`Stopwatch`: on a noisy, shared machine the best of several repeats says what the
code can do rather than what a neighbour took, so most figures are :func:`best_of` some
repeats.
"""

from __future__ import annotations

import time
from collections.abc import Callable


class Stopwatch:
    """Seconds spent inside ``with`` blocks, added up over every block it timed.

    Args:
        clock: The clock read at either end of a block: ``time.perf_counter`` (wall time) by
            default; ``time.thread_time`` or ``time.process_time`` for CPU time, which a
            neighbour's load inflates less.

    Example::

        watch = Stopwatch()
        for state in states:
            set_up(state)  # not timed
            with watch:
                work()
        watch.seconds  # the time ``work`` took in all
    """

    def __init__(self, clock: Callable[[], float] = time.perf_counter) -> None:
        self.clock = clock
        self.seconds = 0.0
        self._start = 0.0

    def __enter__(self) -> Stopwatch:
        self._start = self.clock()
        return self

    def __exit__(self, *exc) -> None:
        self.seconds += self.clock() - self._start


def best_of(repeats: int, measure: Callable[[], float]) -> float:
    """The least of ``repeats`` calls of ``measure`` (each returning seconds it timed)."""
    return min(measure() for _ in range(repeats))


def best_seconds(
    fn: Callable[[], object],
    count: int,
    repeats: int,
    clock: Callable[[], float] = time.perf_counter,
) -> float:
    """Best seconds of ``count`` calls of ``fn`` in a row, over ``repeats`` runs."""

    def run() -> float:
        with Stopwatch(clock) as watch:
            for _ in range(count):
                fn()
        return watch.seconds

    return best_of(repeats, run)


def best_rate(fn: Callable[[], object], count: int, repeats: int) -> float:
    """Best calls-per-second of ``fn`` over ``repeats`` runs of ``count`` calls."""
    return count / best_seconds(fn, count, repeats)
