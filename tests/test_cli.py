"""The command line: bad input exits 2 with one line; rollout writes a real H.264 MP4."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from modsoccer.cli import main
from modsoccer.io.video import probe


def cli(*args: str, timeout: int = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "modsoccer.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.mark.parametrize(
    "args, message",
    [
        (["rollout", "--task", "dribble"], "unknown task 'dribble'"),
        (["rollout", "--steps", "-5"], "--steps must be a positive"),
        (["rollout", "--steps", "ten"], "invalid int value"),
        (["rollout", "--video", "/no/such/folder/x.mp4"], "does not exist"),
        (["rollout", "--policy", "magic"], "unknown policy"),
        (["nosuchcommand"], "invalid choice"),
    ],
)
def test_bad_input_exits_2_with_one_line(args, message, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_path_under_a_file_is_refused(tmp_path, capsys):
    blocker = tmp_path / "notafolder"
    blocker.write_text("x")
    assert main(["rollout", "--steps", "1", "--video", str(blocker / "x.mp4")]) == 2
    assert "is not a folder" in capsys.readouterr().err
    assert main(["rollout", "--steps", "1", "--video", str(tmp_path)]) == 2
    assert "is a directory" in capsys.readouterr().err


def test_rollout_writes_h264_mp4_and_no_partial(tmp_path):
    out = tmp_path / "episode.mp4"
    proc = cli(
        "rollout",
        "--task",
        "shoot_avoid",
        "--seed",
        "0",
        "--steps",
        "30",
        "--video",
        str(out),
        "--json",
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["steps"] == 30
    info = probe(out)
    assert info["codec"].startswith("h264") and info["pix_fmt"].startswith("yuv420p")
    assert info["frames"] == 30
    assert [p.name for p in tmp_path.iterdir()] == ["episode.mp4"]


def test_failed_video_leaves_no_file(tmp_path, monkeypatch):
    from modsoccer.io import video

    out = tmp_path / "broken.mp4"

    def frames():
        yield __import__("numpy").zeros((8, 8, 3), "uint8")
        raise RuntimeError("renderer died")

    with pytest.raises(RuntimeError):
        video.write_mp4(out, frames(), fps=10)
    assert list(tmp_path.iterdir()) == []


def test_every_command_has_help(capsys):
    """Every subcommand's ``--help`` prints its usage and exits 0 (in this process: a
    process a command cost 50 s of the suite; the console script's own run is the test below).
    """
    import argparse

    from modsoccer.cli import COMMANDS, build_parser, main

    (sub,) = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    assert list(sub.choices) == list(COMMANDS)  # the table the lazy parser goes by is whole
    for name in sub.choices:
        with pytest.raises(SystemExit) as ended:
            main([name, "--help"])
        assert ended.value.code == 0 and "usage: modsoccer " + name in capsys.readouterr().out
    proc = cli("--help", timeout=60)
    assert proc.returncode == 0 and "usage" in proc.stdout and "reproduce" in proc.stdout


def test_overlay_video_carries_the_state_caption(tmp_path):
    plain, marked = tmp_path / "plain.mp4", tmp_path / "overlay.mp4"
    assert cli("rollout", "--steps", "5", "--video", str(plain)).returncode == 0
    assert cli("rollout", "--steps", "5", "--video", str(marked), "--overlay").returncode == 0
    (w0, h0), (w1, h1) = probe(plain)["size"], probe(marked)["size"]
    assert w1 == w0 and h1 == h0 + 28


def test_a_command_imports_only_its_own_module():
    """``modsoccer evaluate`` loads neither the experiments nor SciPy's statistics: every
    process (job workers, tests) would pay their import.
    """
    code = (
        "import sys\n"
        "from modsoccer.cli import main\n"
        "try:\n    main(['evaluate', '--help'])\nexcept SystemExit:\n    pass\n"
        "print(sorted(m for m in ('modsoccer.experiments.reproduce', 'scipy.stats', "
        "'modsoccer.behaviours.evaluation') if m in sys.modules))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[-1] == "['modsoccer.behaviours.evaluation']"
