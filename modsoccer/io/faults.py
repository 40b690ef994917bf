"""Named crash points, so that tests can kill a long job at an exact moment.

A job killed at any moment must resume to the outputs of one that was not (checkpoints,
curves, selections, files half written). Killing a process from outside at a random time
rarely hits the narrow moments that matter (between writing a file and renaming it, right
after a checkpoint), so the code marks them: ``crash_point("write:checkpoint.npz")``. With
the environment variable ``MODSOCCER_CRASH_AT=NAME:N`` set, the process kills itself with
SIGKILL (no cleanup, no ``finally``, as a power cut or the OOM killer would) the ``N``-th time
it passes the point ``NAME`` (``N`` defaults to 1). Unset, a crash point costs one comparison.

Crash points: ``decision`` (every macro-action of a learning loop), ``episode`` (after each
learning episode), ``curve`` (after a curve evaluation), ``select`` (after each candidate of a
final selection), ``write:NAME`` (a file's ``.partial`` is complete, not yet renamed) and
``wrote:NAME`` (just renamed into place).
"""

from __future__ import annotations

import os
import signal

ENV_VAR = "MODSOCCER_CRASH_AT"


def _parse(spec: str | None) -> tuple[str, int] | None:
    if not spec:
        return None
    name, _, count = spec.rpartition(":")
    if not name or not count.isdigit():
        return spec, 1
    return name, int(count)


_target = _parse(os.environ.get(ENV_VAR))
_passes = 0


def crash_point(name: str) -> None:
    """Kill this process with SIGKILL if ``name`` is the armed crash point's ``N``-th pass."""
    global _passes
    if _target is None or name != _target[0]:
        return
    _passes += 1
    if _passes >= _target[1]:
        os.kill(os.getpid(), signal.SIGKILL)
