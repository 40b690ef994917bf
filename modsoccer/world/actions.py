"""The robot's seven motor primitives (paper, section 5.2).

A primitive is a wheel speed and a steering command held for one control step. Names describe
how the *heading* turns, whichever way the car rolls: ``backward_left`` reverses while the nose
swings left (yaw rises), which on a car means steering the wheels right. The rear wheels always
steer opposite the front ones (4-wheel steering), so the car turns about its centre.
"""

from __future__ import annotations

from typing import NamedTuple


class Primitive(NamedTuple):
    """One motor primitive.

    Attributes:
        name: Readable name, also its key in :data:`ACTIONS`.
        drive: +1 forward, -1 backward, 0 stop.
        turn: +1 heading turns left (yaw rises), -1 right, 0 straight.

    """

    name: str
    drive: int
    turn: int

    @property
    def steer(self) -> int:
        """Front-wheel steering sign: reversing turns the heading opposite the wheels."""
        return self.turn * (self.drive if self.drive else 1)


PRIMITIVES: tuple[Primitive, ...] = (
    Primitive("forward", +1, 0),
    Primitive("forward_left", +1, +1),
    Primitive("forward_right", +1, -1),
    Primitive("backward", -1, 0),
    Primitive("backward_left", -1, +1),
    Primitive("backward_right", -1, -1),
    Primitive("stop", 0, 0),
)

ACTIONS: tuple[str, ...] = tuple(p.name for p in PRIMITIVES)
"""Names of the primitives; an action is an index into this tuple."""
