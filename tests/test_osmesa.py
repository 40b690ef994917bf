"""OSMesa beside EGL: the same frames, the rendering tests passing, and a quiet exit, under each.

The backend is chosen once a process, when ``modsoccer`` is imported, so the backend this test
run does not use is exercised in a subprocess. Run as a script (``python tests/test_osmesa.py
OUT.npz``), this file renders the frames that :func:`test_backends_render_the_same_frames`
compares, under whatever ``MUJOCO_GL`` says.
"""

from __future__ import annotations

import ctypes.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import modsoccer
from modsoccer import vision
from modsoccer.experiments.bench import world
from modsoccer.world import gl

ROOT = Path(__file__).resolve().parents[1]
CURRENT = os.environ["MUJOCO_GL"]  # chosen by modsoccer's import
OTHER = {"egl": "osmesa", "osmesa": "egl"}[CURRENT]

# GL-dependent tests run again under the other backend: camera observations bit for bit over
# resets (frames made on dm_control's render thread under OSMesa) and the video's two cameras.
# Tests of what frames show are not repeated: the backends' frames are compared pixel for pixel.
SECOND_PASS = (
    "tests/test_tasks.py::test_same_seed_same_observations_bit_for_bit",
    "tests/test_cli.py::test_rollout_writes_h264_mp4_and_no_partial",
)

# A script that never closes its environment, as rollout scripts and notebooks go.
UNCLOSED = """
import modsoccer
env = modsoccer.load("shoot_avoid", seed=0)
env.reset()
for _ in range(3):
    timestep = env.step(0)
print(timestep.observation["camera"].shape)
"""


def require(backend: str) -> None:
    """Skip where the backend's library is missing; in CI, where it must be there, fail."""
    library = gl._LIBRARIES[backend][0]
    if ctypes.util.find_library(library) is None:
        message = f"lib{library} is not installed, so MUJOCO_GL={backend} cannot be tested"
        if os.environ.get("CI"):
            pytest.fail(f"{message}: .ci/system-deps installs it")
        pytest.skip(message)


def run_under(backend: str, args: list[str], timeout: float) -> subprocess.CompletedProcess:
    """Run ``python ARGS`` in the repository under a backend."""
    env = dict(os.environ, MUJOCO_GL=backend)
    env.pop("PYOPENGL_PLATFORM", None)  # this process set it to its own backend
    return subprocess.run(
        [sys.executable, *args],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def render_frames() -> dict[str, np.ndarray]:
    """Frames of a short seeded rollout, through each way modsoccer renders.

    Returns:
        ``camera``: (N, H, W, 3) robot-camera observations; ``segmentation``: (H, W, 2) of
        the last pose; ``overview``: the lit overview camera's frame; ``renderer``: the GL
        renderer's name; ``backend``: dm_control's.
    """
    from dm_control import _render
    from OpenGL import GL

    from modsoccer.tasks.camera import camera, render

    env = modsoccer.load("shoot_avoid", seed=3)
    frames = [env.reset().observation["camera"]]
    for action in [0, 0, 1, 1, 2, 2, 3, 4, 5, 6] * 2:
        frames.append(env.step(action).observation["camera"])
    height, width = frames[0].shape[:2]
    robot = camera(env.physics, env.task.car.camera, height, width)
    overview = camera(env.physics, "overview", 140, 160, lit=True)
    with env.physics.contexts.gl.make_current() as ctx:
        renderer = ctx.call(GL.glGetString, GL.GL_RENDERER).decode()
    out = {
        "camera": np.stack(frames),
        "segmentation": render(robot, segmentation=True),
        "overview": render(overview),
        "renderer": np.array(renderer),
        "backend": np.array(_render.BACKEND),
    }
    env.close()
    return out


@pytest.mark.parametrize("backend", ["egl", "osmesa"])
def test_a_script_that_never_closes_its_environment_ends_quietly(backend):
    require(backend)
    proc = run_under(backend, ["-c", UNCLOSED], timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["(112,", "128,", "3)"]
    assert proc.stderr == ""


def test_backends_render_the_same_frames(tmp_path):
    require(OTHER)
    out = tmp_path / "frames.npz"
    proc = run_under(OTHER, [__file__, str(out)], timeout=120)
    assert proc.returncode == 0, proc.stderr
    theirs = np.load(out)
    ours = render_frames()
    assert (str(ours["backend"]), str(theirs["backend"])) == (CURRENT, OTHER)
    if str(theirs["renderer"]) != str(ours["renderer"]):
        pytest.skip(f"{CURRENT} renders on {ours['renderer']}, {OTHER} on {theirs['renderer']}")
    # Not a comparison of blank frames: the car moves, and sees ball, goal and keeper.
    assert len({f.tobytes() for f in ours["camera"]}) > 10
    percepts = [vision.extract(frame) for frame in ours["camera"]]
    for name in ("ball", "goal", "keeper"):
        assert any(getattr(p, name) is not None for p in percepts), name
    for key in ("camera", "segmentation", "overview"):
        assert ours[key].shape == theirs[key].shape, key
        assert np.array_equal(ours[key], theirs[key]), f"{key}: {CURRENT} and {OTHER} differ"


def test_rendering_tests_pass_under_the_other_backend():
    require(OTHER)
    proc = run_under(
        OTHER,
        ["-m", "pytest", "-q", "-p", "no:cacheprovider", *SECOND_PASS],
        timeout=300,
    )
    summary = proc.stdout.strip().splitlines()[-1] if proc.stdout.strip() else ""
    assert proc.returncode == 0, f"under MUJOCO_GL={OTHER}:\n{proc.stdout[-3000:]}"
    assert "passed" in summary and "skipped" not in summary, summary


def test_bench_times_the_robot_frame_under_each_installed_backend():
    require(OTHER)
    figures = world.bench_backends(steps=3, repeats=1)
    assert set(figures) == {"render_ms_egl", "render_ms_osmesa"}
    assert all(ms > 0 for ms in figures.values())


def test_bench_names_the_backend_that_fails(monkeypatch):
    monkeypatch.setattr(gl, "installed_backends", lambda: ("bogus",))
    with pytest.raises(RuntimeError, match="rendering under MUJOCO_GL=bogus failed: .*bogus"):
        world.bench_backends(steps=3, repeats=1)


if __name__ == "__main__":
    np.savez(sys.argv[1], **render_frames())
