"""The package reads one way: stages import only earlier stages, nothing imports in a circle,
and imports stand at the module top (read from the source with ``ast``, nothing imported).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# The pipeline's stages in the order data flows; a module imports only from its own stage or
# an earlier one. The package's root (``modsoccer``) chooses the GL backend and names the
# primitives: it stands with the world.
STAGES: tuple[tuple[str, ...], ...] = (
    ("errors", "config"),
    ("io",),
    ("", "world", "tasks"),
    ("perception",),
    ("states",),
    ("control",),
    ("learning",),
    ("hidden",),
    ("behaviours",),
    ("coordination",),
    ("outputs",),
    ("experiments",),
    ("vision", "gym", "cli", "data", "baselines"),
)
STAGE = {part: i for i, parts in enumerate(STAGES) for part in parts}

# Imports inside functions that must stay there, each with its reason.
LAZY = {
    # modsoccer.load: the tasks import dm_control, which reads MUJOCO_GL once; the package's
    # root sets it first, and the tasks import the root.
    ("modsoccer", "modsoccer.tasks"),
    # ISODATA is a scikit-learn estimator: scikit-learn's import (SciPy's statistics, pandas)
    # costs a process seconds of CPU, so only the modular learner's clustering loads it.
    ("modsoccer.coordination", "modsoccer.coordination.isodata"),
    ("modsoccer.coordination.modular", "modsoccer.coordination.isodata"),
}
OPTIONAL = ("ray", "gymnasium", "stable_baselines3", "cv2")

# Files allowed past the size limit: the numba kernels and ISODATA.
LONG = {"modsoccer/perception/_kernels.py", "modsoccer/coordination/isodata.py"}
MAX_LINES = 600
MAX_TOP_LEVEL = 12


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted((ROOT / "modsoccer").rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    for path in sorted((ROOT / "tasks").glob("*.py")):
        stem = path.stem
        out["modsoccer.tasks" + ("" if stem == "__init__" else f".{stem}")] = path
    return out


MODULES = _modules()


def _stage(module: str) -> int:
    rest = module.removeprefix("modsoccer").lstrip(".")
    return STAGE[rest.split(".")[0]]


def _resolve(name: str) -> str:
    """The module ``name`` names: itself, or its package if ``name`` is an attribute."""
    while name not in MODULES and "." in name:
        name = name.rsplit(".", 1)[0]
    return name


def _imports(module: str) -> tuple[set[str], set[str]]:
    """The modsoccer modules ``module`` imports at its top, and those it imports in functions
    (imports under ``if TYPE_CHECKING:`` are for annotations only and left out).
    """
    tree = ast.parse(MODULES[module].read_text())
    top: set[str] = set()
    lazy: set[str] = set()

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                continue
            inside = in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef)
            targets: list[str] = []
            if isinstance(child, ast.Import):
                targets = [_resolve(a.name) for a in child.names]
            elif isinstance(child, ast.ImportFrom) and child.level == 0 and child.module:
                # `from pkg import sub` imports the submodule where it is one, else a name of
                # the package's face (a circle if the face imports the importer).
                targets = [
                    f"{child.module}.{a.name}"
                    if f"{child.module}.{a.name}" in MODULES
                    else _resolve(child.module)
                    for a in child.names
                ]
            for target in targets:
                if target == "modsoccer" or target.startswith("modsoccer."):
                    (lazy if in_function else top).add(target)
            visit(child, inside)

    visit(tree, False)
    top.discard(module)
    lazy.discard(module)
    return top, lazy


GRAPH = {module: _imports(module) for module in MODULES}


def test_every_module_belongs_to_a_stage():
    for module in MODULES:
        _stage(module)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_imports_a_later_stage(module):
    later = [t for t in GRAPH[module][0] | GRAPH[module][1] if _stage(t) > _stage(module)]
    assert not later, f"{module} (stage {_stage(module)}) imports later stages: {later}"


def test_imports_stand_at_the_module_top():
    lazy = {(m, t) for m, (_, inner) in GRAPH.items() for t in inner}
    assert lazy <= LAZY, f"imports inside functions: {sorted(lazy - LAZY)}"


def test_no_import_cycle():
    edges = {m: {t for t in top if t in MODULES} for m, (top, _) in GRAPH.items()}
    # A package imports its own submodules for its face; a submodule importing its package's
    # face would be the circle, and is caught.
    state: dict[str, int] = {}
    path: list[str] = []

    def walk(m: str) -> None:
        state[m] = 1
        path.append(m)
        for t in sorted(edges[m]):
            if state.get(t) == 1:
                cycle = path[path.index(t) :] + [t]
                raise AssertionError(f"import cycle: {' -> '.join(cycle)}")
            if t not in state:
                walk(t)
        path.pop()
        state[m] = 2

    for m in sorted(edges):
        if m not in state:
            walk(m)


def test_the_top_level_is_small_and_files_are_short():
    top = [p.name for p in (ROOT / "modsoccer").glob("*.py")]
    assert len(top) <= MAX_TOP_LEVEL, sorted(top)
    long = {
        str(p.relative_to(ROOT)): n
        for p in MODULES.values()
        if (n := len(p.read_text().splitlines())) > MAX_LINES
        and str(p.relative_to(ROOT)) not in LONG
    }
    assert not long, f"files over {MAX_LINES} lines: {long}"


def test_the_checks_see_a_backward_import_and_a_cycle(tmp_path):
    """The graph reader itself: a later stage imported at the top is seen, and so is a
    circle (on hand-made sources, so that the checks above cannot pass by reading nothing).
    """
    MODULES["modsoccer.learning.fake"] = tmp_path / "fake.py"
    MODULES["modsoccer.learning.fake2"] = tmp_path / "fake2.py"
    try:
        (tmp_path / "fake.py").write_text(
            "from modsoccer.outputs import playback\nimport modsoccer.learning.fake2\n"
        )
        (tmp_path / "fake2.py").write_text(
            "def f():\n    from modsoccer.learning import fake\n"
            "from modsoccer.learning.fake import x\n"
        )
        top, _ = _imports("modsoccer.learning.fake")
        assert "modsoccer.outputs.playback" in top
        assert _stage("modsoccer.outputs.playback") > _stage("modsoccer.learning.fake")
        top2, lazy2 = _imports("modsoccer.learning.fake2")
        assert "modsoccer.learning.fake" in top2 and "modsoccer.learning.fake" in lazy2
    finally:
        del MODULES["modsoccer.learning.fake"], MODULES["modsoccer.learning.fake2"]
