"""The field and its objects as a ``foxglove.SceneUpdate``, so that Foxglove's 3D panel draws
a recording's scene: the carpet, lines, walls and goals in the ``world`` frame, and the car,
ball and keeper in their own frames (``/tf``), which carry them along.

Every visual geom of the model (collision geoms, group 3, left out) becomes a primitive of its
MuJoCo shape and colour, posed relative to the frame of the object it belongs to (known by its
name's prefix, ``car/...``) as the poses stood after a reset. Wheels keep the pose they had
then: the panel shows where the robots are, not how their wheels steer.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

MOVING = ("car", "ball", "keeper")  # objects with a frame of their own in /tf
COLLISION_GROUP = 3


def _frame_pose(observation, name: str) -> tuple[np.ndarray, float] | None:
    """An object's ground frame, ``(origin, yaw)``, as ``/tf`` publishes it."""
    pose = observation["ball_pos"] if name == "ball" else observation[f"{name}_pose"]
    if np.isnan(pose).any():
        return None
    yaw = 0.0 if name == "ball" else float(pose[2])
    return np.array([pose[0], pose[1], 0.0]), yaw


def _shape(geom_type: int, size: np.ndarray) -> tuple[str, tuple[float, float, float]] | None:
    """The Foxglove primitive kind and its size (full extents, metres) of a MuJoCo geom."""
    t = mujoco.mjtGeom
    if geom_type == t.mjGEOM_BOX:
        return "cubes", tuple(2 * size)
    if geom_type == t.mjGEOM_PLANE:
        return "cubes", (2 * size[0], 2 * size[1], 0.001)
    if geom_type in (t.mjGEOM_SPHERE, t.mjGEOM_ELLIPSOID):
        radii = size if geom_type == t.mjGEOM_ELLIPSOID else np.repeat(size[0], 3)
        return "spheres", tuple(2 * radii)
    if geom_type in (t.mjGEOM_CYLINDER, t.mjGEOM_CAPSULE):
        ends = 2 * size[0] if geom_type == t.mjGEOM_CAPSULE else 0.0
        return "cylinders", (2 * size[0], 2 * size[0], 2 * size[1] + ends)
    return None  # meshes, heightfields: none in modsoccer's models


def scene_update(physics, observation, stamp_ns: int = 0):
    """A ``foxglove.SceneUpdate`` of the scene after a reset (``observation`` is its).

    Returns one entity a frame (``world`` and each moving object the task has), locked to
    its frame, with no lifetime: Foxglove keeps it until a newer update replaces it.
    """
    from foxglove_schemas_protobuf.Color_pb2 import Color
    from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
    from foxglove_schemas_protobuf.CylinderPrimitive_pb2 import CylinderPrimitive
    from foxglove_schemas_protobuf.Pose_pb2 import Pose
    from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
    from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
    from foxglove_schemas_protobuf.SpherePrimitive_pb2 import SpherePrimitive
    from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
    from google.protobuf.timestamp_pb2 import Timestamp

    model, data = physics.model, physics.data
    stamp = Timestamp(seconds=stamp_ns // 1_000_000_000, nanos=stamp_ns % 1_000_000_000)
    frames = {"world": (np.zeros(3), 0.0)}
    for name in MOVING:
        pose = _frame_pose(observation, name)
        if pose is not None:
            frames[name] = pose
    entities = {
        name: SceneEntity(timestamp=stamp, frame_id=name, id=f"modsoccer/{name}", frame_locked=True)
        for name in frames
    }
    kinds = {"cubes": CubePrimitive, "spheres": SpherePrimitive, "cylinders": CylinderPrimitive}
    quat = np.zeros(4)
    for i in range(model.ngeom):
        if model.geom_group[i] == COLLISION_GROUP:
            continue
        shape = _shape(int(model.geom_type[i]), np.asarray(model.geom_size[i]))
        prefix = (model.id2name(i, "geom") or "").split("/")[0]
        frame = prefix if prefix in MOVING else "world"
        if shape is None or frame not in frames:
            continue
        origin, yaw = frames[frame]
        c, s = math.cos(-yaw), math.sin(-yaw)
        to_frame = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        position = to_frame @ (data.geom_xpos[i] - origin)
        mujoco.mju_mat2Quat(quat, (to_frame @ data.geom_xmat[i].reshape(3, 3)).ravel())
        mat = model.geom_matid[i]
        rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[i]
        kind, size = shape
        getattr(entities[frame], kind).append(
            kinds[kind](
                pose=Pose(
                    position=Vector3(x=position[0], y=position[1], z=position[2]),
                    orientation=Quaternion(w=quat[0], x=quat[1], y=quat[2], z=quat[3]),
                ),
                size=Vector3(x=size[0], y=size[1], z=size[2]),
                color=Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3]),
            )
        )
    return SceneUpdate(entities=list(entities.values()))
