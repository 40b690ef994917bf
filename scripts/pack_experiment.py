"""Copy a `modsoccer reproduce` experiment folder for the record (``docs/paper_preset``), or
back out of it to go on with it, leaving out only what no rerun and no report reads.

A rerun reads a finished method back from its ``evaluation.json``, and the report reads the
learners' ``curve.csv`` and ``run.json``; the figures that draw tables (``fig7.png``,
``actions.png``) read seed 0's. So for every seed but 0, a method folder that holds its
``evaluation.json`` is copied without its tables (``checkpoint.npz``, ``best.npz``), and
every run folder without its ``curve.png`` (drawn again from ``curve.csv``). Everything a job
still in progress needs (its checkpoint) is kept, and so are the module runs, which every
method of their seed reads: the copy resumes to the tables the original would give.

    .venv/bin/python scripts/pack_experiment.py /work/runs/paper docs/paper_preset
    .venv/bin/python scripts/pack_experiment.py docs/paper_preset /work/runs/paper  # go on
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from modsoccer.coordination.runs import EVALUATION
from modsoccer.io.atomic import PARTIAL_SUFFIX, atomic_path
from modsoccer.learning.runfolder import BEST, CHECKPOINT, CURVE_PNG

TABLES = (CHECKPOINT, BEST)


def dropped(relative: Path, source: Path) -> bool:
    """Whether the file ``relative`` (to the experiment folder ``source``) is left out."""
    parts = relative.parts
    if not parts[0].startswith("seed") or parts[0] == "seed0":
        return False  # seed 0, and the experiment's own files
    if parts[-1] == CURVE_PNG:
        return True  # drawn again from curve.csv at a run's next save
    finished = len(parts) == 3 and (source / parts[0] / parts[1] / EVALUATION).is_file()
    return finished and parts[2] in TABLES


def pack(source: Path, target: Path) -> tuple[int, int]:
    """Copy ``source`` into ``target`` (created or updated), files written whole or not at
    all; returns how many files were copied and left out.
    """
    copied = left_out = 0
    for path in sorted(p for p in source.rglob("*") if p.is_file()):
        relative = path.relative_to(source)
        if dropped(relative, source) or path.name.endswith(PARTIAL_SUFFIX):
            left_out += 1
            continue
        destination = target / relative
        destination.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(destination) as tmp:
            shutil.copy2(path, tmp)
        copied += 1
    return copied, left_out


def main() -> None:
    """Entry point: ``pack_experiment.py SOURCE TARGET``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("source", type=Path, help="the experiment folder")
    parser.add_argument("target", type=Path, help="where its copy goes")
    args = parser.parse_args()
    if not (args.source / "settings.json").is_file():
        parser.error(f"{args.source} holds no experiment (no settings.json)")
    copied, left_out = pack(args.source, args.target)
    print(f"{copied} files copied to {args.target}, {left_out} left out")


if __name__ == "__main__":
    main()
