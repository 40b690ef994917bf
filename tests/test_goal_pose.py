"""The goal's blob from its pose fitted to the frame (``modsoccer.perception.goal_pose``): the
fit's silhouette model draws what the projected path draws, a blurred and compressed frame
fitted gives the projected path's goal, and a clean frame keeps the mask's blob.
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np
import pytest

import modsoccer
from modsoccer import states
from modsoccer.errors import UsageError
from modsoccer.perception import adaptive, goal_pose, unmix, vision
from modsoccer.perception.percept import Percept
from modsoccer.perception.projection import Projector


@functools.cache
def _frame(steps: int):
    """Seed 0's environment after ``steps`` steps of primitive 0 into its first episode, its
    camera frame, the projected path's goal then, and the camera's true pose as the fit
    parameterises it.
    """
    env = modsoccer.load("shoot_avoid", seed=0)
    timestep = env.reset()
    for _ in range(steps):
        timestep = env.step(0)
    projector = Projector(env)
    cam = projector._cam
    pos = env.physics.data.cam_xpos[cam].copy()
    mat = env.physics.data.cam_xmat[cam].reshape(3, 3).copy()
    yaw = math.atan2(mat[0, 0], -mat[1, 0])
    tilt = math.asin(mat[:, 1] @ np.array([math.cos(yaw), math.sin(yaw), 0.0]))
    level = goal_pose.camera_axes(yaw, tilt)
    roll = math.atan2(mat[:, 0] @ level[:, 1], mat[:, 0] @ level[:, 0])
    truth = projector.percept(env.physics).goal
    return env, timestep.observation["camera"].copy(), truth, pos, np.array([yaw, tilt, roll])


def _degraded(image: np.ndarray) -> np.ndarray:
    blurred = cv2.GaussianBlur(image, (0, 0), 0.5)
    _, data = cv2.imencode(
        ".jpg", cv2.cvtColor(blurred, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 70]
    )
    return cv2.imdecode(data, cv2.IMREAD_COLOR_RGB)


def _state(blob) -> str:
    space = states.GoalSpace()
    return space.describe(space.encode(Percept(128, 112, goal=blob)))


def test_the_fit_draws_the_goal_as_the_projected_path_does():
    env, _, _, pos, angles = _frame(10)
    fit = goal_pose.GoalFit(env)
    fit._build(env.physics)
    cam = fit._projector._cam
    assert np.allclose(goal_pose.camera_axes(*angles).ravel(), env.physics.data.cam_xmat[cam])
    drawn = fit._projector.mask(pos, goal_pose.camera_axes(*angles))
    assert drawn.sum() > 300
    coverage = np.empty(drawn.shape)
    camera = fit._camera.copy()
    camera[0] = pos[2]
    goal_pose._coverage(np.array([*pos[:2], *angles]), fit._corners, camera, 0, 0, 1.0, coverage)
    # Pixel centres inside the outline, as the rasteriser fills them.
    assert np.array_equal(coverage >= 0.5, drawn)


def _fitted(env, frame: np.ndarray):
    shares: dict = {}
    masks = adaptive.adaptive_masks(frame, shares=shares)
    seen = vision.percept_from_masks(masks, 128, 112, adaptive.ADAPTIVE).goal
    fit = goal_pose.GoalFit(env, adaptive.ADAPTIVE)
    return fit, seen, fit.blob(frame, masks, shares["goal"], seen)


def test_a_blurred_compressed_frame_fitted_gives_the_projected_goal():
    env, image, truth, _, _ = _frame(10)
    fit, seen, fitted = _fitted(env, _degraded(image))
    assert fit.stats.fitted == 1
    assert fitted is not seen
    assert abs(fitted.area / truth.area - 1) < 0.02
    assert abs(fitted.left_height - truth.left_height) <= 2
    assert abs(fitted.right_height - truth.right_height) <= 2
    assert _state(fitted) == _state(truth)


ILL_CONDITIONED = (
    "the outer columns' extents are ill-conditioned: the fit matches the silhouette's area, "
    "not its right side's 6 rows (docs/decisions.md)"
)


@pytest.mark.xfail(strict=True, reason=ILL_CONDITIONED)
def test_the_first_frame_fitted_gives_the_projected_edge_heights():
    env, image, truth, _, _ = _frame(0)
    _, _, fitted = _fitted(env, _degraded(image))
    assert abs(fitted.area / truth.area - 1) < 0.02
    assert abs(fitted.right_height - truth.right_height) <= 2


def test_a_clean_frame_keeps_the_masks_blob():
    env, image, _, _, _ = _frame(0)
    shares: dict = {}
    masks = adaptive.adaptive_masks(image, shares=shares)
    assert goal_pose.binary(shares["goal"])
    seen = vision.percept_from_masks(masks, 128, 112, adaptive.ADAPTIVE).goal
    fit = goal_pose.GoalFit(env, adaptive.ADAPTIVE)
    assert fit.blob(image, masks, shares["goal"], seen) is seen
    assert fit.stats.fallback == {"binary": 1}
    assert not goal_pose.binary(_shares(_degraded(image)))


def _shares(frame: np.ndarray) -> np.ndarray:
    shares: dict = {}
    adaptive.adaptive_masks(frame, shares=shares)
    return shares["goal"]


def test_the_share_map_is_the_one_refine_decides_by():
    env, image, _, _, _ = _frame(0)
    frame = _degraded(image)
    raw = adaptive._in_range(adaptive.corrected_hsv(frame), adaptive.ADAPTIVE.goal)
    mask, share = unmix.refine_with_shares(frame, raw)
    assert np.array_equal(mask, unmix.refine(frame, raw))
    assert share.min() >= 0.0 and share.max() <= 1.0
    assert np.array_equal(share >= 0.5, mask > 0)


def test_fitting_the_goal_needs_the_environment():
    with pytest.raises(UsageError):
        adaptive.perceiver("adaptive", fit_goal=True)
