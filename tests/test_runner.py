"""The experiment runner: dependencies, failures reported without sinking the rest, a dead
worker survived, bad job lists refused in one line."""

from __future__ import annotations

import os

import pytest

from modsoccer.errors import UsageError
from modsoccer.experiments.runner import Job, run_jobs


def test_jobs_run_after_their_dependencies_and_failures_stay_contained(tmp_path):
    log = str(tmp_path / "log")
    jobs = [
        Job("b", "jobfns:after", {"names": ["a1", "a2"], "log": log}, after=("a1", "a2")),
        Job("a1", "jobfns:square", {"x": 2, "log": log}),
        Job("a2", "jobfns:square", {"x": 3, "log": log}),
        Job("bad", "jobfns:fail", {"message": "no ball in sight"}),
        Job("downstream", "jobfns:square", {"x": 5}, after=("bad",)),
        Job("dead", "jobfns:die"),
        Job("later", "jobfns:square", {"x": 7}, after=("dead",)),
        Job("alone", "jobfns:square", {"x": 4}),
    ]
    seen = []
    out = run_jobs(jobs, workers=2, progress=False, on_done=lambda o: seen.append(o.name))
    assert sorted(seen) == sorted(j.name for j in jobs)
    assert out["a1"].summary == {"x": 2, "square": 4}
    assert sorted(out["b"].summary["saw"]) == ["2", "3"]  # both dependencies ran before it
    assert not out["bad"].ok and "no ball in sight" in out["bad"].error
    assert "\n" not in out["bad"].error
    assert not out["downstream"].ok and out["downstream"].error == "not run: bad failed"
    assert not out["dead"].ok and "died (exit code -9)" in out["dead"].error
    assert not out["later"].ok
    assert out["alone"].ok and out["alone"].summary["square"] == 16


def test_a_job_whose_results_are_all_complete_runs_here_without_a_worker(tmp_path):
    """A finished job only reads its results back: no process is started for it. One result
    missing, or one cut short, and it runs in a worker as any other.
    """
    complete, cut = tmp_path / "a.json", tmp_path / "b.json"
    complete.write_text('{"x": 1}')
    cut.write_text('{"x": ')  # not JSON: the job did not finish writing it
    jobs = [
        Job("finished", "jobfns:pid", done=(str(complete),)),
        Job("one_missing", "jobfns:pid", done=(str(complete), str(tmp_path / "none.json"))),
        Job("one_cut", "jobfns:pid", done=(str(complete), str(cut))),
        Job("no_results", "jobfns:pid"),
        Job("after_it", "jobfns:pid", after=("finished",), done=(str(complete),)),
    ]
    out = run_jobs(jobs, workers=2, progress=False)
    here = {name for name, o in out.items() if o.summary["pid"] == os.getpid()}
    assert here == {"finished", "after_it"}


@pytest.mark.parametrize(
    "jobs, message",
    [
        ([Job("a", "jobfns:square"), Job("a", "jobfns:square")], "duplicate"),
        ([Job("a", "jobfns:square", after=("x",))], "unknown jobs"),
        (
            [Job("a", "jobfns:square", after=("b",)), Job("b", "jobfns:square", after=("a",))],
            "cycle",
        ),
    ],
)
def test_bad_job_lists_are_refused(jobs, message):
    with pytest.raises(UsageError, match=message):
        run_jobs(jobs, workers=1, progress=False)


def test_timings_keep_each_jobs_first_seconds_and_mark_those_a_kill_lost(tmp_path):
    """A job is recorded once, by the invocation that ran it; one that a killed invocation
    finished (its results written, the kill before its record) is read back later and listed
    with its seconds unknown, and the totals say how many are: never counted as 0 s or twice.
    """
    import json

    from modsoccer.experiments.job import Outcome
    from modsoccer.experiments.timings import Timings

    timings = Timings(tmp_path)
    timings(Outcome("a", True, {}, None, 10.0, 4.0))
    timings(Outcome("failed", False, error="boom"))
    timings(Outcome("lost", True, {}, None, 0.01, 0.01, read_back=True))
    again = Timings(tmp_path)  # the next invocation reads the file back
    again(Outcome("a", True, {}, None, 0.02, 0.02, read_back=True))  # known: unchanged
    again(Outcome("b", True, {}, None, 6.0, 2.5))
    record = json.loads((tmp_path / "timings.json").read_text())
    assert sorted(record["jobs"]) == ["a", "b", "lost"]
    assert record["jobs"]["a"]["cpu_seconds"] == 4.0
    assert record["jobs"]["lost"]["cpu_seconds"] is None
    assert (record["cpu_seconds"], record["wall_seconds"], record["unknown_jobs"]) == (6.5, 16.0, 1)


def test_timings_group_the_seconds_by_kind_of_job_across_seeds(tmp_path):
    from modsoccer.experiments.job import Outcome
    from modsoccer.experiments.timings import Timings

    timings = Timings(tmp_path)
    for name, cpu in (("seed0/modules/shoot", 30.0), ("seed1/modules/shoot", 10.0)):
        timings(Outcome(name, True, {}, None, 2 * cpu, cpu))
    timings(Outcome("seed0/fixed", True, {}, None, 20.0, 10.0))
    timings(Outcome("seed1/fixed", True, {}, None, 0.1, 0.1, read_back=True))  # seconds lost
    rows = {r["job"]: r for r in timings.by_kind()}
    assert rows["modules/shoot"] == {
        "job": "modules/shoot",
        "runs": 2,
        "cpu_seconds": 40.0,
        "cpu_seconds_a_run": 20.0,
        "share_pct": 80.0,
    }
    assert (rows["fixed"]["runs"], rows["fixed"]["cpu_seconds_a_run"]) == (2, 10.0)
    assert "| modules/shoot | 2 | 40.0 | 20.0 | 80.0 |" in timings.markdown()
    assert Timings(tmp_path / "empty").markdown() == []
