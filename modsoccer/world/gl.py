"""Choose MuJoCo's off-screen OpenGL backend before MuJoCo is imported.

MuJoCo and dm_control read ``MUJOCO_GL`` once, at import. modsoccer never opens a window, so it
accepts only the two headless backends: EGL (GPU, or CPU through Mesa's llvmpipe) and OSMesa
(pure software, Debian's ``libosmesa6``). When the variable is unset, EGL is preferred, then
OSMesa. Problems are recorded, not raised, at import, so that ``modsoccer --help`` works on a
machine without GL; :func:`require_backend` raises them where rendering actually starts.

It also frees, at interpreter exit, the rendering contexts of physics that were never closed
(:func:`track`), before the thread they need is stopped: see :func:`free_tracked_contexts`.
"""

from __future__ import annotations

import concurrent.futures.thread  # noqa: F401 (registers its shutdown hook: see below)
import contextlib
import ctypes.util
import os
import threading
import weakref
from collections.abc import Callable, MutableMapping

from modsoccer.errors import UsageError

BACKENDS = ("egl", "osmesa")

# The shared library each backend loads, and the Debian package that provides it.
_LIBRARIES = {"egl": ("EGL", "libegl1 and libgl1-mesa-dri"), "osmesa": ("OSMesa", "libosmesa6")}

_problem: str | None = None

# GL contexts of the physics modsoccer renders (tasks/camera.py), weakly: a context freed with
# its physics (env.close) drops out by itself.
_tracked: weakref.WeakSet = weakref.WeakSet()
_hook_registered = False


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
    # PyOpenGL loads only the platform PYOPENGL_PLATFORM names, and dm_control refuses any
    # other than MUJOCO_GL's: with MUJOCO_GL unset, one of ours there is the user's choice.
    platform = environ.get("PYOPENGL_PLATFORM", "").strip().lower()
    source = "MUJOCO_GL"
    if not requested and platform in BACKENDS:
        requested, source = platform, "PYOPENGL_PLATFORM"
    if requested:
        if requested not in BACKENDS:
            return None, (
                f"MUJOCO_GL={requested!r} is not supported: modsoccer renders off-screen only, "
                f"set MUJOCO_GL to one of {', '.join(BACKENDS)} or leave it unset"
            )
        library, package = _LIBRARIES[requested]
        if find_library(library) is None:
            return None, (
                f"{source}={requested} needs lib{library}, which is not installed: "
                f"install Debian's {package} (apt-get install {package.replace(' and ', ' ')})"
            )
        chosen = requested
    else:
        chosen = next(iter(installed_backends(find_library)), None)
        if chosen is None:
            return None, (
                "no off-screen OpenGL found: install Debian's libegl1 and libgl1-mesa-dri (EGL) "
                "or libosmesa6 (OSMesa), or set MUJOCO_GL"
            )
    if platform and platform != chosen:
        return None, (
            f"PYOPENGL_PLATFORM={platform} does not match MUJOCO_GL={chosen}: "
            f"unset PYOPENGL_PLATFORM or set it to {chosen}"
        )
    environ["MUJOCO_GL"] = chosen
    environ["PYOPENGL_PLATFORM"] = chosen
    return chosen, None


def installed_backends(
    find_library: Callable[[str], str | None] = ctypes.util.find_library,
) -> tuple[str, ...]:
    """The backends whose library is installed here, in order of preference."""
    return tuple(b for b in BACKENDS if find_library(_LIBRARIES[b][0]))


def configure() -> None:
    """Select the backend for this process (called once, when ``modsoccer`` is imported)."""
    global _problem
    _, _problem = select_backend()
    _register_exit_hook()


def track(physics) -> None:
    """Have a physics' rendering context freed at exit, should the physics never be closed."""
    _tracked.add(physics.contexts.gl)


def free_tracked_contexts() -> None:
    """Free the tracked GL contexts whose calls run on a worker thread of their own.

    dm_control's OSMesa contexts run every GL call on a ``concurrent.futures`` worker thread
    (its offloading render executor) and free themselves from ``atexit`` or ``__del__``. But
    ``concurrent.futures`` stops its workers in :mod:`threading`'s exit hooks, which run
    before ``atexit``: those frees then fail with "cannot schedule new futures after
    shutdown", one traceback each. Run from a threading exit hook registered after
    ``concurrent.futures``' own (they run last registered first), this does what
    dm_control's own at-exit free does, while the worker still runs; that free, and the
    ``__del__`` of the context and of MuJoCo's context on it, then find it freed. EGL
    contexts run on the calling thread and free themselves at exit, so they are left alone.
    """
    current = threading.current_thread()
    for context in list(_tracked):
        thread = context.thread  # None once freed
        # A process forked from the one that made the context has no such thread alive: the
        # free would wait for it for ever.
        if thread is not None and thread is not current and thread.is_alive():
            # An exception here would skip the hooks after this one, concurrent.futures' own
            # among them; a context left unfreed is freed, or reported, by dm_control's atexit.
            with contextlib.suppress(Exception):
                context._free_unconditionally()


def _register_exit_hook() -> None:
    """Register :func:`free_tracked_contexts` to run before ``concurrent.futures`` shuts down."""
    global _hook_registered
    if _hook_registered:
        return
    # Importing concurrent.futures.thread (above) registered its shutdown hook first, so ours,
    # registered now, runs before it. threading._register_atexit is CPython's hook for
    # exactly this (concurrent.futures uses it), there since 3.9.
    threading._register_atexit(free_tracked_contexts)
    _hook_registered = True


def require_backend() -> None:
    """Raise the recorded backend problem, if any, as a one-line :class:`UsageError`."""
    if _problem is not None:
        raise UsageError(_problem)
