"""The goal's blob from its pose fitted to the image (issue 24): an experiment, measured
below the mask's blob and so off by default (``--fit-goal``; docs/decisions.md, "Remedy (a):
the goal's pose fitted to the image").

The goal's state reads its area and the heights of its outermost two columns, and those heights
are ill-conditioned: where a slanted side crosses a column, a quarter-pixel error in the edge
changes the column's extent by several rows, and JPEG's chroma bleed and blur move the edge by
that much. The goal is fixed in the world, so what the image must tell is where the camera
stands: its position on the carpet and its yaw, and its tilt and roll (the profile tilts it;
the car rolls as it turns); its height and field of view are the model's nominal ones.
:class:`GoalFit` finds that pose by Levenberg-Marquardt between an anti-aliased silhouette of
the goal's boxes (each box cut by the near plane and its projected hull drawn, a pixel's
coverage ``0.5 + d`` at signed distance ``d`` from the outline, clipped to [0, 1]) and the
goal share map colour unmixing gives (:mod:`unmix`), pixels the ball, the keeper or its black
wheels may hide left out. The blob is then measured, with vision's measurement, on the goal
drawn at that pose by the projected path's own rasteriser
(:class:`~modsoccer.perception.projection.Projector`, the goal alone), less the pixels of the
ball and keeper, and less those inside the silhouette near them that do not show the goal.

Each frame's fit starts from the previous frame's pose and from the best few of a coarse grid
of poses round the goal, each turned to centre it where the blob is; the least cost wins. The
mask's blob is kept where the fitted silhouette's overlap with the observed mask is under
:data:`MIN_IOU`, where the goal is small (:data:`MIN_AREA`), and on flat colours, where the
mask is the silhouette (:func:`binary`).

Why it measured below the mask: at 128 x 112 the goal's silhouette is nearly the same from
poses far apart (fits of equal cost 0.5-1.5 m from the camera), and those poses differ exactly
in the outer columns' extents; started at the true pose with the true camera the fit still
loses 3-4 points of the true pose's raster.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from types import SimpleNamespace

import cv2
import mujoco
import numba
import numpy as np

from modsoccer.perception import vision
from modsoccer.perception.percept import Blob
from modsoccer.perception.projection import LABELS, Projector

MIXED = 30  # share-map pixels strictly between 0.1 and 0.9 that tell a camera's blur
MIN_IOU = 0.8  # fitted silhouette against the observed mask, unoccluded pixels
MIN_AREA = 40  # pixels: a smaller goal's sides are too short to fit
FINE_RAMP = 1.0  # the second pass's
RAMP = 2.5  # the first pass's edge ramp (pixels): a wider basin
ITERATIONS = 12  # Levenberg-Marquardt steps a pass
BLACK = 50  # brightest channel below this: the keeper's black wheels, not the field
MARGIN = 8  # pixels round the blob's box that the fit reads
STARTS = 3  # grid poses the fit starts from, besides the previous frame's
MIN_AHEAD = -0.1  # m: the camera stands no further behind the goal's centre (in its mouth)
# Finite-difference steps of x, y (m), yaw, tilt and roll (rad): about a quarter pixel at 2 m.
STEPS = np.array([0.005, 0.005, 0.002, 0.002, 0.002])
TILT_PRIOR = math.radians(2.0)  # the profiles' tilt is nominal within a few degrees
ROLL_PRIOR = math.radians(0.5)  # the car rolls a few tenths of a degree as it turns


@numba.njit(cache=True)
def _hull(points):
    """Indices of the convex hull of (n, 2) points, anticlockwise in (u, v) (Andrew's chain)."""
    n = points.shape[0]
    order = np.argsort(points[:, 0] * 1e6 + points[:, 1])
    hull = np.empty(2 * n, np.int64)
    k = 0
    for rnd in range(2):
        start = k
        for j in range(n):
            i = order[j] if rnd == 0 else order[n - 1 - j]
            while k >= start + 2:
                a, b = hull[k - 2], hull[k - 1]
                cross = (points[b, 0] - points[a, 0]) * (points[i, 1] - points[a, 1]) - (
                    points[b, 1] - points[a, 1]
                ) * (points[i, 0] - points[a, 0])
                if cross > 0:
                    break
                k -= 1
            hull[k] = i
            k += 1
        k -= 1  # the last point of a half is the first of the next
    return hull[:k]


@numba.njit(cache=True)
def _coverage(params, corners, camera, x0, y0, ramp, out):
    """Anti-aliased coverage of the goal's boxes seen from ``params`` into ``out`` (the crop
    at ``(x0, y0)``), each box cut by the near plane; always True.

    Args:
        params: Camera x, y (m), yaw, tilt (rad).
        corners: (boxes, 8, 3) world corners.
        camera: Height, focal length, principal point (cx, cy), near plane.
        x0: The crop's first column.
        y0: Its first row.
        ramp: Pixels over which coverage rises from 0 to 1 across an edge.
        out: (h, w) float64 coverage.
    """
    px, py, yaw, tilt = params[0], params[1], params[2], params[3]
    z, f, cx, cy, near = camera[0], camera[1], camera[2], camera[3], camera[4]
    cs, sn, ct, st = math.cos(yaw), math.sin(yaw), math.cos(tilt), math.sin(tilt)
    # Camera axes in the world: x right, y up, looking down -z (MuJoCo's).
    xc = (sn, -cs, 0.0)
    yc = (st * cs, st * sn, ct)
    zc = (
        xc[1] * yc[2] - xc[2] * yc[1],
        xc[2] * yc[0] - xc[0] * yc[2],
        xc[0] * yc[1] - xc[1] * yc[0],
    )
    if params.shape[0] > 4:  # the car's roll: x and y turned about the optical axis
        cr, sr = math.cos(params[4]), math.sin(params[4])
        xc, yc = (
            (cr * xc[0] + sr * yc[0], cr * xc[1] + sr * yc[1], cr * xc[2] + sr * yc[2]),
            (-sr * xc[0] + cr * yc[0], -sr * xc[1] + cr * yc[1], -sr * xc[2] + cr * yc[2]),
        )
    out[:] = 0.0
    h, w = out.shape
    cam = np.empty((8, 3))
    uv = np.empty((20, 2))
    for b in range(corners.shape[0]):
        front = 0
        for i in range(8):
            qx, qy, qz = corners[b, i, 0] - px, corners[b, i, 1] - py, corners[b, i, 2] - z
            cam[i, 0] = qx * xc[0] + qy * xc[1] + qz * xc[2]
            cam[i, 1] = qx * yc[0] + qy * yc[1] + qz * yc[2]
            cam[i, 2] = -(qx * zc[0] + qy * zc[1] + qz * zc[2])  # depth
            front += cam[i, 2] >= near
        if front == 0:
            continue
        # The box cut by the near plane, as the projected path cuts it: the corners in
        # front, and where the 12 edges (corners one bit apart) cross the plane.
        n = 0
        for i in range(8):
            if cam[i, 2] >= near:
                uv[n, 0] = cx + f * cam[i, 0] / cam[i, 2]
                uv[n, 1] = cy - f * cam[i, 1] / cam[i, 2]
                n += 1
            for bit in (1, 2, 4):
                j = i ^ bit
                if j < i or (cam[i, 2] >= near) == (cam[j, 2] >= near):
                    continue
                t = (near - cam[i, 2]) / (cam[j, 2] - cam[i, 2])
                ex = cam[i, 0] + t * (cam[j, 0] - cam[i, 0])
                ey = cam[i, 1] + t * (cam[j, 1] - cam[i, 1])
                uv[n, 0] = cx + f * ex / near
                uv[n, 1] = cy - f * ey / near
                n += 1
        pts = uv[:n]
        hull = _hull(pts)
        m = hull.shape[0]
        # Edge lines a u + b v + c, positive inside: anticlockwise in (u, v) with v down is
        # clockwise on screen, so the inside is to the edge's left in (u, v).
        lines = np.empty((m, 3))
        for e in range(m):
            p, q = pts[hull[e]], pts[hull[(e + 1) % m]]
            a, bb = -(q[1] - p[1]), q[0] - p[0]
            norm = math.sqrt(a * a + bb * bb) + 1e-12
            a, bb = a / norm, bb / norm
            lines[e, 0], lines[e, 1], lines[e, 2] = a, bb, -(a * p[0] + bb * p[1])
        u0 = max(int(math.floor(pts[:, 0].min() - ramp)) - x0, 0)
        u1 = min(int(math.ceil(pts[:, 0].max() + ramp)) - x0 + 1, w)
        v0 = max(int(math.floor(pts[:, 1].min() - ramp)) - y0, 0)
        v1 = min(int(math.ceil(pts[:, 1].max() + ramp)) - y0 + 1, h)
        for r in range(v0, v1):
            v = float(r + y0)
            for c in range(u0, u1):
                u = float(c + x0)
                dmin = 1e9
                for e in range(m):
                    dd = lines[e, 0] * u + lines[e, 1] * v + lines[e, 2]
                    if dd < dmin:
                        dmin = dd
                cov = min(max(0.5 + dmin / ramp, 0.0), 1.0)
                if cov > out[r, c]:
                    out[r, c] = cov
    return True


def binary(shares: np.ndarray) -> bool:
    """Whether a share map has next to no mixed pixel (flat colours: the mask is the
    silhouette). A clean frame has up to about 15 (another object's colour beside the goal
    reads as a partial share), a blurred or compressed one 50 and more.
    """
    return np.count_nonzero((shares > 0.1) & (shares < 0.9)) < MIXED


@dataclass
class FitStats:
    """What the fits did, counted over frames where the goal is seen."""

    fitted: int = 0
    fallback: dict = field(default_factory=dict)  # reason -> frames
    searched: int = 0  # fits that started from the coarse grid

    def fell_back(self, reason: str) -> None:
        """Count one frame whose blob is the mask's, for ``reason``."""
        self.fallback[reason] = self.fallback.get(reason, 0) + 1


class _GoalProjector(Projector):
    """The projected path's rasteriser drawing the target goal alone, seen from a camera pose
    set by hand in a private ``mjData`` (the nominal field of view: the model is a copy).
    """

    def __init__(self, task, physics, fovy: float) -> None:
        self._goal_geoms = tuple(task.object_geoms(physics)["goal"])
        model = physics.model.ptr
        own = _copy_model(model)
        name = task.car.camera.full_identifier
        own.cam_fovy[own.camera(name).id] = fovy
        data = mujoco.MjData(own)
        data.qpos[:] = physics.data.ptr.qpos
        mujoco.mj_kinematics(own, data)
        self.view = SimpleNamespace(model=SimpleNamespace(ptr=own), data=SimpleNamespace(ptr=data))
        super().__init__(task, physics=self.view, camera=name, lines=False)

    def _drawn_geoms(self, physics):
        # The goal's boxes only: static, visible, labelled as the goal.
        model = self._model
        for g in self._goal_geoms:
            yield (
                g,
                LABELS["goal"],
                int(model.geom_bodyid[g]),
                int(model.geom_type[g]),
                (np.array(model.geom_size[g])),
            )

    def mask(self, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
        """The goal's (H, W) bool mask seen by a camera at ``pos`` with axes ``rot``."""
        data = self.view.data.ptr
        data.cam_xpos[self._cam] = pos
        data.cam_xmat[self._cam] = rot.ravel()
        return self.masks(self.view).get("goal", np.zeros((self.height, self.width), bool))


def _copy_model(model):
    """A private copy of an ``mjModel`` (its field of view is changed there)."""
    return copy.copy(model)


def camera_axes(yaw: float, tilt: float, roll: float = 0.0) -> np.ndarray:
    """The camera's axes (columns: x right, y up, z back) on a car at ``yaw``, rolled by
    ``roll``, with the camera tilted ``tilt`` down; MuJoCo's ``cam_xmat`` reshaped (as
    :func:`_coverage` turns them).
    """
    cs, sn, ct, st = math.cos(yaw), math.sin(yaw), math.cos(tilt), math.sin(tilt)
    x, y = np.array([sn, -cs, 0.0]), np.array([st * cs, st * sn, ct])
    z = np.cross(x, y)
    cr, sr = math.cos(roll), math.sin(roll)
    x, y = cr * x + sr * y, -sr * x + cr * y
    return np.column_stack([x, y, z])


class GoalFit:
    """The goal's pose fitted to each frame of one environment (see the module's docstring).

    Call :meth:`reset` as each episode starts and :meth:`blob` on every frame.

    Args:
        env: The environment (its task, and its physics once reset: the goal's boxes and the
            camera's mounting height are read from it).
        settings: Vision's limits, for the blob's measurement.

    Attributes:
        stats: Fits and fallbacks so far.
    """

    def __init__(self, env, settings: vision.VisionSettings = vision.DEFAULT) -> None:
        self._env = env
        self.settings = settings
        self.stats = FitStats()
        self._physics = None
        self.reset()

    def reset(self) -> None:
        """Forget the previous frame's pose."""
        self._last: np.ndarray | None = None

    def _build(self, physics) -> None:
        """Read what the model fixes: the goal's box corners, the nominal camera."""
        task = self._env.task
        element = task.car.camera
        fovy = float(element.fovy)
        tilt = math.asin(float(element.xyaxes[3]))  # the y axis leans forward by the tilt
        self._projector = _GoalProjector(task, physics, fovy)
        model, data = physics.model.ptr, physics.data.ptr
        corners = []
        for g in task.object_geoms(physics)["goal"]:
            signs = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)])
            local = signs * model.geom_size[g]
            corners.append(data.geom_xpos[g] + local @ data.geom_xmat[g].reshape(3, 3).T)
        self._corners = np.array(corners)
        self._centre = self._corners.reshape(-1, 3).mean(axis=0)
        # The mouth opens toward the goal body's -x (mjcf/goal/goal.xml).
        body = model.geom_bodyid[task.object_geoms(physics)["goal"][0]]
        axis = data.xmat[body].reshape(3, 3)[:, 0]
        self._facing = math.atan2(-axis[1], -axis[0])
        cam = self._projector._cam
        height, width = self._projector.height, self._projector.width
        f = (height / 2) / math.tan(math.radians(fovy) / 2)
        near = float(model.vis.map.znear * model.stat.extent)
        z = float(physics.data.ptr.cam_xpos[cam][2])
        self._camera = np.array([z, f, width / 2 - 0.5, height / 2 - 0.5, near])
        self._tilt = self.nominal_tilt = tilt
        self.nominal_fovy = fovy
        self._physics = physics

    def set_camera(self, fovy: float, tilt: float) -> None:
        """Fit with this field of view (degrees) and tilt prior (rad) from now on."""
        if self._physics is not self._env.physics:
            self._build(self._env.physics)
        view = self._projector.view
        view.model.ptr.cam_fovy[self._projector._cam] = fovy
        self._projector.follow_camera(view)
        height = self._projector.height
        self._camera[1] = (height / 2) / math.tan(math.radians(fovy) / 2)
        self._tilt = tilt

    # ------------------------------------------------------------------ the fit
    def _residuals(self, params, target, weight, x0, y0, ramp, buf):
        # Seen through its back panel the goal looks much as from the field: the camera
        # stands in front of the mouth, on the field.
        ahead = (params[0] - self._centre[0]) * math.cos(self._facing) + (
            params[1] - self._centre[1]
        ) * math.sin(self._facing)
        if ahead < MIN_AHEAD:
            return None
        _coverage(params, self._corners, self._camera, x0, y0, ramp, buf)
        r = ((buf - target) * weight).ravel()
        return np.append(r, [(params[3] - self._tilt) / TILT_PRIOR, params[4] / ROLL_PRIOR])

    def _solve(self, params, target, weight, x0, y0, ramp, buf):
        """Levenberg-Marquardt from ``params``; ``(params, cost)`` or ``None``."""
        r = self._residuals(params, target, weight, x0, y0, ramp, buf)
        if r is None:
            return None
        cost, lam = float(r @ r), 1e-3
        for _ in range(ITERATIONS):
            jac = np.empty((r.size, STEPS.size))
            for k in range(STEPS.size):
                p = params.copy()
                p[k] += STEPS[k]
                rk = self._residuals(p, target, weight, x0, y0, ramp, buf)
                if rk is None:
                    return None
                jac[:, k] = (rk - r) / STEPS[k]
            jtj, jtr = jac.T @ jac, jac.T @ r
            improved = False
            for _ in range(4):
                a = jtj + lam * np.diag(np.diag(jtj) + 1e-9)
                step = -np.linalg.solve(a, jtr)
                trial = params + step
                rt = self._residuals(trial, target, weight, x0, y0, ramp, buf)
                if rt is not None and float(rt @ rt) < cost:
                    params, r, cost = trial, rt, float(rt @ rt)
                    lam = max(lam / 3, 1e-6)
                    improved = True
                    break
                lam *= 4
            if not improved or np.all(np.abs(step) < 0.05 * STEPS):
                break
        return params, cost

    def _grid(self, blob: Blob, target, weight, x0, y0, buf) -> list:
        """The :data:`STARTS` best of a coarse grid of poses round the goal, each turned to
        centre it at the blob's column.
        """
        _, f, cx, _, _ = self._camera
        bearing_offset = math.atan((blob.cx - cx) / f)
        found = []
        for distance in (0.5, 0.7, 1.0, 1.4, 2.0, 2.8, 4.0):
            for angle in np.radians(np.arange(-75, 76, 15)):
                a = self._facing + angle
                x = self._centre[0] + distance * math.cos(a)
                y = self._centre[1] + distance * math.sin(a)
                yaw = math.atan2(self._centre[1] - y, self._centre[0] - x) + bearing_offset
                params = np.array([x, y, yaw, self._tilt, 0.0])
                r = self._residuals(params, target, weight, x0, y0, 3.0, buf)
                if r is not None:
                    found.append((float(r @ r), params))
        found.sort(key=lambda item: item[0])
        return [params for _, params in found[:STARTS]]

    def blob(
        self, image: np.ndarray, masks: dict, shares: np.ndarray, blob: Blob | None
    ) -> Blob | None:
        """The goal's blob from its fitted pose, or ``blob`` (the mask's) where the fit fails.

        Args:
            image: The RGB frame (its black pixels, the keeper's wheels, may hide the goal).
            masks: Vision's uint8 masks per object (the goal's refined); the ball's and the
                keeper's mark pixels where the goal may be hidden.
            shares: The goal share map (:func:`unmix.refine_with_shares`).
            blob: The goal's blob measured on its mask.
        """
        if blob is None:
            self._last = None
            return None
        if self._physics is not self._env.physics:
            self._build(self._env.physics)
        if binary(shares):  # flat colours: the mask is the silhouette, exactly
            self.stats.fell_back("binary")
            return blob
        if blob.area < MIN_AREA:
            self.stats.fell_back("small")
            self._last = None
            return blob
        goal = masks["goal"] > 0
        # What may stand in front of the goal: the ball, the keeper, its black wheels.
        hidden = image.max(axis=2) < BLACK
        for name in ("ball", "keeper"):
            if name in masks:
                hidden |= masks[name] > 0
        height, width = goal.shape
        # The blob's surroundings: a silhouette is penalised wherever it strays from it.
        x, y, w, h = blob.bbox
        x0, y0 = max(x - MARGIN, 0), max(y - MARGIN, 0)
        x1, y1 = min(x + w + MARGIN, width), min(y + h + MARGIN, height)
        target = shares[y0:y1, x0:x1].astype(np.float64)
        cover = cv2.dilate(hidden.view(np.uint8), np.ones((3, 3), np.uint8))[y0:y1, x0:x1]
        weight = 1.0 - cover.astype(np.float64)
        buf = np.empty(target.shape)
        # The previous frame's pose and the grid's best: the fit's least cost wins.
        starts = [] if self._last is None else [self._last]
        # The grid on every frame: equal silhouettes come from poses far apart, and the last
        # pose alone drifts into the wrong one (82.2 % against 87.9 on lab's seeds 0-2).
        self.stats.searched += 1
        starts += self._grid(blob, target, weight, x0, y0, buf)
        result = None
        for start in starts:
            coarse = self._solve(start, target, weight, x0, y0, RAMP, buf)
            if coarse is None:
                continue
            fine = self._solve(coarse[0], target, weight, x0, y0, FINE_RAMP, buf)
            if fine is not None and (result is None or fine[1] < result[1]):
                result = fine
        if result is None:
            self.stats.fell_back("behind")
            self._last = None
            return blob
        if not self._good(result[0], goal, hidden, x0, y0, buf):
            self.stats.fell_back("poor fit")
            self._last = None
            return blob
        params = result[0]
        self._last = params
        pos = np.array([params[0], params[1], self._camera[0]])
        drawn = self._projector.mask(pos, camera_axes(*params[2:])).copy()
        # Hidden: what the ball, keeper and wheels cover, and inside the silhouette whatever
        # near them does not show the goal (their own masks' edges are blurred too).
        near = cv2.dilate(hidden.view(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        inner = cv2.erode(drawn.view(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        drawn &= ~hidden & ~(inner & near & ~goal)
        fitted = vision.percept_from_masks({"goal": drawn}, width, height, self.settings).goal
        if fitted is None:
            self.stats.fell_back("unseen")
            return blob
        self.stats.fitted += 1
        return fitted

    def _good(self, params, goal, hidden, x0, y0, buf) -> bool:
        """Whether the fitted silhouette overlaps the observed mask by :data:`MIN_IOU`."""
        _coverage(params, self._corners, self._camera, x0, y0, 1.0, buf)
        h, w = buf.shape
        seen = goal[y0 : y0 + h, x0 : x0 + w]
        free = ~hidden[y0 : y0 + h, x0 : x0 + w]
        model = buf >= 0.5
        union = np.count_nonzero((model | seen) & free)
        return union > 0 and np.count_nonzero(model & seen & free) / union >= MIN_IOU
