"""Colour vision: the robot-camera image -> HSV masks -> blob features (a :class:`Percept`).

The task renders the robot camera unlit with fully emissive, flat materials
(``mjcf/common/materials.xml``), so each object is one exact colour whatever its pose. An
object's mask is its box in HSV space (one or two ``cv2.inRange`` boxes, :func:`masks`);
:func:`percept_from_masks` turns masks into blobs, and serves MuJoCo's segmentation masks
through the very same code, so that tests can compare the two paths.

:func:`extract` and :func:`percept_from_masks` threshold and measure in one compiled call a
frame (:mod:`modsoccer.perception._blobs`); :func:`blob_from_mask`, :func:`lines_from_mask`
and :func:`reference_percept` are the OpenCV measurement they follow to the bit, kept as the
reference tests hold them to.

Image coordinates: pixels, x to the right, y down, origin at the top-left corner.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import NamedTuple

import cv2
import numpy as np

from modsoccer.perception import _blobs
from modsoccer.perception.percept import Blob, Lines, Percept

OBJECTS: tuple[str, ...] = ("ball", "goal", "keeper", "lines")
"""The objects vision looks for, in the order of :func:`masks`' keys."""

BLOB_OBJECTS: tuple[str, ...] = ("ball", "goal", "keeper")
"""The objects that become :class:`Blob` s (the lines become :class:`Lines`)."""
_BLOB_INDEX = {name: i for i, name in enumerate(BLOB_OBJECTS)}


@dataclass(frozen=True)
class ColourRange:
    """A box in OpenCV's HSV space (H in [0, 180), S and V in [0, 255], bounds inclusive).

    Attributes:
        hue: ``(low, high)``. ``low > high`` wraps around 180, as red needs (170..179, 0..10).
        sat: ``(low, high)`` saturation.
        val: ``(low, high)`` value (brightness).

    """

    hue: tuple[int, int]
    sat: tuple[int, int]
    val: tuple[int, int]

    def bounds(self) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
        """One or two ``(low, high)`` pairs for ``cv2.inRange``: two when the hue wraps."""
        (h0, h1), (s0, s1), (v0, v1) = self.hue, self.sat, self.val
        spans = ((h0, h1),) if h0 <= h1 else ((h0, 179), (0, h1))
        return tuple(
            (np.array([a, s0, v0], np.uint8), np.array([b, s1, v1], np.uint8)) for a, b in spans
        )


@dataclass(frozen=True)
class VisionSettings:
    """Every colour threshold of the extractor, in one place.

    Why fixed thresholds hold here: the robot camera renders with no light at all and every
    material is fully emissive with no specular term (``tasks/camera.py``,
    ``mjcf/common/materials.xml``), and multisampling is off. A pixel therefore shows its
    material's exact colour, whatever the pose, distance or viewing angle, with no blended
    edge colours: carpet (33, 166, 53), ball (255, 20, 20), target goal (20, 60, 255), keeper
    (255, 255, 20), lines (255, 255, 255), walls (73, 73, 83), own goal (166, 166, 166), sky
    black. Hue tells the four coloured objects far apart (red 0, yellow 30, green 63, blue 113 in
    OpenCV units), so each range leaves about 10 hue units either side; the saturation and
    value floors (120) reject the grey walls even when Gaussian noise (sigma 10) tints them, and
    keep the objects when the whole image is 20 % darker (V 204) or brighter. White and grey
    share hue and saturation, so the lines are told from the own goal's grey by value alone:
    the floor (205) sits between 166 and 255. That margin is thinner (20 % darker white is 204):
    enough for this renderer, whose white is exact, but the line states
    (:class:`modsoccer.states.LineSpace`) would not survive a 20 % darker image.

    Attributes:
        ball: The red ball; its hue range wraps around 180.
        goal: The blue target goal (the grey own goal is deliberately not matched).
        keeper: The yellow keeper.
        lines: The white lines: low saturation, high value, any hue.
        min_component_area: Connected pieces of a mask smaller than this many pixels are noise
            and are dropped before blob features are measured. The pieces that remain make one
            blob together: a goal cut in two by the keeper in front of it is still one goal.
        min_blob_area: An object covering fewer pixels (after dropping noise) is not seen.
        edge_columns: How many of the blob's leftmost (rightmost) columns measure its left
            (right) height: the vertical extent of the mask within those columns.

    """

    ball: ColourRange = field(
        default_factory=lambda: ColourRange((170, 10), (120, 255), (120, 255))
    )
    goal: ColourRange = field(
        default_factory=lambda: ColourRange((100, 128), (120, 255), (120, 255))
    )
    keeper: ColourRange = field(
        default_factory=lambda: ColourRange((20, 40), (120, 255), (120, 255))
    )
    lines: ColourRange = field(default_factory=lambda: ColourRange((0, 179), (0, 50), (205, 255)))
    min_component_area: int = 3
    min_blob_area: int = 6
    edge_columns: int = 2

    def ranges(self) -> dict[str, ColourRange]:
        """The colour range of each object, keyed as :data:`OBJECTS`."""
        return {name: getattr(self, name) for name in OBJECTS}


DEFAULT = VisionSettings()
"""The settings :func:`extract` uses unless told otherwise."""


def check_image(image: np.ndarray) -> None:
    """Raise ``ValueError`` unless ``image`` is an (H, W, 3) uint8 RGB array.

    Raises:
        ValueError: Naming what was expected and what came.

    """
    if not isinstance(image, np.ndarray):
        raise ValueError(f"image must be a numpy array of shape (H, W, 3), got {type(image)!r}")
    if image.dtype != np.uint8:
        raise ValueError(f"image must have dtype uint8, got {image.dtype}")
    if image.ndim != 3:
        raise ValueError(f"image must have shape (H, W, 3), got shape {image.shape}")
    if image.shape[2] != 3:
        raise ValueError(f"image must have 3 channels (RGB), got {image.shape[2]}")
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise ValueError(f"image must not be empty, got shape {image.shape}")


@functools.lru_cache(maxsize=16)
def _bounds(settings: VisionSettings) -> dict[str, tuple[tuple[np.ndarray, np.ndarray], ...]]:
    """``cv2.inRange`` bounds per object, built once per settings (they are frozen)."""
    return {name: rng.bounds() for name, rng in settings.ranges().items()}


@functools.lru_cache(maxsize=16)
def _tables(settings: VisionSettings) -> tuple[np.ndarray, np.ndarray]:
    """The compiled path's colour tables and settings row, built once per settings."""
    bounds = _bounds(settings)
    tables = _blobs.tables([bounds[name] for name in OBJECTS])
    limits = _blobs.settings_table(
        settings.min_component_area, settings.min_blob_area, settings.edge_columns
    )
    return tables, limits


@functools.lru_cache(maxsize=8)
def _scratch(objects: int, height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    # Kept between frames: only the compiled call, which holds the GIL, touches it.
    return _blobs.scratch(objects, height, width)


def _percept(result: np.ndarray, ints: np.ndarray, names, width: int, height: int) -> Percept:
    """A :class:`Percept` from the compiled call's rows, one per name (see ``_blobs``)."""
    found = [None, None, None, None]  # as OBJECTS
    for name, f, b in zip(names, result.tolist(), ints.tolist(), strict=True):
        if not f[0]:
            continue
        if name == "lines":
            found[3] = Lines(f[3], (b[0], b[1], b[2], b[3]), (b[4], b[5], b[6]))
        else:
            found[_BLOB_INDEX[name]] = Blob(f[1], f[2], f[3], (b[0], b[1], b[2], b[3]), f[4], f[5])
    return Percept(width, height, *found)


def _masks_u8(image: np.ndarray, settings: VisionSettings) -> dict[str, np.ndarray]:
    """uint8 (0/255) masks per object: the fast internal form of :func:`masks`."""
    check_image(image)
    hsv = cv2.cvtColor(image, cv2.COLOR_RGB2HSV)
    out = {}
    for name, ((lo, hi), *rest) in _bounds(settings).items():
        mask = cv2.inRange(hsv, lo, hi)
        for lo2, hi2 in rest:
            mask |= cv2.inRange(hsv, lo2, hi2)
        out[name] = mask
    return out


def masks(image: np.ndarray, settings: VisionSettings = DEFAULT) -> dict[str, np.ndarray]:
    """Boolean (H, W) colour masks, one per object in :data:`OBJECTS`.

    The masks are raw thresholds: noise pieces are only dropped later, in
    :func:`percept_from_masks`.

    Args:
        image: (H, W, 3) uint8 RGB image.
        settings: The colour thresholds.

    Raises:
        ValueError: The image is not (H, W, 3) uint8.

    """
    return {name: m > 0 for name, m in _masks_u8(image, settings).items()}


def _as_u8(mask: np.ndarray, width: int, height: int, name: str) -> np.ndarray:
    """A mask as a contiguous uint8 array of shape (height, width), nonzero = object."""
    mask = np.asarray(mask)
    if mask.shape != (height, width):
        raise ValueError(f"mask {name!r} must have shape ({height}, {width}), got {mask.shape}")
    if mask.dtype == bool:
        mask = mask.view(np.uint8)
    elif mask.dtype != np.uint8:
        raise ValueError(f"mask {name!r} must have dtype bool or uint8, got {mask.dtype}")
    return np.ascontiguousarray(mask)


class _Pieces(NamedTuple):
    labels: np.ndarray  # label image of the mask's bounding rectangle
    origin: tuple[int, int]  # that rectangle's top-left corner in the image
    stats: np.ndarray  # kept pieces' (x, y, w, h, area) rows, image coordinates
    centroids: np.ndarray  # kept pieces' (cx, cy), image coordinates
    keep: np.ndarray  # kept pieces' labels
    dropped: bool  # whether some piece was dropped as noise


def _pieces(mask: np.ndarray, min_component_area: int) -> _Pieces | None:
    """Connected pieces of the mask with at least ``min_component_area`` pixels.

    Labelling runs on the mask's bounding rectangle only, and with OpenCV's sequential BBDT
    algorithm: on a 128 x 112 frame both together cut the cost several times over (the default
    parallel algorithm spends more on threads than on labels).

    Returns:
        The kept pieces, or ``None`` when no piece is large enough.

    """
    x, y, w, h = cv2.boundingRect(mask)
    if w == 0:
        return None
    roi = mask[y : y + h, x : x + w]
    ltype = cv2.CV_16U if roi.size < 65535 else cv2.CV_32S
    count, labels, stats, centroids = cv2.connectedComponentsWithStatsWithAlgorithm(
        roi, 8, ltype, cv2.CCL_BBDT
    )
    keep = np.flatnonzero(stats[1:, cv2.CC_STAT_AREA] >= min_component_area) + 1
    if keep.size == 0:
        return None
    stats = stats[keep]
    stats[:, 0] += x
    stats[:, 1] += y
    return _Pieces(labels, (x, y), stats, centroids[keep] + (x, y), keep, keep.size < count - 1)


def _union_box(stats: np.ndarray) -> tuple[int, int, int, int]:
    x0 = int(stats[:, 0].min())
    y0 = int(stats[:, 1].min())
    x1 = int((stats[:, 0] + stats[:, 2]).max())
    y1 = int((stats[:, 1] + stats[:, 3]).max())
    return x0, y0, x1 - x0, y1 - y0


def _extent(band: np.ndarray, keep: np.ndarray, dropped: bool) -> float:
    """Vertical extent (first to last covered row, inclusive) of a band of the label image."""
    covered = np.isin(band, keep) if dropped else band > 0
    rows = np.flatnonzero(covered.any(axis=1))
    return float(rows[-1] - rows[0] + 1) if rows.size else 0.0


def blob_from_mask(mask: np.ndarray, settings: VisionSettings = DEFAULT) -> Blob | None:
    """One object's blob from its uint8 mask, or ``None`` when it is not seen.

    Pieces under ``min_component_area`` are dropped; the rest together form the blob.

    Args:
        mask: (H, W) uint8 mask, nonzero = object.
        settings: ``min_component_area``, ``min_blob_area`` and ``edge_columns``.

    """
    found = _pieces(mask, settings.min_component_area)
    if found is None:
        return None
    areas = found.stats[:, cv2.CC_STAT_AREA].astype(float)
    area = float(areas.sum())
    if area < settings.min_blob_area:
        return None
    cx, cy = (found.centroids * areas[:, None]).sum(axis=0) / area
    x, y, w, h = _union_box(found.stats)
    k = min(settings.edge_columns, w)
    # The blob's rows and columns in the label image, which starts at ``origin``. Only the
    # edge bands are looked up, so dropping noise pieces costs next to nothing.
    lx, ly = x - found.origin[0], y - found.origin[1]
    rows = found.labels[ly : ly + h]
    return Blob(
        cx=float(cx),
        cy=float(cy),
        area=area,
        bbox=(x, y, w, h),
        left_height=_extent(rows[:, lx : lx + k], found.keep, found.dropped),
        right_height=_extent(rows[:, lx + w - k : lx + w], found.keep, found.dropped),
    )


def lines_from_mask(mask: np.ndarray, settings: VisionSettings = DEFAULT) -> Lines | None:
    """The field lines from their uint8 mask, or ``None`` when none are seen.

    Noise pieces are dropped as for blobs; the lowest rows per image third
    (:attr:`Lines.low`) are those of the pieces kept.
    """
    found = _pieces(mask, settings.min_component_area)
    if found is None:
        return None
    stats = found.stats
    area = float(stats[:, cv2.CC_STAT_AREA].sum())
    if area < settings.min_blob_area:
        return None
    labels, (ox, oy) = found.labels, found.origin
    covered = np.isin(labels, found.keep) if found.dropped else labels > 0
    thirds = 3 * (ox + np.arange(labels.shape[1])) // mask.shape[1]
    low = []
    for third in range(3):
        rows = np.flatnonzero(covered[:, thirds == third].any(axis=1))
        low.append(int(oy + rows[-1]) if rows.size else -1)
    return Lines(area=area, bbox=_union_box(stats), low=(low[0], low[1], low[2]))


def _check_names(object_masks: Mapping[str, np.ndarray]) -> None:
    """Refuse a mask of a name that is no object of :data:`OBJECTS`."""
    unknown = sorted(set(object_masks) - set(OBJECTS))
    if unknown:
        raise ValueError(f"unknown mask name(s) {unknown}: expected some of {list(OBJECTS)}")


def percept_from_masks(
    object_masks: Mapping[str, np.ndarray],
    width: int,
    height: int,
    settings: VisionSettings = DEFAULT,
) -> Percept:
    """A :class:`Percept` from per-object masks, whatever made them (colour or segmentation).

    Args:
        object_masks: (height, width) bool or uint8 masks keyed by object name (see
            :data:`OBJECTS`); a missing key means the object is not seen.
        width: Image width, pixels.
        height: Image height, pixels.
        settings: Noise and size limits, and how many columns measure the edge heights.

    Raises:
        ValueError: A mask has the wrong shape or dtype, or an unknown name.

    """
    _check_names(object_masks)
    names = [name for name in OBJECTS if name in object_masks]
    if not names:
        return Percept(width=width, height=height)
    stack = np.stack([_as_u8(object_masks[name], width, height, name) for name in names])
    work, feat = _scratch(len(names), height, width)
    result = np.empty((len(names), _blobs.FLOATS))
    ints = np.empty((len(names), _blobs.INTS), np.int64)
    _blobs.measure_masks(stack, _tables(settings)[1], work, feat, result, ints)
    return _percept(result, ints, names, width, height)


def reference_percept(
    object_masks: Mapping[str, np.ndarray],
    width: int,
    height: int,
    settings: VisionSettings = DEFAULT,
) -> Percept:
    """:func:`percept_from_masks` measured by OpenCV (:func:`blob_from_mask`,
    :func:`lines_from_mask`): the reference the compiled measurement equals, field for field.
    """
    _check_names(object_masks)
    u8 = {name: _as_u8(m, width, height, name) for name, m in object_masks.items()}
    blobs = {name: blob_from_mask(u8[name], settings) for name in BLOB_OBJECTS if name in u8}
    lines = lines_from_mask(u8["lines"], settings) if "lines" in u8 else None
    return Percept(width=width, height=height, lines=lines, **blobs)


def extract(image: np.ndarray, settings: VisionSettings = DEFAULT) -> Percept:
    """What the robot sees in one camera frame.

    Args:
        image: (H, W, 3) uint8 RGB robot-camera image.
        settings: The colour thresholds and blob limits.

    Returns:
        The frame's :class:`Percept`.

    Raises:
        ValueError: The image is not (H, W, 3) uint8.

    """
    check_image(image)
    height, width = image.shape[:2]
    tables, limits = _tables(settings)
    work, feat = _scratch(len(OBJECTS), height, width)
    result = np.empty((len(OBJECTS), _blobs.FLOATS))
    ints = np.empty((len(OBJECTS), _blobs.INTS), np.int64)
    _blobs.measure_rgb(image, tables, limits, work, feat, result, ints)
    return _percept(result, ints, OBJECTS, width, height)


def reference_extract(image: np.ndarray, settings: VisionSettings = DEFAULT) -> Percept:
    """:func:`extract` through ``cv2.inRange`` masks and OpenCV's measurement
    (:func:`reference_percept`): the reference it equals.
    """
    object_masks = _masks_u8(image, settings)
    return reference_percept(object_masks, image.shape[1], image.shape[0], settings)


# ------------------------------------------------------------------------------- overlay
OVERLAY_COLOURS: dict[str, tuple[int, int, int]] = {
    "ball": (255, 0, 255),
    "goal": (0, 255, 255),
    "keeper": (255, 128, 0),
    "lines": (255, 255, 255),
}
"""RGB tint and box colour per object in :func:`draw_overlay`: chosen to contrast with the
object's own colour, so that a tinted mask stands out."""


def draw_overlay(
    image: np.ndarray,
    percept: Percept,
    object_masks: Mapping[str, np.ndarray] | None = None,
    text: str | list[str] = "",
    alpha: float = 0.45,
) -> np.ndarray:
    """A copy of ``image`` with mask tints, blob boxes and centroids, and text lines.

    Args:
        image: (H, W, 3) uint8 RGB frame.
        percept: What to box: each blob's bbox and centroid.
        object_masks: Masks to tint, as :func:`masks` returns them; none when ``None``.
        text: Text drawn from the top-left corner, one line per line break or list item.
        alpha: Tint opacity.

    Returns:
        A new (H, W, 3) uint8 RGB image.

    """
    check_image(image)
    out = image.copy()
    for name, mask in (object_masks or {}).items():
        sel = np.asarray(mask, bool)
        tint = np.array(OVERLAY_COLOURS.get(name, (255, 255, 255)), np.float32)
        out[sel] = ((1 - alpha) * out[sel] + alpha * tint).astype(np.uint8)
    for name in BLOB_OBJECTS:
        blob = getattr(percept, name)
        if blob is None:
            continue
        x, y, w, h = blob.bbox
        colour = OVERLAY_COLOURS[name]
        cv2.rectangle(out, (x, y), (x + w - 1, y + h - 1), colour, 1)
        cv2.drawMarker(out, (round(blob.cx), round(blob.cy)), colour, cv2.MARKER_CROSS, 5, 1)
    lines = text.splitlines() if isinstance(text, str) else list(text)
    scale = max(out.shape[0], 100) / 400
    step = max(int(28 * scale), 8)
    for i, line in enumerate(lines):
        origin = (2, step * (i + 1))
        # A dark outline keeps the text readable on any background.
        cv2.putText(out, line, origin, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 2, cv2.LINE_AA)
        cv2.putText(
            out, line, origin, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA
        )
    return out
