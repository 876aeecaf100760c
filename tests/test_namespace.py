"""The one namespace: ``pneusid.arx``, ``pneusid.design_gains``, ... resolved lazily.

Every name of ``pneusid.__all__`` must resolve to the object its module defines; every public
name of the modules the namespace gathers must be in it (or be one of the names that mean
different things in different modules); and ``import pneusid`` must stay light -- the
numerical stack is loaded by the first name that needs it, not by the import.
"""

from __future__ import annotations

import importlib
import os
import pkgutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import pneusid

SRC = Path(__file__).resolve().parents[1] / "src"
#: What `import pneusid` must not load: the numerical stack and the file-format validator.
HEAVY = ("numpy", "scipy", "pandas", "matplotlib", "control", "numba", "sysidentpy", "jsonschema",
         "jinja2", "dask")


def _fresh(code: str) -> str:
    r = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                       timeout=300, env=dict(os.environ, PYTHONPATH=str(SRC)))
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_every_name_in_all_resolves_to_its_modules_object():
    for name in pneusid.__all__:
        if name == "__version__":
            continue
        module = importlib.import_module(pneusid._MODULE_OF[name])
        assert getattr(pneusid, name) is getattr(module, name), name


def test_every_public_name_of_the_gathered_modules_is_in_the_namespace():
    missing = {}
    for module_name in pneusid._EXPORTS:
        module = importlib.import_module(module_name)
        for name in module.__all__:
            if name in pneusid.AMBIGUOUS:
                continue
            if name not in pneusid.__all__ or getattr(pneusid, name) is not getattr(module, name):
                missing.setdefault(module_name, []).append(name)
    assert not missing, f"add these to pneusid/__init__.py's _EXPORTS (or to AMBIGUOUS): {missing}"


def test_ambiguous_names_are_ambiguous_and_refused_with_the_way_round():
    # each really names different objects in two modules of the package (or a module)
    modules = [importlib.import_module(m.name) for m in pkgutil.walk_packages(pneusid.__path__, "pneusid.")
               if not m.name.endswith("__main__")]
    for name in pneusid.AMBIGUOUS:
        owners = {id(getattr(m, name)) for m in modules if name in getattr(m, "__all__", ())}
        assert len(owners) >= 2 or name in pneusid._SUBMODULES, name
    with pytest.raises(AttributeError, match=r"pneusid.<module>.FORMAT"):
        pneusid.FORMAT  # noqa: B018
    with pytest.raises(AttributeError, match="has no attribute 'no_such_thing'"):
        pneusid.no_such_thing  # noqa: B018


def test_distinct_things_have_distinct_names():
    # MATLAB's compare (model against data) and the tuning grid's evaluate own the short names;
    # designs side by side on the load cases and designs on Monte Carlo scenarios say so
    from pneusid.ident.result import compare
    from pneusid.loadcases import compare_designs
    from pneusid.montecarlo import evaluate_scenarios
    from pneusid.tuning import evaluate

    assert pneusid.compare is compare and pneusid.evaluate is evaluate
    assert pneusid.compare_designs is compare_designs and pneusid.evaluate_scenarios is evaluate_scenarios
    assert not {"compare", "evaluate"} & pneusid.AMBIGUOUS


def test_every_module_is_an_attribute_and_no_public_name_hides_one():
    modules = {m.name for m in pkgutil.iter_modules(pneusid.__path__)
               if not m.name.startswith("_")}
    assert pneusid._SUBMODULES == modules, "pneusid/__init__.py's _SUBMODULES lists the package's modules"
    assert not set(pneusid._MODULE_OF) & modules


def test_the_namespace_reads_as_python_control_does():
    from pneusid.ident import arx
    from pneusid.rig import Rig

    assert pneusid.arx is arx and pneusid.Rig is Rig
    assert pneusid.loadcases.compare_designs is importlib.import_module("pneusid.loadcases").compare_designs
    assert {"arx", "design_pfc", "read_log", "read_gains", "design_gains", "Rig", "loadcases"} <= set(dir(pneusid))
    assert pneusid.__version__ == _fresh("import pneusid; print(pneusid.__version__)").strip()


def test_import_pneusid_loads_no_numerical_module():
    out = _fresh(f"""
        import sys
        import pneusid
        print(sorted({{m.split(".")[0] for m in sys.modules}} & set({HEAVY!r})))
        print(sorted(m for m in sys.modules if m.startswith("pneusid.")))
        pneusid.read_log
        print("numpy" in sys.modules)
    """).splitlines()
    assert out == ["[]", "[]", "True"]


def test_star_import_gives_the_namespace():
    out = _fresh("""
        from pneusid import *
        print(arx.__module__, design_gains.__module__, Rig.__name__)
    """)
    assert out.split() == ["pneusid.ident.regression", "pneusid.gains", "Rig"]


def test_pneusid_help_loads_no_numerical_module():
    out = _fresh(f"""
        import sys
        from pneusid.cli import main
        try:
            main(["--help"])
        except SystemExit:
            pass
        print(sorted({{m.split(".")[0] for m in sys.modules}} & set({HEAVY!r}) | ({{"importlib.metadata"}} & set(sys.modules))))
    """)
    assert out.splitlines()[-1] == "[]"
