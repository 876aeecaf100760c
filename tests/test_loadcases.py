"""Load cases on the simulated rig: structure, computed indices, paper columns, bad input."""

from __future__ import annotations

import dataclasses

import control
import numpy as np
import pandas as pd
import pytest

from pneusid.errors import PneusidError
from pneusid.gains import build_gains, read_gains, write_gains
from pneusid.loadcases import (
    LOAD_CASES,
    METRIC_OPTIONS,
    PAPER_INDICES,
    PAPER_TABLE2,
    PAPER_TABLE3_HORIZONTAL,
    PAPER_TABLE4_VERTICAL,
    PROFILES,
    LoadCaseResult,
    paper_indices,
    run_id,
    run_load_cases,
    write_runs,
)
from pneusid.logs import MANIFEST_NAME, Provenance, read_log, read_manifest, write_log
from pneusid.metrics import multistep_metrics, step_metrics
from pneusid.ident.modelfile import PAPER_EQ1
from pneusid.observer import PAPER_OBSERVER_POLES, design_observer
from pneusid.pfc import design_pfc

# The single step at the paper's 5 s (10 kg vertical settles after ~3 s); the
# multi-step run shortened to keep the file fast (the full 18 s is the notebook's).
SINGLE_S = 5.0
MULTI_S = 1.2


@pytest.fixture(scope="module")
def gains(tmp_path_factory):
    d = design_pfc(PAPER_EQ1, lam=0.95, n1=2)
    o = design_observer(d.A, d.C, PAPER_OBSERVER_POLES)
    path = write_gains(tmp_path_factory.mktemp("gains") / "gains.json", build_gains(d, o, model=PAPER_EQ1))
    return read_gains(path)


@pytest.fixture(scope="module")
def result(gains):
    # The machinery, on the uncalibrated twin (RigParameters()), where every case settles
    # within the 5 s run. On the shipped twin calibrated to Tables 2-4 (the default), the
    # paper's controller hovers 1-2 mm above the setpoint at the edge of the 2 % band, so
    # some cases do not settle in 5 s (NaN, "not settled"): tests/test_end_to_end.py
    # checks the shipped twin against the paper's targets.
    from pneusid.rig import RigParameters

    return run_load_cases(gains, single_duration_s=SINGLE_S, multi_duration_s=MULTI_S,
                          rig=RigParameters())


def test_eight_cases_one_row_each_all_indices_finite(result):
    assert isinstance(result, LoadCaseResult)
    t = result.table
    assert len(LOAD_CASES) == 8
    assert len(t) == 8
    assert list(zip(t["load_kg"], t["orientation"])) == [(c.load_kg, c.orientation) for c in LOAD_CASES]
    for col in PAPER_INDICES:
        assert np.all(np.isfinite(t[col].to_numpy(dtype=float))), col
    assert set(t["provenance"]) == {"simulated"}
    assert len(result.runs) == 16
    assert set(p for (_, _, p) in result.runs) == set(PROFILES)


def test_paper_columns_are_the_paper_constants(result):
    t = result.table.set_index(["load_kg", "orientation"])
    for c in PAPER_INDICES:
        assert t.loc[(0.0, "horizontal"), f"paper_{c}"] == PAPER_TABLE2["experiment"][c]
        assert np.isnan(t.loc[(0.0, "vertical"), f"paper_{c}"])
        for load in (1.0, 5.0, 10.0):
            assert t.loc[(load, "horizontal"), f"paper_{c}"] == PAPER_TABLE3_HORIZONTAL[load][c]
            assert t.loc[(load, "vertical"), f"paper_{c}"] == PAPER_TABLE4_VERTICAL[load][c]
    assert t.loc[(0.0, "horizontal"), "paper_source"] == "Table 2 (experiment)"
    assert t.loc[(10.0, "vertical"), "paper_source"] == "Table 4"
    # The paper's numbers are never ours: our columns differ from them somewhere.
    ours = t[list(PAPER_INDICES)].to_numpy(dtype=float)
    paper = t[[f"paper_{c}" for c in PAPER_INDICES]].to_numpy(dtype=float)
    assert not np.allclose(ours[np.isfinite(paper)], paper[np.isfinite(paper)])


def test_paper_indices_for_other_loads_are_absent():
    assert paper_indices(2.0, "horizontal") == (None, "none")


def test_indices_recomputed_from_the_log(result):
    log = result.runs[(5.0, "vertical", "single-step")]
    assert log.is_simulated and log.entry.load_kg == 5.0 and log.entry.orientation == "vertical"
    row = result.table.set_index(["load_kg", "orientation"]).loc[(5.0, "vertical")]
    y, t = log.position_mm, log.time_s
    m = step_metrics(t, y, r_final=100.0, y_initial=y[0], u=log.u_pwm, options=METRIC_OPTIONS)
    for c in (*PAPER_INDICES, "overshoot_percent", "peak_abs_u"):
        assert row[c] == pytest.approx(getattr(m, c), rel=1e-12, nan_ok=True)


def test_every_row_is_its_own_log_by_the_definitions(result):
    """Each case's indices, recomputed from its single-step log without
    pneusid.metrics: rise 10-90 % and 2 % settling as control.step_info defines
    them (on y - y(0), so the step is measured from where the rod started), ess
    over the final 10 samples, IAE = Ts Σ|r - y|. A row holding the paper's
    number, or another case's, fails."""
    table = result.table.set_index(["load_kg", "orientation"])
    assert len(table) == len(LOAD_CASES) == 8
    for case in LOAD_CASES:
        row = table.loc[(case.load_kg, case.orientation)]
        log = result.runs[(case.load_kg, case.orientation, "single-step")]
        assert (log.entry.load_kg, log.entry.orientation) == (case.load_kg, case.orientation)
        y, r, t = log.position_mm, log.setpoint_mm, log.time_s
        ts = t[1] - t[0]
        np.testing.assert_allclose(np.diff(t), ts, rtol=1e-9)
        step = r[-1] - y[0]
        assert step == pytest.approx(100.0, abs=0.5)  # a 100 mm step from (about) 0
        info = control.step_info(y - y[0], T=t - t[0], yfinal=step,
                                 SettlingTimeThreshold=0.02, RiseTimeLimits=(0.1, 0.9))
        expected = {
            "rise_time_s": info["RiseTime"],
            "settling_time_s": info["SettlingTime"],
            "steady_state_error_percent": 100 * abs(r[-1] - np.mean(y[-10:])) / abs(step),
            "iae_mm_s": ts * np.sum(np.abs(r - y)),
            "peak_abs_u": np.max(np.abs(log.u_pwm)),
        }
        for c, value in expected.items():
            # the same samples: times agree exactly, sums to round-off
            assert row[c] == pytest.approx(value, rel=1e-9, abs=1e-12), (case, c)


def test_multistep_table_per_step_of_each_run(result):
    ms = result.multistep
    log = result.runs[(0.0, "horizontal", "multi-step")]
    expected = multistep_metrics(log.time_s, log.position_mm, log.setpoint_mm, u=log.u_pwm,
                                 options=METRIC_OPTIONS)
    got = ms[(ms["load_kg"] == 0.0) & (ms["orientation"] == "horizontal")].reset_index(drop=True)
    pd.testing.assert_frame_equal(got[expected.columns], expected)
    assert set(ms["provenance"]) == {"simulated"}
    assert len(ms) == 8 * len(expected)


def test_vertical_10kg_is_slower_than_horizontal_10kg(result):
    t = result.table.set_index(["load_kg", "orientation"])
    assert t.loc[(10.0, "vertical"), "rise_time_s"] > t.loc[(10.0, "horizontal"), "rise_time_s"]
    assert t.loc[(10.0, "vertical"), "iae_mm_s"] > t.loc[(10.0, "horizontal"), "iae_mm_s"]


def test_deterministic_fresh_controller_per_case(gains, result):
    from pneusid.rig import RigParameters

    again = run_load_cases(gains, loads_kg=[10.0, 0.0], orientations=["vertical"],
                           single_duration_s=SINGLE_S, multi_duration_s=MULTI_S, rig=RigParameters())
    a = again.table.set_index(["load_kg", "orientation"])
    b = result.table.set_index(["load_kg", "orientation"]).loc[a.index]
    pd.testing.assert_frame_equal(a, b)  # order and previous cases do not leak state


def test_progress_called_per_case(gains):
    calls = []
    run_load_cases(gains, loads_kg=[1.0], single_duration_s=0.5, multi_duration_s=0.6,
                   progress=lambda done, total, case, s: calls.append((done, total, case.label())))
    assert calls == [(1, 2, "1 kg horizontal"), (2, 2, "1 kg vertical")]


def test_write_runs_publishes_raw_logs_and_a_rerun_rebuilds_the_folder(result, tmp_path):
    runs_dir = tmp_path / "runs" / "04_load_cases"
    paths = write_runs(result, runs_dir)
    assert len(paths) == 16 and paths == tuple(runs_dir / log.entry.file for log in result.runs.values())
    name = run_id(10.0, "vertical", "single-step")
    assert name == "closed-loop_pfc-o_10kg_vertical_single-step"
    back = read_log(runs_dir / f"{name}.csv")
    assert back.is_simulated and back.entry.kind == "closed-loop" and back.entry.controller == "PFC-O"
    np.testing.assert_array_equal(back.position_mm, result.runs[(10.0, "vertical", "single-step")].position_mm)
    assert len(read_manifest(runs_dir)) == 16
    # a rerun with fewer cases leaves exactly the new runs
    fewer = dataclasses.replace(result, runs={k: v for k, v in result.runs.items() if k[0] == 10.0})
    write_runs(fewer, runs_dir)
    assert sorted(e.id for e in read_manifest(runs_dir)) == sorted(log.entry.id for log in fewer.runs.values())
    assert sorted(p.name for p in runs_dir.iterdir()) == sorted(
        [MANIFEST_NAME] + [log.entry.file for log in fewer.runs.values()])
    assert [p.name for p in (tmp_path / "runs").iterdir()] == ["04_load_cases"]  # no staging folder left


def test_write_runs_refuses_measured_or_unlisted(result, tmp_path):
    log = result.runs[(0.0, "horizontal", "single-step")]
    measured = dataclasses.replace(log.entry, provenance=Provenance("measured"))
    folder = tmp_path / "experiments"
    folder.mkdir()
    write_log(folder / measured.file, log.data, measured)
    snapshot = {p.name: p.read_bytes() for p in folder.iterdir()}
    with pytest.raises(FileExistsError, match="is measured, not simulated; refusing"):
        write_runs(result, folder)
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == snapshot

    runs = tmp_path / "runs"
    write_runs(result, runs)
    (runs / "notes.txt").write_text("mine")
    with pytest.raises(FileExistsError, match="'notes.txt', which its manifest does not list"):
        write_runs(result, runs)
    assert (runs / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"orientations": ["sideways"]}, "orientations must be one of 'horizontal', 'vertical'; got 'sideways'"),
        ({"loads_kg": [1.0, -5.0]}, r"loads_kg must be a finite number >= 0; got -5.0"),
        ({"loads_kg": [1.0, float("nan")]}, r"loads_kg must be finite; entry 1 is nan"),
        ({"loads_kg": []}, "at least one load"),
        ({"loads_kg": [1.0, 1.0]}, "must not repeat"),
        ({"single_duration_s": 0.0}, "single_duration_s must be a finite number > 0; got 0.0"),
        ({"step_mm": -1.0}, r"step_mm must be a finite number > 0 and <= 200; got -1.0"),
        ({"step_mm": 250.0}, r"step_mm must be a finite number > 0 and <= 200; got 250.0"),
    ],
)
def test_bad_inputs(gains, kwargs, match):
    with pytest.raises(PneusidError, match=match):
        run_load_cases(gains, **kwargs)


def test_bad_types(gains):
    with pytest.raises(TypeError, match="gains must be a pneusid.gains.Gains"):
        run_load_cases(object())
    with pytest.raises(TypeError, match="progress must be"):
        run_load_cases(gains, loads_kg=[0.0], progress="yes")
    with pytest.raises(TypeError, match="unexpected keyword"):
        run_load_cases(gains, load_kg=[0.0])
    with pytest.raises(TypeError, match=r"single_duration_s must be a real number; got '5' \(str\)"):
        run_load_cases(gains, single_duration_s="5")
    with pytest.raises(TypeError, match="result must be a LoadCaseResult"):
        write_runs({}, "unused")


def test_the_old_name_compare_still_works_for_one_release_and_names_the_new_one():
    import pneusid.loadcases as lc

    with pytest.warns(DeprecationWarning, match=r"pneusid\.loadcases\.compare is deprecated: "
                                                 r"call it pneusid\.loadcases\.compare_designs"):
        old = lc.compare
    assert old is lc.compare_designs and "compare" not in lc.__all__
