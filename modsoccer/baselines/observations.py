"""What a deep RL baseline sees: the macro-environment's last frame as a network's input.

Three observations, one function each, all read from a :class:`~modsoccer.control.macro.MacroEnv`
after its reset or step, so that training (through the Gymnasium environment) and the
package's evaluation (a :data:`~modsoccer.control.episodes.StatePolicy`) see the same input:

- ``state``: the discrete state, one one-hot part per factor (ball, goal, lines where the
  shooting space has them, keeper): a network can generalise across the factors where a
  table, which sees 11,132 unrelated rows, cannot. It keeps the states' memory of the side an
  object left the image by.
- ``features``: the percept before binning, per object (ball, goal, keeper) a seen flag, the
  centroid, the area, the box and the edge heights (which tell the goal's facing), all scaled
  by the image's size; the lines' seen flag, area, box and lowest row a third. One frame, no
  memory: what a user would feed a network today.
- ``pixels``: the robot camera's image, ``(height, width, 3)`` uint8 (camera perception).

Each also flags the actions that left the state unchanged (:class:`Observer`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from gymnasium import spaces

from modsoccer.control.macro import MacroEnv
from modsoccer.coordination.methods import BASELINE_OBSERVATIONS as OBSERVATIONS
from modsoccer.errors import UsageError
from modsoccer.learning.greedy import UnchangedActions
from modsoccer.perception.percept import Blob, Percept
from modsoccer.states import CompositeSpace, StateSpace
from modsoccer.world.actions import ACTIONS

OBJECTS = ("ball", "goal", "keeper")
BLOB_FEATURES = 10  # seen, cx, cy, area, box x, y, w, h, left and right edge heights
LINE_FEATURES = 9  # seen, area, box x, y, w, h, lowest row of each third
N_FEATURES = len(OBJECTS) * BLOB_FEATURES + LINE_FEATURES


def check_observation(observation: str) -> str:
    """``observation`` if it is one of :data:`OBSERVATIONS`, else a one-line UsageError."""
    if observation not in OBSERVATIONS:
        raise UsageError(
            f"unknown observation {observation!r}: choose one of {', '.join(OBSERVATIONS)}"
        )
    return observation


def leaves(space: StateSpace) -> list[StateSpace]:
    """The factor spaces of ``space`` that are not composites themselves, in index order."""
    if isinstance(space, CompositeSpace):
        return [leaf for part in space.spaces for leaf in leaves(part)]
    return [space]


def leaf_parts(space: StateSpace, index: int) -> list[int]:
    """The index of each leaf of ``space`` (:func:`leaves`) in composite state ``index``."""
    if not isinstance(space, CompositeSpace):
        return [int(index)]
    return [
        p
        for part, i in zip(space.spaces, space.decode(index), strict=True)
        for p in leaf_parts(part, i)
    ]


def one_hot_state(space: StateSpace, index: int) -> np.ndarray:
    """State ``index`` as the concatenated one-hot vectors of its leaves, float32."""
    sizes = [leaf.n for leaf in leaves(space)]
    out = np.zeros(sum(sizes), np.float32)
    offsets = np.cumsum([0, *sizes[:-1]])
    out[offsets + np.asarray(leaf_parts(space, index))] = 1.0
    return out


def _blob(blob: Blob | None, width: int, height: int) -> list[float]:
    if blob is None:
        return [0.0] * BLOB_FEATURES
    x, y, w, h = blob.bbox
    return [
        1.0,
        blob.cx / width,
        blob.cy / height,
        blob.area / (width * height),
        x / width,
        y / height,
        w / width,
        h / height,
        blob.left_height / height,
        blob.right_height / height,
    ]


def percept_features(percept: Percept) -> np.ndarray:
    """The percept before binning as :data:`N_FEATURES` floats, each within [0, 1]
    (unseen objects all zeros, a third without a line pixel -0 for its row: 0).
    """
    w, h = percept.width, percept.height
    values = [v for name in OBJECTS for v in _blob(getattr(percept, name), w, h)]
    lines = percept.lines
    if lines is None:
        values += [0.0] * LINE_FEATURES
    else:
        x, y, bw, bh = lines.bbox
        lows = [(low + 1) / h for low in lines.low]  # -1 (none in that third) becomes 0
        values += [1.0, lines.area / (w * h), x / w, y / h, bw / w, bh / h, *lows]
    return np.asarray(values, np.float32)


def _reader(observation: str) -> Callable[[MacroEnv], np.ndarray]:
    """The function that reads ``observation`` from a macro-environment's last frame."""
    if check_observation(observation) == "state":
        return lambda macro: one_hot_state(macro.space, macro.state)
    if observation == "features":
        # Perception is a pure function of the frame: recomputing the last percept gives the
        # one the macro-action ended on.
        return lambda macro: percept_features(macro.perceive(macro.timestep))
    return lambda macro: np.asarray(macro.timestep.observation["camera"], np.uint8)


def observation_space(observation: str, space: StateSpace, image_shape: tuple[int, ...]):
    """The Gymnasium space of ``observation`` in the state space ``space`` (``image_shape``:
    the camera's ``(height, width, 3)``): a vector, or for ``pixels`` a dict of the image and
    the set-aside flags (SB3's ``MultiInputPolicy``).
    """
    n = len(ACTIONS)
    if check_observation(observation) == "pixels":
        return spaces.Dict(
            {
                "image": spaces.Box(0, 255, image_shape, np.uint8),
                "set_aside": spaces.Box(0.0, 1.0, (n,), np.float32),
            }
        )
    size = sum(leaf.n for leaf in leaves(space)) if observation == "state" else N_FEATURES
    return spaces.Box(0.0, 1.0, (size + n,), np.float32)


class Observer:
    """Reads a baseline's input off a macro-environment, decision by decision.

    Beside the observation proper, the input flags the actions that have left the discrete
    state unchanged since it was entered (:class:`~modsoccer.learning.greedy.UnchangedActions`,
    the memory the package's greedy policies act on): without it a deterministic network
    repeats, for ever, a macro-action that stalled against a wall, and in its evaluation
    episodes would end at the time limit where the package's learners try another action.

    Args:
        observation: One of :data:`OBSERVATIONS`.
    """

    def __init__(self, observation: str) -> None:
        self.observation = observation
        self._read = _reader(observation)
        self._unchanged = UnchangedActions(len(ACTIONS))
        self.reset()

    def reset(self) -> None:
        """Forget the episode (call at its start)."""
        self._state: int | None = None
        self._action: int | None = None
        self._unchanged.tried = []

    def acted(self, action: int) -> None:
        """Note the action taken on the last observation."""
        self._action = int(action)

    def __call__(self, macro: MacroEnv):
        """The input after ``macro``'s reset or last macro-action."""
        state = macro.state
        if self._state is not None and self._action is not None:
            self._unchanged.observe(self._state, self._action, state)
        self._state, self._action = state, None
        flags = np.zeros(len(ACTIONS), np.float32)
        flags[self._unchanged.tried] = 1.0
        if self.observation == "pixels":
            return {"image": self._read(macro), "set_aside": flags}
        return np.concatenate([self._read(macro), flags])
