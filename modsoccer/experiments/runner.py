"""Run many jobs of an experiment, on the cores of one machine (processes) or on a Ray cluster:
dependencies, a progress bar over jobs, a failed job reported without sinking the rest.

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

import multiprocessing
import time
from collections.abc import Callable, Sequence
from multiprocessing.connection import wait
from typing import Any, Protocol

from tqdm import tqdm

from modsoccer.errors import UsageError
from modsoccer.experiments.job import (
    Job,
    Outcome,
    call_reporting,
    check_jobs,
    finished,
    one_line,
    ran,
)
from modsoccer.experiments.ray_backend import RayEngine


def _worker(function: str, kwargs: dict[str, Any], conn) -> None:
    """A job's process: run it and send ``("ok", summary, seconds, cpu_seconds)`` or
    ``("error", text)``.
    """
    try:
        conn.send(("ok", *call_reporting(function, kwargs)))
    except KeyboardInterrupt:
        conn.send(("error", "interrupted"))
    except Exception as error:  # noqa: BLE001 - reported to the parent, never lost
        conn.send(("error", one_line(error)))
    finally:
        conn.close()


def call_here(job: Job) -> Outcome:
    """Run a :func:`finished` job in this process, as a worker would."""
    try:
        summary, seconds, cpu = call_reporting(job.function, job.kwargs)
    except Exception as error:  # noqa: BLE001 - reported like a worker's failure
        return Outcome(job.name, False, error=one_line(error))
    return ran(job, summary, seconds, cpu, read_back=True)


class LocalEngine:
    """The ``local`` backend: each job in a spawned process of its own, at most ``workers``
    at once. One that dies (killed, out of memory) fails alone, and no job inherits another's
    memory.
    """

    def __init__(self, workers: int) -> None:
        self.slots = workers
        self._context = multiprocessing.get_context("spawn")
        self._running: dict[Any, tuple[Any, float]] = {}  # connection -> (process, start)

    def submit(self, job: Job) -> Any:
        """Start ``job``'s process; its handle is the receiving end of its pipe."""
        receive, send = self._context.Pipe(duplex=False)
        process = self._context.Process(
            target=_worker, args=(job.function, job.kwargs, send), name=job.name, daemon=True
        )
        process.start()
        send.close()  # the child holds the sending end; EOF here once it exits
        self._running[receive] = (process, time.perf_counter())
        return receive

    def ready(self, handles: Sequence[Any]) -> list[Any]:
        """Block until at least one job has ended; return the handles of those that have."""
        return wait(handles)

    def collect(self, handle: Any, job: Job) -> Outcome:
        """The outcome of an ended job."""
        process, _ = self._running.pop(handle)
        try:
            message = handle.recv()
        except EOFError:
            message = None
        handle.close()
        process.join()
        if message is None:
            error = f"its process died (exit code {process.exitcode})"
            return Outcome(job.name, False, error=error)
        if message[0] == "ok":
            return ran(job, *message[1:])
        return Outcome(job.name, False, error=message[1])

    def stop(self, handles: Sequence[Any]) -> None:
        """Ctrl-C: the job processes got the same SIGINT; let them end, kill any that won't."""
        for process, _ in self._running.values():
            process.join(timeout=30)
            if process.is_alive():
                process.kill()

    def close(self) -> None:
        """Nothing is left running once every job has been collected."""


class Engine(Protocol):
    """Where jobs run: :class:`LocalEngine`, or :class:`~.ray_backend.RayEngine`.

    ``slots`` bounds the jobs in flight; ``None`` submits every ready job at once, to an
    engine that queues them itself.
    """

    slots: int | None

    def submit(self, job: Job) -> Any: ...  # noqa: D102
    def ready(self, handles: Sequence[Any]) -> list[Any]: ...  # noqa: D102
    def collect(self, handle: Any, job: Job) -> Outcome: ...  # noqa: D102
    def stop(self, handles: Sequence[Any]) -> None: ...  # noqa: D102
    def close(self) -> None: ...  # noqa: D102


def schedule(
    jobs: Sequence[Job],
    engine: Engine,
    progress: bool = True,
    on_done: Callable[[Outcome], None] | None = None,
) -> dict[str, Outcome]:
    """Run ``jobs`` on ``engine``, each when its dependencies have succeeded, with a progress
    bar over jobs; a failed job is reported and its dependants fail without running. The
    engine is closed at the end; on Ctrl-C it is stopped first and the interrupt raised again.
    """
    check_jobs(jobs)
    pending = {job.name: job for job in jobs}
    outcomes: dict[str, Outcome] = {}
    running: dict[Any, Job] = {}  # handle -> job
    bar = tqdm(total=len(jobs), unit="run", disable=not progress, desc="runs", leave=False)

    def finish(outcome: Outcome) -> None:
        outcomes[outcome.name] = outcome
        bar.update(1)
        if not outcome.ok:
            bar.write(f"failed: {outcome.name}: {outcome.error}")
        if on_done is not None:
            on_done(outcome)

    try:
        while pending or running:
            for name, job in list(pending.items()):
                failed = [a for a in job.after if a in outcomes and not outcomes[a].ok]
                if failed:
                    del pending[name]
                    finish(Outcome(name, False, error=f"not run: {', '.join(failed)} failed"))
                elif all(a in outcomes for a in job.after) and finished(job):
                    del pending[name]
                    finish(call_here(job))  # it only reads its results back
                elif (engine.slots is None or len(running) < engine.slots) and all(
                    a in outcomes for a in job.after
                ):
                    del pending[name]
                    running[engine.submit(job)] = job
            if not running:
                continue
            for handle in engine.ready(list(running)):
                finish(engine.collect(handle, running.pop(handle)))
    except KeyboardInterrupt:
        # Job files are atomic and runs resumable: stopping mid-run loses no finished work.
        engine.stop(list(running))
        raise
    finally:
        engine.close()
        bar.close()
    return outcomes


BACKENDS = ("local", "ray")


def run_jobs(
    jobs: Sequence[Job],
    workers: int | None = 1,
    progress: bool = True,
    on_done: Callable[[Outcome], None] | None = None,
    backend: str = "local",
    address: str | None = None,
) -> dict[str, Outcome]:
    """Run ``jobs``, at most ``workers`` at once, each when its dependencies succeeded.

    Args:
        jobs: The jobs, in any order.
        workers: Jobs at once (at least 1): processes (``local``), or the CPUs of the Ray
            instance started for them (``ray`` without ``address``). ``None``: 1 locally, and
            as many as the cluster runs at ``address``.
        progress: Show a progress bar over jobs.
        on_done: Called in this process with each outcome as it arrives.
        backend: ``local`` (:class:`LocalEngine`) or ``ray`` (one Ray task a job, the optional
            extra ``modsoccer[ray]``: :mod:`.ray_backend`).
        address: The Ray cluster to run on (``ray`` only); without one, a local Ray instance
            is started for the jobs and shut down after them.

    Returns:
        Every job's outcome, by name.
    """
    if backend not in BACKENDS:
        raise UsageError(f"--backend must be {' or '.join(BACKENDS)}, got {backend!r}")
    if workers is not None and workers < 1:
        raise UsageError(f"--workers must be at least 1, got {workers}")
    if address is not None and backend != "ray":
        raise UsageError("--address needs --backend ray")
    check_jobs(jobs)  # before any engine starts
    if backend == "ray":
        engine: Engine = RayEngine(workers, address)
    else:
        engine = LocalEngine(workers or 1)
    return schedule(jobs, engine, progress, on_done)
