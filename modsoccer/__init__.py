"""modsoccer: vision-based modular reinforcement learning for robot soccer.

Importing the package chooses MuJoCo's off-screen GL backend (EGL, then OSMesa) before MuJoCo
is imported anywhere, so import it before ``mujoco`` or ``dm_control``.
"""

from __future__ import annotations

from modsoccer.world import gl

gl.configure()

from modsoccer.errors import UsageError  # noqa: E402
from modsoccer.world.actions import ACTIONS, PRIMITIVES  # noqa: E402

__version__ = "0.1.0"
__all__ = ["ACTIONS", "PRIMITIVES", "UsageError", "load"]


def load(task: str, seed: int | None = None, **options):
    """Build a task as a ``dm_env.Environment``.

    Args:
        task: ``"shoot"``, ``"avoid"`` or ``"shoot_avoid"``.
        seed: Seeds every random draw of the environment: the same seed gives the same episode,
            bit for bit, on one machine.
        **options: Fields of :class:`modsoccer.tasks.TaskSettings` to override, or
            ``settings=TaskSettings(...)``.

    Returns:
        The environment. Actions are indices into :data:`ACTIONS`.

    """
    from modsoccer.tasks import load as _load

    return _load(task, seed=seed, **options)
