"""Where the MJCF models are, in a source checkout and in an installed wheel alike."""

from __future__ import annotations

import importlib.resources
from pathlib import Path

MODELS = ("car", "ball", "goal", "field", "keeper")


def mjcf_path(model: str, filename: str | None = None) -> Path:
    """Path of a model's XML file (``mjcf/<model>/<model>.xml`` unless ``filename`` is given).

    Args:
        model: One of :data:`MODELS`, or ``"common"``.
        filename: A file inside that model's folder.

    Returns:
        The file's absolute path.

    """
    root = Path(str(importlib.resources.files("modsoccer.mjcf")))
    path = root / model / (filename or f"{model}.xml")
    if not path.is_file():
        raise FileNotFoundError(f"MJCF file missing from the installation: {path}")
    return path
