"""The one episode loop: plays one episode of a policy and yields it step by step, so that
evaluation (:mod:`modsoccer.behaviours.evaluation`), playback (:mod:`modsoccer.outputs.playback`)
and rollouts (:mod:`modsoccer.outputs.rollout`) all drive the environment the same way. A
:data:`StatePolicy` (a learned module, a coordinator) decides once per macro-action from its
discrete state (:func:`macro_episode`); a
:data:`~modsoccer.control.scripted.ScriptedPolicy` decides every primitive from privileged
observations (:func:`scripted_episode`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import NamedTuple

import dm_env

from modsoccer.control.macro import MacroEnv, MacroStep
from modsoccer.control.scripted import ScriptedPolicy

StatePolicy = Callable[[int], int]
"""A learned decider's policy: discrete state -> the primitive to repeat (a macro-action)."""


class Decision(NamedTuple):
    """One macro-step of an episode.

    Attributes:
        state: The state the decision was taken in.
        action: The primitive chosen, repeated as one macro-action.
        step: What the macro-action did.
    """

    state: int
    action: int
    step: MacroStep


def macro_episode(
    macro: MacroEnv,
    policy: StatePolicy,
    before: Callable[[int, int], None] | None = None,
    state: int | None = None,
) -> Iterator[Decision]:
    """Play one episode of ``policy`` through macro-actions, yielding every macro-step.

    The episode starts with ``macro.reset()`` (then ``policy.begin_episode()``, for a policy
    with memory of the episode), then repeats ``policy(state)`` and ``macro.step(action)``
    until a step is the episode's last.

    Args:
        macro: The environment, seen through the policy's state space.
        policy: Chooses an action for a state.
        before: Called as ``before(state, action)`` before each macro-step runs (to note the
            decision its primitives carry out).
        state: The first state, when the caller has reset ``macro`` itself (to hand on the
            reset's frame before the first decision); ``None`` resets it here.

    Yields:
        Each macro-step with the decision that started it; the last one ends the episode.
    """
    if state is None:
        state = macro.reset()
    begin = getattr(policy, "begin_episode", None)
    if begin is not None:
        begin()
    while True:
        action = policy(state)
        if before is not None:
            before(state, action)
        step = macro.step(action)
        yield Decision(state, action, step)
        if step.last:
            return
        state = step.state


def scripted_episode(
    env: dm_env.Environment,
    policy: ScriptedPolicy,
    before: Callable[[dm_env.TimeStep, int], None] | None = None,
    first: dm_env.TimeStep | None = None,
) -> Iterator[dm_env.TimeStep]:
    """Play one episode of a scripted ``policy``, primitive by primitive.

    Args:
        env: A modsoccer environment.
        policy: Chooses a primitive from each observation.
        before: Called as ``before(timestep, action)`` before each primitive runs, with the
            timestep the action was chosen from.
        first: The reset's timestep, when the caller has reset ``env`` itself; ``None``
            resets it here.

    Yields:
        The reset's timestep, then each primitive's; the last one ends the episode.
    """
    timestep = env.reset() if first is None else first
    yield timestep
    while not timestep.last():
        action = policy(timestep.observation)
        if before is not None:
            before(timestep, action)
        timestep = env.step(action)
        yield timestep
