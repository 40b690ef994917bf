"""Choosing the off-screen GL backend, and the messages when it cannot be had."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import weakref

import pytest

from modsoccer.world import gl


def finder(*present: str):
    return lambda name: f"lib{name}.so" if name in present else None


def test_unset_prefers_egl_then_osmesa():
    env: dict[str, str] = {}
    assert gl.select_backend(env, finder("EGL", "OSMesa")) == ("egl", None)
    assert env["MUJOCO_GL"] == "egl" and env["PYOPENGL_PLATFORM"] == "egl"
    env = {}
    assert gl.select_backend(env, finder("OSMesa")) == ("osmesa", None)


def test_unknown_backend_is_named_in_one_line():
    backend, problem = gl.select_backend({"MUJOCO_GL": "glfw"}, finder("EGL"))
    assert backend is None
    assert "MUJOCO_GL='glfw' is not supported" in problem and "\n" not in problem


def test_missing_osmesa_says_what_to_install():
    backend, problem = gl.select_backend({"MUJOCO_GL": "osmesa"}, finder("EGL"))
    assert backend is None and "libosmesa6" in problem and "\n" not in problem


def test_no_gl_at_all_says_what_to_install():
    _, problem = gl.select_backend({}, finder())
    assert "libegl1" in problem and "libosmesa6" in problem


@pytest.mark.parametrize(
    "environ",
    [
        {"MUJOCO_GL": "bogus"},
        # Where libOSMesa is missing, that is the message; where it is installed, the mismatch.
        {"MUJOCO_GL": "osmesa", "PYOPENGL_PLATFORM": "egl"},
    ],
)
def test_command_line_exits_2_with_the_message(environ, tmp_path):
    env = dict(os.environ, **environ)
    out = tmp_path / "x.mp4"
    proc = subprocess.run(
        [sys.executable, "-m", "modsoccer.cli", "rollout", "--steps", "2", "--video", str(out)],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "MUJOCO_GL" in lines[0]
    assert not out.exists()


def test_pyopengl_platform_alone_picks_the_backend():
    env = {"PYOPENGL_PLATFORM": "osmesa"}
    assert gl.select_backend(env, finder("EGL", "OSMesa")) == ("osmesa", None)
    assert env["MUJOCO_GL"] == "osmesa"
    _, problem = gl.select_backend({"PYOPENGL_PLATFORM": "osmesa"}, finder("EGL"))
    assert "PYOPENGL_PLATFORM=osmesa needs libOSMesa" in problem


def test_pyopengl_platform_that_contradicts_mujoco_gl_is_named():
    env = {"MUJOCO_GL": "osmesa", "PYOPENGL_PLATFORM": "egl"}
    backend, problem = gl.select_backend(env, finder("EGL", "OSMesa"))
    assert backend is None and "\n" not in problem
    assert "PYOPENGL_PLATFORM=egl does not match MUJOCO_GL=osmesa" in problem
    _, problem = gl.select_backend({"PYOPENGL_PLATFORM": "glx"}, finder("EGL"))
    assert "PYOPENGL_PLATFORM=glx does not match MUJOCO_GL=egl" in problem


def test_installed_backends_in_order_of_preference():
    assert gl.installed_backends(finder("OSMesa", "EGL")) == ("egl", "osmesa")
    assert gl.installed_backends(finder("OSMesa")) == ("osmesa",)
    assert gl.installed_backends(finder()) == ()


class FakeContext:
    """Stands for a dm_control GL context: the thread its calls run on, and its free."""

    def __init__(self, thread):
        self.thread = thread
        self.freed = False

    def _free_unconditionally(self):
        self.freed = True


def test_exit_hook_frees_only_contexts_on_a_live_thread_of_their_own(monkeypatch):
    monkeypatch.setattr(gl, "_tracked", weakref.WeakSet())
    stop = threading.Event()
    live = threading.Thread(target=stop.wait)
    live.start()
    dead = threading.Thread(target=lambda: None)  # as a forked child sees its parent's threads
    dead.start()
    dead.join()
    contexts = {
        "offloaded": FakeContext(live),  # OSMesa: calls run on a worker thread
        "passthrough": FakeContext(threading.current_thread()),  # EGL: the calling thread
        "freed": FakeContext(None),
        "orphaned": FakeContext(dead),
    }
    try:
        for context in contexts.values():
            gl._tracked.add(context)
        gl.free_tracked_contexts()
    finally:
        stop.set()
        live.join()
    assert {name for name, c in contexts.items() if c.freed} == {"offloaded"}


def test_exit_hook_runs_before_concurrent_futures_stops_its_workers():
    # threading runs its exit hooks last registered first.
    hooks = [getattr(h, "func", h) for h in threading._threading_atexits]
    assert gl.free_tracked_contexts in hooks
    from concurrent.futures import thread as futures_thread

    assert hooks.index(futures_thread._python_exit) < hooks.index(gl.free_tracked_contexts)


def test_a_context_that_fails_to_free_does_not_stop_the_others(monkeypatch):
    class Failing(FakeContext):
        def _free_unconditionally(self):
            raise AssertionError("a patient is still referenced")

    monkeypatch.setattr(gl, "_tracked", weakref.WeakSet())
    stop = threading.Event()
    live = threading.Thread(target=stop.wait)
    live.start()
    contexts = [Failing(live), FakeContext(live), Failing(live)]
    try:
        for context in contexts:
            gl._tracked.add(context)
        gl.free_tracked_contexts()  # raises nothing into threading's shutdown
    finally:
        stop.set()
        live.join()
    assert contexts[1].freed
