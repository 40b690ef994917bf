"""Every MJCF scene compiles on its own and steps 10 s under random controls without a warning."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from modsoccer.world.assets import MODELS, mjcf_path

SCENES = [m for m in MODELS if m != "field"]


@pytest.mark.parametrize("model", SCENES)
def test_scene_steps_ten_seconds_of_random_control_without_warning(model):
    m = mujoco.MjModel.from_xml_path(str(mjcf_path(model, "scene.xml")))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    for _ in range(int(10.0 / m.opt.timestep)):
        if m.nu:
            d.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(m, d)
    assert sum(w.number for w in d.warning) == 0
    assert np.isfinite(d.qpos).all()


@pytest.mark.parametrize("model", MODELS)
def test_every_element_of_a_model_is_named(model):
    path = mjcf_path(model) if model == "field" else mjcf_path(model, "scene.xml")
    m = mujoco.MjModel.from_xml_path(str(path))
    kinds = {
        mujoco.mjtObj.mjOBJ_BODY: m.nbody,
        mujoco.mjtObj.mjOBJ_GEOM: m.ngeom,
        mujoco.mjtObj.mjOBJ_JOINT: m.njnt,
        mujoco.mjtObj.mjOBJ_SITE: m.nsite,
        mujoco.mjtObj.mjOBJ_ACTUATOR: m.nu,
        mujoco.mjtObj.mjOBJ_CAMERA: m.ncam,
    }
    assert [
        (k, i) for k, n in kinds.items() for i in range(n) if not mujoco.mj_id2name(m, k, i)
    ] == []
