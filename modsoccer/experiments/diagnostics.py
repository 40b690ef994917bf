"""Diagnostics of perception and of the state spaces over seeded rollouts.

Five commands::

    python -m modsoccer.experiments.diagnostics agreement [--seeds 0 1 2] [--episodes 4]
        [--steps 100] [--no-bench] [--no-lines] [--json]
    python -m modsoccer.experiments.diagnostics coverage [--episodes 150] [--steps 250]
        [--seed 0] [--chase-share 0.3] [--hold 5] [--missing] [--shooting paper]
    python -m modsoccer.experiments.diagnostics lines [--seeds 0 .. 19] [--episodes 10]
        [--steps 600] [--policy mix|shooter] [--run DIR] [--radius 0.3]
    python -m modsoccer.experiments.diagnostics areas [--runs 0 1] [--rules kernels-max ...]
        [--episodes 20] [--grid 0.08] [--csv areas.csv]
    python -m modsoccer.experiments.diagnostics dominance --run DIR/seed0/q_decomposition

``agreement`` compares the projected path (:class:`~modsoccer.perception.projection.Projector`)
with the camera path frame by frame, and times the projected one
(:func:`modsoccer.experiments.bench.perception.projector_costs`); ``coverage`` says which
shooting states seeded rollouts visit (:mod:`modsoccer.states`); ``lines`` measures, from
the privileged poses of seeded rollouts, how well candidate binnings of the line image tell
that the car is near the field's edge, and on which side (:func:`line_report`); ``areas``
gives the share of modular learning's areas over the field for each of Fig. 7's placements and
over the states only shooting visits, for each area rule (:func:`area_shares`); ``dominance``
which module a learner's summed values follow at its start and end (:mod:`.dominance`).
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from importlib import resources

import numpy as np

import modsoccer
from modsoccer import states
from modsoccer.behaviours.spec import MODULES, make_space, run_states
from modsoccer.control.scripted import chase_policy, mixed_policy
from modsoccer.experiments.area_shares import AREA_RULE_SETTINGS, print_area_shares
from modsoccer.experiments.bench.perception import projector_costs
from modsoccer.experiments.dominance import print_dominance
from modsoccer.learning.greedy import GreedyPolicy
from modsoccer.learning.runfolder import load_run
from modsoccer.perception import vision
from modsoccer.perception.projection import CLASSES, LABELS, Projector
from modsoccer.tasks.camera import camera, render, segmentation_masks
from modsoccer.tasks.soccer import FIELD_HALF_LENGTH, FIELD_HALF_WIDTH


# ------------------------------------------------------------------------------- agreement
@dataclass(frozen=True)
class Comparison:
    """How the projected path compares with the camera path over seeded rollouts.

    Attributes:
        frames: Frames compared.
        same: Frames whose state agrees, per space: ``lines`` (the line image),
            ``shooting`` (ball, goal and lines), ``avoiding``, and ``composite`` (all).
        differing: Frames where each factor (``ball``, ``goal``, ``lines``, ``keeper``)
            differs.
        confusion: ``(camera state, projected state) -> frames``, for the differing factors.
        iou: Intersection over union of the label masks with MuJoCo's segmentation, pooled
            over all frames, per class.
    """

    frames: int
    same: dict[str, int]
    differing: dict[str, int]
    confusion: dict[tuple[str, str], int]
    iou: dict[str, float]


def compare(
    seeds: tuple[int, ...] = (0, 1, 2),
    episodes: int = 4,
    steps: int = 100,
    chase_share: float = 0.5,
    task: str = "shoot_avoid",
) -> Comparison:
    """Roll out seeded episodes with the camera on and compare both paths frame by frame.

    Each step follows the scripted chase policy with probability ``chase_share`` and a random
    primitive otherwise (as :func:`coverage` does). States come from :mod:`modsoccer.states`,
    each path with its own encoders (the lost side is a memory).
    """
    same, differing, confusion = Counter(), Counter(), Counter()
    inter, union = Counter(), Counter()
    frames = 0
    for seed in seeds:
        env = modsoccer.load(task, seed=seed)
        projector = Projector(env)
        policy = mixed_policy(np.random.default_rng(seed), chase_share)
        cam = None
        for _ in range(episodes):
            timestep = env.reset()
            if cam is None:  # the first reset compiles the physics
                s = env.task.settings
                cam = camera(env.physics, env.task.car.camera, s.camera_height, s.camera_width)
                geoms = env.task.object_geoms(env.physics)
            spaces = [
                (states.BallSpace(), states.GoalSpace(), states.LineSpace(), states.AvoidingSpace())
                for _ in "cp"
            ]
            for _ in range(steps):
                seen = vision.extract(timestep.observation["camera"])
                projected = projector.percept(env.physics)
                agree = {}
                for a, b in zip(*spaces, strict=True):
                    ia, ib = a.encode(seen), b.encode(projected)
                    agree[a.name] = ia == ib
                    if ia != ib:
                        differing[a.name] += 1
                        confusion[(a.describe(ia), b.describe(ib))] += 1
                same["lines"] += agree["lines"]
                same["shooting"] += agree["ball"] and agree["goal"] and agree["lines"]
                same["avoiding"] += agree["keeper"]
                same["composite"] += all(agree.values())
                frames += 1
                truth = segmentation_masks(render(cam, segmentation=True), geoms)
                img = projector.labels(env.physics)
                for name in CLASSES:
                    mine = img == LABELS[name]
                    inter[name] += int((truth[name] & mine).sum())
                    union[name] += int((truth[name] | mine).sum())
                if timestep.last():
                    break
                timestep = env.step(policy(timestep.observation))
        env.close()
    return Comparison(
        frames=frames,
        same=dict(same),
        differing=dict(differing),
        confusion=dict(confusion.most_common()),
        iou={name: inter[name] / union[name] for name in CLASSES if union[name]},
    )


def _agreement(args: argparse.Namespace) -> None:
    """Print :func:`compare`'s figures and, unless ``--no-bench``, the projected path's costs."""
    result = compare(tuple(args.seeds), args.episodes, args.steps)
    timing = {} if args.no_bench else projector_costs(lines=not args.no_lines)
    if args.json:
        out = {k: v for k, v in result.__dict__.items() if k != "confusion"}
        out["confusion"] = [[a, b, n] for (a, b), n in result.confusion.items()]
        print(json.dumps({**out, "timing": timing}, indent=2))
        return
    n = result.frames
    shares = ", ".join(f"{k} {v / n:.2%}" for k, v in result.same.items())
    print(f"{n} frames, same state: {shares}")
    print("differing factor: " + ", ".join(f"{k} {v}" for k, v in result.differing.items()))
    for (a, b), count in list(result.confusion.items())[:15]:
        print(f"  {count:4d}  camera {a:32s} projected {b}")
    print("IoU with segmentation: " + ", ".join(f"{k} {v:.4f}" for k, v in result.iou.items()))
    for key, value in timing.items():
        print(f"{key}: {value:.1f}")


# ------------------------------------------------------------------------------- coverage
@dataclass(frozen=True)
class Coverage:
    """Which states of a space seeded rollouts visited.

    Attributes:
        n: Number of states in the space.
        counts: Visits per state (frames encoded into it).
        frames: Frames encoded in all.

    """

    n: int
    counts: tuple[int, ...]
    frames: int

    @property
    def visited(self) -> int:
        """States visited at least once."""
        return sum(c > 0 for c in self.counts)

    @property
    def share(self) -> float:
        """Share of the states visited at least once."""
        return self.visited / self.n


def coverage(
    space: states.StateSpace | None = None,
    episodes: int = 150,
    steps: int = 250,
    seed: int = 0,
    chase_share: float = 0.3,
    hold: float = 5.0,
    task: str = "shoot_avoid",
) -> Coverage:
    """Encode every frame of seeded rollouts and count the states visited.

    The rollouts drive with a mix: every step, with probability ``1 / hold``, a new mode is
    drawn, the scripted chase policy (probability ``chase_share``) or one uniformly random
    primitive, and it is kept until the next draw. Held primitives carry the car across the
    field, where per-step random ones only jitter it; chasing brings ball and goal close
    together, which random driving rarely does.

    Args:
        space: The space to count (default :class:`~modsoccer.states.ShootingSpace`); reset
            every episode.
        episodes: Episodes to roll out.
        steps: Most control steps per episode.
        seed: Seeds the environment and the policy mix.
        chase_share: Probability that a drawn mode is the chase policy.
        hold: Mean number of steps a drawn mode is kept (at least 1).
        task: The task to roll out.

    """
    space = space or states.ShootingSpace()
    rng = np.random.default_rng(seed)
    chase = chase_policy(rng)
    env = modsoccer.load(task, seed=seed)
    counts = [0] * space.n
    frames = 0
    for _ in range(episodes):
        timestep = env.reset()
        space.reset()
        action: int | None = None  # None: chase
        for _ in range(steps):
            counts[space.encode(vision.extract(timestep.observation["camera"]))] += 1
            frames += 1
            if timestep.last():
                break
            if rng.uniform() < 1.0 / max(hold, 1.0):
                action = None if rng.uniform() < chase_share else int(rng.integers(7))
            timestep = env.step(chase(timestep.observation) if action is None else action)
    return Coverage(n=space.n, counts=tuple(counts), frames=frames)


def _coverage(args: argparse.Namespace) -> None:
    """Print the share of shooting states that seeded rollouts visit."""
    space = states.ShootingSpace(states.StateSettings(shooting=args.shooting))
    cov = coverage(space, args.episodes, args.steps, args.seed, args.chase_share, args.hold)
    print(f"{cov.visited}/{cov.n} shooting states visited ({cov.share:.1%}) in {cov.frames} frames")
    for part, sub in enumerate(space.spaces):
        seen = {space.decode(i)[part] for i, c in enumerate(cov.counts) if c}
        print(f"  {sub.describe(0).split('=')[0]}: {len(seen)}/{sub.n} states visited")
    if args.missing:
        for i, c in enumerate(cov.counts):
            if not c:
                print("  never:", space.describe(i))


# ------------------------------------------------------------------------------- lines
LINE_NEAR_SWEEP = (0.62, 0.67, 0.71, 0.76, 0.8, 0.85)
"""The ``line_near`` values ``lines`` compares (row 70 .. 95 of 112)."""


def _line_candidates(near: float) -> dict[str, Callable[[tuple[int, int, int] | None, int], int]]:
    """Stateless line binnings of the lowest line rows per third (``None``: no line), with
    ``near`` the fraction of the image height where a line becomes near. The chosen one,
    :class:`~modsoccer.states.LineSpace`, is ``near-side`` with hysteresis.
    """

    def level(low, height):  # 0 none, 1 far, 2 near, 3 very near (half way to the bottom)
        if low is None:
            return 0
        m = max(low) / height
        return 1 if m < near else 2 if m < (1 + near) / 2 else 3

    def side(low, height, centre: float | None):  # 0 left, 1 centre, 2 right
        slant = (low[0] - low[2]) / height
        if centre is not None and abs(slant) < centre:
            return 1
        return 0 if slant >= 0 else 2

    return {
        "seen": lambda low, h: int(low is not None),
        "near": lambda low, h: min(level(low, h), 2),
        "distance": level,
        "near-side": lambda low, h: (
            min(level(low, h), 2) if level(low, h) < 2 else 2 + side(low, h, None) // 2
        ),
        "near-side-centre": lambda low, h: (
            min(level(low, h), 2) if level(low, h) < 2 else 2 + side(low, h, 0.36)
        ),
    }


@dataclass(frozen=True)
class LineFrames:
    """Per-primitive records of seeded ``shoot_avoid`` rollouts, for :func:`line_report`.

    Attributes:
        episode: Each frame's episode, numbered over all seeds.
        seed: Each frame's seed.
        pose: The car's ``(x, y, yaw)``, privileged.
        low: The lowest line rows per image third, ``-1`` where none (all ``-1``: no line).
        seen: Whether any line was seen.
        today: The ``ball_goal`` shooting state (319) and the avoiding state (11).
        chosen: The :class:`~modsoccer.states.LineSpace` state.
        height: The image height.
    """

    episode: np.ndarray
    seed: np.ndarray
    pose: np.ndarray
    low: np.ndarray
    seen: np.ndarray
    today: np.ndarray
    chosen: np.ndarray
    height: int


def line_frames(
    seeds: Sequence[int] = tuple(range(20)),
    episodes: int = 10,
    steps: int = 600,
    policy: str = "mix",
    run: str | None = None,
) -> LineFrames:
    """Roll out ``shoot_avoid`` with projected perception (lines drawn, occluded by ball,
    keeper and goals) and record each primitive's pose and line percept.

    Args:
        seeds: Seeds of the environments and the policies.
        episodes: Episodes per seed.
        steps: Most primitives per episode.
        policy: ``mix``: the chase policy or a random primitive, redrawn with probability 0.2
            a step (chasing 30 % of draws); ``shooter``: the greedy policy of a shooter's
            best Q table, deciding again when its state changes (or after 30 primitives).
        run: With ``shooter``, the run folder (default: the shipped ``shoot-seed0``).
    """
    shooter = None
    if policy == "shooter":
        folder = run or str(resources.files("modsoccer.data") / "modules" / "shoot-seed0")
        shooter = load_run(folder, "best")
        shooter_space = make_space(MODULES["shoot"], run_states(shooter.settings))
    today = states.StateSettings(shooting="ball_goal")
    rec: dict[str, list] = {k: [] for k in ("episode", "seed", "pose", "low", "today", "chosen")}
    count = 0
    for seed in seeds:
        env = modsoccer.load("shoot_avoid", seed=seed, render_camera=False)
        projector = Projector(env, lines=True)
        rng = np.random.default_rng(seed)
        chase = chase_policy(rng)
        for _ in range(episodes):
            timestep = env.reset()
            spaces = (states.ShootingSpace(today), states.AvoidingSpace(), states.LineSpace())
            if shooter is not None:
                shooter_space.reset()
                greedy = GreedyPolicy(shooter.q.values, seed=count)
            mode, last, held, action = None, None, 0, 0
            for _ in range(steps):
                percept = projector.percept(env.physics)
                codes = [space.encode(percept) for space in spaces]
                lines = percept.lines
                rec["episode"].append(count)
                rec["seed"].append(seed)
                rec["pose"].append(timestep.observation["car_pose"])
                rec["low"].append(lines.low if lines is not None else (-1, -1, -1))
                rec["today"].append(codes[:2])
                rec["chosen"].append(codes[2])
                if timestep.last():
                    break
                if shooter is not None:
                    s = shooter_space.encode(percept)
                    if s != last or held >= 30:
                        action, last, held = greedy(s), s, 0
                    held += 1
                else:
                    if mode is None or rng.uniform() < 0.2:
                        mode = "chase" if rng.uniform() < 0.3 else int(rng.integers(7))
                    action = chase(timestep.observation) if mode == "chase" else mode
                timestep = env.step(action)
            count += 1
        env.close()
    low = np.array(rec["low"], np.int64)
    return LineFrames(
        episode=np.array(rec["episode"]),
        seed=np.array(rec["seed"]),
        pose=np.array(rec["pose"], float),
        low=low,
        seen=(low >= 0).any(axis=1),
        today=np.array(rec["today"], np.int64),
        chosen=np.array(rec["chosen"], np.int64),
        height=projector.height,
    )


def _edge(pose: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per frame: the distance to the nearest line (negative beyond it), whether the car is
    within ``radius`` of a line or beyond it, whether the line lies to its left, and whether
    the frame is clean for the side (inside, over 5 cm in, no other line within 2 radii).
    """
    x, y, yaw = pose.T
    gaps = np.stack([FIELD_HALF_LENGTH - x, FIELD_HALF_LENGTH + x])
    gaps = np.concatenate([gaps, np.stack([FIELD_HALF_WIDTH - y, FIELD_HALF_WIDTH + y])])
    normals = np.array([0.0, np.pi, np.pi / 2, -np.pi / 2])  # outward, per line
    nearest = gaps.argmin(axis=0)
    d = gaps.min(axis=0)
    # The direction from the car to the line: outward inside the field, inward beyond it.
    toward = normals[nearest] + np.where(d < 0, np.pi, 0.0)
    bearing = (toward - yaw + np.pi) % (2 * np.pi) - np.pi
    clean = (d > 0.05) & (d <= radius) & ((gaps <= 2 * radius).sum(axis=0) == 1)
    return d <= radius, bearing > 0, clean


def _skill(codes: np.ndarray, label: np.ndarray, train: np.ndarray) -> float:
    """Held-out information a state tells of a binary label: ``1 - CE / CE_base``, the
    cross-entropy of ``P(label | state)`` fitted on ``train`` frames (add-1/2 smoothed) on the
    other frames, against that of the training base rate. 0: nothing; 1: everything.
    """
    _, code = np.unique(codes, return_inverse=True)
    counts = np.full((code.max() + 1, 2), 0.5)
    np.add.at(counts, (code[train], label[train].astype(int)), 1.0)
    p = counts[:, 1] / counts.sum(axis=1)
    base = (label[train].sum() + 0.5) / (train.sum() + 1.0)
    test, y = ~train, label[~train]
    ce = -np.mean(np.where(y, np.log2(p[code[test]]), np.log2(1 - p[code[test]])))
    ce0 = -np.mean(np.where(y, np.log2(base), np.log2(1 - base)))
    return float(1 - ce / ce0)


def line_report(frames: LineFrames, radius: float = 0.3) -> list[dict]:
    """How well each line binning tells "the car is within ``radius`` of a line (or beyond
    it)" and the side, against the base rate and today's states, one row per candidate.

    Columns: ``states``; ``info`` (:func:`_skill` of near, fitted on even seeds, tested on odd
    ones) and ``info_with_today`` (the binning x today's 319 shooting states); ``p_near`` per
    bin; ``share`` per bin; ``recall`` (near frames in a near bin); ``side`` (clean near frames
    in a near-left / near-right bin whose line lies on that side); ``changes`` (state changes
    per 100 primitives, within episodes).
    """
    near, left, clean = _edge(frames.pose, radius)
    train = frames.seed % 2 == 0
    shooting, keeper = frames.today[:, 0], frames.today[:, 1]
    same = np.diff(frames.episode) == 0
    rows = [{"binning": "base rate", "p_near": [float(near.mean())]}]

    def row(name: str, codes: np.ndarray, n: int, near_bins=(), sides=None) -> dict:
        bins = range(int(codes.max()) + 1)
        out = {
            "binning": name,
            "states": n,
            "info": _skill(codes, near, train),
            "info_with_today": _skill(shooting * 16 + codes, near, train),
            "share": [float((codes == b).mean()) for b in bins],
            "p_near": [
                float(near[codes == b].mean()) if (codes == b).any() else None for b in bins
            ],
            "changes": float(100 * (np.diff(codes)[same] != 0).mean()),
        }
        if near_bins:
            out["recall"] = float(np.isin(codes[near], near_bins).mean())
        if sides:
            hits = np.concatenate(
                [left[clean & (codes == b)] == is_left for b, is_left in sides.items()]
            )
            out["side"] = float(hits.mean()) if hits.size else None
        return out

    rows.append(row("today: shooting (319)", shooting, 319))
    rows.append(row("today: shooting x keeper (3,509)", shooting * 11 + keeper, 3509))
    h = frames.height
    lows = [tuple(v) if s else None for v, s in zip(frames.low.tolist(), frames.seen, strict=True)]
    for near_at in LINE_NEAR_SWEEP:
        for name, f in _line_candidates(near_at).items():
            if name == "seen" and near_at != LINE_NEAR_SWEEP[0]:
                continue
            codes = np.array([f(low, h) for low in lows])
            n = {"seen": 2, "near": 3, "distance": 4, "near-side": 4}.get(name, 5)
            near_bins = {"near": (2,), "distance": (2, 3)}.get(name, tuple(range(2, n)))
            sides = {"near-side": {2: True, 3: False}, "near-side-centre": {2: True, 4: False}}
            label = name if name == "seen" else f"{name} @ {near_at:.2f}"
            rows.append(row(label, codes, n, near_bins if name != "seen" else (), sides.get(name)))
    rows.append(
        row("chosen: LineSpace (hysteresis)", frames.chosen, 4, (2, 3), {2: True, 3: False})
    )
    return rows


def _lines(args: argparse.Namespace) -> None:
    """Print :func:`line_report` of :func:`line_frames`."""
    frames = line_frames(args.seeds, args.episodes, args.steps, args.policy, args.run)
    rows = line_report(frames, args.radius)
    print(f"{len(frames.pose)} frames, {frames.episode.max() + 1} episodes ({args.policy})")
    for r in rows:
        fmt = lambda v: "-" if v is None else f"{v:.2f}"  # noqa: E731
        extra = "".join(
            f" {k} {r[k]:.3f}"
            for k in ("info", "info_with_today", "recall", "side", "changes")
            if k in r
        )
        bins = " ".join(fmt(v) for v in r["p_near"]) if len(r["p_near"]) <= 5 else ""
        print(f"{r['binning']:36s}{extra}" + (f" | P(near|bin) {bins}" if bins else ""))


# ------------------------------------------------------------------------------- command
def main(argv: Sequence[str] | None = None) -> None:
    """Compare the projected path with the camera path (``agreement``), count the shooting
    states seeded rollouts visit (``coverage``), measure line binnings (``lines``) or the
    areas of modular learning (``areas``).
    """
    parser = argparse.ArgumentParser(
        prog="python -m modsoccer.experiments.diagnostics", description=__doc__.splitlines()[0]
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    p = commands.add_parser(
        "agreement", help="compare the projected path with the camera path, and time it"
    )
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--episodes", type=int, default=4)
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--no-bench", action="store_true", help="skip the timing")
    p.add_argument("--no-lines", action="store_true", help="time without the lines")
    p.add_argument("--json", action="store_true")
    p.set_defaults(handler=_agreement)
    p = commands.add_parser("coverage", help="the shooting states seeded rollouts visit")
    p.add_argument("--episodes", type=int, default=150)
    p.add_argument("--steps", type=int, default=250)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--chase-share", type=float, default=0.3)
    p.add_argument("--hold", type=float, default=5.0)
    p.add_argument("--missing", action="store_true", help="list the states never visited")
    p.add_argument(
        "--shooting", default=states.StateSettings().shooting, choices=states.SHOOTING_SPACES
    )
    p.set_defaults(handler=_coverage)
    p = commands.add_parser("lines", help="how well line binnings tell that the edge is near")
    p.add_argument("--seeds", type=int, nargs="+", default=list(range(20)))
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--steps", type=int, default=600)
    p.add_argument("--policy", default="mix", choices=("mix", "shooter"))
    p.add_argument("--run", default=None, help="with --policy shooter: a shooter's run folder")
    p.add_argument("--radius", type=float, default=0.3, help="near: within this of a line, m")
    p.set_defaults(handler=_lines)
    p = commands.add_parser(
        "areas", help="modular learning's areas over Fig. 7's placements and visited states"
    )
    p.add_argument("--runs", type=int, nargs="+", default=[0, 1], help="shipped module runs")
    p.add_argument("--rules", nargs="+", default=list(AREA_RULE_SETTINGS))
    p.add_argument("--episodes", type=int, default=20, help="only shooting's episodes a run")
    p.add_argument("--grid", type=float, default=0.08, help="the field map's spacing, m")
    p.add_argument("--csv", default="areas.csv")
    p.set_defaults(handler=print_area_shares)
    p = commands.add_parser("dominance", help="which module a learner's summed values follow")
    p.add_argument("--run", nargs="+", required=True, help="learner run folders (seed<S>/<m>)")
    p.set_defaults(handler=print_dominance)
    args = parser.parse_args(argv)
    args.handler(args)


if __name__ == "__main__":
    main()
