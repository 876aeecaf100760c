"""Tests of pneusid.ident's own namespace: the lazy re-export of every module's public names."""

import importlib
import pkgutil
import subprocess
import sys

import pneusid.ident as ident


def test_the_table_is_every_module_and_its_all():
    modules = {m.name for m in pkgutil.iter_modules(ident.__path__)}
    assert ident._SUBMODULES == modules, "pneusid/ident/__init__.py's _EXPORTS lists the subpackage's modules"
    for name, names in ident._EXPORTS.items():
        module = importlib.import_module(f"pneusid.ident.{name}")
        assert tuple(module.__all__) == names, name
    assert len(ident.__all__) == len(set(ident.__all__)), "a name re-exported by two modules"


def test_every_name_is_the_object_of_its_module():
    for name, module in ident._MODULE_OF.items():
        assert getattr(ident, name) is getattr(importlib.import_module(f"pneusid.ident.{module}"), name), name
    assert ident.benchmarksets is importlib.import_module("pneusid.ident.benchmarksets")
    assert {"arx", "oe", "read_model", "regression", "search"} <= set(dir(ident))


def test_arx_alone_loads_no_signal_processing_package():
    # pneusid identify with an ARX structure: OE, Hammerstein and NARX (scipy.signal, ~2 s to
    # import on the shared machine) are not loaded until asked for
    code = ("import sys\nfrom pneusid.ident import arx, arxstruc, read_model\n"
            "print('scipy.signal' in sys.modules, 'pneusid.ident.output_error' in sys.modules)\n"
            "from pneusid.ident import oe\nprint('scipy.signal' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False", "True"]
