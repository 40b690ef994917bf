"""The report's deep RL baselines (issue 23): their Table 1 rows under a heading of their own,
what each spent (primitives, wall time), its probability of improving on only shooting, how
it stands against modular learning in words, and the sample-efficiency figure of every
learner (``efficiency.png``: success of shooting against primitives spent in all).

Primitives in all: a baseline's curve starts at 0, a coordinator's after its modules'
training (both modules' runs, every primitive they spent), so that each point is what the
whole pipeline had spent by then.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from modsoccer.coordination.methods import BASELINES, LEARNERS
from modsoccer.experiments.budget import pipeline_primitives
from modsoccer.experiments.orderings import LABELS, METRICS, ci, fmt
from modsoccer.experiments.statistics import mean_std, separated
from modsoccer.io.atomic import atomic_path
from modsoccer.learning.runfolder import read_curve_csv

BASE = "modular"  # the paper's method a baseline is set against
EFFICIENCY_PNG = "efficiency.png"


def offset(evaluation: dict, folder: Path) -> int:
    """Primitives a coordinator had spent before its own curve began: its modules' training
    (the runs its ``evaluation.json`` names, relative to its folder).
    """
    runs = {m: folder / p for m, p in evaluation["modules"].items()}
    return pipeline_primitives(runs, 0)["total"]


def curves(out: Path, seeds: int, evals: Mapping[str, Sequence[dict | None]]) -> dict:
    """Each learner's curves as ``[(primitives in all, success %), ...]``, one a run."""
    found: dict[str, list[list[tuple[float, float]]]] = {}
    for method in (*LEARNERS, *BASELINES):
        for seed in range(seeds):
            folder = out / f"seed{seed}" / method
            runs = evals.get(method) or []
            evaluation = runs[seed] if seed < len(runs) else None
            if evaluation is None or not (folder / "curve.csv").is_file():
                continue
            start = 0 if method in BASELINES else offset(evaluation, folder)
            rows = read_curve_csv(folder / "curve.csv")
            points = [(start + r["env_steps"], r["success_pct"]) for r in rows]
            found.setdefault(method, []).append(points)
    return found


def efficiency_figure(found: dict, path: Path) -> bool:
    """Success of shooting against primitives spent in all, every learner and run (log x);
    ``False`` if no learner has a curve.
    """
    if not found:
        return False
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 5), layout="constrained")
    ax = fig.subplots()
    colours = {}
    for method, runs in found.items():
        for i, points in enumerate(runs):
            x, y = zip(*points, strict=True)
            style = "--" if method in BASELINES else "-"
            line = ax.plot(
                x,
                y,
                style,
                marker=".",
                alpha=0.7,
                color=colours.get(method),
                label=method if i == 0 else None,
            )[0]
            colours[method] = line.get_color()
    ax.set_xscale("log")
    ax.set_xlabel("primitives spent in all (a coordinator's: its modules' training first)")
    ax.set_ylabel("success of shooting (%), curve episodes")
    ax.set_title("Sample efficiency: every learner against the primitives it spent")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    return True


def matched_at(runs: list[list[tuple[float, float]]], level: float) -> float | None:
    """The mean over runs of the primitives at which a curve first reached ``level`` success
    (``None`` unless every run did).
    """
    firsts = []
    for points in runs:
        hit = [x for x, y in points if y is not None and y >= level]
        if not hit:
            return None
        firsts.append(hit[0])
    return sum(firsts) / len(firsts) if firsts else None


def markdown(
    table1: list[dict],
    evals: Mapping[str, Sequence[dict | None]],
    found: dict,
    aggregate_rows: list[dict],
    rows_markdown,
) -> list[str]:
    """The report's lines for the baselines (none without one): their Table 1 rows (drawn by
    ``rows_markdown``, the paper's methods' own), then a paragraph each.
    """
    rows = [r for r in table1 if r["method"] in BASELINES]
    if not rows:
        return []
    lines = [
        "",
        "### Deep RL baselines (issue 23)",
        "",
        "Stable-Baselines3's DQN and PPO (`modsoccer.baselines`), one macro-action a step, "
        "on the same world, reward (goal +1, collision -0.3) and held-out episodes, through the "
        "package's own evaluation, with the same columns and intervals: `state` is the "
        "factored discrete state as one-hot parts, `features` the percept before binning, "
        "`pixels` the camera image (each with the actions that left the state unchanged, as "
        "the package's greedy policies know them). Their budget and time below; "
        "`docs/decisions.md` says what they are given.",
        "",
        *rows_markdown(rows),
        "",
    ]
    by = {r["method"]: r for r in table1}
    improve = {r["method"]: r for r in aggregate_rows if r["figure"] == "p_improve_success_pct"}
    base = by.get(BASE)
    # Modular learning's primitives in all: where its curves end (modules' and its own).
    base_spent = mean_std([points[-1][0] for points in found.get(BASE, [])])[0]
    for row in rows:
        method = row["method"]
        runs = [e for e in evals.get(method, []) if e]
        spent = mean_std([e.get("learned_steps") for e in runs])[0]
        parity = mean_std([e["budget"]["parity_primitives"] for e in runs if "budget" in e])[0]
        wall = mean_std([e.get("learning_wall_seconds") for e in runs])[0]
        parts = [
            f"{fmt(spent, 0)} primitives a run"
            + ("" if not parity else f" ({100 * spent / parity:.3g} % of parity, {parity:,.0f})"),
            f"{fmt(wall, 0)} s of training a run",
        ]
        p = improve.get(method)
        if p is not None:
            parts.append(
                f"P(success above only shooting's) {p['value']:.2f} "
                f"[{p['ci_low']:.2f}, {p['ci_high']:.2f}]"
            )
        text = f"- **{method}**: " + "; ".join(parts) + "."
        if base is not None:
            text += " " + _against(row, base, found.get(method), base_spent)
        lines.append(text)
    return lines


def _against(row: dict, base: dict, runs, base_spent) -> str:
    """A baseline against modular learning in words, ordered only where intervals separate."""
    words = []
    for column, _ in METRICS:
        side = separated(ci(row, column), ci(base, column))
        better = side > 0 if column != "steps_to_shoot" else side < 0
        name = LABELS[column].split(" (")[0]
        if side == 0:
            words.append(f"{name} not separated from modular learning's")
        else:
            words.append(f"{name} {'better' if better else 'worse'} than modular learning's")
    text = "Against modular learning: " + "; ".join(words) + "."
    if separated(ci(row, "success_pct"), ci(base, "success_pct")) > 0:
        text += " It beats modular learning on success."
    if runs and base.get("success_pct") is not None:
        at = matched_at(runs, base["success_pct"])
        if at is None:
            text += (
                f" Its curve never reached modular learning's success "
                f"({fmt(base['success_pct'])} %) within its budget."
            )
        elif base_spent and at >= 10 * base_spent:
            text += " It needs ten times modular learning's primitives or more to match it."
    return text
