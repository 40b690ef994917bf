import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from modsoccer.errors import UsageError
from modsoccer.learning import checkpoint as ckpt
from modsoccer.learning.checkpoint import load_checkpoint, restore_rng, rng_state, save_checkpoint
from modsoccer.learning.exploration import LinearDecay, epsilon_greedy
from modsoccer.learning.qtable import QTable
from modsoccer.learning.td import discount_for

SPEC = {"name": "chain", "n": 5, "actions": ["left", "right"]}
SETTINGS = {"gamma": 0.9, "alpha": 0.3, "epsilon": [1.0, 0.05, 400], "mode": "per_action"}
EPSILON = LinearDecay(1.0, 0.05, 400)


def train(table, rng, s, start, stop):
    """Steps start..stop of Q-learning on a 5-state chain (goal 4, reward 1), epsilon decaying."""
    for step in range(start, stop):
        a = epsilon_greedy(table.values[s], EPSILON(step), rng)
        s_next = s + 1 if a == 1 else max(s - 1, 0)
        done = s_next == 4
        discount = discount_for(1, 0.9, terminal=done)
        table.update(s, a, float(done), discount, None if done else s_next, 0.3)
        s = int(rng.integers(4)) if done else s_next
    return s


def save(path, table=None, **kw):
    table = table or QTable(5, 2)
    args = dict(spec=SPEC, settings=SETTINGS, seed=3, steps=0)
    args.update(kw)
    return save_checkpoint(path, table.to_arrays(), **args)


def test_round_trip(tmp_path):
    rng = np.random.default_rng(11)
    table = QTable(5, 2, history=8)
    train(table, rng, 0, 0, 100)
    spec = {**SPEC, "shape": (5, 2), "n": np.int64(5)}  # tuples and numpy scalars are fine
    path = save_checkpoint(
        tmp_path / "run.npz",
        {**table.to_arrays(), "extra/s": np.int64(2)},
        spec=spec,
        settings=SETTINGS,
        seed=11,
        steps=100,
        rng=rng,
    )
    assert path == tmp_path / "run.npz"
    loaded = load_checkpoint(path, expect={"spec": spec, "settings": SETTINGS, "seed": 11})
    assert loaded.spec == {**SPEC, "shape": [5, 2]}
    assert loaded.settings == SETTINGS and loaded.seed == 11 and loaded.steps == 100
    assert loaded.version == ckpt.FORMAT_VERSION
    assert int(loaded.arrays["extra/s"]) == 2
    copy = QTable.from_arrays(loaded.arrays)
    np.testing.assert_array_equal(copy.values, table.values)
    np.testing.assert_array_equal(copy.visits, table.visits)
    np.testing.assert_array_equal(copy.history(0, 1)[1], table.history(0, 1)[1])
    np.testing.assert_array_equal(loaded.rng().random(5), rng.random(5))
    # Plain numpy reads it without pickling.
    with np.load(path, allow_pickle=False) as npz:
        assert json.loads(npz["__meta__"].tobytes())["format"] == ckpt.FORMAT_VERSION


@pytest.mark.parametrize("bit_generator", ["PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64"])
def test_rng_state_restores_draws_and_spawns(bit_generator):
    rng = np.random.Generator(getattr(np.random, bit_generator)(np.random.SeedSequence(5)))
    rng.random(3)
    rng.normal()
    state = json.loads(json.dumps(rng_state(rng)))  # survives JSON
    again = restore_rng(state)
    np.testing.assert_array_equal(again.random(10), rng.random(10))
    np.testing.assert_array_equal(again.integers(0, 100, 10), rng.integers(0, 100, 10))
    np.testing.assert_array_equal(again.spawn(1)[0].random(3), rng.spawn(1)[0].random(3))


def test_resumed_run_matches_uninterrupted(tmp_path):
    # Uninterrupted: 800 steps from seed 0.
    rng = np.random.default_rng(0)
    whole = QTable(5, 2, history=16)
    train(whole, rng, 0, 0, 800)

    # Interrupted mid-episode at step 437, saved, reloaded into fresh objects, resumed.
    rng = np.random.default_rng(0)
    first = QTable(5, 2, history=16)
    s = train(first, rng, 0, 0, 437)
    arrays = {**first.to_arrays(), "loop/s": np.int64(s)}
    save_checkpoint(
        tmp_path / "half.npz", arrays, spec=SPEC, settings=SETTINGS, seed=0, steps=437, rng=rng
    )
    del first, rng
    loaded = load_checkpoint(tmp_path / "half.npz", expect={"spec": SPEC, "settings": SETTINGS})
    resumed = QTable.from_arrays(loaded.arrays)
    train(resumed, loaded.rng(), int(loaded.arrays["loop/s"]), loaded.steps, 800)

    assert np.array_equal(resumed.values, whole.values)
    assert np.array_equal(resumed.visits, whole.visits)
    assert resumed.updates == whole.updates == 800
    assert np.array_equal(resumed.history(2, 1)[1], whole.history(2, 1)[1])


def test_no_partial_left_and_overwrite(tmp_path):
    save(tmp_path / "a.npz", steps=1)
    save(tmp_path / "a.npz", steps=2)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.npz"]
    assert load_checkpoint(tmp_path / "a.npz").steps == 2


def test_failed_save_keeps_the_old_file(tmp_path, monkeypatch):
    path = save(tmp_path / "a.npz", steps=1)
    before = path.read_bytes()

    def broken(file, arrays):
        file.write(b"PK\x03\x04 half a zip")
        raise OSError("disk full")

    monkeypatch.setattr(ckpt, "_write_npz", broken)
    with pytest.raises(OSError, match="disk full"):
        save(path, steps=2)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.npz"]
    assert load_checkpoint(path).steps == 1


def test_save_refusals(tmp_path):
    with pytest.raises(UsageError, match="does not exist"):
        save(tmp_path / "missing" / "a.npz")
    with pytest.raises(ValueError, match="object"):
        save_checkpoint(
            tmp_path / "a.npz", {"x": np.array([{}], dtype=object)}, spec={}, settings={}
        )
    with pytest.raises(ValueError):
        save_checkpoint(tmp_path / "a.npz", {"__meta__": np.zeros(1)}, spec={}, settings={})
    assert not any(tmp_path.iterdir())


def damage(path, how):
    data = path.read_bytes()
    if how == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif how == "zeroed":
        path.write_bytes(bytes(len(data)))
    elif how == "empty":
        path.write_bytes(b"")
    elif how == "text":
        path.write_text("not a checkpoint\n")
    elif how == "bit flip":
        # A byte inside the Q values (well past the metadata member at the start).
        i = len(data) // 2
        path.write_bytes(data[:i] + bytes([data[i] ^ 0xFF]) + data[i + 1 :])
    elif how == "plain npz":
        np.savez(path.with_suffix(""), q=np.zeros(3))  # numpy appends .npz
    elif how == "newer format":
        meta = dict(np.load(path))
        info = json.loads(meta.pop("__meta__").tobytes())
        info["format"] = 99
        raw = np.frombuffer(json.dumps(info).encode(), np.uint8)
        np.savez(path.with_suffix(""), __meta__=raw, **meta)


@pytest.mark.parametrize(
    ("how", "words"),
    [
        ("truncated", "corrupt"),
        ("zeroed", "all zeros"),
        ("empty", "empty"),
        ("text", "not a whole npz"),
        ("bit flip", "corrupt"),
        ("plain npz", "not a modsoccer checkpoint"),
        ("newer format", "format version 99"),
    ],
)
def test_damaged_file_is_refused(tmp_path, how, words):
    table = QTable(50, 7)
    table.values[...] = np.random.default_rng(0).random((50, 7))
    path = save(tmp_path / "a.npz", table)
    damage(path, how)
    with pytest.raises(UsageError, match=words) as info:
        load_checkpoint(path)
    message = str(info.value)
    assert "\n" not in message and str(path) in message


def test_missing_file_is_refused(tmp_path):
    with pytest.raises(UsageError, match="does not exist"):
        load_checkpoint(tmp_path / "nope.npz")
    with pytest.raises(UsageError, match="directory"):
        load_checkpoint(tmp_path)


@pytest.mark.parametrize(
    ("expect", "words"),
    [
        ({"spec": {**SPEC, "n": 6}}, "spec.n is 5 in the checkpoint, 6 expected"),
        ({"settings": {**SETTINGS, "gamma": 0.8}}, "settings.gamma is 0.9 in the checkpoint, 0.8"),
        ({"settings": {**SETTINGS, "epsilon": [1.0, 0.1, 400]}}, r"settings.epsilon\[1\] is 0.05"),
        ({"settings": {**SETTINGS, "lem": True}}, "settings.lem is missing from the checkpoint"),
        ({"settings": {"gamma": 0.9}}, "settings.alpha is in the checkpoint"),
        ({"spec": {**SPEC, "actions": ["left"]}}, "spec.actions is"),
        ({"seed": 4}, "seed is 3 in the checkpoint, 4 expected"),
    ],
)
def test_mismatched_checkpoint_is_refused(tmp_path, expect, words):
    path = save(tmp_path / "a.npz")
    with pytest.raises(UsageError, match=words) as info:
        load_checkpoint(path, expect=expect)
    assert "\n" not in str(info.value) and "does not match" in str(info.value)


def test_expect_accepts_equal_values_and_refuses_unknown_fields(tmp_path):
    path = save(tmp_path / "a.npz")
    # A tuple where a list was saved, an int where a float was: equal after the JSON round trip.
    settings = {**SETTINGS, "epsilon": (1, 0.05, 400)}
    assert load_checkpoint(path, expect={"settings": settings, "spec": SPEC}).seed == 3
    with pytest.raises(ValueError, match="expect takes"):
        load_checkpoint(path, expect={"colour": "red"})


@settings(max_examples=150, deadline=None)
@given(data=st.data())
def test_any_damage_is_refused_or_harmless(tmp_path_factory, data):
    # Whatever byte is changed or wherever the file is cut, loading either gives back the same
    # values (the byte was one the zip does not check, e.g. a timestamp) or a UsageError.
    path = tmp_path_factory.mktemp("damage") / "a.npz"
    table = QTable(6, 3)
    table.values[...] = np.arange(18.0).reshape(6, 3)
    raw = save(path, table).read_bytes()
    if data.draw(st.booleans(), label="truncate"):
        damaged = raw[: data.draw(st.integers(0, len(raw) - 1), label="length")]
    else:
        i = data.draw(st.integers(0, len(raw) - 1), label="offset")
        damaged = (
            raw[:i] + bytes([raw[i] ^ data.draw(st.integers(1, 255), label="xor")]) + raw[i + 1 :]
        )
    path.write_bytes(damaged)
    try:
        loaded = load_checkpoint(path, expect={"spec": SPEC, "settings": SETTINGS})
    except UsageError as error:
        assert "\n" not in str(error)
    else:
        np.testing.assert_array_equal(QTable.from_arrays(loaded.arrays).values, table.values)
