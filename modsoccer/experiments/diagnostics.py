"""Diagnostics of perception and of the state spaces over seeded rollouts.

Two commands::

    python -m modsoccer.experiments.diagnostics agreement [--seeds 0 1 2] [--episodes 4]
        [--steps 100] [--no-bench] [--no-lines] [--json]
    python -m modsoccer.experiments.diagnostics coverage [--episodes 150] [--steps 250]
        [--seed 0] [--chase-share 0.3] [--hold 5] [--missing]

``agreement`` compares the projected path (:class:`~modsoccer.perception.projection.Projector`)
with the camera path frame by frame, and times the projected one
(:func:`modsoccer.experiments.bench.perception.projector_costs`); ``coverage`` says which
shooting states seeded rollouts visit (:mod:`modsoccer.states`).
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

import modsoccer
from modsoccer import states
from modsoccer.control.scripted import chase_policy
from modsoccer.experiments.bench.perception import projector_costs
from modsoccer.perception import vision
from modsoccer.perception.projection import CLASSES, LABELS, Projector
from modsoccer.tasks.camera import camera, render, segmentation_masks


# ------------------------------------------------------------------------------- agreement
@dataclass(frozen=True)
class Comparison:
    """How the projected path compares with the camera path over seeded rollouts.

    Attributes:
        frames: Frames compared.
        same: Frames whose state agrees, per space: ``shooting``, ``avoiding``, and
            ``composite`` (both).
        differing: Frames where each factor (``ball``, ``goal``, ``keeper``) differs.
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
        rng = np.random.default_rng(seed)
        chase = chase_policy(rng)
        cam = None
        for _ in range(episodes):
            timestep = env.reset()
            if cam is None:  # the first reset compiles the physics
                s = env.task.settings
                cam = camera(env.physics, env.task.car.camera, s.camera_height, s.camera_width)
                geoms = env.task.object_geoms(env.physics)
            spaces = [
                (states.BallSpace(), states.GoalSpace(), states.AvoidingSpace()) for _ in "cp"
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
                same["shooting"] += agree["ball"] and agree["goal"]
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
                chasing = rng.uniform() < chase_share
                action = chase(timestep.observation) if chasing else int(rng.integers(7))
                timestep = env.step(action)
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
    space = states.ShootingSpace()
    cov = coverage(space, args.episodes, args.steps, args.seed, args.chase_share, args.hold)
    print(f"{cov.visited}/{cov.n} shooting states visited ({cov.share:.1%}) in {cov.frames} frames")
    for name, sub in (("ball", states.BallSpace()), ("goal", states.GoalSpace())):
        part = 0 if name == "ball" else 1
        seen = {space.decode(i)[part] for i, c in enumerate(cov.counts) if c}
        print(f"  {name}: {len(seen)}/{sub.n} states visited")
    if args.missing:
        for i, c in enumerate(cov.counts):
            if not c:
                print("  never:", space.describe(i))


# ------------------------------------------------------------------------------- command
def main(argv: Sequence[str] | None = None) -> None:
    """Compare the projected path with the camera path (``agreement``), or count the shooting
    states seeded rollouts visit (``coverage``).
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
    p.set_defaults(handler=_coverage)
    args = parser.parse_args(argv)
    args.handler(args)


if __name__ == "__main__":
    main()
