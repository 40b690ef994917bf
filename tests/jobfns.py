"""Job functions for the runner's tests (imported by name in spawned workers)."""

from __future__ import annotations

import os
import signal
from pathlib import Path


def square(x: int, log: str | None = None) -> dict:
    if log:
        with open(log, "a") as f:
            f.write(f"{x}\n")
    return {"x": x, "square": x * x}


def fail(message: str) -> dict:
    raise ValueError(message)


def die() -> dict:
    os.kill(os.getpid(), signal.SIGKILL)
    return {}


def after(names: list[str], log: str) -> dict:
    """Succeeds only if the jobs it depends on wrote their lines to ``log`` first."""
    done = Path(log).read_text().split() if Path(log).exists() else []
    return {"saw": done}


def pid() -> dict:
    """The process the job ran in."""
    return {"pid": os.getpid()}


def niceness() -> dict:
    return {"niceness": os.nice(0)}
