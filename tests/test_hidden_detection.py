import dataclasses

import numpy as np
import pytest

from modsoccer.errors import UsageError
from modsoccer.hidden import DetectionSettings, detect_hidden, fit_orders, prepare_series
from modsoccer.learning.qtable import QTable

ALPHA = 0.05


def learned_table(rng, n=400, *, alternating=((2, 1),), n_states=4, n_actions=2):
    """A table whose pairs learned from targets: alternating 1, 0 for ``alternating`` pairs (the
    two places an aliased state stands for, visited in turn), independent noise elsewhere."""
    q = QTable(n_states, n_actions, history=300)
    pairs = [(s, a) for s in range(n_states) for a in range(n_actions)]
    for k in range(n):
        for s, a in pairs:
            target = rng.normal(0.5, 0.2)
            if (s, a) in alternating:
                target = float(k % 2) + rng.normal(0.0, 0.2)
            q.update(s, a, target, 0.0, None, ALPHA)
    return q


def test_the_alternating_pair_is_found_and_nothing_else():
    q = learned_table(np.random.default_rng(0))
    (found,) = detect_hidden(q)
    assert found.state == 2 and found.actions == (1,)
    assert sum(found.order) >= 1 and found.orders == (found.order,)
    assert found.found_at == q.updates == 400 * 8
    orders = fit_orders(q)
    assert orders.shape == (4, 2, 2)
    assert (orders.sum(axis=2) == 0).sum() == 7  # every other series is white


def test_fitting_the_values_flags_every_noisy_state():
    # Q_t = (1 - alpha) Q_{t-1} + alpha y_t is an AR(1) of coefficient 0.95 even when the
    # targets y_t are independent: that is why increments are fitted.
    q = learned_table(np.random.default_rng(1), alternating=())
    assert detect_hidden(q) == []
    flagged = detect_hidden(q, DetectionSettings(prepare="values"))
    assert [h.state for h in flagged] == [0, 1, 2, 3]
    assert all(h.order[0] >= 1 for h in flagged)


def test_prepare_series_by_hand():
    values = np.array([0.0, 1.0, 4.0, 9.0, 16.0])  # t^2: increments 1, 3, 5, 7
    np.testing.assert_array_equal(prepare_series(values, "increments"), [1, 3, 5, 7])
    # Less their least-squares line's slope: a constant (select_order removes the mean).
    np.testing.assert_allclose(prepare_series(values, "detrended"), 4.0)
    np.testing.assert_array_equal(prepare_series(values, "values"), values)
    with pytest.raises(UsageError, match="prepare must be"):
        prepare_series(values, "logs")


def test_a_converging_start_is_skipped_not_taken_for_memory():
    # One pair learns a constant target from 0 at a fixed rate: the first updates decay
    # geometrically, an exact AR(1); afterwards the targets are independent noise.
    rng = np.random.default_rng(2)
    q = QTable(1, 1, history=300)
    for _ in range(300):
        q.update(0, 0, 5.0 + rng.normal(0.0, 0.1), 0.0, None, 0.05)
    assert detect_hidden(q, DetectionSettings(skip_visits=0)) != []
    assert detect_hidden(q) == []  # the first 100 visits are not examined


def test_which_values_are_examined():
    q = learned_table(np.random.default_rng(3), n=150)
    orders = fit_orders(q, DetectionSettings(min_length=120))
    assert (orders[..., 0] == -1).all()  # 150 - 100 skipped < 120
    orders = fit_orders(q, DetectionSettings(skip_visits=0, min_length=120))
    assert (orders[..., 0] >= 0).all()
    # Only values recorded after update 600 of 1200: 75 a pair, too few.
    assert (fit_orders(q, DetectionSettings(skip_visits=0), since=600)[..., 0] == -1).all()
    assert (fit_orders(q, states=[1])[[0, 2, 3]] == -1).all()
    # A pair whose value no longer moves is converged, not hidden.
    converged = QTable.from_values([[1.0, 0.0]], history=300)
    for k in range(300):
        converged.update(0, 0, 1.0, 0.0, None, 0.1)
        converged.update(0, 1, 1e-10 * (k % 2), 0.0, None, 0.1)  # moves by less than 1e-9
    assert (fit_orders(converged, DetectionSettings(skip_visits=0)) == -1).all()


def test_a_higher_threshold_needs_a_higher_order():
    q = learned_table(np.random.default_rng(0))
    (found,) = detect_hidden(q)
    above = dataclasses.replace(DetectionSettings(), min_order=sum(found.order) + 1)
    assert detect_hidden(q, above) == []


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"criterion": "hqic"}, "criterion must be one of"),
        ({"estimator": "exact"}, "estimator must be one of"),
        ({"min_order": 0}, "min_order must be in"),
        ({"max_order": 2, "min_order": 5}, "min_order must be in"),
        ({"prepare": "logs"}, "prepare must be one of"),
        ({"min_length": 20}, "min_length must be"),
        ({"window": 50}, "window must be"),
        ({"skip_visits": -1}, "skip_visits"),
        ({"alpha": 1.5}, "alpha must be"),
    ],
)
def test_bad_settings_are_refused(kwargs, message):
    with pytest.raises(UsageError, match=message):
        DetectionSettings(**kwargs)


def test_a_table_without_history_is_refused():
    with pytest.raises(UsageError, match="records no history"):
        detect_hidden(QTable(3, 2))
    with pytest.raises(UsageError, match="fewer than"):
        detect_hidden(QTable(3, 2, history=50))
    with pytest.raises(UsageError, match="states must be in"):
        detect_hidden(QTable(3, 2, history=300), states=[3])
