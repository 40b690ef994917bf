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

``calibrated`` (:class:`Calibrated`) is what a robot team does with its colour tool at the
start of a match: the first :data:`CALIBRATION_FRAMES` frames of each episode come with a
human's labels of which pixel is which object (here MuJoCo's segmentation render of the robot
camera as mounted that episode, :func:`calibrated_perceiver`), and each coloured object's HSV
box (its hue window within :data:`HUE_SLACK` of adaptive's, its saturation and value floors) is
fitted to them by intersection over union (:func:`fit_range`), on the gain-corrected frames.
After those frames it reads the image alone, with the episode's fitted boxes; an object the
labelled frames did not show (fewer than :data:`MIN_LABELLED` pixels) keeps adaptive's two
passes, and the lines keep adaptive's thresholds.
"""

from __future__ import annotations

from collections import deque

import cv2
import numpy as np

from modsoccer.errors import UsageError
from modsoccer.perception import goal_pose, unmix, vision
from modsoccer.perception.percept import Percept
from modsoccer.perception.vision import ColourRange, VisionSettings
from modsoccer.tasks.camera import camera, render, segmentation_masks

VISIONS = ("fixed", "adaptive", "calibrated")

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
# Objects whose mask's edge is re-drawn by colour unmixing (:func:`unmix.refine`): the goal,
# whose orientation its outermost columns' heights tell.
UNMIXED = ("goal",)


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


def corrected_hsv(image: np.ndarray) -> np.ndarray:
    """The frame in HSV, its value divided by the carpet's gain (:func:`carpet_gain`)."""
    vision.check_image(image)
    hsv = cv2.cvtColor(image, cv2.COLOR_RGB2HSV)
    gain = carpet_gain(hsv)
    if abs(gain - 1.0) > 0.02:
        hsv[..., 2] = np.clip(hsv[..., 2] / gain, 0, 255).astype(np.uint8)
    return hsv


def adaptive_masks(
    image: np.ndarray,
    settings: VisionSettings = ADAPTIVE,
    hsv: np.ndarray | None = None,
    fitted: dict[str, ColourRange | None] | None = None,
    shares: dict | None = None,
) -> dict:
    """uint8 (0/255) masks per object of :data:`vision.OBJECTS`, thresholds adapted to the
    frame (see the module's docstring).

    Args:
        image: The RGB frame.
        settings: The thresholds of the first pass.
        hsv: The frame's :func:`corrected_hsv`, if known.
        fitted: Per object, a box that replaces both passes (:class:`Calibrated`'s).
        shares: Filled, if given, with the share map of each unmixed object
            (:func:`unmix.refine_with_shares`), which :mod:`goal_pose` fits to.
    """
    hsv = corrected_hsv(image) if hsv is None else hsv
    out = {}
    for name, rng in settings.ranges().items():
        box = (fitted or {}).get(name)
        mask = _in_range(hsv, rng if box is None else box)
        if box is None and name != "lines" and cv2.countNonZero(mask) >= settings.min_blob_area:
            s_med, v_med = np.median(hsv[mask > 0][:, 1:], axis=0)
            ks, kv = RELATIVE
            tight = ColourRange(
                rng.hue,
                (max(rng.sat[0], int(ks * s_med)), 255),
                (max(rng.val[0], int(kv * v_med)), 255),
            )
            mask = _in_range(hsv, tight)
        if name in OPENED:  # a fitted box's mask too: the rims chroma paints yellow stay
            mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, _KERNEL)
        if name in UNMIXED:
            mask, share = unmix.refine_with_shares(image, mask)
            if shares is not None:
                shares[name] = share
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


# ------------------------------------------------------------------------------- calibrated
CALIBRATION_FRAMES = 5  # measured against 1, 3 and 10 (docs/decisions.md)
HUE_SLACK = 4  # hue bounds fitted within this of adaptive's (8 and 16 fitted the labels' noise)
FLOOR_SHARE = 0.5  # floors never below this share of adaptive's loose ones (0: the keeper's
# saturation floor fell to 0 when no whitish pixel of its hue was labelled, and a line's
# blurred edge became a keeper)
MIN_LABELLED = 20  # labelled pixels an object needs over the calibration frames to be fitted
CALIBRATED = ("ball", "goal", "keeper")
_Q = 4  # saturation and value floors are fitted in steps of this


def fit_range(
    hsvs: list[np.ndarray],
    labels: list[np.ndarray],
    base: ColourRange,
    hue_slack: int = HUE_SLACK,
    floor_share: float = FLOOR_SHARE,
) -> ColourRange | None:
    """The HSV box that best separates labelled pixels from the rest, by intersection over
    union pooled over the frames: hue bounds within ``hue_slack`` of ``base``'s (steps of 2),
    saturation and value floors (ceilings 255) no lower than ``floor_share`` of ``base``'s.

    Args:
        hsvs: (H, W, 3) uint8 HSV frames (:func:`corrected_hsv`).
        labels: (H, W) bool masks of the object in those frames.
        base: The box to start from (adaptive's).
        hue_slack: How far each hue bound may move.
        floor_share: The lowest floors, as shares of ``base``'s.

    Returns:
        The fitted box, or ``None`` where fewer than :data:`MIN_LABELLED` pixels are labelled.
    """
    (h0, h1), bins = base.hue, 256 // _Q
    width = (h1 - h0) % 180
    # Hues turned so that the window is contiguous round 90 (the ball's red wraps round 0).
    shift = round(90 - (h0 + width / 2))
    lo0, hi0 = round(90 - width / 2), round(90 + width / 2)
    first, span = lo0 - hue_slack, hi0 - lo0 + 2 * hue_slack + 1  # the hues a window can take
    cells = span * bins * bins
    pos, neg, total = np.zeros(cells), np.zeros(cells), 0
    for hsv, label in zip(hsvs, labels, strict=True):
        h = (hsv[..., 0].astype(np.int64) + shift) % 180 - first
        near = (h >= 0) & (h < span)
        index = (h * bins + hsv[..., 1] // _Q) * bins + hsv[..., 2] // _Q
        pos += np.bincount(index[near & label], minlength=cells)
        neg += np.bincount(index[near & ~label], minlength=cells)
        total += int(np.count_nonzero(label))
    if total < MIN_LABELLED:
        return None
    # Cumulative over hue, then floors: the pixels of each window above each pair of floors.
    cum = [
        np.concatenate([np.zeros((1, bins, bins)), a.reshape(span, bins, bins).cumsum(0)])
        for a in (pos, neg)
    ]
    s_min, v_min = int(floor_share * base.sat[0]) // _Q, int(floor_share * base.val[0]) // _Q
    best, box = -1.0, None
    for lo in range(lo0 - hue_slack, lo0 + hue_slack + 1, 2):
        for hi in range(hi0 - hue_slack, hi0 + hue_slack + 1, 2):
            tp, fp = (
                (c[hi - first + 1] - c[lo - first])[::-1, ::-1].cumsum(0).cumsum(1)[::-1, ::-1]
                for c in cum
            )
            iou = tp / (total + fp)
            iou[:s_min], iou[:, :v_min] = -1.0, -1.0
            i = int(np.argmax(iou))
            if iou.flat[i] > best:
                fs, fv = np.unravel_index(i, iou.shape)
                best, box = iou.flat[i], (lo, hi, int(fs) * _Q, int(fv) * _Q)
    lo, hi, fs, fv = box
    return ColourRange(((lo - shift) % 180, (hi - shift) % 180), (fs, 255), (fv, 255))


class Calibrated:
    """Vision calibrated per episode from labelled frames (see the module's docstring).

    Call :meth:`reset` as each episode starts, :meth:`calibrate` with each of its first
    :attr:`frames` frames and their labels, and the instance on every frame (the labelled
    ones included: until the boxes are fitted, it reads as adaptive vision does).

    Args:
        frames: Labelled frames an episode.
        settings: Adaptive's thresholds: the boxes' start and the fallback.

    Attributes:
        ranges: The episode's fitted box per object (``None``: not fitted, adaptive's passes).
    """

    def __init__(self, frames: int = CALIBRATION_FRAMES, settings: VisionSettings = ADAPTIVE):
        self.frames = frames
        self.settings = settings
        self.reset()

    def reset(self) -> None:
        """Forget the episode's calibration."""
        self._labelled: list[tuple[np.ndarray, dict]] = []
        self.ranges: dict[str, ColourRange | None] | None = None

    @property
    def calibrating(self) -> bool:
        """Whether it still takes labelled frames this episode."""
        return self.ranges is None

    def calibrate(self, image: np.ndarray, labels: dict[str, np.ndarray]) -> None:
        """Take one labelled frame (``labels``: object -> (H, W) bool mask); the boxes are
        fitted when the episode's :attr:`frames` have come.
        """
        if not self.calibrating:
            return
        self._labelled.append((corrected_hsv(image), labels))
        if len(self._labelled) < self.frames:
            return
        hsvs = [h for h, _ in self._labelled]
        self.ranges = {
            name: fit_range(
                hsvs, [lab[name] for _, lab in self._labelled], getattr(self.settings, name)
            )
            for name in CALIBRATED
        }
        self._labelled = []

    def masks(self, image: np.ndarray, shares: dict | None = None) -> dict:
        """uint8 masks per object: the fitted boxes where there are, else adaptive's
        (``shares``: see :func:`adaptive_masks`).
        """
        return adaptive_masks(image, self.settings, fitted=self.ranges, shares=shares)

    def __call__(self, image: np.ndarray) -> Percept:
        """What the robot sees in one frame, with the episode's calibration."""
        masks = self.masks(image)
        return vision.percept_from_masks(masks, image.shape[1], image.shape[0], self.settings)


def _agreement(masks: dict, labels: dict) -> float:
    """Summed intersection over union of loose colour masks with candidate labels."""
    total = 0.0
    for name in CALIBRATED:
        seen, label = masks[name] > 0, labels[name]
        union = np.count_nonzero(seen | label)
        total += np.count_nonzero(seen & label) / union if union else 0.0
    return total


def _fitted_percept(fit: goal_pose.GoalFit, image: np.ndarray, masks: dict, shares: dict):
    """Vision's percept with the goal's blob from its fitted pose (:mod:`goal_pose`)."""
    percept = vision.percept_from_masks(masks, image.shape[1], image.shape[0], ADAPTIVE)
    return percept._replace(goal=fit.blob(image, masks, shares["goal"], percept.goal))


def calibrated_perceiver(
    env, frames: int = CALIBRATION_FRAMES, lag: int = 3, fit_goal: bool = False
):
    """A function ``timestep -> Percept`` of :class:`Calibrated` vision on ``env``; with
    ``fit_goal``, the goal's blob from its pose fitted to the frame (:mod:`goal_pose`).

    The labels of a calibration frame are MuJoCo's segmentation of the robot camera (its pose
    and field of view as this episode mounted them), rendered as the frame arrives: privileged
    information, and only then. A frame may arrive late (a profile's latency), so each is
    labelled by whichever of the last ``lag`` states' segmentations best matches its loose
    colour masks, as the human labels the picture in front of them.
    """
    calibrated = Calibrated(frames)
    recent: deque = deque(maxlen=lag)
    held = {"physics": None, "camera": None}
    fit = goal_pose.GoalFit(env, calibrated.settings) if fit_goal else None

    def perceive(timestep) -> Percept:
        image = timestep.observation["camera"]
        if timestep.first():
            calibrated.reset()
            recent.clear()
            if fit is not None:
                fit.reset()
        if calibrated.calibrating:
            if env.physics is not held["physics"]:  # one renderer per physics
                held["physics"] = env.physics
                held["camera"] = camera(env.physics, env.task.car.camera, *image.shape[:2])
            geoms = env.task.object_geoms(env.physics)
            recent.append(segmentation_masks(render(held["camera"], segmentation=True), geoms))
            loose = adaptive_masks(image)
            calibrated.calibrate(image, max(recent, key=lambda lab: _agreement(loose, lab)))
        if fit is None:
            return calibrated(image)
        shares: dict = {}
        return _fitted_percept(fit, image, calibrated.masks(image, shares), shares)

    perceive.goal_fit = fit  # its counts of fits and fallbacks
    return perceive


def adaptive_perceiver(env, fit_goal: bool = False):
    """A function ``timestep -> Percept`` of adaptive vision; with ``fit_goal`` and ``env``,
    the goal's blob from its pose fitted to the frame (:mod:`goal_pose`).
    """
    fit = goal_pose.GoalFit(env, ADAPTIVE) if fit_goal else None

    def perceive(timestep) -> Percept:
        image = timestep.observation["camera"]
        if fit is None:
            return extract_adaptive(image)
        if timestep.first():
            fit.reset()
        shares: dict = {}
        return _fitted_percept(fit, image, adaptive_masks(image, shares=shares), shares)

    perceive.goal_fit = fit
    return perceive


def extractor(mode: str = "fixed"):
    """The function ``image -> Percept`` of the vision ``mode`` (``calibrated``: uncalibrated,
    as adaptive; :func:`perceiver` gives it its labels).

    Raises:
        UsageError: An unknown mode, in one line.
    """
    if mode not in VISIONS:
        raise UsageError(f"unknown vision {mode!r}: choose {', '.join(VISIONS)}")
    return vision.extract if mode == "fixed" else extract_adaptive


def perceiver(mode: str = "fixed", env=None, fit_goal: bool = False):
    """A function ``timestep -> Percept`` for the vision ``mode``; ``calibrated`` needs the
    environment whose segmentation labels its calibration frames. ``fit_goal`` (adaptive and
    calibrated, with ``env``): the goal's blob from its fitted pose (:mod:`goal_pose`; off by
    default, as it measured below the mask's, docs/decisions.md).
    """
    extract = extractor(mode)
    if mode == "calibrated":
        if env is None:
            raise UsageError("calibrated vision needs the environment to label its frames")
        return calibrated_perceiver(env, fit_goal=fit_goal)
    if fit_goal and mode == "adaptive":
        if env is None:
            raise UsageError("fitting the goal's pose needs the environment's model")
        return adaptive_perceiver(env, fit_goal=True)
    return lambda timestep: extract(timestep.observation["camera"])
