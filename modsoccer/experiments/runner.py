"""Run many jobs of an experiment on the cores of one machine: processes, dependencies, a
progress bar over jobs, finished jobs skipped, a failed job reported without sinking the rest.

A :class:`Job` names a function by its import path (so that a fresh worker process can find
it) and the keyword arguments to call it with; the function does one run's work in its own
output folder and returns a small JSON-ready summary. Job functions are idempotent: a job
whose outputs are complete returns their summary at once, one killed half-way resumes from
its checkpoint (see :mod:`modsoccer.learning.loop`). So rerunning an experiment redoes
nothing that finished.

Job processes are spawned, not forked: a process forked from one that has rendered may hang in the
GL library's exit handlers, and spawned workers import the package afresh, as a Ray worker
on another machine would.
"""

from __future__ import annotations

import importlib
import multiprocessing
import time
import traceback
from collections.abc import Callable, Sequence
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


def _worker(function: str, kwargs: dict[str, Any], conn) -> None:
    """A job's process: run it and send ``("ok", summary, seconds)`` or ``("error", text)``."""
    try:
        summary, seconds = _call_reporting(function, kwargs)
        conn.send(("ok", summary, seconds))
    except KeyboardInterrupt:
        conn.send(("error", "interrupted"))
    except Exception as error:  # noqa: BLE001 - reported to the parent, never lost
        conn.send(("error", _one_line(error)))
    finally:
        conn.close()


def run_jobs(
    jobs: Sequence[Job],
    workers: int = 1,
    progress: bool = True,
    on_done: Callable[[Outcome], None] | None = None,
) -> dict[str, Outcome]:
    """Run ``jobs``, at most ``workers`` at once, each when its dependencies succeeded.

    Each job runs in a process of its own: one that dies (killed, out of memory) fails alone,
    and no job inherits another's memory.

    Args:
        jobs: The jobs, in any order.
        workers: Processes at once (at least 1).
        progress: Show a progress bar over jobs.
        on_done: Called in this process with each outcome as it arrives.

    Returns:
        Every job's outcome, by name.
    """
    from multiprocessing.connection import wait

    from tqdm import tqdm

    if workers < 1:
        raise UsageError(f"--workers must be at least 1, got {workers}")
    check_jobs(jobs)
    pending = {job.name: job for job in jobs}
    outcomes: dict[str, Outcome] = {}
    running: dict[Any, tuple[Job, Any, float]] = {}  # connection -> (job, process, start)
    bar = tqdm(total=len(jobs), unit="run", disable=not progress, desc="runs", leave=False)
    context = multiprocessing.get_context("spawn")

    def finish(outcome: Outcome) -> None:
        outcomes[outcome.name] = outcome
        bar.update(1)
        if not outcome.ok:
            bar.write(f"failed: {outcome.name}: {outcome.error}")
        if on_done is not None:
            on_done(outcome)

    def start(job: Job) -> None:
        receive, send = context.Pipe(duplex=False)
        process = context.Process(
            target=_worker, args=(job.function, job.kwargs, send), name=job.name, daemon=True
        )
        process.start()
        send.close()  # the child holds the sending end; EOF here once it exits
        running[receive] = (job, process, time.perf_counter())

    try:
        while pending or running:
            for name, job in list(pending.items()):
                failed = [a for a in job.after if a in outcomes and not outcomes[a].ok]
                if failed:
                    del pending[name]
                    finish(Outcome(name, False, error=f"not run: {', '.join(failed)} failed"))
                elif len(running) < workers and all(a in outcomes for a in job.after):
                    del pending[name]
                    start(job)
            if not running:
                continue
            for conn in wait(list(running)):
                job, process, began = running.pop(conn)
                try:
                    message = conn.recv()
                except EOFError:
                    message = None
                conn.close()
                process.join()
                if message is None:
                    error = f"its process died (exit code {process.exitcode})"
                    finish(Outcome(job.name, False, error=error))
                elif message[0] == "ok":
                    finish(
                        Outcome(job.name, True, summary=message[1], seconds=round(message[2], 3))
                    )
                else:
                    finish(Outcome(job.name, False, error=message[1]))
    except KeyboardInterrupt:
        # The job processes got the same SIGINT; their files are atomic, their runs resumable.
        for _, process, _ in running.values():
            process.join(timeout=30)
            if process.is_alive():
                process.kill()
        bar.close()
        raise
    bar.close()
    return outcomes
