"""Episode videos (``modsoccer video``): what the robot saw, with vision's masks on it, beside
a lit overview of the field, above the state, the action, the action values and the events.

Layout, 1280 x 720 (H.264, yuv420p, one frame a control step)::

    +--------------------------+----------------------------------------+
    | robot camera, 4x nearest | overview camera (lit, shadows, 4x MSAA)|
    | masks tinted, blobs boxed|                                        |
    |        512 x 448         |               768 x 448                |
    +--------------------------+----------------------------------------+
    | source, episode, time, primitive, return               GOAL  COLLISION |
    | state (in words), action, the decision it carries out             |
    | action values of the decision's state: one row a module / the coordinator |
    +-------------------------------------------------------------------+
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace

import numpy as np

import modsoccer
from modsoccer.errors import UsageError
from modsoccer.io.atomic import check_writable
from modsoccer.io.video import write_mp4
from modsoccer.outputs.deciders import add_source_arguments, source_from_args
from modsoccer.outputs.overview import OverviewSettings
from modsoccer.outputs.playback import Step, play
from modsoccer.perception import vision
from modsoccer.perception.percept import Percept
from modsoccer.tasks import TaskSettings

WHITE, GREY, YELLOW = (235, 235, 235), (150, 150, 150), (255, 220, 60)
GREEN, RED = (80, 220, 100), (255, 80, 70)


@dataclass(frozen=True)
class VideoSettings:
    """A video's layout and look.

    Attributes:
        panel_height: Height of the camera row, pixels (the robot camera is scaled to it).
        width: Frame width, pixels; the overview takes what the robot camera leaves.
        text_height: Height of the text panel below, pixels.
        lit: Render the overview with lights, shadows and multisampling.
        linger: Seconds an event (goal, collision) stays on screen: one 0.1 s frame is too
            short to read.
        preset: libx264's preset: ``veryfast`` encodes these frames about 3x faster than the
            default ``medium`` for about 8 % more bytes.
    """

    panel_height: int = 448
    width: int = 1280
    text_height: int = 272
    lit: bool = True
    linger: float = 1.0
    preset: str = "veryfast"

    def overview(self, robot_shape: tuple[int, int]) -> OverviewSettings:
        """The overview's settings, for a robot camera of ``(height, width)``."""
        robot_width = round(robot_shape[1] * self.panel_height / robot_shape[0])
        return OverviewSettings(
            height=self.panel_height, width=self.width - robot_width, lit=self.lit
        )


def vision_overlay(frame: np.ndarray, percept: Percept | None = None) -> tuple[np.ndarray, Percept]:
    """A robot-camera frame as vision sees it: its colour masks tinted, the blobs boxed; the
    overlay of ``modsoccer video`` and of ``modsoccer rollout --overlay``.

    Args:
        frame: (H, W, 3) uint8 RGB robot-camera frame.
        percept: The blobs to box (what the decider perceived); ``None``: vision's own,
            made from the same masks.

    Returns:
        The drawn frame (a new image) and the percept boxed on it.
    """
    masks = vision.masks(frame)  # once: vision's percept is made from the same masks
    if percept is None:
        percept = vision.percept_from_masks(masks, frame.shape[1], frame.shape[0])
    return vision.draw_overlay(frame, percept, masks), percept


def _text(image, text, origin, colour=WHITE, scale=0.55, thick=1) -> int:
    """Draw ``text`` at ``origin`` (its baseline's left end); returns its width, pixels."""
    import cv2

    cv2.putText(image, text, origin, cv2.FONT_HERSHEY_SIMPLEX, scale, colour, thick, cv2.LINE_AA)
    return cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, thick)[0][0]


class Composer:
    """Builds the video frame of each :class:`Step`.

    Args:
        settings: Layout.
        source: The name of who acts, for the caption.
        episodes: Episodes in the video.
        actions: Primitive names by index.
        describe: A state index of the decider's space in words.
        fps: Frames per second (events linger ``settings.linger`` seconds).
    """

    def __init__(
        self,
        settings: VideoSettings,
        source: str,
        episodes: int,
        actions: tuple[str, ...],
        describe: Callable[[int], str],
        fps: float,
    ) -> None:
        self.settings = settings
        self.source = source
        self.episodes = episodes
        self.actions = actions
        self.describe = describe
        self.linger = max(1, round(settings.linger * fps))
        self._since = {"GOAL": self.linger, "COLLISION": self.linger}

    def robot(self, step: Step) -> np.ndarray:
        """The robot camera with vision's masks tinted and the decider's blobs boxed."""
        import cv2

        frame, _ = vision_overlay(step.camera, step.percept)
        h = self.settings.panel_height
        w = round(frame.shape[1] * h / frame.shape[0])
        return cv2.resize(frame, (w, h), interpolation=cv2.INTER_NEAREST)

    def text(self, step: Step) -> np.ndarray:
        """The text panel: caption, events, state, action and the action values."""
        s = self.settings
        panel = np.full((s.text_height, s.width, 3), 24, np.uint8)
        x0, line = 14, 30
        caption = (
            f"{self.source}   episode {step.episode + 1}/{self.episodes}   "
            f"t {step.time:5.1f} s   primitive {step.t}   return {step.ret:+.2f}"
        )
        _text(panel, caption, (x0, line), WHITE, 0.6)
        for name, happened in (("GOAL", step.scored), ("COLLISION", step.collision)):
            self._since[name] = 0 if happened else self._since[name] + 1
        x = s.width - 14
        for name, colour in (("COLLISION", RED), ("GOAL", GREEN)):
            if self._since[name] < self.linger:
                x -= _measure(name, 0.8, 2) + 18
                _text(panel, name, (x, line + 2), colour, 0.8, 2)
        _text(panel, f"state   {step.text}", (x0, 2 * line + 4), YELLOW)
        if step.action is None:
            doing = "action  (episode start)"
        else:
            doing = (
                f"action  {self.actions[step.action]}   decision {step.decision + 1}"
                f"{' (new)' if step.decided else ''}, chosen in: {self.describe(step.decided_in)}"
            )
        _text(panel, doing, (x0, 3 * line + 8))
        self._values(panel, step, top=4 * line + 16)
        return panel

    def _values(self, panel: np.ndarray, step: Step, top: int) -> None:
        x0, name_w = 14, 150
        col = (self.settings.width - x0 - name_w) // len(self.actions)
        if not step.values:
            _text(panel, "action values: none (a scripted policy)", (x0, top), GREY)
            return
        _text(panel, "Q", (x0, top), GREY)
        for i, name in enumerate(self.actions):
            colour = YELLOW if i == step.action else GREY
            _text(panel, name, (x0 + name_w + i * col, top), colour, 0.5)
        for r, (name, row) in enumerate(step.values.items()):
            y = top + 28 * (r + 1)
            _text(panel, name, (x0, y))
            best = int(np.argmax(row))
            for i, value in enumerate(row):
                colour = YELLOW if i == step.action else GREEN if i == best else WHITE
                _text(panel, f"{value:+.3f}", (x0 + name_w + i * col, y), colour)

    def __call__(self, step: Step) -> np.ndarray:
        """The whole frame."""
        top = np.concatenate([self.robot(step), step.overview], axis=1)
        return np.concatenate([top, self.text(step)], axis=0)


def _measure(text: str, scale: float, thick: int) -> int:
    import cv2

    return cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, thick)[0][0]


def video(
    source,
    task: str,
    seed: int,
    episodes: int,
    out: str,
    settings: VideoSettings | None = None,
    seconds: float | None = None,
) -> dict:
    """Play ``episodes`` of ``source`` in ``task`` and write them to the MP4 ``out``.

    Returns:
        A summary: frames, size, wall seconds and milliseconds a frame, goals, collisions.
    """
    settings = settings or VideoSettings()
    if not str(out).endswith(".mp4"):
        raise UsageError(f"--out {out} must end in .mp4")
    check_writable(out)
    task_settings = TaskSettings()
    robot_shape = (task_settings.camera_height, task_settings.camera_width)
    overview = settings.overview(robot_shape)
    fps = 1.0 / task_settings.control_timestep
    compose = Composer(
        settings, source.name, episodes, tuple(modsoccer.ACTIONS), source.space.describe, fps
    )
    counts = {"goals": 0, "collisions": 0, "primitives": 0}

    def frames() -> Iterator[np.ndarray]:
        for step in play(source, task, seed, episodes, overview, seconds):
            counts["goals"] += step.scored
            counts["collisions"] += step.collision
            counts["primitives"] += step.t > 0
            yield compose(step)

    start = time.perf_counter()
    n = write_mp4(out, frames(), fps=fps, preset=settings.preset)
    wall = time.perf_counter() - start
    return {
        "task": task,
        "seed": seed,
        "source": source.name,
        "episodes": episodes,
        **counts,
        "frames": n,
        "size": f"{settings.width}x{settings.panel_height + settings.text_height}",
        "lit": settings.lit,
        "wall_seconds": round(wall, 2),
        "ms_per_frame": round(1e3 * wall / n, 1),
        "out": str(out),
    }


def add_parser(subparsers) -> None:
    """Register ``modsoccer video``."""
    p = subparsers.add_parser(
        "video",
        help="write episodes as an H.264 MP4: robot camera with masks, lit overview, state, Q",
        description=__doc__.splitlines()[0],
    )
    add_source_arguments(p)
    p.add_argument("--out", required=True, help="the MP4 file to write (FILE.mp4)")
    p.add_argument(
        "--flat-overview", action="store_true", help="overview without lights and shadows (faster)"
    )
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Entry point of ``modsoccer video``."""
    if not str(args.out).endswith(".mp4"):
        raise UsageError(f"--out {args.out} must end in .mp4")
    check_writable(args.out)
    source = source_from_args(args)
    settings = replace(VideoSettings(), lit=not args.flat_overview)
    summary = video(source, args.task, args.seed, args.episodes, args.out, settings, args.seconds)
    print(json.dumps(summary) if args.json else " ".join(f"{k}={v}" for k, v in summary.items()))
    return 0
