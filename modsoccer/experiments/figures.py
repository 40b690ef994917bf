"""The reproduction's figures: learning curves of the two coordinating learners, and Fig. 7's
maps of the areas of modular learning over the field.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

import modsoccer
from modsoccer.experiments.jobs import AREAS
from modsoccer.io.atomic import atomic_path
from modsoccer.learning.checkpoint import load_checkpoint
from modsoccer.learning.qtable import QTable
from modsoccer.learning.runfolder import read_curve_csv
from modsoccer.perception.projection import Projector
from modsoccer.states import shoot_avoid_space
from modsoccer.tasks.soccer import FIELD_HALF_LENGTH, FIELD_HALF_WIDTH
from modsoccer.world.actions import ACTIONS

# Fig. 7's four situations (the paper's (a)-(d)): ball and keeper positions, metres, field
# frame (the target goal's mouth is at x = +1.8).
PLACEMENTS = {
    "(a) ball near the keeper": {"ball": (1.0, 0.1), "keeper": (1.35, 0.0)},
    "(b) ball far from the keeper": {"ball": (0.0, -0.4), "keeper": (1.4, 0.3)},
    "(c) keeper off to a side": {"ball": (0.6, 0.0), "keeper": (1.5, 1.0)},
    "(d) keeper behind the car's half": {"ball": (0.8, 0.3), "keeper": (-1.4, -0.9)},
}
AREA_COLOURS = {0: (1.0, 1.0, 1.0), 1: (0.75, 0.75, 0.75), 2: (0.35, 0.35, 0.35)}


def _save(fig, path: Path) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=90)


def curves(settings, out: Path, path: Path) -> bool:
    """Success of shooting and policy change against primitives, for both learners and every
    run; ``False`` if no learner has a curve yet.
    """
    # A Figure of its own, not pyplot's: drawing here must not switch the caller's backend
    # (a notebook's inline figures).
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4))
    axes = fig.subplots(1, 2)
    drawn = False
    for method, colour in (("relearning", "tab:blue"), ("modular", "tab:orange")):
        for seed in range(settings.seeds):
            file = out / f"seed{seed}" / method / "curve.csv"
            if not file.is_file():
                continue
            rows = read_curve_csv(file)
            x = [r["env_steps"] / 1000 for r in rows]
            label = method if seed == 0 else None
            axes[0].plot(x, [r["success_pct"] for r in rows], color=colour, alpha=0.6, label=label)
            change = [
                np.nan if r["policy_change_pct"] is None else r["policy_change_pct"] for r in rows
            ]
            axes[1].plot(x, change, color=colour, alpha=0.6, label=label)
            drawn = True
    if not drawn:
        return False
    axes[0].set_ylabel("success of shooting (%), curve episodes")
    axes[1].set_ylabel("greedy policy changed since the last point (%)")
    axes[1].axhline(settings.convergence_tol_pct, color="grey", ls="--", lw=1)
    for ax in axes:
        ax.set_xlabel("primitives (thousands)")
        ax.legend()
    fig.suptitle("Learning curves of the coordinating learners, every run")
    fig.tight_layout()
    _save(fig, path)
    return True


def area_map(area: np.ndarray, ball, keeper, grid: float = 0.08) -> tuple[np.ndarray, tuple]:
    """The area of the composite state the car perceives at each point of the field, facing
    the ball, with ball and keeper placed as given (projected perception, keeper facing the
    car).

    Returns:
        ``(labels, extent)``: an ``(ny, nx)`` array of areas (-1 where the car cannot stand:
        on the ball or keeper) and the ``(x0, x1, y0, y1)`` the array covers.
    """
    env = modsoccer.load("shoot_avoid", seed=0, render_camera=False)
    env.reset()
    task, physics = env.task, env.physics
    projector = Projector(env, lines=False)
    space = shoot_avoid_space()
    xs = np.arange(-FIELD_HALF_LENGTH + grid / 2, FIELD_HALF_LENGTH, grid)
    ys = np.arange(-FIELD_HALF_WIDTH + grid / 2, FIELD_HALF_WIDTH, grid)
    labels = np.full((len(ys), len(xs)), -1)
    task._ball.set_pose(physics, position=[*ball, task._ball.radius], quaternion=[1, 0, 0, 0])
    for j, y in enumerate(ys):
        for i, x in enumerate(xs):
            if (
                math.hypot(x - ball[0], y - ball[1]) < 0.25
                or math.hypot(x - keeper[0], y - keeper[1]) < 0.35
            ):
                continue
            yaw = math.atan2(ball[1] - y, ball[0] - x)
            task.car.set_pose(
                physics,
                position=[x, y, 0.0],
                quaternion=[math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)],
            )
            kyaw = math.atan2(y - keeper[1], x - keeper[0])
            physics.data.qpos[task._keeper_qpos] = [keeper[0], keeper[1], kyaw]
            physics.forward()
            space.reset()
            labels[j, i] = area[space.encode(projector.percept(physics))]
    env.close()
    return labels, (xs[0] - grid / 2, xs[-1] + grid / 2, ys[0] - grid / 2, ys[-1] + grid / 2)


def fig7(settings, out: Path, path: Path, seed: int = 0) -> bool:
    """Fig. 7: the areas of run ``seed``'s modular learning over the field, for the four
    placements of :data:`PLACEMENTS`; ``False`` if that run has no areas yet.
    """
    # A Figure of its own, not pyplot's: drawing here must not switch the caller's backend
    # (a notebook's inline figures).
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    file = out / f"seed{seed}" / "modular" / AREAS
    if not file.is_file():
        return False
    with np.load(file) as data:
        area = data["area"]
    fig = Figure(figsize=(11, 8))
    axes = fig.subplots(2, 2)
    for ax, (title, place) in zip(axes.flat, PLACEMENTS.items(), strict=True):
        labels, extent = area_map(area, place["ball"], place["keeper"])
        image = np.ones((*labels.shape, 3))
        for value, colour in AREA_COLOURS.items():
            image[labels == value] = colour
        image[labels < 0] = (0.85, 0.95, 0.85)
        ax.imshow(image, origin="lower", extent=extent, interpolation="nearest")
        ax.plot(*place["ball"], "o", color="tab:red", ms=9)
        ax.plot(*place["keeper"], "s", color="gold", ms=12, mec="k")
        ax.plot([1.8, 1.8], [-0.3, 0.3], color="tab:blue", lw=5)  # the target goal's mouth
        ax.set_title(title)
        ax.set_aspect("equal")
    legend = [
        Patch(facecolor=AREA_COLOURS[0], edgecolor="k", label="no more learning: shooting"),
        Patch(facecolor=AREA_COLOURS[1], edgecolor="k", label="no more learning: avoiding"),
        Patch(facecolor=AREA_COLOURS[2], edgecolor="k", label="re-learning"),
    ]
    fig.legend(handles=legend, loc="lower center", ncol=3)
    fig.suptitle(f"Areas of modular learning (run {seed}) for each car position facing the ball")
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    _save(fig, path)
    return True


def fig8(settings, out: Path, path: Path) -> bool:
    """Fig. 8: the Q-value series of a state found hidden, before its split (the detection
    marked) and of the sub-states that replaced it after; ``False`` if no run split any.
    """
    import json

    # A Figure of its own, not pyplot's: drawing here must not switch the caller's backend
    # (a notebook's inline figures).
    from matplotlib.figure import Figure

    for seed in range(settings.seeds):
        for method in ("modular_hidden", "relearning_hidden"):
            folder = out / f"seed{seed}" / method
            if not (folder / "run.json").is_file():
                continue
            found = json.loads((folder / "run.json").read_text()).get("hidden_states", [])
            if not found:
                continue
            q = QTable.from_arrays(load_checkpoint(folder / "checkpoint.npz").arrays)
            e = max(found, key=lambda e: (sum(e["order"]), -e["steps"]))
            a = e["action"]
            fig = Figure(figsize=(9, 4.5))
            ax = fig.subplots()
            when, values = q.history(e["row"], a)
            ax.plot(when, values, color="k", lw=1.2, label=f"Q(s, {ACTIONS[a]}) before the split")
            for row in e["new_rows"]:
                when, values = q.history(row, a)
                if len(when):
                    ax.plot(when, values, lw=0.9, alpha=0.8)
            ax.axvline(e["updates"], color="tab:red", ls="--", label="found hidden")
            ax.set_xlabel("updates of the table")
            ax.set_ylabel("action value")
            ax.set_title(
                f"{method}, run {seed}: {e['state']}, ARMA{tuple(e['order'])}; "
                f"{len(e['new_rows'])} sub-states after",
                fontsize=9,
            )
            ax.legend(fontsize="small")
            fig.tight_layout()
            _save(fig, path)
            return True
    return False
