"""Each job's wall and CPU seconds, kept in an experiment's ``timings.json`` across the
invocations that resume it.

A job that succeeded once only reads its results back afterwards (jobs are idempotent), so it
keeps the seconds of the invocation that first finished it; once an experiment is complete its
file says what every job cost, however many times it was stopped or rerun. A job killed
half-way records only what its last, resumed invocation spent: the seconds before the kill are
lost with the killed process, so such a job's figure is a lower bound. A job that finished in
an invocation killed before it could record the job (its results written, the kill between
them and this file) is listed with its seconds unknown (``None``), and the totals count it
in ``unknown_jobs``: they are then lower bounds too.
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
        """Record ``outcome`` if its job succeeded for the first time, and rewrite the file:
        with its seconds, or with them unknown if it had finished before and was only read
        back (the invocation that finished it was killed before it recorded it).
        """
        if not outcome.ok or outcome.name in self.jobs:
            return
        known = not outcome.read_back
        self.jobs[outcome.name] = {
            "wall_seconds": outcome.seconds if known else None,
            "cpu_seconds": outcome.cpu_seconds if known else None,
            "ended": time.strftime("%Y-%m-%dT%H:%M:%S%z") if known else None,
        }
        write_json(self.path, {"jobs": self.jobs, **self.totals()})

    def totals(self) -> dict:
        """The wall and CPU seconds of every recorded job whose seconds are known, summed, and
        how many jobs' seconds are not.
        """
        known = [j for j in self.jobs.values() if j["cpu_seconds"] is not None]
        return {
            "cpu_seconds": round(sum(j["cpu_seconds"] for j in known), 1),
            "wall_seconds": round(sum(j["wall_seconds"] for j in known), 1),
            "unknown_jobs": len(self.jobs) - len(known),
        }

    def by_kind(self) -> list[dict]:
        """Each kind of job (its name without the ``seed<S>/``), with how many of its runs are
        recorded, their known CPU seconds in all and a run, and its share of the total.
        """
        kinds: dict[str, list[dict]] = {}
        for name, job in self.jobs.items():
            kinds.setdefault(name.split("/", 1)[-1], []).append(job)
        total = self.totals()["cpu_seconds"] or 1.0
        rows = []
        for kind, jobs in kinds.items():
            known = [j["cpu_seconds"] for j in jobs if j["cpu_seconds"] is not None]
            cpu = sum(known)
            rows.append(
                {
                    "job": kind,
                    "runs": len(jobs),
                    "cpu_seconds": round(cpu, 1),
                    "cpu_seconds_a_run": round(cpu / len(known), 1) if known else None,
                    "share_pct": round(100 * cpu / total, 1),
                }
            )
        return sorted(rows, key=lambda r: -r["cpu_seconds"])

    def markdown(self) -> list[str]:
        """The report's section on where the jobs' CPU time went (none if nothing is known)."""
        rows = self.by_kind()
        if not self.totals()["cpu_seconds"]:
            return []
        lines = [
            "## Where the time goes",
            "",
            f"CPU seconds by job, from `{TIMINGS}` (each job's own process, all its threads; a "
            "loaded machine stretches wall seconds, not these). A job resumed after a kill counts "
            "only its last invocation's seconds; one finished by a killed invocation counts none.",
            "",
            "| job | runs | CPU s in all | CPU s a run | share (%) |",
            "| --- | --- | --- | --- | --- |",
        ]
        for r in rows:
            a_run = "–" if r["cpu_seconds_a_run"] is None else f"{r['cpu_seconds_a_run']:,.1f}"
            lines.append(
                f"| {r['job']} | {r['runs']} | {r['cpu_seconds']:,.1f} | {a_run} | "
                f"{r['share_pct']:.1f} |"
            )
        return lines
