"""runstore: first call writes, a rerun verifies, a differing rerun is refused."""

import numpy as np
import pytest

from pneusid.errors import LogFormatError
from pneusid.logs import read_manifest
from pneusid.rig import Rig
from pneusid.runstore import store_run

U = [255.0] * 30 + [0.0] * 10 + [-255.0] * 30


def test_write_then_verify(tmp_path):
    log = Rig(seed=2).run(U, kind="identification", run_id="r1")
    first = store_run(log, tmp_path / "runs", run_id="mine")
    assert first.run_id == "mine" and (tmp_path / "runs" / "mine.csv").is_file()
    np.testing.assert_array_equal(first.position_mm, log.position_mm)
    again = store_run(Rig(seed=2).run(U, kind="identification", run_id="r1"), tmp_path / "runs", run_id="mine")
    np.testing.assert_array_equal(again.position_mm, first.position_mm)
    assert [e.id for e in read_manifest(tmp_path / "runs")] == ["mine"]


def test_a_rerun_that_differs_is_refused(tmp_path):
    store_run(Rig(seed=2).run(U, kind="identification", run_id="r1"), tmp_path)
    other = Rig(seed=2).run(U[::-1], kind="identification", run_id="r1")
    with pytest.raises(LogFormatError, match="r1.csv: column 'u_pwm' row 1"):
        store_run(other, tmp_path)


def test_needs_an_entry(tmp_path):
    log = Rig(seed=2).run(U, kind="identification", run_id="r1")
    with pytest.raises(TypeError, match="manifest entry"):
        store_run(type(log)(data=log.data, ts_s=log.ts_s, path=log.path, entry=None), tmp_path)
