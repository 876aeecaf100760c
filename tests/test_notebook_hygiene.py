"""Committed notebooks carry no output but the small checked cells."""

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
