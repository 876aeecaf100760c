"""The core library installs and works without the notebook tooling (the ``notebook`` extra).

A target-side script or a CI job installs ``pneusid`` alone: identification, design, gains
and the C header must import and run without JupyterLab, nbclient, nbconvert, nbformat or
ipykernel. Each check runs in a fresh interpreter whose import system refuses those packages
(a meta-path finder raising ImportError, as a machine without them would), and ``pneusid run``
there must say which extra to install. Also here: importing jsonschema through pneusid leaves
no mark on the rest of the process.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
#: The notebook extra and what only it brings in.
BLOCKED = ("jupyterlab", "nbclient", "nbconvert", "nbformat", "ipykernel", "IPython",
           "jupyter_client", "jupyter_core", "jupyter_server")

_BLOCKER = textwrap.dedent(f"""
    import sys, importlib.abc
    BLOCKED = {BLOCKED!r}
    class _Blocker(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in BLOCKED:
                raise ImportError(f"No module named {{name!r}} (blocked by the test)", name=name)
            return None
    sys.meta_path.insert(0, _Blocker())
""")


def _run(code: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")]))
    return subprocess.run([sys.executable, "-c", _BLOCKER + textwrap.dedent(code)], capture_output=True,
                          text=True, env=env, timeout=300)


#: The tiny pipeline of a target-side script: identify the paper's eq. (1) from a simulated
#: run, design the PFC-O on it, emit the C header. Prints what the parent compares.
_TINY = """
    import json
    import numpy as np
    from pneusid.ident.regression import arx, simulate
    from pneusid.ident.modelfile import PAPER_EQ1
    from pneusid.gains import design_gains
    from pneusid.codegen import c_header

    rng = np.random.default_rng(0)
    u = 255.0 * np.sign(rng.standard_normal(3000))
    y = simulate(PAPER_EQ1.a, PAPER_EQ1.b, u)  # noise-free: ARX recovers it exactly
    m = arx(u, y, 3, 3, 1, 0.01)
    g = design_gains(m, lam=0.95, n1=2)
    print(json.dumps({"a": m.a.tolist(), "b": m.b.tolist(), "header": c_header(g), "beta": g.design.beta,
                      "notebook_tooling_loaded": sorted(n for n in sys.modules if n.split(".")[0] in BLOCKED)}))
"""


def test_the_blocker_blocks():
    r = _run("import nbformat")
    assert r.returncode != 0 and "blocked by the test" in r.stderr


def test_every_core_module_imports_without_the_notebook_tooling():
    r = _run("""
        import pkgutil, importlib, pneusid
        names = [m.name for m in pkgutil.walk_packages(pneusid.__path__, "pneusid.")
                 if not m.name.endswith("__main__")]
        for name in names:
            importlib.import_module(name)
        print(len(names))
    """)
    assert r.returncode == 0, r.stderr
    assert int(r.stdout) > 30


def test_identify_design_codegen_without_the_notebook_tooling():
    r = _run(_TINY)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["notebook_tooling_loaded"] == []
    from pneusid.ident.modelfile import PAPER_EQ1

    # the identified model is the one simulated, and the header carries its design's gains
    np.testing.assert_allclose(out["a"], PAPER_EQ1.a, rtol=1e-8)
    np.testing.assert_allclose(out["b"], PAPER_EQ1.b, rtol=1e-8, atol=1e-12)
    assert "#define PFCO_N 3" in out["header"]
    assert f"PFCO_BETA = {out['beta']:.17g};" in out["header"]
    # and it is the header this process (with the tooling installed) writes from the same steps
    here = subprocess.run([sys.executable, "-c", "import sys\nBLOCKED = ()\n" + textwrap.dedent(_TINY)],
                          capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, PYTHONPATH=str(SRC)))
    assert here.returncode == 0, here.stderr
    assert json.loads(here.stdout)["header"] == out["header"]


def test_pneusid_run_names_the_extra_to_install(tmp_path):
    r = _run(f"""
        from pneusid.cli import main
        raise SystemExit(main(["run", "--out", {str(tmp_path / "reports")!r}]))
    """)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert "pip install 'pneusid[notebook]'" in r.stderr
    assert "cannot import nbformat" in r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "reports").exists() or not any((tmp_path / "reports").iterdir())


def test_jsonschema_through_pneusid_skips_the_iri_grammar_and_leaves_no_mark():
    pytest.importorskip("rfc3987_syntax")
    r = subprocess.run([sys.executable, "-c", textwrap.dedent("""
        import sys
        import pneusid.gains
        print("jsonschema" in sys.modules, "rfc3987_syntax" in sys.modules)
        import rfc3987_syntax  # the rest of the process may still import it
        print(rfc3987_syntax.__name__)
    """)], capture_output=True, text=True, timeout=300, env=dict(os.environ, PYTHONPATH=str(SRC)))
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["True", "False", "rfc3987_syntax"]
