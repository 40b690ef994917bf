"""Play episodes of a decider in a task and yield every control step: the one driver that
recordings (``modsoccer record``), videos (``modsoccer video``) and analyses consume.

Two kinds of source act:

- a :class:`~modsoccer.outputs.deciders.Decider` (a learned module, a coordinator) decides once
  per macro-action from its discrete state. Its episodes run through
  :class:`modsoccer.control.macro.MacroEnv`, whose rules (repeat until the state changes, the
  cap, the stall check) are the learners' own; its ``on_primitive`` hook shows each primitive
  on the way.
- a :class:`~modsoccer.outputs.deciders.Scripted` policy
  (:data:`modsoccer.control.scripted.POLICIES`) decides every primitive from privileged
  observations; its percepts are encoded into the task's state space for the log.

Both play through the one episode loop, :mod:`modsoccer.control.episodes`.

Either way the robot camera is rendered (the image is logged) while the decider sees what it
was trained with (``camera`` or ``projected`` percepts), and an optional overview camera
(:mod:`modsoccer.outputs.overview`) is rendered at every step.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field

import numpy as np

from modsoccer.control.episodes import macro_episode, scripted_episode
from modsoccer.control.macro import MacroEnv
from modsoccer.outputs.deciders import Decider, Scripted
from modsoccer.outputs.overview import Overview, OverviewSettings
from modsoccer.perception.percept import Percept
from modsoccer.perception.switch import open_env
from modsoccer.states import AvoidingSpace, CompositeSpace, ShootingSpace, StateSpace
from modsoccer.tasks.camera import camera, render


@dataclass(frozen=True)
class Step:
    """One control step as a consumer sees it: the reset (``t == 0``) or a primitive.

    Attributes:
        episode: Episode index, from 0.
        t: Primitives so far this episode (0: the frame after the reset).
        time: Physics time, seconds since the episode began.
        observation: The timestep's observation (privileged poses and events included).
        camera: The robot-camera frame, (H, W, 3) uint8.
        overview: The overview frame, or ``None`` when not rendered.
        percept: What the decider perceived (its own perception).
        state: The state this frame encodes into, in the decider's space.
        text: ``describe()`` of ``state``.
        parts: The state per behaviour module (``{"shoot": i, "avoid": j}``), for spaces made
            of the modules' spaces.
        action: The primitive that led here; ``None`` at the reset.
        decision: Index of the decision (macro-action, or primitive for a scripted policy)
            this primitive belongs to, from 0; -1 at the reset.
        decided: This primitive began its decision.
        decided_in: The state the decision was taken in; ``None`` at the reset.
        values: Action-value rows of ``decided_in`` (empty for a scripted policy).
        reward: This primitive's reward.
        ret: The episode's return so far.
        scored: A goal this primitive.
        collision: A collision began this primitive (as the reward counts it).
        contact: The car touches the keeper.
        last: The episode ends here.
        discount: The environment's discount (0 at a true terminal).
    """

    episode: int
    t: int
    time: float
    observation: Mapping[str, np.ndarray]
    camera: np.ndarray
    overview: np.ndarray | None
    percept: Percept
    state: int
    text: str
    parts: dict[str, int]
    action: int | None
    decision: int
    decided: bool
    decided_in: int | None
    values: dict[str, np.ndarray] = field(default_factory=dict)
    reward: float = 0.0
    ret: float = 0.0
    scored: bool = False
    collision: bool = False
    contact: bool = False
    last: bool = False
    discount: float = 1.0


MODULE_SPACES: dict[type, str] = {ShootingSpace: "shoot", AvoidingSpace: "avoid"}


def module_parts(space: StateSpace, state: int) -> dict[str, int]:
    """``state`` per behaviour module, for a module's space or a product of them."""
    name = MODULE_SPACES.get(type(space))
    if name is not None:
        return {name: int(state)}
    if isinstance(space, CompositeSpace):
        out: dict[str, int] = {}
        for sub, part in zip(space.spaces, space.decode(state), strict=True):
            out |= module_parts(sub, part)
        return out
    return {}


def env_seed(source: Decider | Scripted, seed: int) -> int:
    """The environment's seed: a scripted policy's as ``modsoccer rollout`` draws it (one
    SeedSequence spawned for environment and policy), a decider's ``seed`` itself, as
    ``modsoccer evaluate`` uses it: the same seeds show the same episodes.
    """
    if isinstance(source, Scripted):
        return int(np.random.SeedSequence(seed).spawn(2)[0].generate_state(1)[0])
    return int(seed)


def play(
    source: Decider | Scripted,
    task: str,
    seed: int,
    episodes: int,
    overview: OverviewSettings | None = None,
    seconds: float | None = None,
) -> Iterator[Step]:
    """Play ``episodes`` episodes of ``source`` in ``task`` and yield every step.

    Args:
        source: Who acts.
        task: ``shoot``, ``avoid`` or ``shoot_avoid``.
        seed: Seeds the environment (see :func:`env_seed`).
        episodes: Episodes to play, one after the other in one environment.
        overview: Render the overview camera at every step with these settings; ``None``
            renders none.
        seconds: Episode time limit; ``None`` for the source's own, else the task's.
    """
    limit = seconds or source.seconds
    env, perceive = open_env(
        task,
        env_seed(source, seed),
        source.perception,
        keeper=source.keeper,
        **({"time_limit": limit} if limit else {}),
    )
    cams: dict[str, Callable[[], np.ndarray]] = {}
    views: list[Overview] = []

    def frames(observation) -> tuple[np.ndarray, np.ndarray | None]:
        if not cams:  # cameras need the compiled physics of the first reset
            if "camera" not in observation:  # projected perception renders nothing itself
                s = env.task.settings
                robot = camera(env.physics, env.task.car.camera, s.camera_height, s.camera_width)
                cams["camera"] = lambda: render(robot)
            if overview is not None:
                views.append(Overview(env.physics, overview))
                cams["overview"] = views[0]
        image = observation["camera"] if "camera" in observation else cams["camera"]()
        return image, cams["overview"]() if "overview" in cams else None

    recorder = _StepBuilder(source.space, frames, env)
    try:
        if isinstance(source, Scripted):
            yield from _scripted(source, env, perceive, recorder, episodes)
        else:
            macro = MacroEnv(env, perceive, source.space, source.macro, recorder.primitive)
            yield from _decided(source, macro, recorder, episodes)
    finally:
        for view in views:
            view.close()
        env.close()


class _StepBuilder:
    """Turns each timestep into a :class:`Step`, with the decision it belongs to."""

    def __init__(self, space: StateSpace, frames, env) -> None:
        self.space = space
        self.frames = frames
        self.env = env
        self.pending: list[Step] = []
        self.episode = -1
        self.decision = -1
        self.decided_in: int | None = None
        self.action: int | None = None
        self.values: dict[str, np.ndarray] = {}
        self.new_decision = False
        self.state: int | None = None  # the last timestep's

    def begin(self) -> None:
        """A new episode: its reset's timestep comes next."""
        self.episode += 1
        self.t, self.ret = 0, 0.0
        self.decision, self.decided_in, self.action, self.values = -1, None, None, {}
        self.new_decision = False

    def decide(self, state: int, action: int, values: dict[str, np.ndarray]) -> None:
        """The next primitives carry out ``action``, chosen in ``state``."""
        self.decision += 1
        self.decided_in, self.action, self.values = state, action, values
        self.new_decision = True

    def primitive(self, timestep, percept: Percept, state: int) -> None:
        """``MacroEnv``'s hook: one timestep (the reset's or a primitive's)."""
        obs = timestep.observation
        first = timestep.first()
        decided, self.new_decision = (
            (False, self.new_decision) if first else (self.new_decision, False)
        )
        self.state = int(state)
        self.t += 0 if first else 1
        reward = 0.0 if first else float(timestep.reward)
        self.ret += reward
        image, overview = self.frames(obs)
        self.pending.append(
            Step(
                episode=self.episode,
                t=self.t,
                time=float(self.env.physics.data.time),
                observation=obs,
                camera=image,
                overview=overview,
                percept=percept,
                state=int(state),
                text=self.space.describe(state),
                parts=module_parts(self.space, state),
                action=None if first else self.action,
                decision=self.decision,
                decided=decided,
                decided_in=None if first else self.decided_in,
                values=self.values,
                reward=reward,
                ret=self.ret,
                scored=bool(obs["scored"]),
                collision=not first and bool(self.env.task.collision_began),
                contact=bool(obs["collided"]),
                last=timestep.last(),
                discount=1.0 if first else float(timestep.discount),
            )
        )

    def flush(self) -> Iterator[Step]:
        """The steps recorded since the last flush."""
        pending, self.pending = self.pending, []
        yield from pending


def _decided(
    decider: Decider, macro: MacroEnv, recorder: _StepBuilder, episodes: int
) -> Iterator[Step]:
    def decide(state: int, action: int) -> None:
        recorder.decide(state, action, decider.values(state))

    for _ in range(episodes):
        recorder.begin()
        decider.reset()
        state = macro.reset()
        yield from recorder.flush()  # the reset's frame, before the first decision
        for _ in macro_episode(macro, decider.act, decide, state):
            yield from recorder.flush()  # the macro-action's primitives, rendered as they ran


def _scripted(
    source: Scripted, env, perceive, recorder: _StepBuilder, episodes: int
) -> Iterator[Step]:
    space = source.space

    def decide(timestep, action: int) -> None:
        recorder.decide(recorder.state, action, {})

    for _ in range(episodes):
        recorder.begin()
        space.reset()
        for timestep in scripted_episode(env, source.policy, decide):
            recorder.primitive(timestep, *_seen(space, perceive, timestep))
            yield from recorder.flush()


def _seen(space: StateSpace, perceive, timestep) -> tuple[Percept, int]:
    percept = perceive(timestep)
    return percept, space.encode(percept)
