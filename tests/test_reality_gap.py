"""Reality-gap profiles (issue 24): each perturbation changes what it names and nothing else,
a profile is deterministic per seed, bad specs are one-line errors with exit code 2, and the
remedies and measures behave as documented.
"""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from dm_control.rl.control import PhysicsError

import modsoccer
from modsoccer.behaviours.training import ModuleLearner, TrainSettings
from modsoccer.cli import main
from modsoccer.control.scripted import mixed_policy
from modsoccer.coordination.learner import CoordinationSettings, Evaluator
from modsoccer.errors import UsageError
from modsoccer.experiments import reality_gap
from modsoccer.experiments.presets import ReproduceSettings
from modsoccer.experiments.reality_gap import paired_ratio
from modsoccer.experiments.statistics import Episodes
from modsoccer.learning.loop import Seeds
from modsoccer.perception import adaptive, profiles, reality
from modsoccer.perception.switch import open_env
from modsoccer.tasks.camera import render, segmentation_masks

SEED = 0
ACTIONS = (1, 1, 0, 2, 1, 1)  # a fixed primitive sequence: forward, steering both ways


def rollout(spec: str | None, seed: int = SEED, steps: int = len(ACTIONS)):
    """Frames (the reset's, then each step's), final qpos, and the profile's draw."""
    env = modsoccer.load("shoot_avoid", seed=seed)
    gap = reality.attach(env, spec)
    timestep = env.reset()
    frames = [timestep.observation["camera"]]
    for action in ACTIONS[:steps]:
        timestep = env.step(action)
        frames.append(timestep.observation["camera"])
    qpos = env.physics.data.qpos.copy()
    draw = gap.draw if gap is not None else None
    return env, frames, qpos, draw


@pytest.fixture(scope="module")
def clean():
    env, frames, qpos, _ = rollout(None)
    geoms = env.task.object_geoms(env.physics)
    cam = env.task.task_observables["camera"]._cache[1]
    env.close()
    return frames, qpos, geoms, cam


# ----------------------------------------------------------------------------- specs
@pytest.mark.parametrize(
    "spec",
    ["bogus", "lab,noise=-1:3", "lab,latency=0.5:1", "lab,colour=1:2", "lab,blur=3:1", "lab,jpeg"],
)
def test_bad_profiles_are_one_line_errors(spec):
    with pytest.raises(UsageError) as err:
        profiles.profile(spec)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    "argv",
    [
        ["gap", "agreement", "--world", "nowhere"],
        ["gap", "agreement", "--world", "lab,tilt=0:45"],
        ["gap", "agreement", "--world", "lab", "--vision", "psychic"],
        ["evaluate", "--run", "modsoccer/data/modules/avoid-seed0", "--world", "harsh,noise=99"],
    ],
)
def test_bad_profiles_exit_2(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "\n" not in err


def test_specs_read_back_canonically():
    assert profiles.profile("lab").name == "lab"
    assert profiles.profile(" lab ").ranges == profiles.profile("lab").ranges
    changed = profiles.profile("lab,noise=1:2,jpeg=off")
    assert dict((n, (lo, hi)) for n, lo, hi in changed.ranges)["noise"] == (1.0, 2.0)
    assert "jpeg" not in changed.names()
    assert profiles.profile(changed.name) == changed
    assert profiles.profile("clean").clean and not profiles.profile("clean,latency=1").clean


def test_the_projected_path_refuses_image_profiles_and_takes_world_ones():
    with pytest.raises(UsageError, match="projected perception renders no image"):
        open_env("avoid", 0, "projected", profile="lab")
    env, perceive = open_env("avoid", 0, "projected", profile="clean,keeper_speed=0.5:0.5")
    perceive(env.reset())
    assert env.task.settings.keeper.speed == pytest.approx(0.15)
    env.close()
    with pytest.raises(UsageError):
        open_env("avoid", 0, "projected", vision="adaptive")


def test_reproduce_settings_check_the_evaluation_world():
    with pytest.raises(UsageError):
        ReproduceSettings(eval_world="moon")
    with pytest.raises(UsageError):
        ReproduceSettings(eval_vision="psychic")
    assert ReproduceSettings().evaluation() == {}
    assert ReproduceSettings(eval_world="lab").evaluation() == {"profile": "lab"}


# ----------------------------------------------------------------------------- determinism
def test_a_profile_is_deterministic_per_seed():
    _, frames_a, qpos_a, draw_a = rollout("harsh", steps=3)
    _, frames_b, qpos_b, draw_b = rollout("harsh", steps=3)
    assert draw_a == draw_b
    assert all(np.array_equal(a, b) for a, b in zip(frames_a, frames_b, strict=True))
    assert np.array_equal(qpos_a, qpos_b)
    _, _, _, draw_c = rollout("harsh", seed=SEED + 1, steps=0)
    assert draw_c != draw_a


def test_the_draw_leaves_the_episodes_stream_alone(clean):
    """A profile reads the environment's random state and never draws from it: the episode
    starts where the clean one does (paired episodes).
    """
    env, *_ = rollout("lab", steps=0)
    env_clean = modsoccer.load("shoot_avoid", seed=SEED)
    env_clean.reset()
    env.reset(), env_clean.reset()  # the second episode of each
    assert np.array_equal(env.physics.data.qpos, env_clean.physics.data.qpos)


# ----------------------------------------------------------------------------- one at a time
@pytest.mark.parametrize("spec", ["clean,light=0.8:0.8", "clean,blur=1:1", "clean,jpeg=40:40"])
def test_image_perturbations_change_the_frame_and_not_the_world(spec, clean):
    frames, qpos, _, _ = clean
    _, seen, seen_qpos, _ = rollout(spec)
    assert np.array_equal(seen_qpos, qpos)
    assert not np.array_equal(seen[0], frames[0])


def test_sensor_perturbations_are_functions_of_the_clean_frame(clean):
    frames = clean[0]
    _, seen, _, draw = rollout("clean,blur=1.2:1.2,exposure=0.8:0.8", steps=0)
    expected = np.clip(cv2.GaussianBlur(frames[0], (0, 0), 1.2) * np.float32(0.8) + 0.5, 0, 255)
    assert np.array_equal(seen[0], expected.astype(np.uint8))


@pytest.mark.parametrize("name", ["hue", "saturation", "value"])
def test_paint_changes_the_painted_objects_only(name, clean):
    frames, qpos, geoms, cam = clean
    _, seen, seen_qpos, draw = rollout(
        f"clean,{name}=0.7:0.7" if name != "hue" else "clean,hue=20:20"
    )
    assert np.array_equal(seen_qpos, qpos)
    # The reset frame: the clean rollout's segmentation is of its last frame, so re-render.
    env = modsoccer.load("shoot_avoid", seed=SEED)
    env.reset()
    cam = env.task.task_observables["camera"]._cache[1]
    masks = segmentation_masks(render(cam, segmentation=True), env.task.object_geoms(env.physics))
    painted = np.any(list(masks.values()), axis=0)
    carpet_geom = env.physics.model.name2id("carpet", "geom")
    seg = render(cam, segmentation=True)
    painted |= seg[..., 0] == carpet_geom
    env.close()
    changed = np.any(seen[0] != frames[0], axis=-1)
    assert changed.any()
    assert not (changed & ~painted).any()


def test_tilt_and_fov_move_the_camera_not_the_world(clean):
    frames, qpos, _, _ = clean
    env, seen, seen_qpos, _ = rollout("clean,tilt=3:3,fov=-2:-2", steps=0)
    cam = env.physics.bind(env.task.car.camera)
    assert cam.fovy == pytest.approx(58.0)
    nominal = modsoccer.load("shoot_avoid", seed=SEED)
    nominal.reset()
    assert not np.allclose(cam.quat, nominal.physics.bind(nominal.task.car.camera).quat)
    assert np.array_equal(env.physics.data.qpos, nominal.physics.data.qpos)
    assert not np.array_equal(seen[0], frames[0])


def test_latency_delays_the_frames(clean):
    frames = clean[0]
    _, seen, _, _ = rollout("clean,latency=2:2")
    assert np.array_equal(seen[0], frames[0]) and np.array_equal(seen[2], frames[0])
    assert all(np.array_equal(seen[t], frames[t - 2]) for t in range(2, len(frames)))


def test_world_perturbations_change_the_physics_only(clean):
    frames, qpos, _, _ = clean
    spec = "clean,wheel_friction=0.5:0.5,ball_mass=2:2,keeper_speed=1.5:1.5"
    env, seen, seen_qpos, _ = rollout(spec)
    assert np.array_equal(seen[0], frames[0])  # the world has not moved yet
    assert not np.array_equal(seen_qpos, qpos)
    assert env.task.settings.keeper.speed == pytest.approx(0.45)
    nominal = modsoccer.load("shoot_avoid", seed=SEED)
    nominal.reset()
    ball = env.task.object_geoms(env.physics)["ball"][0]
    body = env.physics.model.geom_bodyid[ball]
    assert env.physics.model.body_mass[body] == pytest.approx(
        2 * nominal.physics.model.body_mass[body]
    )


def test_world_perturbations_at_one_are_the_clean_world(clean):
    """Friction, mass and speed at a factor of 1 give the clean trajectory bit for bit: the
    wheels' contact takes its friction and nothing else from the change.
    """
    _, seen, seen_qpos, _ = rollout("clean,wheel_friction=1:1,ball_mass=1:1,keeper_speed=1:1")
    assert np.array_equal(seen_qpos, clean[1])
    assert all(np.array_equal(a, b) for a, b in zip(seen, clean[0], strict=True))


def test_a_lighter_ball_no_longer_diverges():
    """``ball_mass`` x0.6 (harsh's lower end) diverged within the first scripted episode
    (``mjWARN_BADQPOS``, then ``BADQVEL``, on the ball's free joint) while the contact
    regulariser kept the nominal ball's inverse weight; with the model's constants
    recomputed the same episodes run to their end, and the constants match the mass.
    """
    env = modsoccer.load("shoot_avoid", seed=SEED, render_camera=False)
    reality.attach(env, "clean,ball_mass=0.6:0.6")
    policy = mixed_policy(np.random.default_rng(SEED), 0.5)
    for _ in range(2):
        timestep = env.reset()
        while not timestep.last():
            timestep = env.step(policy(timestep.observation))
    model = env.physics.model
    body = model.geom_bodyid[env.task.object_geoms(env.physics)["ball"][0]]
    assert model.body_invweight0[body, 0] == pytest.approx(1 / model.body_mass[body])


# ----------------------------------------------------------------------------- remedies
def test_adaptive_vision_keeps_lines_that_a_darker_exposure_hides():
    _, seen, _, _ = rollout("clean,exposure=0.7:0.7", steps=0)
    assert vision_lines(seen[0], "fixed") is None
    assert vision_lines(seen[0], "adaptive") is not None


def vision_lines(image, mode):
    return adaptive.extractor(mode)(image).lines


def test_adaptive_vision_reads_the_clean_frames_as_fixed_vision_does(clean):
    for frame in clean[0]:
        a, f = adaptive.extract_adaptive(frame), adaptive.extractor("fixed")(frame)
        assert (a.ball is None) == (f.ball is None) and (a.goal is None) == (f.goal is None)
        assert (a.lines is None) == (f.lines is None)


def test_paired_ratio_of_the_same_episodes_is_one():
    rng = np.random.default_rng(0)
    runs = [
        Episodes(rng.random(20) < 0.5, rng.integers(10, 300, 20).astype(float), np.ones(20))
        for _ in range(2)
    ]
    ratio, lo, hi = paired_ratio(runs, runs, "success_pct")
    assert ratio == pytest.approx(1.0) and lo == pytest.approx(1.0) and hi == pytest.approx(1.0)
    halved = [
        Episodes(r.scored & (np.arange(20) % 2 == 0), r.primitives, r.collisions) for r in runs
    ]
    ratio, lo, hi = paired_ratio(runs, halved, "success_pct")
    assert lo <= ratio <= hi < 1.0


# ----------------------------------------------------------------------------- randomisation
def test_domain_randomisation_is_checked_against_the_perception():
    s = CoordinationSettings(randomise={"tilt": [-2, 2], "latency": [0, 1]})
    s.check()
    assert s.randomise == {"tilt": [-2.0, 2.0], "latency": [0.0, 1.0]}
    with pytest.raises(UsageError, match="projected perception renders no image"):
        CoordinationSettings(randomise={"noise": [1, 2]}).check()
    with pytest.raises(UsageError):
        CoordinationSettings(randomise={"gravity": [0, 1]})


def test_a_module_learns_in_the_randomised_world_and_is_evaluated_in_the_clean_one():
    settings = TrainSettings(module="avoid", randomise={"keeper_speed": [1.5, 1.5]})
    settings.check()
    assert settings.randomise == {"keeper_speed": [1.5, 1.5]}
    learner = ModuleLearner(settings, Seeds.of(0))
    learning, evaluating = learner.macro.env, learner._env(1).env
    nominal = evaluating.task.settings.keeper.speed
    learning.reset()
    evaluating.reset()
    assert learning.task.settings.keeper.speed == pytest.approx(1.5 * nominal)
    assert evaluating.task.settings.keeper.speed == nominal
    with pytest.raises(UsageError, match="projected perception renders no image"):
        TrainSettings(module="avoid", randomise={"jpeg": [60, 90]}).check()
    TrainSettings(module="avoid", perception="camera", randomise={"jpeg": [60, 90]}).check()
    with pytest.raises(UsageError):
        TrainSettings(module="shoot", randomise={"gravity": [0, 1]})
    # From the command line (--set randomise.NAME=...), as text.
    for text in ("1.5:1.5", "[1.5, 1.5]"):
        assert TrainSettings(module="avoid", randomise={"keeper_speed": text}) == settings
    with pytest.raises(UsageError):
        TrainSettings(module="avoid", randomise={"keeper_speed": "fast"})


def test_the_projected_path_delays_its_percepts_as_the_camera_its_frames():
    percepts = {}
    for spec in ("clean", "clean,latency=2:2"):
        env, perceive = open_env("avoid", 0, "projected", profile=spec)
        timestep = env.reset()
        seen = [perceive(timestep)]
        for action in ACTIONS:
            timestep = env.step(action)
            seen.append(perceive(timestep))
        percepts[spec] = seen
        env.close()
    clean, late = percepts["clean"], percepts["clean,latency=2:2"]
    assert late[:3] == [clean[0]] * 3
    assert late[2:] == clean[:-2]


# ----------------------------------------------------------------------------- the table
def _result(vision: str, worlds: dict) -> dict:
    runs = {
        w: {"modular": [{"episodes": len(s), "per_episode": per} for s, per in runs]}
        for w, runs in worlds.items()
    }
    return {"episodes": 4, "vision": vision, "worlds": list(worlds), "runs": runs}


def _per(scored, collisions):
    return (scored, {"scored": scored, "primitives": [100] * len(scored), "collisions": collisions})


def test_the_table_pairs_each_world_with_the_clean_camera(tmp_path):
    fixed = tmp_path / "fixed.json"
    fixed.write_text(
        json.dumps(
            _result(
                "fixed",
                {"clean": [_per([1, 1, 0, 1], [1, 1, 1, 1])], "lab": [_per([1, 0], [2, 2])]},
            )
        )
    )
    adaptive_file = tmp_path / "adaptive.json"
    adaptive_file.write_text(json.dumps(_result("adaptive", {"lab": [_per([1, 1], [1, 1])]})))
    assert main(["gap", "table", "--result", str(fixed), "--result", str(adaptive_file),
                 "--out", str(tmp_path / "drops.json")]) == 0  # fmt: skip
    rows = {r["world"]: r for r in json.loads((tmp_path / "drops.json").read_text())["rows"]}
    assert set(rows) == {"clean", "lab", "lab / adaptive"}
    # lab's two episodes against the clean run's first two (both scored): half the success,
    # and half the steps to collision (2 collisions an episode against 1).
    assert rows["lab"]["success_pct_share"] == pytest.approx(0.5)
    assert rows["lab"]["steps_to_collision_share"] == pytest.approx(0.5)
    assert rows["lab / adaptive"]["success_pct_share"] == pytest.approx(1.0)
    assert main(["gap", "table", "--result", str(tmp_path / "missing.json")]) == 2


def test_tables_learned_with_randomisation_are_told_apart_from_the_clean_ones(tmp_path):
    # A reproduce folder whose coordinator learned clean, over a module that learned
    # randomised: its evaluation is labelled randomised, and so is the gap result of it.
    module = tmp_path / "seed0" / "modules" / "shoot"
    module.mkdir(parents=True)
    (module / "run.json").write_text(json.dumps({"settings": {"randomise": {"tilt": [-2, 2]}}}))
    folder = tmp_path / "seed0" / "only_shooting"
    folder.mkdir()
    elsewhere = str(tmp_path / "moved" / "shoot")  # where it was made: read beside it instead
    evaluation = {"modules": {"shoot": elsewhere}, "settings": {"perception": "projected"}}
    (folder / "evaluation.json").write_text(json.dumps(evaluation))
    assert reality_gap.learned_randomised(folder)
    (module / "run.json").write_text(json.dumps({"settings": {"randomise": {}}}))
    assert not reality_gap.learned_randomised(folder)
    learner = {"modules": {}, "settings": {"randomise": {"tilt": [-2, 2]}}}
    assert reality_gap.learned_randomised(folder, learner)

    result = _result("fixed", {"clean": [_per([1, 0], [1, 1])], "lab": [_per([1, 1], [1, 1])]})
    merged = reality_gap.merge([_written(tmp_path / "clean.json", result)])
    assert set(merged) == {"clean", "lab"}
    result["randomised"] = ["modular"]
    merged = reality_gap.merge([_written(tmp_path / "dr.json", result)])
    assert set(merged) == {"clean / randomised", "lab / randomised"}


def _written(path, result: dict):
    path.write_text(json.dumps(result))
    return path


def test_the_share_of_the_gap_a_remedy_closes(tmp_path):
    # Clean scores all four episodes, lab the last two, adaptive vision three: it closes half
    # of lab's gap; a remedy that changes nothing closes none of it, in every resample.
    clean = _per([1, 1, 1, 1], [1, 1, 1, 1])
    fixed = _result("fixed", {"clean": [clean], "lab": [_per([0, 0, 1, 1], [1, 1, 1, 1])]})
    better = _result("adaptive", {"lab": [_per([1, 0, 1, 1], [1, 1, 1, 1])]})
    same = _result("calibrated", {"lab": [_per([0, 0, 1, 1], [1, 1, 1, 1])]})
    files = [_written(tmp_path / f"{n}.json", r) for n, r in
             (("fixed", fixed), ("better", better), ("same", same))]  # fmt: skip
    rows = reality_gap.closed_gaps(reality_gap.merge(files))
    success = {r["remedy"]: r for r in rows if r["statistic"] == "success_pct"}
    assert set(success) == {"lab / adaptive", "lab / calibrated"}
    half = success["lab / adaptive"]
    assert (half["clean"], half["gap"], half["remedied"]) == (100.0, 50.0, 75.0)
    assert half["closed"] == pytest.approx(0.5)
    assert half["closed_ci"][0] <= 0.5 <= half["closed_ci"][1]
    assert success["lab / calibrated"]["closed"] == 0.0
    assert success["lab / calibrated"]["closed_ci"] == [0.0, 0.0]
    assert main(["gap", "table", *(f"--result={f}" for f in files), "--json"]) == 0


def test_an_evaluator_under_a_profile_looks_through_the_camera():
    class Modules:
        states = None

    s = CoordinationSettings()
    assert Evaluator.of(s, Modules()).perception == "projected"
    assert Evaluator.of(s, Modules(), "lab").perception == "camera"
    assert Evaluator.of(s, Modules(), None, "adaptive").perception == "camera"


def test_a_diverging_evaluation_is_reported_and_the_others_go_on(tmp_path, monkeypatch):
    for seed in (0, 1):
        folder = tmp_path / f"seed{seed}" / "modular"
        folder.mkdir(parents=True)
        (folder / "evaluation.json").write_text("{}")

    def evaluate(folder, world, episodes, vision):
        if folder.parent.name == "seed0":
            raise PhysicsError("Physics state is invalid. Warning(s) raised: mjWARN_BADQVEL")
        return {"episodes": episodes, "success_pct": 50.0}

    monkeypatch.setattr(reality_gap, "evaluate_folder", evaluate)
    result = reality_gap.evaluate_methods(tmp_path, ["lab"], 2)
    assert len(result["runs"]["lab"]["modular"]) == 1
    (failed,) = result["failed"]
    assert failed["folder"].endswith("seed0/modular") and "BADQVEL" in failed["error"]


def test_evaluations_in_worker_processes_come_back_in_order(tmp_path):
    """With workers, each evaluation runs in a process of its own; one that fails (here: no
    coordinator in its folder) is reported in the sequential order, and the others go on."""
    for seed in (0, 1):
        folder = tmp_path / f"seed{seed}" / "modular"
        folder.mkdir(parents=True)
        (folder / "evaluation.json").write_text("{}")
    result = reality_gap.evaluate_methods(tmp_path, ["lab"], 2, workers=2)
    assert result["runs"] == {"lab": {}}
    assert [f["folder"] for f in result["failed"]] == [
        str(tmp_path / "seed0" / "modular"),
        str(tmp_path / "seed1" / "modular"),
    ]
    with pytest.raises(UsageError, match="--workers"):
        reality_gap.evaluate_methods(tmp_path, ["lab"], 2, workers=0)
