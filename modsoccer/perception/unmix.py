"""The goal's edge re-drawn by colour unmixing (issue 24): a camera-side estimate of its
silhouette where JPEG's chroma bleed blurs it.

The goal's state reads the heights of its outermost two columns (its orientation), and under
``lab`` a slanted side moved by one pixel of chroma bleed changes them by five or six rows.
A thresholded mask cannot place that edge: the goal's blue and the walls' grey have equal luma,
so all that is left of the edge is chroma at half the resolution, which 4:2:0 subsampling
averages over 2 x 2 blocks and the decoder interpolates linearly between them. That is a
symmetric smoothing of the rendered (binary) silhouette, so a pixel lies inside the silhouette
where its blue *share* is at least a half: the share ``a`` of the pixel ``p`` as a mix
``a g + (1 - a) b`` of the goal's colour ``g`` near it and a background colour ``b`` near it.

:func:`refine` re-decides the pixels of the mask's boundary band (one pixel either side) so:
``g`` is the mean colour of the mask's interior (eroded 3 x 3) over a 7 x 7 window, ``b``
whichever pixel outside the mask (dilated 3 x 3) within 3 pixels explains ``p`` best as such a
mix (the least residual; a mean over the window would mix wall, carpet and lines). Where no
background pixel is near, or it is too like the goal to tell (squared distance under 100), the
mask's own pixel stays. On flat, exact colours every share is 0 or 1, so a clean frame's mask
is returned unchanged (tests hold this).
"""

from __future__ import annotations

import cv2
import numba
import numpy as np

WINDOW = 7  # the goal's local mean colour: over this square of interior pixels
REACH = 3  # background candidates: outside pixels within this many rows and columns
MIN_CONTRAST = 100.0  # squared RGB distance of goal and background below which none is told
_KERNEL = np.ones((3, 3), np.uint8)


@numba.njit(cache=True)
def _shares(image, goal, band, outside, reach, min_contrast, out, share_out):
    """Decide each band pixel of ``out`` by its goal share against its best background, and
    write that share to ``share_out`` (left as it is where no background tells one).
    """
    height, width = out.shape
    for y in range(height):
        for x in range(width):
            if not band[y, x]:
                continue
            p0, p1, p2 = float(image[y, x, 0]), float(image[y, x, 1]), float(image[y, x, 2])
            g0, g1, g2 = goal[y, x, 0], goal[y, x, 1], goal[y, x, 2]
            best, share = np.inf, -1.0
            for yy in range(max(y - reach, 0), min(y + reach + 1, height)):
                for xx in range(max(x - reach, 0), min(x + reach + 1, width)):
                    if not outside[yy, xx]:
                        continue
                    b0, b1, b2 = (
                        float(image[yy, xx, 0]),
                        float(image[yy, xx, 1]),
                        float(image[yy, xx, 2]),
                    )
                    d0, d1, d2 = g0 - b0, g1 - b1, g2 - b2
                    dd = d0 * d0 + d1 * d1 + d2 * d2
                    if dd <= min_contrast:
                        continue
                    a = ((p0 - b0) * d0 + (p1 - b1) * d1 + (p2 - b2) * d2) / dd
                    a = min(max(a, 0.0), 1.0)
                    e0, e1, e2 = p0 - b0 - a * d0, p1 - b1 - a * d1, p2 - b2 - a * d2
                    res = e0 * e0 + e1 * e1 + e2 * e2
                    if res < best:
                        best, share = res, a
            if share >= 0.0:
                out[y, x] = 255 if share >= 0.5 else 0
                share_out[y, x] = share


def refine(image: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The goal's uint8 (0/255) mask with its boundary band re-decided by goal share.

    Args:
        image: The (H, W, 3) uint8 RGB frame.
        mask: The goal's (H, W) uint8 mask, nonzero = goal.

    Returns:
        A new uint8 mask (0/255); ``mask`` itself where it is empty.
    """
    return refine_with_shares(image, mask)[0]


def refine_with_shares(image: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`refine`'s mask, and the goal share map it was decided by.

    Args:
        image: The (H, W, 3) uint8 RGB frame.
        mask: The goal's (H, W) uint8 mask, nonzero = goal.

    Returns:
        ``(mask, shares)``: the refined uint8 mask (``mask`` itself where it is empty) and an
        (H, W) float32 map, each band pixel's goal share in [0, 1] where a background told
        one, elsewhere 1 inside the refined mask and 0 outside.
    """
    x, y, w, h = cv2.boundingRect(mask)
    if w == 0:
        return mask, np.zeros(mask.shape, np.float32)
    # Only the mask's surroundings: every window a band pixel reads lies within this margin.
    margin = WINDOW // 2 + REACH + 1
    height, width = mask.shape
    x0, y0 = max(x - margin, 0), max(y - margin, 0)
    x1, y1 = min(x + w + margin, width), min(y + h + margin, height)
    crop = image[y0:y1, x0:x1]
    m = (mask[y0:y1, x0:x1] > 0).astype(np.uint8)
    eroded, dilated = cv2.erode(m, _KERNEL), cv2.dilate(m, _KERNEL)
    inside = eroded.astype(np.float32)
    size = (WINDOW, WINDOW)
    weight = cv2.boxFilter(inside, -1, size, normalize=False)
    goal = cv2.boxFilter(crop.astype(np.float32) * inside[..., None], -1, size, normalize=False)
    goal /= np.maximum(weight, 1e-6)[..., None]
    band = (dilated > eroded) & (weight > 0)
    part = m * np.uint8(255)
    share = m.astype(np.float32)
    _shares(crop, goal, band, dilated == 0, REACH, MIN_CONTRAST, part, share)
    out = np.zeros_like(mask)
    out[y0:y1, x0:x1] = part
    shares = np.zeros(mask.shape, np.float32)
    shares[y0:y1, x0:x1] = share
    return out, shares
