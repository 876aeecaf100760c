"""A defective log stops notebook 02 at its data-check cell with the clear LogFormatError.

The shipped logs are copied into tmp_path and the defect is made in the copy only.
"""

import re
import shutil
from pathlib import Path

import pytest

from pneusid.logs import find_run, read_manifest
from pneusid.pipeline import PipelineError, run_notebook

ROOT = Path(__file__).parents[1]
SHIPPED = ROOT / "data" / "experiments"
NOTEBOOK = ROOT / "notebooks" / "02_identification.ipynb"
RUN_ID = "identification_0kg_horizontal_rig2"   # the notebook's default RUN_ID
ROW = 1234                                 # 1-based data row of the defect


def _copy_with_defect(tmp_path: Path, defect: str) -> Path:
    data = tmp_path / "experiments"
    shutil.copytree(SHIPPED, data)
    entry = next(e for e in read_manifest(data) if e.id == RUN_ID)
    log = data / entry.file
    lines = log.read_text().splitlines(keepends=True)
    header = lines[0].rstrip("\n").split(",")
    if defect == "nan":
        cells = lines[ROW].rstrip("\n").split(",")
        cells[header.index("position_mm")] = "nan"
        lines[ROW] = ",".join(cells) + "\n"
    else:  # a misspelt column name
        lines[0] = lines[0].replace("position_mm", "positon_mm", 1)
    log.write_text("".join(lines))
    return data


@pytest.mark.slow
@pytest.mark.parametrize(
    "defect, detail",
    [
        ("nan", rf"column 'position_mm', row {ROW}: expected a number, found NaN"),
        ("misspelt", r"required column 'position_mm' is missing; found column 'positon_mm'"),
    ],
)
def test_defective_log_stops_at_the_data_check_cell(tmp_path, defect, detail):
    data = _copy_with_defect(tmp_path, defect)
    with pytest.raises(PipelineError) as info:
        run_notebook(NOTEBOOK, data_dir=data, report_dir=tmp_path / "rep", timeout_s=120)
    message = str(info.value)
    assert "02_identification.ipynb" in message
    assert "# Data check" in message, message          # the cell that failed is the data check
    assert "LogFormatError" in message, message
    assert f"{RUN_ID}.csv" in message and re.search(detail, message), message
    # nothing downstream ran: no model was written
    assert not (tmp_path / "rep" / "model.json").exists()
    # the shipped logs are untouched and still read
    assert len(find_run(RUN_ID, SHIPPED).data) > 0
