"""The overview camera, rendered for people: lit, shadowed and anti-aliased.

Robot cameras must render flat (no light, no shadow, no multisampling: their colour thresholds
depend on it), and in MuJoCo shadows and multisampling belong to the rendering *context*
(``mjr_makeContext`` reads ``visual/quality`` once), which every camera of a dm_control physics
shares. So the lit overview gets a context of its own, made while the model's quality asks for
a shadow map and multisampling and restored right after; its scene callback turns the
materials' emission down (they are fully emissive, for the robot's flat colours) and the
lights up. The robot camera's context, scene and images are untouched.

``modsoccer bench --section outputs`` (or ``python -m modsoccer.experiments.bench.outputs``)
measures what a frame costs, lit and flat.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from modsoccer.tasks.camera import camera, shade
from modsoccer.world import gl


@dataclass(frozen=True)
class OverviewSettings:
    """How the overview camera renders.

    Attributes:
        height: Frame height, pixels.
        width: Frame width, pixels (at most the model's offscreen width, 1280).
        lit: Shade with MuJoCo's lights, shadows and multisampling; ``False`` renders the
            flat, emissive look of the robot camera, at about a sixth of the cost.
        shadow_size: Shadow map size, pixels (0: no shadows). On llvmpipe the shadow pass
            costs more than the rest of a lit frame, growing with the map; 1024 was never
            slower than 2048 in any measurement (``modsoccer bench --section outputs``) and
            draws soft but clear shadows at this size (docs/decisions.md has the figures).
        samples: Multisamples (anti-aliasing), 0 for none.
        emission: Emission of every material in the overview (the robot's view uses 1).
        ambient: Ambient light of the headlight, per colour channel.
        diffuse: Diffuse light of the field's sun, per colour channel.
    """

    height: int = 448
    width: int = 768
    lit: bool = True
    shadow_size: int = 1024
    samples: int = 4
    emission: float = 0.25
    ambient: float = 0.35
    diffuse: float = 0.7


class _OwnContexts:
    """The physics as ``engine.Camera`` sees it, with rendering contexts of its own."""

    def __init__(self, physics, settings: OverviewSettings) -> None:
        from dm_control import _render
        from dm_control.mujoco import engine, wrapper

        self._physics = physics
        quality = physics.model.ptr.vis.quality
        saved = (quality.shadowsize, quality.offsamples)
        renderer = _render.Renderer(max_width=settings.width, max_height=settings.height)
        quality.shadowsize, quality.offsamples = settings.shadow_size, settings.samples
        try:
            mujoco_context = wrapper.MjrContext(physics.model, renderer)
        finally:
            quality.shadowsize, quality.offsamples = saved
        self.contexts = engine.Contexts(gl=renderer, mujoco=mujoco_context)

    @property
    def model(self):  # noqa: D102
        return self._physics.model

    @property
    def data(self):  # noqa: D102
        return self._physics.data

    def free(self) -> None:
        """Free the contexts (MuJoCo's first: it lives on the GL context)."""
        self.contexts.mujoco.free()
        self.contexts.gl.free()


class Overview:
    """A renderer of a task's ``overview`` camera.

    Args:
        physics: The task's physics, after its first reset (cameras need a compiled model).
        settings: Size and look.
    """

    def __init__(self, physics, settings: OverviewSettings | None = None) -> None:
        from dm_control.mujoco import engine

        self.settings = s = settings or OverviewSettings()
        self._own: _OwnContexts | None = None
        if not s.lit:
            self._camera = camera(physics, "overview", s.height, s.width, lit=True)
            return
        self._own = _OwnContexts(physics, s)
        gl.track(self._own)  # freed at exit even if never closed (OSMesa needs it freed early)
        self._camera = engine.Camera(
            self._own, s.height, s.width, camera_id="overview", scene_callback=self._shade
        )

    def _shade(self, physics, scene) -> None:
        s = self.settings
        shade(scene, s.emission, s.ambient, s.diffuse)

    def __call__(self) -> np.ndarray:
        """One frame, (H, W, 3) uint8 RGB, copied out of the renderer's buffer."""
        return np.ascontiguousarray(self._camera.render())

    def close(self) -> None:
        """Free the lit renderer's own contexts (the flat one shares the physics')."""
        if self._own is not None:
            self._own.free()
            self._own = None
