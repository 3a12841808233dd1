"""The layout of the package: relative imports only, an import graph without circles (every
import, those inside functions included), and no file over 400 lines; every file of the
core's integration tests compiled into their one test binary; and every script,
benchmark, example and figure that the README, the Makefile and the docs name is in the
repository.

Every module under ``python/ii_manip`` is parsed with ``ast``; nothing is imported.
"""

from __future__ import annotations

import ast
import functools
import re
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "python" / "ii_manip"
NAME = "ii_manip"
#: The modules that may import the package by its name: the entry points of ``import ii_manip``
#: and ``python -m ii_manip``.
ENTRY_POINTS = {"ii_manip", "ii_manip.__main__"}
MAX_LINES = 400


def _module_name(path: Path) -> str:
    parts = [NAME, *path.relative_to(PACKAGE).with_suffix("").parts]
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}
#: The compiled extension's modules (known by their stubs): leaves of the graph.
COMPILED = {_module_name(p) for p in PACKAGE.rglob("*.pyi")}


def _is_package(name: str) -> bool:
    return MODULES[name].name == "__init__.py"


def _absolute(module: str, node: ast.ImportFrom) -> str:
    """The absolute name of what `node` (in `module`) imports from."""
    if node.level == 0:
        return node.module or ""
    base = module.split(".")
    if not _is_package(module):
        base.pop()
    base = base[: len(base) - (node.level - 1)]
    return ".".join([*base, *([node.module] if node.module else [])])


@functools.cache
def _imports(module: str) -> list[tuple[int, str, bool]]:
    """(line, imported module, written absolutely) of every import in `module`, function
    bodies included; ``from package import name`` counts as an import of the submodule
    ``package.name`` when there is one."""
    tree = ast.parse(MODULES[module].read_text(), filename=str(MODULES[module]))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name, True) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            target = _absolute(module, node)
            known = MODULES.keys() | COMPILED
            subs = [f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in known]
            found += [(node.lineno, t, node.level == 0) for t in subs or [target]]
    return found


def _graph() -> dict[str, set[str]]:
    """Module -> the package's modules it imports."""
    return {m: {t for _, t, _ in _imports(m) if t in MODULES and t != m} for m in MODULES}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One circle of `graph` as a path that ends where it starts, or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return [*path[path.index(nxt) :], nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        path.pop()
        state[node] = 2
        return None

    for start in sorted(graph):
        if start not in state:
            found = visit(start)
            if found:
                return found
    return None


def test_the_package_is_found():
    assert {"ii_manip", "ii_manip.cli", "ii_manip.studies", "ii_manip.sweep"} <= set(MODULES)


def test_no_module_imports_the_package_by_name():
    offenders = [
        f"{MODULES[m].relative_to(PACKAGE.parent)}:{line}: {target}"
        for m in MODULES
        if m not in ENTRY_POINTS
        for line, target, absolute in _imports(m)
        if absolute and (target == NAME or target.startswith(NAME + "."))
    ]
    assert not offenders, "import the package's modules relatively:\n" + "\n".join(offenders)


def test_the_import_graph_has_no_circle():
    cycle = _cycle(_graph())
    assert cycle is None, "import circle: " + " -> ".join(cycle or [])


def test_the_cycle_finder_finds_a_circle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_nothing_outside_the_command_line_imports_it():
    offenders = [
        f"{m} imports {t}"
        for m, targets in _graph().items()
        if not (m == "ii_manip.cli" or m.startswith("ii_manip.cli.") or m in ENTRY_POINTS)
        for t in targets
        if t == "ii_manip.cli" or t.startswith("ii_manip.cli.")
    ]
    assert not offenders, "\n".join(offenders)


def test_matplotlib_is_imported_only_under_plotting():
    offenders = [
        f"{m}:{line}"
        for m in MODULES
        if not m.startswith("ii_manip.plotting")
        for line, target, _ in _imports(m)
        if target.split(".")[0] == "matplotlib"
    ]
    assert not offenders, "\n".join(offenders)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_file_is_over_the_limit(module):
    lines = len(MODULES[module].read_text().splitlines())
    assert lines <= MAX_LINES, f"{MODULES[module].relative_to(PACKAGE.parent)}: {lines} lines"


def test_every_core_test_file_is_in_the_test_binary():
    # The core's integration tests are one binary (autotests = false): a file that
    # tests/suite.rs does not declare as a module would never be compiled nor run.
    tests = PACKAGE.parents[1] / "crates" / "ii_core" / "tests"
    declared = {
        line.removeprefix("mod ").removesuffix(";").strip()
        for line in (tests / "suite.rs").read_text().splitlines()
        if line.startswith("mod ")
    }
    files = {p.stem for p in tests.glob("*.rs")} - {"suite"}
    assert declared == files


#: Where the repository's commands and figures are named: what a reader runs or looks at.
NAMING = ["README.md", "Makefile", "scripts/make_figures.sh", "docs/*.md", "benches/*.md"]
#: A named script, benchmark, example or figure: ``scripts/x.py``, ``docs/y.png``, ...
NAMED_FILE = re.compile(r"(?<![\w.])((?:scripts|benches|examples|docs)/[\w./-]+\.(?:py|sh|png))")


def test_every_script_and_figure_the_docs_name_exists():
    root = PACKAGE.parents[1]
    missing = [
        f"{source.relative_to(root)}: {name}"
        for pattern in NAMING
        for source in sorted(root.glob(pattern))
        for name in NAMED_FILE.findall(source.read_text())
        if not (root / name).is_file()
    ]
    assert not missing, "\n".join(missing)
