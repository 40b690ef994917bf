"""dm_control composer tasks of modsoccer: ``shoot``, ``avoid`` and ``shoot_avoid``."""

from __future__ import annotations

import dataclasses

from modsoccer.world import gl

# dm_control reads MUJOCO_GL when it is first imported: a bad value must be reported first.
gl.require_backend()

import dm_env  # noqa: E402

from modsoccer.errors import UsageError  # noqa: E402
from modsoccer.tasks.environment import SoccerEnvironment  # noqa: E402
from modsoccer.tasks.keeper import KeeperSettings  # noqa: E402
from modsoccer.tasks.soccer import SoccerTask, StartSettings, TaskSettings  # noqa: E402

# Which objects each task has: (ball, keeper). Goals and field are always there.
TASKS: dict[str, tuple[bool, bool]] = {
    "shoot": (True, False),
    "avoid": (False, True),
    "shoot_avoid": (True, True),
}

__all__ = [
    "TASKS",
    "KeeperSettings",
    "SoccerTask",
    "StartSettings",
    "TaskSettings",
    "build",
    "load",
]


def build(task: str, settings: TaskSettings | None = None) -> SoccerTask:
    """The composer task called ``task``, not yet wrapped in an environment."""
    if task not in TASKS:
        raise UsageError(f"unknown task {task!r}: choose one of {', '.join(TASKS)}")
    with_ball, with_keeper = TASKS[task]
    return SoccerTask(settings or TaskSettings(), with_ball=with_ball, with_keeper=with_keeper)


def settings_from_options(**options) -> TaskSettings:
    """A :class:`TaskSettings` with the given fields replaced; unknown names are refused."""
    base = TaskSettings()
    names = {f.name for f in dataclasses.fields(base)}
    unknown = sorted(set(options) - names)
    if unknown:
        raise UsageError(
            f"unknown task option(s) {', '.join(unknown)}: known are {', '.join(sorted(names))}"
        )
    return dataclasses.replace(base, **options)


def load(task: str, seed: int | None = None, **options) -> dm_env.Environment:
    """A ready environment: see :func:`modsoccer.load`."""
    settings = options.pop("settings", None) or settings_from_options(**options)
    return SoccerEnvironment(
        build(task, settings),
        time_limit=settings.time_limit,
        random_state=seed,
        strip_singleton_obs_buffer_dim=True,
        # The MJCF never changes between episodes: compile once, reset state only.
        recompile_mjcf_every_episode=False,
        raise_exception_on_physics_error=True,
    )
