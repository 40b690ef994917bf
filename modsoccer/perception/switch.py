"""One switch between the two ways of perceiving: ``camera`` (render, then HSV extraction)
and ``projected`` (the same :class:`~modsoccer.perception.percept.Percept` from poses, no
rendering).

Every learner and experiment opens its environment through :func:`open_env`, so the setting
``perception="camera" | "projected"`` means the same thing everywhere.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import dm_env

import modsoccer
from modsoccer.config import lookup, override
from modsoccer.errors import UsageError
from modsoccer.perception import adaptive, profiles, reality
from modsoccer.perception.percept import Percept
from modsoccer.perception.profiles import Profile
from modsoccer.perception.projection import Projector
from modsoccer.tasks import KeeperSettings, TaskSettings, settings_from_options
from modsoccer.tasks.soccer import COLLISION_RULES

PERCEPTIONS = ("camera", "projected")

Perceive = Callable[[dm_env.TimeStep], Percept]


def check_perception(perception: str) -> str:
    """Return ``perception`` if known, else raise a one-line :class:`UsageError`."""
    if perception not in PERCEPTIONS:
        raise UsageError(f"unknown perception {perception!r}: choose camera or projected")
    return perception


def keeper_settings(changes: Mapping[str, Any] | None):
    """:class:`modsoccer.tasks.KeeperSettings` with ``changes`` (field -> value, as a run's
    or a preset's ``keeper`` table holds them) applied to its defaults.

    Raises:
        UsageError: An unknown field, or a value of the wrong type, in one line.
    """
    return override(KeeperSettings(), dict(changes or {}), "keeper.")


def keeper_changes(changes: Mapping[str, Any] | None) -> dict[str, Any]:
    """``changes`` to the keeper checked and typed (``{"view_range": "1.5"}`` from the command
    line becomes ``{"view_range": 1.5}``), so that a run records what its keeper was.
    """
    if not changes:
        return {}
    keeper = keeper_settings(changes)
    return {name: getattr(keeper, name) for name in changes}


WORLD_EXCLUDED = ("keeper", "time_limit", "render_camera")
"""Task settings a ``world`` may not change: each has its own setting (``keeper``, the
episode's seconds, ``perception``)."""


def world_settings(changes: Mapping[str, Any] | None, base: TaskSettings | None = None):
    """:class:`modsoccer.tasks.TaskSettings` (``base``, else the defaults) with ``changes``
    (dotted field -> value, as a run's or a preset's ``world`` table holds them:
    ``{"collision_rule": "once", "start.keeper_x": [0.8, 1.2]}``) applied.

    Raises:
        UsageError: An unknown or excluded field, or a value of the wrong type, in one line.
    """
    changes = dict(changes or {})
    for name in changes:
        if name.partition(".")[0] in WORLD_EXCLUDED:
            raise UsageError(
                f"world.{name} is set elsewhere: use keeper, episode_seconds or perception"
            )
    settings = override(base or TaskSettings(), changes, "world.")
    if settings.collision_rule not in COLLISION_RULES:
        raise UsageError(
            f"world.collision_rule must be one of {', '.join(COLLISION_RULES)}, "
            f"got {settings.collision_rule!r}"
        )
    return settings


def world_changes(changes: Mapping[str, Any] | None) -> dict[str, Any]:
    """``changes`` to the task's settings checked and typed (``{"collision_gap": "2"}`` becomes
    ``{"collision_gap": 2.0}``, ranges become tuples), so that a run records what its world was.
    """
    if not changes:
        return {}
    settings = world_settings(changes)
    out = {}
    for name in changes:
        value = lookup(settings, name)
        out[name] = list(value) if isinstance(value, tuple) else value
    return out


def randomise_changes(ranges: Mapping[str, Any] | None) -> dict[str, list[float]]:
    """Domain randomisation's ``ranges`` (perturbation -> ``[low, high]``) checked and typed, as
    a run records them (:func:`modsoccer.perception.profiles.from_ranges`).

    Raises:
        UsageError: An unknown perturbation or a bad range, in one line.
    """
    return {n: [lo, hi] for n, lo, hi in profiles.from_ranges(dict(ranges or {})).ranges}


def check_profile(perception: str, spec: str | Profile | None) -> Profile:
    """The reality-gap profile ``spec`` names (:func:`modsoccer.perception.profiles.profile`),
    checked against ``perception``.

    Raises:
        UsageError: An unknown profile or a bad value, or one that perturbs the image with
            ``projected`` perception (it renders no image to perturb), in one line.
    """
    prof = profiles.profile(spec)
    if perception == "projected" and prof.needs_camera():
        raise UsageError(
            f"world profile {prof.name!r} perturbs the camera image, and projected perception "
            "renders no image to perturb: use camera perception"
        )
    return prof


def open_env(
    task: str,
    seed: int | None,
    perception: str = "camera",
    keeper: Mapping[str, Any] | None = None,
    lines: bool = True,
    world: Mapping[str, Any] | None = None,
    profile: str | Profile | None = None,
    vision: str = "fixed",
    **options,
):
    """An environment and the function that turns its timesteps into percepts.

    Args:
        task: ``shoot``, ``avoid`` or ``shoot_avoid``.
        seed: The environment's seed.
        perception: ``camera`` renders the robot camera and extracts HSV blobs; ``projected``
            skips rendering and projects the objects through the camera model.
        keeper: Changes to the keeper's :class:`~modsoccer.tasks.KeeperSettings` (a run's
            ``keeper`` setting); ``None`` or empty: the defaults.
        lines: Whether the percept needs the field lines. The camera path always measures
            them; the projected one skips drawing them when not (a fifth of its cost), and its
            percepts then have ``lines=None``: pass ``False`` only for a state space that
            reads no line image (:func:`modsoccer.states.reads_lines`).
        world: Changes to the task's :class:`~modsoccer.tasks.TaskSettings` (a run's
            ``world`` setting, :func:`world_settings`); ``None`` or empty: the defaults.
        profile: A reality-gap profile (:mod:`modsoccer.perception.profiles`): ``None`` or
            ``clean`` for today's world; one that perturbs the image needs ``camera``
            (the projected path takes the world's, the camera pose's and latency).
        vision: The camera path's colour extraction (:mod:`modsoccer.perception.adaptive`):
            ``fixed`` thresholds, ``adaptive`` ones set from each frame, or ``calibrated``
            ones fitted to each episode's first labelled frames.
        **options: :class:`modsoccer.tasks.TaskSettings` fields.

    Returns:
        ``(env, perceive)``; call ``perceive(timestep)`` after each reset or step.
    """
    check_perception(perception)
    prof = check_profile(perception, profile)
    adaptive.extractor(vision)  # an unknown vision is refused before the environment is built
    if vision != "fixed" and perception != "camera":
        raise UsageError(f"vision {vision!r} reads camera images: use camera perception")
    if keeper:
        options["keeper"] = keeper_settings(keeper)
    options["render_camera"] = perception == "camera"
    if world:
        options = {"settings": world_settings(world, settings_from_options(**options))}
    env = modsoccer.load(task, seed=seed, **options)
    gap = reality.attach(env, prof)
    if perception == "camera":
        return env, adaptive.perceiver(vision, env)

    projector = Projector(env, lines=lines)
    if gap is None:
        return env, lambda timestep: projector.percept(env.physics)
    return env, reality.delayed(gap, projector, env)
