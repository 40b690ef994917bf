"""The deep RL baselines (issue 23): what they see, that one learns a tiny task beyond a random
policy, that the package's evaluation of a model gives SB3's own episode returns on the same
seeds, and that a run saves, loads, and resumes after a kill.

Skipped without the optional extra (``make baselines``), which CI installs.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest
from crashtest import modsoccer

pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from gymnasium.utils.env_checker import check_env  # noqa: E402
from stable_baselines3.common.evaluation import evaluate_policy as sb3_evaluate  # noqa: E402
from stable_baselines3.common.monitor import Monitor  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

from modsoccer.baselines.algorithms import ALGORITHM_CLASSES  # noqa: E402
from modsoccer.baselines.env import (  # noqa: E402
    episode_returns,
    evaluation_env,
    training_env,
)
from modsoccer.baselines.observations import (  # noqa: E402
    N_FEATURES,
    Observer,
    leaves,
    one_hot_state,
)
from modsoccer.baselines.settings import BaselineSettings  # noqa: E402
from modsoccer.baselines.training import MODEL, BaselineRun, train  # noqa: E402
from modsoccer.behaviours.evaluation import evaluate_policy  # noqa: E402
from modsoccer.errors import UsageError  # noqa: E402
from modsoccer.io.faults import ENV_VAR  # noqa: E402
from modsoccer.learning.runfolder import RUN_JSON, read_curve_csv  # noqa: E402
from modsoccer.states import shoot_avoid_space  # noqa: E402
from modsoccer.world.actions import ACTIONS  # noqa: E402

HELD_OUT = 900_000  # Table 1's held-out episodes of run 0


def test_the_state_is_one_one_hot_part_a_factor_and_the_features_lie_in_the_unit_box():
    space = shoot_avoid_space()
    sizes = [leaf.n for leaf in leaves(space)]
    assert sizes == [11, 23, 4, 11]  # ball, goal, lines, keeper
    s = space.index([space.spaces[0].index([3, 7, 2]), 9])
    x = one_hot_state(space, s)
    assert x.sum() == 4 and np.flatnonzero(x).tolist() == [3, 11 + 7, 34 + 2, 38 + 9]
    for observation, size in (("state", sum(sizes)), ("features", N_FEATURES)):
        env = training_env(BaselineSettings(observation=observation, episode_seconds=5.0))
        obs, _ = env.reset(seed=3)
        assert obs.shape == (size + len(ACTIONS),) and env.observation_space.contains(obs)
        for _ in range(5):
            obs, *_ = env.step(0)
            assert env.observation_space.contains(obs)
        env.close()


def test_the_training_environments_pass_gymnasiums_checks():
    for observation in ("state", "features"):
        env = training_env(BaselineSettings(observation=observation, episode_seconds=3.0))
        check_env(env, skip_render_check=True)
        env.close()


def test_an_action_that_left_the_state_unchanged_is_flagged_until_the_state_changes():
    class Macro:  # the two attributes the observer reads
        space = shoot_avoid_space()
        state = 5

    observer = Observer("state")
    flags = slice(-len(ACTIONS), None)
    assert observer(Macro).tolist()[flags] == [0.0] * 7
    observer.acted(3)
    assert np.flatnonzero(observer(Macro)[flags]).tolist() == [3]  # state 5 again
    observer.acted(1)
    assert np.flatnonzero(observer(Macro)[flags]).tolist() == [1, 3]
    observer.acted(1)
    Macro.state = 6
    assert not observer(Macro)[flags].any()


def test_bad_settings_are_one_line_usage_errors():
    for change in ({"algorithm": "a2c"}, {"observation": "lidar"}, {"primitives": 0}):
        with pytest.raises(UsageError):
            BaselineSettings(**change).check()


# A tiny version of the shooter's task (an easy mission of LEM's kind): the ball 0.6-1.6 m
# from the goal within 0.3 rad of its axis, the car behind it heading at it within 0.1 rad,
# 10 s episodes. Driving forward scores in each of the 30 held-out episodes below; a random
# policy scores in 8 of them (27 %), turning forward-left in 4 and forward-right in 7.
EASY = {
    "start.ball_goal_distance": [0.6, 1.6],
    "start.ball_goal_angle": [-0.3, 0.3],
    "start.car_heading_noise": 0.1,
}


def tiny(primitives: int, **changes) -> dict:
    """A run's settings on the tiny task, on the CPU: curve points and saves every third of
    its ``primitives``; ``changes`` over them.
    """
    third = primitives // 3
    return {
        "task": "shoot",
        "world": EASY,
        "episode_seconds": 10.0,
        "primitives": primitives,
        "eval_every": third,
        "eval_episodes": 2,
        "checkpoint_every": third,
        "device": "cpu",
        **changes,
    }


# PPO's defaults here (n_steps 512) make one update in 600 actions; the tiny task's PPO
# collects 128 a rollout and steps harder: 76.7 % on the 30 episodes below (seed 0), against
# 33.3 % with n_steps 64, lr 1e-3 and 0 % with the defaults, at the same 3,000 primitives.
TINY_HYPER = {
    "dqn": {},
    "ppo": {
        "n_steps": 128,
        "batch_size": 64,
        "n_epochs": 10,
        "learning_rate": 3e-3,
        "ent_coef": 0.0,
    },
}


@pytest.fixture(scope="module", params=["dqn", "ppo"])
def learned(request, tmp_path_factory):
    """DQN and PPO on the tiny shooting task from the state, 3,000 primitives (about 600
    actions) each.
    """
    algorithm = request.param
    hyper = TINY_HYPER[algorithm]
    settings = BaselineSettings(
        **tiny(3_000, algorithm=algorithm, observation="state", hyper=hyper)
    )
    return settings, train(settings, 0, tmp_path_factory.mktemp(algorithm) / "run")


def test_a_baseline_learns_to_shoot_where_a_random_policy_does_not(learned):
    settings, run = learned
    model = run.evaluate(30, HELD_OUT)
    macro = evaluation_env(settings, HELD_OUT)
    macro.env.random_state.seed(HELD_OUT)
    rng = np.random.default_rng(0)
    random = evaluate_policy(macro, lambda s: int(rng.integers(len(ACTIONS))), 30)
    assert random["success_pct"] <= 40.0
    assert model["success_pct"] >= random["success_pct"] + 30.0, (model, random)
    assert 3_000 <= run.record()["primitives"] < 3_000 + 30
    curve = read_curve_csv(run.out / "curve.csv")
    assert [row["env_steps"] // 1_000 for row in curve] == [1, 2, 3]


def test_the_package_evaluation_gives_sb3s_episode_returns_on_the_same_seeds(tmp_path):
    settings = BaselineSettings(
        algorithm="dqn", observation="features", episode_seconds=8.0, device="cpu"
    )
    run = BaselineRun(settings, 1, tmp_path)
    model = run._build()  # untrained: the match is of the episodes, not of learning
    vec = DummyVecEnv([lambda: Monitor(training_env(settings))])
    vec.seed(HELD_OUT)
    returns, lengths = sb3_evaluate(
        model, vec, n_eval_episodes=4, deterministic=True, return_episode_rewards=True
    )
    ours = episode_returns(model, settings, 4, HELD_OUT)
    assert ours == pytest.approx(returns, abs=1e-9)
    assert any(r < 0 for r in ours)  # the keeper is there: collisions cost
    vec.close()


@pytest.mark.parametrize("algorithm", ["dqn", "ppo"])
def test_a_saved_model_loads_to_the_same_greedy_policy(algorithm, tmp_path):
    settings = BaselineSettings(algorithm=algorithm, task="shoot", device="cpu")
    run = BaselineRun(settings, 3, tmp_path)
    run.model = run._build()
    run.model.primitives_done = 1234
    run.save()
    loaded = ALGORITHM_CLASSES[algorithm].load(tmp_path / MODEL, device="cpu")
    assert loaded.primitives_done == 1234
    size = run.model.observation_space.shape[0]
    obs = np.random.default_rng(1).integers(0, 2, (50, size)).astype(np.float32)
    a, _ = run.model.predict(obs, deterministic=True)
    b, _ = loaded.predict(obs, deterministic=True)
    assert (a == b).all() and len(set(a.tolist())) > 1


@pytest.mark.parametrize(
    "algorithm, hyper",
    [
        ("dqn", {"buffer_size": 200, "learning_starts": 5, "batch_size": 4}),
        ("ppo", {"n_steps": 8, "batch_size": 4, "n_epochs": 1}),
    ],
)
def test_pixels_go_through_sb3s_cnn_in_training_and_evaluation(
    algorithm, hyper, tmp_path, monkeypatch
):
    # SB3's default logger would make its folder here (where SB3_LOGDIR points), one a run.
    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path / "sb3"))
    changes = {"observation": "pixels", "episode_seconds": 2.0, "eval_episodes": 1}
    run = train(
        BaselineSettings(**tiny(42, algorithm=algorithm, hyper=hyper, **changes)),
        0,
        tmp_path / "run",
    )
    assert not (tmp_path / "sb3").exists()  # a run leaves nothing outside its folder
    assert set(run.model.observation_space.spaces) == {"image", "set_aside"}
    assert any(type(m).__name__ == "NatureCNN" for m in run.model.policy.modules())
    assert run.record()["primitives"] >= 42
    assert run.evaluate(2, HELD_OUT)["episodes"] == 2


KILLED = """
import sys
from modsoccer.baselines.settings import BaselineSettings
from modsoccer.baselines.training import train
settings = BaselineSettings(**{settings})
train(settings, 2, sys.argv[1])
"""


def test_a_killed_run_resumes_from_its_last_saved_model(tmp_path):
    fields = tiny(3_000, algorithm="dqn", observation="state", hyper={"learning_starts": 100})
    out = tmp_path / "run"
    env = {**os.environ, ENV_VAR: "wrote:run.json:2"}  # killed after its second save
    killed = subprocess.run(
        [sys.executable, "-c", KILLED.format(settings=fields), str(out)],
        env=env,
        capture_output=True,
        timeout=600,
    )
    assert killed.returncode == -signal.SIGKILL, killed.stderr[-2000:]
    saved = json.loads((out / RUN_JSON).read_text())
    assert 2_000 <= saved["primitives"] < 3_000 and len(saved["curve_values"]) == 2
    before = ALGORITHM_CLASSES["dqn"].load(out / MODEL, device="cpu")
    assert before.primitives_done == saved["primitives"]

    run = BaselineRun(BaselineSettings(**fields), 2, out)
    model = run._load()  # what a resumption starts from: the saved parameters and counters
    for key, value in before.policy.state_dict().items():
        assert (model.policy.state_dict()[key] == value).all(), key
    assert model.num_timesteps == before.num_timesteps

    record = train(BaselineSettings(**fields), 2, out).record()
    assert 3_000 <= record["primitives"] < 3_000 + 30  # one macro-action at most beyond
    assert record["algorithm_steps"] > saved["algorithm_steps"]
    assert [c[0] for c in record["curve_values"][:2]] == [c[0] for c in saved["curve_values"]]
    assert len(record["curve_values"]) == 3
    assert record["episodes"] > saved["episodes"]


TINY = """
name = "tiny-baselines"
seeds = 1
modules = "shipped"
eval_episodes = 3
methods = "only_shooting"
baselines = "dqn_state"
[baseline]
budget = 1_200
eval_every = 600
eval_episodes = 2
hyper = {learning_starts = 50}
[coordination]
episode_seconds = 10.0
"""


def test_reproduce_runs_a_baseline_as_a_further_method_with_rliables_aggregates(tmp_path):
    preset = tmp_path / "tiny.toml"
    preset.write_text(TINY)
    args = ["reproduce", "--preset", str(preset), "--out", str(tmp_path / "x"), "--workers", "2"]
    done = modsoccer([*args, "--no-progress", "--json", "--device", "cpu"])
    assert done.returncode == 0, done.stderr[-3000:]
    summary = json.loads(done.stdout)
    rows = {r["method"]: r for r in summary["table1"]}
    assert set(rows) == {"only_shooting", "dqn_state"}
    assert rows["dqn_state"]["success_pct_ci_low"] is not None
    evaluation = json.loads(
        (tmp_path / "x" / "seed0" / "dqn_state" / "evaluation.json").read_text()
    )
    assert evaluation["episodes"] == 3 and evaluation["eval_seed"] == HELD_OUT
    assert evaluation["budget"]["primitives"] == 1_200
    assert evaluation["budget"]["parity_primitives"] > 1_000_000  # the shipped modules' runs
    report = (tmp_path / "x" / "report.md").read_text()
    assert "### Deep RL baselines (issue 23)" in report and "| dqn_state |" in report
    for name in ("aggregates.png", "aggregates.csv", "efficiency.png"):
        assert (tmp_path / "x" / name).is_file(), name
    figures = {(r["method"], r["figure"]) for r in _csv(tmp_path / "x" / "aggregates.csv")}
    assert ("dqn_state", "iqm_success_pct") in figures
    assert ("dqn_state", "p_improve_success_pct") in figures
    assert ("dqn_state", "p_improve_steps_to_collision") not in figures  # of success only
    assert ("only_shooting", "p_improve_success_pct") not in figures


def _csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))
