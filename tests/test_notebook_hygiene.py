"""Committed notebooks carry no output but the small checked cells; executed ones show
no stray return value and no absolute path of the machine that ran them."""

import html
import re
from pathlib import Path

import nbformat
import pytest

from pneusid.nbstrip import KEEP_TAG, stray_outputs, strip_outputs

NOTEBOOKS = sorted((Path(__file__).parents[1] / "notebooks").glob("[0-9][0-9]_*.ipynb"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_committed_notebook_has_no_stray_output(path):
    assert stray_outputs(path) == [], f"{path.name}: run `python -m pneusid.nbstrip {path}`"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_kept_cells_are_checked_and_small(path):
    nb = nbformat.read(path, as_version=4)
    for i, cell in enumerate(nb.cells):
        if KEEP_TAG in cell.metadata.get("tags", []):
            assert "NBVAL_CHECK_OUTPUT" in cell.source, f"{path.name} cell {i} is kept but not checked"
            assert len(nbformat.writes(nb).encode()) < 200_000


def test_strip_keeps_only_tagged_text(tmp_path):
    nb = nbformat.v4.new_notebook()
    kept = nbformat.v4.new_code_cell("# NBVAL_CHECK_OUTPUT\nprint(1)", metadata={"tags": [KEEP_TAG]})
    kept.outputs = [nbformat.v4.new_output("stream", name="stdout", text="1\n")]
    loose = nbformat.v4.new_code_cell("2")
    loose.outputs = [nbformat.v4.new_output("execute_result", data={"text/plain": "2"}, execution_count=1)]
    loose.execution_count = 1
    kept.metadata["execution"] = {"iopub.status.busy": "2026-01-01T00:00:00Z"}
    nb.cells = [kept, loose]
    path = tmp_path / "01_x.ipynb"
    nbformat.write(nb, path)
    assert stray_outputs(path) == [0, 1]
    assert strip_outputs(path) is True
    assert stray_outputs(path) == []
    back = nbformat.read(path, as_version=4)
    assert back.cells[0].outputs[0]["text"] == "1\n"
    assert "execution" not in back.cells[0].metadata
    assert strip_outputs(path) is False


# ------------------------------------------------------------- the executed pages
# What a reader of the report sees: the notebooks as the pipeline executed and
# exported them (the session's one `pneusid run`, tests/conftest.py `report`).
_RESULT = re.compile(r'jp-OutputArea-executeResult"\s+data-mime-type="([^"]+)"')
_OUTPUT = re.compile(r'<div class="jp-OutputArea-child.*?</div>\s*</div>', re.S)


def _shown_text(page: str) -> str:
    """The text of every output area of an exported page, tags removed."""
    return html.unescape(re.sub(r"<[^>]+>", " ", "\n".join(_OUTPUT.findall(page))))


@pytest.mark.slow
@pytest.mark.parametrize("name", [p.stem for p in NOTEBOOKS])
def test_executed_pages_show_no_stray_return_value_or_absolute_path(report, name):
    page = (report / "notebooks" / f"{name}.code.html").read_text()
    # a cell's value shown as bare text is a return value left as its last expression
    # (tables are shown as HTML, figures as images, everything else printed)
    kinds = set(_RESULT.findall(page))
    assert kinds <= {"text/html", "image/png"}, f"{name}: a cell shows a bare return value ({sorted(kinds)})"
    shown = _shown_text(page)
    assert "PosixPath(" not in shown and "WindowsPath(" not in shown, name
    root = str(Path(__file__).resolve().parents[1])
    for absolute in (str(report.resolve()), str(report), root, str(Path.home())):
        assert absolute not in shown, f"{name}: an output shows the absolute path {absolute}"


def test_the_page_check_sees_a_stray_path_tuple(tmp_path):
    # the check above, on a page exported from a notebook whose last cell returns paths
    from nbconvert import HTMLExporter

    nb = nbformat.v4.new_notebook()
    cell = nbformat.v4.new_code_cell("(Path('/x/a.csv'), Path('/x/a.json'))")
    cell.outputs = [nbformat.v4.new_output("execute_result", execution_count=1, data={
        "text/plain": f"(PosixPath('{tmp_path}/a.csv'), PosixPath('{tmp_path}/a.json'))"})]
    nb.cells = [cell]
    page, _ = HTMLExporter().from_notebook_node(nb)
    assert _RESULT.findall(page) == ["text/plain"]
    assert "PosixPath(" in _shown_text(page) and str(tmp_path) in _shown_text(page)
