"""Calibrated vision (issue 24's remedy (a), per episode): HSV boxes fitted to a few labelled
frames, then the image alone. On the clean world it reads what adaptive vision reads; on a
blurred, compressed frame its blobs come nearer the labels; in a seeded ``lab`` episode it
drops the chroma rim that adaptive vision reads as a keeper.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

import modsoccer
from modsoccer.control.scripted import mixed_policy
from modsoccer.errors import UsageError
from modsoccer.perception import adaptive, reality
from modsoccer.perception.projection import Projector
from modsoccer.perception.vision import ColourRange

SHAPE = (112, 128)


def _labels() -> dict[str, np.ndarray]:
    return {name: np.zeros(SHAPE, bool) for name in ("ball", "goal", "keeper", "lines")}


def _frame(quality: int = 60) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """A ball, a keeper and a goal on the carpet below the walls, blurred and JPEG'd, with
    the objects' true masks as labels.
    """
    image = np.empty((*SHAPE, 3), np.uint8)
    image[:] = (33, 166, 53)
    image[:20] = (73, 73, 83)
    labels = _labels()
    yy, xx = np.mgrid[: SHAPE[0], : SHAPE[1]]
    labels["ball"] = (xx - 40) ** 2 + (yy - 70) ** 2 <= 12**2
    labels["keeper"] = (xx >= 80) & (xx < 100) & (yy >= 30) & (yy < 45)
    labels["goal"] = (xx >= 40) & (xx < 70) & (yy >= 5) & (yy < 22)
    for name, rgb in (("ball", (255, 20, 20)), ("keeper", (255, 255, 20)), ("goal", (20, 60, 255))):
        image[labels[name]] = rgb
    image = cv2.GaussianBlur(image, (0, 0), 0.6)
    bgr = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    _, data = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, quality])
    return cv2.imdecode(data, cv2.IMREAD_COLOR_RGB), labels


def test_a_fitted_box_takes_the_object_and_leaves_its_rim():
    hsv = np.zeros((*SHAPE, 3), np.uint8)
    hsv[:] = (63, 200, 166)  # carpet
    label = np.zeros(SHAPE, bool)
    label[10:30, 10:30] = True
    hsv[label] = (30, 235, 250)  # the keeper
    hsv[40:42, 10:60] = (24, 150, 140)  # a rim of the keeper's hue, dimmer and paler
    base = adaptive.ADAPTIVE.keeper
    box = adaptive.fit_range([hsv], [label], base)
    inside = adaptive._in_range(hsv, box) > 0
    assert np.array_equal(inside, label)
    assert abs(box.hue[0] - base.hue[0]) <= adaptive.HUE_SLACK
    assert abs(box.hue[1] - base.hue[1]) <= adaptive.HUE_SLACK


def test_floors_stay_above_a_share_of_adaptives():
    hsv = np.zeros((*SHAPE, 3), np.uint8)
    label = np.zeros(SHAPE, bool)
    label[:20, :20] = True
    hsv[label] = (30, 235, 250)  # nothing else of the keeper's hue: any floor would do
    box = adaptive.fit_range([hsv], [label], adaptive.ADAPTIVE.keeper)
    assert box.sat[0] >= adaptive.FLOOR_SHARE * adaptive.ADAPTIVE.keeper.sat[0] - adaptive._Q
    assert box.val[0] >= adaptive.FLOOR_SHARE * adaptive.ADAPTIVE.keeper.val[0] - adaptive._Q


def test_an_object_too_small_in_the_labels_is_not_fitted():
    hsv = np.zeros((*SHAPE, 3), np.uint8)
    label = np.zeros(SHAPE, bool)
    label[0, : adaptive.MIN_LABELLED - 1] = True
    assert adaptive.fit_range([hsv], [label], ColourRange((168, 12), (90, 255), (60, 255))) is None


def test_the_red_window_wraps_round_zero():
    image, labels = _frame()
    calibrated = adaptive.Calibrated(frames=1)
    calibrated.calibrate(image, labels)
    lo, hi = calibrated.ranges["ball"].hue
    assert lo > 150 and hi < 30


def test_calibrated_blobs_come_nearer_the_labels_than_adaptive_ones():
    image, labels = _frame()
    calibrated = adaptive.Calibrated(frames=1)
    assert calibrated.calibrating
    calibrated.calibrate(image, labels)
    assert not calibrated.calibrating
    fitted, loose = calibrated(image), adaptive.extract_adaptive(image)
    for name in ("ball", "keeper", "goal"):
        true = labels[name].sum()
        assert abs(getattr(fitted, name).area - true) <= abs(getattr(loose, name).area - true)
    assert abs(fitted.ball.area - labels["ball"].sum()) < abs(
        loose.ball.area - labels["ball"].sum()
    )


def _episode(world: str, seed: int, steps: int, episode: int = 0):
    """Calibrated and adaptive percepts and the projected truth of one seeded episode (the
    ``episode``-th of ``seed``, as ``modsoccer gap agreement`` runs it).
    """
    env = modsoccer.load("shoot_avoid", seed=seed)
    reality.attach(env, world)
    perceive = adaptive.perceiver("calibrated", env)
    projector = Projector(env)
    policy = mixed_policy(np.random.default_rng(seed), 0.5)
    for _ in range(episode):
        timestep = env.reset()
        while not timestep.last():
            perceive(timestep)
            timestep = env.step(policy(timestep.observation))
    timestep = env.reset()
    projector.follow_camera(env.physics)
    out = []
    for _ in range(steps):
        image = timestep.observation["camera"]
        out.append(
            (perceive(timestep), adaptive.extract_adaptive(image), projector.percept(env.physics))
        )
        timestep = env.step(policy(timestep.observation))
    env.close()
    return out


def test_on_the_clean_world_it_reads_what_adaptive_vision_reads():
    for calibrated, loose, _ in _episode("clean", 0, 12):
        assert calibrated == loose


def test_it_drops_the_rim_adaptive_vision_reads_as_a_keeper():
    """``lab``, seed 4, second episode: at step 68 a blend JPEG's chroma paints yellow at the
    image's right border reads as a keeper to adaptive vision; no keeper is in view.
    """
    frames = _episode("lab", 4, 69, episode=1)
    (calibrated, loose, truth), before = frames[68], frames[67][2]
    assert truth.keeper is None and before.keeper is None  # whatever the episode's latency
    assert loose.keeper is not None
    assert calibrated.keeper is None


def test_calibrated_vision_needs_the_environment():
    assert adaptive.extractor("calibrated") is adaptive.extract_adaptive
    with pytest.raises(UsageError):
        adaptive.perceiver("calibrated")
    with pytest.raises(UsageError):
        adaptive.extractor("bogus")
