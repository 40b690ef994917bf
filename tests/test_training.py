"""Training runs: same seed same Q table, resume equals uninterrupted, bad checkpoints refused."""

from __future__ import annotations

import dataclasses
import json

import mujoco
import numpy as np
import pytest

from modsoccer.behaviours.training import Trainer, TrainSettings, load_module_run, settings_for
from modsoccer.cli import main
from modsoccer.learning.runfolder import CHECKPOINT

PERCEPTION = "projected"


def settings(steps: int, **changes) -> TrainSettings:
    base = TrainSettings(
        module="shoot",
        steps=steps,
        perception=PERCEPTION,
        eval_episodes=2,
        eval_every=10**9,
        checkpoint_every=10**9,
        episode_seconds=8.0,
    )
    return dataclasses.replace(base, **changes)


def train(out, steps: int, seed: int = 3, resume: bool = False, **changes) -> Trainer:
    trainer = Trainer(settings(steps, **changes), seed, out)
    if resume:
        trainer.restore()
    trainer.run(progress=False)
    return trainer


def resume(out, seed: int) -> int:
    """``modsoccer train --resume`` of the shoot run in ``out``; returns the exit code."""
    return main(
        [
            "train",
            "--module",
            "shoot",
            "--seed",
            str(seed),
            "--steps",
            "800",
            "--out",
            str(out),
            "--perception",
            PERCEPTION,
            "--resume",
            "--no-progress",
        ]
    )


def test_same_seed_same_q_table(tmp_path):
    a = train(tmp_path / "a", 1200)
    b = train(tmp_path / "b", 1200)
    assert a.q.updates > 50 and np.abs(a.q.values).sum() > 0
    assert np.array_equal(a.q.values, b.q.values) and a.steps == b.steps


def test_different_seeds_learn_differently(tmp_path):
    a = train(tmp_path / "a", 800, seed=1)
    b = train(tmp_path / "b", 800, seed=2)
    assert not np.array_equal(a.q.values, b.q.values)


def test_resumed_run_ends_with_the_uninterrupted_q_table(tmp_path):
    whole = train(tmp_path / "whole", 1600)
    train(tmp_path / "split", 700)
    resumed = train(tmp_path / "split", 1600, resume=True)
    assert resumed.steps == whole.steps and resumed.episodes == whole.episodes
    assert np.array_equal(resumed.q.values, whole.q.values)
    assert np.array_equal(resumed.q.visits, whole.q.visits)


# An avoiding run whose curve points and re-evaluations differ (seed 5: the re-evaluation
# prefers the second-best curve point), so that a selection that did nothing would fail.
SELECTING = {
    "module": "avoid",
    "episode_seconds": 20.0,
    "eval_every": 200,
    "select_candidates": 3,
    "select_episodes": 4,
}


def test_final_selection_keeps_the_best_re_evaluated_candidate(tmp_path):
    trainer = train(tmp_path / "r", 1200, seed=5, **SELECTING)
    curve_scores = sorted((row[7] for row in trainer.curve), reverse=True)
    selection = json.loads((tmp_path / "r" / "run.json").read_text())["selection"]
    scores = [r["score"] for r in selection]
    assert len(set(scores)) == len(scores)
    # The three best curve points, each evaluated again; the best of those is best.npz.
    assert [r["curve_score"] for r in selection] == curve_scores[:3]
    (chosen,) = [r for r in selection if r.get("selected")]
    assert chosen["score"] == max(scores) and chosen["curve_score"] < curve_scores[0]
    _, best, run = load_module_run(tmp_path / "r", "best")
    assert run["q_steps"] == chosen["steps"]
    again = trainer.evaluate(4, seed=trainer.seeds.select, q=best)
    assert again["mean_steps_to_collision"] == chosen["score"]


def test_resumed_run_keeps_the_candidates_of_the_selection(tmp_path):
    train(tmp_path / "whole", 1200, seed=5, **SELECTING)
    train(tmp_path / "split", 500, seed=5, **SELECTING)
    train(tmp_path / "split", 1200, seed=5, resume=True, **SELECTING)
    runs = [json.loads((tmp_path / d / "run.json").read_text()) for d in ("whole", "split")]
    assert runs[0]["selection"] == runs[1]["selection"]
    best = [load_module_run(tmp_path / d, "best")[1] for d in ("whole", "split")]
    assert np.array_equal(best[0].values, best[1].values)


def test_run_folder_holds_checkpoint_curve_and_metadata(tmp_path):
    train(tmp_path / "r", 600)
    names = sorted(p.name for p in (tmp_path / "r").iterdir())
    assert names == ["best.npz", "checkpoint.npz", "curve.csv", "curve.png", "run.json"]
    run = json.loads((tmp_path / "r" / "run.json").read_text())
    assert run["done"] and run["steps"] >= 600
    assert run["provenance"]["mujoco"] == mujoco.__version__
    s, q, _ = load_module_run(tmp_path / "r")
    assert s.module == "shoot" and q.n_states == 1012  # ball x goal x lines, the paper's
    assert run["settings"]["states"] == {"shooting": "paper"}  # recorded, default or not


def test_the_shooting_space_is_a_setting_that_the_run_keeps(tmp_path, capsys):
    """Today's 319-state ball x goal space trains by a setting, and is evaluated in it."""
    out = tmp_path / "r"
    args = ["train", "--module", "shoot", "--steps", "300", "--out", str(out), "--no-progress"]
    quick = ["--set", "eval_episodes=1", "--set", "select_candidates=0"]
    assert main([*args, "--set", "states.shooting=ball_goal", *quick]) == 0
    s, q, _ = load_module_run(out)
    assert s.states == {"shooting": "ball_goal"} and q.n_states == 319
    capsys.readouterr()
    assert main(["evaluate", "--run", str(out), "--episodes", "1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["episodes"] == 1


def test_a_shooters_run_made_before_the_line_image_reads_as_ball_x_goal():
    raw = dataclasses.asdict(settings(100))
    del raw["states"]
    assert TrainSettings.from_dict(raw).states == {"shooting": "ball_goal"}
    raw["module"] = "avoid"
    assert TrainSettings.from_dict(raw).states == {}


def test_corrupt_checkpoint_is_refused_in_one_line(tmp_path, capsys):
    train(tmp_path / "r", 400)
    path = tmp_path / "r" / CHECKPOINT
    data = bytearray(path.read_bytes())
    data[len(data) // 2 : len(data) // 2 + 64] = bytes(64)
    path.write_bytes(bytes(data))
    code = resume(tmp_path / "r", seed=3)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1


def test_mismatched_checkpoint_is_refused(tmp_path, capsys):
    train(tmp_path / "r", 400)
    code = resume(tmp_path / "r", seed=4)
    err = capsys.readouterr().err
    assert code == 2 and "seed" in err


def test_existing_run_is_not_overwritten(tmp_path, capsys):
    train(tmp_path / "r", 400)
    code = main(["train", "--module", "shoot", "--steps", "400", "--out", str(tmp_path / "r")])
    assert code == 2 and "--resume" in capsys.readouterr().err


def test_a_splitting_avoider_learns_with_a_rate_down_to_zero_unless_told_otherwise(tmp_path):
    assert settings_for("avoid").alpha_min == 0.02
    assert settings_for("shoot", {"hidden.enabled": "true"}).alpha_min == 0.02
    assert settings_for("avoid", {"hidden.enabled": "true"}).alpha_min == 0.0
    named = settings_for("avoid", {"hidden.enabled": "true", "alpha_min": "0.01"})
    assert named.alpha_min == 0.01 and named.hidden.enabled
    out = tmp_path / "r"
    args = ["train", "--module", "avoid", "--steps", "300", "--out", str(out), "--no-progress"]
    # A curve point of one episode and no final selection: the test is of the kept settings.
    sets = ["--set", "eval_every=1000000", "--set", "eval_episodes=1"]
    sets += ["--set", "select_candidates=0"]
    assert main([*args, "--hidden-states", *sets]) == 0
    stored = json.loads((out / "run.json").read_text())["settings"]
    assert stored["alpha_min"] == 0.0 and stored["hidden"]["enabled"]


@pytest.mark.parametrize(
    "args, message",
    [
        (["--module", "dribble"], "invalid choice"),
        (["--module", "shoot", "--perception", "lidar"], "unknown perception"),
        (["--module", "shoot", "--steps", "0"], "--steps must be positive"),
    ],
)
def test_bad_train_input_exits_2(tmp_path, args, message, capsys):
    assert main(["train", "--out", str(tmp_path / "x"), *args]) == 2
    assert message in capsys.readouterr().err


def test_evaluate_prints_success_pct_json(tmp_path, capsys):
    train(tmp_path / "r", 400)
    assert main(["evaluate", "--run", str(tmp_path / "r"), "--episodes", "2", "--json"]) == 0
    printed = capsys.readouterr()
    result = json.loads(printed.out)
    assert 0.0 <= result["success_pct"] <= 100.0 and result["episodes"] == 2
    assert "warning" not in printed.err  # made under the versions reading it


def test_evaluate_warns_in_one_line_of_a_run_made_under_another_mujoco(tmp_path, capsys):
    train(tmp_path / "r", 400)
    path = tmp_path / "r" / "run.json"
    record = json.loads(path.read_text())
    record["provenance"]["mujoco"] = "3.2.0"
    path.write_text(json.dumps(record))
    assert main(["evaluate", "--run", str(tmp_path / "r"), "--episodes", "1", "--json"]) == 0
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "mujoco 3.2.0" in line and "episodes will differ" in line


def test_evaluate_refuses_a_folder_that_is_no_run(tmp_path, capsys):
    assert main(["evaluate", "--run", str(tmp_path), "--episodes", "2"]) == 2
    assert "is not a learning run" in capsys.readouterr().err


def test_greedy_policy_sets_aside_an_action_that_changed_nothing():
    from modsoccer.learning.greedy import greedy_policy
    from modsoccer.learning.qtable import QTable

    q = QTable.from_values(np.array([[0.1, 0.5, 0.3], [0.9, 0.0, 0.0]]))
    policy = greedy_policy(q)
    assert policy(0) == 1  # the best action
    assert policy(0) == 2  # state unchanged: 1 changed nothing, take the next best
    assert policy(0) == 0
    assert policy(1) == 0  # a new state forgets what was set aside
    assert policy(0) == 1


def test_evaluate_the_best_q_table(tmp_path, capsys):
    train(tmp_path / "r", 400)
    assert (
        main(
            [
                "evaluate",
                "--run",
                str(tmp_path / "r"),
                "--episodes",
                "1",
                "--which",
                "best",
                "--json",
            ]
        )
        == 0
    )
    assert json.loads(capsys.readouterr().out)["which"] == "best"


class _StallingMacro:
    """A macro environment whose only state never changes: every action stalls in it."""

    def __init__(self, episode_actions: int) -> None:
        self.length = episode_actions
        self.actions: list[int] = []

    def reset(self) -> int:
        self.count = 0
        return 0

    def step(self, action: int):
        from types import SimpleNamespace

        self.actions.append(action)
        self.count += 1
        return SimpleNamespace(
            state=0, reward=0.0, k=1, scored=False, last=self.count >= self.length, discount=1.0
        )


@pytest.mark.parametrize("retry", [True, False])
def test_training_behaviour_sets_aside_stalled_actions_like_the_greedy_policy(retry, tmp_path):
    """With epsilon 0, an action that left the state unchanged is not taken again until every
    other one has been tried (retry_unchanged), as in evaluation; without it, the greedy
    action repeats."""
    trainer = Trainer(
        settings(10, epsilon_start=0.0, epsilon_end=0.0, retry_unchanged=retry), 0, tmp_path
    )
    trainer.q.values[0] = [0.6, 0.5, 0.4, 0.3, 0.2, 0.1, 0.0]
    fake = _StallingMacro(episode_actions=9)
    trainer.learner.macro = fake
    trainer.settings = dataclasses.replace(trainer.settings, alpha=0.0, alpha_min=0.0)
    trainer._episode()
    if retry:
        assert fake.actions == [0, 1, 2, 3, 4, 5, 6, 0, 1]
    else:
        assert fake.actions == [0] * 9
