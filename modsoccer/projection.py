"""Projected perception, the fast path: the camera's :class:`Percept` without rendering.

Every object the robot camera can see is a box, a sphere or a cylinder whose pose and size
MuJoCo already knows. :class:`Projector` pushes them through the camera's pinhole model,
rasterises a small label image (one object class per pixel) far to near, the painter's
algorithm, so that the keeper hides the ball behind it and goals hide what is behind them,
and hands one mask per class to :func:`modsoccer.vision.percept_from_masks`: the features
come from the very code that serves the camera path.

How it matches MuJoCo's renderer:

* Intrinsics come from the model. MuJoCo's ``fovy`` is vertical and pixels are square, so
  ``f = (H / 2) / tan(fovy / 2)`` and the principal point is the image centre. Poses are read
  from the ``mjData`` fields the renderer reads (``cam_xpos``, ``cam_xmat``, ``xpos``,
  ``xmat``), so both paths see the same instant.
* A convex solid projects to the convex hull of its projected vertices: box corners, the
  vertices of a cylinder meshed as the renderer meshes it, and for a sphere the circle where
  the sight lines touch it (its image is an ellipse).
* The near plane (``znear`` times the model's extent, 7.8 cm here) clips: a solid that
  reaches behind it is cut along its edges before projecting (carpet lines that pass under
  the car), and since the renderer draws no back faces, one sees through the cut (a ball or
  keeper touching the car shows as a ring or a sliver, as on the camera).
* OpenGL colours the pixels whose centres lie inside a polygon. OpenCV's polygon fill also
  colours the pixels its outline touches, which would fatten a blob by up to a pixel all
  round and move the goal's edge columns, whose heights tell its orientation. Here each
  polygon is redrawn with its vertices on pixel rows (:func:`_row_polygons`) and filled
  antialiased, where only the pixels with covered centres reach full strength (:func:`_fill`).
* Draw order: carpet lines lie on the ground below everything and are drawn first; then the
  rest by decreasing distance from the camera to their nearest point. A sphere and an upright
  cylinder (ball and keeper) are ordered by the vertical plane between them, the solids of
  one body (the keeper's wheels) by a plane fixed in the body. The walls are not drawn: they
  enclose the field, so from inside they hide nothing, and vision ignores their grey.

Run ``python -m modsoccer.projection`` to compare the two paths and time this one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import mujoco
import numpy as np

from modsoccer import vision
from modsoccer.percept import Percept

BACKGROUND = 0
"""Label of pixels that show no object: carpet, walls, or nothing."""
CLASSES: tuple[str, ...] = vision.OBJECTS
"""Labels ``1 ..``: the objects :mod:`modsoccer.vision` looks for, in the label image."""
OCCLUDER = len(CLASSES) + 1
"""Label of things that only hide objects: the own goal, the keeper's wheels."""
LABELS: dict[str, int] = {name: i + 1 for i, name in enumerate(CLASSES)}
"""The label of each object class in :meth:`Projector.labels`."""

_CIRCLE_POINTS = 24  # points on a sphere's outline circle
# The renderer's sphere is a 28 x 16 mesh inside the true sphere. Measured against MuJoCo's
# segmentation, its outline holds 0.35 % more than a 24-gon on the true outline circle: the
# 24-gon's radius is scaled to match, so that ball sizes do not lean to the smaller bin.
_SPHERE_OUTLINE_SCALE = 1.00175
_GROUND_HEIGHT = 0.005  # m: static geoms no higher than this are paint on the carpet
_ENCLOSURE_MATERIAL = "wall"  # geoms around the field: behind everything, never drawn
_VISIBLE_GROUPS = (0, 1, 2)  # the geom groups MuJoCo's default scene option draws

_BOX = mujoco.mjtGeom.mjGEOM_BOX
_SPHERE = mujoco.mjtGeom.mjGEOM_SPHERE
_CYLINDER = mujoco.mjtGeom.mjGEOM_CYLINDER
_PLANE = mujoco.mjtGeom.mjGEOM_PLANE

_SHIFT = 8  # fractional bits of the vertices given to OpenCV
_ONE = 1 << _SHIFT
_FAR = 1e5  # pixels: farther vertices are clamped (they only steer a line off the image)

_ANGLES = np.linspace(0.0, 2 * math.pi, _CIRCLE_POINTS, endpoint=False)
_COS, _SIN = np.cos(_ANGLES), np.sin(_ANGLES)
_CIRCLE = np.column_stack([_COS, _SIN])


def _box_points(size: np.ndarray) -> np.ndarray:
    """The 8 corners of a box of half-sizes ``size``, in its own frame."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return signs * size


def _cylinder_points(radius: float, half_height: float, slices: int) -> np.ndarray:
    """The vertices of a cylinder along its own z axis as MuJoCo's renderer meshes it:
    ``slices`` points on either end circle, the first on the x axis.
    """
    t = np.arange(slices) * (2 * math.pi / slices)
    ring = np.column_stack([radius * np.cos(t), radius * np.sin(t)])
    return np.concatenate(
        [np.column_stack([ring, np.full(len(ring), z)]) for z in (-half_height, half_height)]
    )


def _solid_edges(gtype: int, count: int) -> tuple[np.ndarray, np.ndarray]:
    """The edges of a solid's vertex set (as :func:`_box_points` and :func:`_cylinder_points`
    order it): index pairs. A flat face (4 points in order) has its 4 sides.
    """
    if gtype == _BOX and count == 8:
        pairs = [(i, i ^ bit) for i in range(8) for bit in (1, 2, 4) if i < i ^ bit]
    elif gtype == _CYLINDER:
        n = count // 2
        pairs = [(k, (k + 1) % n) for k in range(n)]
        pairs += [(n + k, n + (k + 1) % n) for k in range(n)] + [(k, n + k) for k in range(n)]
    else:
        pairs = [(k, (k + 1) % count) for k in range(count)]
    a, b = np.array(pairs, np.intp).T
    return a, b


def _face_planes(gtype: int, pos: np.ndarray, rot: np.ndarray, size: np.ndarray) -> list:
    """The planes of a solid's flat faces, ``(normal, offset)`` with ``normal . p = offset``,
    outward: a box's six faces, a cylinder's two caps.
    """
    axes = range(3) if gtype == _BOX else (2,)
    half = size if gtype == _BOX else (0.0, 0.0, size[1])
    planes = []
    for k in axes:
        for sign in (1.0, -1.0):
            normal = sign * rot[:, k]
            planes.append((normal, float(normal @ pos + half[k])))
    return planes


def _separating_plane(a: np.ndarray, b: np.ndarray, planes: list, slack: float = 0.01):
    """A plane between two point sets, from candidate face planes.

    Returns:
        ``(normal, offset)`` with ``b`` on the side ``normal . p > offset`` and ``a`` on the
        other, both within ``slack`` metres (solids may touch or overlap a little), or
        ``None``.
    """
    best = None
    for normal, offset in planes:
        for n, d in ((normal, offset), (-normal, -offset)):
            overlap = max(float((a @ n).max()) - d, 0.0) + max(d - float((b @ n).min()), 0.0)
            if overlap <= slack and (best is None or overlap < best[0]):
                best = (overlap, tuple(float(x) for x in n), d)
    return None if best is None else best[1:]


def _homogeneous(points: np.ndarray) -> np.ndarray:
    return np.column_stack([points, np.ones(len(points))])


class Projector:
    """The robot camera's percept computed from poses, with no rendering.

    Build one per environment (it caches geom ids, sizes and the camera's intrinsics), then
    call :meth:`percept` after every reset or step. It follows the environment's physics when
    composer recompiles it (at the first reset).

    Args:
        env_or_task: A modsoccer environment, or its :class:`~modsoccer.tasks.SoccerTask`.
        physics: The task's physics; taken from the environment when omitted.
        camera: An MJCF camera element or full camera name; the car's eye by default. The
            image size is the task's ``camera_width`` x ``camera_height``.
        lines: Draw the carpet lines. Without them the percept's ``lines`` is always
            ``None``; no state space reads them, and skipping them saves about a sixth of the
            cost (lines are long, and often pass under the car, through the near plane).

    Raises:
        ValueError: A visible geom has a type the projector cannot draw.

    """

    def __init__(self, env_or_task, physics=None, camera=None, lines: bool = True) -> None:
        self._task = getattr(env_or_task, "task", env_or_task)
        self._with_lines = lines
        settings = self._task.settings
        self.width = int(settings.camera_width)
        self.height = int(settings.camera_height)
        self._camera = self._task.car.camera if camera is None else camera
        self._labels = np.zeros((self.height, self.width), np.uint8)
        self._scratch = np.zeros_like(self._labels)
        self._cut = np.zeros_like(self._labels)
        # One full plane per label: cv2.copyTo paints a label through a mask.
        self._planes = [np.full_like(self._labels, k) for k in range(OCCLUDER + 1)]
        self._model = None
        self._drawn: list[str] = []
        self._compile(physics if physics is not None else env_or_task.physics)

    # ----------------------------------------------------------------- setup
    def _compile(self, physics) -> None:
        """Cache what the model fixes."""
        model = physics.model.ptr
        self._model = model
        element = self._camera
        if isinstance(element, str):
            self._cam = model.camera(element).id
        else:
            self._cam = physics.bind(element).element_id
        fovy = math.radians(float(model.cam_fovy[self._cam]))
        f = (self.height / 2) / math.tan(fovy / 2)
        tx, ty = (self.width / 2) / f, (self.height / 2) / f
        self._near = float(model.vis.map.znear * model.stat.extent)
        self._tan_x, self._tan_y = tx, ty
        # OpenCV puts pixel centres on integers, OpenGL on half-integers.
        cx, cy = self.width / 2 - 0.5, self.height / 2 - 0.5
        # Camera frame (x right, y up, looking down -z) -> clip columns: homogeneous pixel
        # coordinates (u * depth, v * depth, depth), the margins inside the four side planes of
        # the view, and the margins beyond and before the near plane.
        self._basis = np.array(
            [
                [f, 0, 0, 1, -1, 0, 0, 0, 0],
                [0, -f, 0, 0, 0, 1, -1, 0, 0],
                [-cx, -cy, -1, -tx, -tx, -ty, -ty, -1, 1],
            ],
            float,
        )
        self._offset = np.array([0, 0, 0, 0, 0, 0, 0, -self._near, self._near], float)
        self._intrinsics = np.ascontiguousarray(self._basis[:, :3])
        self._world_to_clip = np.zeros((4, 9))
        self._body_to_world = np.eye(4)
        self._build_items(physics)

    def _build_items(self, physics) -> None:
        model = self._model
        labels = {
            int(g): LABELS[name]
            for name, ids in self._task.object_geoms(physics).items()
            for g in ids
        }
        # The car never sees itself (its body is below the view): skip its whole subtree.
        car_root = model.body_rootid[model.cam_bodyid[self._cam]]
        data = mujoco.MjData(model)
        data.qpos[:] = physics.data.ptr.qpos
        mujoco.mj_kinematics(model, data)  # world poses of the static geoms

        static_pts, static_items, spheres = [], [], []
        dynamic: dict[int, list] = {}
        faces: dict[int, list] = {}  # face planes of moving solids, in their body's frame
        for g in range(model.ngeom):
            body, gtype = int(model.geom_bodyid[g]), int(model.geom_type[g])
            if (
                model.geom_group[g] not in _VISIBLE_GROUPS
                or model.geom_rgba[g, 3] == 0
                or model.body_rootid[body] == car_root
                or gtype == _PLANE  # the carpet: the background
            ):
                continue
            matid = model.geom_matid[g]
            if matid >= 0 and model.material(matid).name.split("/")[-1] == _ENCLOSURE_MATERIAL:
                continue
            label = labels.get(g, OCCLUDER)
            if label == LABELS["lines"] and not self._with_lines:
                continue
            size = np.array(model.geom_size[g])
            if gtype == _SPHERE:
                spheres.append((g, label, float(size[0])))
                continue
            if gtype == _BOX:
                local = _box_points(size)
            elif gtype == _CYLINDER:
                # Occluders need less detail: half the renderer's slices.
                slices = model.vis.quality.numslices // (1 if label != OCCLUDER else 2)
                local = _cylinder_points(size[0], size[1], max(slices, 8))
            else:
                raise ValueError(
                    f"geom {model.geom(g).name!r} has type {mujoco.mjtGeom(gtype).name}: "
                    "the projector draws boxes, spheres, cylinders and planes only"
                )
            if model.body_weldid[body] == 0:
                xmat = data.geom_xmat[g].reshape(3, 3)
                world = data.geom_xpos[g] + local @ xmat.T
                ground = gtype == _BOX and world[:, 2].max() <= _GROUND_HEIGHT
                if ground:
                    # Paint on the carpet: its top face, in order around it, is enough.
                    top = np.array([[-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]]) * size
                    world = data.geom_xpos[g] + top @ xmat.T
                static_pts.append(world)
                static_items.append((g, label, gtype, ground, len(world)))
            else:
                # In the frame of the geom's body, so that one product per body moves them.
                rot = np.empty(9)
                mujoco.mju_quat2Mat(rot, model.geom_quat[g])
                rot = rot.reshape(3, 3)
                in_body = model.geom_pos[g] + local @ rot.T
                dynamic.setdefault(body, []).append((g, label, gtype, False, in_body))
                faces[g] = _face_planes(gtype, model.geom_pos[g], rot, size)

        items = list(static_items)
        self._static_h = _homogeneous(np.concatenate(static_pts)) if static_pts else None
        self._bodies = []
        # Solids of one moving body (the keeper and its wheels) keep their arrangement: a
        # plane between two of them, fixed in the body, says which one hides the other.
        self._body_pairs = []
        for body, geoms in dynamic.items():
            self._bodies.append((body, _homogeneous(np.concatenate([p for *_, p in geoms]))))
            first = len(items)
            items += [(g, label, gtype, ground, len(p)) for g, label, gtype, ground, p in geoms]
            for i, (ga, *_, pa) in enumerate(geoms):
                for j in range(i + 1, len(geoms)):
                    gb, pb = geoms[j][0], geoms[j][4]
                    plane = _separating_plane(pa, pb, faces[ga] + faces[gb])
                    if plane is not None:
                        self._body_pairs.append((body, first + i, first + j, *plane))
        counts = np.array([n for *_, n in items], np.intp)
        self._starts = np.cumsum(counts) - counts
        self._slices = [(int(s), int(s + n)) for s, n in zip(self._starts, counts, strict=True)]
        self._edges = [_solid_edges(it[2], it[4]) for it in items]
        self._label = [it[1] for it in items]
        self._ground = [bool(it[3]) for it in items]
        self._spheres = spheres
        # What orders the solids: the distance from the camera to their nearest point,
        # computed in each solid's frame. Static solids' frames are fixed.
        n_static = len(static_items)
        self._solid = [
            (
                int(it[0]),
                it[2] == _CYLINDER,
                tuple(float(x) for x in model.geom_size[it[0]]),
                i < n_static,
                data.geom_xpos[it[0]].tolist(),
                data.geom_xmat[it[0]].tolist(),
            )
            for i, it in enumerate(items)
        ]
        # Labelled upright moving cylinders (the keeper) are ordered against spheres exactly.
        self._upright = {
            i
            for i, it in enumerate(items)
            if i >= n_static and it[2] == _CYLINDER and it[1] != OCCLUDER
        }
        self._items = len(items)

    # ----------------------------------------------------------------- per frame
    def labels(self, physics) -> np.ndarray:
        """The label image of the current state: (H, W) uint8, see :data:`LABELS`.

        Pixels that show no object are :data:`BACKGROUND`; the own goal, the keeper's wheels
        and anything else that only hides objects are :data:`OCCLUDER`.
        """
        return self._draw(physics).copy()

    def masks(self, physics) -> dict[str, np.ndarray]:
        """Boolean (H, W) masks keyed by class (see :data:`CLASSES`); a class not drawn is
        absent, as :func:`modsoccer.vision.percept_from_masks` expects.
        """
        img = self._draw(physics)
        return {name: img == LABELS[name] for name in self._drawn}

    def percept(self, physics) -> Percept:
        """What the robot camera would see now, as :func:`modsoccer.vision.extract` says it."""
        return vision.percept_from_masks(self.masks(physics), self.width, self.height)

    def _draw(self, physics) -> np.ndarray:
        """Rasterise the label image into the projector's buffer (overwritten next call)."""
        if physics.model.ptr is not self._model:
            self._compile(physics)
        data = physics.data.ptr
        cam_pos = data.cam_xpos[self._cam]
        cam_mat = data.cam_xmat[self._cam].reshape(3, 3)
        outlines: list[np.ndarray] = []  # convex polygons in painting order
        labels: list[int] = []  # their labels; -1 for a hole cut in the one before
        if self._items:
            to_clip = self._world_to_clip
            rot = cam_mat @ self._basis
            to_clip[:3] = rot
            to_clip[3] = self._offset - cam_pos @ rot
            parts = [] if self._static_h is None else [self._static_h @ to_clip]
            for body, pts in self._bodies:
                pose = self._body_to_world
                pose[:3, :3] = data.xmat[body].reshape(3, 3).T
                pose[3, :3] = data.xpos[body]
                parts.append(pts @ (pose @ to_clip))
            clip = np.concatenate(parts) if len(parts) > 1 else parts[0]
            # Out of view: all its points beyond one plane of the view. Crossing: some point
            # lies before the near plane.
            reach = np.maximum.reduceat(clip[:, 3:], self._starts)
            visible = np.flatnonzero(reach[:, :5].min(axis=1) >= 0).tolist()
        else:
            visible = []
        if visible:
            crossing = (reach[:, 5] > 0).tolist()
            with np.errstate(divide="ignore", invalid="ignore"):
                uv = (clip[:, :2] / clip[:, 2:3]).astype(np.float32)
            uv3 = uv.reshape(-1, 1, 2)
        for index in self._order(data, cam_pos, cam_mat, visible):
            hole = None
            if index < 0:
                g, label, radius = self._spheres[-1 - index]
                found = self._sphere_outline(data.geom_xpos[g], cam_pos, cam_mat, radius)
                if found is None:
                    continue
                outline, hole = found
            else:
                label = self._label[index]
                s, e = self._slices[index]
                if not crossing[index]:
                    # Paint on the ground is a face in order already; solids need their hull.
                    outline = uv3[s:e] if self._ground[index] else cv2.convexHull(uv[s:e])
                elif self._ground[index]:
                    # Paint under the car: what lies behind the near plane is cut off. The cut
                    # itself lies on the ground far below the view.
                    outline = self._clipped_face(clip[s:e])
                    if outline is None:
                        continue
                else:
                    found = self._clipped_outline(clip[s:e], self._edges[index])
                    if found is None:
                        continue
                    outline, hole = found
            outlines.append(outline)
            labels.append(label)
            if hole is not None:
                outlines.append(hole)
                labels.append(-1)

        # Far to near, each outline's covered pixels take its label.
        img = self._labels
        img.fill(BACKGROUND)
        drawn = set()
        if outlines:
            polys = _row_polygons(outlines, self.height)
            scratch = self._scratch
            for i, label in enumerate(labels):
                poly = polys[i]
                if label < 0 or poly is None:
                    continue
                _fill(scratch, poly)
                if i + 1 < len(labels) and labels[i + 1] < 0 and polys[i + 1] is not None:
                    # Through the cut one sees what was drawn behind it.
                    _fill(self._cut, polys[i + 1])
                    cv2.subtract(scratch, self._cut, dst=scratch)
                cv2.copyTo(self._planes[label], scratch, img)
                drawn.add(label)
        drawn.discard(OCCLUDER)
        # A class drawn and then wholly hidden has an empty mask: vision says unseen.
        self._drawn = [CLASSES[label - 1] for label in sorted(drawn)]
        return img

    def _order(self, data, cam_pos, cam_mat, visible: list[int]) -> list[int]:
        """Visible items in painting order: ground paint, then far to near.

        Items are indices into the solids; ``-1 - k`` is sphere ``k``.
        """
        ground = self._ground
        first = [i for i in visible if ground[i]]
        cx, cy, cz = cam_pos.tolist()
        keys: list[tuple[float, int]] = []
        for i in visible:
            if ground[i]:
                continue
            g, cylinder, size, static, pos, mat = self._solid[i]
            if not static:
                pos, mat = data.geom_xpos[g].tolist(), data.geom_xmat[g].tolist()
            rx, ry, rz = cx - pos[0], cy - pos[1], cz - pos[2]
            # The camera in the solid's frame, then its distance to the solid.
            lx = abs(rx * mat[0] + ry * mat[3] + rz * mat[6])
            ly = abs(rx * mat[1] + ry * mat[4] + rz * mat[7])
            lz = abs(rx * mat[2] + ry * mat[5] + rz * mat[8])
            if cylinder:
                dr = max(math.sqrt(lx * lx + ly * ly) - size[0], 0.0)
                dz = max(lz - size[1], 0.0)
                keys.append((math.sqrt(dr * dr + dz * dz), i))
            else:
                dx, dy, dz = max(lx - size[0], 0.0), max(ly - size[1], 0.0), max(lz - size[2], 0.0)
                keys.append((math.sqrt(dx * dx + dy * dy + dz * dz), i))
        if self._body_pairs and keys:
            dist = {i: d for d, i in keys}
            frames = {}
            for body, a, b, normal, offset in self._body_pairs:
                if a not in dist or b not in dist:
                    continue
                if body not in frames:
                    frames[body] = self._to_body(body, data, cx, cy, cz)
                local = frames[body]
                b_front = sum(n * c for n, c in zip(normal, local, strict=True)) > offset
                near, far = (b, a) if b_front else (a, b)
                if dist[near] >= dist[far]:
                    dist[near] = dist[far] - 1e-9
            keys = [(dist[i], i) for _, i in keys]
        for k, (g, _, radius) in enumerate(self._spheres):
            centre = data.geom_xpos[g].tolist()
            if self._sphere_out_of_view(centre, cam_pos, cam_mat, radius):
                continue
            d = math.dist(cam_pos, centre) - radius
            # Nearest-point distances can misorder a ball and the keeper seen side by side;
            # the vertical plane halfway across the gap between them cannot.
            for key, i in keys:
                if i in self._upright:
                    other = data.geom_xpos[self._solid[i][0]].tolist()
                    front = _sphere_in_front(centre, radius, other, self._solid[i][2][0], cam_pos)
                    d = min(d, key - 1e-9) if front else max(d, key + 1e-9)
            keys.append((d, -1 - k))
        keys.sort(reverse=True)
        return first + [i for _, i in keys]

    @staticmethod
    def _to_body(body: int, data, cx: float, cy: float, cz: float) -> tuple[float, ...]:
        """The camera position in a body's frame."""
        px, py, pz = data.xpos[body].tolist()
        m = data.xmat[body].tolist()
        rx, ry, rz = cx - px, cy - py, cz - pz
        return (
            rx * m[0] + ry * m[3] + rz * m[6],
            rx * m[1] + ry * m[4] + rz * m[7],
            rx * m[2] + ry * m[5] + rz * m[8],
        )

    def _sphere_out_of_view(self, centre, cam_pos, cam_mat, radius: float) -> bool:
        """Whether a sphere lies wholly outside the view."""
        x, y, depth = self._to_camera(centre, cam_pos, cam_mat)
        if depth + radius < self._near:
            return True
        # Beyond a side plane through the camera by more than its radius.
        tx, ty = self._tan_x, self._tan_y
        out_x = abs(x) - tx * depth > radius * math.sqrt(1 + tx * tx)
        return out_x or abs(y) - ty * depth > radius * math.sqrt(1 + ty * ty)

    @staticmethod
    def _to_camera(point, cam_pos, cam_mat) -> tuple[float, float, float]:
        """A world point in the camera frame: x right, y up, and depth (along -z)."""
        m = cam_mat.ravel().tolist()
        rx, ry, rz = point[0] - cam_pos[0], point[1] - cam_pos[1], point[2] - cam_pos[2]
        return (
            float(rx * m[0] + ry * m[3] + rz * m[6]),
            float(rx * m[1] + ry * m[4] + rz * m[7]),
            -float(rx * m[2] + ry * m[5] + rz * m[8]),
        )

    def _sphere_outline(self, centre, cam_pos, cam_mat, radius: float):
        """The image of a sphere: the projection of the circle where sight lines touch it,
        an ellipse (here a 24-gon on it).

        Returns:
            ``(outline, hole)``, where ``hole`` is the near plane's cut through the sphere or
            ``None``; ``None`` when the camera is inside the sphere.
        """
        cx, cy, depth = self._to_camera(centre, cam_pos, cam_mat)
        cz = -depth
        dist2 = cx * cx + cy * cy + cz * cz
        r2 = radius * radius
        if dist2 <= r2:
            return None
        # An orthonormal pair across the line of sight spans the touching circle.
        d = math.sqrt(dist2)
        ax, ay, az = cx / d, cy / d, cz / d
        h = math.hypot(ax, az)  # e1 = axis x (0, 1, 0), normalised; never zero in view
        e1 = (-az / h, 0.0, ax / h)
        e2 = (ay * e1[2], az * e1[0] - ax * e1[2], -ay * e1[0])
        shrink = 1.0 - r2 / dist2
        rho = _SPHERE_OUTLINE_SCALE * radius * math.sqrt(shrink)
        span = ((e1[0] * rho, e1[1] * rho, e1[2] * rho), (e2[0] * rho, e2[1] * rho, e2[2] * rho))
        ring = _CIRCLE @ span
        ring += (cx * shrink, cy * shrink, cz * shrink)
        gap = depth - self._near  # how far the centre lies beyond the near plane
        if gap >= radius:
            return self._project(ring), None  # in order around the ellipse already
        # The near plane cuts a disc off the sphere's front.
        disc = math.sqrt(r2 - gap * gap)
        rim = np.column_stack(
            [cx + disc * _COS, cy + disc * _SIN, np.full(_CIRCLE_POINTS, -self._near)]
        )
        cut = cv2.convexHull(self._project(rim))
        behind = -ring[:, 2] < self._near
        if not behind.any():
            return cv2.convexHull(self._project(ring)), cut
        # Part of the touching circle is cut off too: the disc's rim closes the outline.
        return cv2.convexHull(np.concatenate([self._project(ring[~behind]), cut])), cut

    def _project(self, cam: np.ndarray) -> np.ndarray:
        """Pixel coordinates of camera-frame points in front of the camera, (N, 1, 2)."""
        uvd = cam @ self._intrinsics  # homogeneous pixel coordinates
        return (uvd[:, :2] / uvd[:, 2:]).astype(np.float32).reshape(-1, 1, 2)

    def _clipped_face(self, clip: np.ndarray) -> np.ndarray | None:
        """Outline of a flat convex polygon (vertices in order around it) cut by the near
        plane: its part in front, clipped edge by edge.
        """
        near = self._near
        pts = clip[:, :3].tolist()
        kept = []
        q = pts[-1]
        for p in pts:
            if (p[2] >= near) != (q[2] >= near):
                t = (q[2] - near) / (q[2] - p[2])
                kept.append((q[0] + t * (p[0] - q[0]), q[1] + t * (p[1] - q[1]), near))
            if p[2] >= near:
                kept.append(p)
            q = p
        if len(kept) < 3:
            return None
        uv = np.array([(u / d, v / d) for u, v, d in kept], np.float32).reshape(-1, 1, 2)
        return cv2.convexHull(uv)

    def _clipped_outline(self, clip: np.ndarray, edges: tuple[np.ndarray, np.ndarray]):
        """Outline of a convex solid cut by the near plane, and the cut.

        The part in front is the hull of its vertices in front and of the points where its
        edges cross the plane; those crossings span the cut. Homogeneous pixel coordinates
        interpolate linearly along an edge.

        Args:
            clip: The solid's vertices as rows of the clip columns.
            edges: The solid's edges, as two arrays of vertex indices.

        Returns:
            ``(outline, cut)``, ``cut`` ``None`` when it is degenerate; ``None`` when no
            vertex is in front.
        """
        behind = clip[:, 8] > 0
        if behind.all():
            return None
        a, b = edges
        crosses = behind[a] != behind[b]
        pa, pb = clip[a[crosses], :3], clip[b[crosses], :3]
        near = self._near
        t = (pa[:, 2:3] - near) / (pa[:, 2:3] - pb[:, 2:3])
        cut_uv = ((pa[:, :2] + t * (pb[:, :2] - pa[:, :2])) / near).astype(np.float32)
        front = clip[~behind, :3]
        front_uv = (front[:, :2] / front[:, 2:3]).astype(np.float32)
        outline = cv2.convexHull(np.concatenate([front_uv, cut_uv]))
        hole = cv2.convexHull(cut_uv) if len(cut_uv) >= 3 else None
        return outline, hole if hole is not None and len(hole) >= 3 else None


def _fill(scratch: np.ndarray, poly: np.ndarray) -> None:
    """Set ``scratch`` to 1 on the pixels whose centres a row polygon covers, 0 elsewhere.

    Antialiased, ``cv2.fillPoly`` fills each row from ``ceil(left)`` to ``floor(right)``, the
    pixel-centre rule, at rows its vertices fix (:func:`_row_polygons`), and then blends its
    outline in at less than full strength: only the filled pixels reach 255. Old values (0 or
    1) do not either: blending onto 1 tops out near 245.
    """
    cv2.fillPoly(scratch, [poly], 255, cv2.LINE_AA, _SHIFT)
    cv2.threshold(scratch, 254, 1, cv2.THRESH_BINARY, dst=scratch)


def _sphere_in_front(centre, radius: float, other, other_radius: float, cam_pos) -> bool:
    """Whether a sphere is in front of an upright cylinder, seen from the camera.

    The vertical plane halfway across the gap between them separates them: the one on the
    camera's side is in front.
    """
    ax, ay = other[0] - centre[0], other[1] - centre[1]
    gap = math.hypot(ax, ay)
    if gap == 0.0:
        return False
    split = radius + (gap - radius - other_radius) / 2
    along = (float(cam_pos[0]) - centre[0]) * ax + (float(cam_pos[1]) - centre[1]) * ay
    along /= gap
    return along < split


def _row_polygons(outlines: list[np.ndarray], height: int) -> list[np.ndarray | None]:
    """Convex outlines redrawn with every vertex on a pixel row, for :func:`_fill`.

    OpenCV rounds each vertex to the nearest row and starts an edge's crossings there, which
    would shift edges by up to half a pixel. So each edge is replaced by the segment of its
    line from the first row whose centre it spans to the row after the last: a polygon with
    the same crossings on every row it covers, pixel rows from ``ceil(ymin)`` to
    ``ceil(ymax) - 1`` as OpenGL draws (edges within one row band span none and are dropped).
    All outlines are converted together, in a few array operations.

    Args:
        outlines: Convex polygons, ``(K, 1, 2)`` float32 pixel coordinates with pixel centres
            on integers, in order around them.
        height: Image height, pixels: rows outside the image are cut off.

    Returns:
        Per outline, ``(M, 2)`` int32 vertices with :data:`_SHIFT` fractional bits, or
        ``None`` when it spans no pixel row.
    """
    counts = np.array([len(p) for p in outlines], np.intp)
    ends = np.cumsum(counts)
    starts = ends - counts
    v = np.concatenate(outlines).reshape(-1, 2).astype(np.float64)
    nxt = np.arange(1, len(v) + 1)
    nxt[ends - 1] = starts
    x0, y0 = v[:, 0], v[:, 1]
    dx, dy = v[nxt, 0] - x0, v[nxt, 1] - y0
    row = np.minimum(np.maximum(np.ceil(y0), 0), height)
    first, after = np.minimum(row, row[nxt]), np.maximum(row, row[nxt])
    slope = dx / np.where(dy == 0, 1, dy)
    down = dy > 0
    # Each edge runs from its first row to the row after its last, in the outline's order.
    ya, yb = np.where(down, first, after), np.where(down, after, first)
    pts = np.empty((len(v), 2, 2))
    pts[:, 0, 0] = x0 + (ya - y0) * slope
    pts[:, 0, 1] = ya
    pts[:, 1, 0] = x0 + (yb - y0) * slope
    pts[:, 1, 1] = yb
    # An edge spanning a single row can point far away: clamp it, keeping its start.
    np.minimum(pts, _FAR, out=pts)
    np.maximum(pts, -_FAR, out=pts)
    spans = after > first
    kept = np.add.reduceat(spans, starts)
    # Truncation, not rounding, to 1/256 pixel: nothing here is that fine.
    fixed = (pts[spans] * _ONE).astype(np.int32).reshape(-1, 2)
    bounds = 2 * np.cumsum(kept)
    out: list[np.ndarray | None] = []
    for n, e in zip(kept.tolist(), bounds.tolist(), strict=True):
        out.append(fixed[e - 2 * n : e] if n else None)
    return out


# ------------------------------------------------------------------------------- diagnostics
@dataclass(frozen=True)
class Comparison:
    """How the projected path compares with the camera path over seeded rollouts.

    Attributes:
        frames: Frames compared.
        same: Frames whose state agrees, per space: ``shooting``, ``avoiding``, and
            ``composite`` (both).
        differing: Frames where each factor (``ball``, ``goal``, ``keeper``) differs.
        confusion: ``(camera state, projected state) -> frames``, for the differing factors.
        iou: Intersection over union of the label masks with MuJoCo's segmentation, pooled
            over all frames, per class.
    """

    frames: int
    same: dict[str, int]
    differing: dict[str, int]
    confusion: dict[tuple[str, str], int]
    iou: dict[str, float]


def compare(
    seeds: tuple[int, ...] = (0, 1, 2),
    episodes: int = 4,
    steps: int = 100,
    chase_share: float = 0.5,
    task: str = "shoot_avoid",
) -> Comparison:
    """Roll out seeded episodes with the camera on and compare both paths frame by frame.

    Each step follows the scripted chase policy with probability ``chase_share`` and a random
    primitive otherwise (as :func:`modsoccer.states.coverage` does). States come from
    :mod:`modsoccer.states`, each path with its own encoders (the lost side is a memory).
    """
    from collections import Counter

    import modsoccer
    from modsoccer import states
    from modsoccer.policies import chase_policy
    from modsoccer.tasks.camera import camera, render

    same, differing, confusion = Counter(), Counter(), Counter()
    inter, union = Counter(), Counter()
    frames = 0
    for seed in seeds:
        env = modsoccer.load(task, seed=seed)
        projector = Projector(env)
        rng = np.random.default_rng(seed)
        chase = chase_policy(rng)
        cam = None
        for _ in range(episodes):
            timestep = env.reset()
            if cam is None:  # the first reset compiles the physics
                s = env.task.settings
                cam = camera(env.physics, env.task.car.camera, s.camera_height, s.camera_width)
                geoms = env.task.object_geoms(env.physics)
            spaces = [
                (states.BallSpace(), states.GoalSpace(), states.AvoidingSpace()) for _ in "cp"
            ]
            for _ in range(steps):
                seen = vision.extract(timestep.observation["camera"])
                projected = projector.percept(env.physics)
                agree = {}
                for a, b in zip(*spaces, strict=True):
                    ia, ib = a.encode(seen), b.encode(projected)
                    agree[a.name] = ia == ib
                    if ia != ib:
                        differing[a.name] += 1
                        confusion[(a.describe(ia), b.describe(ib))] += 1
                same["shooting"] += agree["ball"] and agree["goal"]
                same["avoiding"] += agree["keeper"]
                same["composite"] += all(agree.values())
                frames += 1
                seg = render(cam, segmentation=True)
                ids = np.where(seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM, seg[..., 0], -1)
                img = projector.labels(env.physics)
                for name in CLASSES:
                    truth, mine = np.isin(ids, geoms[name]), img == LABELS[name]
                    inter[name] += int((truth & mine).sum())
                    union[name] += int((truth | mine).sum())
                if timestep.last():
                    break
                chasing = rng.uniform() < chase_share
                action = chase(timestep.observation) if chasing else int(rng.integers(7))
                timestep = env.step(action)
        env.close()
    return Comparison(
        frames=frames,
        same=dict(same),
        differing=dict(differing),
        confusion=dict(confusion.most_common()),
        iou={name: inter[name] / union[name] for name in CLASSES if union[name]},
    )


def benchmark(
    steps: int = 500, seed: int = 0, repeats: int = 3, lines: bool = True
) -> dict[str, float]:
    """Per-call cost of the projected path, and the camera-free loop's throughput.

    Costs are best-of-``repeats`` means over the states of a random rollout, in microseconds
    of this process's CPU time (``time.thread_time``): a neighbour's load on a shared
    machine then inflates them less.
    """
    import time

    import modsoccer
    from modsoccer import states

    env = modsoccer.load("shoot_avoid", seed=seed, render_camera=False)
    projector = Projector(env, lines=lines)
    rng = np.random.default_rng(seed)
    actions = rng.integers(7, size=steps).tolist()
    env.reset()  # compiles the physics
    physics = env.physics
    recorded = []
    for action in actions:
        if env.step(action).last():
            env.reset()
        recorded.append(physics.get_state().copy())

    def cost(fn) -> float:
        best = math.inf
        for _ in range(repeats):
            total = 0.0
            for state in recorded:
                physics.set_state(state)
                physics.forward()
                start = time.thread_time()
                fn(physics)
                total += time.thread_time() - start
            best = min(best, total / len(recorded))
        return best * 1e6

    masks = []
    for state in recorded:
        physics.set_state(state)
        physics.forward()
        masks.append(projector.masks(physics))
    start = time.thread_time()
    for m in masks:
        vision.percept_from_masks(m, projector.width, projector.height)
    from_masks = (time.thread_time() - start) / len(masks) * 1e6
    space = states.shoot_avoid_space()

    def loop(perceive: bool) -> float:
        env.reset()
        space.reset()
        start = time.thread_time()
        for action in actions:
            timestep = env.step(action)
            if perceive:
                space.encode(projector.percept(env.physics))
            if timestep.last():
                env.reset()
                space.reset()
        return (time.thread_time() - start) / len(actions) * 1e6

    result = {"labels_us": cost(projector.labels), "percept_us": cost(projector.percept)}
    result["percept_from_masks_us"] = from_masks
    result["env_step_us"] = min(loop(False) for _ in range(repeats))
    result["loop_us"] = min(loop(True) for _ in range(repeats))
    result["loop_steps_per_s"] = 1e6 / result["loop_us"]
    env.close()
    return result


def main(argv: list[str] | None = None) -> None:
    """Compare the projected path with the camera path, and time it."""
    import argparse
    import json

    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--no-bench", action="store_true", help="skip the timing")
    parser.add_argument("--no-lines", action="store_true", help="time without the lines")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    result = compare(tuple(args.seeds), args.episodes, args.steps)
    timing = {} if args.no_bench else benchmark(lines=not args.no_lines)
    if args.json:
        out = {k: v for k, v in result.__dict__.items() if k != "confusion"}
        out["confusion"] = [[a, b, n] for (a, b), n in result.confusion.items()]
        print(json.dumps({**out, "timing": timing}, indent=2))
        return
    n = result.frames
    shares = ", ".join(f"{k} {v / n:.2%}" for k, v in result.same.items())
    print(f"{n} frames, same state: {shares}")
    print("differing factor: " + ", ".join(f"{k} {v}" for k, v in result.differing.items()))
    for (a, b), count in list(result.confusion.items())[:15]:
        print(f"  {count:4d}  camera {a:32s} projected {b}")
    print("IoU with segmentation: " + ", ".join(f"{k} {v:.4f}" for k, v in result.iou.items()))
    for key, value in timing.items():
        print(f"{key}: {value:.1f}")


if __name__ == "__main__":
    main()
