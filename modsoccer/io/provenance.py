"""What made a figure: the package, its commit, the versions of what it ran on, and the machine.

An episode is chaotic: the same seed gives another episode under another mujoco or dm_control
release (contacts are solved a little differently, and a macro-action ends one primitive
sooner), so a recorded figure means something only beside the versions that made it. Every
run folder, report, sweep, recording and benchmark records :func:`provenance`;
:func:`version_warning` says in one line when a run was made under other versions of mujoco or
dm_control than the ones about to read it.
"""

from __future__ import annotations

import functools
import os
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

# The distributions whose versions are recorded (numba compiles the projection's kernels).
PACKAGES = ("mujoco", "dm_control", "numpy", "numba")
# Those whose release changes episodes: a run made under others is warned about.
EPISODE_PACKAGES = ("mujoco", "dm_control")

_SOURCE = Path(__file__).resolve().parents[2]


def _version(distribution: str) -> str | None:
    try:
        return metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return None


def _git(*args: str) -> str | None:
    try:
        done = subprocess.run(
            ["git", "-C", str(_SOURCE), *args],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip()


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


@functools.cache
def _static() -> dict:
    # A git checkout (editable install) has a commit; an installed wheel has none.
    commit = _git("rev-parse", "HEAD") if (_SOURCE / ".git").exists() else None
    dirty = None
    if commit is not None:
        status = _git("status", "--porcelain", "--untracked-files=no")
        dirty = None if status is None else bool(status)
    return {
        "modsoccer": _version("modsoccer"),
        "commit": commit,
        "dirty": dirty,
        "python": platform.python_version(),
        **{name: _version(name.replace("_", "-")) for name in PACKAGES},
        "cpu": _cpu_model(),
        "platform": f"{sys.platform}-{platform.machine()}",
    }


def provenance() -> dict:
    """What is making a figure now.

    Returns:
        ``{"modsoccer", "commit", "dirty", "python", "mujoco", "dm_control", "numpy", "numba",
        "gl", "cpu", "platform"}``: versions as strings (``None`` where a package is missing);
        ``commit`` and ``dirty`` are ``None`` outside a git checkout; ``gl`` is the off-screen
        backend chosen at import (``MUJOCO_GL``).

    """
    return {**_static(), "gl": os.environ.get("MUJOCO_GL")}


def describe(record: dict) -> str:
    """``record`` (a :func:`provenance`) in one line of words."""
    commit = record.get("commit")
    at = "" if commit is None else f" at {commit[:10]}{' (dirty)' if record.get('dirty') else ''}"
    versions = ", ".join(f"{name} {record.get(name)}" for name in PACKAGES)
    return (
        f"modsoccer {record.get('modsoccer')}{at}, Python {record.get('python')}, {versions}, "
        f"GL {record.get('gl')}, CPU {record.get('cpu')}"
    )


def version_warning(recorded: dict | None, what: str) -> str | None:
    """One line saying how ``what`` was made under other episode-changing versions, or None.

    Args:
        recorded: The ``provenance`` a run recorded (``None`` for a run that recorded none).
        what: What the run is, for the message (a path).

    """
    if not recorded:
        return (
            f"warning: {what} records no versions: its episodes may differ under mujoco "
            f"{_version('mujoco')}, dm_control {_version('dm-control')}"
        )
    now = provenance()
    differ = [
        f"{name} {recorded.get(name)} (now {now[name]})"
        for name in EPISODE_PACKAGES
        if recorded.get(name) != now[name]
    ]
    if not differ:
        return None
    return f"warning: {what} was made under {', '.join(differ)}: its episodes will differ"


def warn_versions(recorded: dict | None, what: str) -> None:
    """Print :func:`version_warning` to standard error when there is one."""
    line = version_warning(recorded, what)
    if line is not None:
        print(line, file=sys.stderr)
