"""The compiled camera path (:mod:`modsoccer.perception._blobs`) against OpenCV's: the same
HSV on every colour, the same percepts, and so the same discrete states, on rendered frames
clean and perturbed, and on random masks full of noise pieces.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from modsoccer import states, vision
from modsoccer.perception import _blobs, adaptive
from modsoccer.perception.switch import open_env


def test_hsv_is_opencv_s_on_every_colour():
    colours = np.arange(1 << 24, dtype=np.uint32)
    image = np.stack([colours >> 16, (colours >> 8) & 255, colours & 255], axis=-1)
    image = image.astype(np.uint8).reshape(4096, 4096, 3)
    out = np.empty_like(image)
    _blobs.hsv(image, _blobs.tables(), out)
    assert np.array_equal(out, cv2.cvtColor(image, cv2.COLOR_RGB2HSV))


@pytest.mark.parametrize("profile", ["clean", "lab", "harsh"])
def test_rollout_frames_give_opencv_s_percepts_and_states(profile):
    """Seeded rollouts under a profile: fixed and adaptive vision, compiled and OpenCV, agree
    field for field on every frame, and the composite states they encode are the same."""
    env, _ = open_env("shoot_avoid", 3, "camera", profile=profile)
    rng = np.random.default_rng(3)
    compiled, reference = states.shoot_avoid_space(), states.shoot_avoid_space()
    timestep = env.reset()
    seen = 0
    for _ in range(120):
        image = timestep.observation["camera"]
        new, old = vision.extract(image), vision.reference_extract(image)
        assert new == old
        assert compiled.encode(new) == reference.encode(old)
        masks = adaptive.adaptive_masks(image)
        assert vision.percept_from_masks(masks, 128, 112) == vision.reference_percept(
            masks, 128, 112
        )
        seen += new.ball is not None and new.goal is not None
        if timestep.last():
            timestep = env.reset()
            compiled.reset()
            reference.reset()
        else:
            timestep = env.step(int(rng.integers(7)))
    env.close()
    assert seen > 10


@pytest.mark.parametrize(("height", "width"), [(112, 128), (30, 37), (1, 9), (9, 1)])
def test_random_masks_give_opencv_s_percepts(height, width):
    """Noisy masks of odd sizes, many pieces dropped as noise, overlapping objects and runs
    to the image's edges."""
    rng = np.random.default_rng(height * width)
    for _ in range(60):
        density = rng.random((4, 1, 1)) * 0.6
        masks = dict(zip(vision.OBJECTS, rng.random((4, height, width)) < density, strict=True))
        assert vision.percept_from_masks(masks, width, height) == vision.reference_percept(
            masks, width, height
        )


def test_noisy_frames_and_other_settings_give_opencv_s_percepts():
    """Images of random colours (every pixel its own HSV) and stricter settings."""
    rng = np.random.default_rng(0)
    strict = vision.VisionSettings(
        ball=vision.ColourRange((175, 5), (200, 255), (150, 255)),
        min_component_area=5,
        min_blob_area=20,
        edge_columns=3,
    )
    for _ in range(40):
        image = rng.integers(0, 256, (112, 128, 3), dtype=np.uint8)
        image[rng.random((112, 128)) < 0.5] = (255, 20, 20)
        for settings in (vision.DEFAULT, strict):
            assert vision.extract(image, settings) == vision.reference_extract(image, settings)


def test_a_strided_image_is_measured_alike():
    image = np.zeros((112, 256, 3), np.uint8)
    image[20:40, 30:70] = (255, 20, 20)
    view = image[:, ::2]
    assert vision.extract(view) == vision.reference_extract(np.ascontiguousarray(view))
