"""``modsoccer reproduce`` on a tiny preset: the tables beside the paper's, a rerun that redoes
nothing, and an experiment killed mid-run (every process of it) that resumes to the outputs of
one that was not."""

from __future__ import annotations

import csv
import json

import pytest
from crashtest import assert_same_outputs, kill_group_when, modsoccer

from modsoccer.coordination.methods import ALL_LEARNERS, ALL_METHODS, LATER_LEARNERS
from modsoccer.experiments.presets import load_preset
from modsoccer.experiments.report import convergence
from modsoccer.experiments.reproduce import _same_experiment, plan
from modsoccer.states import shoot_avoid_space

TINY = """
name = "tiny"
seeds = 1
modules = "train"
eval_episodes = 2
eval_seed = 900_000
hidden_states = true
keeper = {view_range = 2.5}
methods = "all"
[hidden]
detect_every = 400
settle = 0.0
detection = {max_order = 1, min_length = 31, skip_visits = 5, criterion = "aic"}
[module.shoot]
steps = 1200
eval_every = 600
eval_episodes = 2
episode_seconds = 10.0
select_candidates = 0
[module.avoid]
steps = 1200
eval_every = 600
eval_episodes = 2
episode_seconds = 10.0
[coordination]
episode_seconds = 10.0
eval_every = 400
eval_episodes = 2
checkpoint_every = 400
[method.relearning]
steps = 1600
[method.modular]
steps = 1600
modular = {steps_episodes = 5, n_clusters = 4}
[method.w_learning]
steps = 1200
[method.q_decomposition]
steps = 1200
[method.decomposed_relearning]
steps = 1200
"""


def reproduce(tmp_path, name: str):
    preset = tmp_path / "tiny.toml"
    preset.write_text(TINY)
    return [
        "reproduce",
        "--preset",
        str(preset),
        "--out",
        str(tmp_path / name),
        "--workers",
        "2",
        "--no-progress",
    ]


@pytest.fixture(scope="module")
def whole(tmp_path_factory):
    """One uninterrupted tiny experiment, shared by the tests (it costs half a minute)."""
    tmp_path = tmp_path_factory.mktemp("reproduce")
    first = modsoccer([*reproduce(tmp_path, "whole"), "--json"])
    assert first.returncode == 0, first.stderr[-2000:]
    return tmp_path, json.loads(first.stdout)


def test_tables_report_and_a_rerun_that_redoes_nothing(whole):
    tmp_path, summary = whole
    args = reproduce(tmp_path, "whole")
    assert summary["failed"] == []
    out = tmp_path / "whole"
    rows = list(csv.DictReader(open(out / "table1.csv")))
    assert [r["method"] for r in rows] == list(ALL_METHODS)  # the paper's six, then the later
    assert rows[6]["paper_success_pct"] == ""  # the paper has no figures for the later ones
    assert (
        rows[0]["paper_success_pct"] == "50.3" and rows[5]["paper_steps_to_collision"] == "3624.8"
    )
    for r in rows:  # every episode ends in a goal, with the ball out, or at the time limit
        ends = float(r["success_pct"]) + float(r["ball_out_pct"]) + float(r["time_limit_pct"])
        assert ends == pytest.approx(100.0) and 0.0 <= float(r["contact_pct"]) < 100.0
        # Each figure's 95 % interval holds it (2 episodes: every resample's value is one of
        # the few the episodes allow, the figure among them).
        for column in ("success_pct", "steps_to_collision", "steps_to_shoot"):
            if r[column]:
                low, high = float(r[f"{column}_ci_low"]), float(r[f"{column}_ci_high"])
                assert low <= float(r[column]) <= high, (r["method"], column)
    table2 = list(csv.DictReader(open(out / "table2.csv")))
    assert [r["method"] for r in table2] == list(ALL_LEARNERS)
    n_states = shoot_avoid_space().n  # every composite state: 11,132
    assert float(table2[0]["states_learned"]) == n_states
    assert 0 <= float(table2[1]["states_learned"]) < n_states
    # The preset's keeper is the world of every module and method.
    avoid = json.loads((out / "seed0" / "modules" / "avoid" / "run.json").read_text())
    assert avoid["settings"]["keeper"] == {"view_range": 2.5}
    for method in ALL_METHODS:
        evaluation = json.loads((out / "seed0" / method / "evaluation.json").read_text())
        assert evaluation["settings"]["keeper"] == {"view_range": 2.5}, method
        per_episode = evaluation["per_episode"]  # what the intervals resample
        assert len(per_episode["scored"]) == 2
        assert 50 * sum(per_episode["scored"]) == evaluation["success_pct"]
    report = (out / "report.md").read_text()
    assert summary["provenance"]["mujoco"] in report and "Made by modsoccer" in report
    assert "## Table 1" in report and "| modular |" in report and "57.3" in report
    assert "### Later methods (issue 22)" in report and "| q_decomposition |" in report
    assert "- **w_learning**: success of shooting" in report  # a paragraph per later method
    assert (out / "actions.png").is_file()
    # Two episodes order nothing; Table 2 dates convergence by the final-level rule.
    assert "| relearning vs only_shooting | not separated" in report
    assert all(int(r["not_learned_runs"]) <= 1 for r in table2)
    for r in table2[2:]:  # the later learners learn in every composite state
        assert float(r["states_learned"]) == n_states
    # With hidden states: the learners' twins ran, and the report compares them.
    assert (out / "seed0" / "modular_hidden" / "evaluation.json").is_file()
    assert "## Hidden states" in report and "| relearning_hidden |" in report
    # Every job's CPU seconds, kept for the rerun that only reads them back.
    timings = json.loads((out / "timings.json").read_text())
    jobs = plan(load_preset(str(tmp_path / "tiny.toml")), out)
    assert set(timings["jobs"]) == {job.name for job in jobs}
    assert all(j["cpu_seconds"] > 0 for j in timings["jobs"].values())
    assert "the jobs' CPU time" in report and summary["cpu_seconds"] == timings["cpu_seconds"]
    assert "## Where the time goes" in report and "| fixed | 1 |" in report
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and "seed0" in p.parts}
    again = modsoccer(args)
    assert again.returncode == 0
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps  # no run was redone
    assert json.loads((out / "timings.json").read_text()) == timings


def test_a_killed_experiment_resumes_to_the_outputs_of_an_uninterrupted_one(whole, tmp_path):
    """Killed three times and resumed, the experiment ends with the uninterrupted one's
    outputs, and its ``table1.csv`` and ``table2.csv`` byte for byte: the same experiment run
    twice on one machine gives the same tables (wall seconds are kept out of the CSV tables;
    the report shows them). One second run serves both claims, so the suite pays for it once.
    """
    killed = tmp_path / "killed"

    def learning(methods) -> bool:
        """Each of ``methods`` has checkpointed."""
        return all((killed / "seed0" / m / "checkpoint.npz").exists() for m in methods)

    # Killed while both of the paper's learners are learning (each has checkpointed, neither
    # has finished), then again while the later learners are (two run at a time).
    for methods in (("relearning", "modular"), LATER_LEARNERS[:2], LATER_LEARNERS[2:]):
        status = kill_group_when(reproduce(tmp_path, "killed"), lambda m=methods: learning(m))
        assert status < 0, f"the experiment finished before it could be killed ({methods})"
        assert not (killed / "seed0" / methods[-1] / "evaluation.json").exists()
    resumed = modsoccer(reproduce(tmp_path, "killed"))
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    skip = ("*.png", "*.md", "settings.json", "summary.json", "timings.json")
    assert_same_outputs(whole[0] / "whole", killed, skip=skip)
    # Every job's seconds are kept across the kills: each job once, by the run that ended it.
    jobs = [
        json.loads((f / "timings.json").read_text())["jobs"] for f in (whole[0] / "whole", killed)
    ]
    assert sorted(jobs[0]) == sorted(jobs[1])
    for table in ("table1.csv", "table2.csv"):
        assert (killed / table).read_bytes() == (whole[0] / "whole" / table).read_bytes(), table


def test_a_preset_with_a_keeper_of_its_own_does_not_take_the_shipped_modules(tmp_path):
    from modsoccer.errors import UsageError
    from modsoccer.experiments.presets import load_preset

    preset = tmp_path / "keeper.toml"
    preset.write_text('modules = "shipped"\nkeeper = {view_range = 1.5}\n')
    with pytest.raises(UsageError, match='set modules = "train"'):
        load_preset(str(preset))


def test_a_world_of_the_keeper_keeps_the_shipped_shooters_and_trains_the_avoiders(tmp_path):
    from modsoccer.errors import UsageError
    from modsoccer.experiments.presets import load_preset
    from modsoccer.experiments.reproduce import plan, shipped_module

    preset = tmp_path / "world.toml"
    preset.write_text(
        'modules = "shipped_shooter"\nkeeper = {speed = 0.2}\n'
        'world = {collision_rule = "once", "start.keeper_x" = [0.8, 1.2]}\n'
    )
    settings = load_preset(str(preset))
    jobs = {job.name: job for job in plan(settings, tmp_path / "out")}
    assert "seed0/modules/avoid" in jobs and "seed0/modules/shoot" not in jobs
    avoider = jobs["seed0/modules/avoid"].kwargs["overrides"]
    world = {"collision_rule": "once", "start.keeper_x": [0.8, 1.2]}
    assert avoider["keeper"] == {"speed": 0.2} and avoider["world"] == world
    fixed = jobs["seed0/fixed"].kwargs
    assert fixed["shoot_run"] == str(shipped_module("shoot", 0))
    assert all(s["world"] == world for s in fixed["settings"].values())
    # A world that changes what the shooter meets too is refused with the shipped shooters.
    preset.write_text('modules = "shipped_shooter"\nworld = {forward_speed = 0.4}\n')
    with pytest.raises(UsageError, match="changes the shooter's task"):
        load_preset(str(preset))
    preset.write_text('modules = "train"\nworld = {"keeper.speed" = 0.4}\n')
    with pytest.raises(UsageError, match="set elsewhere"):
        load_preset(str(preset))


def test_a_sweeps_convergence_is_the_first_point_after_which_the_policy_stays():
    rows = [
        {"env_steps": s, "policy_change_pct": c}
        for s, c in [(0, None), (10, 30.0), (20, 1.0), (30, 3.0), (40, 0.5), (50, 0.0)]
    ]
    assert convergence(rows, 2.0)["env_steps"] == 30  # changes after 30 all at most 2 %
    assert convergence(rows, 5.0)["env_steps"] == 10
    assert convergence(rows[:4], 2.0) is None  # still changing at the end


def test_an_experiment_may_grow_its_methods_but_change_nothing_else():
    """``--methods all`` over a ``--methods paper`` folder adds the later methods' jobs to the
    six it reuses; fewer methods, or another setting, is another experiment.
    """
    paper = {"methods": ["only_shooting", "modular"], "seeds": 10}
    assert _same_experiment(paper, {**paper, "methods": [*paper["methods"], "top_q"]})
    assert not _same_experiment(paper, {**paper, "methods": ["modular"]})
    assert not _same_experiment(paper, {"methods": [*paper["methods"], "top_q"], "seeds": 9})
