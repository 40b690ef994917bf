"""Macro-actions (paper, section 5.2): one action is one primitive repeated until the
discrete state changes, the fix for the "state-action deviation" problem.

A single 0.1 s primitive rarely changes a coarse visual state, so one-step Q-learning would
see mostly self-transitions. Repeating the primitive until the state changes makes every
learning step a real transition. Two guards end an action early: a cap on primitives, and a
stall check (the percept has not changed for a number of primitives: the car is stopped, or
pushing against a wall).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import dm_env

from modsoccer.perception.percept import Percept
from modsoccer.perception.switch import Perceive


@dataclass(frozen=True)
class MacroSettings:
    """When a macro-action ends.

    Attributes:
        max_primitives: Cap on primitives an action (3 s of 0.1 s primitives).
        stall_primitives: End the action when the percept has not changed for this many
            primitives in a row (the robot knows only its camera, so "not moving" is "nothing
            in the image moves").
    """

    max_primitives: int = 30
    stall_primitives: int = 5


@dataclass(frozen=True)
class MacroStep:
    """What one macro-action did.

    Attributes:
        state: Discrete state after the action.
        reward: Sum of the primitives' rewards.
        k: Number of primitives taken.
        scored: A goal was scored during the action.
        collisions: Collisions that began during the action (the task's ``collision_began``,
            as its reward counts them).
        first_collision: Index (from 0) of the primitive where the first collision began, or
            ``None``.
        collision_bearings: Where the keeper was at each collision that began, as its bearing
            from the car's heading, radians (privileged poses, for analysis: a collision the
            car's camera could not see has ``|bearing|`` beyond half its field of view).
        contact_primitives: Primitives during which car and keeper touched (for analysis: a
            car pinned by the keeper touches it for seconds, a collision every second).
        last: The episode ended (goal, ball out, or time limit).
        discount: The environment's discount at the end (0 at a true terminal, 1 otherwise).
        percept: The last percept.
        timestep: The last environment timestep (its observation holds privileged poses).
    """

    state: int
    reward: float
    k: int
    scored: bool
    collisions: int
    first_collision: int | None
    last: bool
    discount: float
    percept: Percept
    timestep: dm_env.TimeStep
    collision_bearings: tuple[float, ...] = ()
    contact_primitives: int = 0


class MacroEnv:
    """An environment seen through a state space, stepped one macro-action at a time.

    Args:
        env: A modsoccer environment.
        perceive: Turns a timestep into a :class:`Percept` (see :func:`perception.open_env`).
        space: A state space with ``encode(percept)`` and ``reset()``.
        settings: When an action ends.
        on_primitive: Called as ``on_primitive(timestep, percept, state)`` with every timestep
            the environment returns (the reset's, then each primitive's), for consumers that
            show every primitive (recordings, videos). ``None``, the default, costs one test
            a primitive: this loop is the learners' hot path.
    """

    def __init__(
        self,
        env: dm_env.Environment,
        perceive: Perceive,
        space,
        settings: MacroSettings | None = None,
        on_primitive: Callable[[dm_env.TimeStep, Percept, int], None] | None = None,
    ) -> None:
        self.env = env
        self.perceive = perceive
        self.space = space
        self.settings = settings or MacroSettings()
        self.on_primitive = on_primitive
        self.timestep: dm_env.TimeStep | None = None
        self.state: int | None = None
        self.primitives = 0  # primitives this episode

    def reset(self) -> int:
        """Start an episode; returns its first state."""
        self.space.reset()
        self.timestep = self.env.reset()
        percept = self.perceive(self.timestep)
        self.state = self.space.encode(percept)
        self.primitives = 0
        if self.on_primitive is not None:
            self.on_primitive(self.timestep, percept, self.state)
        return self.state

    def step(self, action: int) -> MacroStep:
        """Repeat primitive ``action`` until the state changes, the cap, a stall or the end."""
        s = self.settings
        hook = self.on_primitive
        # Locals: this loop runs once a primitive, the learners' hot path.
        env, task, perceive, encode = self.env, self.env.task, self.perceive, self.space.encode
        cap, stall = s.max_primitives, s.stall_primitives
        start = self.state
        reward = 0.0
        scored = False
        collisions = contact = k = unchanged = 0
        first_collision = previous = None
        bearings: list[float] = []
        while True:
            ts = env.step(action)
            k += 1
            reward += float(ts.reward)
            obs = ts.observation
            scored |= bool(obs["scored"])
            contact += bool(obs["collided"])
            if task.collision_began:
                collisions += 1
                if first_collision is None:
                    first_collision = k - 1
                bearings.append(_keeper_bearing(obs))
            percept = perceive(ts)
            state = encode(percept)
            if hook is not None:
                hook(ts, percept, state)
            unchanged = unchanged + 1 if percept == previous else 0
            previous = percept
            if ts.last() or state != start or k >= cap or unchanged >= stall:
                break
        self.timestep, self.state = ts, state
        self.primitives += k
        return MacroStep(
            state=state,
            reward=reward,
            k=k,
            scored=scored,
            collisions=collisions,
            first_collision=first_collision,
            last=ts.last(),
            discount=float(ts.discount),
            percept=percept,
            timestep=ts,
            collision_bearings=tuple(bearings),
            contact_primitives=contact,
        )


def _keeper_bearing(observation) -> float:
    """The keeper's bearing from the car's heading, radians in [-pi, pi)."""
    x, y, yaw = (float(v) for v in observation["car_pose"])
    kx, ky = (float(v) for v in observation["keeper_pose"][:2])
    return (math.atan2(ky - y, kx - x) - yaw + math.pi) % (2 * math.pi) - math.pi
