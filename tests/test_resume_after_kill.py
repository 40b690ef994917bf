"""A training run killed at any moment (SIGKILL: no cleanup) resumes to exactly the outputs of
a run that was never killed: Q table, visits, best table, candidates and selection, curve and
run.json, wall-clock times aside.
"""

from __future__ import annotations

import json

from crashtest import assert_same_outputs, kill_and_resume, modsoccer

from modsoccer.learning.runfolder import CHECKPOINT, RUN_JSON, is_finished

# A small avoiding run that has every phase: several curve points and checkpoints, episodes
# spanning them, and a final selection of three candidates.
TRAIN = [
    "train",
    "--module",
    "avoid",
    "--seed",
    "5",
    "--steps",
    "1500",
    "--no-progress",
    "--resume",
    *("--set", "episode_seconds=15"),
    *("--set", "eval_every=300"),
    *("--set", "eval_episodes=2"),
    *("--set", "checkpoint_every=400"),
    *("--set", "select_candidates=3"),
    *("--set", "select_episodes=2"),
]

KILLS = [
    "decision:40",  # during the first episode: nothing saved yet
    "wrote:checkpoint.npz:1",  # right after a checkpoint
    "curve:2",  # right after a curve point, before the checkpoint that would hold it
    "write:run.json:2",  # while run.json is written: the checkpoint is newer than it
    "select:1",  # during the final selection
    "write:best.npz:1",  # while the selected table is written
]


def test_a_killed_run_resumes_to_the_outputs_of_an_uninterrupted_one(tmp_path):
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    assert modsoccer([*TRAIN, "--out", str(whole)]).returncode == 0
    refusals = []

    def check_folder(point: str) -> None:
        # No reader takes a folder a kill left for a consistent one: it is refused in one line.
        if (killed / CHECKPOINT).exists() and (killed / RUN_JSON).exists():
            run = json.loads((killed / RUN_JSON).read_text())
            if run["saves"] != _saves(killed):
                result = modsoccer(["evaluate", "--run", str(killed), "--episodes", "1"])
                assert result.returncode == 2 and len(result.stderr.splitlines()) == 1
                assert "interrupted while saving" in result.stderr
                refusals.append(point)
        assert not is_finished(killed)

    kill_and_resume([*TRAIN, "--out", str(killed)], KILLS, between=check_folder)
    # The kills that left run.json behind the checkpoint.
    assert refusals == ["write:run.json:2", "write:best.npz:1"]
    assert is_finished(killed)
    assert_same_outputs(whole, killed)
    selection = json.loads((killed / RUN_JSON).read_text())["selection"]
    assert len(selection) == 3 and sum(r.get("selected", False) for r in selection) == 1


def test_a_finished_run_is_not_redone(tmp_path):
    out = tmp_path / "r"
    args = [*TRAIN[:6], "300", *TRAIN[7:], "--out", str(out)]
    assert modsoccer(args).returncode == 0
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    again = modsoccer([*args, "--json"])
    assert again.returncode == 0
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before
    assert json.loads(again.stdout)["env_steps"] >= 300


def test_a_run_without_a_selection_killed_in_its_last_save_resumes_to_the_same_folder(tmp_path):
    """A run with no final selection ends on one save: killed while that save's run.json is
    written (its checkpoint already complete), it is written again, not saved once more, so
    even its count of saves is the uninterrupted run's.
    """
    args = [a if a != "select_candidates=3" else "select_candidates=0" for a in TRAIN]
    args[args.index("1500")] = "600"
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    assert modsoccer([*args, "--out", str(whole)]).returncode == 0
    saves = json.loads((whole / RUN_JSON).read_text())["saves"]
    kill_and_resume([*args, "--out", str(killed)], [f"write:run.json:{saves}"])
    assert_same_outputs(whole, killed)


def _saves(folder) -> int:
    from modsoccer.learning.checkpoint import load_checkpoint
    from modsoccer.learning.runfolder import SAVES_ARRAY

    return int(load_checkpoint(folder / CHECKPOINT).arrays[SAVES_ARRAY])


HIDDEN = [
    *TRAIN[:6],
    "6000",  # long enough for a lost-keeper state's series to be judged (a split at ~5,100)
    *TRAIN[7:],
    "--hidden-states",
    *("--set", "hidden.detect_every=1000"),
    *("--set", "hidden.settle=0"),
    *("--set", "hidden.detection.max_order=1"),
    *("--set", "hidden.detection.criterion=aic"),
    *("--set", "hidden.detection.min_length=31"),
    *("--set", "hidden.detection.skip_visits=5"),
]


def test_a_run_that_splits_hidden_states_resumes_exactly(tmp_path):
    """The suffix tree, the splits found and the table that grew with them survive a kill."""
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    assert modsoccer([*HIDDEN, "--out", str(whole)]).returncode == 0
    run = json.loads((whole / RUN_JSON).read_text())
    assert run["hidden_states"] and run["rows"] > 11  # it did split: the test means something
    kills = ["curve:3", "wrote:checkpoint.npz:12", "select:1"]
    kill_and_resume([*HIDDEN, "--out", str(killed)], kills)
    assert_same_outputs(whole, killed)
    best = modsoccer(["evaluate", "--run", str(killed), "--which", "best", "--episodes", "1"])
    assert best.returncode == 0, best.stderr
