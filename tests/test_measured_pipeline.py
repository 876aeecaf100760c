"""``pneusid run --data DIR`` on a folder of measured logs, end to end.

The folder is made by the shipped twin and written through pneusid.logs.write_log with
provenance "measured", as a rig's logs would be, with only the columns a rig without a
pressure sensor records: an identification and a validation run (time, command, position)
and two closed-loop runs (and their setpoint). Notebooks 02-04 and 06 run on it:
identification, tuning, the load cases with the measured runs beside the twin's prediction,
and the calibration notebook, which says it cannot calibrate on logs without pressure.
"""

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pneusid.calibration import paper_gains
from pneusid.checkrun import check_run
from pneusid.cli import main
from pneusid.gains import read_gains
from pneusid.logs import ManifestEntry, Provenance, read_log, write_log
from pneusid.rig import PAPER_TWIN_FILE, Rig
from pneusid.rig.experiments import planned_excitation
from pneusid.simulate import closed_loop, multi_step, single_step

NOTEBOOKS = Path(__file__).parents[1] / "notebooks"
CLOSED_LOOP = {"my_step": (single_step(100.0, duration_s=3.0), 0.0, "horizontal"),
               "my_multistep": (multi_step((100.0, 150.0, 100.0), duration_s=4.5), 5.0, "vertical")}
BARE = ["time_s", "u_pwm", "position_mm", "setpoint_mm"]


def _write_measured(folder, log, run_id, columns):
    e = log.entry
    entry = ManifestEntry(run_id, f"{run_id}.csv", e.kind, e.ts_s, e.load_kg, e.orientation, e.controller,
                          Provenance("measured"), description="made by the twin, written as measured")
    return write_log(folder / entry.file, log.data[columns], entry)


@pytest.fixture(scope="module")
def measured_folder(tmp_path_factory):
    folder = tmp_path_factory.mktemp("my_logs")
    params = Rig.from_file(PAPER_TWIN_FILE).params
    for kind, seed in (("identification", 3), ("validation", 4)):
        u = planned_excitation(Rig(params, seed=seed), 3000, seed=seed, load_kg=0.0, orientation="horizontal")
        _write_measured(folder, Rig(params, seed=seed).run(u, kind=kind, run_id=kind, position_mm=100.0),
                        f"my_{kind}", ["time_s", "u_pwm", "position_mm"])
    for run_id, (r, load, orientation) in CLOSED_LOOP.items():
        log = closed_loop(paper_gains().controller(), Rig(params), r, initial_position_mm=50.0, load_kg=load,
                          orientation=orientation, reset_at_reading=True)
        _write_measured(folder, log, run_id, BARE)
    notebooks = tmp_path_factory.mktemp("notebooks")
    for stem in ("02_identification", "03_pfc_o_tuning", "04_load_cases", "06_twin_calibration"):
        shutil.copy(NOTEBOOKS / f"{stem}.ipynb", notebooks)
    return folder, notebooks


def test_a_missing_run_id_is_answered_with_the_ids_and_the_set(measured_folder, tmp_path, capsys):
    data, notebooks = measured_folder
    assert main(["run", "--data", str(data), "--out", str(tmp_path / "out"), "--notebooks", str(notebooks)]) == 2
    err = capsys.readouterr().err
    assert "no run 'identification_0kg_horizontal_rig2' for 02_identification.RUN_ID" in err
    assert "identification: 'my_identification'" in err and "closed-loop: 'my_step', 'my_multistep'" in err
    assert """--set '02_identification.RUN_ID="my_identification"'""" in err
    assert not (tmp_path / "out" / "notebooks").exists()  # refused before any notebook ran


@pytest.mark.slow
def test_the_report_puts_the_measured_runs_beside_the_prediction(measured_folder, tmp_path):
    data, notebooks = measured_folder
    out = tmp_path / "out"
    assert read_log(data / "my_step.csv").data.columns.tolist() == BARE  # no pressure sensor, no duties
    assert main(["run", "--data", str(data), "--out", str(out), "--notebooks", str(notebooks),
                 "--set", '02_identification.RUN_ID="my_identification"',
                 "--set", '02_identification.VALIDATION_ID="my_validation"']) == 0
    errors = pd.read_csv(out / "measured_runs_errors.csv")
    assert set(zip(errors.run_id, errors.prediction)) == {(r, p) for r in CLOSED_LOOP for p in ("twin", "linear")}
    # the report's figures are check_run's on the report's own gains and the shipped twin
    gains = read_gains(out / "gains.json")
    for run_id in CLOSED_LOOP:
        c = check_run(data / f"{run_id}.csv", gains)
        row = errors[(errors.run_id == run_id) & (errors.prediction == "twin")].iloc[0]
        np.testing.assert_allclose(row.position_rms_mm, c.errors.loc["twin", "position_rms_mm"], rtol=1e-12)
        assert (out / row.figure).stat().st_size > 10_000
    metrics = pd.read_csv(out / "measured_runs.csv")
    assert set(metrics.run_id) == set(CLOSED_LOOP)
    html = (out / "index.html").read_text(encoding="utf-8")
    load = html[html.index('id="load-cases"'):html.index('id="paper"')]
    assert "Measured closed-loop runs against the twin's prediction" in load
    assert "ours / paper" not in load  # the paper's tables are not the yardstick of your rig
    assert "labelled as the paper's" in load
    for run_id in CLOSED_LOOP:
        assert run_id in load and f"figures/measured/{run_id}.check.png" in load
    page = (out / "notebooks" / "02_identification.html").read_text(encoding="utf-8")
    assert "no p1_mpa (no pressure sensor)" in page
    page = (out / "notebooks" / "06_twin_calibration.html").read_text(encoding="utf-8")
    assert "have no p1_mpa, valve_a_duty, valve_b_duty column" in page
