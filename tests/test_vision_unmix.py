"""The goal's edge re-drawn by colour unmixing (``modsoccer.perception.unmix``): a JPEG'd goal
with a slanted side, thresholded, loses the lower part of its far edge and so its orientation;
re-deciding the boundary band by goal share gives the clean silhouette's state back, and a
clean frame's mask is left as it is.
"""

from __future__ import annotations

import cv2
import numpy as np

from modsoccer import states
from modsoccer.perception import adaptive, unmix, vision
from modsoccer.perception.percept import Percept
from modsoccer.perception.vision import ColourRange

SHAPE = (112, 128)
BOX = ColourRange((98, 130), (100, 255), (100, 255))  # a goal box of adaptive's kind


def _scene() -> tuple[np.ndarray, np.ndarray]:
    """A goal against the walls above the carpet, its left side slanted (seen obliquely), its
    right side upright; pixels take the goal's colour where their centres lie inside.
    """
    yy, xx = np.mgrid[: SHAPE[0], : SHAPE[1]] + 0.5
    image = np.empty((*SHAPE, 3), np.uint8)
    image[:] = (33, 166, 53)
    image[:30] = (73, 73, 83)
    goal = (yy > 4) & (yy < 26) & (xx > 40.3 - 0.25 * (yy - 4)) & (xx < 90.0)
    image[goal] = (20, 60, 255)
    return image, goal


def _degraded(image: np.ndarray) -> np.ndarray:
    blurred = cv2.GaussianBlur(image, (0, 0), 0.5)
    _, data = cv2.imencode(
        ".jpg", cv2.cvtColor(blurred, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 70]
    )
    return cv2.imdecode(data, cv2.IMREAD_COLOR_RGB)


def _goal_state(mask: np.ndarray) -> str:
    percept = vision.percept_from_masks({"goal": mask}, SHAPE[1], SHAPE[0])
    space = states.GoalSpace()
    return space.describe(space.encode(percept))


def test_a_compressed_slanted_goal_gets_its_clean_orientation_back():
    image, goal = _scene()
    clean = _goal_state(goal)
    assert clean.endswith("/left-facing")
    frame = _degraded(image)
    raw = adaptive._in_range(cv2.cvtColor(frame, cv2.COLOR_RGB2HSV), BOX)
    refined = unmix.refine(frame, raw)
    # The threshold loses the lower part of the upright side, its height and the orientation.
    assert _goal_state(raw).endswith("/front")
    assert _goal_state(refined) == clean
    wrong = [int(np.count_nonzero((m > 0) != goal)) for m in (raw, refined)]
    assert wrong[1] * 4 < wrong[0]


def test_a_clean_frame_keeps_its_mask():
    image, goal = _scene()
    mask = goal.astype(np.uint8) * 255
    assert np.array_equal(unmix.refine(image, mask), mask)
    empty = np.zeros(SHAPE, np.uint8)
    assert unmix.refine(image, empty) is empty


def test_adaptive_vision_reads_the_clean_goal_as_the_fixed_thresholds_do():
    image, _ = _scene()
    seen = adaptive.extract_adaptive(image)
    assert isinstance(seen, Percept)
    assert seen.goal == vision.extract(image).goal
