"""Episode videos: the lit overview leaves the robot's view alone; the MP4 and its panels."""

from __future__ import annotations

import numpy as np
import pytest

import modsoccer
from modsoccer.cli import main
from modsoccer.io.video import probe
from modsoccer.outputs.deciders import scripted
from modsoccer.outputs.overview import Overview, OverviewSettings
from modsoccer.outputs.playback import play
from modsoccer.outputs.videos import Composer, VideoSettings
from modsoccer.tasks.camera import camera, render


@pytest.fixture(scope="module")
def scene():
    env = modsoccer.load("shoot_avoid", seed=1)
    env.reset()
    for _ in range(8):
        env.step(modsoccer.ACTIONS.index("forward_right"))
    yield env
    env.close()


def test_lit_overview_leaves_the_robot_camera_exactly_as_it_was(scene):
    s = scene.task.settings
    robot = camera(scene.physics, scene.task.car.camera, s.camera_height, s.camera_width)
    before = render(robot)
    lit = Overview(scene.physics, OverviewSettings(height=224, width=384))
    try:
        lit()
        after = render(robot)
    finally:
        lit.close()
    assert np.array_equal(before, after)
    # Flat materials: the robot still sees only the few exact colours of the materials.
    assert len(np.unique(after.reshape(-1, 3), axis=0)) <= 8


def _frame(physics, **settings) -> np.ndarray:
    overview = Overview(physics, OverviewSettings(height=224, width=384, **settings))
    try:
        return overview()
    finally:
        overview.close()


def _colours(frame: np.ndarray) -> int:
    return len(np.unique(frame.reshape(-1, 3), axis=0))


def test_lit_overview_is_shaded_shadowed_and_antialiased(scene):
    lit = _frame(scene.physics)
    flat = _frame(scene.physics, lit=False)
    assert lit.shape == flat.shape == (224, 384, 3)
    assert _colours(lit) > 3 * _colours(flat)  # shading: many shades of each material
    unshadowed = _frame(scene.physics, shadow_size=0)
    differ = (lit != unshadowed).any(axis=2)
    assert differ.sum() > 200  # the objects' shadows on the carpet...
    assert lit[differ].astype(int).sum() < unshadowed[differ].astype(int).sum()  # ...are dark
    aliased = _frame(scene.physics, samples=0)
    assert _colours(lit) > _colours(aliased)  # multisampling blends the edges


def _steps(n: int = 12):
    source = scripted("chase", 0, "shoot")
    overview = OverviewSettings(height=448, width=768, lit=False)
    return source, list(play(source, "shoot", 0, 1, overview, seconds=n / 10))


def test_composed_frame_is_1280_by_720_with_the_cameras_on_top():
    source, steps = _steps()
    compose = Composer(VideoSettings(), "chase", 1, tuple(modsoccer.ACTIONS), str, fps=10)
    frame = compose(steps[3])
    assert frame.shape == (720, 1280, 3)
    assert np.array_equal(frame[:448, 512:], steps[3].overview)
    # The robot camera, 4x nearest: every 4 x 4 block is one pixel of the masked frame.
    robot = frame[:448, :512]
    assert np.array_equal(robot[::4, ::4], robot[3::4, 3::4])


def test_events_linger_a_second_then_go():
    source, steps = _steps()
    compose = Composer(VideoSettings(), "chase", 1, tuple(modsoccer.ACTIONS), str, fps=10)
    quiet = compose.text(steps[1])
    badge = np.s_[:45, 1000:]  # the first line's right end, where events show
    assert np.all(quiet[badge] == 24)
    goal = steps[2].__class__(**{**steps[2].__dict__, "scored": True})
    shown = [compose.text(goal)[badge].copy()]
    shown += [compose.text(s)[badge].copy() for s in steps[3:13]]
    assert all((panel != 24).any() for panel in shown[:10])
    assert np.all(shown[10] == 24)


def test_action_values_are_drawn_when_the_decider_has_them():
    source, steps = _steps()
    compose = Composer(VideoSettings(), "m", 1, tuple(modsoccer.ACTIONS), str, fps=10)
    step = steps[4]
    plain = compose.text(step)
    valued = step.__class__(**{**step.__dict__, "values": {"shoot": np.linspace(-1, 1, 7)}})
    drawn = compose.text(valued)
    rows = np.s_[120:, :]
    assert (plain[rows] != drawn[rows]).any()


def test_video_command_writes_h264_yuv420p_at_1280_by_720(tmp_path, capsys):
    out = tmp_path / "chase.mp4"
    args = ["video", "--policy", "chase", "--task", "shoot_avoid", "--seed", "2", "--seconds", "1"]
    assert main([*args, "--out", str(out), "--json"]) == 0
    assert '"lit": true' in capsys.readouterr().out
    info = probe(out)
    assert info["codec"] == "h264" and info["pix_fmt"].startswith("yuv420p")
    assert info["size"] == (1280, 720) and info["fps"] == 10.0
    steps = list(play(scripted("chase", 2, "shoot_avoid"), "shoot_avoid", 2, 1, seconds=1.0))
    assert info["frames"] == len(steps)
    assert not (tmp_path / "chase.mp4.partial").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--policy", "chase", "--out", "x.avi"], "must end in .mp4"),
        (["--policy", "chase", "--seconds", "-1", "--out", "x.mp4"], "--seconds"),
        (["--policy", "chase", "--out", "nowhere/x.mp4"], "does not exist"),
        (["--run", ".", "--method", "dribble", "--out", "x.mp4"], "unknown --method"),
    ],
)
def test_video_refuses_bad_input_in_one_line(args, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["video", "--task", "shoot", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not list(tmp_path.glob("x.*"))
