"""Save and load a learner's state as one ``.npz`` file, atomically, and refuse bad ones.

Format (version :data:`FORMAT_VERSION`): an uncompressed zip of ``.npy`` members, readable by
``numpy.load(path, allow_pickle=False)``. The member ``__meta__`` holds UTF-8 JSON as uint8:

- ``format``: the format version;
- ``spec``: the state-space spec (a JSON object: which spaces, their sizes, ...);
- ``settings``: the learner's settings (a JSON object);
- ``seed``: the run's seed (an int or null); ``steps``: how many steps were done;
- ``rng``: the random generator's state (:func:`rng_state`), or null;
- ``arrays``: the names of the other members (the Q tables, visit counts, ...).

A file is written as ``NAME.partial`` and renamed to ``NAME`` once complete, so a crash never
leaves a partial file under the final name and a failed save keeps the old file. Loading reads
every member and checks the zip's CRCs, so a truncated, zeroed or otherwise damaged file is
refused, as is one whose spec or settings differ from those expected; each refusal is a
one-line :class:`~modsoccer.errors.UsageError` saying what is wrong.
"""

from __future__ import annotations

import dataclasses
import io
import json
import os
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from modsoccer.errors import UsageError
from modsoccer.io.atomic import atomic_path

FORMAT_VERSION = 1
"""The version of the layout above; a file of another version is refused."""

META_KEY = "__meta__"
_EXPECTABLE = ("spec", "settings", "seed")
_ND = "__ndarray__"


@dataclass(frozen=True)
class Checkpoint:
    """A loaded checkpoint."""

    spec: dict[str, Any]
    """The state-space spec it was saved with."""
    settings: dict[str, Any]
    """The settings it was saved with."""
    seed: int | None
    """The run's seed."""
    steps: int
    """How many steps were done when it was saved."""
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    """The arrays saved, by name."""
    rng_state: dict[str, Any] | None = None
    """The generator's state (:func:`rng_state`), or ``None`` if none was saved."""
    version: int = FORMAT_VERSION
    """The format version of the file."""

    def rng(self) -> np.random.Generator:
        """A generator that continues exactly where the saved one stopped.

        Raises:
            UsageError: The checkpoint holds no generator state.

        """
        if self.rng_state is None:
            raise UsageError("this checkpoint holds no random generator state")
        return restore_rng(self.rng_state)


def _encode(value: Any) -> Any:
    """Make numpy values JSON-ready (arrays tagged so :func:`_decode` restores their dtype)."""
    if isinstance(value, np.ndarray):
        return {_ND: value.tolist(), "dtype": value.dtype.str}
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Mapping):
        return {str(k): _encode(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_encode(v) for v in value]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _encode(dataclasses.asdict(value))
    return value


def _decode(value: Any) -> Any:
    if isinstance(value, dict):
        if _ND in value:
            return np.asarray(value[_ND], dtype=np.dtype(value["dtype"]))
        return {k: _decode(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_decode(v) for v in value]
    return value


def _normalise(value: Any) -> Any:
    """``value`` as it reads back from the file's JSON (tuples as lists, numpy as Python)."""
    return json.loads(json.dumps(_encode(value)))


def rng_state(rng: np.random.Generator) -> dict[str, Any]:
    """The complete state of ``rng`` as a JSON-ready dict.

    Holds the bit generator's ``state`` and, where there is one, its ``SeedSequence``, so that
    a restored generator draws the same numbers and also spawns the same children.

    Args:
        rng: The generator.

    Returns:
        ``{"state": ..., "seed_seq": ... or None}``.

    """
    bit_generator = rng.bit_generator
    seed_seq = getattr(bit_generator, "seed_seq", None)
    seq = None
    if isinstance(seed_seq, np.random.SeedSequence):
        seq = {
            "entropy": seed_seq.entropy,
            "spawn_key": list(seed_seq.spawn_key),
            "pool_size": seed_seq.pool_size,
            "n_children_spawned": seed_seq.n_children_spawned,
        }
    return _normalise({"state": bit_generator.state, "seed_seq": seq})


def restore_rng(state: Mapping[str, Any]) -> np.random.Generator:
    """A generator in the state :func:`rng_state` described.

    Args:
        state: The output of :func:`rng_state` (possibly read back from JSON).

    Returns:
        A new generator whose next draws are those the saved one would have made.

    Raises:
        UsageError: The state is malformed or names an unknown bit generator.

    """
    try:
        bg_state = _decode(state["state"])
        name = bg_state["bit_generator"]
        bg_class = getattr(np.random, name, None)
        if not (isinstance(bg_class, type) and issubclass(bg_class, np.random.BitGenerator)):
            raise UsageError(f"unknown random bit generator {name!r} in saved state")
        seq = state.get("seed_seq")
        seed_seq = None
        if seq is not None:
            seed_seq = np.random.SeedSequence(
                seq["entropy"],
                spawn_key=tuple(seq["spawn_key"]),
                pool_size=seq["pool_size"],
                n_children_spawned=seq["n_children_spawned"],
            )
        bit_generator = bg_class(seed_seq)
        bit_generator.state = bg_state
    except (KeyError, TypeError, ValueError) as error:
        if isinstance(error, UsageError):
            raise
        raise UsageError(f"malformed random generator state: {_one_line(error)}") from None
    return np.random.Generator(bit_generator)


def _one_line(value: Any, limit: int = 80) -> str:
    text = " ".join(str(value).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _write_npz(file: io.BufferedIOBase, arrays: Mapping[str, np.ndarray]) -> None:
    """Write ``arrays`` as an npz (what ``np.savez`` does, without pickling or name clashes)."""
    with zipfile.ZipFile(file, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
        for name, array in arrays.items():
            with zf.open(name + ".npy", "w", force_zip64=True) as member:
                np.lib.format.write_array(member, array, allow_pickle=False)


def save_checkpoint(
    path: str | os.PathLike,
    arrays: Mapping[str, Any],
    *,
    spec: Mapping[str, Any],
    settings: Mapping[str, Any],
    seed: int | None = None,
    steps: int = 0,
    rng: np.random.Generator | None = None,
) -> Path:
    """Write a checkpoint to ``path`` through ``path.partial``, replacing any old one.

    Args:
        path: The file to write (conventionally ``*.npz``; no suffix is added).
        arrays: Named arrays, e.g. :meth:`modsoccer.learning.qtable.QTable.to_arrays`. Names
            may contain ``/``; object arrays are refused.
        spec: The state-space spec, a JSON-ready mapping (or a dataclass).
        settings: The learner's settings, a JSON-ready mapping (or a dataclass).
        seed: The run's seed.
        steps: How many steps were done.
        rng: The generator whose state to save, so a resumed run continues bit for bit.

    Returns:
        The final path.

    Raises:
        UsageError: The path cannot be written.
        ValueError: An array name or value cannot be stored.

    """
    packed: dict[str, np.ndarray] = {}
    for name, value in arrays.items():
        if not isinstance(name, str) or not name or name == META_KEY:
            raise ValueError(f"cannot store an array named {name!r}")
        array = np.asarray(value)
        if array.dtype.hasobject:
            raise ValueError(f"cannot store array {name!r}: object arrays need pickling")
        packed[name] = array
    meta = {
        "format": FORMAT_VERSION,
        "spec": _normalise(spec),
        "settings": _normalise(settings),
        "seed": None if seed is None else int(seed),
        "steps": int(steps),
        "rng": None if rng is None else rng_state(rng),
        "arrays": list(packed),
    }
    meta_bytes = np.frombuffer(json.dumps(meta, sort_keys=True).encode(), dtype=np.uint8)
    final = Path(path)
    with atomic_path(final) as partial:
        with open(partial, "wb") as file:
            _write_npz(file, {META_KEY: meta_bytes, **packed})
            file.flush()
            # On disk before the rename, so a power cut cannot leave an empty file in place.
            os.fsync(file.fileno())
    return final


def _first_difference(found: Any, expected: Any, where: str) -> str | None:
    """Where and how ``found`` differs from ``expected``, in words, or ``None`` if equal."""
    if isinstance(found, dict) and isinstance(expected, dict):
        for key in sorted(set(found) | set(expected)):
            here = f"{where}.{key}"
            if key not in found:
                wanted = _one_line(expected[key])
                return f"{here} is missing from the checkpoint ({wanted} expected)"
            if key not in expected:
                return f"{here} is in the checkpoint ({_one_line(found[key])}) but not expected"
            difference = _first_difference(found[key], expected[key], here)
            if difference:
                return difference
        return None
    if isinstance(found, list) and isinstance(expected, list) and len(found) == len(expected):
        for i, (f, e) in enumerate(zip(found, expected, strict=True)):
            difference = _first_difference(f, e, f"{where}[{i}]")
            if difference:
                return difference
        return None
    if type(found) is type(expected) and found == expected:
        return None
    if isinstance(found, int | float) and isinstance(expected, int | float):
        if not isinstance(found, bool) and not isinstance(expected, bool) and found == expected:
            return None
    return (
        f"{where} is {_one_line(json.dumps(found))} in the checkpoint, "
        f"{_one_line(json.dumps(expected))} expected"
    )


def _read(path: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The metadata and arrays of ``path``, or a one-line UsageError saying what is wrong."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise UsageError(f"checkpoint {path} does not exist") from None
    except IsADirectoryError:
        raise UsageError(f"checkpoint {path} is a directory, not a file") from None
    except OSError as error:
        raise UsageError(f"cannot read checkpoint {path}: {error.strerror}") from None
    if not zipfile.is_zipfile(io.BytesIO(data)):
        state = "empty" if not data else "all zeros" if not data.strip(b"\0") else "not a whole npz"
        raise UsageError(f"checkpoint {path} is corrupt or truncated ({state})")
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            bad = zf.testzip()
        if bad is not None:
            raise UsageError(f"checkpoint {path} is corrupt (bad checksum in {bad})")
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            arrays = {name: npz[name] for name in npz.files}
    except UsageError:
        raise
    except Exception as error:  # noqa: BLE001 - whatever a damaged zip makes the parser raise
        raise UsageError(f"checkpoint {path} is corrupt: {_one_line(error)}") from None
    if META_KEY not in arrays:
        raise UsageError(f"checkpoint {path} is not a modsoccer checkpoint (no {META_KEY})")
    try:
        meta = json.loads(arrays.pop(META_KEY).tobytes().decode())
    except (UnicodeDecodeError, ValueError):
        raise UsageError(f"checkpoint {path} is corrupt (unreadable metadata)") from None
    return meta, arrays


def _meta_problem(meta: dict[str, Any], arrays: Mapping[str, np.ndarray]) -> str | None:
    """What is wrong with a version-1 metadata record, or ``None``."""
    types = {"spec": dict, "settings": dict, "steps": int, "arrays": list}
    missing = [key for key in (*types, "seed", "rng") if key not in meta]
    if missing:
        return f"no {', '.join(missing)} in its metadata"
    wrong = [key for key, kind in types.items() if not isinstance(meta[key], kind)]
    if not (meta["seed"] is None or isinstance(meta["seed"], int)):
        wrong.append("seed")
    if not (meta["rng"] is None or isinstance(meta["rng"], dict)):
        wrong.append("rng")
    if wrong:
        return f"malformed {', '.join(wrong)} in its metadata"
    if sorted(map(str, meta["arrays"])) != sorted(arrays):
        return "its arrays differ from its index"
    return None


def load_checkpoint(path: str | os.PathLike, expect: Mapping[str, Any] | None = None) -> Checkpoint:
    """Read a checkpoint, refusing a damaged one or one that does not match ``expect``.

    Args:
        path: The file written by :func:`save_checkpoint`.
        expect: What the checkpoint must hold, by metadata field: any of ``"spec"``,
            ``"settings"`` and ``"seed"``. Values are compared after the same JSON round trip
            as on saving (tuples read as lists), key by key.

    Returns:
        The checkpoint.

    Raises:
        UsageError: The file is missing, not an npz, truncated or damaged, of another format
            version, or differs from ``expect``; the one-line message names the difference
            (for example ``settings.gamma is 0.8 in the checkpoint, 0.9 expected``).

    """
    path = Path(path)
    unknown = set(expect or {}) - set(_EXPECTABLE)
    if unknown:
        raise ValueError(f"expect takes {', '.join(_EXPECTABLE)}; not {', '.join(sorted(unknown))}")
    meta, arrays = _read(path)
    if not isinstance(meta, dict) or "format" not in meta:
        raise UsageError(f"checkpoint {path} is not a modsoccer checkpoint (no format version)")
    if meta["format"] != FORMAT_VERSION:
        raise UsageError(
            f"checkpoint {path} has format version {meta['format']!r}; "
            f"this modsoccer reads version {FORMAT_VERSION}"
        )
    problem = _meta_problem(meta, arrays)
    if problem:
        raise UsageError(f"checkpoint {path} is corrupt ({problem})")
    for key, expected in (expect or {}).items():
        difference = _first_difference(meta[key], _normalise(expected), key)
        if difference:
            raise UsageError(f"checkpoint {path} does not match this run: {difference}")
    return Checkpoint(
        spec=meta["spec"],
        settings=meta["settings"],
        seed=meta["seed"],
        steps=meta["steps"],
        arrays=arrays,
        rng_state=meta["rng"],
        version=meta["format"],
    )
