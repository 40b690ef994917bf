"""Colour vision against MuJoCo itself: HSV masks vs the segmentation render of the same camera.

Frames come from seeded rollouts of ``shoot_avoid`` driven by a mix of held random primitives
and the scripted chase (the same mix as :func:`modsoccer.experiments.diagnostics.coverage`),
so that ball, goal and keeper are seen near and far, whole and cut by the image border.
"""

from __future__ import annotations

import numpy as np
import pytest

import modsoccer
from modsoccer import states, vision
from modsoccer.control.scripted import chase_policy
from modsoccer.tasks.camera import camera, render, segmentation_masks

EPISODES = 5
STEPS = 60
MIN_PIXELS = 20  # IoU is only meaningful where the object covers this many pixels


@pytest.fixture(scope="module")
def episodes() -> list[list[tuple[np.ndarray, dict[str, np.ndarray]]]]:
    """Per episode, the (RGB frame, segmentation masks) pairs of every step."""
    env = modsoccer.load("shoot_avoid", seed=7)
    rng = np.random.default_rng(7)
    chase = chase_policy(rng)
    out = []
    cam, cam_physics = None, None
    for _ in range(EPISODES):
        timestep = env.reset()
        if env.physics is not cam_physics:  # one persistent renderer per physics
            height, width = timestep.observation["camera"].shape[:2]
            cam, cam_physics = camera(env.physics, env.task.car.camera, height, width), env.physics
        geoms = env.task.object_geoms(env.physics)
        frames, action = [], None
        for _ in range(STEPS):
            seg = render(cam, segmentation=True)
            frames.append((timestep.observation["camera"], segmentation_masks(seg, geoms)))
            if timestep.last():
                break
            if rng.uniform() < 0.2:
                action = None if rng.uniform() < 0.3 else int(rng.integers(7))
            timestep = env.step(chase(timestep.observation) if action is None else action)
        out.append(frames)
    env.close()
    return out


def _states(percepts: list[vision.Percept]) -> list[int]:
    """Composite (shooting x avoiding) states of one episode, lost memory included."""
    space = states.shoot_avoid_space()
    space.reset()
    return [space.encode(p) for p in percepts]


def test_every_object_is_seen_in_the_frames(episodes):
    frames = [f for ep in episodes for f in ep]
    for name in vision.OBJECTS:
        seen = sum(seg[name].sum() >= MIN_PIXELS for _, seg in frames)
        assert seen >= 10, f"{name} covers >= {MIN_PIXELS} px in only {seen} frames"


def test_colour_masks_match_segmentation(episodes):
    ious: dict[str, list[float]] = {name: [] for name in vision.OBJECTS}
    for image, seg in (f for ep in episodes for f in ep):
        hsv = vision.masks(image)
        for name in vision.OBJECTS:
            if seg[name].sum() >= MIN_PIXELS:
                union = (hsv[name] | seg[name]).sum()
                ious[name].append((hsv[name] & seg[name]).sum() / union)
    for name, values in ious.items():
        assert min(values) >= 0.95, f"{name}: IoU min {min(values):.3f} mean {np.mean(values):.3f}"


def test_state_from_colour_equals_state_from_segmentation(episodes):
    agree = total = 0
    for ep in episodes:
        height, width = ep[0][0].shape[:2]
        colour = _states([vision.extract(image) for image, _ in ep])
        truth = _states([vision.percept_from_masks(seg, width, height) for _, seg in ep])
        agree += sum(a == b for a, b in zip(colour, truth, strict=True))
        total += len(ep)
    assert agree / total >= 0.99, f"states agree in {agree}/{total} frames"


def _corrupt(image: np.ndarray, gain: float, rng: np.random.Generator) -> np.ndarray:
    noisy = image.astype(np.float32) * gain + rng.normal(0.0, 10.0, image.shape)
    return np.clip(np.rint(noisy), 0, 255).astype(np.uint8)


@pytest.mark.parametrize("gain", [0.8, 1.2])
def test_state_survives_noise_and_brightness(episodes, gain):
    rng = np.random.default_rng(11)
    agree = total = 0
    for ep in episodes:
        clean = _states([vision.extract(image) for image, _ in ep])
        noisy = _states([vision.extract(_corrupt(image, gain, rng)) for image, _ in ep])
        agree += sum(a == b for a, b in zip(clean, noisy, strict=True))
        total += len(ep)
    assert agree / total >= 0.95, f"gain {gain}: states agree in {agree}/{total} frames"
