"""Projected perception, the fast path: the camera's :class:`Percept` without rendering.

Every visible object is a box, a sphere or a cylinder whose pose and size MuJoCo already
knows. :class:`Projector` pushes them through the robot camera's pinhole model, rasterises a
small label image (one class per pixel) with OpenCV, far to near (the painter's algorithm, so
the keeper hides the ball behind it and walls and goals hide what is behind them), and hands
one mask per class to :func:`modsoccer.vision.percept_from_masks`: the features come from the
very code that serves the camera path.

Geometry, and why it matches the renderer:

* Intrinsics come from the model: ``fovy`` of the camera is vertical, pixels are square, so
  ``f = (H / 2) / tan(fovy / 2)`` and the principal point is the image centre. Poses are read
  from the same ``mjData`` fields the renderer reads (``cam_xpos``, ``cam_xmat``, ``xpos``,
  ``xmat``), so both paths see the same instant.
* A convex solid projects to the convex hull of its projected outline points: box corners,
  the two end circles of a cylinder, and for a sphere the circle where the sight lines touch
  it (its image is an exact ellipse). Solids that reach behind the camera are clipped against
  the near plane in camera space first, so carpet lines and walls that pass beside the car
  still draw correctly.
* OpenGL colours a pixel when its centre is inside the polygon; ``cv2.fillConvexPoly`` also
  colours every pixel the polygon merely touches (it rounds each span's ends outward), which
  would fatten a blob by half a pixel all round, about 10 % of a small ball's area. Each
  polygon is therefore shrunk by half a pixel sideways and cut to the rows whose centres it
  covers before it is filled, which reproduces the pixel-centre rule.
* Draw order: the carpet lines lie on the ground, below everything, and are drawn first; the
  walls enclose the field, so from inside they are behind every other object and come next;
  the rest (goals, ball, keeper) are drawn by decreasing distance from the camera to their
  nearest point, and a sphere and an upright cylinder (ball and keeper) are ordered exactly by
  the vertical plane that separates them.
"""

from __future__ import annotations

import math

import cv2
import mujoco
import numpy as np

from modsoccer import vision
from modsoccer.percept import Percept

BACKGROUND = 0
"""Label of pixels that show no object: carpet, or nothing."""
CLASSES: tuple[str, ...] = ("ball", "goal", "keeper", "lines")
"""Labels ``1 ..``: the objects :mod:`modsoccer.vision` looks for, in the label image."""
OCCLUDER = len(CLASSES) + 1
"""Label of things that hide objects but are none: walls, the own goal, the keeper's wheels."""
LABELS: dict[str, int] = {name: i + 1 for i, name in enumerate(CLASSES)}
"""The label of each object class in :meth:`Projector.labels`."""

_CIRCLE_POINTS = 24  # points on a sphere's or cylinder's outline circle; < 0.1 px off at 20 px
_GROUND_HEIGHT = 0.005  # m: static geoms whose top is this low are paint on the carpet
_BACKDROP_MATERIAL = "wall"  # geoms that enclose the field, behind everything seen from inside
_VISIBLE_GROUPS = (0, 1, 2)  # geom groups MuJoCo's default scene option draws
_SHIFT = 8  # sub-pixel bits of cv2.fillConvexPoly
_ONE = 1 << _SHIFT
_HALF_PIXEL = np.array([0.5, 0.0], np.float32)

_BOX = mujoco.mjtGeom.mjGEOM_BOX
_SPHERE = mujoco.mjtGeom.mjGEOM_SPHERE
_CYLINDER = mujoco.mjtGeom.mjGEOM_CYLINDER
_PLANE = mujoco.mjtGeom.mjGEOM_PLANE

# Order of the layers in which items are painted.
_GROUND, _BACKDROP, _SORTED = 0, 1, 2


def _box_points(size: np.ndarray) -> np.ndarray:
    """The 8 corners of a box of half-sizes ``size``, in its own frame."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return signs * size


def _cylinder_points(radius: float, half_height: float) -> np.ndarray:
    """Points on the two end circles of a cylinder along its own z axis."""
    t = np.linspace(0.0, 2 * math.pi, _CIRCLE_POINTS, endpoint=False)
    ring = np.stack([radius * np.cos(t), radius * np.sin(t)], axis=1)
    return np.concatenate(
        [np.column_stack([ring, np.full(len(t), z)]) for z in (-half_height, half_height)]
    )


def _quat_mat(quat: np.ndarray) -> np.ndarray:
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat, float))
    return mat.reshape(3, 3)


class Projector:
    """The robot camera's percept computed from poses: no rendering.

    Build one per environment (it caches geom ids, sizes and the camera's intrinsics), then
    call :meth:`percept` after every reset or step.

    Args:
        env_or_task: A modsoccer environment, or its :class:`~modsoccer.tasks.SoccerTask`.
        physics: The task's physics; taken from the environment when omitted.
        camera: An MJCF camera element or full camera name; the car's eye by default.

    Raises:
        ValueError: A visible geom has a type this projector cannot draw.

    """

    def __init__(self, env_or_task, physics=None, camera=None) -> None:
        self._task = getattr(env_or_task, "task", env_or_task)
        settings = self._task.settings
        self.width = int(settings.camera_width)
        self.height = int(settings.camera_height)
        self._camera = self._task.car.camera if camera is None else camera
        self._labels = np.zeros((self.height, self.width), np.uint8)
        self._model = None
        self._drawn: set[str] = set()
        self._compile(physics if physics is not None else env_or_task.physics)

    def _compile(self, physics) -> None:
        """Cache what the model fixes. Composer recompiles the physics at the first reset, so
        this runs again whenever a new model turns up.
        """
        model = physics.model.ptr
        self._model = model
        element = self._camera
        self._cam = (
            model.camera(element).id
            if isinstance(element, str)
            else physics.bind(element).element_id
        )
        fovy = math.radians(float(model.cam_fovy[self._cam]))
        self._f = (self.height / 2) / math.tan(fovy / 2)
        # OpenCV puts pixel centres on integers, OpenGL on half-integers: shift by half a pixel.
        self._cx = self.width / 2 - 0.5
        self._cy = self.height / 2 - 0.5
        self._tan_x = (self.width / 2) / self._f
        self._tan_y = (self.height / 2) / self._f
        # MuJoCo's near clipping plane, relative to the model's extent.
        self._near = float(model.vis.map.znear * model.stat.extent)
        self._build_items(self._task, physics)

    # ----------------------------------------------------------------- setup
    def _geom_label(self, task, physics) -> dict[int, int]:
        """Label of each geom that shows an object class."""
        out = {}
        for name, ids in task.object_geoms(physics).items():
            for g in ids:
                out[int(g)] = LABELS[name]
        return out

    def _build_items(self, task, physics) -> None:
        model = self._model
        labels = self._geom_label(task, physics)
        # The car never sees itself (its body lies below the view): skip its whole subtree.
        car_root = model.body_rootid[model.cam_bodyid[self._cam]]
        data = mujoco.MjData(model)
        data.qpos[:] = physics.data.ptr.qpos
        mujoco.mj_kinematics(model, data)  # static geoms' world poses, whatever the state

        static_pts, static_items = [], []
        dynamic: dict[int, list] = {}
        spheres = []
        for g in range(model.ngeom):
            if model.geom_group[g] not in _VISIBLE_GROUPS or model.geom_rgba[g, 3] == 0:
                continue
            body = int(model.geom_bodyid[g])
            gtype = int(model.geom_type[g])
            if model.body_rootid[body] == car_root or gtype == _PLANE:
                continue  # the carpet plane is the background
            label = labels.get(g, OCCLUDER)
            size = np.array(model.geom_size[g])
            static = model.body_weldid[body] == 0
            if gtype == _SPHERE:
                spheres.append((g, label, float(size[0])))
                continue
            if gtype == _BOX:
                local = _box_points(size)
            elif gtype == _CYLINDER:
                local = _cylinder_points(size[0], size[1])
            else:
                raise ValueError(
                    f"geom {model.geom(g).name!r} has type {mujoco.mjtGeom(gtype).name}: "
                    "the projector draws boxes, spheres, cylinders and planes only"
                )
            matid = model.geom_matid[g]
            material = model.material(matid).name.split("/")[-1] if matid >= 0 else ""
            if static:
                world = data.geom_xpos[g] + local @ data.geom_xmat[g].reshape(3, 3).T
                top = world[:, 2].max()
                layer = (
                    _GROUND
                    if top <= _GROUND_HEIGHT
                    else _BACKDROP
                    if material == _BACKDROP_MATERIAL
                    else _SORTED
                )
                static_pts.append(world)
                static_items.append((g, label, gtype, layer, len(world)))
            else:
                # In the frame of the geom's body, so one product per body moves them all.
                in_body = model.geom_pos[g] + local @ _quat_mat(model.geom_quat[g]).T
                dynamic.setdefault(body, []).append((g, label, gtype, _SORTED, in_body))

        items = list(static_items)
        self._static_pts = np.concatenate(static_pts) if static_pts else np.zeros((0, 3))
        self._bodies = []
        for body, geoms in dynamic.items():
            self._bodies.append((body, np.concatenate([p for *_, p in geoms])))
            items += [(g, label, gtype, layer, len(p)) for g, label, gtype, layer, p in geoms]
        counts = np.array([n for *_, n in items], int)
        self._starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.intp)
        self._ends = self._starts + counts
        self._geom = np.array([it[0] for it in items], np.intp)
        self._label = [it[1] for it in items]
        self._is_cylinder = np.array([it[2] == _CYLINDER for it in items])
        self._layer = np.array([it[3] for it in items], int)
        self._size = np.array([model.geom_size[g] for g in self._geom]).reshape(-1, 3)
        self._spheres = spheres
        self._n_static_items = len(static_items)
        self._sortable = np.flatnonzero(self._layer == _SORTED)
        self._upright = {
            i
            for i in self._sortable
            if self._is_cylinder[i] and self._label[i] != OCCLUDER and not self._is_static(i)
        }

    def _is_static(self, item: int) -> bool:
        return item < self._n_static_items

    # ----------------------------------------------------------------- per frame
    def labels(self, physics) -> np.ndarray:
        """The label image of the current state: (H, W) uint8, see :data:`LABELS`.

        Pixels that show no object are :data:`BACKGROUND`; the own goal, the keeper's wheels
        and other things that only hide objects are :data:`OCCLUDER`. The walls are not drawn:
        from inside the field they hide nothing, so they read as background.
        """
        return self._draw(physics).copy()

    def masks(self, physics) -> dict[str, np.ndarray]:
        """One boolean (H, W) mask per class in :data:`CLASSES`; absent when not drawn."""
        img = self._draw(physics)
        return {name: img == LABELS[name] for name in self._drawn}

    def percept(self, physics) -> Percept:
        """What the robot camera would see now, as :func:`modsoccer.vision.extract` says it."""
        return vision.percept_from_masks(self.masks(physics), self.width, self.height)

    def _draw(self, physics) -> np.ndarray:
        if physics.model.ptr is not self._model:
            self._compile(physics)
        data = physics.data.ptr
        cam_pos = data.cam_xpos[self._cam]
        cam_mat = data.cam_xmat[self._cam].reshape(3, 3)
        parts = [self._static_pts]
        for body, pts in self._bodies:
            parts.append(data.xpos[body] + pts @ data.xmat[body].reshape(3, 3).T)
        # Camera frame: x right, y up, looking down -z.
        cam = (np.concatenate(parts) - cam_pos) @ cam_mat
        x, y, depth = cam[:, 0], cam[:, 1], -cam[:, 2]
        ax, ay = self._tan_x * depth, self._tan_y * depth
        behind = depth < self._near
        code = (
            (x < -ax).view(np.uint8)
            | ((x > ax).view(np.uint8) << 1)
            | ((y > ay).view(np.uint8) << 2)
            | ((y < -ay).view(np.uint8) << 3)
            | (behind.view(np.uint8) << 4)
        )
        # An item with all its points beyond one plane of the view frustum is out of view.
        outside = np.bitwise_and.reduceat(code, self._starts)
        crossing = np.bitwise_or.reduceat(code, self._starts) & 16
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = np.empty((len(cam), 2))
            np.multiply(x, self._f, out=uv[:, 0])
            uv[:, 0] /= depth
            uv[:, 0] += self._cx
            np.multiply(y, -self._f, out=uv[:, 1])
            uv[:, 1] /= depth
            uv[:, 1] += self._cy
        uv = uv.astype(np.float32)
        visible = np.flatnonzero(outside == 0)

        # Outlines in painting order; a solid cut by the near plane also leaves a hole where
        # the plane cuts it (the renderer culls back faces, so one sees through the cut).
        outlines: list[np.ndarray] = []
        labels: list[int] = []
        holes: list[int] = []  # per outline: index of its hole outline, or -1
        for kind, index in self._order(data, cam_pos, cam_mat, visible):
            hole = None
            if kind == _SPHERE_ITEM:
                g, label, radius = self._spheres[index]
                found = self._sphere_outline((data.geom_xpos[g] - cam_pos) @ cam_mat, radius)
                if found is None:
                    continue
                outline, hole = found
            else:
                s, e = self._starts[index], self._ends[index]
                label = self._label[index]
                if crossing[index]:
                    found = self._clipped_outline(cam[s:e], behind[s:e])
                    if found is None:
                        continue
                    outline, hole = found
                else:
                    outline = cv2.convexHull(uv[s:e])
            outlines.append(outline)
            labels.append(label)
            holes.append(-1)
            if hole is not None and self._on_image(hole):
                holes[-1] = len(outlines)
                outlines.append(hole)
                labels.append(-1)
                holes.append(-1)

        img = self._labels
        img.fill(BACKGROUND)
        drawn = set()
        shapes = _staircases(outlines, self.width, self.height) if outlines else []
        for i, label in enumerate(labels):
            shape = shapes[i]
            if label < 0 or not shape:
                continue
            h = holes[i]
            if h >= 0 and shapes[h]:
                before = img.copy()
                cv2.fillPoly(img, shape, label)
                cut = np.zeros_like(img)
                cv2.fillPoly(cut, shapes[h], 1)
                np.copyto(img, before, where=cut.view(bool))
            else:
                cv2.fillPoly(img, shape, label)
            if label != OCCLUDER:
                drawn.add(label)
        # An object drawn and then wholly hidden leaves an empty mask: vision reports it unseen.
        self._drawn = [CLASSES[label - 1] for label in sorted(drawn)]
        return img

    def _order(self, data, cam_pos, cam_mat, visible) -> list[tuple[int, int]]:
        """Visible items in painting order: paint on the ground first, then far to near."""
        layer = self._layer[visible]
        first = [(_SOLID_ITEM, int(i)) for i in visible[layer == _GROUND]]
        sortable = visible[layer == _SORTED]
        keys: list[tuple[float, int, int]] = []
        if sortable.size:
            # Distance from the camera to each solid's nearest point, in the solid's frame.
            g = self._geom[sortable]
            rel = cam_pos - data.geom_xpos[g]
            local = np.einsum("ni,nij->nj", rel, data.geom_xmat[g].reshape(-1, 3, 3))
            size = self._size[sortable]
            box = np.linalg.norm(np.maximum(np.abs(local) - size, 0.0), axis=1)
            radial = np.maximum(np.hypot(local[:, 0], local[:, 1]) - size[:, 0], 0.0)
            cyl = np.hypot(radial, np.maximum(np.abs(local[:, 2]) - size[:, 1], 0.0))
            dist = np.where(self._is_cylinder[sortable], cyl, box).tolist()
            keys = [(d, _SOLID_ITEM, i) for d, i in zip(dist, sortable.tolist(), strict=True)]
        for k, (g, _, radius) in enumerate(self._spheres):
            centre = data.geom_xpos[g]
            if self._sphere_out_of_view((centre - cam_pos) @ cam_mat, radius):
                continue
            dist = math.dist(cam_pos, centre) - radius
            # A sphere and an upright cylinder (ball and keeper): the vertical plane halfway
            # across the gap between them separates them; the one on the camera's side is in
            # front. Nearest-point distances can misorder them when seen side by side.
            for d, _, i in keys:
                if i in self._upright:
                    front = self._sphere_in_front(centre, radius, int(self._geom[i]), data, cam_pos)
                    if front is not None:
                        dist = min(dist, d - 1e-9) if front else max(dist, d + 1e-9)
            keys.append((dist, _SPHERE_ITEM, k))
        keys.sort(reverse=True)
        return first + [(kind, i) for _, kind, i in keys]

    def _sphere_in_front(self, centre, radius, geom, data, cam_pos) -> bool | None:
        """Whether a sphere is in front of an upright cylinder, seen from the camera."""
        other = data.geom_xpos[geom]
        axis = other[:2] - centre[:2]
        gap = math.hypot(axis[0], axis[1])
        if gap == 0.0:
            return None
        split = radius + (gap - radius - self._model.geom_size[geom, 0]) / 2
        return float(np.dot(cam_pos[:2] - centre[:2], axis)) / gap < split

    def _sphere_out_of_view(self, c: np.ndarray, radius: float) -> bool:
        """Whether a sphere (centre ``c`` in the camera frame) lies wholly outside the view."""
        x, y, depth = float(c[0]), float(c[1]), -float(c[2])
        if depth + radius < self._near:
            return True
        # A side plane through the camera: the sphere is beyond it by more than its radius.
        tx, ty = self._tan_x, self._tan_y
        rx, ry = radius * math.sqrt(1 + tx * tx), radius * math.sqrt(1 + ty * ty)
        return abs(x) > tx * depth + rx or abs(y) > ty * depth + ry

    def _sphere_outline(self, c: np.ndarray, radius: float):
        """The image of a sphere (centre ``c`` in the camera frame): the projection of the
        circle where sight lines touch it, an exact ellipse.

        Returns:
            ``(outline, hole)``; ``hole`` is the near plane's cut through the sphere, or
            ``None``. ``None`` when the camera is inside the sphere.
        """
        dist2 = float(c @ c)
        r2 = radius * radius
        if dist2 <= r2:
            return None
        axis = c / math.sqrt(dist2)
        e1 = np.cross(axis, (1.0, 0.0, 0.0) if abs(axis[0]) < 0.9 else (0.0, 1.0, 0.0))
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(axis, e1)
        ring = c * (1.0 - r2 / dist2) + radius * math.sqrt(1.0 - r2 / dist2) * (
            self._cos[:, None] * e1 + self._sin[:, None] * e2
        )
        gap = -float(c[2]) - self._near  # depth of the centre beyond the near plane
        if gap >= radius:
            return self._project(ring), None
        # The near plane cuts a disc off the front of the sphere; the renderer shows what is
        # behind through it (it draws no back faces).
        disc = math.sqrt(r2 - gap * gap)
        rim = np.column_stack(
            [c[0] + disc * self._cos, c[1] + disc * self._sin, np.full(len(self._cos), -self._near)]
        )
        cut = self._project(rim)
        behind = -ring[:, 2] < self._near
        if not behind.any():
            return self._project(ring), cut
        # Part of the outline circle is cut off too: the disc's rim closes the outline.
        return cv2.convexHull(np.concatenate([self._project(ring[~behind]), cut])), cut

    _cos = np.cos(np.linspace(0.0, 2 * math.pi, _CIRCLE_POINTS, endpoint=False))
    _sin = np.sin(np.linspace(0.0, 2 * math.pi, _CIRCLE_POINTS, endpoint=False))

    def _project(self, cam: np.ndarray) -> np.ndarray:
        depth = -cam[:, 2]
        return np.column_stack(
            [self._cx + self._f * cam[:, 0] / depth, self._cy - self._f * cam[:, 1] / depth]
        ).astype(np.float32)

    def _clipped_outline(self, cam: np.ndarray, behind: np.ndarray):
        """Outline of a convex solid cut by the near plane, and the cut itself.

        The part in front is the hull of the points in front and of the points where the
        segments joining points in front to points behind cross the plane; those crossings
        also span the cut.

        Returns:
            ``(outline, cut)``, or ``None`` when no point is in front.
        """
        front, back = cam[~behind], cam[behind]
        if front.size == 0:
            return None
        df = (-front[:, 2] - self._near)[:, None]
        db = (-back[:, 2] - self._near)[None, :]
        t = (df / (df - db))[..., None]  # (F, B, 1), in [0, 1]
        cut = (front[:, None, :] + t * (back[None, :, :] - front[:, None, :])).reshape(-1, 3)
        cut[:, 2] = -self._near  # exactly on the plane, despite rounding
        cut_uv = self._project(cut)
        outline = cv2.convexHull(np.concatenate([self._project(front), cut_uv]))
        hull = cv2.convexHull(cut_uv)
        return outline, hull if len(hull) >= 3 else None

    def _on_image(self, poly: np.ndarray) -> bool:
        pts = poly.reshape(-1, 2)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        return bool(hi[0] > -1 and hi[1] > -1 and lo[0] < self.width and lo[1] < self.height)


_SOLID_ITEM, _SPHERE_ITEM = 0, 1


def _staircases(outlines: list[np.ndarray], width: int, height: int) -> list[list[np.ndarray]]:
    """Exact pixel coverage of convex polygons, as polygons ``cv2.fillPoly`` fills exactly.

    OpenGL colours the pixels whose centres lie inside a polygon (left and top edges in,
    right and bottom edges out). ``cv2.fillConvexPoly`` colours every pixel the polygon
    touches, which would fatten a small ball or goal post by up to a pixel all round and move
    the goal's edge columns, whose heights tell its orientation. So each row's span of
    covered centres is computed here from the polygon's half-planes, and the spans are traced
    as a staircase through pixel centres, with only horizontal and vertical edges: OpenCV fills
    such a polygon exactly. All polygons are processed together in a few array operations.

    Args:
        outlines: Convex polygons, each ``(K, 1, 2)`` or ``(K, 2)``, pixel coordinates with
            pixel centres on integers, either orientation.
        width: Image width, pixels.
        height: Image height, pixels.

    Returns:
        Per outline, the int32 staircases to fill (one per run of covered rows: a sliver
        thinner than a pixel can cover rows with gaps between them); empty when it covers no
        pixel centre.
    """
    counts = np.array([len(p) for p in outlines], np.intp)
    ends = np.cumsum(counts)
    starts = ends - counts
    v = np.concatenate([p.reshape(-1, 2) for p in outlines]).astype(np.float64)
    vx, vy = v[:, 0], v[:, 1]
    nxt = np.arange(1, len(v) + 1)
    nxt[ends - 1] = starts
    ex, ey = vx[nxt] - vx, vy[nxt] - vy
    # Inward normals (unnormalised): a point p is inside when n . p >= n . v for every edge.
    sign = np.repeat(np.sign(np.add.reduceat(vx * vy[nxt] - vy * vx[nxt], starts)), counts)
    nx, ny = -sign * ey, sign * ex
    c = nx * vx + ny * vy
    # Rows whose centres lie in [ymin, ymax).
    first = np.clip(np.ceil(np.minimum.reduceat(vy, starts)), 0, height).astype(np.intp)
    last = np.clip(np.ceil(np.maximum.reduceat(vy, starts)) - 1, -1, height - 1).astype(np.intp)
    rows = np.maximum(last - first + 1, 0)
    # One (row, edge) pair per row of each polygon and edge of that polygon.
    sizes = rows * counts
    total = int(sizes.sum())
    out: list[list[np.ndarray]] = [[] for _ in outlines]
    if total == 0:
        return out
    pair_base = np.cumsum(sizes) - sizes
    poly_of_row = np.repeat(np.arange(len(outlines)), rows)
    row_in_poly = np.arange(len(poly_of_row)) - np.repeat(np.cumsum(rows) - rows, rows)
    block = pair_base[poly_of_row] + row_in_poly * counts[poly_of_row]
    k = counts[poly_of_row]
    y_of_row = first[poly_of_row] + row_in_poly
    edge = np.repeat(starts[poly_of_row] - block, k) + np.arange(total)
    y = np.repeat(y_of_row, k)
    a = nx[edge]
    rhs = c[edge] - ny[edge] * y  # the edge's condition on this row: a * x >= rhs
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = rhs / a
    lower = np.where(a > 0, bound, np.where((a == 0) & (rhs > 0), np.inf, -np.inf))
    upper = np.where(a < 0, bound, np.inf)
    # Centres in [lower, upper): from ceil(lower) to ceil(upper) - 1.
    lo = np.maximum(np.ceil(np.maximum.reduceat(lower, block)), 0)
    hi = np.minimum(np.ceil(np.minimum.reduceat(upper, block)) - 1, width - 1)
    keep = lo <= hi
    if not keep.any():
        return out
    lo, hi = lo[keep].astype(np.int32), hi[keep].astype(np.int32)
    y_of_row, poly_of_row = y_of_row[keep].astype(np.int32), poly_of_row[keep]
    # Runs of consecutive covered rows of one polygon.
    n = len(lo)
    new_run = np.ones(n, bool)
    new_run[1:] = (poly_of_row[1:] != poly_of_row[:-1]) | (y_of_row[1:] != y_of_row[:-1] + 1)
    run_start = np.flatnonzero(new_run)
    run_end = np.append(run_start[1:], n)
    last_row = np.zeros(n, bool)
    last_row[run_end - 1] = True
    lo_next = np.where(last_row, lo, np.roll(lo, -1))
    hi_next = np.where(last_row, hi, np.roll(hi, -1))
    # Between a row and the next the left chain steps down then sideways where the span
    # widens, sideways then down where it narrows: both corners are pixel centres inside.
    widen_l, widen_r = lo_next <= lo, hi_next >= hi
    left = np.empty((2 * n, 2), np.int32)
    left[0::2, 0], left[0::2, 1] = lo, y_of_row
    left[1::2, 0] = np.maximum(lo, lo_next)
    left[1::2, 1] = y_of_row + (widen_l & ~last_row)
    right = np.empty((2 * n, 2), np.int32)
    right[0::2, 0], right[0::2, 1] = hi, y_of_row
    right[1::2, 0] = np.minimum(hi, hi_next)
    right[1::2, 1] = y_of_row + (widen_r & ~last_row)
    owner = poly_of_row[run_start].tolist()
    for p, s, e in zip(owner, (2 * run_start).tolist(), (2 * run_end).tolist(), strict=True):
        out[p].append(np.concatenate([left[s:e], right[s:e][::-1]]))
    return out
