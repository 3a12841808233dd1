"""The type stub of the compiled extension (``_ii_core.pyi``) against the module itself."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import pytest
from ii_manip import _ii_core

STUB = Path(__file__).resolve().parents[1] / "python" / "ii_manip" / "_ii_core.pyi"
TREE = ast.parse(STUB.read_text(), filename=str(STUB))

FUNCTIONS = {n.name: n for n in TREE.body if isinstance(n, ast.FunctionDef)}
CONSTANTS = {
    n.target.id: n
    for n in TREE.body
    if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)
}
# Type aliases of the stub (``_Controller = Literal[...]``).
ALIASES = {
    n.targets[0].id: n.value
    for n in TREE.body
    if isinstance(n, ast.Assign) and len(n.targets) == 1 and isinstance(n.targets[0], ast.Name)
}
# The parameters whose names the stub spells out as a Literal, and the lists they must equal.
LITERAL_PARAMETERS = {"controller": _ii_core.CONTROLLERS, "method": _ii_core.METHODS}


def _public(names) -> set[str]:
    return {n for n in names if not n.startswith("_") or n == "__version__"}


def _module_names() -> set[str]:
    return _public(n for n in dir(_ii_core) if not inspect.ismodule(getattr(_ii_core, n)))


def test_stub_and_module_declare_the_same_public_names():
    stub = _public([*FUNCTIONS, *CONSTANTS])
    assert stub == _module_names(), "the stub and the compiled module differ"
    # The private names the stub declares exist too.
    for name in [*FUNCTIONS, *CONSTANTS]:
        assert hasattr(_ii_core, name), name


@pytest.mark.parametrize("name", sorted(FUNCTIONS))
def test_stub_parameters_are_the_functions(name):
    fn = getattr(_ii_core, name)
    assert callable(fn) and fn.__text_signature__ is not None, name
    params = inspect.signature(fn).parameters.values()
    module = [(p.name, p.kind) for p in params]
    args = FUNCTIONS[name].args
    stub = [(a.arg, inspect.Parameter.POSITIONAL_ONLY) for a in args.posonlyargs]
    stub += [(a.arg, inspect.Parameter.POSITIONAL_OR_KEYWORD) for a in args.args]
    stub += [(a.arg, inspect.Parameter.KEYWORD_ONLY) for a in args.kwonlyargs]
    assert stub == module, f"{name}: stub {stub} != {fn.__text_signature__}"


def test_stub_constants_are_module_constants_not_functions():
    for name in CONSTANTS:
        assert not callable(getattr(_ii_core, name)), name


def _literal_names(annotation: ast.expr) -> tuple[str, ...]:
    """The strings of a ``Literal[...]`` annotation, through one alias."""
    if isinstance(annotation, ast.Name) and annotation.id in ALIASES:
        annotation = ALIASES[annotation.id]
    assert isinstance(annotation, ast.Subscript), ast.dump(annotation)
    assert isinstance(annotation.value, ast.Name) and annotation.value.id == "Literal"
    items = annotation.slice
    elts = items.elts if isinstance(items, ast.Tuple) else [items]
    assert all(isinstance(e, ast.Constant) and isinstance(e.value, str) for e in elts)
    return tuple(e.value for e in elts)


def test_literal_names_are_the_modules_lists():
    seen = set()
    for fname, node in FUNCTIONS.items():
        for arg in node.args.args + node.args.kwonlyargs:
            if arg.arg in LITERAL_PARAMETERS:
                names = _literal_names(arg.annotation)
                assert names == tuple(LITERAL_PARAMETERS[arg.arg]), f"{fname}({arg.arg})"
                seen.add(arg.arg)
    assert seen == set(LITERAL_PARAMETERS)
