"""A plain (non-editable) install gives `modsoccer.tasks` and finds the MJCF files."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_wheel_installs_tasks_and_mjcf_under_the_package(tmp_path):
    wheels = tmp_path / "wheels"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(wheels),
            str(ROOT),
        ],
        check=True,
        timeout=300,
    )
    target = tmp_path / "site"
    wheel = next(wheels.glob("modsoccer-*.whl"))
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--no-deps",
            "-q",
            "--target",
            str(target),
            str(wheel),
        ],
        check=True,
        timeout=300,
    )
    assert not (target / "tasks").exists() and not (target / "mjcf").exists()
    packages = sorted(
        ".".join(p.parent.relative_to(ROOT).parts)
        for p in (ROOT / "modsoccer").rglob("__init__.py")
    )
    code = (
        f"import importlib; [importlib.import_module(p) for p in {packages!r}];"
        "import modsoccer, modsoccer.tasks, modsoccer.world.assets as a;"
        "p = a.mjcf_path('car');"
        f"assert str(p).startswith(r'{target}'), p;"
        "env = modsoccer.load('shoot', seed=0, render_camera=False); env.reset(); print('ok')"
    )
    env = dict(os.environ, PYTHONPATH=str(target))
    proc = subprocess.run(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr
