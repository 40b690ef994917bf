"""Write a file under a temporary name and rename it into place only when it is complete.

A crash, a Ctrl-C or an error while writing never leaves a partial file under the final name:
readers see the old file or the new one, never half of one.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from modsoccer.errors import UsageError
from modsoccer.io.faults import crash_point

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


def write_json(path: str | os.PathLike, record: dict) -> None:
    """Write ``record`` as indented JSON, atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(record, indent=2, default=json_default))


def json_default(value):
    """``json.dumps``' ``default`` for numpy scalars."""
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def write_csv(
    path: str | os.PathLike, rows: Sequence[dict], fieldnames: Sequence[str] | None = None
) -> None:
    """Write ``rows`` as CSV with a header (``fieldnames``, else the first row's keys),
    atomically; ``None`` is written as an empty cell.
    """
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(fieldnames or rows[0]))
        writer.writeheader()
        writer.writerows(rows)
