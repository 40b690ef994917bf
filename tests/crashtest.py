"""Kill a long job at named moments, resume it, and compare its outputs with those of a run
that was never killed: the guarantee every long job of modsoccer gives (training, coordinators'
learning, reproduce, sweeps).

A job is a ``modsoccer`` command line run in a subprocess. :func:`kill_and_resume` runs it
once per crash point with ``MODSOCCER_CRASH_AT`` set (see :mod:`modsoccer.io.faults`), asserting
that each run really was killed there, then once more to the end; :func:`assert_same_outputs`
compares two output folders file by file, leaving out only what measures wall-clock time.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from modsoccer.io.faults import ENV_VAR
from modsoccer.learning.checkpoint import load_checkpoint

# What differs between two equal runs: wall-clock times (keys ending in "seconds", and these).
TIME_KEYS = frozenset({"convergence_s", "convergence_s_std"})
TIME_ARRAYS = frozenset({"loop/times", "loop/curve_wall", "hidden/seconds"})


def modsoccer(args: Sequence[str], crash_at: str | None = None, timeout: float = 900):
    """Run ``modsoccer ARGS`` in a subprocess (armed to crash at ``crash_at``). The timeout
    only guards against a hang: on a loaded 2-core machine a tiny sweep on Ray took over 300 s.
    """
    env = {k: v for k, v in os.environ.items() if k != ENV_VAR}
    if crash_at:
        env[ENV_VAR] = crash_at
    return subprocess.run(
        [sys.executable, "-m", "modsoccer.cli", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def kill_and_resume(
    args: Sequence[str], crash_points: Iterable[str], between=None
) -> subprocess.CompletedProcess:
    """Run ``args`` killed at each crash point in turn, then to the end; return the last run.

    Args:
        args: The command line, which must resume what a killed run left (``--resume``).
        crash_points: ``NAME:N`` for each run that is to be killed.
        between: Called with the crash point after each kill (to check what a reader makes of
            the folder a kill left).
    """
    for point in crash_points:
        killed = modsoccer(args, crash_at=point)
        assert killed.returncode == -signal.SIGKILL, (
            f"the run was not killed at {point} (exit {killed.returncode}): {killed.stderr[-500:]}"
        )
        if between is not None:
            between(point)
    final = modsoccer(args)
    assert final.returncode == 0, final.stderr[-2000:]
    return final


def _without(value, keys: frozenset):
    if isinstance(value, dict):
        return {
            k: _without(v, keys)
            for k, v in value.items()
            if k not in keys and not k.endswith("seconds")
        }
    if isinstance(value, list):
        return [_without(v, keys) for v in value]
    return value


def _is_checkpoint(path: Path) -> bool:
    with np.load(path) as data:
        return "__meta__" in data.files


def assert_same_outputs(a: Path, b: Path, skip: Iterable[str] = ("*.png",)) -> None:
    """The folders ``a`` and ``b`` hold the same files with the same contents, wall-clock
    times aside: ``.npz`` checkpoints by metadata and arrays, JSON by value, CSV by cell.
    Files matching ``skip`` (plots, whose axes include wall seconds) must exist in both.
    """
    names_a = sorted(str(p.relative_to(a)) for p in a.rglob("*") if p.is_file())
    names_b = sorted(str(p.relative_to(b)) for p in b.rglob("*") if p.is_file())
    assert names_a == names_b, f"different files: {set(names_a) ^ set(names_b)}"
    for name in names_a:
        pa, pb = a / name, b / name
        if any(pa.match(pattern) for pattern in skip):
            continue
        if pa.suffix == ".npz" and not _is_checkpoint(pa):
            with np.load(pa) as da, np.load(pb) as db:
                assert sorted(da.files) == sorted(db.files), name
                for key in da.files:
                    assert np.array_equal(da[key], db[key], equal_nan=True), f"{name}: {key}"
        elif pa.suffix == ".npz":
            ca, cb = load_checkpoint(pa), load_checkpoint(pb)
            assert (ca.spec, ca.settings, ca.seed, ca.steps, ca.rng_state) == (
                cb.spec,
                cb.settings,
                cb.seed,
                cb.steps,
                cb.rng_state,
            ), name
            assert sorted(ca.arrays) == sorted(cb.arrays), name
            for key in ca.arrays:
                if key not in TIME_ARRAYS:
                    assert np.array_equal(ca.arrays[key], cb.arrays[key], equal_nan=True), (
                        f"{name}: {key} differs"
                    )
        elif pa.suffix == ".json":
            ja, jb = (_without(json.loads(p.read_text()), TIME_KEYS) for p in (pa, pb))
            assert ja == jb, f"{name} differs"
        elif pa.suffix == ".csv":
            ra, rb = ([_without(r, TIME_KEYS) for r in csv.DictReader(open(p))] for p in (pa, pb))
            assert ra == rb, f"{name} differs"
        else:
            assert pa.read_bytes() == pb.read_bytes(), f"{name} differs"


def kill_group_when(args: Sequence[str], condition, timeout: float = 900) -> int:
    """Start ``modsoccer ARGS`` in a session of its own, and SIGKILL the whole process group
    (the command and every worker it spawned, as a power cut would) as soon as
    ``condition()`` holds. Returns the exit status (negative: killed; 0: it finished first).
    """
    import time

    env = {k: v for k, v in os.environ.items() if k != ENV_VAR}
    process = subprocess.Popen(
        [sys.executable, "-m", "modsoccer.cli", *args],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.monotonic() + timeout
    while process.poll() is None and time.monotonic() < deadline:
        if condition():
            os.killpg(process.pid, signal.SIGKILL)
            break
        time.sleep(0.05)
    return process.wait(timeout=60)
