"""Vision that adapts to the camera it has (issue 24's remedy (a)).

``fixed`` is :func:`modsoccer.perception.vision.extract` with its fixed thresholds, set for the
flat, exact colours of the clean world. ``adaptive`` sets its thresholds from each frame's own
statistics, as a robot team retunes its colour tables to the hall's light:

1. Gain: the carpet is most of every frame and one known colour. Its median brightness (the
   pixels of carpet hue and saturation) against its clean value gives the frame's gain, and the
   value channel is divided by it: exposure, and the carpet's own brightness, cancel.
2. Coloured objects, in two passes: the same hue windows a little wider with low saturation
   and value floors (faces turned from the light stay in), then floors at shares of that
   mask's own median saturation and value (:data:`RELATIVE`), which drop the rim a JPEG
   bleeds round a blob; the keeper's mask is then opened (3 x 3), which removes the one-pixel
   rims chroma subsampling paints yellow where the red ball meets the green carpet.
3. Lines: a thin white line blurred or compressed into the green takes on its saturation,
   so the saturation ceiling is raised (110 against 50); the value floor stays, on the
   gain-corrected frame.

It needs no calibration frame and no privileged information; its constants were chosen with
``modsoccer gap agreement`` (docs/decisions.md, "The reality gap (issue 24)").
"""

from __future__ import annotations

import cv2
import numpy as np

from modsoccer.errors import UsageError
from modsoccer.perception import vision
from modsoccer.perception.percept import Percept
from modsoccer.perception.vision import ColourRange, VisionSettings

VISIONS = ("fixed", "adaptive")

CARPET_VALUE = 166  # the carpet's value (V) in the clean world (vision.VisionSettings)
_CARPET = ColourRange((40, 85), (80, 255), (30, 255))  # the carpet, under any profile's shift

ADAPTIVE = VisionSettings(
    ball=ColourRange((168, 12), (90, 255), (60, 255)),
    # The goal keeps higher floors: with 90 and 60, harsh's sensor noise alone tinted enough
    # of the grey walls blue to cost the goal 14 points of agreement.
    goal=ColourRange((98, 130), (120, 255), (100, 255)),
    keeper=ColourRange((18, 42), (90, 255), (60, 255)),
    lines=ColourRange((0, 179), (0, 110), (205, 255)),
)
"""The adaptive extractor's thresholds, on the gain-corrected frame."""

_KERNEL = np.ones((3, 3), np.uint8)
OPENED = ("keeper",)  # the only object whose false rims became blobs (JPEG: red + green)
# Second pass floors, as shares of the first pass mask's median saturation and value: the rim
# a JPEG bleeds round a blob has the object's hue but not its saturation and brightness.
RELATIVE = (0.8, 0.5)


def carpet_gain(hsv: np.ndarray) -> float:
    """The frame's brightness against the clean world's, from the carpet's median value; 1
    when too little carpet is in view (under 5 % of the frame) to say.
    """
    (lo, hi), *_ = _CARPET.bounds()
    mask = cv2.inRange(hsv, lo, hi)
    if cv2.countNonZero(mask) < 0.05 * mask.size:
        return 1.0
    v = hsv[..., 2][mask > 0]
    return float(np.median(v)) / CARPET_VALUE


def adaptive_masks(image: np.ndarray, settings: VisionSettings = ADAPTIVE) -> dict:
    """uint8 (0/255) masks per object of :data:`vision.OBJECTS`, thresholds adapted to the
    frame (see the module's docstring).
    """
    vision.check_image(image)
    hsv = cv2.cvtColor(image, cv2.COLOR_RGB2HSV)
    gain = carpet_gain(hsv)
    if abs(gain - 1.0) > 0.02:
        hsv[..., 2] = np.clip(hsv[..., 2] / gain, 0, 255).astype(np.uint8)
    out = {}
    for name, rng in settings.ranges().items():
        mask = _in_range(hsv, rng)
        if name != "lines" and cv2.countNonZero(mask) >= settings.min_blob_area:
            s_med, v_med = np.median(hsv[mask > 0][:, 1:], axis=0)
            ks, kv = RELATIVE
            tight = ColourRange(
                rng.hue,
                (max(rng.sat[0], int(ks * s_med)), 255),
                (max(rng.val[0], int(kv * v_med)), 255),
            )
            mask = _in_range(hsv, tight)
        if name in OPENED:
            mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, _KERNEL)
        out[name] = mask
    return out


def _in_range(hsv: np.ndarray, rng: ColourRange) -> np.ndarray:
    (lo, hi), *rest = rng.bounds()
    mask = cv2.inRange(hsv, lo, hi)
    for lo2, hi2 in rest:
        mask |= cv2.inRange(hsv, lo2, hi2)
    return mask


def extract_adaptive(image: np.ndarray, settings: VisionSettings = ADAPTIVE) -> Percept:
    """What the robot sees in one frame, with thresholds adapted to it."""
    masks = adaptive_masks(image, settings)
    return vision.percept_from_masks(masks, image.shape[1], image.shape[0], settings)


def extractor(mode: str = "fixed"):
    """The function ``image -> Percept`` of the vision ``mode``.

    Raises:
        UsageError: An unknown mode, in one line.
    """
    if mode not in VISIONS:
        raise UsageError(f"unknown vision {mode!r}: choose {' or '.join(VISIONS)}")
    return vision.extract if mode == "fixed" else extract_adaptive


def perceiver(mode: str = "fixed"):
    """A function ``timestep -> Percept`` for the vision ``mode``."""
    extract = extractor(mode)
    return lambda timestep: extract(timestep.observation["camera"])
