"""Projected perception, the fast path: the camera's :class:`Percept` without rendering.

Every object the robot camera can see is a box, a sphere or a cylinder whose pose and size
MuJoCo already knows. :class:`Projector` pushes them through the camera's pinhole model,
rasterises a small label image (one object class per pixel) far to near, the painter's
algorithm, so that the keeper hides the ball behind it and goals hide what is behind them,
and measures one blob per class in it exactly as
:func:`modsoccer.perception.vision.percept_from_masks` measures the camera's masks. The whole
frame is one compiled call (:mod:`modsoccer.perception._kernels`, numba): tens of
microseconds, where the rendered path takes milliseconds.

How it matches MuJoCo's renderer:

* Intrinsics come from the model. MuJoCo's ``fovy`` is vertical and pixels are square, so
  ``f = (H / 2) / tan(fovy / 2)`` and the principal point is the image centre. Poses are read
  from the ``mjData`` fields the renderer reads (``cam_xpos``, ``cam_xmat``, ``xpos``,
  ``xmat``), so both paths see the same instant.
* A convex solid projects to the convex hull of its projected vertices: box corners, the
  vertices of a cylinder meshed as the renderer meshes it, and for a sphere the circle where
  the sight lines touch it (its image is an ellipse). In front of the near plane that hull
  is the projection of the solid's outline, the edges between faces turned towards and away
  from the camera, which is what the kernel traces.
* The near plane (``znear`` times the model's extent, 7.8 cm here) clips: a solid that
  reaches behind it is cut along its edges before projecting (carpet lines that pass under
  the car), and since the renderer draws no back faces, one sees through the cut (a ball or
  keeper touching the car shows as a ring or a sliver, as on the camera).
* OpenGL colours the pixels whose centres lie inside a polygon: rows ``r`` with
  ``ymin <= r < ymax``, and on each row the columns from the left to the right crossing of
  the outline. The fill follows that rule exactly, row span by row span, rather than a
  general polygon fill (OpenCV's also colours the pixels its outline touches, which would
  fatten a blob by up to a pixel all round and move the goal's edge columns, whose heights
  tell its orientation).
* Draw order: carpet lines lie on the ground below everything and are drawn first; then the
  rest by decreasing distance from the camera to their nearest point. A sphere and an upright
  cylinder (ball and keeper) are ordered by the vertical plane between them, the solids of
  one body (the keeper's wheels) by a plane fixed in the body. The walls are not drawn: they
  enclose the field, so from inside they hide nothing, and vision ignores their grey.

The blobs are measured on the label image with vision's rules and its default settings
(8-connected pieces, noise pieces dropped, area-weighted centroid, union box, edge heights,
and for the lines their lowest row in each third of the image, what the line states read),
by run-length connected components over the rows each class covers. The lines are what the
ball, the keeper and the goals leave of them: painted first, they are covered by whatever
stands on them.

Run ``python -m modsoccer.experiments.diagnostics agreement`` to compare the two paths (and
time this one: :func:`modsoccer.experiments.bench.perception.projector_costs`).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from modsoccer.perception import _kernels as kernels
from modsoccer.perception import vision
from modsoccer.perception.percept import Blob, Lines, Percept
from modsoccer.tasks.native import spanning_view

BACKGROUND = 0
"""Label of pixels that show no object: carpet, walls, or nothing."""
CLASSES: tuple[str, ...] = vision.OBJECTS
"""Labels ``1 ..``: the objects :mod:`modsoccer.perception.vision` looks for, in the label image."""
OCCLUDER = len(CLASSES) + 1
"""Label of things that only hide objects: the own goal, the keeper's wheels."""
LABELS: dict[str, int] = {name: i + 1 for i, name in enumerate(CLASSES)}
"""The label of each object class in :meth:`Projector.labels`."""
if CLASSES != ("ball", "goal", "keeper", "lines"):  # Projector.percept reads them so
    raise ImportError(
        f"modsoccer.perception.projection expects vision.OBJECTS in its order, not {CLASSES}"
    )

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


def _solid_faces(gtype: int, count: int) -> list[list[int]]:
    """The faces of a solid's vertex set (as :func:`_box_points` and :func:`_cylinder_points`
    order it): vertex indices, in order round each face for a cylinder's.
    """
    if gtype == _BOX:  # vertex 4 * ix + 2 * iy + iz: each face fixes one of the three bits
        return [[i for i in range(8) if bool(i & bit) == up] for bit in (4, 2, 1) for up in (0, 1)]
    n = count // 2
    sides = [[k, (k + 1) % n, n + (k + 1) % n, n + k] for k in range(n)]
    return [*sides, list(range(n)), list(range(n, 2 * n))]


def _outline_tables(
    gtype: int, points: np.ndarray, a: np.ndarray, b: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """What the kernel needs to trace a convex solid's outline: its face planes, and its
    edges with the faces on either side.

    Args:
        gtype: The geom type (box or cylinder).
        points: Its vertices, in the frame they are stored in.
        a: The edges' first vertices (:func:`_solid_edges`).
        b: Their second vertices.

    Returns:
        ``(planes, edges)``: ``(normal, offset)`` per face, outward and unit, and per edge
        ``(a, b, left, right)`` (faces numbered from 0), turned so that ``a`` to ``b`` runs
        anticlockwise round the left face seen from outside.
    """
    faces = _solid_faces(gtype, len(points))
    middle = points.mean(axis=0)
    planes, centres = [], []
    for face in faces:
        p = points[face]
        normal = np.cross(p[1] - p[0], p[2] - p[0])
        centre = p.mean(axis=0)
        normal /= np.linalg.norm(normal)
        if normal @ (centre - middle) < 0:
            normal = -normal
        planes.append((*normal, float(normal @ centre)))
        centres.append(centre)
    rows = []
    for i, j in zip(a.tolist(), b.tolist(), strict=True):
        left, right = (k for k, face in enumerate(faces) if i in face and j in face)
        n = np.array(planes[left][:3])
        if np.cross(points[j] - points[i], centres[left] - points[i]) @ n < 0:
            i, j = j, i
        rows.append((i, j, left, right))
    return np.array(planes), np.array(rows, np.int64)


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


def _local_points(model, g: int, gtype: int, label: int, size: np.ndarray) -> np.ndarray:
    """The vertices of a drawn box or cylinder, in the geom's own frame.

    Raises:
        ValueError: The geom is neither a box nor a cylinder.
    """
    if gtype == _BOX:
        return _box_points(size)
    if gtype == _CYLINDER:
        # Occluders need less detail: half the renderer's slices.
        slices = model.vis.quality.numslices // (1 if label != OCCLUDER else 2)
        return _cylinder_points(size[0], size[1], max(slices, 8))
    raise ValueError(
        f"geom {model.geom(g).name!r} has type {mujoco.mjtGeom(gtype).name}: "
        "the projector draws boxes, spheres, cylinders and planes only"
    )


def _item_rows(model, data, items: list) -> tuple[list, list, list, list]:
    """The kernel's rows of the solids, in draw-table order.

    Args:
        model: The MuJoCo model.
        data: An mjData of it with the world poses of the static geoms.
        items: ``(geom, label, type, ground, body, points)`` per solid, body -1 if static.

    Returns:
        ``(rows, rows_f, edges, planes)``: per item its integer row and its float row (size,
        pose, bounding sphere), and all items' edges and face planes, in the kernel's
        layouts.
    """
    rows, rows_f, edges, planes = [], [], [], []
    start = 0
    for g, label, gtype, ground, body, pts in items:
        a, b = _solid_edges(gtype, len(pts))
        row = [0] * kernels.ITEM_INTS
        row[kernels.I_START], row[kernels.I_COUNT] = start, len(pts)
        row[kernels.I_LABEL], row[kernels.I_GROUND], row[kernels.I_GEOM] = label, ground, g
        row[kernels.I_CYLINDER], row[kernels.I_BODY] = gtype == _CYLINDER, body
        row[kernels.I_EDGES], row[kernels.I_NEDGES] = len(edges), len(a)
        # Labelled upright moving cylinders (the keeper) are ordered against spheres
        # exactly.
        row[kernels.I_UPRIGHT] = body >= 0 and gtype == _CYLINDER and label != OCCLUDER
        if ground:  # a face on the carpet, in order: no outline to trace
            edges += [(i, j, 0, 0) for i, j in zip(a.tolist(), b.tolist(), strict=True)]
        else:
            faces, outline_edges = _outline_tables(gtype, pts, a, b)
            row[kernels.I_FACES], row[kernels.I_NFACES] = len(planes), len(faces)
            outline_edges[:, 2:] += len(planes)
            edges += outline_edges.tolist()
            planes += faces.tolist()
        rows.append(row)
        # What orders the solids: the distance from the camera to their nearest point,
        # computed in each solid's frame. Static solids' frames are fixed.
        size = np.zeros(3)
        size[: min(3, model.geom_size.shape[1])] = model.geom_size[g]
        # A sphere round the points, a little large so that rounding never puts a point
        # outside it.
        centre = (pts.min(axis=0) + pts.max(axis=0)) / 2
        radius = float(np.linalg.norm(pts - centre, axis=1).max()) * (1 + 1e-9) + 1e-9
        rows_f.append(
            np.concatenate([size, data.geom_xpos[g], data.geom_xmat[g], centre, [radius]])
        )
        start += len(pts)
    return rows, rows_f, edges, planes


class Projector:
    """The robot camera's percept computed from poses, with no rendering.

    Build one per environment (it caches geom ids, sizes and the camera's intrinsics, and
    compiles the frame kernel on first use, or loads it from numba's cache), then call
    :meth:`percept` after every reset or step. It follows the environment's physics when
    composer recompiles it (at the first reset).

    Args:
        env_or_task: A modsoccer environment, or its :class:`~modsoccer.tasks.SoccerTask`.
        physics: The task's physics; taken from the environment when omitted.
        camera: An MJCF camera element or full camera name; the car's eye by default. The
            image size is the task's ``camera_width`` x ``camera_height``.
        lines: Draw the carpet lines. Without them the percept's ``lines`` is always
            ``None``: only for a state space that reads no line image (the avoider's), where
            skipping them saves some cost (lines are long, and often pass under the car,
            through the near plane).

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
        self._model = None
        self._data = None
        self._compile(physics if physics is not None else env_or_task.physics)

    # ----------------------------------------------------------------- setup
    def _compile(self, physics) -> None:
        """Cache what the model fixes, as the kernel's tables."""
        model = physics.model.ptr
        self._model = model
        element = self._camera
        if isinstance(element, str):
            self._cam = model.camera(element).id
        else:
            self._cam = physics.bind(element).element_id
        self._fovy = float(model.cam_fovy[self._cam])
        fovy = math.radians(self._fovy)
        f = (self.height / 2) / math.tan(fovy / 2)
        tx, ty = (self.width / 2) / f, (self.height / 2) / f
        near = float(model.vis.map.znear * model.stat.extent)
        # Pixel centres on integers: the image's centre lies between the middle pixels.
        cx, cy = self.width / 2 - 0.5, self.height / 2 - 0.5
        self._camera_row = np.array([[f, cx, cy, tx, ty, near, _SPHERE_OUTLINE_SCALE]])
        self._build_items(physics)

    def _build_items(self, physics) -> None:
        """Build the kernel's tables and the frame's scratch from the model and the physics'
        current (initial) state: which geoms are drawn, their vertices, outlines and
        draw-order data.
        """
        model = self._model
        data = mujoco.MjData(model)
        data.qpos[:] = physics.data.ptr.qpos
        mujoco.mj_kinematics(model, data)  # world poses of the static geoms
        static, dynamic, spheres, faces = self._solids(physics, data)
        items = list(static)
        # Solids of one moving body (the keeper and its wheels) keep their arrangement: a
        # plane between two of them, fixed in the body, says which one hides the other.
        pairs, pair_planes = [], []
        for body, geoms in dynamic.items():
            first = len(items)
            items += geoms
            for i, (ga, *_, pa) in enumerate(geoms):
                for j in range(i + 1, len(geoms)):
                    gb, pb = geoms[j][0], geoms[j][-1]
                    plane = _separating_plane(pa, pb, faces[ga] + faces[gb])
                    if plane is not None:
                        pairs.append((body, first + i, first + j))
                        pair_planes.append((*plane[0], plane[1]))
        rows, rows_f, edges, planes = _item_rows(model, data, items)
        self._layout = kernels.layout(
            self.height,
            self.width,
            OCCLUDER + 1,
            sum(len(p) for *_, p in items),
            len(items),
            len(spheres),
            max([len(p) + len(_solid_edges(t, len(p))[0]) for _, _, t, *_, p in items] + [0]),
            max([len(_solid_faces(t, len(p))) for _, _, t, *_, p in items] + [0]),
        )
        ints = [
            np.array(rows, np.int64).reshape(-1, kernels.ITEM_INTS),
            np.array(edges, np.int64).reshape(-1, 4),
            np.array(pairs, np.int64).reshape(-1, 3),
            np.array([(g, label) for g, label, _ in spheres], np.int64).reshape(-1, 2),
            self._settings_row(),
            self._layout,
        ]
        floats = [
            np.array(rows_f).reshape(-1, kernels.ITEM_FLOATS),
            np.concatenate([p for *_, p in items]) if items else np.zeros((0, 3)),
            np.array(pair_planes).reshape(-1, 4),
            np.array([[r] for *_, r in spheres]).reshape(-1, 1),
            self._camera_row,
            np.array(planes).reshape(-1, 4),
        ]
        self._itab, self._ftab = kernels.pack(ints, floats)
        self._make_scratch()

    def _drawn_geoms(self, physics):
        """The geoms the projector draws, with their labels.

        Left out: geoms of groups the renderer hides or fully transparent, the car's own (the
        car never sees itself, its body being below the view), the carpet (the background),
        the enclosure, and the carpet lines when the projector draws none.

        Yields:
            ``(geom, label, body, geom type, size)``.
        """
        model = self._model
        labels = {
            int(g): LABELS[name]
            for name, ids in self._task.object_geoms(physics).items()
            for g in ids
        }
        car_root = model.body_rootid[model.cam_bodyid[self._cam]]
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
            yield g, label, body, gtype, np.array(model.geom_size[g])

    def _solids(self, physics, data) -> tuple[list, dict, list, dict]:
        """The drawn geoms sorted by how they move, with their vertices.

        Args:
            physics: The task's physics.
            data: An mjData of the model with the world poses of the static geoms.

        Returns:
            ``(static, dynamic, spheres, faces)``: the static solids as items ``(geom, label,
            type, ground, -1, world points)``; per moving body, its solids as items ``(geom,
            label, type, False, body, points in the body's frame)``; the spheres ``(geom,
            label, radius)``; and per moving solid its face planes in its body's frame.

        Raises:
            ValueError: A drawn geom is not a box, a sphere or a cylinder.
        """
        model = self._model
        static: list[tuple] = []
        spheres = []
        dynamic: dict[int, list] = {}
        faces: dict[int, list] = {}
        for g, label, body, gtype, size in self._drawn_geoms(physics):
            if gtype == _SPHERE:
                spheres.append((g, label, float(size[0])))
                continue
            local = _local_points(model, g, gtype, label, size)
            if model.body_weldid[body] == 0:
                xmat = data.geom_xmat[g].reshape(3, 3)
                world = data.geom_xpos[g] + local @ xmat.T
                ground = gtype == _BOX and world[:, 2].max() <= _GROUND_HEIGHT
                if ground:
                    # Paint on the carpet: its top face, in order around it, is enough.
                    top = np.array([[-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]]) * size
                    world = data.geom_xpos[g] + top @ xmat.T
                static.append((g, label, gtype, ground, -1, world))
            else:
                # In the frame of the geom's body, so that one pose per body moves them.
                rot = np.empty(9)
                mujoco.mju_quat2Mat(rot, model.geom_quat[g])
                rot = rot.reshape(3, 3)
                in_body = model.geom_pos[g] + local @ rot.T
                dynamic.setdefault(body, []).append((g, label, gtype, False, body, in_body))
                faces[g] = _face_planes(gtype, model.geom_pos[g], rot, size)
        return static, dynamic, spheres, faces

    def _settings_row(self) -> np.ndarray:
        """The kernel's integer settings: camera, classes, vision's defaults, sizes."""
        model, settings = self._model, vision.DEFAULT
        return np.array(
            [
                [
                    self._cam,
                    len(CLASSES),
                    settings.min_component_area,
                    settings.min_blob_area,
                    settings.edge_columns,
                    self.height,
                    self.width,
                    model.nbody,
                    model.ngeom,
                    model.ncam,
                ]
            ]
        )

    def _make_scratch(self) -> None:
        """Allocate the frame's scratch, with views of the label image and the feature rows
        it writes in front.
        """
        lay = self._layout[0]
        self._work = np.zeros(lay[kernels.L_SIZE], np.int64)
        img = self._work[lay[kernels.L_IMG] : lay[kernels.L_FEAT]].view(np.uint8)
        self._labels = img[: self.height * self.width].reshape(self.height, self.width)
        feat = self._work[lay[kernels.L_FEAT] : lay[kernels.L_CLIP]].view(np.float64)
        self._features = feat.reshape(OCCLUDER + 1, kernels.FEATURES)
        n = len(CLASSES)
        summary = lay[kernels.L_SUMMARY]
        self._summary = self._work[summary : summary + kernels.SUMMARY * n].view(np.float64)
        self._bboxes = self._work[lay[kernels.L_BBOXES] :][: kernels.BBOX * n]
        self._data = None  # the mjData views are rebound at the next frame

    def follow_camera(self, physics) -> None:
        """Take up a change of the camera's field of view in the model (a reality-gap profile
        draws one an episode); its pose is read every frame anyway.
        """
        if float(physics.model.ptr.cam_fovy[self._cam]) != self._fovy:
            self._compile(physics)

    # ----------------------------------------------------------------- per frame
    def labels(self, physics) -> np.ndarray:
        """The label image of the current state: (H, W) uint8, see :data:`LABELS`.

        Pixels that show no object are :data:`BACKGROUND`; the own goal, the keeper's wheels
        and anything else that only hides objects are :data:`OCCLUDER`.
        """
        self._frame(physics, draw=True)
        return self._labels.copy()

    def masks(self, physics) -> dict[str, np.ndarray]:
        """Boolean (H, W) masks keyed by class (see :data:`CLASSES`); a class not drawn is
        absent, as :func:`modsoccer.perception.vision.percept_from_masks` expects.
        """
        feat = self._frame(physics, draw=True)
        img = self._labels
        # A class drawn and then wholly hidden has an empty mask: vision says unseen.
        return {
            name: img == label for name, label in LABELS.items() if feat[label, kernels.O_DRAWN]
        }

    def percept(self, physics) -> Percept:
        """What the robot camera would see now, as :func:`modsoccer.perception.vision.extract`
        says it.
        """
        self._frame(physics)
        # Two short lists rather than the feature table: Python's part of the frame is much
        # of its cost.
        f, b = self._summary.tolist(), self._bboxes.tolist()
        ball = Blob(f[1], f[2], f[3], (b[0], b[1], b[2], b[3]), f[4], f[5]) if f[0] else None
        goal = Blob(f[7], f[8], f[9], (b[7], b[8], b[9], b[10]), f[10], f[11]) if f[6] else None
        keeper = (
            Blob(f[13], f[14], f[15], (b[14], b[15], b[16], b[17]), f[16], f[17]) if f[12] else None
        )
        lines = Lines(f[21], (b[21], b[22], b[23], b[24]), (b[25], b[26], b[27])) if f[18] else None
        return Percept(self.width, self.height, ball, goal, keeper, lines)

    def _frame(self, physics, draw: bool = False) -> np.ndarray:
        """Run the frame kernel: the features (rows by label, see
        :mod:`modsoccer.perception._kernels`) and, with ``draw``, the label image, into the
        projector's buffers, both overwritten next call.
        """
        data = physics.data.ptr
        if data is not self._data:
            if physics.model.ptr is not self._model:
                self._compile(physics)
            self._bind(data)
        if self._copies:
            for block, source in self._copies:
                block[:] = source.ravel()
        if draw:
            self._work[kernels.W_DRAW] = 1
            try:
                kernels.frame(*self._args)
            finally:
                self._work[kernels.W_DRAW] = 0
        else:
            kernels.frame(*self._args)
        return self._features

    def _bind(self, data) -> None:
        """Point the kernel at an mjData's arrays.

        They lie in one buffer, in order: one view spanning them is the kernel's block, and
        the work header says where each starts (one argument rather than six, which halves
        the cost of the call). Should the layout ever differ, a private block is filled by
        copying at every frame.
        """
        arrays = (
            data.xpos,
            data.xmat,
            data.geom_xpos,
            data.geom_xmat,
            data.cam_xpos,
            data.cam_xmat,
        )
        shared = spanning_view(arrays, writeable=False)  # the kernel never writes them
        if shared is not None:
            block, offsets = shared
            self._copies = ()
        else:
            sizes = [a.size for a in arrays]
            offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]).tolist()
            block = np.zeros(sum(sizes))
            self._copies = tuple(
                (block[o : o + a.size], a) for o, a in zip(offsets, arrays, strict=True)
            )
        self._work[kernels.W_XPOS : kernels.W_CAM_XMAT + 1] = offsets
        self._data = data  # the views stay valid as long as this mjData lives
        self._args = (block, self._itab, self._ftab, self._work)
