"""Reality-gap profiles: named sets of seeded perturbations of what the robot camera sees and
how the world moves (issue 24).

A :class:`Profile` maps perturbation names (:data:`PERTURBATIONS`) to ranges; every episode
draws one value from each range (:func:`sample`), and :mod:`modsoccer.perception.reality`
applies the draw to an environment. ``clean`` has no perturbation: today's flat, emissive
rendering and nominal physics, exactly. A profile is written as a spec string, its name
then changes: ``lab``, ``harsh``, ``clean,noise=4:8``, ``lab,latency=2:2,jpeg=off``.

Why the ranges are plausible for the paper's 1996 robot (section 6.2: a TV camera on the car,
its NTSC signal sent over UHF to a Datacube MaxVideo 200 that thresholds HSV): the figures
marked *judgement* are ours, not measured on that hardware; docs/decisions.md ("The reality
gap (issue 24)") has the reasoning and what each costs vision.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from modsoccer.errors import UsageError

COLOURED = ("ball", "goal", "keeper", "lines", "carpet")
"""The objects whose paint a per-object colour perturbation shifts (each its own draw)."""


@dataclass(frozen=True)
class Perturbation:
    """One kind of perturbation.

    Attributes:
        name: As written in a spec.
        stage: ``scene`` (the rendered scene), ``sensor`` (the frame after rendering),
            ``link`` (when the frame arrives) or ``world`` (the physics).
        unit: What a value is.
        bounds: The values a range may take, inclusive: outside, a spec is refused.
        per_object: One draw per object in :data:`COLOURED` rather than one an episode.
        integer: Values are whole numbers (both ends of the range included).
        doc: What it changes.
    """

    name: str
    stage: str
    unit: str
    bounds: tuple[float, float]
    per_object: bool = False
    integer: bool = False
    doc: str = ""


PERTURBATIONS: dict[str, Perturbation] = {
    p.name: p
    for p in (
        Perturbation(
            "light",
            "scene",
            "share of light",
            (0.0, 1.0),
            doc="materials lose this share of their emission to MuJoCo's sun and ambient "
            "light: faces away from the sun darken (1: emission 0)",
        ),
        Perturbation(
            "hue", "scene", "degrees", (-60.0, 60.0), True, doc="paint hue shift, per object"
        ),
        Perturbation(
            "saturation", "scene", "factor", (0.1, 2.0), True, doc="paint saturation, per object"
        ),
        Perturbation(
            "value", "scene", "factor", (0.1, 2.0), True, doc="paint brightness, per object"
        ),
        Perturbation(
            "tilt", "scene", "degrees", (-20.0, 20.0), doc="camera pitch off its nominal -26"
        ),
        Perturbation(
            "fov", "scene", "degrees", (-20.0, 20.0), doc="vertical field of view off its 60"
        ),
        Perturbation(
            "blur", "sensor", "pixels", (0.0, 5.0), doc="Gaussian blur sigma (focus, optics)"
        ),
        Perturbation(
            "exposure", "sensor", "factor", (0.1, 4.0), doc="the whole frame's gain (iris, AGC)"
        ),
        Perturbation(
            "noise", "sensor", "grey levels", (0.0, 64.0), doc="Gaussian noise sigma a pixel"
        ),
        Perturbation("jpeg", "sensor", "quality", (5.0, 100.0), doc="JPEG quality (4:2:0 chroma)"),
        Perturbation("latency", "link", "control steps", (0, 5), integer=True, doc="frame delay"),
        Perturbation(
            "wheel_friction", "world", "factor", (0.1, 5.0), doc="the car's wheel-carpet friction"
        ),
        Perturbation("ball_mass", "world", "factor", (0.1, 10.0), doc="the ball's mass"),
        Perturbation(
            "keeper_speed", "world", "factor", (0.0, 4.0), doc="the keeper's chasing speed"
        ),
    )
}

PROFILES: dict[str, dict[str, tuple[float, float]]] = {
    "clean": {},
    # A lab: fluorescent light, a camera set up and calibrated that morning, a good link.
    "lab": {
        "light": (0.4, 0.7),
        "hue": (-6.0, 6.0),
        "saturation": (0.8, 1.0),
        "value": (0.8, 1.1),
        "tilt": (-2.0, 2.0),
        "fov": (-2.0, 2.0),
        "blur": (0.0, 0.7),
        "exposure": (0.85, 1.15),
        "noise": (2.0, 6.0),
        "jpeg": (60.0, 90.0),
        "latency": (0, 1),
        "wheel_friction": (0.8, 1.2),
        "ball_mass": (0.8, 1.25),
        "keeper_speed": (0.8, 1.2),
    },
    # A hall: mixed daylight, a knocked camera, a weak UHF link, worn tyres, another ball.
    "harsh": {
        "light": (0.7, 0.95),
        "hue": (-12.0, 12.0),
        "saturation": (0.6, 1.0),
        "value": (0.6, 1.2),
        "tilt": (-5.0, 5.0),
        "fov": (-4.0, 4.0),
        "blur": (0.5, 1.5),
        "exposure": (0.7, 1.3),
        "noise": (5.0, 12.0),
        "jpeg": (25.0, 60.0),
        "latency": (1, 2),
        "wheel_friction": (0.6, 1.4),
        "ball_mass": (0.6, 1.6),
        "keeper_speed": (0.6, 1.5),
    },
}
"""The named profiles: perturbation -> (low, high), drawn uniformly per episode."""

PROJECTABLE = (
    *(n for n, p in PERTURBATIONS.items() if p.stage == "world"),
    "tilt",
    "fov",
    "latency",
)
"""Perturbations the projected path can take, for it needs no image to apply them: the
physics, the camera's pose and field of view (the model's, which it reads), and latency
(its percepts delayed)."""


@dataclass(frozen=True)
class Profile:
    """A named set of perturbation ranges.

    Attributes:
        name: The spec it was read from (:func:`profile`), canonical.
        ranges: ``(perturbation, low, high)``, in :data:`PERTURBATIONS`' order.
    """

    name: str
    ranges: tuple[tuple[str, float, float], ...]

    @property
    def clean(self) -> bool:
        """Whether nothing is perturbed."""
        return not self.ranges

    def names(self) -> tuple[str, ...]:
        """The perturbations it draws."""
        return tuple(r[0] for r in self.ranges)

    def needs_camera(self) -> bool:
        """Whether it perturbs anything the projected path cannot (:data:`PROJECTABLE`)."""
        return any(n not in PROJECTABLE for n in self.names())

    def only(self, name: str) -> Profile:
        """The profile with ``name`` alone (to see what one perturbation does)."""
        kept = tuple(r for r in self.ranges if r[0] == name)
        return Profile(_spec("clean", kept), kept)


def _fmt(x: float) -> str:
    return f"{x:g}"


def _spec(base: str, ranges) -> str:
    parts = [base, *(f"{n}={_fmt(lo)}:{_fmt(hi)}" for n, lo, hi in ranges)]
    return ",".join(parts)


def _check_range(name: str, lo: float, hi: float) -> tuple[float, float]:
    p = PERTURBATIONS[name]
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
        raise UsageError(f"world profile: {name}={_fmt(lo)}:{_fmt(hi)} is not a range low:high")
    b0, b1 = p.bounds
    if lo < b0 or hi > b1:
        raise UsageError(
            f"world profile: {name}={_fmt(lo)}:{_fmt(hi)} is out of range: "
            f"{name} ({p.unit}) must lie in {_fmt(b0)}:{_fmt(b1)}"
        )
    if p.integer and (lo != int(lo) or hi != int(hi)):
        raise UsageError(f"world profile: {name} counts {p.unit}: give whole numbers")
    return float(lo), float(hi)


def _parse_range(name: str, text: str) -> tuple[float, float]:
    lo, sep, hi = text.partition(":")
    try:
        low = float(lo)
        high = float(hi) if sep else low
    except ValueError:
        raise UsageError(
            f"world profile: {name}={text} must be low:high (numbers), or off"
        ) from None
    return _check_range(name, low, high)


def profile(spec: str | Profile | None) -> Profile:
    """The profile a spec names: a profile's name, then ``name=low:high`` (or
    ``name=value``, or ``name=off``) changes, separated by commas.

    Raises:
        UsageError: An unknown profile or perturbation, or a value out of range, in one line.
    """
    if isinstance(spec, Profile):
        return spec
    text = (spec or "clean").strip()
    base, *changes = [part.strip() for part in text.split(",")]
    if base not in PROFILES:
        raise UsageError(
            f"unknown world profile {base!r}: choose one of {', '.join(PROFILES)} "
            "(then name=low:high changes, separated by commas)"
        )
    ranges = dict(PROFILES[base])
    for change in changes:
        name, sep, value = change.partition("=")
        name = name.strip()
        if name not in PERTURBATIONS or not sep:
            raise UsageError(
                f"world profile: unknown perturbation {change!r}: known are "
                f"{', '.join(PERTURBATIONS)} (as name=low:high)"
            )
        if value.strip() == "off":
            ranges.pop(name, None)
        else:
            ranges[name] = _parse_range(name, value.strip())
    ordered = tuple((n, *_check_range(n, *ranges[n])) for n in PERTURBATIONS if n in ranges)
    # A changed profile is written out whole over clean: it reads back the same from any base.
    canonical = base if ordered == _ordered(PROFILES[base]) else _spec("clean", ordered)
    return Profile(canonical, ordered)


def _ordered(ranges: dict) -> tuple:
    return tuple(
        (n, float(ranges[n][0]), float(ranges[n][1])) for n in PERTURBATIONS if n in ranges
    )


def canonical(spec: str | None) -> str:
    """``spec``'s canonical form (for settings and records), or a one-line :class:`UsageError`."""
    return profile(spec).name


@dataclass(frozen=True)
class Draw:
    """One episode's perturbations.

    Attributes:
        values: Perturbation -> value, for the profile's episode-wide perturbations.
        objects: Perturbation -> {object -> value}, for the per-object ones.
    """

    values: dict
    objects: dict

    def get(self, name: str, default: float | None = None):
        """The episode's value of ``name``, or ``default`` when it is not drawn."""
        return self.values.get(name, default)


def sample(prof: Profile, rng: np.random.Generator) -> Draw:
    """One episode's draw: every range of ``prof``, uniformly (whole numbers for integer
    perturbations), in :data:`PERTURBATIONS`' order, so that a seed gives one draw.
    """
    values, objects = {}, {}
    for name, lo, hi in prof.ranges:
        p = PERTURBATIONS[name]
        if p.per_object:
            objects[name] = {o: float(rng.uniform(lo, hi)) for o in COLOURED}
        elif p.integer:
            values[name] = int(rng.integers(int(lo), int(hi) + 1))
        else:
            values[name] = float(rng.uniform(lo, hi))
    return Draw(values, objects)


def describe() -> list[str]:
    """One line per perturbation: its name, unit, and the range of each named profile."""
    lines = []
    for name, p in PERTURBATIONS.items():
        spans = []
        for prof, ranges in PROFILES.items():
            if name in ranges:
                spans.append(f"{prof} {_fmt(ranges[name][0])}:{_fmt(ranges[name][1])}")
        lines.append(f"{name} ({p.unit}, {p.stage}): {p.doc}; {', '.join(spans) or 'off'}")
    return lines


def from_ranges(ranges: dict | None) -> Profile:
    """The profile over ``clean`` of ``ranges`` (perturbation -> ``[low, high]``, as a
    settings table holds them: domain randomisation's; or ``"low:high"``, as ``--set
    randomise.NAME=low:high`` gives it).

    Raises:
        UsageError: An unknown perturbation or a bad range, in one line.
    """
    parts = ["clean"]
    for name, span in (ranges or {}).items():
        if isinstance(span, str):  # from the command line: "low:high" or "[low, high]"
            parts.append(f"{name}={span.strip().strip('[]').replace(',', ':').replace(' ', '')}")
            continue
        lo, hi = (span, span) if isinstance(span, int | float) else span
        parts.append(f"{name}={_fmt(float(lo))}:{_fmt(float(hi))}")
    return profile(",".join(parts))
