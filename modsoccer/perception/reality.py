"""A reality-gap profile (:mod:`modsoccer.perception.profiles`) applied to an environment.

:func:`attach` hooks three places, none of which a clean profile touches:

- the start of every episode (composer's ``initialize_episode`` extra hook): a new draw, and
  the model changed by it: the camera's tilt and field of view, wheel friction, ball mass,
  and the keeper's speed;
- the robot camera's scene before each render (:attr:`FastCamera.scene_hook`): light and
  shading, and each object's paint;
- each rendered frame (:attr:`FastCamera.frame_hook`): blur, exposure, noise, JPEG, then the
  link's latency.

Each episode's draw is seeded by the environment's random state as the episode starts, which
it reads and never draws from: the episodes (starts, keeper) are those of the clean world with
the same seed, so a drop is measured on paired episodes, and one seed gives one world.
The camera's pose and field of view are the model's, so the projected path (which reads the
model) sees the camera as mounted this episode: the ground truth of what its frame shows, and
a camera pose that domain randomisation can vary without rendering.
"""

from __future__ import annotations

import colorsys
import dataclasses
import math
from collections import deque

import cv2
import mujoco
import numpy as np

from modsoccer.perception.percept import Percept
from modsoccer.perception.profiles import Draw, Profile, profile, sample
from modsoccer.tasks.camera import shade

# The paint each colour perturbation shifts, by the last part of the material's name.
_MATERIALS = {
    "ball": "ball",
    "target_goal": "goal",
    "keeper": "keeper",
    "line": "lines",
    "carpet": "carpet",
}
# Unlit, MuJoCo shows a material at 1.3 times its rgba (measured: carpet 0.5 -> 166); lit, at
# (emission + ambient + diffuse cos) times. At ``light`` = 1 the headlight's ambient gives 30 %
# of the unlit brightness and the sun the rest on the flat carpet (cos 0.894 for its
# direction), so the carpet keeps its clean colour and faces turned from the sun darken.
_UNLIT, _AMBIENT, _SUN = 1.3, 0.39, 1.3 * 0.7 / 0.894
_PROFILE_SALT = 0x5EA1  # keeps the draws' stream apart from anything else seeded by the state


def episode_seed(random_state) -> np.random.SeedSequence:
    """A seed for one episode's perturbations from the environment's random state as the
    episode starts (a ``numpy.random.RandomState``), without drawing from it.
    """
    _, key, pos, *_ = random_state.get_state()
    return np.random.SeedSequence([_PROFILE_SALT, int(pos), *key.tolist()])


def recolour(rgba: np.ndarray, hue_deg: float, saturation: float, value: float) -> np.ndarray:
    """``rgba`` (0..1) with its hue turned by ``hue_deg`` and saturation and value scaled."""
    h, s, v = colorsys.rgb_to_hsv(*rgba[:3])
    h = (h + hue_deg / 360.0) % 1.0
    r, g, b = colorsys.hsv_to_rgb(h, min(s * saturation, 1.0), min(v * value, 1.0))
    return np.array([r, g, b, rgba[3]], np.float32)


def tilted(quat: np.ndarray, degrees: float) -> np.ndarray:
    """A camera's ``quat`` pitched by ``degrees`` (up positive) about its own x axis (MuJoCo
    cameras look along their -z, with +y up).
    """
    half = math.radians(degrees) / 2
    out = np.zeros(4)
    mujoco.mju_mulQuat(
        out, np.asarray(quat, float), np.array([math.cos(half), math.sin(half), 0, 0])
    )
    return out


def sensor(image: np.ndarray, draw: Draw, rng: np.random.Generator) -> np.ndarray:
    """The camera's sensor and compression on one frame: blur, exposure, noise, JPEG, in the
    order light meets them (optics, gain, read noise, the encoder).
    """
    out = image
    blur = draw.get("blur", 0.0)
    if blur > 0:
        out = cv2.GaussianBlur(out, (0, 0), blur)
    gain, noise = draw.get("exposure"), draw.get("noise", 0.0)
    if gain is not None or noise > 0:
        f = out.astype(np.float32)
        if gain is not None:
            f *= gain
        if noise > 0:
            f += rng.normal(0.0, noise, f.shape).astype(np.float32)
        out = np.clip(f + 0.5, 0, 255).astype(np.uint8)
    quality = draw.get("jpeg")
    if quality is not None:
        # Channels swapped by cvtColor, not by a reversed view: the codec copies a strided
        # view slowly (the same bytes either way).
        bgr = cv2.cvtColor(out, cv2.COLOR_RGB2BGR)
        ok, data = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, round(quality)])
        out = cv2.imdecode(data, cv2.IMREAD_COLOR_RGB)
    return out


def refresh_constants(model: mujoco.MjModel) -> None:
    """Recompute the model's constants that derive from masses (``mj_setConst``), on scratch
    data so that the episode's state is untouched.

    A contact's softness is set against the inverse weights MuJoCo computed as it compiled
    (``body_invweight0``, ``dof_invweight0``): its regularisation is ``(1 - d) / d`` times
    their sum. A ball made lighter without them kept the nominal ball's regulariser, too
    small for its true inverse mass, so its contacts acted stiffer than their ``solref`` of
    0.04 s, which at the 0.02 s timestep is already MuJoCo's stability floor (two steps);
    heavier, the opposite mismatch. ``clean,ball_mass=0.6:0.6`` diverged
    (``mjWARN_BADQVEL`` / ``BADQPOS`` on the ball's free joint) in 2 of 20 scripted
    episodes, and ``harsh``'s world extremes in up to 3 of 20; with the constants
    recomputed, none of 160 (docs/decisions.md, "The physics divergence").
    """
    mujoco.mj_setConst(model, mujoco.MjData(model))


class RealityGap:
    """A profile's perturbations on one environment (see the module's docstring).

    Args:
        env: A modsoccer environment (its task's camera observable is hooked).
        prof: The profile, or its spec.

    Attributes:
        draw: The current episode's draw (``None`` before the first reset).
    """

    def __init__(self, env, prof: Profile | str) -> None:
        self.profile = profile(prof)
        self.env = env
        self.draw: Draw | None = None
        self._rng = np.random.default_rng(0)
        self._base: dict | None = None
        self._paint: dict[int, np.ndarray] = {}
        self._frames: deque = deque()
        names = set(self.profile.names())
        camera = env.task.task_observables["camera"]
        if names & {"light", "hue", "saturation", "value"}:
            camera.scene_hook = self._scene
        if names & {"blur", "exposure", "noise", "jpeg", "latency"}:
            camera.frame_hook = self._frame
        env.add_extra_hook("initialize_episode", self._episode)

    # ----------------------------------------------------------------- episode
    def _episode(self, physics, random_state) -> None:
        seeds = episode_seed(random_state).spawn(2)
        self.draw = sample(self.profile, np.random.default_rng(seeds[0]))
        self._rng = np.random.default_rng(seeds[1])  # the frames' noise
        self._frames.clear()
        if self._base is None:
            self._base = self._remember(physics)
        self._apply_world(physics)
        self._paint = self._paints(physics)

    def _remember(self, physics) -> dict:
        """The compiled model's nominal values of what the world perturbations change."""
        task, model = self.env.task, physics.model
        base = {"keeper": task.settings.keeper}
        car = physics.bind(task.car.mjcf_model.find_all("geom")).element_id
        wheels = [int(i) for i in car if model.id2name(i, "geom").endswith("wheel_collision")]
        carpet = model.name2id("carpet", "geom")
        cam = int(physics.bind(task.car.camera).element_id)
        base["camera"] = (cam, model.cam_quat[cam].copy(), float(model.cam_fovy[cam]))
        base["wheels"] = np.array(wheels)
        base["friction"] = model.geom_friction[wheels].copy()
        base["priority"] = model.geom_priority[wheels].copy()
        base["solref"] = model.geom_solref[wheels].copy()
        base["solimp"] = model.geom_solimp[wheels].copy()
        # With equal priorities MuJoCo takes the larger friction of the two geoms (the wheel's
        # 1.2 over the carpet's 1.0) and averages solref and solimp (solmix 1 each): a wheel
        # of higher priority with those averages sets its own friction and nothing else.
        base["mixed_solref"] = (base["solref"] + model.geom_solref[carpet]) / 2
        base["mixed_solimp"] = (base["solimp"] + model.geom_solimp[carpet]) / 2
        if task.has_ball:
            body = int(model.geom_bodyid[task.object_geoms(physics)["ball"][0]])
            base["ball"] = body
            base["mass"] = float(model.body_mass[body])
            base["inertia"] = model.body_inertia[body].copy()
        return base

    def _apply_world(self, physics) -> None:
        base, draw, model, task = self._base, self.draw, physics.model, self.env.task
        friction = draw.get("wheel_friction")
        if friction is not None:
            w = base["wheels"]
            model.geom_priority[w] = base["priority"] + 1
            model.geom_solref[w] = base["mixed_solref"]
            model.geom_solimp[w] = base["mixed_solimp"]
            model.geom_friction[w, 0] = base["friction"][:, 0] * friction
        mass = draw.get("ball_mass")
        if mass is not None and "ball" in base:
            model.body_mass[base["ball"]] = base["mass"] * mass
            model.body_inertia[base["ball"]] = base["inertia"] * mass
            refresh_constants(model.ptr)
        cam, quat, fovy = base["camera"]
        tilt, fov = draw.get("tilt"), draw.get("fov")
        if tilt is not None:
            model.cam_quat[cam] = tilted(quat, tilt)
        if fov is not None:
            model.cam_fovy[cam] = fovy + fov
        speed = draw.get("keeper_speed")
        if speed is not None:
            keeper = dataclasses.replace(base["keeper"], speed=base["keeper"].speed * speed)
            task.settings = dataclasses.replace(task.settings, keeper=keeper)

    def _paints(self, physics) -> dict[int, np.ndarray]:
        """Material id -> the episode's rgba, for the materials a colour draw shifts."""
        objects = self.draw.objects
        if not objects:
            return {}
        model = physics.model
        out = {}
        for mat in range(model.nmat):
            short = model.id2name(mat, "material").split("/")[-1]
            obj = _MATERIALS.get(short)
            if obj is None:
                continue
            out[mat] = recolour(
                model.mat_rgba[mat],
                objects.get("hue", {}).get(obj, 0.0),
                objects.get("saturation", {}).get(obj, 1.0),
                objects.get("value", {}).get(obj, 1.0),
            )
        return out

    # ----------------------------------------------------------------- frames
    def _scene(self, physics, scene) -> None:
        draw = self.draw
        if draw is None:  # composer renders once as it compiles, before any episode
            scene.ptr.nlight = 0
            return
        light = draw.get("light", 0.0)
        if light > 0:
            shade(scene, _UNLIT * (1.0 - light), _AMBIENT * light, _SUN * light)
        else:
            scene.ptr.nlight = 0
        if self._paint:
            for geom in scene.geoms[: scene.ngeom]:  # one access: each builds every slot's tuple
                paint = self._paint.get(int(geom.matid))
                if paint is not None:
                    geom.rgba[:] = paint

    def _frame(self, image: np.ndarray) -> np.ndarray:
        draw = self.draw
        if draw is None:
            return image
        out = sensor(image, draw, self._rng)
        latency = draw.get("latency", 0)
        if latency <= 0:
            return out
        frames = self._frames
        if not frames:  # the episode's first frame stands for those before it
            frames.extend([out] * latency)
        frames.append(out)
        return frames.popleft()


def attach(env, prof: Profile | str | None) -> RealityGap | None:
    """Apply ``prof`` to ``env`` from its next reset on; nothing (``None``) for a clean one."""
    prof = profile(prof)
    if prof.clean:
        return None
    return RealityGap(env, prof)


def delayed(gap: RealityGap, projector, env):
    """The projected path's ``perceive`` under ``gap``: the camera's field of view followed
    at each episode's start, and percepts delayed by the episode's latency, as the camera's
    frames are.
    """
    percepts: deque = deque()

    def perceive(timestep) -> Percept:
        if timestep.first():
            projector.follow_camera(env.physics)
            percepts.clear()
        percept = projector.percept(env.physics)
        latency = gap.draw.get("latency", 0)
        if latency <= 0:
            return percept
        if not percepts:
            percepts.extend([percept] * latency)
        percepts.append(percept)
        return percepts.popleft()

    return perceive
