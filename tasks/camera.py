"""Off-screen camera rendering that reuses its scene between frames.

``dm_control.composer``'s ``MJCFCamera`` builds a new ``mjvScene`` for every frame, which on
Mesa's llvmpipe costs about as much as the render itself. :class:`FastCamera` keeps one
``dm_control.mujoco.Camera`` per physics instance and only updates and renders it.
"""

from __future__ import annotations

import mujoco
import numpy as np
from dm_control.composer.observation import observable
from dm_control.mujoco import engine
from dm_env import specs

from modsoccer.world import gl


def _unlit(physics, scene) -> None:
    """Drop the scene's lights: every material then shows its exact (emissive) rgba."""
    scene.ptr.nlight = 0


def shade(scene, emission: float, ambient: float, diffuse: float) -> None:
    """Light a scene: every geom's emission set to ``emission``, the headlight's ambient and
    the other lights' diffuse term to ``ambient`` and ``diffuse`` (per colour channel).

    The materials are fully emissive (for the robot camera's flat colours); turning emission
    down and the lights up gives them MuJoCo's shading, faces away from the sun darker.
    """
    for geom in scene.geoms[: scene.ngeom]:  # one access: each builds every slot's tuple
        geom.emission = emission
    for i in range(scene.nlight):
        light = scene.lights[i]
        if light.headlight:
            light.ambient[:] = ambient
        else:
            light.diffuse[:] = diffuse


def camera(
    physics, element, height: int, width: int, lit: bool = False, scene_callback=None
) -> engine.Camera:
    """A persistent renderer for an MJCF camera element (or a camera name).

    Args:
        physics: The physics to render.
        element: An MJCF ``camera`` element, or a camera's full name.
        height: Image height, pixels.
        width: Image width, pixels.
        lit: Keep the scene's lights (for the overview); robot cameras render unlit, so that
            colours do not depend on pose or lighting.
        scene_callback: ``(physics, scene)`` called before each render, in place of the
            default (none when ``lit``, else dropping the lights).

    """
    camera_id = element if isinstance(element, str) else physics.bind(element).element_id
    cam = engine.Camera(
        physics,
        height=height,
        width=width,
        camera_id=camera_id,
        scene_callback=scene_callback or (None if lit else _unlit),
    )
    gl.track(physics)  # its GL context is freed at exit even if it is never closed
    return cam


def render(cam: engine.Camera, segmentation: bool = False) -> np.ndarray:
    """One frame: (H, W, 3) uint8 RGB, or (H, W, 2) int32 (object id, object type).

    The image is copied out of the renderer's buffer, so the next frame never changes it.
    """
    return np.ascontiguousarray(cam.render(segmentation=segmentation))


def segmentation_masks(seg: np.ndarray, geoms: dict[str, list[int]]) -> dict[str, np.ndarray]:
    """Boolean (H, W) masks of objects in a segmentation frame: MuJoCo's own ground truth.

    Args:
        seg: ``render(cam, segmentation=True)``: (H, W, 2) object id and object type.
        geoms: Geom ids per object name, as ``SoccerTask.object_geoms`` gives them.
    """
    is_geom = seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM
    return {name: is_geom & np.isin(seg[..., 0], ids) for name, ids in geoms.items()}


class FastCamera(observable.Observable):
    """The robot-camera observable: RGB frames from a persistent :func:`camera`.

    Attributes:
        scene_hook: ``(physics, scene)`` called before each render in place of dropping the
            lights, or ``None`` (the flat, unlit default). A reality-gap profile
            (:mod:`modsoccer.perception.reality`) lights and recolours the scene through it.
        frame_hook: ``(image) -> image`` applied to each rendered frame, or ``None``: the
            camera's sensor and link (noise, blur, compression, latency) in a profile.
    """

    def __init__(self, element, height: int, width: int) -> None:
        super().__init__(
            update_interval=1, buffer_size=None, delay=None, aggregator=None, corruptor=None
        )
        self._element = element
        self._height = height
        self._width = width
        self._cache: tuple[object, engine.Camera] | None = None
        self.scene_hook = None
        self.frame_hook = None

    @property
    def array_spec(self) -> specs.Array:
        """(H, W, 3) uint8."""
        return specs.Array((self._height, self._width, 3), np.uint8, name="camera")

    def _callable(self, physics):
        # Called at every reset; build the renderer once per compiled model.
        model = physics.model.ptr
        if self._cache is None or self._cache[0] is not model:
            cam = camera(
                physics, self._element, self._height, self._width, scene_callback=self._scene
            )
            self._cache = (model, cam)
        cam = self._cache[1]
        return lambda: self._frame(cam)

    def _scene(self, physics, scene) -> None:
        (self.scene_hook or _unlit)(physics, scene)

    def _frame(self, cam: engine.Camera) -> np.ndarray:
        image = render(cam)
        return image if self.frame_hook is None else self.frame_hook(image)
