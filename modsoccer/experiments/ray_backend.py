"""The ``ray`` backend of :func:`~modsoccer.experiments.runner.run_jobs`: one Ray task a job.

Each job is a task of one CPU calling :func:`~modsoccer.experiments.runner.call` in a Ray
worker, started once its dependencies have succeeded. Jobs write their outputs into their own
folders (on a cluster, a folder every node sees at the same path) and only their small
summaries travel back through Ray. With an ``address`` the jobs go to that cluster; without
one a local Ray instance of ``workers`` CPUs is started for them and shut down afterwards.
Every node needs ``modsoccer`` installed (``pip install 'modsoccer[ray]'``) in the same
version as the driver.
"""

from __future__ import annotations

import os
import socket
import sys
import time
from collections.abc import Sequence
from typing import Any

from modsoccer.errors import UsageError
from modsoccer.experiments.job import Job, Outcome, call_reporting, one_line, ran

# How long a Ctrl-C waits for interrupted tasks to unwind (their files are atomic either way).
STOP_SECONDS = 30.0


def import_ray():
    """The ``ray`` module, or a one-line :class:`UsageError` saying how to install it."""
    try:
        import ray
    except ImportError:
        raise UsageError(
            "--backend ray needs Ray: pip install 'modsoccer[ray]' (or use --backend local)"
        ) from None
    return ray


def _check_reachable(address: str, seconds: float = 5.0) -> None:
    """Refuse at once an address where nothing listens (``ray.init`` would retry for a minute
    and more); ``auto`` and addresses without a port are left to Ray.
    """
    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        return
    try:
        socket.create_connection((host, int(port)), timeout=seconds).close()
    except OSError as error:
        raise UsageError(f"cannot reach the Ray cluster at {address}: {error}") from None


# Ray's own setting (an environment variable its raylet reads) of its workers' niceness.
WORKER_NICENESS = "RAY_worker_niceness"


def start_ray(workers: int | None, address: str | None) -> bool:
    """Connect to the cluster at ``address``, or start a local instance of ``workers`` CPUs;
    ``False`` (and nothing done) if this process is connected already.
    """
    ray = import_ray()
    if ray.is_initialized():
        return False
    options: dict[str, Any] = {"include_dashboard": False, "configure_logging": False}
    if address is not None:
        _check_reachable(address)
        try:
            ray.init(address=address, **options)
        except (ConnectionError, RuntimeError, ValueError) as error:
            message = f"cannot reach the Ray cluster at {address}: {one_line(error)}"
            raise UsageError(message) from None
        return True
    # A local instance's workers start from this process's environment: give them its import
    # path too, as spawned processes get it (job functions may live outside the package), and
    # this process's priority: Ray starts workers at nice 15, which starves them beside any
    # other work (the test sweep: 333 s in the suite against 29 s alone).
    local = {"PYTHONPATH": os.pathsep.join(p for p in sys.path if p), WORKER_NICENESS: "0"}
    before = {name: os.environ.get(name) for name in local}
    os.environ.update(local)
    try:
        ray.init(num_cpus=workers or os.cpu_count() or 1, **options)
    finally:
        for name, value in before.items():
            if value is None:
                del os.environ[name]
            else:
                os.environ[name] = value
    return True


class RayEngine:
    """Jobs as Ray tasks (see the module docstring).

    Args:
        workers: Tasks in flight at once; without ``address`` also the CPUs of the local
            instance. ``None`` with an ``address``: as many as the cluster takes.
        address: A Ray cluster's address (``ray://HOST:10001`` or ``HOST:6379``), or ``None``.
    """

    def __init__(self, workers: int | None, address: str | None) -> None:
        self._ray = import_ray()
        self.slots = workers
        self._started = start_ray(workers, address)
        # No retries: a job that failed fails again; one whose worker died is reported.
        self._task = self._ray.remote(num_cpus=1, max_retries=0)(call_reporting)

    def submit(self, job: Job) -> Any:
        """Start ``job`` as a task; its handle is the task's object ref."""
        return self._task.remote(job.function, job.kwargs)

    def ready(self, handles: Sequence[Any]) -> list[Any]:
        """Block until at least one task has ended; return those that have."""
        while True:  # in short waits, so that Ctrl-C reaches this process promptly
            done, _ = self._ray.wait(list(handles), num_returns=1, timeout=1.0)
            if done:
                return done

    def collect(self, handle: Any, job: Job) -> Outcome:
        """The outcome of an ended task."""
        try:
            summary, seconds, cpu = self._ray.get(handle)
        except Exception as error:  # noqa: BLE001 - the job's error, or its worker's death
            cause = getattr(error, "cause", None)  # a task's own error, inside Ray's wrapper
            return Outcome(job.name, False, error=one_line(cause or error))
        return ran(job, summary, seconds, cpu)

    def stop(self, handles: Sequence[Any] = ()) -> None:
        """Ctrl-C: interrupt the running tasks (a ``KeyboardInterrupt`` in each) and give them
        a moment to unwind.
        """
        for handle in handles:
            self._ray.cancel(handle)
        if handles:
            self._ray.wait(list(handles), num_returns=len(handles), timeout=STOP_SECONDS)

    def close(self) -> None:
        """Shut down the instance started here (or disconnect from the cluster)."""
        if self._started:
            self._ray.shutdown()
            self._started = False


def noop() -> dict:
    """A job that does nothing: what :func:`overhead` times."""
    return {}


def overhead(workers: int = 2, tasks: int = 8) -> dict:
    """What Ray costs here before any work: ``ray.init`` of a local instance, and the
    round trip of an empty task (the first ones start the workers), in seconds.
    """
    ray = import_ray()
    if ray.is_initialized():
        raise UsageError("Ray is already initialised in this process")
    start = time.perf_counter()
    engine = RayEngine(workers, None)
    init = time.perf_counter() - start
    try:
        job = Job("noop", "modsoccer.experiments.ray_backend:noop")
        start = time.perf_counter()
        first = [engine.submit(job) for _ in range(workers)]
        ray.get(first)
        cold = (time.perf_counter() - start) / workers
        start = time.perf_counter()
        ray.get([engine.submit(job) for _ in range(tasks)])
        warm = (time.perf_counter() - start) / tasks
    finally:
        start = time.perf_counter()
        engine.close()
        shutdown = time.perf_counter() - start
    return {
        "ray_init_s": init,
        "ray_first_task_s": cold,
        "ray_task_s": warm,
        "ray_shutdown_s": shutdown,
    }
