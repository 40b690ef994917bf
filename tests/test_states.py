"""Discrete state spaces: sizes, encode/describe consistency, lost-side memory, products."""

from __future__ import annotations

import itertools
import math

import pytest

from modsoccer import states
from modsoccer.experiments.diagnostics import coverage
from modsoccer.perception.percept import Blob, Percept

W, H = 128, 112
S = states.StateSettings()

# A value inside each bin, from the default edges.
X_OF = {"left": 0.15, "centre": 0.5, "right": 0.85}


def _inside(edges: tuple[float, float]) -> dict[str, float]:
    lo, hi = edges
    return {"small": lo / 2, "medium": (lo + hi) / 2, "large": (hi + 1) / 2}


HEIGHTS_OF = {"left-facing": (10.0, 20.0), "front": (15.0, 15.0), "right-facing": (20.0, 10.0)}
SIZE_EDGES = {"ball": S.ball_size_edges, "goal": S.goal_size_edges, "keeper": S.keeper_size_edges}


def blob(x_frac: float, area_frac: float = 0.01, heights=(15.0, 15.0)) -> Blob:
    return Blob(
        cx=x_frac * W,
        cy=20.0,
        area=area_frac * W * H,
        bbox=(0, 0, 1, 1),
        left_height=heights[0],
        right_height=heights[1],
    )


def percept(**blobs: Blob | None) -> Percept:
    return Percept(width=W, height=H, **blobs)


def blob_from_description(name: str, text: str) -> Blob:
    """A blob that should encode to the seen state ``text`` (e.g. ``left/large/front``)."""
    parts = text.split("/")
    heights = HEIGHTS_OF[parts[2]] if len(parts) == 3 else (15.0, 15.0)
    return blob(X_OF[parts[0]], _inside(SIZE_EDGES[name])[parts[1]], heights)


def test_sizes():
    assert states.BallSpace().n == 11
    assert states.GoalSpace().n == 29
    assert states.AvoidingSpace().n == 11
    assert states.ShootingSpace().n == 319
    assert states.shoot_avoid_space().n == 3509
    assert len(states.ShootingSpace()) == 319


@pytest.mark.parametrize("space", [states.BallSpace(), states.GoalSpace(), states.AvoidingSpace()])
def test_every_index_round_trips_through_describe(space):
    descriptions = [space.describe(i) for i in range(space.n)]
    assert len(set(descriptions)) == space.n
    for index, text in enumerate(descriptions):
        name, value = text.split("=")
        assert name == space.name
        space.reset()
        if value.startswith("lost-"):
            side = value.removeprefix("lost-")
            space.encode(percept(**{name: blob(X_OF[side])}))
            got = space.encode(percept())
        else:
            got = space.encode(percept(**{name: blob_from_description(name, value)}))
        assert got == index, f"{text!r} encoded to {space.describe(got)!r}"


def test_describe_reads_like_the_design():
    space = states.ShootingSpace()
    index = space.encode(
        percept(
            ball=blob(0.5, 0.5),
            goal=blob(0.1, _inside(S.goal_size_edges)["small"], HEIGHTS_OF["front"]),
        )
    )
    assert space.describe(index) == "ball=centre/large goal=left/small/front"


def test_describe_rejects_out_of_range():
    space = states.GoalSpace()
    for bad in (-1, 29):
        with pytest.raises(ValueError, match=r"\[0, 29\)"):
            space.describe(bad)


def test_bin_edges_belong_to_the_upper_bin():
    space = states.BallSpace()
    lo, hi = S.ball_size_edges
    assert (
        space.describe(space.encode(percept(ball=blob(S.x_edges[0], lo)))) == "ball=centre/medium"
    )
    space.reset()  # forget the bins, which would otherwise hold (hysteresis)
    assert space.describe(space.encode(percept(ball=blob(S.x_edges[1], hi)))) == "ball=right/large"


def test_goal_orientation_follows_the_height_ratio():
    space = states.GoalSpace()
    r = S.orientation_ratio

    def orientation(left: float, right: float) -> str:
        space.reset()
        return space.describe(space.encode(percept(goal=blob(0.5, 0.05, (left, right))))).split(
            "/"
        )[-1]

    assert orientation(10 * r, 10) == "right-facing"  # left edge taller: seen from the left
    assert orientation(10, 10 * r) == "left-facing"
    assert orientation(10 * r - 0.5, 10) == "front"
    assert orientation(0, 0) == "front"  # degenerate heights never divide by zero


def test_lost_side_is_the_side_last_seen_and_persists():
    space = states.BallSpace()
    lost_left, lost_right = space.n - 2, space.n - 1
    assert space.encode(percept()) == lost_left  # never seen: the default side
    space.encode(percept(ball=blob(0.9)))
    assert space.encode(percept()) == lost_right
    assert space.encode(percept()) == lost_right  # remembered while unseen
    space.encode(percept(ball=blob(0.45)))  # centre bin, but left half
    assert space.encode(percept()) == lost_left
    space.encode(percept(ball=blob(0.55)))
    assert space.encode(percept()) == lost_right


def test_reset_forgets_the_lost_side():
    space = states.GoalSpace()
    space.encode(percept(goal=blob(0.9)))
    assert space.describe(space.encode(percept())) == "goal=lost-right"
    space.reset()
    assert space.describe(space.encode(percept())) == "goal=lost-left"


def test_lost_default_is_a_setting():
    space = states.BallSpace(states.StateSettings(lost_default="right"))
    assert space.describe(space.encode(percept())) == "ball=lost-right"


def test_objects_keep_separate_memories():
    space = states.ShootingSpace()
    space.encode(percept(ball=blob(0.9), goal=blob(0.1)))
    assert space.describe(space.encode(percept())) == "ball=lost-right goal=lost-left"


def test_composite_index_is_the_row_major_product():
    shooting = states.ShootingSpace()
    ball, goal = shooting.spaces
    for i, j in itertools.product(range(ball.n), range(goal.n)):
        index = shooting.index((i, j))
        assert index == i * goal.n + j
        assert shooting.decode(index) == (i, j)
        assert shooting.describe(index) == f"{ball.describe(i)} {goal.describe(j)}"
    full = states.shoot_avoid_space()
    assert full.decode(full.n - 1) == (318, 10)
    with pytest.raises(ValueError, match="expected 2 indices"):
        shooting.index((1,))


def test_composite_encode_is_the_product_of_its_parts():
    composite = states.shoot_avoid_space()
    ball, goal, keeper = states.BallSpace(), states.GoalSpace(), states.AvoidingSpace()
    frames = [
        percept(ball=blob(0.2, 0.1), goal=blob(0.6, 0.05, (20, 10)), keeper=blob(0.9, 0.03)),
        percept(goal=blob(0.6, 0.05)),
        percept(keeper=blob(0.1, 0.2)),
        percept(),
    ]
    for p in frames:
        expected = (ball.encode(p) * goal.n + goal.encode(p)) * keeper.n + keeper.encode(p)
        assert composite.encode(p) == expected
    composite.reset()
    assert composite.describe(composite.encode(percept())) == (
        "ball=lost-left goal=lost-left keeper=lost-left"
    )


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("x_edges", (0.7, 0.3), "x_edges"),
        ("ball_size_edges", (0.0, 0.1), "ball_size_edges"),
        ("orientation_ratio", 1.0, "orientation_ratio"),
        ("lost_default", "up", "lost_default"),
    ],
)
def test_bad_settings_are_refused_by_name(field, value, message):
    with pytest.raises(ValueError, match=message):
        states.StateSettings(**{field: value})


def test_coverage_counts_every_frame():
    cov = coverage(episodes=2, steps=15, seed=3)
    assert cov.n == 319 and sum(cov.counts) == cov.frames > 0
    assert 0 < cov.visited <= cov.n and cov.share == cov.visited / 319


def test_bins_hold_within_the_hysteresis_margin():
    space = states.BallSpace()
    lo, hi = S.ball_size_edges
    first = space.describe(space.encode(percept(ball=blob(0.5, hi * 1.01))))
    assert first == "ball=centre/large"
    # Jitter just under the edge, within the margin, keeps the bin ...
    assert space.describe(space.encode(percept(ball=blob(0.5, hi * 0.95)))) == "ball=centre/large"
    # ... and leaving it by more than the margin changes it.
    size_out = hi * (1 - 1.5 * S.size_margin)
    assert space.describe(space.encode(percept(ball=blob(0.5, size_out)))) == "ball=centre/medium"
    x_in, x_out = S.x_edges[1] - S.position_margin / 2, S.x_edges[1] - 2 * S.position_margin
    space.reset()
    space.encode(percept(ball=blob(S.x_edges[1] + 0.01, lo * 2)))
    assert space.describe(space.encode(percept(ball=blob(x_in, lo * 2)))).startswith("ball=right")
    assert space.describe(space.encode(percept(ball=blob(x_out, lo * 2)))).startswith("ball=centre")


def test_hysteresis_is_forgotten_when_the_object_is_lost():
    space = states.BallSpace()
    hi = S.ball_size_edges[1]
    space.encode(percept(ball=blob(0.5, hi * 1.01)))
    space.encode(percept())  # lost
    assert space.describe(space.encode(percept(ball=blob(0.5, hi * 0.95)))) == "ball=centre/medium"


def test_orientation_holds_within_its_margin():
    space = states.GoalSpace()
    r = S.orientation_ratio

    def orientation(left: float, right: float) -> str:
        return space.describe(space.encode(percept(goal=blob(0.5, 0.05, (left, right))))).split(
            "/"
        )[-1]

    m = S.orientation_margin
    assert orientation(10 * r * 1.02, 10) == "right-facing"
    assert orientation(10 * r * math.exp(-m / 2), 10) == "right-facing"  # within the margin
    assert orientation(10 * r * math.exp(-1.5 * m), 10) == "front"
