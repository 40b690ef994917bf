"""Compiled per-frame path of :class:`modsoccer.projection.Projector` (numba).

One call, :func:`frame`, turns the ``mjData`` poses into the label image and the blob
features of every object class: project, clip, order, fill, then measure the blobs as
:func:`modsoccer.vision.percept_from_masks` does. Everything the model fixes comes packed in
two flat tables (see :func:`pack`), so that a frame costs one dispatch with few arguments.

Conventions: pixel coordinates put pixel centres on integers; camera coordinates are x right,
y up, looking down -z, and ``d`` is the depth along -z. Solids' vertices (static ones in the
world frame, moving ones in their body's) become ``(u * d, v * d, d)``, homogeneous pixel
coordinates, which interpolate linearly along edges, so that the near plane cuts them there.
"""

from __future__ import annotations

import math

import numba
import numpy as np

CIRCLE_POINTS = 24  # points on a sphere's outline circle
_ANGLES = np.linspace(0.0, 2 * math.pi, CIRCLE_POINTS, endpoint=False)
_COS = np.cos(_ANGLES)
_SIN = np.sin(_ANGLES)
_LANES = np.uint64(0x0101010101010101)  # one in every byte of a word
_HIGH = np.uint64(0x8080808080808080)  # the top bit of every byte

# Columns of the item table (int64), one row per solid.
I_START, I_COUNT, I_LABEL, I_GROUND, I_GEOM, I_CYLINDER, I_BODY, I_EDGES, I_NEDGES = range(9)
I_UPRIGHT = 9  # a labelled upright cylinder on a moving body: ordered against spheres exactly
I_FACES, I_NFACES = 10, 11  # its face planes (none for paint on the ground)
ITEM_INTS = 12
# Columns of the item float table: half-sizes, then the static pose (position, row-major
# rotation) that orders static solids; moving ones read theirs from ``geom_xpos``/``geom_xmat``.
# Then a sphere round its points (in their frame), which settles most view tests.
F_SIZE, F_POS, F_MAT, F_CENTRE, F_RADIUS = 0, 3, 6, 15, 18
ITEM_FLOATS = 19
# The int tables, then the float tables, in the order :func:`pack` takes them.
T_ITEMS, T_EDGES, T_PAIRS, T_SPHERES, T_SETTINGS, T_LAYOUT = range(6)
T_ITEMS_F, T_POINTS, T_PAIRS_F, T_SPHERES_F, T_CAMERA, T_FACES_F = range(6, 12)
TABLES = 12
# Settings (ints): camera id, number of object classes (labels 1 ..), vision's limits, the
# image size, and the sizes of the mjData arrays the frame reads.
S_CAMERA, S_CLASSES, S_MIN_COMPONENT, S_MIN_BLOB, S_EDGE_COLUMNS = range(5)
S_HEIGHT, S_WIDTH, S_BODIES, S_GEOMS, S_CAMERAS = range(5, 10)
# Camera (floats): focal length, principal point, half-view tangents, near plane, and the
# scale of a sphere's outline polygon.
C_F, C_CX, C_CY, C_TX, C_TY, C_NEAR, C_SPHERE_SCALE = range(7)
# Columns of the feature rows, one row per label (row 0 unused).
O_DRAWN, O_SEEN, O_CX, O_CY, O_AREA, O_X, O_Y, O_W, O_H, O_LEFT, O_RIGHT = range(11)
FEATURES = 11
# The work array's header: where each mjData array starts in the frame's block.
W_XPOS, W_XMAT, W_GEOM_XPOS, W_GEOM_XMAT, W_CAM_XPOS, W_CAM_XMAT = range(6)
W_HEADER = 8
# The layout table: where each of the frame's buffers starts in the work array, its size,
# and the largest polygon (points) and face count of any solid.
(L_IMG, L_FEAT, L_CLIP, L_OUTLINE, L_OUTLINED, L_VISIBLE, L_CROSSING, L_KEYED, L_DIST) = range(9)
L_ORDER, L_KEYS, L_IDS, L_FRONT, L_AFTER, L_POLYGONS, L_ROWS, L_BOXES, L_MEASURE = range(9, 18)
L_SIZE, L_MOST, L_FACES = range(18, 21)
LAYOUT = 21


def layout(
    height: int,
    width: int,
    labels: int,
    points: int,
    items: int,
    spheres: int,
    most: int,
    faces: int,
) -> np.ndarray:
    """The layout table (``L_`` columns) of the work array of a frame.

    Args:
        height: Image rows.
        width: Image columns.
        labels: Feature rows (labels ``0 ..``).
        points: Rows of the points table.
        items: Solids (rows of the item table).
        spheres: Spheres.
        most: The most points any polygon of the frame may have.
        faces: The most faces of any solid.

    Returns:
        One row of int64s; the work array needs ``row[L_SIZE]`` of them.
    """
    most = max(most, 2 * CIRCLE_POINTS)
    runs = height * (width // 2 + 2)  # run-length labelling: at most 9 numbers per run
    sizes = [
        (L_IMG, -(-height * width // 8)),
        (L_FEAT, labels * FEATURES),
        (L_CLIP, 3 * points),
        (L_OUTLINE, points),
        (L_OUTLINED, items),
        (L_VISIBLE, items),
        (L_CROSSING, items),
        (L_KEYED, items),
        (L_DIST, items),
        (L_ORDER, items + spheres),
        (L_KEYS, items + spheres),
        (L_IDS, items + spheres),
        (L_FRONT, faces),
        (L_AFTER, most),
        (L_POLYGONS, 4 * most + 4 * (2 * most + 2) + most),
        (L_ROWS, 4 * height),
        (L_BOXES, 4 * labels),
        (L_MEASURE, 9 * runs + height + 2),
    ]
    row = np.zeros((1, LAYOUT), np.int64)
    offset = W_HEADER
    for column, size in sizes:
        row[0, column] = offset
        offset += size
    row[0, L_SIZE], row[0, L_MOST], row[0, L_FACES] = offset, most, faces
    return row


def pack(ints: list[np.ndarray], floats: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Pack 2-D tables into one int64 and one float64 array for :func:`frame`.

    Args:
        ints: The int tables, in the order of the ``T_`` constants.
        floats: The float tables, likewise.

    Returns:
        ``(itab, ftab)``: ``itab`` starts with a header of ``(offset, rows, cols)`` per table
        (int tables index ``itab``, float tables ``ftab``).
    """
    tables = [np.ascontiguousarray(t, np.int64) for t in ints]
    tables += [np.ascontiguousarray(t, np.float64) for t in floats]
    header = np.zeros(3 * len(tables), np.int64)
    offsets = [header.size, 0]
    for k, t in enumerate(tables):
        kind = int(k >= len(ints))
        header[3 * k : 3 * k + 3] = offsets[kind], t.shape[0], t.shape[1]
        offsets[kind] += t.size
    itab = np.concatenate([header] + [t.ravel() for t in tables[: len(ints)]])
    ftab = np.concatenate([np.zeros(0)] + [t.ravel() for t in tables[len(ints) :]])
    return itab, ftab


@numba.njit(cache=True)
def _table(flat, header, k):
    """Table ``k`` of a packed array, as a 2-D view."""
    o, r, c = header[3 * k], header[3 * k + 1], header[3 * k + 2]
    return flat[o : o + r * c].reshape((r, c))


# ---------------------------------------------------------------------------- polygons
@numba.njit(cache=True)
def _hull(px, py, n, hx, hy, order):
    """Convex hull (Andrew's monotone chain) of ``n`` points; writes it, in order, to
    ``hx``/``hy`` (room for ``2 * n + 1`` points) and returns its size.

    Args:
        px: Point x coordinates.
        py: Point y coordinates.
        n: Number of points.
        hx: Hull x coordinates, written.
        hy: Hull y coordinates, written.
        order: Scratch for ``n`` indices.
    """
    for i in range(n):
        order[i] = i
    # Insertion sort by (x, y): linear on nearly sorted input.
    for i in range(1, n):
        o = order[i]
        x, y = px[o], py[o]
        j = i
        while j > 0 and (px[order[j - 1]] > x or (px[order[j - 1]] == x and py[order[j - 1]] > y)):
            order[j] = order[j - 1]
            j -= 1
        order[j] = o
    if n < 3:
        for i in range(n):
            hx[i], hy[i] = px[order[i]], py[order[i]]
        return n
    m = n_lower = 0
    for k in range(2 * n - 1):  # the lower chain left to right, then the upper one back
        i = order[k] if k < n else order[2 * n - 2 - k]
        floor = 2 if k < n else n_lower + 1
        while m >= floor:
            ox, oy = hx[m - 2], hy[m - 2]
            if (hx[m - 1] - ox) * (py[i] - oy) - (hy[m - 1] - oy) * (px[i] - ox) > 0:
                break
            m -= 1
        hx[m], hy[m] = px[i], py[i]
        m += 1
        if k == n - 1:
            n_lower = m
    return m - 1  # the last point repeats the first


@numba.njit(cache=True)
def _spans(px, py, n, height, lo, hi):
    """Row spans of a convex polygon by the pixel-centre rule.

    Row ``r`` is covered when ``ymin <= r < ymax`` (OpenGL's rule for rows); its span runs
    from the left to the right crossing of the outline, written to ``lo[r]``/``hi[r]``.

    Returns:
        The covered rows inside the image, ``(first, after)``; empty when ``first >= after``.
    """
    top, bottom = np.inf, -np.inf
    for i in range(n):
        top, bottom = min(top, py[i]), max(bottom, py[i])
    if n < 2 or not bottom > top:
        return 0, 0
    first = math.ceil(min(max(top, -1.0), height + 1.0))
    after = math.ceil(min(max(bottom, -1.0), height + 1.0))
    first, after = max(first, 0), min(after, height)
    for r in range(first, after):
        lo[r], hi[r] = np.inf, -np.inf
    q = n - 1
    for p in range(n):
        x0, y0, x1, y1 = px[q], py[q], px[p], py[p]
        q = p
        if y0 == y1:
            continue
        a = max(math.ceil(min(max(min(y0, y1), -1.0), height + 1.0)), first)
        b = min(math.ceil(min(max(max(y0, y1), -1.0), height + 1.0)), after)
        slope = (x1 - x0) / (y1 - y0)
        for r in range(a, b):
            x = x0 + (r - y0) * slope
            lo[r], hi[r] = min(lo[r], x), max(hi[r], x)
    return first, after


@numba.njit(cache=True)
def _columns(lo, hi, width):
    """The pixel columns whose centres lie in ``[lo, hi]``, clipped to the image."""
    a = math.ceil(max(lo, -1.0))
    b = math.floor(min(hi, width + 0.0))
    return max(a, 0), min(b, width - 1)


@numba.njit(cache=True)
def _paint(img, label, px, py, n, qx, qy, m, lo, hi, hlo, hhi, box):
    """Colour the pixels whose centres the outline covers and its hole (``m`` points, none
    when ``m < 3``) does not; grow ``box`` (rows, columns: min, max) by them.

    Returns:
        Whether the outline spans a pixel row of the image (it is "drawn").
    """
    height, width = img.shape
    first, after = _spans(px, py, n, height, lo, hi)
    if first >= after:
        return False
    h0, h1 = _spans(qx, qy, m, height, hlo, hhi) if m >= 3 else (0, 0)
    for r in range(first, after):
        a, b = _columns(lo[r], hi[r], width)
        if a > b:
            continue
        ha, hb = _columns(hlo[r], hhi[r], width) if h0 <= r < h1 else (b + 1, b)
        if ha > hb:  # nothing cut on this row
            ha, hb = b + 1, b
        end, begin = min(b, ha - 1), max(a, hb + 1)  # the parts left and right of the cut
        if end >= a:
            img[r, a : end + 1] = label
        if b >= begin:
            img[r, begin : b + 1] = label
        if end >= a or b >= begin:
            box[0], box[1] = min(box[0], r), max(box[1], r)
            box[2], box[3] = min(box[2], a), max(box[3], b)
    return True


@numba.njit(cache=True)
def fill_hull(img, points, label):
    """Colour, with ``label``, the pixels whose centres lie in the convex hull of ``points``
    ((N, 2) pixel coordinates, centres on integers): the fill :func:`frame` uses.

    Returns:
        Whether the hull spans a pixel row of the image.
    """
    n = points.shape[0]
    px, py = np.empty(n + 1), np.empty(n + 1)
    for i in range(n):
        px[i], py[i] = np.float32(points[i, 0]), np.float32(points[i, 1])
    hx, hy = np.empty(2 * n + 2), np.empty(2 * n + 2)
    m = _hull(px, py, n, hx, hy, np.empty(n, np.int64))
    rows = img.shape[0]
    lo, hi = np.empty(rows), np.empty(rows)
    box = np.zeros(4, np.int64)
    return _paint(img, label, hx, hy, m, hx, hy, 0, lo, hi, lo, hi, box)


# ------------------------------------------------------------------------------- spheres
@numba.njit(cache=True)
def _to_camera(px, py, pz, cam, rot):
    """A world point in the camera frame: (x right, y up, z back)."""
    rx, ry, rz = px - cam[0], py - cam[1], pz - cam[2]
    return (
        rx * rot[0] + ry * rot[3] + rz * rot[6],
        rx * rot[1] + ry * rot[4] + rz * rot[7],
        rx * rot[2] + ry * rot[5] + rz * rot[8],
    )


@numba.njit(cache=True)
def _sphere_out_of_view(x, y, depth, radius, camera):
    """Whether a sphere (centre in the camera frame) lies wholly outside the view."""
    if depth + radius < camera[C_NEAR]:
        return True
    # Beyond a side plane through the camera by more than its radius.
    tx, ty = camera[C_TX], camera[C_TY]
    out_x = abs(x) - tx * depth > radius * math.sqrt(1 + tx * tx)
    return out_x or abs(y) - ty * depth > radius * math.sqrt(1 + ty * ty)


@numba.njit(cache=True)
def _sphere_in_front(centre, radius, other, other_radius, cam):
    """Whether a sphere is in front of an upright cylinder, seen from the camera.

    The vertical plane halfway across the gap between them separates them: the one on the
    camera's side is in front.
    """
    ax, ay = other[0] - centre[0], other[1] - centre[1]
    gap = math.hypot(ax, ay)
    if gap == 0.0:
        return False
    split = radius + (gap - radius - other_radius) / 2
    along = ((cam[0] - centre[0]) * ax + (cam[1] - centre[1]) * ay) / gap
    return along < split


@numba.njit(cache=True)
def _project(x, y, z, camera):
    """Pixel coordinates of a camera-frame point in front of the camera, float32-rounded."""
    d = -z
    u = (camera[C_F] * x + camera[C_CX] * d) / d
    v = (-camera[C_F] * y + camera[C_CY] * d) / d
    return np.float64(np.float32(u)), np.float64(np.float32(v))


@numba.njit(cache=True)
def _sphere_outline(x, y, depth, radius, camera, px, py, qx, qy):
    """The image of a sphere: the projection of the circle where sight lines touch it, an
    ellipse (here a polygon on it), into ``px``/``py``; the near plane's cut through the
    sphere, if any, into ``qx``/``qy``.

    Returns:
        ``(n, m, hull)``: outline points (``-1`` when the camera is inside the sphere), cut
        points (0 when uncut), and whether the outline points need their hull (they are in
        order around the ellipse unless the near plane cuts it).
    """
    near = camera[C_NEAR]
    cz = -depth
    dist2 = x * x + y * y + cz * cz
    r2 = radius * radius
    if dist2 <= r2:
        return -1, 0, False
    # An orthonormal pair across the line of sight spans the touching circle.
    d = math.sqrt(dist2)
    ax, ay, az = x / d, y / d, cz / d
    h = math.hypot(ax, az)  # e1 = axis x (0, 1, 0), normalised; never zero in view
    e1x, e1z = -az / h, ax / h
    e2x, e2y, e2z = ay * e1z, az * e1x - ax * e1z, -ay * e1x
    shrink = 1.0 - r2 / dist2
    rho = camera[C_SPHERE_SCALE] * radius * math.sqrt(shrink)
    gap = depth - near  # how far the centre lies beyond the near plane
    disc = math.sqrt(max(r2 - gap * gap, 0.0))
    n = m = 0
    e1x, e1z, e2x, e2y, e2z = e1x * rho, e1z * rho, e2x * rho, e2y * rho, e2z * rho
    for k in range(CIRCLE_POINTS):
        c, s = _COS[k], _SIN[k]
        rx = (c * e1x + s * e2x) + x * shrink
        ry = (c * 0.0 + s * e2y) + y * shrink
        rz = (c * e1z + s * e2z) + cz * shrink
        if gap >= radius or -rz >= near:
            px[n], py[n] = _project(rx, ry, rz, camera)
            n += 1
        if gap < radius:  # the near plane cuts a disc off the sphere's front
            qx[m], qy[m] = _project(x + disc * _COS[k], y + disc * _SIN[k], -near, camera)
            m += 1
    if m and n < CIRCLE_POINTS:
        # Part of the touching circle is cut off too: the disc's rim closes the outline.
        for k in range(m):
            px[n + k], py[n + k] = qx[k], qy[k]
        n += m
    return n, m, gap < radius


# ----------------------------------------------------------------------------- measuring
@numba.njit(cache=True)
def _find(parent, i):
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


@numba.njit(cache=True)
def _measure(img, label, box, settings, work, out):
    """One label's blob features, as :func:`modsoccer.vision.blob_from_mask` measures them.

    Connected components are found on runs: the label's runs of pixels on each row of
    ``box``, joined by union-find where they touch a run on the row above (8-connected).
    Pieces under ``min_component_area`` are dropped; the rest make the blob. Sums run in the
    order and the frame OpenCV's block-based labelling uses (pieces by their first 2 x 2
    block, coordinates from the mask's bounding rectangle), so that centroids agree to the bit.

    Args:
        img: The label image.
        label: The label to measure.
        box: Rows and columns (min, max) that hold all its pixels.
        settings: The settings table (vision's limits).
        work: Scratch, at least ``9 * H * (W // 2 + 2) + H + 2`` int64s for an (H, W) image.
        out: The feature row (``O_`` columns) to write.
    """
    r0, r1, c0, c1 = box[0], box[1], box[2], box[3]
    out[O_SEEN] = 0.0
    if r0 > r1:
        return
    width = img.shape[1]
    cap = (r1 - r0 + 1) * ((c1 - c0 + 2) // 2 + 1)
    row, start, end, parent = (
        work[:cap],
        work[cap : 2 * cap],
        work[2 * cap : 3 * cap],
        work[3 * cap : 4 * cap],
    )
    area, sumx, sumy, key = (
        work[4 * cap : 5 * cap],
        work[5 * cap : 6 * cap],
        work[6 * cap : 7 * cap],
        work[7 * cap : 8 * cap],
    )
    first = work[8 * cap : 8 * cap + r1 - r0 + 2]  # each row's first run
    n = 0
    pattern = np.uint64(label) * _LANES
    words = img.view(np.uint64) if width % 8 == 0 else np.empty((0, 0), np.uint64)
    for r in range(r0, r1 + 1):
        first[r - r0] = n
        pixels = img[r]
        inside = False
        s = 0
        if words.shape[0]:
            # Eight pixels at a time: a word wholly in the label, or wholly out of it, needs
            # no look at its bytes (the label pixels are the zero bytes of ``word ^ pattern``).
            line = words[r]
            for w in range(c0 >> 3, (c1 >> 3) + 1):
                x = line[w] ^ pattern
                if x == 0:
                    if not inside:
                        s, inside = 8 * w, True
                    continue
                if (x - _LANES) & ~x & _HIGH == 0:
                    if inside:
                        row[n], start[n], end[n], parent[n] = r, s, 8 * w - 1, n
                        n += 1
                        inside = False
                    continue
                for c in range(8 * w, 8 * w + 8):
                    if pixels[c] == label:
                        if not inside:
                            s, inside = c, True
                    elif inside:
                        row[n], start[n], end[n], parent[n] = r, s, c - 1, n
                        n += 1
                        inside = False
            if inside:
                row[n], start[n], end[n], parent[n] = r, s, 8 * (c1 >> 3) + 7, n
                n += 1
            continue
        c = c0
        while c <= c1:
            if pixels[c] == label:
                s = c
                while c < c1 and pixels[c + 1] == label:
                    c += 1
                row[n], start[n], end[n], parent[n] = r, s, c, n
                n += 1
            c += 1
    first[r1 - r0 + 1] = n
    if n == 0:
        return
    for r in range(r0 + 1, r1 + 1):  # join runs that touch a run on the row above
        j, above_end = first[r - r0 - 1], first[r - r0]
        for i in range(first[r - r0], first[r - r0 + 1]):
            while j < above_end and end[j] < start[i] - 1:
                j += 1
            k = j
            while k < above_end and start[k] <= end[i] + 1:
                a, b = _find(parent, i), _find(parent, k)
                parent[max(a, b)] = min(a, b)  # the root is a piece's first run
                k += 1
    ox, oy = c1, row[0]
    for i in range(n):
        ox = min(ox, start[i])
    pieces = 0
    for i in range(n):
        root = _find(parent, i)
        parent[i] = root
        length = end[i] - start[i] + 1
        block = ((row[i] - oy) // 2) * width + (start[i] - ox) // 2
        if root == i:
            area[i], sumx[i], sumy[i], key[i] = 0, 0, 0, block
            pieces += 1
        area[root] += length
        sumx[root] += (start[i] + end[i] - 2 * ox) * length // 2
        sumy[root] += (row[i] - oy) * length
        key[root] = min(key[root], block)
    # Kept pieces, in OpenCV's label order.
    kept = work[8 * cap + r1 - r0 + 2 : 8 * cap + r1 - r0 + 2 + pieces]
    count = total = 0
    for i in range(n):
        if parent[i] == i and area[i] >= settings[S_MIN_COMPONENT]:
            j = count
            while j > 0 and key[kept[j - 1]] > key[i]:
                kept[j] = kept[j - 1]
                j -= 1
            kept[j] = i
            count += 1
            total += area[i]
    if count == 0 or total < settings[S_MIN_BLOB]:
        return
    cx = cy = 0.0
    x0, y0, x1, y1 = width, img.shape[0], -1, -1
    for t in range(count):
        p = kept[t]
        a = float(area[p])
        cx += (sumx[p] / a + ox) * a
        cy += (sumy[p] / a + oy) * a
    for i in range(n):
        if area[parent[i]] >= settings[S_MIN_COMPONENT]:
            x0, x1 = min(x0, start[i]), max(x1, end[i])
            y0, y1 = min(y0, row[i]), max(y1, row[i])
    w = x1 - x0 + 1
    k = min(settings[S_EDGE_COLUMNS], w)
    # Vertical extents of the kept pieces within the k edge columns on either side.
    lt, lb, rt, rb = y1 + 1, y0 - 1, y1 + 1, y0 - 1
    for i in range(n):
        if area[parent[i]] < settings[S_MIN_COMPONENT]:
            continue
        if start[i] <= x0 + k - 1:
            lt, lb = min(lt, row[i]), max(lb, row[i])
        if end[i] >= x1 - k + 1:
            rt, rb = min(rt, row[i]), max(rb, row[i])
    out[O_SEEN] = 1.0
    out[O_CX], out[O_CY], out[O_AREA] = cx / total, cy / total, float(total)
    out[O_X], out[O_Y], out[O_W], out[O_H] = x0, y0, w, y1 - y0 + 1
    out[O_LEFT] = max(lb - lt + 1, 0)
    out[O_RIGHT] = max(rb - rt + 1, 0)


# --------------------------------------------------------------------------------- frame
@numba.njit(cache=True)
def _distance(rx, ry, rz, mat, size, cylinder):
    """Distance from a point (``r``, relative to a solid's centre) to a box or an upright
    cylinder, in the solid's frame.
    """
    lx = abs(rx * mat[0] + ry * mat[3] + rz * mat[6])
    ly = abs(rx * mat[1] + ry * mat[4] + rz * mat[7])
    lz = abs(rx * mat[2] + ry * mat[5] + rz * mat[8])
    if cylinder:
        dr = max(math.sqrt(lx * lx + ly * ly) - size[0], 0.0)
        dz = max(lz - size[1], 0.0)
        return math.sqrt(dr * dr + dz * dz)
    dx, dy, dz = max(lx - size[0], 0.0), max(ly - size[1], 0.0), max(lz - size[2], 0.0)
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@numba.njit(cache=True)
def _silhouette(i, items, edges, faces_f, eye, front, after, out):
    """The outline of a convex solid seen from ``eye`` (in the solid's frame): the loop of its
    edges between a face turned towards the eye and one turned away, as vertex indices.

    Its vertices, projected, are the corners of the convex hull of all projected vertices
    when the whole solid lies in front of the camera, in order around it: no hull to build,
    and only these vertices to project.

    Args:
        i: The item (row of ``items``).
        items: The item table.
        edges: The edge table: ``(a, b, left face, right face)``, ``a`` to ``b`` running
            anticlockwise round the left face seen from outside.
        faces_f: Face planes, ``(normal, offset)``: outward normals.
        eye: The camera's position in the solid's frame.
        front: Scratch, a flag per face.
        after: Scratch, the next vertex along the outline, per vertex.
        out: The outline's vertex indices (into the solid's points), written.

    Returns:
        The number of outline vertices, or 0 when the edges do not close one loop (the eye
        inside the solid or on its boundary).
    """
    f0 = items[i, I_FACES]
    for k in range(items[i, I_NFACES]):
        nx, ny, nz, offset = (
            faces_f[f0 + k, 0],
            faces_f[f0 + k, 1],
            faces_f[f0 + k, 2],
            faces_f[f0 + k, 3],
        )
        front[k] = nx * eye[0] + ny * eye[1] + nz * eye[2] > offset
    count, first = 0, -1
    e0 = items[i, I_EDGES]
    for e in range(e0, e0 + items[i, I_NEDGES]):
        left, right = front[edges[e, 2] - f0], front[edges[e, 3] - f0]
        if left != right:
            # Seen from outside the faces turned towards the eye, the loop runs anticlockwise.
            a, b = (edges[e, 0], edges[e, 1]) if left else (edges[e, 1], edges[e, 0])
            after[a] = b
            first = a
            count += 1
    if count < 3:
        return 0
    v = first
    for t in range(count):
        out[t] = v
        v = after[v]
        if v == first:
            return count if t == count - 1 else 0
    return 0


@numba.njit(cache=True)
def _body_point(p0, p1, p2, bm, bo):
    """A point in a body's frame, in the world frame."""
    return (
        bm[0] * p0 + bm[1] * p1 + bm[2] * p2 + bo[0],
        bm[3] * p0 + bm[4] * p1 + bm[5] * p2 + bo[1],
        bm[6] * p0 + bm[7] * p1 + bm[8] * p2 + bo[2],
    )


@numba.njit(cache=True)
def _block_table(block, offset, rows, cols):
    """An mjData array, as a 2-D view of the block that holds it."""
    return block[offset : offset + rows * cols].reshape((rows, cols))


@numba.njit(cache=True)
def frame(block, itab, ftab, work):
    """Rasterise one frame's label image and measure each class.

    Args:
        block: The ``mjData`` arrays the frame reads (``xpos``, ``xmat``, ``geom_xpos``,
            ``geom_xmat``, ``cam_xpos``, ``cam_xmat``), each at the offset that ``work``'s
            header gives: one contiguous span of mjData's buffer, so one argument.
        itab: Packed int tables (:func:`pack`).
        ftab: Packed float tables.
        work: int64 scratch, laid out by the layout table (:func:`layout`): its header, the
            (H, W) uint8 label image and the (labels, FEATURES) float64 feature rows (per
            label, whether an outline was drawn and the blob's features), which the caller
            reads, then the frame's buffers, so that a frame allocates nothing.
    """
    items = _table(itab, itab, T_ITEMS)
    edges = _table(itab, itab, T_EDGES)
    pairs = _table(itab, itab, T_PAIRS)
    spheres = _table(itab, itab, T_SPHERES)
    settings = _table(itab, itab, T_SETTINGS)[0]
    lay = _table(itab, itab, T_LAYOUT)[0]
    items_f = _table(ftab, itab, T_ITEMS_F)
    points = _table(ftab, itab, T_POINTS)
    pairs_f = _table(ftab, itab, T_PAIRS_F)
    spheres_f = _table(ftab, itab, T_SPHERES_F)
    camera = _table(ftab, itab, T_CAMERA)[0]
    faces_f = _table(ftab, itab, T_FACES_F)
    n_bodies, n_geoms, n_cams = settings[S_BODIES], settings[S_GEOMS], settings[S_CAMERAS]
    xpos = _block_table(block, work[W_XPOS], n_bodies, 3)
    xmat = _block_table(block, work[W_XMAT], n_bodies, 9)
    geom_xpos = _block_table(block, work[W_GEOM_XPOS], n_geoms, 3)
    geom_xmat = _block_table(block, work[W_GEOM_XMAT], n_geoms, 9)
    cam_xpos = _block_table(block, work[W_CAM_XPOS], n_cams, 3)
    cam_xmat = _block_table(block, work[W_CAM_XMAT], n_cams, 9)

    height, width, labels = settings[S_HEIGHT], settings[S_WIDTH], settings[S_CLASSES] + 2
    n_items, n_spheres, n_points = items.shape[0], spheres.shape[0], points.shape[0]
    most, n_faces = lay[L_MOST], lay[L_FACES]
    img = work[lay[L_IMG] : lay[L_IMG] + lay[L_FEAT] - lay[L_IMG]].view(np.uint8)
    img = img[: height * width].reshape((height, width))
    feat = work[lay[L_FEAT] : lay[L_FEAT] + labels * FEATURES].view(np.float64)
    feat = feat.reshape((labels, FEATURES))
    clip = work[lay[L_CLIP] : lay[L_CLIP] + 3 * n_points].view(np.float64)
    clip = clip.reshape((n_points, 3))
    outline = work[lay[L_OUTLINE] : lay[L_OUTLINE] + n_points]
    outlined = work[lay[L_OUTLINED] : lay[L_OUTLINED] + n_items]
    visible = work[lay[L_VISIBLE] : lay[L_VISIBLE] + n_items]
    crossing = work[lay[L_CROSSING] : lay[L_CROSSING] + n_items]
    keyed = work[lay[L_KEYED] : lay[L_KEYED] + n_items]
    dist = work[lay[L_DIST] : lay[L_DIST] + n_items].view(np.float64)
    n_all = n_items + n_spheres
    order = work[lay[L_ORDER] : lay[L_ORDER] + n_all]  # items; -1 - k for sphere k
    keys = work[lay[L_KEYS] : lay[L_KEYS] + n_all].view(np.float64)
    ids = work[lay[L_IDS] : lay[L_IDS] + n_all]
    front = work[lay[L_FRONT] : lay[L_FRONT] + n_faces]
    after = work[lay[L_AFTER] : lay[L_AFTER] + most]
    o = lay[L_POLYGONS]
    px, py = work[o : o + most].view(np.float64), work[o + most : o + 2 * most].view(np.float64)
    qx = work[o + 2 * most : o + 3 * most].view(np.float64)
    qy = work[o + 3 * most : o + 4 * most].view(np.float64)
    o, big = o + 4 * most, 2 * most + 2
    ox, oy = work[o : o + big].view(np.float64), work[o + big : o + 2 * big].view(np.float64)
    hx = work[o + 2 * big : o + 3 * big].view(np.float64)
    hy = work[o + 3 * big : o + 4 * big].view(np.float64)
    sort = work[o + 4 * big : o + 4 * big + most]
    o = lay[L_ROWS]
    lo, hi = (
        work[o : o + height].view(np.float64),
        work[o + height : o + 2 * height].view(np.float64),
    )
    hlo = work[o + 2 * height : o + 3 * height].view(np.float64)
    hhi = work[o + 3 * height : o + 4 * height].view(np.float64)
    boxes = work[lay[L_BOXES] : lay[L_BOXES] + 4 * labels].reshape((labels, 4))
    scratch = work[lay[L_MEASURE] :]

    cam, rot = cam_xpos[settings[S_CAMERA]], cam_xmat[settings[S_CAMERA]]
    f, near, tx, ty = camera[C_F], camera[C_NEAR], camera[C_TX], camera[C_TY]
    side_x, side_y = math.sqrt(1 + tx * tx), math.sqrt(1 + ty * ty)
    img[:] = 0
    feat[:] = 0.0

    # Each solid's vertices to homogeneous pixel coordinates (u * d, v * d, d). Out of view:
    # all its vertices beyond one side plane of the view, or before the near plane. Crossing:
    # some vertex lies before the near plane. A bounding sphere settles most solids: wholly
    # out of view, or wholly in front of the near plane, when only the outline's vertices
    # matter (the hull's corners, hence also what decides the side planes).
    for i in range(n_items):
        visible[i], crossing[i], outlined[i] = False, False, 0
        body = items[i, I_BODY]
        c0, c1, c2 = items_f[i, F_CENTRE], items_f[i, F_CENTRE + 1], items_f[i, F_CENTRE + 2]
        if body >= 0:  # moving: its points are in its body's frame
            bm, bo = xmat[body], xpos[body]
            c0, c1, c2 = _body_point(c0, c1, c2, bm, bo)
        x, y, z = _to_camera(c0, c1, c2, cam, rot)
        d, radius = -z, items_f[i, F_RADIUS]
        if (
            d + radius < near
            or x + tx * d + radius * side_x < 0
            or tx * d - x + radius * side_x < 0
            or y + ty * d + radius * side_y < 0
            or ty * d - y + radius * side_y < 0
        ):
            continue
        s, count = items[i, I_START], items[i, I_COUNT]
        whole = d - radius >= near and items[i, I_NFACES] > 0
        if items[i, I_NFACES] > 0:
            rx, ry, rz = cam[0], cam[1], cam[2]
            if body >= 0:  # the eye in the body's frame
                bm, bo = xmat[body], xpos[body]
                rx, ry, rz = rx - bo[0], ry - bo[1], rz - bo[2]
                rx, ry, rz = (
                    bm[0] * rx + bm[3] * ry + bm[6] * rz,
                    bm[1] * rx + bm[4] * ry + bm[7] * rz,
                    bm[2] * rx + bm[5] * ry + bm[8] * rz,
                )
            eye = (rx, ry, rz)
            outlined[i] = _silhouette(i, items, edges, faces_f, eye, front, after, outline[s:])
            whole = whole and outlined[i] > 0
        left = right = up = down = deep = -np.inf
        n = outlined[i] if whole else count
        for t in range(n):
            j = s + outline[s + t] if whole else s + t
            p0, p1, p2 = points[j, 0], points[j, 1], points[j, 2]
            if body >= 0:
                p0, p1, p2 = _body_point(p0, p1, p2, xmat[body], xpos[body])
            x, y, z = _to_camera(p0, p1, p2, cam, rot)
            d = -z
            clip[j, 0] = f * x + camera[C_CX] * d
            clip[j, 1] = -f * y + camera[C_CY] * d
            clip[j, 2] = d
            left, right = max(left, x + tx * d), max(right, tx * d - x)
            up, down = max(up, y + ty * d), max(down, ty * d - y)
            deep = max(deep, d - near)
            crossing[i] |= d < near
        visible[i] = min(min(left, right), min(min(up, down), deep)) >= 0

    # Painting order: paint on the ground first, then the rest far to near by the distance
    # from the camera to their nearest point.
    n_order = 0
    for i in range(n_items):
        if visible[i] and items[i, I_GROUND]:
            order[n_order] = i
            n_order += 1
    n_keys = 0
    for i in range(n_items):
        keyed[i] = False
        if not visible[i] or items[i, I_GROUND]:
            continue
        g = items[i, I_GEOM]
        static = items[i, I_BODY] < 0
        pos = items_f[i, F_POS : F_POS + 3] if static else geom_xpos[g]
        mat = items_f[i, F_MAT : F_MAT + 9] if static else geom_xmat[g]
        size = items_f[i, F_SIZE : F_SIZE + 3]
        rx, ry, rz = cam[0] - pos[0], cam[1] - pos[1], cam[2] - pos[2]
        dist[i] = _distance(rx, ry, rz, mat, size, items[i, I_CYLINDER] != 0)
        keyed[i] = True
        ids[n_keys] = i
        n_keys += 1
    # Solids of one body: the plane between them, fixed in the body, says which is nearer.
    for q in range(pairs.shape[0]):
        body, a, b = pairs[q, 0], pairs[q, 1], pairs[q, 2]
        if not (keyed[a] and keyed[b]):
            continue
        rx, ry, rz = cam[0] - xpos[body, 0], cam[1] - xpos[body, 1], cam[2] - xpos[body, 2]
        bm = xmat[body]
        side = (
            pairs_f[q, 0] * (rx * bm[0] + ry * bm[3] + rz * bm[6])
            + pairs_f[q, 1] * (rx * bm[1] + ry * bm[4] + rz * bm[7])
            + pairs_f[q, 2] * (rx * bm[2] + ry * bm[5] + rz * bm[8])
        )
        nearer, farther = (b, a) if side > pairs_f[q, 3] else (a, b)
        if dist[nearer] >= dist[farther]:
            dist[nearer] = dist[farther] - 1e-9
    for t in range(n_keys):
        keys[t] = dist[ids[t]]
    for k in range(n_spheres):
        centre, radius = geom_xpos[spheres[k, 0]], spheres_f[k, 0]
        x, y, z = _to_camera(centre[0], centre[1], centre[2], cam, rot)
        if _sphere_out_of_view(x, y, -z, radius, camera):
            continue
        dx, dy, dz = cam[0] - centre[0], cam[1] - centre[1], cam[2] - centre[2]
        d = math.sqrt(dx * dx + dy * dy + dz * dz) - radius
        # Nearest-point distances can misorder a ball and the keeper seen side by side; the
        # vertical plane halfway across the gap between them cannot.
        for t in range(n_keys):
            i = ids[t]
            if i >= 0 and items[i, I_UPRIGHT]:
                other = geom_xpos[items[i, I_GEOM]]
                if _sphere_in_front(centre, radius, other, items_f[i, F_SIZE], cam):
                    d = min(d, keys[t] - 1e-9)
                else:
                    d = max(d, keys[t] + 1e-9)
        keys[n_keys], ids[n_keys] = d, -1 - k
        n_keys += 1
    for t in range(1, n_keys):  # far to near; ties: the higher id first
        kt, it = keys[t], ids[t]
        j = t
        while j > 0 and (keys[j - 1] < kt or (keys[j - 1] == kt and ids[j - 1] < it)):
            keys[j], ids[j] = keys[j - 1], ids[j - 1]
            j -= 1
        keys[j], ids[j] = kt, it
    for t in range(n_keys):
        order[n_order + t] = ids[t]
    n_order += n_keys

    # Fill, far to near: each outline's covered pixels take its label.
    boxes[:, 0], boxes[:, 1], boxes[:, 2], boxes[:, 3] = height, -1, width, -1
    for t in range(n_order):
        index = order[t]
        m = 0  # hole points
        if index < 0:
            k = -1 - index
            label = spheres[k, 1]
            c = geom_xpos[spheres[k, 0]]
            x, y, z = _to_camera(c[0], c[1], c[2], cam, rot)
            n, m, hull = _sphere_outline(x, y, -z, spheres_f[k, 0], camera, px, py, qx, qy)
            if n < 0:
                continue
        else:
            label = items[index, I_LABEL]
            s, count = items[index, I_START], items[index, I_COUNT]
            ground = items[index, I_GROUND] != 0
            n = 0
            if not crossing[index]:
                # A solid's outline, or paint on the ground (a face): polygons in order.
                k = outlined[index]
                for t in range(k if k else count):
                    j = s + outline[s + t] if k else s + t
                    px[n] = np.float32(clip[j, 0] / clip[j, 2])
                    py[n] = np.float32(clip[j, 1] / clip[j, 2])
                    n += 1
                # No outline (the kernel found no loop): the hull of all the vertices.
                hull = not ground and not k
            elif ground:
                # Paint under the car: its part in front of the near plane, clipped edge by
                # edge. The cut itself lies on the ground far below the view.
                q = s + count - 1
                for j in range(s, s + count):
                    if (clip[j, 2] >= near) != (clip[q, 2] >= near):
                        r = (clip[q, 2] - near) / (clip[q, 2] - clip[j, 2])
                        px[n] = np.float32((clip[q, 0] + r * (clip[j, 0] - clip[q, 0])) / near)
                        py[n] = np.float32((clip[q, 1] + r * (clip[j, 1] - clip[q, 1])) / near)
                        n += 1
                    if clip[j, 2] >= near:
                        px[n] = np.float32(clip[j, 0] / clip[j, 2])
                        py[n] = np.float32(clip[j, 1] / clip[j, 2])
                        n += 1
                    q = j
                if n < 3:
                    continue
                hull = True
            else:
                # A solid through the near plane: the hull of its vertices in front and of
                # the points where its edges cross the plane, which also span the cut. The
                # renderer draws no back faces: one sees through the cut.
                for j in range(s, s + count):
                    if clip[j, 2] >= near:
                        px[n] = np.float32(clip[j, 0] / clip[j, 2])
                        py[n] = np.float32(clip[j, 1] / clip[j, 2])
                        n += 1
                if n == 0:
                    continue
                e0 = items[index, I_EDGES]
                for e in range(e0, e0 + items[index, I_NEDGES]):
                    a, b = s + edges[e, 0], s + edges[e, 1]
                    if (clip[a, 2] < near) != (clip[b, 2] < near):
                        r = (clip[a, 2] - near) / (clip[a, 2] - clip[b, 2])
                        qx[m] = np.float32((clip[a, 0] + r * (clip[b, 0] - clip[a, 0])) / near)
                        qy[m] = np.float32((clip[a, 1] + r * (clip[b, 1] - clip[a, 1])) / near)
                        px[n], py[n] = qx[m], qy[m]
                        n += 1
                        m += 1
                hull = True
        if hull:
            n = _hull(px, py, n, ox, oy, sort)
        else:
            ox[:n] = px[:n]
            oy[:n] = py[:n]
        if m >= 3:
            m = _hull(qx, qy, m, hx, hy, sort)
        box = boxes[label]
        if _paint(img, label, ox, oy, n, hx, hy, m, lo, hi, hlo, hhi, box):
            feat[label, O_DRAWN] = 1.0

    for label in range(1, settings[S_CLASSES] + 1):
        _measure(img, label, boxes[label], settings, scratch, feat[label])
