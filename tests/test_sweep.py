"""``modsoccer sweep``: the grid and its runs (modules shared, folders named by settings),
the same runs as ``modsoccer reproduce``, the summary over seeds, and a micro sweep run for
real: a rerun that redoes nothing, Ctrl-C and a rerun that ends where an uninterrupted sweep
does, and the Ray backend giving the same results as local processes."""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest
from crashtest import assert_same_outputs, modsoccer

from modsoccer.behaviours.training import settings_for
from modsoccer.config import override
from modsoccer.coordination import CoordinationSettings
from modsoccer.errors import UsageError
from modsoccer.experiments import reproduce, sweep, sweep_config, sweep_summary
from modsoccer.experiments.runner import Outcome

# The smallest sweep that runs every kind of job: both modules trained, a fixed coordinator
# and modular learning, two values of one of modular learning's settings.
MICRO = """
name = "micro"
seeds = 1
methods = ["summation", "modular"]
modules = "train"
eval_episodes = 1
[module.shoot]
steps = 500
eval_every = 500
eval_episodes = 1
episode_seconds = 5.0
select_candidates = 0
[module.avoid]
steps = 500
eval_every = 500
eval_episodes = 1
episode_seconds = 5.0
select_candidates = 0
[coordination]
episode_seconds = 5.0
eval_every = 200
eval_episodes = 1
checkpoint_every = 200
steps = 400
[method.modular]
modular = {steps_episodes = 2}
[grid]
"coordination.modular.n_clusters" = [3, 4]
"""


def config(text: str = MICRO, **changes) -> sweep_config.SweepConfig:
    raw = tomllib.loads(text)
    return sweep_config.SweepConfig(**{**raw, **changes})


# ---------------------------------------------------------------------------- the plan


def test_a_coordinator_setting_trains_modules_once_and_evaluates_what_it_changes(tmp_path):
    plan = sweep.plan(config(seeds=2), tmp_path)
    functions = [job.function.rsplit(":", 1)[1] for job in plan.jobs]
    # Per seed: 2 modules, modular learning at 2 values, summation once (it never reads
    # modular learning's settings), in one job of the fixed methods.
    assert sorted(functions) == sorted(
        ["train_module"] * 4 + ["learn_method"] * 4 + ["evaluate_fixed_runs"] * 2
    )
    runs = {(r.method, r.seed, json.dumps(r.values)) for r in plan.runs}
    assert len(runs) == len(plan.runs) == 6
    modular = [r for r in plan.runs if r.method == "modular" and r.seed == 0]
    assert [r.values for r in modular] == [
        {"coordination.modular.n_clusters": 3},
        {"coordination.modular.n_clusters": 4},
    ]
    assert modular[0].setting.startswith("modular.n_clusters=3-")
    learn = {j.name: j for j in plan.jobs if j.function.endswith("learn_method")}
    for run in modular:  # both wait for the seed's two modules, the same two folders
        job = learn[run.name]
        assert len(job.after) == 2 and all(a.startswith("modules/") for a in job.after)
        assert job.kwargs["shoot_run"] == str(tmp_path / job.after[0])
        assert (
            job.kwargs["settings"]["modular.n_clusters"]
            == run.values["coordination.modular.n_clusters"]
        )
    # The resolved settings beside the runs: the coordinator's, and each module's.
    record = plan.settings[f"runs/modular/{modular[1].setting}"]
    assert record["settings"]["modular"]["n_clusters"] == 4
    assert record["settings"]["modular"]["steps_episodes"] == 2
    assert record["modules"]["avoid"]["settings"]["select_candidates"] == 0


def test_a_module_setting_trains_that_module_per_value_and_its_coordinators_follow(tmp_path):
    c = config(grid={"module.avoid.alpha": [0.1, 0.2]}, methods=["summation", "avoid"])
    plan = sweep.plan(c, tmp_path)
    trained = sorted(j.name.split("/")[1] for j in plan.jobs if "train_module" in j.function)
    assert trained == ["avoid", "avoid", "shoot"]  # the shooter is shared
    summation = [r for r in plan.runs if r.method == "summation"]
    assert len({r.setting for r in summation}) == 2
    avoid = [r for r in plan.runs if r.method == "avoid"]
    assert [r.values for r in avoid] == [{"module.avoid.alpha": 0.1}, {"module.avoid.alpha": 0.2}]
    assert avoid[0].setting.startswith("avoid.alpha=0.1-")


def test_shipped_modules_are_used_where_the_package_has_them_and_settings_are_default(tmp_path):
    shipped = [reproduce.shipped_module(m, 0) for m in ("shoot", "avoid")]
    if None in shipped or reproduce.shipped_module("shoot", 99) is not None:
        pytest.skip("needs the package's module runs of seed 0 and none of seed 99")
    c = config(grid={}, modules="shipped", module={}, seeds=[0, 99], methods=["summation"])
    plan = sweep.plan(c, tmp_path)
    trained = sorted(j.name for j in plan.jobs if j.function.endswith("train_module"))
    assert [(t.split("/")[1], t.split("/")[-1]) for t in trained] == [
        ("avoid", "seed99"),
        ("shoot", "seed99"),
    ]
    (fixed,) = [j for j in plan.jobs if j.name.startswith("fixed/seed0/")]
    assert fixed.kwargs["runs"][0]["shoot_run"] == str(shipped[0]) and not fixed.after
    # A module with settings of its own is trained for every seed.
    c = dataclasses.replace(c, module={"shoot": {"alpha": 0.2}})
    trained = [j.name for j in sweep.plan(c, tmp_path).jobs if "train_module" in j.function]
    assert sorted(t.split("/")[1] for t in trained) == ["avoid", "shoot", "shoot"]


def test_folders_are_named_by_resolved_settings(tmp_path):
    a = sweep.plan(config(), tmp_path)
    again = sweep.plan(config(), tmp_path / "elsewhere")
    assert [r.setting for r in a.runs] == [r.setting for r in again.runs]  # deterministic
    # One setting spelled two ways (a nested table, a dotted name), or left at its default,
    # is one folder; a changed base setting is another.
    k = CoordinationSettings().modular.n_clusters

    def modular_hash(c):
        run = next(r for r in sweep.plan(c, tmp_path).runs if r.method == "modular")
        return run.setting.split("-")[-1]

    nested = modular_hash(config(grid={"coordination.modular": [{"n_clusters": k}]}))
    assert nested == modular_hash(config(grid={"coordination.modular.n_clusters": [k]}))
    assert nested == modular_hash(config(grid={}))
    assert nested != modular_hash(config(grid={"coordination.modular.n_clusters": [k + 1]}))
    longer = config(eval_episodes=2)
    assert {r.setting for r in sweep.plan(longer, tmp_path).runs}.isdisjoint(
        {r.setting for r in a.runs}
    )


def test_points_combine_with_the_grid():
    c = config(points=[{"method.modular.steps": 400}, {"method.modular.steps": 800}])
    values = sweep_config.settings_points(c)
    assert len(values) == 4
    assert {v["method.modular.steps"] for v in values} == {400, 800}
    assert c.swept == ("coordination.modular.n_clusters", "method.modular.steps")


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"grid": {"coordination.no_such_setting": [1]}}, "unknown setting"),
        ({"grid": {"shoot.alpha": [0.1]}}, "name it coordination.NAME"),
        ({"grid": {"coordination.modular.n_clusters": []}}, "non-empty list"),
        ({"grid": {"coordination.modular.n_clusters": [1]}}, "n_clusters must be at least 2"),
        ({"methods": ["modular", "dribbling"]}, "unknown methods"),
        ({"seeds": [0, 0]}, "seeds repeat"),
        ({"plot": {"against": "coordination.steps"}}, "the sweep sweeps"),
    ],
)
def test_bad_sweeps_are_refused_in_one_line_before_anything_runs(tmp_path, changes, message):
    with pytest.raises(UsageError, match=message):
        sweep.plan(config(**changes), tmp_path)
    assert not any(tmp_path.iterdir())


def test_the_cli_refuses_bad_input_with_exit_2(tmp_path, capsys):
    from modsoccer.cli import main

    path = tmp_path / "s.toml"
    path.write_text("who = 1\n" + MICRO)
    assert main(["sweep", "--config", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "unknown keys ['who']" in capsys.readouterr().err
    path.write_text(MICRO)
    out = str(tmp_path / "o")
    assert main(["sweep", "--config", str(path), "--out", out, "--backend", "slurm"]) == 2
    assert main(["sweep", "--config", str(path), "--out", out, "--address", "h:1"]) == 2
    assert "--address needs --backend ray" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()  # refused before anything was written


def test_the_example_in_help_is_a_valid_sweep(tmp_path):
    c = sweep_config.SweepConfig(**tomllib.loads(sweep_config.EXAMPLE_TOML))
    plan = sweep.plan(c, tmp_path)
    modular = {r.setting for r in plan.runs if r.method == "modular"}
    assert len(modular) == 12  # 3 cluster counts x 2 merge distances x 2 perceptions
    trained = [j for j in plan.jobs if j.function.endswith("train_module")]
    assert len(trained) == 3 * 2 * 2  # seeds x modules x perceptions
    assert "modsoccer sweep --config isodata.toml" in sweep_config.EXAMPLE


def _runs_of(jobs) -> set:
    """Every run a job list makes, by what decides its results (paths aside)."""
    modules = {}  # folder -> resolved module settings
    for job in jobs:
        if job.function.endswith(":train_module"):
            k = job.kwargs
            s = override(settings_for(k["module"]), k["overrides"])
            modules[k["out"]] = (k["seed"], json.dumps(dataclasses.asdict(s), sort_keys=True))
    runs = {("module", v) for v in modules.values()}
    for job in jobs:
        if job.function.endswith(":evaluate_fixed_methods"):
            k = job.kwargs
            items = [{**k, "method": m, "settings": k["settings"][m]} for m in k["methods"]]
        elif job.function.endswith(":evaluate_fixed_runs"):
            items = job.kwargs["runs"]
        elif job.function.endswith(":learn_method"):
            items = [job.kwargs]
        else:
            continue
        for k in items:
            s = override(CoordinationSettings(), {**k["settings"], "method": k["method"]})
            fields = dataclasses.asdict(s).items()
            read = {n: v for n, v in fields if sweep_config.reads(k["method"], n)}
            runs.add(
                (
                    k["method"],
                    k.get("seed"),
                    k["eval_seed"],
                    k["episodes"],
                    json.dumps(read, sort_keys=True),
                    modules[k["shoot_run"]],
                    modules[k["avoid_run"]],
                )
            )
    return runs


def test_reproduce_is_one_sweep(tmp_path):
    """A reproduce preset read as a sweep makes the runs reproduce makes."""
    from modsoccer.experiments.presets import load_preset

    preset = tmp_path / "tiny.toml"
    text = MICRO.split("[grid]")[0].replace('methods = ["summation", "modular"]', "")
    preset.write_text(text.replace("seeds = 1", "seeds = 2"))
    ours = sweep.plan(sweep_config.load_config(str(preset)), tmp_path / "sweep").jobs
    theirs = reproduce.plan(load_preset(str(preset)), tmp_path / "reproduce")
    assert _runs_of(ours) == _runs_of(theirs)
    assert len(_runs_of(ours)) == 2 * 2 + 2 * 6  # per seed: the modules, the six methods


# ---------------------------------------------------------------------------- the summary


def test_the_summary_has_one_row_a_setting_with_mean_and_std_over_seeds(tmp_path):
    c = config(seeds=3)
    plan = sweep.plan(c, tmp_path)
    outcomes = {}
    for job in plan.jobs:
        if job.function.endswith("learn_method"):
            seed = job.kwargs["seed"]
            k = job.kwargs["settings"]["modular.n_clusters"]
            summary = {"success_pct": 10.0 * k + seed, "areas": {"relearn": k}, "seed": seed}
            if (k, seed) == (4, 2):
                outcomes[job.name] = Outcome(job.name, False, error="ValueError: no ball")
                continue
            outcomes[job.name] = Outcome(job.name, True, summary=summary)
        elif job.function.endswith("evaluate_fixed_runs"):
            summary = {item["name"]: {"success_pct": 5.0} for item in job.kwargs["runs"]}
            outcomes[job.name] = Outcome(job.name, True, summary=summary)
        else:
            outcomes[job.name] = Outcome(job.name, True, summary={"success_pct": 1.0})
    summaries = {run.name: sweep.run_summary(run, outcomes) for run in plan.runs}
    summary = sweep_summary.write(c, tmp_path, plan.runs, summaries, 60.0, {})
    rows = list(csv.DictReader(open(tmp_path / "summary.csv")))
    assert [(r["method"], r["coordination.modular.n_clusters"], r["runs"]) for r in rows] == [
        ("summation", "", "3"),
        ("modular", "3", "3"),
        ("modular", "4", "2"),
    ]
    assert float(rows[1]["success_pct"]) == pytest.approx(31.0)  # 30, 31, 32
    assert float(rows[1]["success_pct_std"]) == pytest.approx(1.0)
    assert float(rows[2]["success_pct"]) == pytest.approx(40.5)  # seed 2 failed
    assert float(rows[2]["areas.relearn"]) == 4.0 and "seed" not in rows[2]
    assert rows[2]["failed"] == "1"
    assert len(list(csv.DictReader(open(tmp_path / "results.csv")))) == 9
    text = (tmp_path / "summary.md").read_text()
    assert "| modular | 3 | 3 | 31.0 ± 1.0 |" in text
    assert "ValueError: no ball" in text and summary["failed"] == [
        next(r.name for r in plan.runs if r.method == "modular" and r.seed == 2 and "=4" in r.name)
    ]
    assert (tmp_path / "plot.png").read_bytes()[:4] == b"\x89PNG"
    assert summary["plot"] == str(tmp_path / "plot.png")


# ---------------------------------------------------------------------------- real runs


# The sweep run for real: MICRO at one setting (4 jobs: 2 modules, modular learning, summation).
RUN = MICRO.split("[grid]")[0]


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _args(out: Path, *extra: str) -> list[str]:
    config_file = out.parent / "run.toml"
    config_file.write_text(RUN)
    args = ["sweep", "--config", str(config_file), "--out", str(out), "--no-progress"]
    return [*args, "--workers", "2", *extra]


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    """The micro sweep, uninterrupted, on local processes (shared: it costs seconds)."""
    out = tmp_path_factory.mktemp("sweep") / "local"
    done = modsoccer([*_args(out), "--json"])
    assert done.returncode == 0, done.stderr[-2000:]
    return out, json.loads(done.stdout)


def _untimed(record: dict) -> dict:
    """``record`` without its wall-clock times, which differ between equal runs."""
    timed = ("seconds", "seconds_std", "convergence_s", "convergence_s_std")
    return {k: v for k, v in record.items() if not k.endswith(timed)}


def _evaluation(path: Path, root: Path) -> dict:
    """An evaluation.json with its module runs' paths made relative to the sweep's folder."""
    record = json.loads(path.read_text())
    where = {m: (path.parent / p).resolve() for m, p in record.pop("modules").items()}
    record["modules"] = {m: str(p.relative_to(root.resolve())) for m, p in where.items()}
    return _untimed(record)


def _same_runs(a: Path, b: Path) -> None:
    """Two sweeps' runs hold the same outputs (wall-clock times aside)."""
    for part in ("modules", "runs"):
        assert_same_outputs(a / part, b / part, skip=("*.png", "evaluation.json"))
    for path in a.glob("runs/*/*/seed*/evaluation.json"):
        assert _evaluation(path, a) == _evaluation(b / path.relative_to(a), b), path
    for name in ("results.csv", "summary.csv"):
        rows_a, rows_b = ([_untimed(r) for r in csv.DictReader(open(p / name))] for p in (a, b))
        assert rows_a == rows_b, name


def test_a_sweep_runs_and_a_rerun_redoes_nothing(local_sweep):
    out, summary = local_sweep
    assert summary["failed"] == [] and summary["runs"] == 2 and summary["skipped"] == 0
    assert summary["provenance"]["mujoco"] and "commit" in summary["provenance"]
    assert [s["method"] for s in summary["settings"]] == ["summation", "modular"]
    assert all(s["mean"]["success_pct"] is not None for s in summary["settings"])
    for run in ("runs/modular", "modules/avoid"):
        (setting,) = [p for p in (out / run).iterdir()][:1]
        assert json.loads((setting / "settings.json").read_text())["settings"]
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    stamps = {p: t for p, t in stamps.items() if "seed0" in p.parts or p.name == "settings.json"}
    again = modsoccer([*_args(out), "--json"])
    assert again.returncode == 0, again.stderr[-2000:]
    assert json.loads(again.stdout)["skipped"] == 2
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps


def test_ctrl_c_stops_cleanly_and_a_rerun_ends_as_an_uninterrupted_sweep(local_sweep, tmp_path):
    out = tmp_path / "stopped"
    process = subprocess.Popen(
        [sys.executable, "-m", "modsoccer.cli", *_args(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        # Ctrl-C's default action in the sweep, whatever this process inherited: a Python
        # started with SIGINT ignored (as a test worker may be) never raises KeyboardInterrupt.
        preexec_fn=_default_sigint,
    )
    # Generous: on a busy shared machine the modules alone can take minutes.
    deadline = time.monotonic() + 600
    sent = False
    # Ctrl-C (to the whole group, as a terminal sends it) while the learners learn.
    while process.poll() is None and time.monotonic() < deadline:
        if list(out.glob("runs/modular/*/seed0/checkpoint.npz")):
            os.killpg(process.pid, signal.SIGINT)
            sent = True
            break
        time.sleep(0.05)
    _, err = process.communicate(timeout=120)
    assert sent, "the sweep ended, or 600 s passed, before the modular learner's checkpoint"
    assert process.returncode == 130, err[-2000:]
    assert "interrupted" in err and "Traceback" not in err
    assert not list(out.rglob("*.partial"))
    assert not list(out.glob("runs/modular/*/seed0/evaluation.json"))
    resumed = modsoccer(_args(out))
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    _same_runs(local_sweep[0], out)


def test_the_ray_backend_gives_the_same_runs_as_local_processes(local_sweep, tmp_path):
    pytest.importorskip("ray", reason="the ray extra is not installed (pip install .[ray])")
    out = tmp_path / "ray"
    done = modsoccer([*_args(out, "--backend", "ray"), "--json"])
    assert done.returncode == 0, done.stderr[-2000:]
    assert json.loads(done.stdout)["backend"] == "ray"
    _same_runs(local_sweep[0], out)


def test_on_ray_a_failed_or_dead_run_is_reported_and_the_others_go_on(tmp_path):
    pytest.importorskip("ray", reason="the ray extra is not installed (pip install .[ray])")
    from modsoccer.experiments.runner import Job, run_jobs

    log = str(tmp_path / "log")
    jobs = [
        Job("b", "jobfns:after", {"names": ["a"], "log": log}, after=("a",)),
        Job("a", "jobfns:square", {"x": 3, "log": log}),
        Job("bad", "jobfns:fail", {"message": "no ball in sight"}),
        Job("downstream", "jobfns:square", {"x": 5}, after=("bad",)),
        Job("dead", "jobfns:die"),
        Job("nice", "jobfns:niceness"),
    ]
    out = run_jobs(jobs, workers=2, progress=False, backend="ray")
    # A local instance's workers run at this process's priority, not Ray's nice 15.
    assert out["nice"].summary == {"niceness": os.nice(0)}
    assert out["a"].summary == {"x": 3, "square": 9} and out["b"].summary["saw"] == ["3"]
    assert not out["bad"].ok and "ValueError: no ball in sight" in out["bad"].error
    assert "\n" not in out["bad"].error
    assert out["downstream"].error == "not run: bad failed"
    assert not out["dead"].ok and "WorkerCrashedError" in out["dead"].error
    import ray

    assert not ray.is_initialized()  # the instance started for the jobs is shut down


def test_an_unreachable_ray_cluster_is_refused_in_one_line(tmp_path):
    pytest.importorskip("ray", reason="the ray extra is not installed (pip install .[ray])")
    from modsoccer.experiments.runner import Job, run_jobs

    with pytest.raises(UsageError, match="cannot reach the Ray cluster at 127.0.0.1:1"):
        run_jobs([Job("a", "jobfns:square", {"x": 1})], backend="ray", address="127.0.0.1:1")


def test_a_preset_that_runs_baselines_is_refused_as_a_sweep_in_one_line(tmp_path):
    """A preset's baseline settings sweep as they are (only ``reproduce --baselines`` reads
    them); one that asks to run baselines is refused, not silently swept without them.
    """
    assert sweep_config.load_config("quick").methods  # quick describes its baselines
    preset = tmp_path / "b.toml"
    preset.write_text('seeds = 1\nbaselines = "dqn_state"\n[baseline]\nbudget = 100\n')
    with pytest.raises(UsageError, match="does not run the deep RL baselines"):
        sweep_config.load_config(str(preset))
    preset.write_text('seeds = 1\nbaseline_methods = "dqn_state"\n[baseline]\nbudget = 100\n')
    assert sweep_config.load_config(str(preset)).seeds == (0,)
