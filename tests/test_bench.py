"""``modsoccer bench``: the figures it promises, consistent with each other."""

from __future__ import annotations

import json

import numpy as np

import modsoccer
from modsoccer.cli import main
from modsoccer.experiments.bench import loop, world
from modsoccer.experiments.bench.timing import Stopwatch, best_of


def test_bench_json_has_every_figure_and_consistent_ratios(capsys):
    assert main(["bench", "--steps", "20", "--repeats", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in (
        "physics_steps_per_s",
        "physics_raw_steps_per_s",
        "physics_idle_steps_per_s",
        "render_ms",
        "default_render_ms",
        "env_steps_per_s",
        "vision_extract_us",
        "camera_loop_steps_per_s",
        "projected_loop_steps_per_s",
        "projected_loop_physics_steps_per_s",
        "camera_loop_physics_steps_per_s",
        "camera_loop_render_ms",
        "camera_limit_steps_per_s",
        "camera_over_limit",
    ):
        assert out[key] > 0, key
    # The camera loop's limit: its rollout's physics and one frame a control step.
    step_s = 1 / out["camera_loop_physics_steps_per_s"] + out["camera_loop_render_ms"] / 1e3
    assert abs(out["camera_limit_steps_per_s"] * step_s - 1) < 1e-2
    limit = out["camera_loop_steps_per_s"] / out["camera_limit_steps_per_s"]
    assert abs(out["camera_over_limit"] - limit) < 1e-2
    ratio = out["projected_loop_steps_per_s"] / out["projected_loop_physics_steps_per_s"]
    assert abs(out["projected_over_physics"] - ratio) < 1e-2
    raw = out["projected_loop_steps_per_s"] / out["physics_raw_steps_per_s"]
    assert abs(out["projected_over_raw_physics"] - raw) < 1e-2
    assert out["physics_substeps_per_control_step"] == 5
    assert out["provenance"]["mujoco"] and "dm_control" in out["provenance"]


def test_bad_bench_arguments_exit_2(capsys):
    assert main(["bench", "--steps", "0"]) == 2
    assert "--steps and --repeats must be positive" in capsys.readouterr().err


def test_physics_replay_follows_the_loops_trajectory():
    """The recorded controls replayed on the physics give the rollout's own states: the
    physics reference is the physics of the loop being timed."""
    env = modsoccer.load("shoot_avoid", seed=0, render_camera=False)
    actions = world.rollout_actions(40)
    episodes = world.record_controls(env, actions)
    assert sum(len(c) for _, c in episodes) == 40
    env.reset()
    physics = env.physics
    physics.set_state(episodes[0][0])
    physics.forward()
    qpos_after = []
    for c in episodes[0][1]:
        physics.data.ctrl[:] = c
        for _ in range(5):
            physics.step()
        qpos_after.append(physics.data.qpos.copy())
    env2 = modsoccer.load("shoot_avoid", seed=0, render_camera=False)
    env2.reset()
    driven = []
    for a in actions.tolist()[: len(qpos_after)]:
        env2.step(a)
        driven.append(env2.physics.data.qpos.copy())
    q = int(env2.task._car_qpos)
    car = slice(q, q + 2)  # the car's x, y
    assert np.allclose(np.array(qpos_after)[:, car], np.array(driven)[:, car], atol=1e-3)


def test_stopwatch_adds_up_its_blocks_and_best_of_keeps_the_least():
    ticks = iter([0.0, 1.0, 5.0, 7.0])
    watch = Stopwatch(lambda: next(ticks))
    with watch:
        pass
    with watch:
        pass
    assert watch.seconds == 3.0
    times = iter([3.0, 1.0, 2.0])
    assert best_of(3, lambda: next(times)) == 1.0


def test_loop_section_times_every_stage_and_its_layers_add_up():
    out = loop.bench_loop(steps=20, repeats=1)
    assert out["loop_primitives"] >= 2000
    for stage in loop.STAGES:
        assert out[f"loop_{stage}_steps_per_s"] > 0, stage
    assert out["loop_raw_over_raw"] == 1.0
    # The layers are the learners' loop taken apart: their costs add up to its time a step.
    total = sum(out[f"cost_{layer}_us"] for layer in loop.LAYERS)
    assert abs(total - 1e6 / out["loop_macro_steps_per_s"]) < 1e-6 * total
