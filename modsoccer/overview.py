"""The overview camera, rendered for people: lit, shadowed and anti-aliased.

Robot cameras must render flat (no light, no shadow, no multisampling: their colour thresholds
depend on it), and in MuJoCo shadows and multisampling belong to the rendering *context*
(``mjr_makeContext`` reads ``visual/quality`` once), which every camera of a dm_control physics
shares. So the lit overview gets a context of its own, made while the model's quality asks for
a shadow map and multisampling and restored right after; its scene callback turns the
materials' emission down (they are fully emissive, for the robot's flat colours) and the
lights up. The robot camera's context, scene and images are untouched.

``python -m modsoccer.overview`` measures what a frame costs, lit and flat.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np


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
            slower than 2048 in any measurement (``python -m modsoccer.overview``) and draws
            soft but clear shadows at this size (docs/decisions.md has the figures).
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
        gl = _render.Renderer(max_width=settings.width, max_height=settings.height)
        quality.shadowsize, quality.offsamples = settings.shadow_size, settings.samples
        try:
            mujoco_context = wrapper.MjrContext(physics.model, gl)
        finally:
            quality.shadowsize, quality.offsamples = saved
        self.contexts = engine.Contexts(gl=gl, mujoco=mujoco_context)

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

        from modsoccer.tasks.camera import camera

        self.settings = s = settings or OverviewSettings()
        self._own: _OwnContexts | None = None
        if not s.lit:
            self._camera = camera(physics, "overview", s.height, s.width, lit=True)
            return
        from modsoccer import _gl

        self._own = _OwnContexts(physics, s)
        _gl.track(self._own)  # freed at exit even if never closed (OSMesa needs it freed early)
        self._camera = engine.Camera(
            self._own, s.height, s.width, camera_id="overview", scene_callback=self._shade
        )

    def _shade(self, physics, scene) -> None:
        s = self.settings
        for i in range(scene.ngeom):
            geom = scene.geoms[i]
            geom.emission = s.emission
        for i in range(scene.nlight):
            light = scene.lights[i]
            if light.headlight:
                light.ambient[:] = s.ambient
            else:
                light.diffuse[:] = s.diffuse

    def __call__(self) -> np.ndarray:
        """One frame, (H, W, 3) uint8 RGB, copied out of the renderer's buffer."""
        return np.ascontiguousarray(self._camera.render())

    def close(self) -> None:
        """Free the lit renderer's own contexts (the flat one shares the physics')."""
        if self._own is not None:
            self._own.free()
            self._own = None


def frame_cost(
    settings: OverviewSettings, frames: int = 10, repeats: int = 3, seed: int = 0
) -> float:
    """Milliseconds an overview frame costs (the best of ``repeats`` blocks of ``frames``: the
    machine is shared), on a ``shoot_avoid`` scene after a short drive.
    """
    import modsoccer

    env = modsoccer.load("shoot_avoid", seed=seed, render_camera=False)
    env.reset()
    for _ in range(10):
        env.step(modsoccer.ACTIONS.index("forward_left"))
    overview = Overview(env.physics, settings)
    try:
        overview()  # the first frame builds GL state
        best = float("inf")
        for _ in range(repeats):
            start = time.perf_counter()
            for _ in range(frames):
                overview()
            best = min(best, time.perf_counter() - start)
        return 1e3 * best / frames
    finally:
        overview.close()
        env.close()


def main() -> None:
    """Print the cost of an overview frame, lit with several shadow maps and flat."""
    import dataclasses

    base = OverviewSettings()
    variants = {
        "flat": dataclasses.replace(base, lit=False),
        "lit, no shadow, no MSAA": dataclasses.replace(base, shadow_size=0, samples=0),
        "lit, 4x MSAA, no shadow": dataclasses.replace(base, shadow_size=0),
        "lit, 4x MSAA, shadow 1024 (default)": base,
        "lit, 4x MSAA, shadow 2048": dataclasses.replace(base, shadow_size=2048),
        "lit, 4x MSAA, shadow 4096": dataclasses.replace(base, shadow_size=4096),
    }
    print(f"overview {base.width} x {base.height}, ms a frame:")
    for name, settings in variants.items():
        print(f"  {name:38s} {frame_cost(settings):6.1f}")


if __name__ == "__main__":
    main()
