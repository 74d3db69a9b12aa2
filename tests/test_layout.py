"""The package's layout: imports go down the stages, modules stay small.

The layers are read from the map at the top of ``qubegen/__init__.py`` (one
line per subpackage, lowest first), so the map and the code cannot drift
apart: a subpackage missing from the map, an import of a higher layer, or a
module over 400 lines fails here.
"""
import ast
import re
from pathlib import Path

import qubegen

PACKAGE = Path(qubegen.__file__).parent
#: Modules every layer may import: the exception hierarchy and the file writer.
BASE = ("errors", "fileio", "png")
#: Modules above every subpackage.
TOP = ("pipeline", "commands", "commands_codegen", "commands_simulate", "commands_verify",
       "commands_identify", "cli", "cli_values", "__main__", "__init__")
MAX_LINES = 400


def layers_from_map():
    """The subpackages in the order the map in ``qubegen/__init__.py`` lists them."""
    doc = qubegen.__doc__
    return tuple(re.findall(r"^``qubegen\.(\w+)``  ", doc, re.M))


def owner(module_path):
    """The layer a module file belongs to: its subpackage, or its own name at top level."""
    parts = module_path.relative_to(PACKAGE).with_suffix("").parts
    return parts[0]


def imported_layers(tree, here):
    """The top-level names under ``qubegen`` that a module imports."""
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = node.module.split(".")
            if names[0] == "qubegen":
                if len(names) > 1:
                    yield names[1]
                else:
                    yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level:
            raise AssertionError(f"{here}: relative import (write qubegen.X)")
        elif isinstance(node, ast.Import):
            for alias in node.names:
                names = alias.name.split(".")
                if names[0] == "qubegen" and len(names) > 1:
                    yield names[1]


def test_the_map_names_every_subpackage_once():
    layers = layers_from_map()
    on_disk = sorted(p.name for p in PACKAGE.iterdir()
                     if p.is_dir() and (p / "__init__.py").exists())
    assert sorted(layers) == on_disk
    assert len(set(layers)) == len(layers)


def test_no_module_imports_a_higher_layer():
    layers = layers_from_map()
    rank = {name: i for i, name in enumerate(layers)}
    rank.update({name: -1 for name in BASE})
    rank.update({name: len(layers) for name in TOP})
    upward = []
    for path in sorted(PACKAGE.rglob("*.py")):
        here = owner(path)
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for target in imported_layers(tree, path):
            if target not in rank:
                upward.append(f"{path.relative_to(PACKAGE)} imports unknown qubegen.{target}")
            elif rank[target] > rank[here]:
                upward.append(f"{path.relative_to(PACKAGE)} ({here}) imports qubegen.{target}")
    assert not upward, "\n".join(upward)


def test_the_import_checker_catches_an_upward_import():
    tree = ast.parse("from qubegen.sim.simulate import simulate\nimport qubegen.report.figures\n")
    assert list(imported_layers(tree, "x.py")) == ["sim", "report"]


def test_no_module_is_over_400_lines():
    long = {str(p.relative_to(PACKAGE)): n for p in PACKAGE.rglob("*.py")
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_LINES}
    assert not long


def test_cli_lines_fit_in_100_characters():
    wide = [i for i, line in enumerate((PACKAGE / "cli.py").read_text().splitlines(), 1)
            if len(line) > 100]
    assert not wide, f"cli.py lines over 100 characters: {wide}"


def test_every_public_name_resolves_and_is_documented():
    for name in qubegen.__all__:
        value = getattr(qubegen, name)
        if callable(value):
            assert value.__doc__, name
    assert "design" not in qubegen.__all__  # qubegen.design is the subpackage


def _code_lines(function):
    """Lines of a function's body after its docstring."""
    body = function.body
    has_doc = (isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
               and isinstance(body[0].value.value, str))
    first = body[1] if has_doc and len(body) > 1 else body[0]
    return function.end_lineno - first.lineno + 1


def test_no_function_over_60_lines_without_a_reason():
    """A longer function says why in a ``# Long because ...`` comment inside it."""
    long = []
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        lines = text.splitlines()
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and \
                    _code_lines(node) > 60:
                body = lines[node.lineno - 1:node.end_lineno]
                if not any(line.strip().startswith("# Long because") for line in body):
                    long.append(f"{path.relative_to(PACKAGE)}:{node.name} ({_code_lines(node)})")
    assert not long
