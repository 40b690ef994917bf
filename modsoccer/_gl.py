"""Choose MuJoCo's off-screen OpenGL backend before MuJoCo is imported.

MuJoCo and dm_control read ``MUJOCO_GL`` once, at import. modsoccer never opens a window, so it
accepts only the two headless backends: EGL (GPU, or CPU through Mesa's llvmpipe) and OSMesa
(pure software, Debian's ``libosmesa6``). When the variable is unset, EGL is preferred, then
OSMesa. Problems are recorded, not raised, at import, so that ``modsoccer --help`` works on a
machine without GL; :func:`require_backend` raises them where rendering actually starts.
"""

from __future__ import annotations

import ctypes.util
import os
from collections.abc import Callable, MutableMapping

from modsoccer.errors import UsageError

BACKENDS = ("egl", "osmesa")

# The shared library each backend loads, and the Debian package that provides it.
_LIBRARIES = {"egl": ("EGL", "libegl1 and libgl1-mesa-dri"), "osmesa": ("OSMesa", "libosmesa6")}

_problem: str | None = None


def select_backend(
    environ: MutableMapping[str, str] | None = None,
    find_library: Callable[[str], str | None] = ctypes.util.find_library,
) -> tuple[str | None, str | None]:
    """Pick the backend and set ``MUJOCO_GL`` / ``PYOPENGL_PLATFORM`` in ``environ``.

    Args:
        environ: The environment to read and update (``os.environ`` by default).
        find_library: Finds a shared library by its short name (injectable for tests).

    Returns:
        ``(backend, problem)``: the backend chosen (or ``None``) and a one-line message saying
        what is wrong and what to install (or ``None`` when all is well).

    """
    environ = os.environ if environ is None else environ
    requested = environ.get("MUJOCO_GL", "").strip().lower()
    if requested:
        if requested not in BACKENDS:
            return None, (
                f"MUJOCO_GL={requested!r} is not supported: modsoccer renders off-screen only, "
                f"set MUJOCO_GL to one of {', '.join(BACKENDS)} or leave it unset"
            )
        library, package = _LIBRARIES[requested]
        if find_library(library) is None:
            return None, (
                f"MUJOCO_GL={requested} needs lib{library}, which is not installed: "
                f"install Debian's {package} (apt-get install {package.replace(' and ', ' ')})"
            )
        chosen = requested
    else:
        chosen = next((b for b in BACKENDS if find_library(_LIBRARIES[b][0])), None)
        if chosen is None:
            return None, (
                "no off-screen OpenGL found: install Debian's libegl1 and libgl1-mesa-dri (EGL) "
                "or libosmesa6 (OSMesa), or set MUJOCO_GL"
            )
    environ["MUJOCO_GL"] = chosen
    environ.setdefault("PYOPENGL_PLATFORM", chosen)
    return chosen, None


def configure() -> None:
    """Select the backend for this process (called once, when ``modsoccer`` is imported)."""
    global _problem
    _, _problem = select_backend()


def require_backend() -> None:
    """Raise the recorded backend problem, if any, as a one-line :class:`UsageError`."""
    if _problem is not None:
        raise UsageError(_problem)
