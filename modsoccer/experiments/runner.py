"""Run many jobs of an experiment on the cores of one machine: processes, dependencies, a
progress bar over jobs, finished jobs skipped, a failed job reported without sinking the rest.

A :class:`Job` names a function by its import path (so that a fresh worker process can find
it) and the keyword arguments to call it with; the function does one run's work in its own
output folder and returns a small JSON-ready summary. Job functions are idempotent: a job
whose outputs are complete returns their summary at once, one killed half-way resumes from
its checkpoint (see :mod:`modsoccer.learning.loop`). So rerunning an experiment redoes
nothing that finished.

Workers are spawned, not forked: a process forked from one that has rendered may hang in the
GL library's exit handlers, and spawned workers import the package afresh, as a Ray worker
on another machine would.
"""

from __future__ import annotations

import importlib
import multiprocessing
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from typing import Any

from modsoccer.errors import UsageError


@dataclass(frozen=True)
class Job:
    """One unit of work.

    Attributes:
        name: Unique within the experiment, e.g. ``seed3/modular``.
        function: ``"package.module:function"``, called with ``kwargs`` in a worker.
        kwargs: JSON-ready keyword arguments.
        after: Names of the jobs whose outputs it needs; it starts when they have succeeded,
            and fails without running if one of them failed.
    """

    name: str
    function: str
    kwargs: dict[str, Any] = field(default_factory=dict)
    after: tuple[str, ...] = ()


@dataclass(frozen=True)
class Outcome:
    """How a job ended.

    Attributes:
        name: The job's name.
        ok: It returned.
        summary: What it returned (``ok``), else ``None``.
        error: The one-line error (not ``ok``), else ``None``.
        seconds: Wall seconds it took in its worker.
    """

    name: str
    ok: bool
    summary: dict | None = None
    error: str | None = None
    seconds: float = 0.0


def call(function: str, kwargs: dict[str, Any]) -> tuple[dict, float]:
    """Import ``function`` (``"module:name"``) and call it with ``kwargs``; return its summary
    and the seconds it took.
    """
    module, _, name = function.partition(":")
    start = time.perf_counter()
    summary = getattr(importlib.import_module(module), name)(**kwargs)
    return summary, time.perf_counter() - start


def _one_line(error: BaseException) -> str:
    text = " ".join(str(error).split()) or type(error).__name__
    return f"{type(error).__name__}: {text}" if not isinstance(error, UsageError) else text


def _call_reporting(function: str, kwargs: dict[str, Any]) -> tuple[dict, float]:
    """:func:`call` in a worker, with the traceback folded into the error it raises."""
    try:
        return call(function, kwargs)
    except Exception as error:  # noqa: BLE001 - any job's failure is reported, never fatal
        where = traceback.extract_tb(error.__traceback__)[-1]
        raise RuntimeError(f"{_one_line(error)} (at {where.filename}:{where.lineno})") from None


def check_jobs(jobs: Sequence[Job]) -> None:
    """Refuse duplicate names and unknown dependencies, in one line."""
    names = [job.name for job in jobs]
    if len(set(names)) != len(names):
        raise UsageError(f"duplicate job names: {sorted({n for n in names if names.count(n) > 1})}")
    known = set(names)
    for job in jobs:
        missing = [a for a in job.after if a not in known]
        if missing:
            raise UsageError(f"job {job.name} waits for unknown jobs {missing}")
    waits = {job.name: set(job.after) for job in jobs}
    while waits:  # peel off the jobs nothing blocks; what stays waits in a cycle
        free = {name for name, after in waits.items() if not after & waits.keys()}
        if not free:
            raise UsageError(f"jobs wait for each other in a cycle: {sorted(waits)}")
        for name in free:
            del waits[name]


def run_jobs(
    jobs: Sequence[Job],
    workers: int = 1,
    progress: bool = True,
    on_done: Callable[[Outcome], None] | None = None,
) -> dict[str, Outcome]:
    """Run ``jobs`` on ``workers`` spawned processes, each when its dependencies succeeded.

    Args:
        jobs: The jobs, in any order.
        workers: Processes at once (at least 1).
        progress: Show a progress bar over jobs.
        on_done: Called in this process with each outcome as it arrives.

    Returns:
        Every job's outcome, by name.
    """
    from tqdm import tqdm

    if workers < 1:
        raise UsageError(f"--workers must be at least 1, got {workers}")
    check_jobs(jobs)
    pending = {job.name: job for job in jobs}
    outcomes: dict[str, Outcome] = {}
    running: dict[Future, Job] = {}
    bar = tqdm(total=len(jobs), unit="run", disable=not progress, desc="runs", leave=False)

    def finish(outcome: Outcome) -> None:
        outcomes[outcome.name] = outcome
        bar.update(1)
        if not outcome.ok:
            bar.write(f"failed: {outcome.name}: {outcome.error}")
        if on_done is not None:
            on_done(outcome)

    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=context)
    try:
        while pending or running:
            for name, job in list(pending.items()):
                failed = [a for a in job.after if a in outcomes and not outcomes[a].ok]
                if failed:
                    del pending[name]
                    finish(Outcome(name, False, error=f"not run: {', '.join(failed)} failed"))
                elif all(a in outcomes for a in job.after):
                    del pending[name]
                    running[pool.submit(_call_reporting, job.function, job.kwargs)] = job
            if not running:
                continue
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in done:
                job = running.pop(future)
                try:
                    summary, seconds = future.result()
                    finish(Outcome(job.name, True, summary=summary, seconds=round(seconds, 3)))
                except Exception as error:  # noqa: BLE001 - a worker's failure, or its death
                    finish(Outcome(job.name, False, error=_one_line(error)))
    except KeyboardInterrupt:
        # Workers got the same SIGINT; their files are atomic and their runs resumable.
        pool.shutdown(wait=True, cancel_futures=True)
        bar.close()
        raise
    pool.shutdown(wait=True)
    bar.close()
    return outcomes
