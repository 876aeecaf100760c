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
