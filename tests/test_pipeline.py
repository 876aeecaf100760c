"""The notebook runner: order, environment, HTML, and a failure that names its cell."""

import nbformat
import pytest

from pneusid.errors import PipelineError
from pneusid.pipeline import ENV_REPORT_DIR, find_notebooks, run_pipeline


def _notebook(path, *sources):
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(s) for s in sources]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nbformat.write(nb, path)


@pytest.fixture
def folders(tmp_path):
    nbs, data, out = tmp_path / "nb", tmp_path / "data", tmp_path / "out"
    nbs.mkdir()
    data.mkdir()
    return nbs, data, out


def test_notebooks_run_in_prefix_order_and_see_the_report_dir(folders):
    nbs, data, out = folders
    write = (
        "import os, pathlib\n"
        f"d = pathlib.Path(os.environ[{ENV_REPORT_DIR!r}])\n"
        "(d / 'order.txt').open('a').write('{name}\\n')"
    )
    _notebook(nbs / "02_second.ipynb", write.format(name="02"))
    _notebook(nbs / "01_first.ipynb", write.format(name="01"))
    _notebook(nbs / "scratch.ipynb", "raise SystemExit('not part of the pipeline')")
    lines = []
    result = run_pipeline(notebooks_dir=nbs, data_dir=data, report_dir=out, progress=lines.append)
    assert (out / "order.txt").read_text().split() == ["01", "02"]
    assert [r.name for r in result.notebooks] == ["01_first", "02_second"]
    for run in result.notebooks:
        assert run.html_path.stat().st_size > 0
    index = result.index_path.read_text()
    assert "01_first" in index and "order.txt" in index
    assert any("done in" in line for line in lines) and "report written" in lines[-1]


def test_failing_cell_is_named(folders):
    nbs, data, out = folders
    _notebook(nbs / "01_ok.ipynb", "x = 1", "y = 1 / 0")
    with pytest.raises(PipelineError, match=r"01_ok\.ipynb failed at cell 1 \('y = 1 / 0'\): ZeroDivisionError"):
        run_pipeline(notebooks_dir=nbs, data_dir=data, report_dir=out, progress=None)


def test_missing_folders_are_named(tmp_path):
    with pytest.raises(PipelineError, match="nowhere"):
        find_notebooks(tmp_path / "nowhere")
    with pytest.raises(PipelineError, match="holds no notebook"):
        find_notebooks(tmp_path)


def test_parameters_override_the_parameters_cell(folders):
    nbs, data, out = folders
    nb = nbformat.v4.new_notebook()
    nb.cells = [
        nbformat.v4.new_code_cell("LAM = 0.95", metadata={"tags": ["parameters"]}),
        nbformat.v4.new_code_cell(
            f"import os, pathlib\npathlib.Path(os.environ[{ENV_REPORT_DIR!r}], 'lam.txt').write_text(repr(LAM))"
        ),
    ]
    nbformat.write(nb, nbs / "01_p.ipynb")
    run_pipeline(notebooks_dir=nbs, data_dir=data, report_dir=out, progress=None,
                 parameters={"01_p": {"LAM": 0.9}})
    assert (out / "lam.txt").read_text() == "0.9"
    with pytest.raises(PipelineError, match=r"unknown notebooks \['02_q'\]"):
        run_pipeline(notebooks_dir=nbs, data_dir=data, report_dir=out, progress=None,
                     parameters={"02_q": {"LAM": 0.9}})


def test_cli_set_is_parsed_and_checked(folders, capsys):
    from pneusid.cli import main

    nbs, data, out = folders
    _notebook(nbs / "01_plain.ipynb", "x = 1")
    assert main(["run", "--notebooks", str(nbs), "--data", str(data), "--out", str(out),
                 "--set", "01_plain.X=1"]) == 2
    assert "no cell tagged 'parameters'" in capsys.readouterr().err
    assert main(["run", "--notebooks", str(nbs), "--data", str(data), "--out", str(out),
                 "--set", "01_plain.X=not a literal"]) == 2
    assert "is not a Python literal" in capsys.readouterr().err


def _parametrised(path, parameters_source, *more):
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(parameters_source, metadata={"tags": ["parameters"]}),
                *(nbformat.v4.new_code_cell(s) for s in more)]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nbformat.write(nb, path)


def test_notebook_parameters_lists_names_and_which_come_from_the_environment(tmp_path):
    from pneusid.pipeline import notebook_parameters

    _parametrised(tmp_path / "01_p.ipynb",
                  "import os\nREPORT_DIR = os.environ.get('PNEUSID_REPORT_DIR', 'r')\nLAM = 0.95\n"
                  "LO, HI = 1, 2\nN: int = 3")
    assert notebook_parameters(tmp_path / "01_p.ipynb") == {
        "REPORT_DIR": False, "LAM": True, "LO": True, "HI": True, "N": True}


def test_bad_overrides_are_refused_before_any_notebook_runs(folders):
    nbs, data, out = folders
    marker = f"import os, pathlib\npathlib.Path(os.environ[{ENV_REPORT_DIR!r}], 'ran.txt').write_text('x')"
    _parametrised(nbs / "01_first.ipynb", "A = 1", marker)
    _parametrised(nbs / "02_second.ipynb", "LAM = 0.95\nSEED = 0")
    with pytest.raises(PipelineError, match=r"notebook 02_second has no parameter 'LMA'; its parameters are: LAM, SEED$"):
        run_pipeline(notebooks_dir=nbs, data_dir=data, report_dir=out, progress=None,
                     parameters={"02_second": {"LMA": 0.9}})
    assert not out.exists()  # the first notebook never ran, the report folder was not even made


def test_report_and_data_folders_are_kept_apart(folders, tmp_path):
    import json

    from pneusid.errors import OutputPathError, ParameterError

    nbs, data, out = folders
    _notebook(nbs / "01_x.ipynb", "x = 1")
    with pytest.raises(PipelineError, match=r"the report folder .* and the data folder .* overlap"):
        run_pipeline(notebooks_dir=nbs, data_dir=data, report_dir=data / "rep", progress=None)
    (data / "manifest.json").write_text(json.dumps({"format": "pneusid-manifest", "version": 1, "runs": []}))
    with pytest.raises(OutputPathError, match=r"report folder .*rep: inside the data folder"):
        run_pipeline(notebooks_dir=nbs, data_dir=tmp_path / "nb", report_dir=data / "rep", progress=None)
    with pytest.raises(ParameterError, match=r"timeout_s must be a finite number > 0; got -1\.0"):
        run_pipeline(notebooks_dir=nbs, data_dir=data, report_dir=out, progress=None, timeout_s=-1)
    assert not (data / "rep").exists() and not out.exists()


def test_a_lane_of_notebooks_shares_one_kernel_from_a_clean_slate(folders):
    # run_pipeline runs the chain of notebooks in one kernel (start-up and imports paid once);
    # each notebook must still see what a fresh kernel shows it
    nbs, data, out = folders
    (nbs / "warner.py").write_text("import warnings\n\ndef warn():\n    warnings.warn('from warner', UserWarning)\n")
    record = (
        "import os, pathlib\n"
        f"d = pathlib.Path(os.environ[{ENV_REPORT_DIR!r}])\n"
        "def record(name, value):\n"
        "    (d / f'{{name}}_{n}.txt').write_text(str(value))\n"
    )
    shown = (
        "import warnings, warner\n"
        "seen = []\n"
        "old, warnings.showwarning = warnings.showwarning, lambda *a, **k: seen.append(str(a[0]))\n"
        "warner.warn()\n"
        "warnings.showwarning = old\n"
        "record('warned', len(seen))\n"
    )
    count = "record('count', get_ipython().execution_count)"
    _notebook(nbs / "01_first.ipynb", record.format(n=1), "record('pid', os.getpid())", count,
              "x_from_the_first = 1\nimport matplotlib\nmatplotlib.use('agg')\nimport matplotlib.pyplot as plt\n"
              "plt.figure()", shown.format(), "os.chdir(d)")
    _notebook(nbs / "02_second.ipynb", record.format(n=2), "record('pid', os.getpid())", count,
              "record('leaked', 'x_from_the_first' in globals())\nrecord('cwd', os.getcwd())\n"
              "import sys\nrecord('figures', sys.modules['matplotlib.pyplot'].get_fignums())", shown.format())
    result = run_pipeline(notebooks_dir=nbs, data_dir=data, report_dir=out, progress=None, jobs=1)
    read = {p.stem: p.read_text() for p in out.glob("*_[12].txt")}
    assert read["pid_1"] == read["pid_2"]  # one kernel
    assert read["leaked_2"] == "False" and read["figures_2"] == "[]"
    assert read["cwd_2"] == str(nbs.resolve()) and read["count_2"] == read["count_1"]
    assert read["warned_1"] == read["warned_2"] == "1"  # shown again, as in a fresh kernel
    assert [r.name for r in result.notebooks] == ["01_first", "02_second"]


def test_the_kernels_run_one_blas_thread_unless_told_otherwise(folders, monkeypatch):
    # two kernels share the cores: OpenBLAS's thread per core only spins against the other kernel
    nbs, data, out = folders
    probe = ("import os, pathlib\n"
             f"pathlib.Path(os.environ[{ENV_REPORT_DIR!r}], 'blas.txt').write_text("
             "os.environ.get('OPENBLAS_NUM_THREADS', 'unset'))")
    _notebook(nbs / "01_probe.ipynb", probe)
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    run_pipeline(notebooks_dir=nbs, data_dir=data, report_dir=out, progress=None, jobs=1)
    assert (out / "blas.txt").read_text() == "1"
    assert "OPENBLAS_NUM_THREADS" not in __import__("os").environ   # the parent's environment as it was
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")                # a choice already made is kept
    run_pipeline(notebooks_dir=nbs, data_dir=data, report_dir=out, progress=None, jobs=1)
    assert (out / "blas.txt").read_text() == "2"


def test_a_kept_exporter_writes_the_bytes_a_new_one_writes(tmp_path):
    # the pages are exported by two exporters built once (their templates compiled once); each page
    # must be what a new exporter makes of that notebook, whatever was exported before it
    from nbconvert import HTMLExporter

    from pneusid.pipeline import _export_html, _page

    def executed(text, image):
        nb = nbformat.v4.new_notebook()
        cell = nbformat.v4.new_code_cell(f"print({text!r})", execution_count=1)
        cell.outputs = [nbformat.v4.new_output("stream", name="stdout", text=text + "\n"),
                        nbformat.v4.new_output("display_data", data={"image/png": image, "text/plain": "<Figure>"})]
        nb.cells = [nbformat.v4.new_markdown_cell(f"# {text}"), cell]
        return nb

    nbs = [executed("first", "iVBORw0KGgo="), executed("second", "iVBORw0KGgoAAAANSUhEUg==")]
    for round_ in range(2):
        for i, nb in enumerate(nbs):
            for code in (False, True):
                page = _export_html(nb, tmp_path / f"{round_}_{i}_{code}.html", code=code).read_text()
                fresh = HTMLExporter(template_name="lab", mathjax_url="", require_js_url="",
                                     exclude_input=not code, exclude_input_prompt=not code,
                                     exclude_output_prompt=not code)
                body, _ = fresh.from_notebook_node(nb)
                assert page == _page(body, banner=None)
                assert ("first", "second")[i] in page


def test_notebooks_of_one_kernel_read_only_their_own_outputs(folders):
    # the lane's notebooks share one kernel client (SharedKernel): each must get exactly its own
    # outputs, none left on the channels by the notebook before (a print, a display, a late stream)
    from pneusid.pipeline import SharedKernel, run_notebook

    nbs, data, out = folders
    _notebook(nbs / "01_a.ipynb", "print('a1')", "import sys\n_ = sys.stdout.write('a2'), sys.stderr.write('a3')",
              "from IPython.display import display; display('a4')")
    _notebook(nbs / "02_b.ipynb", "print('b1')", "1 + 1")
    with SharedKernel(cwd=nbs) as kernel:
        runs = [run_notebook(nbs / name, data_dir=data, report_dir=out, kernel=kernel)
                for name in ("01_a.ipynb", "02_b.ipynb", "01_a.ipynb")]

    def texts(nb):
        return [o.get("text", "") or str(o.get("data", {}).get("text/plain", "")) for c in nb.cells for o in c.outputs]

    assert texts(runs[0]) == texts(runs[2]) == ["a1\n", "a2", "a3", "'a4'"]
    assert texts(runs[1]) == ["b1\n", "2"]
    assert [c.execution_count for c in runs[1].cells] == [1, 2]
