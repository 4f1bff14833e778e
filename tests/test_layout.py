"""The layout of testbed/ and observer/ (docs/architecture.md): arrows one way, no cycles,
small pieces.

Every ``import`` under ``testbed/`` is read with :mod:`ast` (module level, inside
functions, under ``TYPE_CHECKING``: each one is an arrow) and checked against
:data:`LAYERS`, the order of docs/architecture.md: a module may import its own package and
the packages below it, never one above. The module graphs of ``testbed/`` and of
``observer/`` have no cycle, and ``observer/`` imports neither MuJoCo nor the testbed. No
module of ``testbed/`` or ``observer/`` has more than 400 lines, and no function of
``testbed/``, ``observer/``, ``tests/`` or ``benchmarks/`` more than 60 lines besides its
docstring.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from conftest_helpers import REPO

ROOT = REPO
TESTBED = ROOT / "testbed"
OBSERVER = ROOT / "observer"

#: The packages of testbed/, lowest first (docs/architecture.md). ``base`` is the
#: top-level modules (errors, typed_json, outdir); ``testbed/__main__.py`` is the console
#: entry and sits with ``cli``. A package not listed fails :func:`test_every_package_has_a_layer`.
LAYERS = ("base", "robot", "scenario", "plant", "estimators", "diagnosis", "control", "run",
          "recording", "report", "sweep", "cli")

#: Packages that sit beside ``sweep`` (they may import sweep and below; cli may import them).
BESIDE_SWEEP = ("tune", "calibrate", "benchmark")

MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 60


def _rank(package: str) -> float:
    if package in BESIDE_SWEEP:
        return LAYERS.index("sweep") + 0.5
    return LAYERS.index(package)


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _package(module: str) -> str:
    """``testbed.run.build`` -> ``run``; ``testbed.errors`` -> ``base``."""
    parts = module.split(".")
    if len(parts) == 1:
        return "base"
    if parts[1] == "__main__":
        return "cli"
    if (TESTBED / parts[1]).is_dir():
        return parts[1]
    return "base"


MODULES = {_module_name(p): p for p in sorted(TESTBED.rglob("*.py"))}
OBSERVER_MODULES = {_module_name(p): p for p in sorted(OBSERVER.rglob("*.py"))}


def _is_module(name: str) -> bool:
    return name in MODULES or name in OBSERVER_MODULES


def all_imports(path: Path, source: str | None = None) -> list[tuple[int, str]]:
    """``(line, name)`` of everything ``path`` imports, wherever the import is.

    ``from testbed.cli import run`` names the module ``testbed.cli.run`` when that is a
    module of the repository, else the package ``testbed.cli``; relative imports are
    resolved. ``source`` stands for the file's text when given.
    """
    own = _module_name(path)
    here = own if path.name == "__init__.py" else own.rpartition(".")[0]
    found = []
    text = path.read_text() if source is None else source
    for node in ast.walk(ast.parse(text, filename=str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = here.split(".")[: len(here.split(".")) - (node.level - 1)]
                base = ".".join([*anchor, *([base] if base else [])])
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                found.append((node.lineno, sub if _is_module(sub) else base))
    return found


def imports_of(path: Path, source: str | None = None, root: str = "testbed"
               ) -> list[tuple[int, str]]:
    """``(line, module)`` of every module of the package ``root`` that ``path`` imports
    (:func:`all_imports`)."""
    return [(line, m) for line, m in all_imports(path, source) if m.split(".")[0] == root]


def _graph(modules: dict[str, Path], root: str) -> dict[str, set[str]]:
    return {name: {m for _, m in imports_of(path, root=root) if m != name}
            for name, path in modules.items()}


def test_the_walker_sees_every_kind_of_import():
    """The checks below can fail: the walker finds lazy, typing-only and relative imports."""
    source = ("from __future__ import annotations\nfrom typing import TYPE_CHECKING\n"
              "import testbed.errors\nfrom testbed.cli import run\nfrom . import perturb\n"
              "if TYPE_CHECKING:\n    from testbed.run.record import RunRecord\n"
              "def f():\n    from testbed.report import write_report\n")
    got = {m for _, m in imports_of(TESTBED / "plant" / "signals.py", source)}
    assert got == {"testbed.errors", "testbed.cli.run", "testbed.plant.perturb",
                   "testbed.run.record", "testbed.report"}
    assert _rank(_package("testbed.cli.run")) > _rank(_package("testbed.plant.perturb"))


def test_every_package_has_a_layer():
    unknown = {_package(m) for m in MODULES} - set(LAYERS) - set(BESIDE_SWEEP)
    assert not unknown, (f"testbed packages {sorted(unknown)} are not in the layout: add them to "
                         "LAYERS in tests/test_layout.py and to docs/architecture.md")


@pytest.mark.parametrize("name", sorted(MODULES))
def test_imports_point_down_the_layers(name):
    path = MODULES[name]
    mine = _package(name)
    against = [f"{path.relative_to(ROOT)}:{line}: {mine} imports {_package(target)} ({target})"
               for line, target in imports_of(path)
               if _package(target) != mine and _rank(_package(target)) > _rank(mine)]
    assert not against, ("imports against the layers (docs/architecture.md):\n"
                         + "\n".join(against))


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a list of modules (first repeated last), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return [*stack[stack.index(nxt):], nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for start in sorted(graph):
        if start not in state and (found := visit(start)):
            return found
    return None


def test_the_cycle_finder_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None


@pytest.mark.parametrize("root", ["testbed", "observer"])
def test_no_import_cycle(root):
    cycle = _cycle(_graph(MODULES if root == "testbed" else OBSERVER_MODULES, root))
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


#: What the mathematics must never import (docs/architecture.md).
OBSERVER_FORBIDDEN = ("mujoco", "testbed")


def test_the_walker_sees_an_observer_import_of_mujoco():
    source = "import numpy\ndef f():\n    import mujoco.viewer\nfrom testbed.run import x\n"
    got = {m.split(".")[0] for _, m in all_imports(OBSERVER / "model.py", source)}
    assert got & set(OBSERVER_FORBIDDEN) == {"mujoco", "testbed"}


@pytest.mark.parametrize("name", sorted(OBSERVER_MODULES))
def test_observer_imports_no_mujoco_and_no_testbed(name):
    path = OBSERVER_MODULES[name]
    bad = [f"{path.relative_to(ROOT)}:{line}: imports {m}" for line, m in all_imports(path)
           if m.split(".")[0] in OBSERVER_FORBIDDEN]
    assert not bad, "observer/ is plain mathematics:\n" + "\n".join(bad)


@pytest.mark.parametrize("name", sorted([*MODULES, *OBSERVER_MODULES]))
def test_module_length(name):
    path = MODULES.get(name) or OBSERVER_MODULES[name]
    lines = path.read_text().count("\n")
    assert lines <= MAX_MODULE_LINES, (f"{path.relative_to(ROOT)}: {lines} lines, at "
                                       f"most {MAX_MODULE_LINES}: split it by what it does")


def function_lengths(path: Path) -> list[tuple[str, int, int]]:
    """``(name, line, length)`` of every function, its docstring not counted."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            first = node.body[0]
            doc = (first.end_lineno - first.lineno + 1
                   if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
                   and isinstance(first.value.value, str) else 0)
            out.append((node.name, node.lineno, node.end_lineno - node.lineno + 1 - doc))
    return out


def test_function_length():
    files = [*TESTBED.rglob("*.py"), *OBSERVER.rglob("*.py"), *(ROOT / "tests").rglob("*.py"),
             *(ROOT / "benchmarks").rglob("*.py")]
    long = [f"{p.relative_to(ROOT)}:{line}: {name} has {n} lines"
            for p in sorted(files) for name, line, n in function_lengths(p)
            if n > MAX_FUNCTION_LINES]
    assert not long, (f"functions over {MAX_FUNCTION_LINES} lines (docstring aside):\n"
                      + "\n".join(long))


def test_function_length_counts_code_not_docstrings(tmp_path):
    body = "".join(f"    x{i} = {i}\n" for i in range(61))
    path = tmp_path / "long.py"
    path.write_text(f'def f():\n    """Doc\n\n    more.\n    """\n{body}')
    assert function_lengths(path) == [("f", 1, 62)]
