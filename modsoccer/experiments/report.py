"""The reproduction's outputs: Table 1 and Table 2 as CSV beside the paper's values, a markdown
report, and its figures.

What the columns count (:mod:`modsoccer.behaviours.evaluation`): success of shooting is the share of
held-out episodes ending in a goal; steps are primitives (0.1 s); steps to collision is all
primitives over all collisions of a method's episodes, as the paper's Table 1 reports it
(larger than the steps to shooting because it spans episodes); steps to shooting is the mean
length of the successful episodes.

Each figure is the mean over runs of each run's figure, with its 95 % interval by a stratified
bootstrap over runs and episodes (:mod:`.statistics`); two methods are ordered only where their
intervals separate. Table 2's convergence is the first curve point from which success stays
inside the last point's interval (:func:`~.statistics.final_level`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from modsoccer.coordination.methods import (
    ALL_FIXED,
    ALL_LEARNERS,
    ALL_METHODS,
    BASELINES,
    FIXED,
    LATER,
    LEARNERS,
    METHODS,
)
from modsoccer.experiments import aggregates, baseline_report, figures
from modsoccer.experiments.job import Outcome
from modsoccer.experiments.orderings import (
    METRICS,
    bracket,
    ci,
    fmt,
    later_paragraphs,
    orderings,
)
from modsoccer.experiments.statistics import (
    NOT_LEARNED,
    STATISTICS,
    Episodes,
    final_level,
    mean_std,
    stratified_bootstrap,
)
from modsoccer.experiments.timings import TIMINGS, Timings
from modsoccer.io.atomic import atomic_path, write_csv, write_json
from modsoccer.io.provenance import describe, provenance
from modsoccer.learning.runfolder import read_curve_csv, read_run_json
from modsoccer.world.actions import ACTIONS

# The paper's Table 1 (average over 10 runs) and Table 2.
PAPER_TABLE1 = {
    "only_shooting": (50.3, 62.5, 131.2),
    "summation": (36.1, 172.3, 231.2),
    "avoidance_switching": (39.5, 6207.4, 414.4),
    "shooting_switching": (49.6, 95.2, 273.5),
    "relearning": (60.8, 5048.5, 128.3),
    "modular": (57.3, 3624.8, 138.6),
}
PAPER_TABLE2 = {
    "relearning": {"convergence": 718.5, "states_learned": 11132},
    "modular": {"convergence": 128.9, "states_learned": 395},
}
# Table 1's columns of ours alone, beside the paper's: where collisions and failures come from.
EXPLAINING = ("collisions_unseen_pct", "contact_pct", "ball_out_pct", "time_limit_pct")


def method_results(
    outcomes: dict[str, Outcome], seeds: int, methods: tuple[str, ...] = METHODS
) -> dict[str, list[dict | None]]:
    """Each of ``methods``' evaluation per seed (``None`` where its job failed)."""
    names = {name.split("/", 1)[1] for name in outcomes if name.count("/") == 1}
    hidden = tuple(m for m in (f"{m}_hidden" for m in LEARNERS) if m in names)
    fixed_methods = tuple(m for m in ALL_FIXED if m in methods)
    learners = tuple(m for m in (*ALL_LEARNERS, *BASELINES) if m in methods)
    results: dict[str, list[dict | None]] = {m: [] for m in (*fixed_methods, *learners, *hidden)}
    for seed in range(seeds):
        for method in fixed_methods:  # the paper's in seedS/fixed, the later in later_fixed
            fixed = outcomes.get(f"seed{seed}/{'fixed' if method in FIXED else 'later_fixed'}")
            ok = fixed is not None and fixed.ok
            results[method].append(fixed.summary[method] if ok else None)
        for method in (*learners, *hidden):
            o = outcomes.get(f"seed{seed}/{method}")
            results[method].append(o.summary if o is not None and o.ok else None)
    return results


WALL_COLUMNS = ("convergence_s", "convergence_s_std")


def _without(row: dict, columns: tuple[str, ...]) -> dict:
    return {k: v for k, v in row.items() if k not in columns}


def convergence(curve: list[dict], tol_pct: float) -> dict | None:
    """The first curve point after which the greedy policy never changes by more than
    ``tol_pct`` (``policy_change_pct``, visit-weighted), or ``None`` if it never settles: the
    rule of a sweep's ``convergence_steps``. Table 2 dates convergence by success instead
    (:func:`learner_convergence`).
    """
    changes = [row["policy_change_pct"] for row in curve]
    for i, row in enumerate(curve):
        if all(c is None or c <= tol_pct for c in changes[i + 1 :]):
            last = changes[-1]
            still_changing = i == len(curve) - 1 and last is not None and last > tol_pct
            return None if still_changing else row
    return None


def learner_convergence(folder: Path) -> tuple[str, dict | None]:
    """A learner's run folder's convergence by :func:`~.statistics.final_level`: its status,
    and the curve point it converged at (``None`` unless converged).
    """
    curve = read_curve_csv(folder / "curve.csv")
    episodes = read_run_json(folder)["settings"]["eval_episodes"]
    status, index = final_level([row["success_pct"] for row in curve], episodes)
    return status, None if index is None else curve[index]


def _interval(differences: list[float]) -> tuple[float, float, float] | None:
    """Mean and 95 % t-interval of paired differences (``None`` with fewer than 2)."""
    if len(differences) < 2:
        return None
    from scipy import stats

    d = np.asarray(differences, float)
    half = stats.t.ppf(0.975, len(d) - 1) * d.std(ddof=1) / math.sqrt(len(d))
    return float(d.mean()), float(d.mean() - half), float(d.mean() + half)


def write(settings, out: Path, outcomes: dict[str, Outcome], seconds: float, workers: int) -> dict:
    """Write ``table1.csv``, ``table2.csv``, ``report.md`` and the figures; return a summary."""
    failed = sorted(name for name, o in outcomes.items() if not o.ok)
    seeds = range(settings.seeds)
    methods = (*getattr(settings, "methods", METHODS), *getattr(settings, "baselines", ()))
    evals = method_results(outcomes, settings.seeds, methods)  # per method, per seed

    table1 = []
    for method in (m for m in (*ALL_METHODS, *BASELINES) if m in methods):
        row = {"method": method, "runs": sum(e is not None for e in evals[method])}
        episodes = [Episodes.of(e) for e in evals[method] if e]
        papers = PAPER_TABLE1.get(method, (None,) * len(METRICS))
        for (column, key), paper in zip(METRICS, papers, strict=True):
            mean, std = mean_std([e[key] if e else None for e in evals[method]])
            interval = stratified_bootstrap(episodes, STATISTICS[column])
            low, high = (None, None) if interval is None else (round(v, 4) for v in interval)
            row |= {column: mean, f"{column}_std": std}
            row |= {f"{column}_ci_low": low, f"{column}_ci_high": high, f"paper_{column}": paper}
        for key in EXPLAINING:  # ours alone: what explains the paper's columns
            row[key] = mean_std([e.get(key) if e else None for e in evals[method]])[0]
        table1.append(row)

    table2 = []
    for method in (m for m in ALL_LEARNERS if m in methods):
        conv_steps, conv_s, learned, total, budget, last_change = [], [], [], [], [], []
        not_learned, ends = 0, []  # ends: each run's curve success, first and last point
        for seed in seeds:
            e = evals[method][seed]
            folder = out / f"seed{seed}" / method
            if e is None or not (folder / "curve.csv").is_file():
                continue
            curve = read_curve_csv(folder / "curve.csv")
            status, point = learner_convergence(folder)
            not_learned += status == NOT_LEARNED
            budget.append(curve[-1]["env_steps"])
            ends.append((curve[0]["success_pct"], curve[-1]["success_pct"]))
            last_change.append(curve[-1]["policy_change_pct"])
            conv_steps.append(point["env_steps"] if point else None)
            conv_s.append(point["wall_seconds"] if point else None)
            learned.append(e["states_learned"])
            total.append(e["states_total"])
        row = {
            "method": method,
            "runs": len(learned),
            "converged_runs": sum(c is not None for c in conv_steps),
            "not_learned_runs": not_learned,
            "learned_steps": mean_std(budget)[0],
            "last_policy_change_pct": mean_std(last_change)[0],
            "curve_first_pct": mean_std([first for first, _ in ends])[0],
            "curve_last_pct": mean_std([last for _, last in ends])[0],
        }
        for column, values in (
            ("convergence_steps", conv_steps),
            ("convergence_s", conv_s),
            ("states_learned", learned),
            ("states_total", total),
        ):
            mean, std = mean_std(values)
            row |= {column: mean, f"{column}_std": std}
        paper = PAPER_TABLE2.get(method, {})
        row["paper_convergence"] = paper.get("convergence")
        row["paper_states_learned"] = paper.get("states_learned")
        row["paper_states_total"] = 11132 if paper else None
        t1 = next(r for r in table1 if r["method"] == method)
        for column, _ in METRICS:
            row[column] = t1[column]
            row[f"paper_{column}"] = t1[f"paper_{column}"]
        table2.append(row)

    differences = {}
    for column, key in METRICS if {"modular", "relearning"} <= set(methods) else ():
        pairs = [
            (m[key], r[key])
            for m, r in zip(evals["modular"], evals["relearning"], strict=True)
            if m and r and m[key] is not None and r[key] is not None
        ]
        differences[column] = _interval([m - r for m, r in pairs])

    write_csv(out / "table1.csv", table1)
    # Wall seconds differ between equal runs: the report and summary.json show them, and the
    # CSV tables hold only what the same seeds reproduce byte for byte.
    if table2:  # none without a learner (--methods of fixed rules only)
        write_csv(out / "table2.csv", [_without(row, WALL_COLUMNS) for row in table2])
    hidden = _hidden_comparison(evals, out, settings.seeds)
    if hidden["table3"]:
        write_csv(out / "table3.csv", hidden["table3"])
    figures = _figures(settings, out)
    made, aggregate_rows = aggregates.write(evals, out)
    figures += made
    found = baseline_report.curves(out, settings.seeds, evals)
    if any(m in BASELINES for m in found) and baseline_report.efficiency_figure(
        found, out / baseline_report.EFFICIENCY_PNG
    ):
        figures.append(baseline_report.EFFICIENCY_PNG)
    deep = baseline_report.markdown(table1, evals, found, aggregate_rows, _table1_rows)
    timings = Timings(out)  # every job's, across the resumed invocations
    cpu = timings.totals()["cpu_seconds"]
    text = _markdown(
        settings, table1, table2, differences, seconds, workers, failed, figures, deep, timings
    )
    if hidden["comparison"]:
        text += _hidden_markdown(hidden)

    with atomic_path(out / "report.md") as tmp:
        tmp.write_text(text)
    summary = {
        "report": str(out / "report.md"),
        "table1": table1,
        "table2": table2,
        "modular_minus_relearning": differences,
        "hidden_states": hidden["comparison"],
        "seconds": round(seconds, 1),
        "cpu_seconds": cpu,
        "workers": workers,
        "failed": failed,
        "errors": {name: outcomes[name].error for name in failed},
        "provenance": provenance(),
    }
    write_json(out / "summary.json", summary)
    return summary


def _hidden_comparison(evals: dict, out: Path, seeds: int) -> dict:
    """The learners with hidden states against the plain ones (mean over runs), and every
    state they split (Table 3's analogue), from the runs' ``run.json``.
    """
    comparison, table3, detection = [], [], []
    for method in ("relearning", "modular"):
        twin = f"{method}_hidden"
        if twin not in evals:
            continue
        for name in (method, twin):
            row = {"method": name}
            for column, key in METRICS:
                mean, std = mean_std([e[key] if e else None for e in evals[name]])
                row |= {column: mean, f"{column}_std": std}
            comparison.append(row)
        for seed in range(seeds):
            run_json = out / f"seed{seed}" / twin / "run.json"
            if not run_json.is_file():
                continue
            record = json.loads(run_json.read_text())
            detection.append(
                {
                    "seed": seed,
                    "method": twin,
                    "cpu_s": record.get("detection_cpu_seconds"),
                    "rows": record.get("rows"),
                }
            )
            for e in record.get("hidden_states", []):
                table3.append(
                    {
                        "seed": seed,
                        "method": twin,
                        "found_at_primitives": e["steps"],
                        "state": e["state"],
                        "p": e["order"][0],
                        "q": e["order"][1],
                        "action": ACTIONS[e["action"]],
                        "sub_states": len(e["new_rows"]),
                    }
                )
    return {"comparison": comparison, "table3": table3, "detection": detection}


def _hidden_markdown(hidden: dict) -> str:
    lines = [
        "",
        "## Hidden states (Table 3, Fig. 8)",
        "",
        "Re-learning and modular learning again, detecting hidden states from their Q-value "
        "series (ARMA orders, `modsoccer.hidden`) and splitting each into (s_prev, a_prev, s) "
        "tuples while learning, against the same learners without.",
        "",
        "| method | success of shooting (%) | steps to collision | steps to shooting |",
        "| --- | --- | --- | --- |",
    ]
    for r in hidden["comparison"]:
        cells = [
            fmt(r[c]) + ("" if r[f"{c}_std"] is None else f" ± {fmt(r[f'{c}_std'])}")
            for c, _ in METRICS
        ]
        lines.append(f"| {r['method']} | " + " | ".join(cells) + " |")
    by = {r["method"]: r for r in hidden["comparison"]}
    for method in ("relearning", "modular"):
        plain, split = by.get(method), by.get(f"{method}_hidden")
        if plain and split and None not in (plain["success_pct"], split["success_pct"]):
            ratio = (split["steps_to_collision"] or 0) / (plain["steps_to_collision"] or 1)
            gain = split["success_pct"] - plain["success_pct"]
            lines.append(
                f"\n{method}: {gain:+.1f} points of success and {ratio:.2f}x the steps to "
                "collision with hidden states."
            )
    rows = hidden["table3"]
    lines += [
        "",
        f"States found hidden: {len(rows)} (all in `table3.csv`); the first of each run:",
        "",
        "| run | method | found at (primitives) | state | (p, q) | sub-states |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    seen = set()
    for r in rows:
        if (r["seed"], r["method"]) in seen:
            continue
        seen.add((r["seed"], r["method"]))
        lines.append(
            f"| {r['seed']} | {r['method']} | {r['found_at_primitives']:,} | {r['state']} | "
            f"({r['p']}, {r['q']}) | {r['sub_states']} |"
        )
    lines += ["", "Fig. 8 (if a run split a state): `fig8.png`.", ""]
    for d in hidden["detection"]:
        lines.append(
            f"- run {d['seed']}, {d['method']}: detection took {d['cpu_s']} CPU seconds over the "
            f"run (fast estimator); the table ended with {d['rows']} rows."
        )
    return "\n".join(lines) + "\n"


def _figures(settings, out: Path) -> list[str]:
    """The figures the report shows (each skipped, with its reason, if it cannot be made)."""
    made = []
    makers = (
        ("curves.png", figures.curves),
        ("fig7.png", figures.fig7),
        ("actions.png", figures.actions),
        ("fig8.png", figures.fig8),
    )
    for name, make in makers:
        try:
            if make(settings, out, out / name):
                made.append(name)
        except Exception as error:  # noqa: BLE001 - a figure never sinks the tables
            made.append(f"{name} not made: {type(error).__name__}: {error}")
    return made


def _markdown(
    settings, table1, table2, differences, seconds, workers, failed, figures, deep=(), timings=None
) -> str:
    totals = timings.totals() if timings else {"cpu_seconds": 0.0, "unknown_jobs": 0}
    lines = [
        f"# Reproduction of Uchibe, Asada and Hosoda (1996), preset `{settings.name}`",
        "",
        f"{settings.seeds} runs (seeds 0 to {settings.seeds - 1}); each method evaluated "
        f"greedily on {settings.eval_episodes} held-out episodes of `shoot_avoid` (seed "
        f"{settings.eval_seed} + run seed, which no learner saw), the keeper chasing. "
        f"Modules: {settings.modules} (one seed's modules are shared by its coordinators). "
        f"Wall time {seconds / 60:.1f} min on {workers} worker(s)"
        + (
            f"; the jobs' CPU time {totals['cpu_seconds'] / 60:.1f} min in all (`{TIMINGS}`, "
            "over every invocation that ran them"
            + (
                f"; {totals['unknown_jobs']} job(s) finished in an invocation killed before it "
                "recorded their seconds, so this is a lower bound)."
                if totals["unknown_jobs"]
                else ")."
            )
            if totals["cpu_seconds"]
            else "."
        ),
        "",
        f"Made by {describe(provenance())}.",
        "",
        "Steps are primitives of 0.1 s. Steps to collision: all primitives over all "
        "collisions of a method's episodes (the paper's definition). Mean ± standard "
        "deviation over runs, then in brackets the 95 % interval of the mean (a stratified "
        "bootstrap: the runs resampled, then the episodes within each, which errs wide; "
        "`<column>_ci_low` and `_ci_high` in `table1.csv`); the paper's value beside ours.",
        "",
        "## Table 1",
        "",
    ]
    paper_rows = [r for r in table1 if r["method"] in METHODS]
    later_rows = [r for r in table1 if r["method"] in LATER]
    lines += _table1_rows(paper_rows)
    if later_rows:
        lines += [
            "",
            "### Later methods (issue 22)",
            "",
            "The methods later work built for the same problem, on the same modules, world and "
            "held-out episodes, with the same columns and intervals (the paper has no figures "
            "for them): Top-Q (Humphrys' W = Q), minimising the worst unhappiness and "
            "negotiated W-learning (Humphrys 1997), W-learning (Humphrys 1995), "
            "Q-decomposition (Russell and Zimdars 2003) and decomposed re-learning (Laroche et "
            "al. 2017; Juozapaitis et al. 2019); `docs/decisions.md` says what each does here.",
            "",
        ]
        lines += _table1_rows(later_rows)
        lines += ["", *later_paragraphs(table1)]
    lines += list(deep)
    lines += [
        "",
        "Collisions unseen: the share of collisions whose keeper was outside the car camera's "
        "67-degree view when they began (from the privileged poses): a collision the car could "
        "not see coming, which no policy of these states can avoid but by chance or memory. "
        "In contact: the share of all primitives with car and keeper touching (a pinned car "
        "collides again every second). Ball out and time limit: how the episodes without a "
        "goal ended.",
    ]
    lines += [
        "",
        "## Table 2: the learners",
        "",
        "Convergence: the first curve point from which the success of shooting of every "
        "later curve point lies inside the last point's 95 % interval (Wilson's, over its curve "
        "episodes), the same rule for every learner (marked on `curves.png`). A curve whose "
        "every point lies inside it never changed measurably: *not learned*, not converged at "
        "its first point; one whose last point alone lies inside was still moving: not "
        "converged. States learned: the composite states a method learns in (re-learning and "
        "the later learners: all of them; modular learning: its re-learning area). The "
        "paper's composite space has 11,132 states; so has ours with the default shooting "
        "space (ball 11 x goal 23 x lines 4 = 1,012 shooting states, x 11 avoiding).",
        "",
    ]
    by = {r["method"]: r for r in table2}
    with_paper = [r["method"] in PAPER_TABLE2 for r in table2]
    header = "".join(
        f" {r['method']} |" + (" paper |" if paper else "")
        for r, paper in zip(table2, with_paper, strict=True)
    )
    lines += [f"| |{header}", "| --- |" + " --- |" * (len(table2) + sum(with_paper))]

    def converged(r, column):
        if r.get("converged_runs"):
            text = fmt(r.get(column), 0)
            return (
                text
                if r["converged_runs"] == r["runs"]
                else f"{text} ({r['converged_runs']} of {r['runs']} runs)"
            )
        if column == "convergence_steps" and r.get("runs"):
            if r.get("not_learned_runs") == r["runs"]:
                return "not learned"
            return f"not within {r['learned_steps']:,.0f}"
        return "–"

    for label, column, paper_key in (
        ("convergence (primitives)", "convergence_steps", "paper_convergence"),
        ("convergence (wall s)", "convergence_s", None),
        ("runs converged / not learned / still moving", "runs", None),
        ("curve success, first -> last point (%)", "curve", None),
        ("states learned", "states_learned", "paper_states_learned"),
        ("success of shooting (%)", "success_pct", "paper_success_pct"),
        ("steps to collision", "steps_to_collision", "paper_steps_to_collision"),
        ("steps to shoot", "steps_to_shoot", "paper_steps_to_shoot"),
    ):
        cells = []
        for r, paper in zip(table2, with_paper, strict=True):
            if column == "runs":
                ours = " / ".join(str(n) for n in _run_counts(r))
            elif column == "curve":
                ours = f"{fmt(r.get('curve_first_pct'))} -> {fmt(r.get('curve_last_pct'))}"
            elif column.startswith("convergence"):
                ours = converged(r, column)
            else:
                ours = fmt(r.get(column), 0)
            cells += [ours]
            if paper:
                cells += [fmt(r.get(paper_key), 1) if paper_key else ""]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Greedy policy change at the last curve point: "
        + ", ".join(f"{r['method']} {fmt(r.get('last_policy_change_pct'))} %" for r in table2)
        + ".",
    ]
    rl, md = by.get("relearning"), by.get("modular")
    if rl and md:
        lines += ["", _convergence_sentence(rl, md)]
        if rl.get("states_total"):
            share = 100 * (md.get("states_learned") or 0) / rl["states_total"]
            lines += [f"Modular learning learns in {share:.1f} % of the states (the paper: 3.5 %)."]
    if differences:
        lines += ["", "## Modular minus re-learning, paired by run (mean and 95 % t-interval)", ""]
    for column, interval in differences.items():
        if interval is None:
            lines.append(f"- {column}: fewer than 2 runs")
        else:
            lines.append(f"- {column}: {interval[0]:+.1f} [{interval[1]:+.1f}, {interval[2]:+.1f}]")
    lines += ["", "## Orderings", ""]
    lines += orderings(table1)
    timing_lines = timings.markdown() if timings else []
    if timing_lines:
        lines += ["", *timing_lines]
    lines += ["", "## Figures", ""]
    for figure in figures:
        lines.append(f"![{figure}]({figure})" if figure.endswith(".png") else f"- {figure}")
    if failed:
        lines += ["", "## Failed runs", "", *[f"- {name}" for name in failed]]
    return "\n".join(lines) + "\n"


def _run_counts(r: dict) -> tuple[int, int, int]:
    """A learner's runs: converged, not learned, still moving at the end."""
    converged, not_learned = r.get("converged_runs", 0), r.get("not_learned_runs", 0)
    return converged, not_learned, r.get("runs", 0) - converged - not_learned


def _convergence_sentence(rl: dict, md: dict) -> str:
    """Re-learning's convergence against modular learning's, in words (the paper: 5.6x)."""

    def state(r: dict, name: str) -> str:
        converged, not_learned, moving = _run_counts(r)
        parts = []
        if converged:
            parts.append(
                f"reached its final level after {r['convergence_steps']:,.0f} primitives"
                + ("" if converged == r["runs"] else f" in {converged} of {r['runs']} runs")
            )
        if not_learned:
            parts.append(f"never left its final interval (not learned) in {not_learned}")
        if moving:
            parts.append(
                f"was still moving at {r.get('learned_steps') or 0:,.0f} primitives in {moving}"
            )
        return f"{name} " + "; ".join(parts) if parts else f"{name}: no curve"

    text = f"{state(rl, 'Re-learning')}. {state(md, 'Modular learning')}."
    r, m = rl.get("convergence_steps"), md.get("convergence_steps")
    if r is not None and m:
        text += f" Re-learning takes {r / m:.1f}x as long to converge (the paper: 5.6x)."
    return text


def _table1_rows(rows: list[dict]) -> list[str]:
    """Table 1's header and ``rows`` in markdown, the paper's value beside each of ours."""
    lines = [
        "| method | success of shooting (%) | paper | steps to collision | paper | "
        "steps to shooting | paper | collisions unseen (%) | in contact (%) | ball out (%) | "
        "time limit (%) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        cells = []
        for column, _ in METRICS:
            std = r[f"{column}_std"]
            ours = fmt(r[column]) + ("" if std is None else f" ± {fmt(std)}")
            cells += [ours + bracket(ci(r, column)), fmt(r[f"paper_{column}"])]
        cells += [fmt(r.get(key), 0) for key in EXPLAINING]
        lines.append(f"| {r['method']} | " + " | ".join(cells) + " |")
    return lines
