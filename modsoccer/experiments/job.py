"""A job of an experiment: what to call in a worker, and how it ended.

A :class:`Job` names a function by its import path (so that a fresh worker process, or a Ray
worker on another machine, can find it) and the keyword arguments to call it with. Both
engines (:mod:`.runner`'s local processes and :mod:`.ray_backend`) run jobs through
:func:`call_reporting` and report them as :class:`Outcome` s.
"""

from __future__ import annotations

import importlib
import json
import time
import traceback
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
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
        done: The JSON results it writes last, each atomically. Once all of them are
            complete the job only reads them back, so the scheduler calls it in its own
            process (:func:`finished`) instead of starting a worker for it: a rerun of a
            finished experiment starts none.
    """

    name: str
    function: str
    kwargs: dict[str, Any] = field(default_factory=dict)
    after: tuple[str, ...] = ()
    done: tuple[str, ...] = ()


def finished(job: Job) -> bool:
    """Whether every one of ``job.done`` (at least one) is a complete JSON file."""
    if not job.done:
        return False
    for path in job.done:
        try:
            json.loads(Path(path).read_text())
        except (OSError, ValueError):
            return False
    return True


@dataclass(frozen=True)
class Outcome:
    """How a job ended.

    Attributes:
        name: The job's name.
        ok: It returned.
        summary: What it returned (``ok``), else ``None``.
        error: The one-line error (not ``ok``), else ``None``.
        seconds: Wall seconds it took in its worker.
        cpu_seconds: CPU seconds its process spent on it (all threads), which a loaded
            machine does not inflate as it does the wall seconds.
        read_back: It had finished before and was only read back (:func:`finished`).
    """

    name: str
    ok: bool
    summary: dict | None = None
    error: str | None = None
    seconds: float = 0.0
    cpu_seconds: float = 0.0
    read_back: bool = False


def call(function: str, kwargs: dict[str, Any]) -> tuple[dict, float, float]:
    """Import ``function`` (``"module:name"``) and call it with ``kwargs``; return its summary
    and the wall and CPU seconds it took.
    """
    module, _, name = function.partition(":")
    start, cpu = time.perf_counter(), time.process_time()
    summary = getattr(importlib.import_module(module), name)(**kwargs)
    return summary, time.perf_counter() - start, time.process_time() - cpu


def ran(job: Job, summary: dict, seconds: float, cpu: float, read_back: bool = False) -> Outcome:
    """The outcome of a job that returned ``summary``, its seconds rounded to the millisecond."""
    return Outcome(job.name, True, summary, None, round(seconds, 3), round(cpu, 3), read_back)


def one_line(error: BaseException) -> str:
    """``error`` in one line, its type named unless it is a :class:`UsageError`."""
    text = " ".join(str(error).split()) or type(error).__name__
    return f"{type(error).__name__}: {text}" if not isinstance(error, UsageError) else text


def call_reporting(function: str, kwargs: dict[str, Any]) -> tuple[dict, float, float]:
    """:func:`call` in a worker, with the traceback folded into the error it raises."""
    try:
        return call(function, kwargs)
    except Exception as error:  # noqa: BLE001 - any job's failure is reported, never fatal
        where = traceback.extract_tb(error.__traceback__)[-1]
        raise RuntimeError(f"{one_line(error)} (at {where.filename}:{where.lineno})") from None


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
