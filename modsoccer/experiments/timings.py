"""Each job's wall and CPU seconds, kept in an experiment's ``timings.json`` across the
invocations that resume it.

A job that succeeded once only reads its results back afterwards (jobs are idempotent), so it
keeps the seconds of the invocation that first finished it; once an experiment is complete its
file says what every job cost, however many times it was stopped or rerun. A job killed
half-way records only what its last, resumed invocation spent: the seconds before the kill are
lost with the killed process, so such a job's figure is a lower bound.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from modsoccer.experiments.job import Outcome
from modsoccer.io.atomic import write_json

TIMINGS = "timings.json"


class Timings:
    """The ``on_done`` of :func:`~.runner.run_jobs` that records each job that ran.

    Args:
        out: The experiment's folder.
    """

    def __init__(self, out: str | Path) -> None:
        self.path = Path(out) / TIMINGS
        try:
            self.jobs: dict[str, dict] = json.loads(self.path.read_text())["jobs"]
        except (OSError, ValueError, KeyError):
            self.jobs = {}

    def __call__(self, outcome: Outcome) -> None:
        """Record ``outcome`` if its job succeeded for the first time, and rewrite the file."""
        if not outcome.ok or outcome.read_back or outcome.name in self.jobs:
            return
        self.jobs[outcome.name] = {
            "wall_seconds": outcome.seconds,
            "cpu_seconds": outcome.cpu_seconds,
            "ended": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        }
        write_json(self.path, {"jobs": self.jobs, **self.totals()})

    def totals(self) -> dict:
        """The wall and CPU seconds of every recorded job, summed."""
        return {
            "cpu_seconds": round(sum(j["cpu_seconds"] for j in self.jobs.values()), 1),
            "wall_seconds": round(sum(j["wall_seconds"] for j in self.jobs.values()), 1),
        }
