"""The modsoccer tasks as Gymnasium environments (the optional extra ``modsoccer[gym]``).

Importing this module registers six environments, one step a primitive or one step a
macro-action, for each task:

- ``modsoccer/Shoot-v0``, ``modsoccer/Avoid-v0``, ``modsoccer/ShootAvoid-v0``: one step is
  one primitive (0.1 s), :class:`SoccerEnv`;
- ``modsoccer/ShootMacro-v0``, ``modsoccer/AvoidMacro-v0``, ``modsoccer/ShootAvoidMacro-v0``:
  one step is one macro-action, a semi-MDP, :class:`SoccerMacroEnv`.

::

    import gymnasium
    import modsoccer.gym  # registers the ids; or make "modsoccer.gym:modsoccer/Shoot-v0"

    env = gymnasium.make("modsoccer/Shoot-v0", render_mode="rgb_array")
    obs, info = env.reset(seed=0)  # the first episode of modsoccer.load("shoot", seed=0)

The environments are thin adapters: the task, its perception and the macro-action's rule are
:func:`~modsoccer.perception.switch.open_env` and
:class:`~modsoccer.control.macro.MacroEnv`, as every learner
of the package uses them.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

try:
    import gymnasium
    from gymnasium import spaces
except ModuleNotFoundError as error:
    if error.name != "gymnasium":  # Gymnasium is there but broken: say what is
        raise
    raise ModuleNotFoundError(
        "modsoccer.gym needs Gymnasium, the optional extra: pip install 'modsoccer[gym]'",
        name="gymnasium",
    ) from None

from modsoccer import states
from modsoccer.control.macro import MacroEnv, MacroSettings
from modsoccer.errors import UsageError
from modsoccer.perception.switch import check_perception, open_env
from modsoccer.tasks import TASKS, settings_from_options
from modsoccer.tasks.camera import camera, render
from modsoccer.world.actions import ACTIONS

__all__ = ["ENV_IDS", "SoccerEnv", "SoccerMacroEnv", "register_envs"]

# Gymnasium's name of each task, as in its ids.
_TASK_NAMES = {"shoot": "Shoot", "avoid": "Avoid", "shoot_avoid": "ShootAvoid"}
OBSERVATIONS = ("image", "state")
# The discrete state spaces by name: the two modules' and the coordinated task's composite.
STATE_SPACES = {
    "shoot": states.ShootingSpace,
    "avoid": states.AvoidingSpace,
    "shoot_avoid": states.shoot_avoid_space,
}
SEED_LIMIT = 2**32  # dm_control seeds a numpy RandomState: 0 <= seed < 2**32


def _ends(timestep) -> tuple[bool, bool]:
    """``(terminated, truncated)`` of a dm_env timestep.

    dm_env ends every episode with a LAST step; its discount says why. 0: a true terminal
    (a goal, the ball out), whose value is 0. 1: the time limit cut the episode short, the
    state still has a value: a truncation.
    """
    if not timestep.last():
        return False, False
    terminal = float(timestep.discount) == 0.0
    return terminal, not terminal


class SoccerEnv(gymnasium.Env):
    r"""A modsoccer task, one primitive a step.

    ## Description
    A 4-wheel-steered car on a 3.6 x 2.4 m field sees the world only through its tilted camera
    (Uchibe, Asada and Hosoda 1996). In ``shoot`` it must take a ball into the target goal; in
    ``avoid`` a keeper robot chases it and it must keep clear; ``shoot_avoid`` has both. This
    is :func:`modsoccer.load`'s environment, seen through Gymnasium's API.

    ## Action Space
    `Discrete(7)`: an index into `modsoccer.ACTIONS`, one motor primitive held for
    `control_timestep` (0.1 s). Left and right name how the heading turns.

    | Num | Action           | Wheels                        |
    |-----|------------------|-------------------------------|
    | 0   | `forward`        | drive forward, straight       |
    | 1   | `forward_left`   | drive forward, heading left   |
    | 2   | `forward_right`  | drive forward, heading right  |
    | 3   | `backward`       | reverse, straight             |
    | 4   | `backward_left`  | reverse, heading turns left   |
    | 5   | `backward_right` | reverse, heading turns right  |
    | 6   | `stop`           | no drive, no steering         |

    ## Observation Space
    With `observation="image"` (the default), the robot camera's image:
    `Box(0, 255, (camera_height, camera_width, 3), uint8)`, `(112, 128, 3)` by default,
    rendered unlit (every material shows its flat colour).

    With `observation="state"`, the discrete state of a module: `Discrete(n)`, the state of
    the `state_space` computed from what the camera sees (`perception="camera"`: render, then
    HSV extraction) or from the poses through the camera model (`"projected"`: no rendering,
    about 10x faster). The state remembers the side an object left the image by, so it
    depends on the episode so far.

    | `state_space`   | n    | states                                                     |
    |-----------------|------|------------------------------------------------------------|
    | `"shoot"`       | 1012 | ball (position x size + 2 lost) x goal (x orientation when |
    |                 |      | large) x lines (none / far / near-left / near-right)       |
    | `"avoid"`       | 11   | keeper position x size + lost-left + lost-right            |
    | `"shoot_avoid"` | 11132| shooting x avoiding (the composite state)                  |

    `info` holds what the robot does not see, for analysis and logging, never for a learner:

    | key           | shape | meaning                                                        |
    |---------------|-------|----------------------------------------------------------------|
    | `car_pose`    | (3,)  | car x, y (m) and yaw (rad), field frame                        |
    | `ball_pos`    | (2,)  | ball x, y (m); only in tasks with a ball                       |
    | `keeper_pose` | (3,)  | keeper x, y (m) and yaw (rad); only in tasks with a keeper     |
    | `scored`      | bool  | the ball entered the target goal this step                     |
    | `collided`    | bool  | the car touched the keeper this step                           |
    | `collisions`  | int   | collisions that began this step (0 or 1), each costs a reward  |

    ## Rewards
    `goal_reward` (1) when the ball enters the target goal, plus `collision_reward` (-0.3)
    when a collision begins: car-keeper contact at least `collision_gap` (1 s) after the
    previous collision, so held contact costs again every second. 0 otherwise.

    ## Starting State
    Drawn from the episode's seed (`modsoccer.tasks.StartSettings`): with a ball, the ball
    0.6-2.6 m in front of the target goal and the car 0.4-1.0 m behind it, roughly facing it;
    without one, the car in its own half facing the other. The keeper starts in front of the
    target goal, facing the field, clear of car and ball.

    `reset(seed=s)` (0 <= s < 2**32) starts exactly the first episode of
    `modsoccer.load(task, seed=s)`, bit for bit on one machine, and each `reset()` after it
    the next episode of that environment. A first `reset()` without a seed draws one from
    `self.np_random`.

    ## Episode End
    ### Termination
    A goal, or the ball's centre leaving the field other than into the target goal (tasks
    with a ball): dm_env's last step with discount 0.

    ### Truncation
    At `time_limit` (60 s, 600 steps by default): dm_env's last step with discount 1. The
    environment applies its own limit, so it is registered without a `TimeLimit` wrapper.

    ## Arguments
    ```python
    env = gymnasium.make("modsoccer/ShootAvoid-v0", observation="state", perception="projected")
    ```

    | Parameter        | Type      | Default    | Description                                  |
    |------------------|-----------|------------|----------------------------------------------|
    | `task`           | **str**   | by the id  | `"shoot"`, `"avoid"` or `"shoot_avoid"`      |
    | `render_mode`    | **str**   | `None`     | `"rgb_array"`: `render()` gives the overview |
    | `observation`    | **str**   | `"image"`  | `"image"` or `"state"`                       |
    | `perception`     | **str**   | `"camera"` | states from `"camera"` or `"projected"` (*)  |
    | `state_space`    | **str**   | the task's | `"shoot"`, `"avoid"` or `"shoot_avoid"`      |
    | `state_settings` | **StateSettings** | defaults | bin edges of the states              |
    | `render_width`   | **int**   | `320`      | overview width, pixels (at most 1280)        |
    | `render_height`  | **int**   | `280`      | overview height, pixels (at most 960)        |
    | `**options`      |           |            | `modsoccer.tasks.TaskSettings` fields (**)   |

    (*) `"projected"` renders nothing, so it goes with `observation="state"` only.
    (**) e.g. `time_limit=30.0`, `start=StartSettings(...)`, or `settings=TaskSettings(...)`;
    `render_camera` is set by `perception`.

    ## Version History
    * v0: first version.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        task: str = "shoot",
        render_mode: str | None = None,
        observation: str = "image",
        perception: str = "camera",
        state_space: str | None = None,
        state_settings: states.StateSettings | None = None,
        render_width: int = 320,
        render_height: int = 280,
        **options: Any,
    ) -> None:
        if task not in TASKS:
            raise UsageError(f"unknown task {task!r}: choose one of {', '.join(TASKS)}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise UsageError(f"unknown render_mode {render_mode!r}: choose rgb_array or None")
        if observation not in OBSERVATIONS:
            raise UsageError(f"unknown observation {observation!r}: choose image or state")
        check_perception(perception)
        if observation == "image" and perception != "camera":
            raise UsageError("observation='image' renders the camera: use perception='camera'")
        state_space = task if state_space is None else state_space
        if state_space not in STATE_SPACES:
            raise UsageError(
                f"unknown state_space {state_space!r}: choose one of {', '.join(STATE_SPACES)}"
            )
        if "render_camera" in options:
            raise UsageError("render_camera is set by perception: leave it out")
        settings = options.pop("settings", None) or settings_from_options(**options)
        # The camera renders only when it is looked at (the image, or camera perception).
        settings = dataclasses.replace(settings, render_camera=perception == "camera")
        self.task_name = task
        self.render_mode = render_mode
        self.observation = observation
        self._env, self._perceive = open_env(task, None, perception, settings=settings)
        self._render_size = _render_size(self._env.physics, render_height, render_width)
        self._space = STATE_SPACES[state_space](state_settings)
        self.action_space = spaces.Discrete(len(ACTIONS))
        if observation == "image":
            shape = (settings.camera_height, settings.camera_width, 3)
            self.observation_space = spaces.Box(0, 255, shape, np.uint8)
        else:
            self.observation_space = spaces.Discrete(self._space.n)
        self.metadata = {**self.metadata, "render_fps": 1.0 / settings.control_timestep}
        self._overview = None
        self._seeded = False
        self._running = False  # an episode is under way: step() may be called
        self._closed = False

    # ---------------------------------------------------------------- Gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Start an episode; see the class's Starting State for what ``seed`` means.

        Args:
            seed: 0 <= seed < 2**32: the first episode of ``modsoccer.load(task, seed=seed)``.
            options: None or an empty dict (no per-episode options).
        """
        self._check_open()
        if options:
            raise UsageError(f"unknown reset option(s) {', '.join(sorted(options))}: none exist")
        if seed is not None:
            _check_seed(seed)
        super().reset(seed=seed)
        if seed is not None:
            self._env.random_state.seed(int(seed))
        elif not self._seeded:
            self._env.random_state.seed(int(self.np_random.integers(SEED_LIMIT)))
        self._seeded = True
        obs, info = self._reset()
        self._running = True
        return obs, info

    def step(self, action) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Hold primitive ``action`` for one control step."""
        action = self._check_step(action)
        timestep = self._env.step(action)
        terminated, truncated = _ends(timestep)
        self._running = not timestep.last()
        obs = self._observe(
            timestep, None if self.observation == "image" else self._encode(timestep)
        )
        info = self._info(timestep.observation, collisions=int(self._env.task.collision_began))
        return obs, float(timestep.reward), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """The overview camera's frame, (render_height, render_width, 3) uint8, lit."""
        self._check_open()
        if self.render_mode is None:
            raise UsageError(
                "render_mode is None: make the environment with render_mode='rgb_array'"
            )
        if not self._seeded:
            raise UsageError("call reset() before render()")

        if self._overview is None:
            height, width = self._render_size
            self._overview = camera(self._env.physics, "overview", height, width, lit=True)
        return render(self._overview)

    def close(self) -> None:
        """Free the physics and its rendering contexts; closing twice is harmless."""
        if not self._closed:
            self._closed = True
            self._overview = None
            self._env.close()

    # ---------------------------------------------------------------- the pieces
    @property
    def dm_env(self):
        """The wrapped ``dm_env.Environment`` (privileged: its physics holds the world)."""
        return self._env

    @property
    def state_space(self) -> states.StateSpace:
        """The discrete state space (``describe(index)`` names a state)."""
        return self._space

    def _reset(self) -> tuple[Any, dict[str, Any]]:
        self._space.reset()
        timestep = self._env.reset()
        state = None if self.observation == "image" else self._encode(timestep)
        return self._observe(timestep, state), self._info(timestep.observation, collisions=0)

    def _encode(self, timestep) -> int:
        return int(self._space.encode(self._perceive(timestep)))

    def _observe(self, timestep, state: int | None):
        # dm_env hands out a fresh camera array every step: it can be returned as it is.
        return timestep.observation["camera"] if state is None else state

    def _info(self, observation, **extra) -> dict[str, Any]:
        """The privileged poses and events; objects the task lacks are left out (not NaN,
        which never compares equal to itself).
        """
        info: dict[str, Any] = {"car_pose": np.array(observation["car_pose"])}
        if self._env.task.has_ball:
            info["ball_pos"] = np.array(observation["ball_pos"])
        if self._env.task.has_keeper:
            info["keeper_pose"] = np.array(observation["keeper_pose"])
        info["scored"] = bool(observation["scored"])
        info["collided"] = bool(observation["collided"])
        info.update(extra)
        return info

    def _check_open(self) -> None:
        if self._closed:
            raise UsageError("the environment is closed")

    def _check_step(self, action) -> int:
        self._check_open()
        if not self._running:
            raise UsageError(
                "the episode has ended: call reset()" if self._seeded else "call reset() first"
            )
        if isinstance(action, bool | np.bool_) or not self.action_space.contains(action):
            raise UsageError(f"action must be an int in [0, {len(ACTIONS)}), got {action!r}")
        return int(action)


class SoccerMacroEnv(SoccerEnv):
    r"""A modsoccer task, one macro-action a step: a semi-Markov decision process.

    ## Description
    As `SoccerEnv`, except that one `step` is one *macro-action* (the paper's fix for the
    state-action deviation problem, `modsoccer.control.macro`): the chosen primitive repeats
    until the discrete state changes, the episode ends, a cap of `max_primitives` (30, 3 s) is
    reached, or nothing in the image has moved for `stall_primitives` (5) primitives. A step
    thus lasts a variable number `k` of primitives, given in `info["k"]`: this is a semi-MDP,
    and a learner that discounts by time should use `gamma ** info["k"]` (the package's learners
    discount per action by default, `discount_mode="per_action"`).

    ## Action Space
    `Discrete(7)`: the primitive to repeat, an index into `modsoccer.ACTIONS` (see
    `SoccerEnv`).

    ## Observation Space
    As `SoccerEnv`: the camera image after the macro-action's last primitive, or with
    `observation="state"` the discrete state it ended in, `Discrete(n)` of `state_space`.
    The state space also decides when a macro-action ends, whatever the observation.

    `info` holds the privileged poses after the last primitive, and over the macro-action:

    | key               | type        | meaning                                              |
    |-------------------|-------------|------------------------------------------------------|
    | `car_pose`, `ball_pos`, `keeper_pose` | arrays | as `SoccerEnv`, after the last primitive |
    | `k`               | int         | primitives the macro-action took (0 at reset)        |
    | `scored`          | bool        | a goal was scored during the macro-action            |
    | `collisions`      | int         | collisions that began during it (each costs reward)  |
    | `collided`        | bool        | `collisions > 0`                                     |
    | `first_collision` | int or None | primitive (from 0) where the first collision began   |

    ## Rewards
    The sum of the primitives' rewards (undiscounted): `goal_reward` for a goal,
    `collision_reward` for each collision that began.

    ## Starting State
    As `SoccerEnv`: `reset(seed=s)` starts the first episode of `modsoccer.load(task, seed=s)`,
    and the macro-actions are those of `modsoccer.control.macro.MacroEnv` on it.

    ## Episode End
    ### Termination
    A goal or the ball out during the macro-action (discount 0).

    ### Truncation
    The time limit reached during the macro-action (discount 1).

    ## Arguments
    Those of `SoccerEnv`, and:

    | Parameter        | Type              | Default    | Description                        |
    |------------------|-------------------|------------|------------------------------------|
    | `macro_settings` | **MacroSettings** | defaults   | the cap and the stall check        |

    `render()` gives the overview at the end of the macro-action; `render_fps` stays the
    primitive rate, so a video of macro steps runs faster than the world.

    ## Version History
    * v0: first version.
    """

    def __init__(self, *args: Any, macro_settings: MacroSettings | None = None, **options: Any):
        """As :class:`SoccerEnv`, with ``macro_settings`` (when a macro-action ends)."""
        super().__init__(*args, **options)
        if macro_settings is not None and not isinstance(macro_settings, MacroSettings):
            raise UsageError("macro_settings must be a modsoccer.control.macro.MacroSettings")
        self._macro = MacroEnv(self._env, self._perceive, self._space, macro_settings)

    @property
    def macro(self) -> MacroEnv:
        """The macro-environment stepped (its last ``timestep``, ``state`` and ``perceive``:
        what an observation other than the image or the state is read from).
        """
        return self._macro

    def step(self, action) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Repeat primitive ``action`` as one macro-action (see the class docstring)."""
        action = self._check_step(action)
        result = self._macro.step(action)
        timestep = result.timestep
        terminated, truncated = _ends(timestep)
        self._running = not result.last
        obs = self._observe(timestep, None if self.observation == "image" else result.state)
        info = self._info(
            timestep.observation,
            k=result.k,
            collisions=result.collisions,
            first_collision=result.first_collision,
        )
        info["scored"] = result.scored
        info["collided"] = result.collisions > 0
        return obs, float(result.reward), terminated, truncated, info

    def _reset(self) -> tuple[Any, dict[str, Any]]:
        state = self._macro.reset()
        timestep = self._macro.timestep
        obs = self._observe(timestep, None if self.observation == "image" else int(state))
        info = self._info(timestep.observation, k=0, collisions=0, first_collision=None)
        return obs, info


def _check_seed(seed) -> None:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise UsageError(f"seed must be an int, got {seed!r}")
    if not 0 <= seed < SEED_LIMIT:
        raise UsageError(f"seed must satisfy 0 <= seed < 2**32, got {seed}")


def _render_size(physics, height, width) -> tuple[int, int]:
    # The model's off-screen buffer (mjcf/common/visual.xml) bounds the frame.
    buffer = physics.model.vis.global_
    for name, value, limit in (
        ("render_height", height, int(buffer.offheight)),
        ("render_width", width, int(buffer.offwidth)),
    ):
        if isinstance(value, bool) or not isinstance(value, int) or not 0 < value <= limit:
            raise UsageError(f"{name} must be an int in [1, {limit}], got {value!r}")
    return height, width


ENV_IDS: dict[str, tuple[str, type[SoccerEnv]]] = {
    f"modsoccer/{name}{suffix}-v0": (task, cls)
    for suffix, cls in (("", SoccerEnv), ("Macro", SoccerMacroEnv))
    for task, name in _TASK_NAMES.items()
}
"""Each registered id: its task and its class."""


def register_envs() -> None:
    """Register :data:`ENV_IDS` with Gymnasium (done on import; a second call does nothing)."""
    for env_id, (task, cls) in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point=f"{__name__}:{cls.__name__}",
                kwargs={"task": task},
                nondeterministic=False,
            )


register_envs()
