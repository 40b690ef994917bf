"""Compiled blob measurement of the camera path (numba): colour conversion, thresholds and
pieces in one call a frame.

:func:`~modsoccer.perception.vision.extract` used to convert the frame to HSV, build five
``cv2.inRange`` masks, label each with OpenCV and measure its blob with some sixty small numpy
calls, whose Python and dispatch costs came to most of a camera control step outside physics
and rendering. Here one pass over the RGB frame converts each pixel to HSV with OpenCV's own
integer arithmetic (its fixed-point division tables, :func:`hsv`; a test holds it to
``cv2.cvtColor`` on all 2^24 colours), turns it into object bits through three per-channel
tables (:func:`tables`), and gathers each object's runs, row by row. A pixel the colour of
the one before it, as most of a flat-shaded frame is, reuses its bits. The runs then go
through the projected path's own measurement (:func:`modsoccer.perception._kernels._pieces`):
the same pieces, noise and edge heights, with sums in OpenCV's order, so that every feature
equals the OpenCV measurement (:func:`~modsoccer.perception.vision.blob_from_mask`) to the bit
(tests compare the two on rendered and perturbed frames).

A frame's result is a float row per object, :data:`FLOATS` numbers (whether it is seen, then
``cx, cy, area, left height, right height``), and an int row, :data:`INTS` numbers (its box
``x, y, w, h`` and the lowest row in each image third), ints so that Python needs no
conversion.
"""

from __future__ import annotations

import numba
import numpy as np

from modsoccer.perception._kernels import (
    FEATURES,
    O_AREA,
    O_CX,
    O_CY,
    O_H,
    O_LEFT,
    O_LOW,
    O_RIGHT,
    O_SEEN,
    O_W,
    O_X,
    O_Y,
    _pieces,
    _run_room,
)

FLOATS, INTS = 6, 7  # numbers of a result's float and int rows (see the module's docstring)
# The kernel's settings, where ``_pieces`` reads them (the projected path's settings table).
SETTINGS = 5
_MIN_COMPONENT, _MIN_BLOB, _EDGE_COLUMNS = 2, 3, 4
# Rows of the tables array: per-channel range bits (H, S, V), the fold of range bits into
# object bits, and OpenCV's fixed-point divisions for S and H.
T_HUE, T_SAT, T_VAL, T_FOLD, T_SDIV, T_HDIV = range(6)
OBJECTS = 4  # the most objects the tables hold: 2 range bits each in a byte
_SHIFT = 12  # OpenCV's ``hsv_shift``


def settings_table(min_component_area: int, min_blob_area: int, edge_columns: int) -> np.ndarray:
    """The int64 settings row :func:`measure_rgb` and :func:`measure_masks` take."""
    table = np.zeros(SETTINGS, np.int64)
    table[_MIN_COMPONENT], table[_MIN_BLOB] = min_component_area, min_blob_area
    table[_EDGE_COLUMNS] = edge_columns
    return table


def tables(ranges: list[tuple[tuple[np.ndarray, np.ndarray], ...]] = ()) -> np.ndarray:
    """(6, 256) int32 tables of :func:`measure_rgb` (rows ``T_``).

    Bit ``2 * o + r`` of ``table[c, x]`` (``c`` in H, S, V) is set where channel value ``x``
    lies within range ``r`` of object ``o`` (``cv2.inRange``'s inclusive bounds), so a pixel
    is in that range where the bit is set in all three of its channels' entries;
    ``table[T_FOLD, bits]`` has bit ``o`` set where either range of object ``o`` is. The
    last two rows are OpenCV's ``sdiv_table`` and ``hdiv_table180``: ``255 << 12`` over
    ``v`` and ``180 << 12`` over ``6 diff``, rounded (no value falls on a half).

    Args:
        ranges: Per object (at most :data:`OBJECTS`), one or two ``(low, high)`` HSV bound
            pairs, as :meth:`~modsoccer.perception.vision.ColourRange.bounds` gives them.
    """
    if len(ranges) > OBJECTS or any(len(r) > 2 for r in ranges):
        raise ValueError(f"the tables hold at most {OBJECTS} objects of at most 2 ranges each")
    table = np.zeros((6, 256), np.int32)
    values = np.arange(256)
    for o, pairs in enumerate(ranges):
        for r, (low, high) in enumerate(pairs):
            for c in range(3):
                inside = (values >= int(low[c])) & (values <= int(high[c]))
                table[T_HUE + c, inside] |= 1 << (2 * o + r)
    for o in range(OBJECTS):
        table[T_FOLD, (values & (3 << (2 * o))) != 0] |= 1 << o
    table[T_SDIV, 1:] = np.rint((255 << _SHIFT) / values[1:])
    table[T_HDIV, 1:] = np.rint((180 << _SHIFT) / (6.0 * values[1:]))
    return table


def work_shape(objects: int, height: int, width: int) -> tuple[int, int]:
    """The int64 scratch a frame of ``height`` x ``width`` needs: one row per object, laid out
    as ``_pieces`` reads a label's runs over the whole image.
    """
    cap = height * ((width + 1) // 2 + 1)  # _run_room of the whole image
    return objects, 9 * cap + height + 2


def scratch(objects: int, height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``work`` and ``feat`` scratch arrays of a frame (see :func:`measure_rgb`)."""
    return np.zeros(work_shape(objects, height, width), np.int64), np.zeros((objects, FEATURES))


@numba.njit(cache=True)
def _hsv(r, g, b, tab):
    """One RGB pixel's OpenCV HSV (H in [0, 180)), in ``cv2.cvtColor``'s integer arithmetic."""
    v = max(r, g, b)
    diff = v - min(r, g, b)
    s = (diff * tab[T_SDIV, v] + (1 << (_SHIFT - 1))) >> _SHIFT
    if v == r:
        h = g - b
    elif v == g:
        h = b - r + 2 * diff
    else:
        h = r - g + 4 * diff
    h = (h * tab[T_HDIV, diff] + (1 << (_SHIFT - 1))) >> _SHIFT
    if h < 0:
        h += 180
    return min(h, 255), s, v


@numba.njit(cache=True)
def hsv(image, tab, out):
    """``cv2.cvtColor(image, cv2.COLOR_RGB2HSV)`` of an (H, W, 3) uint8 image into ``out``,
    as :func:`measure_rgb` converts it (``tab``: :func:`tables`).
    """
    for i in range(image.shape[0]):
        for j in range(image.shape[1]):
            p = image[i, j]
            out[i, j, 0], out[i, j, 1], out[i, j, 2] = _hsv(
                np.int32(p[0]), np.int32(p[1]), np.int32(p[2]), tab
            )


@numba.njit(cache=True)
def _edge(work, counts, cap, r, c, code, before, objects):
    """Where the object bits change from ``before`` to ``code`` at column ``c`` of row ``r``:
    begin a run of each object that appears, end that of each that leaves.
    """
    for o in range(objects):
        bit = 1 << o
        if code & bit and not before & bit:
            n = counts[o]
            w = work[o]
            w[n], w[cap + n], w[3 * cap + n] = r, c, n  # row, first column, parent
        elif before & bit and not code & bit:
            work[o, 2 * cap + counts[o]] = c - 1  # last column
            counts[o] += 1


@numba.njit(cache=True)
def _finish(objects, height, width, cap, box, counts, settings, work, feat, result, ints):
    """Measure each object's runs (``_pieces``) into its ``result`` and ``ints`` rows."""
    for o in range(objects):
        work[o, 8 * cap + height] = counts[o]
        out = feat[o]
        out[O_SEEN] = 0.0
        _pieces(counts[o], box, height, width, settings, work[o], out)
        row, whole = result[o], ints[o]
        row[0] = out[O_SEEN]
        if out[O_SEEN] == 0.0:
            continue
        row[1], row[2], row[3] = out[O_CX], out[O_CY], out[O_AREA]
        row[4], row[5] = out[O_LEFT], out[O_RIGHT]
        whole[0], whole[1] = int(out[O_X]), int(out[O_Y])
        whole[2], whole[3] = int(out[O_W]), int(out[O_H])
        for t in range(3):
            whole[4 + t] = int(out[O_LOW + t])


@numba.njit(cache=True)
def measure_rgb(image, tab, settings, work, feat, result, ints):
    """Convert an (H, W, 3) uint8 RGB frame to HSV, threshold it by ``tab`` (:func:`tables`)
    and measure each object's blob into ``result`` and ``ints``.

    Args:
        image: The frame.
        tab: :func:`tables` of the objects' colour ranges.
        settings: :func:`settings_table`.
        work: :func:`scratch` for ``result``'s objects and the frame's size.
        feat: Likewise.
        result: (objects, :data:`FLOATS`) float64, written.
        ints: (objects, :data:`INTS`) int64, written.
    """
    height, width = image.shape[0], image.shape[1]
    objects = result.shape[0]
    box = np.array([0, height - 1, 0, width - 1])
    cap = _run_room(box)
    counts = np.zeros(objects, np.int64)
    pr = pg = pb = -1
    bits = 0
    for r in range(height):
        for o in range(objects):
            work[o, 8 * cap + r] = counts[o]  # where the row's runs begin
        before = 0
        for c in range(width):
            red, green, blue = (
                np.int32(image[r, c, 0]),
                np.int32(image[r, c, 1]),
                np.int32(image[r, c, 2]),
            )
            if red != pr or green != pg or blue != pb:
                h, s, v = _hsv(red, green, blue, tab)
                bits = tab[T_FOLD, tab[T_HUE, h] & tab[T_SAT, s] & tab[T_VAL, v]]
                pr, pg, pb = red, green, blue
            if bits != before:
                _edge(work, counts, cap, r, c, bits, before, objects)
                before = bits
        if before:
            _edge(work, counts, cap, r, width, 0, before, objects)
    _finish(objects, height, width, cap, box, counts, settings, work, feat, result, ints)


@numba.njit(cache=True)
def measure_masks(masks, settings, work, feat, result, ints):
    """Measure each of (objects, H, W) uint8 masks (nonzero: the object) into ``result``,
    and ``ints``, as :func:`measure_rgb` measures its thresholds (the others as there).
    """
    objects, height, width = masks.shape
    box = np.array([0, height - 1, 0, width - 1])
    cap = _run_room(box)
    counts = np.zeros(objects, np.int64)
    for r in range(height):
        for o in range(objects):
            work[o, 8 * cap + r] = counts[o]
        before = 0
        for c in range(width):
            bits = 0
            for o in range(objects):
                if masks[o, r, c]:
                    bits |= 1 << o
            if bits != before:
                _edge(work, counts, cap, r, c, bits, before, objects)
                before = bits
        if before:
            _edge(work, counts, cap, r, width, 0, before, objects)
    _finish(objects, height, width, cap, box, counts, settings, work, feat, result, ints)
