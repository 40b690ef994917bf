"""Write a file under a temporary name and rename it into place only when it is complete.

A crash, a Ctrl-C or an error while writing never leaves a partial file under the final name:
readers see the old file or the new one, never half of one.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

from modsoccer.errors import UsageError
from modsoccer.faults import crash_point

PARTIAL_SUFFIX = ".partial"


def check_writable(path: str | os.PathLike) -> Path:
    """Refuse, with a one-line :class:`UsageError`, a path that cannot be written.

    Args:
        path: Where a file is to be written. Its folder must exist and be writable.

    Returns:
        The path as a :class:`Path`.

    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise UsageError(f"cannot write {path}: it is a directory")
    if folder.exists() and not folder.is_dir():
        raise UsageError(f"cannot write {path}: {folder} is not a folder")
    if not folder.is_dir():
        raise UsageError(f"cannot write {path}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        raise UsageError(f"cannot write {path}: folder {folder} is not writable")
    return path


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it to ``path`` if the block succeeds.

    Args:
        path: The final file name.

    Yields:
        ``path`` with :data:`PARTIAL_SUFFIX` appended, to be written by the caller.

    """
    final = check_writable(path)
    partial = final.with_name(final.name + PARTIAL_SUFFIX)
    try:
        yield partial
        crash_point(f"write:{final.name}")
        os.replace(partial, final)
        crash_point(f"wrote:{final.name}")
    finally:
        if partial.exists():
            partial.unlink()
