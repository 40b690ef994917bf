"""The later coordination methods (issue 22) on problems worked out by hand, then on
``shoot_avoid``'s composite states, and their learners through the one learning loop.

The hand-worked problem: two modules, three states, three actions. In ``x0`` the robot may
*commit* (to ``x1``, nothing paid) or play *safe* (the episode ends, each module paid 0.75).
In ``x1`` it ends the episode by ``A`` (the first module paid 1.0, the second 0), ``B`` (0.2
and 0.9) or the middle way ``M`` (0.7 and 0.7); the third state is the end. With ``gamma =
0.9`` each module trained alone values ``x1`` by its rewards, and ``x0`` as if it would get
its own way there:

    Q1(x0) = [0.9, 0.75, 0.75]   Q1(x1) = [1.0, 0.2, 0.7]
    Q2(x0) = [0.81, 0.75, 0.75]  Q2(x1) = [0.0, 0.9, 0.7]

In ``x1``: summation takes ``M`` (1.4), a compromise neither module prefers; Top-Q the first
module's ``A`` (its best, 1.0, above the second's 0.9); negotiated W-learning the second's
``B`` (it loses 0.9 by ``A``, the first only 0.8 by ``B``), and so does W-learning, which
learns those losses; minimising the worst unhappiness ``M`` (worst losses 0.9, 0.8, 0.3). In
``x0`` summation commits (1.71 against 1.5), though the summed reward of committing is only
0.9 * 1.4 = 1.26: its modules each count on getting their way in ``x1``. Q-decomposition,
learning on-policy, and decomposed re-learning converge to the optimum of the summed reward,
``Q*(x0) = [1.26, 1.5, 1.5]``, ``Q*(x1) = [1.0, 1.1, 1.4]``: play safe.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from modsoccer.coordination.base import ModuleTables
from modsoccer.coordination.decomposed_relearning import EmpathicRule
from modsoccer.coordination.factory import build, learning_loop
from modsoccer.coordination.learner import CoordinationSettings
from modsoccer.coordination.methods import (
    ALL_METHODS,
    FIXED,
    LATER,
    LATER_FIXED,
    METHODS,
    select_methods,
)
from modsoccer.coordination.min_unhappiness import worst_unhappiness
from modsoccer.coordination.module_learning import AlphaSchedule, module_discount, module_rows
from modsoccer.coordination.negotiated_w import negotiate
from modsoccer.coordination.q_decomposition import SarsaRule
from modsoccer.coordination.top_q import top_q_winner
from modsoccer.coordination.w_learning import WRule
from modsoccer.errors import UsageError
from modsoccer.hidden.refine import HiddenStateSettings
from modsoccer.states import shoot_avoid_space

GAMMA = 0.9
COMMIT, SAFE = 0, 1
A, B, M = 0, 1, 2
X0, X1 = 0, 1
# Each module's reward for each (state, action); COMMIT's is nothing and leads to x1.
REWARDS = np.array(
    [
        [[0.0, 0.75, 0.75], [1.0, 0.2, 0.7]],
        [[0.0, 0.75, 0.75], [0.0, 0.9, 0.7]],
    ]
)
SELFISH = [
    np.array([[GAMMA * 1.0, 0.75, 0.75], [1.0, 0.2, 0.7]]),
    np.array([[GAMMA * 0.9, 0.75, 0.75], [0.0, 0.9, 0.7]]),
]
PARTS = [np.array([X0, X1]), np.array([X0, X1])]  # both modules see the whole state
Q_STAR = np.array([[GAMMA * 1.4, 1.5, 1.5], [1.0, 1.1, 1.4]])


def step(x: int, a: int) -> tuple[tuple[float, float], int, bool]:
    """The tiny problem's dynamics: ``(rewards, next state, ended)``."""
    rewards = (float(REWARDS[0, x, a]), float(REWARDS[1, x, a]))
    if x == X0 and a == COMMIT:
        return rewards, X1, False
    return rewards, x, True


def rows() -> np.ndarray:
    return module_rows(SELFISH, PARTS)


def test_the_fixed_rules_choose_as_worked_out_by_hand():
    r = rows()
    summed = r.sum(axis=0)
    assert summed[X1].argmax() == M and summed[X0].argmax() == COMMIT  # a compromise; commits
    assert SELFISH[0][X1].argmax() != M and SELFISH[1][X1].argmax() != M  # neither's choice
    top = top_q_winner(SELFISH, PARTS, (1.0, 1.0))
    assert top[X1] == 0 and SELFISH[0][X1].argmax() == A  # Top-Q: the first module's A
    assert negotiate(r)[X1] == 1 and SELFISH[1][X1].argmax() == B  # negotiated: B
    assert worst_unhappiness(r)[X1] == pytest.approx([0.9, 0.8, 0.3])
    assert worst_unhappiness(r)[X1].argmin() == M


def test_negotiation_ends_with_the_module_that_loses_most_whoever_leads_first():
    r = rows()
    assert negotiate(r, first=0)[X1] == negotiate(r, first=1)[X1] == 1
    # Agreeing modules: nobody loses by the leader's action, the first leader keeps the lead.
    same = np.stack([np.array([[0.0, 1.0, 0.0]]), np.array([[0.0, 0.5, 0.2]])])
    assert negotiate(same, first=0)[0] == 0 and negotiate(same, first=1)[0] == 1


def test_top_q_makes_a_module_of_penalties_comparable_by_its_sign():
    """An avoider whose best still costs 0.5 outweighs a shooter expecting 0.2."""
    shoot, avoid = np.array([[0.2, 0.1, 0.0]]), np.array([[-0.5, -0.6, -0.9]])
    parts = [np.array([0]), np.array([0])]
    assert top_q_winner([shoot, avoid], parts, (1.0, -1.0))[0] == 1
    assert top_q_winner([shoot, avoid], parts, (1.0, 1.0))[0] == 0  # unsigned: never


def test_w_learning_learns_the_losses_negotiation_finds_and_picks_the_same():
    """In x1 alone (one-step episodes): W converges to each module's loss when not obeyed,
    (0.8, above 0.8) as the winners alternate, and the second module wins for good.
    """
    rule = WRule(SELFISH, PARTS, GAMMA, "per_action", AlphaSchedule())
    q = rule.table()
    assert q[X1].argmax() == A  # W = 0 for both: the first module wins ties
    for _ in range(3000):
        a = int(q[X1].argmax())
        rewards, _, _ = step(X1, a)
        rule.learn(q, X1, a, rewards, X1, 1, True, True)
    assert rule.winner(X1) == 1 and q[X1].argmax() == B
    assert rule.w[0][X1] == pytest.approx(0.8, abs=0.02)
    assert 0.8 < rule.w[1][X1] <= 0.9 + 1e-9
    assert np.allclose(q, rule.table())  # the acting table kept in step


def run_episodes(rule, episodes: int = 4000) -> np.ndarray:
    """Exploring starts (every state and first action in turn), then the greedy policy of the
    acting table; Sarsa's next action is the one taken.
    """
    q = rule.table()
    starts = [(x, a) for x in (X0, X1) for a in range(3)]
    for e in range(episodes):
        x, a = starts[e % len(starts)]
        while True:
            rule.chose(q, x, a)
            rewards, y, ended = step(x, a)
            rule.learn(q, x, a, rewards, y, 1, ended, ended)
            if ended:
                break
            x, a = y, int(q[y].argmax())
    return q


@pytest.mark.parametrize("rule_class", [SarsaRule, EmpathicRule])
def test_q_decomposition_and_decomposed_relearning_reach_the_summed_optimum(rule_class):
    rule = rule_class(SELFISH, PARTS, GAMMA, "per_action", AlphaSchedule(alpha_min=0.01))
    assert rule.table()[X0].argmax() == COMMIT  # they start from summation's choice
    q = run_episodes(rule)
    assert np.allclose(q, Q_STAR, atol=0.02)
    assert q[X0].argmax() in (SAFE, 2) and q[X1].argmax() == M
    assert np.allclose(q, rule.table())
    # Each module's share stays its own: in x1 the first module's values are its rewards.
    shares = module_rows(rule.tables, PARTS) if rule_class is SarsaRule else rule.tables
    assert np.allclose(shares[0][X1], REWARDS[0, X1], atol=0.02)


def test_decomposed_relearning_sums_to_q_learning_of_the_summed_reward_step_by_step():
    rng = np.random.default_rng(4)
    tables = [rng.uniform(0, 1, (5, 3)), rng.uniform(-1, 0, (4, 3))]
    parts = [rng.integers(0, 5, 12), rng.integers(0, 4, 12)]
    rule = EmpathicRule(tables, parts, GAMMA, "per_action", AlphaSchedule())
    q = rule.table()
    relearn = q.copy()  # re-learning: Q-learning of the summed reward on the summed table
    visits = np.zeros(q.shape, int)
    for _ in range(500):
        s, a, y = int(rng.integers(12)), int(rng.integers(3)), int(rng.integers(12))
        r = (float(rng.normal()), float(rng.normal()))
        ended = bool(rng.random() < 0.1)
        rule.learn(q, s, a, r, y, 1, ended, ended)
        alpha = AlphaSchedule()(visits[s, a])
        visits[s, a] += 1
        target = sum(r) + (0.0 if ended else GAMMA * relearn[y].max())
        relearn[s, a] += alpha * (target - relearn[s, a])
    assert np.allclose(q, relearn)


def test_a_module_counts_its_own_actions():
    assert module_discount(4, 0.9, "per_action", False, changed=True) == 0.9
    assert module_discount(4, 0.9, "per_action", False, changed=False) == 1.0
    assert module_discount(4, 0.9, "per_primitive", False, changed=False) == pytest.approx(0.9**4)
    assert module_discount(4, 0.9, "per_action", True, changed=True) == 0.0


def test_method_names_select_as_the_cli_takes_them():
    assert select_methods("paper") == METHODS
    assert select_methods("all") == ALL_METHODS
    assert select_methods("w_learning,top_q") == ("top_q", "w_learning")
    with pytest.raises(UsageError, match="unknown methods"):
        select_methods("top_q,nonsense")


# ---------------------------------------------------------------- shoot_avoid's composite states
SPACE = shoot_avoid_space()
N1, N2 = SPACE.spaces[0].n, SPACE.spaces[1].n


def tables(seed: int = 0) -> ModuleTables:
    rng = np.random.default_rng(seed)
    return ModuleTables(rng.uniform(0, 1, (N1, 7)), rng.uniform(-0.3, 0, (N2, 7)), {})


def test_the_fixed_later_methods_act_on_their_rules_in_every_composite_state():
    modules = tables()
    settings = CoordinationSettings()
    r = np.stack([modules.shoot_rows(), modules.avoid_rows()])
    top = build("top_q", modules, settings)
    shooter = modules.shoot.max(1)[modules.parts[0]] >= -modules.avoid.max(1)[modules.parts[1]]
    assert np.array_equal(top.table(), np.where(shooter[:, None], r[0], r[1]))
    assert top.record()["avoider_acts_in"] == int((~shooter).sum())
    worst = build("min_unhappiness", modules, settings).table()
    assert np.allclose(-worst, (r.max(2, keepdims=True) - r).max(0))
    neg = build("negotiated_w", modules, settings)
    loss_shoot = r[0].max(1) - r[0][np.arange(len(r[0])), r[1].argmax(1)]
    loss_avoid = r[1].max(1) - r[1][np.arange(len(r[1])), r[0].argmax(1)]
    avoider = (loss_avoid > 0) & (loss_avoid > loss_shoot)  # two modules, the shooter first
    assert np.array_equal(neg.winner() == 1, avoider)
    for name in LATER:
        assert build(name, modules, settings).table().shape == (modules.n_states, 7)


@pytest.mark.parametrize("method", ["w_learning", "q_decomposition", "decomposed_relearning"])
def test_a_later_learner_resumes_exactly_and_acts_on_its_rules_tables(tmp_path, method):
    """Learned through the loop: a run whose budget grows from its checkpoint ends as one that
    ran through, its rule's tables and the table it acts on alike.
    """
    modules = tables(2)
    settings = CoordinationSettings(
        method=method,
        steps=800,
        episode_seconds=10.0,
        eval_every=400,
        eval_episodes=1,
        checkpoint_every=400,
        epsilon_start=0.5,
    )
    whole = learning_loop(build(method, modules, settings), settings, 0, tmp_path / "whole")
    whole.run(progress=False)
    start = whole.learner.coordinator.table()
    assert np.any(whole.q.values != start)
    assert np.allclose(whole.q.values, whole.learner.rule.table())
    half = dataclasses.replace(settings, steps=400)
    part = learning_loop(build(method, modules, half), half, 0, tmp_path / "part")
    part.run(progress=False)
    resumed = learning_loop(build(method, modules, settings), settings, 0, tmp_path / "part")
    resumed.restore()
    resumed.run(progress=False)
    assert np.array_equal(resumed.q.values, whole.q.values)
    assert np.array_equal(resumed.q.visits, whole.q.visits)
    mine, theirs = resumed.learner.rule.arrays(), whole.learner.rule.arrays()
    assert mine.keys() == theirs.keys()
    assert all(np.array_equal(mine[k], theirs[k]) for k in mine)


def test_a_later_learner_refuses_hidden_state_splitting(tmp_path):
    settings = CoordinationSettings(method="w_learning", hidden=HiddenStateSettings(enabled=True))
    with pytest.raises(UsageError, match="hidden-state splitting"):
        learning_loop(build("w_learning", tables(), settings), settings, 0, tmp_path / "h")


# ---------------------------------------------------------------- the experiment's plumbing
def test_a_sweep_plans_the_later_methods_like_the_paper_s(tmp_path):
    from modsoccer.experiments.sweep import plan
    from modsoccer.experiments.sweep_config import SweepConfig

    config = SweepConfig(methods=("summation", "top_q", "q_decomposition"), seeds=(0,))
    jobs = {job.name: job for job in plan(config, tmp_path).jobs}
    learn = [j for j in jobs.values() if j.function.endswith(":learn_method")]
    assert [j.kwargs["method"] for j in learn] == ["q_decomposition"]
    (fixed,) = [j for j in jobs.values() if j.name.startswith("fixed/")]
    assert sorted(r["method"] for r in fixed.kwargs["runs"]) == ["summation", "top_q"]


def test_reproduce_plans_the_methods_it_is_given(tmp_path):
    from modsoccer.experiments.presets import ReproduceSettings
    from modsoccer.experiments.reproduce import plan

    settings = ReproduceSettings(seeds=1, methods="negotiated_w,w_learning")
    jobs = plan(settings, tmp_path)
    assert [j.name for j in jobs] == ["seed0/later_fixed", "seed0/w_learning"]
    assert jobs[0].kwargs["methods"] == ["negotiated_w"]
    assert [j.name for j in plan(ReproduceSettings(seeds=1), tmp_path)][-2:] == [
        "seed0/relearning",
        "seed0/modular",
    ]
    # The paper's fixed methods and the later ones in jobs of their own: their seconds apart.
    grouped = {j.name: j for j in plan(ReproduceSettings(seeds=1, methods="all"), tmp_path)}
    assert grouped["seed0/fixed"].kwargs["methods"] == list(FIXED)
    assert grouped["seed0/later_fixed"].kwargs["methods"] == list(LATER_FIXED)


def test_reproduce_refuses_an_unknown_method_in_one_line(tmp_path):
    from crashtest import modsoccer

    result = modsoccer(["reproduce", "--methods", "top_q,nope", "--out", str(tmp_path / "x")])
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    assert "unknown methods ['nope']" in result.stderr


def test_a_preset_s_methods_read_as_a_sweep_are_the_same_methods():
    from modsoccer.experiments.sweep_config import SweepConfig, load_config

    assert load_config("quick").methods == METHODS  # the preset's methods = "paper"
    assert SweepConfig(methods="all").methods == ALL_METHODS
    assert SweepConfig(methods="top_q, shoot").methods == ("top_q", "shoot")


def test_decomposed_relearning_learns_what_relearning_learns_on_the_same_seed(tmp_path):
    """Same seed, same steps: the summed table of decomposed re-learning is re-learning's (to
    rounding), so the two take the same actions throughout and end with the same table.
    """
    modules = tables(3)
    out = {}
    for method in ("relearning", "decomposed_relearning"):
        settings = CoordinationSettings(
            method=method,
            steps=600,
            episode_seconds=10.0,
            eval_every=10**6,
            eval_episodes=1,
            checkpoint_every=10**6,
            epsilon_start=0.5,
        )
        loop = learning_loop(build(method, modules, settings), settings, 0, tmp_path / method)
        loop.run(progress=False)
        out[method] = loop.q
    assert np.allclose(out["relearning"].values, out["decomposed_relearning"].values, atol=1e-12)
    assert np.array_equal(out["relearning"].visits, out["decomposed_relearning"].visits)
