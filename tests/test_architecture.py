"""The package's layering: no import circle and no private name borrowed across modules.

Every module under ``src/pneusid`` is parsed with :mod:`ast` (nothing is imported), and
an import graph is built from its module-level *and* in-function imports: an import
hidden inside a function still ties the two modules together, it only defers the
failure to the first call. Left out, on purpose:

- the command line (``pneusid.cli``), whose imports inside the command functions are
  there for start-up time, as an importer (a library module importing it is still an
  arrow, into a module with none out, and ``test_the_library_does_not_import_the_cli``
  refuses it);
- imports under ``if TYPE_CHECKING:``, which never run, and under
  ``if __name__ == "__main__":``, which run only when the module is a script (an entry
  point, as a ``__main__`` module is);
- imports inside a package's module-level ``__getattr__`` (a lazy namespace: it runs
  on attribute access, after every module is loaded).

Importing ``a.b.c`` from outside ``a.b`` also runs ``a/b/__init__.py``, so that counts
as an arrow to ``a.b`` too.

A private name (``_x``) belongs to its module, or to its subpackage: it may be imported
(or read as ``module._x``) only by a module of the same subpackage below ``pneusid``
(``pneusid.rig.batch`` from ``pneusid.rig.physics``). Importing a public name from a
private module (``from pneusid._files import atomic_write``), or a private module
itself, is fine.

An import inside a function (any module, ours or not) is for start-up time or a heavy
optional dependency, never to dodge a circle, and it says why in a comment on its line
or on the line above its group of imports.

The detector is tested on small synthetic packages written to ``tmp_path``, so that
the two checks on the real package are known to be able to fail.
"""

from __future__ import annotations

import ast
import textwrap
from dataclasses import dataclass
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"

#: Left out of the graph as importers (see the module docstring).
EXCLUDED_PACKAGES = ("pneusid.cli",)


@dataclass(frozen=True)
class Import:
    """One imported name: ``importer`` line ``lineno`` takes ``name`` (None for a
    whole module) from module ``target``."""

    importer: str
    target: str
    name: str | None
    lineno: int
    in_function: bool


def _modules(src: Path, package: str) -> dict[str, tuple[Path, bool]]:
    """Dotted module name -> (file, is a package ``__init__``) for every module of
    ``package`` under ``src``."""
    found = {}
    for path in sorted((src / package).rglob("*.py")):
        parts = list(path.relative_to(src).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        if is_package:
            parts = parts[:-1]
        found[".".join(parts)] = (path, is_package)
    return found


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _is_script_block(test: ast.expr) -> bool:
    """``__name__ == "__main__"``: the block a module runs only as a script."""
    return (isinstance(test, ast.Compare) and isinstance(test.left, ast.Name) and test.left.id == "__name__"
            and len(test.comparators) == 1 and isinstance(test.comparators[0], ast.Constant)
            and test.comparators[0].value == "__main__")


def _import_nodes(tree: ast.Module, *, is_package: bool):
    """Yield (import node, inside a function) for every import that runs on import or
    call, leaving out ``if TYPE_CHECKING:`` and ``if __name__ == "__main__":`` blocks and a
    package's lazy module ``__getattr__``."""

    def walk(node, in_function):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and node is tree and _is_script_block(child.test):
                continue
            if isinstance(child, ast.If) and _is_type_checking(child.test):
                for other in child.orelse:
                    yield from walk(ast.Module(body=[other], type_ignores=[]), in_function)
                continue
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                if is_package and node is tree and child.name in ("__getattr__", "__dir__"):
                    continue
                yield from walk(child, True)
                continue
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                yield child, in_function
            else:
                yield from walk(child, in_function)

    yield from walk(tree, False)


def _resolve(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def collect_imports(src: Path, package: str = "pneusid",
                    excluded: tuple[str, ...] = EXCLUDED_PACKAGES):
    """Every import of a module of ``package`` by a module of ``package``.

    Returns
    -------
    modules : dict[str, tuple[Path, bool]]
        The package's modules (see :func:`_modules`).
    imports : list[Import]
        One row per imported name, importers under ``excluded`` left out.
    private_reads : list[Import]
        ``alias._x`` attribute reads, where ``alias`` names a module of the package.
    """
    modules = _modules(src, package)
    imports, private_reads = [], []
    for module, (path, is_package) in modules.items():
        if any(
                module == p or module.startswith(p + ".") for p in excluded):
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        aliases: dict[str, str] = {}  # local name -> module of the package it is bound to
        for node, in_function in _import_nodes(tree, is_package=is_package):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name.split(".")[0] != package:
                        continue
                    imports.append(Import(module, alias.name, None, node.lineno, in_function))
                    if alias.asname:
                        aliases[alias.asname] = alias.name
                continue
            base = _resolve(module, is_package, node)
            if base.split(".")[0] != package:
                continue
            for alias in node.names:
                submodule = f"{base}.{alias.name}"
                if submodule in modules:  # `from pneusid import logs`: a module
                    imports.append(Import(module, submodule, None, node.lineno, in_function))
                    aliases[alias.asname or alias.name] = submodule
                else:
                    imports.append(Import(module, base, alias.name, node.lineno, in_function))
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                    and node.value.id in aliases and _is_private(node.attr)):
                private_reads.append(Import(module, aliases[node.value.id], node.attr,
                                            node.lineno, False))
    return modules, imports, private_reads


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def import_graph(modules: dict, imports: list[Import]) -> dict[str, dict[str, Import]]:
    """importer -> {imported module: the first import that makes the arrow}.

    Importing ``a.b.c`` from outside package ``a.b`` also runs ``a/b/__init__.py``:
    that is an arrow to ``a.b`` as well (the top package is an ancestor of all)."""
    graph: dict[str, dict[str, Import]] = {m: {} for m in modules}
    for imp in imports:
        targets = [imp.target]
        parts = imp.target.split(".")
        for n in range(2, len(parts)):
            ancestor = ".".join(parts[:n])
            if not (imp.importer == ancestor or imp.importer.startswith(ancestor + ".")):
                targets.append(ancestor)
        for target in targets:
            if target != imp.importer and target in modules:
                graph[imp.importer].setdefault(target, imp)
    return graph


def tangles(graph: dict[str, dict[str, Import]]) -> list[set[str]]:
    """The strongly connected components of more than one module (modules that all
    reach each other), by Tarjan's algorithm (written here: networkx is not a
    dependency of the project)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[set[str]] = []

    def strongconnect(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                strongconnect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                components.append(component)

    for v in sorted(graph):
        if v not in index:
            strongconnect(v)
    return components


def import_cycles(graph: dict[str, dict[str, Import]]) -> list[list[str]]:
    """One circle per tangle (:func:`tangles`): the shortest way from its first module
    back to itself, as the list of modules along it (first == last)."""
    cycles = []
    for component in tangles(graph):
        start = min(component)
        # breadth-first search for the shortest way back to `start` inside the component
        previous = {start: None}
        queue = [start]
        while queue:
            v = queue.pop(0)
            for w in sorted(graph[v]):
                if w == start:
                    path = [v]
                    while previous[path[-1]] is not None:
                        path.append(previous[path[-1]])
                    cycles.append([start] + path[::-1][1:] + [start] if v != start
                                  else [start, start])
                    queue = []
                    break
                if w in component and w not in previous:
                    previous[w] = v
                    queue.append(w)
    return sorted(cycles)


def describe_cycle(cycle: list[str], graph: dict[str, dict[str, Import]]) -> str:
    steps = []
    for a, b in zip(cycle, cycle[1:]):
        imp = graph[a][b]
        what = f"{imp.target}.{imp.name}" if imp.name else imp.target
        where = " (in a function)" if imp.in_function else ""
        steps.append(f"{a} --line {imp.lineno}{where}: {what}--> {b}")
    return "\n    ".join(steps)


def private_crossings(imports: list[Import], private_reads: list[Import],
                      modules: dict) -> list[Import]:
    """Private names taken by one module from another outside their shared subpackage."""

    def subpackage(module):
        path, is_package = modules[module]
        return module if is_package else module.rpartition(".")[0]

    found = []
    for imp in imports + private_reads:
        if imp.name is None or not _is_private(imp.name) or imp.target == imp.importer:
            continue
        if imp.target not in modules:
            found.append(imp)
            continue
        shared = subpackage(imp.target)
        inside = imp.importer == shared or imp.importer.startswith(shared + ".")
        if not (inside and "." in shared):  # the top package is not a subpackage
            found.append(imp)
    return found


def unexplained_function_imports(src: Path, package: str = "pneusid",
                                  excluded: tuple[str, ...] = EXCLUDED_PACKAGES) -> list[tuple[str, int, str]]:
    """(module, line, source) of every import inside a function with no comment on its
    line, nor on the line above the group of consecutive imports it belongs to."""
    found = []
    for module, (path, is_package) in _modules(src, package).items():
        if any(module == p or module.startswith(p + ".") for p in excluded):
            continue
        text = path.read_text(encoding="utf-8")
        lines = text.splitlines()
        for node, in_function in _import_nodes(ast.parse(text), is_package=is_package):
            if not in_function:
                continue
            row = node.lineno - 1
            explained = "#" in lines[row]
            while not explained and row > 0 and lines[row - 1].strip().startswith(("#", "from ", "import ")):
                row -= 1
                explained = "#" in lines[row]
            if not explained:
                found.append((module, node.lineno, lines[node.lineno - 1].strip()))
    return found


# --- the real package -----------------------------------------------------------------

def test_no_import_circle():
    modules, imports, _ = collect_imports(SRC)
    graph = import_graph(modules, imports)
    cycles = import_cycles(graph)
    assert not cycles, "import circles in pneusid (move the shared definition down a layer):\n" + \
        "\n".join("  " + " -> ".join(c) + "\n    " + describe_cycle(c, graph) for c in cycles) + \
        "\nmodules that all reach each other:\n" + "\n".join(
            "  " + ", ".join(sorted(t)) for t in tangles(graph))


def test_no_private_name_across_modules():
    modules, imports, reads = collect_imports(SRC)
    crossings = private_crossings(imports, reads, modules)
    assert not crossings, "private names used outside their module or subpackage:\n" + "\n".join(
        f"  {c.importer} line {c.lineno}: {c.target}.{c.name}" for c in crossings)


def cli_importers(imports: list[Import], cli: str = "pneusid.cli") -> list[Import]:
    """Imports of the command line by a library module (an entry point ``__main__``
    may import it: it is the command line run as ``python -m``)."""
    return [i for i in imports if (i.target == cli or i.target.startswith(cli + "."))
            and i.importer.rpartition(".")[2] != "__main__"]


def test_an_import_inside_a_function_says_why():
    found = unexplained_function_imports(SRC)
    assert not found, ("imports inside functions with no comment saying why (start-up time, a heavy "
                       "optional dependency); otherwise import at module level:\n" + "\n".join(
                           f"  {m} line {n}: {line}" for m, n, line in found))


def test_the_library_does_not_import_the_cli():
    _, imports, _ = collect_imports(SRC)
    found = cli_importers(imports)
    assert not found, "the library imports the command line (the arrow runs up):\n" + "\n".join(
        f"  {i.importer} line {i.lineno}: {i.target}" for i in found)


def test_the_graph_sees_the_package():
    """The checks above are only as good as the graph: it must find the modules and the
    arrows we know are there (so a broken parser cannot pass them vacuously)."""
    modules, imports, _ = collect_imports(SRC)
    graph = import_graph(modules, imports)
    assert {"pneusid.logs", "pneusid.pfc", "pneusid.rig.simulator"} <= set(modules)
    assert "pneusid.cli.main" not in graph and not any(m.startswith("pneusid.cli") and graph[m]
                                                       for m in graph)
    assert "pneusid._files" in graph["pneusid.logs"]
    assert "pneusid.rig.parameters" in graph["pneusid.rig.simulator"]


# --- the detector, on synthetic packages ----------------------------------------------

def _package(tmp_path: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = tmp_path / "pkg" / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text), encoding="utf-8")
    return tmp_path


def _cycles(src: Path) -> list[list[str]]:
    modules, imports, _ = collect_imports(src, "pkg", excluded=("pkg.cli",))
    return import_cycles(import_graph(modules, imports))


def _crossings(src: Path) -> list[tuple[str, str, str]]:
    modules, imports, reads = collect_imports(src, "pkg", excluded=("pkg.cli",))
    return sorted((c.importer, c.target, c.name) for c in private_crossings(imports, reads, modules))


class TestDetector:
    def test_a_circle_through_an_in_function_import_is_found_and_named(self, tmp_path):
        src = _package(tmp_path, {
            "__init__.py": "",
            "a.py": "from pkg.b import B\n",
            "b.py": "def f():\n    from pkg.c import C\n",
            "c.py": "import pkg.a\nC = 1\n",
        })
        cycles = _cycles(src)
        assert cycles == [["pkg.a", "pkg.b", "pkg.c", "pkg.a"]]
        modules, imports, _ = collect_imports(src, "pkg")
        graph = import_graph(modules, imports)
        text = describe_cycle(cycles[0], graph)
        assert "pkg.b --line 2 (in a function): pkg.c.C--> pkg.c" in text

    def test_relative_imports_and_submodules_are_resolved(self, tmp_path):
        src = _package(tmp_path, {
            "__init__.py": "",
            "sub/__init__.py": "from .x import X\n",
            "sub/x.py": "from .. import top\nX = 1\n",
            "top.py": "from pkg.sub import y\n",
            "sub/y.py": "",
        })
        # top -> sub.y runs sub/__init__ -> sub.x -> top
        assert _cycles(src) == [["pkg.sub", "pkg.sub.x", "pkg.top", "pkg.sub"]]

    def test_what_does_not_run_or_is_deliberate_is_left_out(self, tmp_path):
        src = _package(tmp_path, {
            "__init__.py": "def __getattr__(name):\n    from pkg.a import A\n    return A\n",
            "a.py": ("from typing import TYPE_CHECKING\nfrom pkg import b\n"
                     "if TYPE_CHECKING:\n    from pkg.b import B\nA = 1\n"),
            "b.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pkg.a import A\n",
            "cli/__init__.py": "def main():\n    from pkg.a import A\n",
            "c.py": "def f():\n    from pkg.cli import main\n",
            "__main__.py": "from pkg.cli import main\n",
            "d.py": "import sys\nif __name__ == '__main__':\n    from pkg.cli import main\n    sys.exit(main())\n",
            "e.py": "from pkg import d\n",
        })
        assert _cycles(src) == []
        _, imports, _ = collect_imports(src, "pkg", excluded=("pkg.cli",))
        assert [(i.importer, i.lineno) for i in cli_importers(imports, "pkg.cli")] == [("pkg.c", 2)]

    def test_a_two_module_circle_and_two_separate_circles(self, tmp_path):
        src = _package(tmp_path, {
            "__init__.py": "",
            "a.py": "import pkg.b\n", "b.py": "import pkg.a\n",
            "c.py": "def g():\n    from pkg import d\n", "d.py": "from pkg.c import g\n",
            "e.py": "import pkg.a\n",
        })
        assert _cycles(src) == [["pkg.a", "pkg.b", "pkg.a"], ["pkg.c", "pkg.d", "pkg.c"]]

    def test_an_unexplained_import_inside_a_function_is_found(self, tmp_path):
        src = _package(tmp_path, {
            "__init__.py": "def __getattr__(name):\n    import json\n    return json\n",
            "a.py": ("def f():\n    import json\n    return json\n"
                     "def g():\n    import csv  # heavy: loaded by g only\n"
                     "def h():\n    # the optional extra\n    import zlib\n    import bz2\n"
                     "import os\n"),
            "cli/__init__.py": "def main():\n    import json\n",
        })
        assert unexplained_function_imports(src, "pkg", excluded=("pkg.cli",)) == [("pkg.a", 2, "import json")]

    def test_private_names_across_modules_are_found(self, tmp_path):
        src = _package(tmp_path, {
            "__init__.py": "",
            "_core.py": "def helper(): pass\ndef _secret(): pass\n",
            "a.py": ("from pkg._core import helper\nfrom pkg import _core\n"
                     "from pkg._core import _secret\n"
                     "def f():\n    return _core._secret()\n"),
            "b.py": "import pkg.a as mod_a\ndef g():\n    from pkg.a import __doc__\n    return mod_a._hidden\n",
            "sub/__init__.py": "from pkg.sub._impl import _shared\n",
            "sub/_impl.py": "def _shared(): pass\n",
            "sub/user.py": "from ._impl import _shared\nfrom pkg.sub import _shared as s\n",
            "sub/deep/__init__.py": "", "sub/deep/m.py": "from pkg.sub._impl import _shared\n",
            "other.py": "from pkg.sub._impl import _shared\n",
        })
        assert _crossings(src) == [
            ("pkg.a", "pkg._core", "_secret"),
            ("pkg.a", "pkg._core", "_secret"),
            ("pkg.b", "pkg.a", "_hidden"),
            ("pkg.other", "pkg.sub._impl", "_shared"),
        ]
