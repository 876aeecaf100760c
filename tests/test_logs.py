"""Tests of pneusid.logs: round trips, the manifest, and every bad input."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pneusid import logs
from pneusid._files import sha256_of
from pneusid.errors import LogFormatError, ManifestError, PneusidError
from pneusid.logs import (
    CLOSED_LOOP_COLUMNS,
    MANIFEST_NAME,
    REQUIRED_COLUMNS,
    ManifestEntry,
    Provenance,
    RunLog,
    entry_from_dict,
    entry_to_dict,
    find_run,
    make_frame,
    read_log,
    read_manifest,
    write_log,
)

TS = 0.01
N = 400


def _frame(n: int = N, *, seed: int = 0, closed_loop: bool = False) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    u = rng.choice([-255.0, 0.0, 255.0], size=n)
    u[::7] = rng.uniform(-255, 255, size=u[::7].size)  # some non-level values too
    return make_frame(
        time_s=np.arange(n) * TS,
        u_pwm=u,
        valve_a_duty=np.where(u > 0, np.round(u), 0).astype(int),
        valve_b_duty=np.where(u < 0, np.round(-u), 0).astype(int),
        position_mm=100 + rng.standard_normal(n) * 30,
        p1_mpa=rng.uniform(0.1, 0.6, size=n) * (1 + 1e-13 * rng.standard_normal(n)),
        setpoint_mm=np.full(n, 100.0) if closed_loop else None,
        extra={"xhat_1": rng.standard_normal(n) * 1e-300, "note": ["ok"] * n},
    )


def _entry(run_id: str = "id01", *, kind: str = "identification", ts_s: float = TS,
           simulated: bool = False) -> ManifestEntry:
    prov = Provenance("simulated", simulator_version="0.1.0", seed=42) if simulated \
        else Provenance("measured")
    return ManifestEntry(run_id, f"{run_id}.csv", kind, ts_s, 5.0, "vertical",
                         "open-loop" if kind != "closed-loop" else "PFC-O", prov,
                         description="test run")


def _csv_lines(frame: pd.DataFrame) -> list[str]:
    return frame.to_csv(index=False, lineterminator="\n").splitlines()


def _write_text(tmp_path: Path, lines: list[str], name: str = "mine.csv") -> Path:
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p


def _set_cell(lines: list[str], row: int, column: str, text: str) -> list[str]:
    """Replace the cell of 1-based data `row` in `column` by `text`."""
    header = lines[0].split(",")
    j = header.index(column)
    cells = lines[row].split(",")
    cells[j] = text
    out = list(lines)
    out[row] = ",".join(cells)
    return out


def _leftovers(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if p.name.startswith("."))


# ---------------------------------------------------------------- round trips


def test_write_read_round_trip_is_bit_exact(tmp_path):
    frame = _frame()
    entry = _entry(simulated=True)
    out = write_log(tmp_path / entry.file, frame, entry)
    log = read_log(out)
    assert isinstance(log, RunLog)
    assert log.entry == entry
    assert log.ts_s == entry.ts_s
    assert log.is_simulated and log.run_id == "id01" and len(log) == N
    assert list(log.data.columns) == list(frame.columns)
    for col in frame.columns:
        if col == "note":
            assert log.data[col].tolist() == frame[col].tolist()
        else:
            expected = frame[col].to_numpy(dtype=np.float64)
            got = log.data[col].to_numpy(dtype=np.float64)
            assert np.array_equal(got.view(np.uint64), expected.view(np.uint64)), col
    assert np.array_equal(log.time_s, frame["time_s"].to_numpy())
    assert np.array_equal(log.u_pwm, frame["u_pwm"].to_numpy())
    assert np.array_equal(log.position_mm, frame["position_mm"].to_numpy())
    assert log.setpoint_mm is None
    assert _leftovers(tmp_path) == []


def test_manifest_written_and_appended(tmp_path):
    e1, e2 = _entry("a"), _entry("b", simulated=True)
    write_log(tmp_path / e1.file, _frame(seed=1), e1)
    write_log(tmp_path / e2.file, _frame(seed=2), e2)
    doc = json.loads((tmp_path / MANIFEST_NAME).read_text())
    assert doc["format"] == "pneusid-manifest" and doc["version"] == 1
    assert [r["id"] for r in doc["runs"]] == ["a", "b"]
    assert read_manifest(tmp_path) == (e1, e2)
    assert read_manifest(tmp_path / MANIFEST_NAME) == (e1, e2)
    assert find_run("b", tmp_path).entry == e2
    assert not find_run("a", tmp_path).is_simulated


def test_closed_loop_round_trip_and_missing_setpoint(tmp_path):
    e = _entry("cl1", kind="closed-loop")
    log = read_log(write_log(tmp_path / e.file, _frame(closed_loop=True), e))
    assert np.array_equal(log.setpoint_mm, np.full(N, 100.0))
    assert e.required_columns == ("time_s", "u_pwm", "position_mm", "setpoint_mm")  # measured
    assert _entry("cl3", kind="closed-loop", simulated=True).required_columns == CLOSED_LOOP_COLUMNS
    e2 = _entry("cl2", kind="closed-loop")
    with pytest.raises(LogFormatError, match=r"cl2\.csv.*'setpoint_mm' is missing"):
        write_log(tmp_path / e2.file, _frame(), e2)
    assert not (tmp_path / e2.file).exists()


def test_entry_dict_round_trip():
    for e in (_entry(), _entry("x", simulated=True, kind="validation")):
        d = entry_to_dict(e)
        assert json.loads(json.dumps(d)) == d
        assert entry_from_dict(d) == e


def test_foreign_csv_without_manifest(tmp_path):
    frame = _frame(n=50)
    rng = np.random.default_rng(5)
    frame["time_s"] = 3.0 + np.cumsum(np.full(50, 0.02) + rng.uniform(-1e-4, 1e-4, 50))
    p = _write_text(tmp_path, _csv_lines(frame[list(REQUIRED_COLUMNS)]))
    log = read_log(p)
    assert log.entry is None and not log.is_simulated and log.run_id is None
    assert log.ts_s == np.median(np.diff(frame["time_s"].to_numpy()))


def test_csv_not_named_by_manifest_reads_without_entry(tmp_path):
    e = _entry("a")
    write_log(tmp_path / e.file, _frame(), e)
    p = _write_text(tmp_path, _csv_lines(_frame(n=30)), name="other.csv")
    log = read_log(p)
    assert log.entry is None
    assert log.ts_s == np.median(np.diff(log.time_s))


def test_write_without_entry_writes_no_manifest(tmp_path):
    write_log(tmp_path / "loose.csv", _frame(n=20), None)
    assert not (tmp_path / MANIFEST_NAME).exists()
    assert read_log(tmp_path / "loose.csv").entry is None


def test_mapping_data_accepted(tmp_path):
    frame = _frame(n=20)
    write_log(tmp_path / "m.csv", {c: frame[c].to_numpy() for c in REQUIRED_COLUMNS}, None)
    assert len(read_log(tmp_path / "m.csv")) == 20


# ------------------------------------------------------------- bad log files


def test_missing_file(tmp_path):
    with pytest.raises(LogFormatError, match=r"nothere\.csv: log file not found"):
        read_log(tmp_path / "nothere.csv")


def test_empty_file_zero_bytes(tmp_path):
    p = tmp_path / "empty.csv"
    p.write_bytes(b"")
    with pytest.raises(LogFormatError, match=r"empty\.csv: empty file"):
        read_log(p)


def test_header_only(tmp_path):
    p = _write_text(tmp_path, [",".join(REQUIRED_COLUMNS)], name="hdr.csv")
    with pytest.raises(LogFormatError, match=r"hdr\.csv: empty file \(a header but no data rows\)"):
        read_log(p)


def test_misspelt_column_suggests_match(tmp_path):
    lines = _csv_lines(_frame(n=10))
    lines[0] = lines[0].replace("position_mm", "positon_mm")
    p = _write_text(tmp_path, lines, name="typo.csv")
    with pytest.raises(LogFormatError,
                       match=r"typo\.csv: .*'position_mm' is missing; found column 'positon_mm' "
                             r"-- did you mean 'position_mm'\?"):
        read_log(p)


def test_missing_column_without_close_match(tmp_path):
    frame = _frame(n=10).drop(columns=["p1_mpa"])
    p = _write_text(tmp_path, _csv_lines(frame), name="nop1.csv")
    with pytest.raises(LogFormatError, match=r"nop1\.csv: required column 'p1_mpa' is missing"):
        read_log(p)


def test_duplicated_column(tmp_path):
    lines = _csv_lines(_frame(n=10)[list(REQUIRED_COLUMNS)])
    lines = [line + "," + line.split(",")[1] for line in lines]
    p = _write_text(tmp_path, lines, name="dup.csv")
    with pytest.raises(LogFormatError, match=r"dup\.csv: column 'u_pwm' appears more than once"):
        read_log(p)


@pytest.mark.parametrize("column", ["time_s", "position_mm", "valve_b_duty"])
def test_non_numeric_cell_names_row_and_text(tmp_path, column):
    row = 17
    p = _write_text(tmp_path, _set_cell(_csv_lines(_frame(n=40)), row, column, "5xabc"))
    with pytest.raises(LogFormatError,
                       match=rf"mine\.csv, column '{column}', row {row}: expected a number, "
                             rf"found '5xabc'"):
        read_log(p)


def test_nan_cell(tmp_path):
    p = _write_text(tmp_path, _set_cell(_csv_lines(_frame(n=40)), 9, "p1_mpa", "NaN"))
    with pytest.raises(LogFormatError, match=r"mine\.csv, column 'p1_mpa', row 9: .*NaN"):
        read_log(p)


def test_blank_cell(tmp_path):
    p = _write_text(tmp_path, _set_cell(_csv_lines(_frame(n=40)), 23, "u_pwm", " "))
    with pytest.raises(LogFormatError, match=r"column 'u_pwm', row 23: .*blank cell"):
        read_log(p)


def test_short_row_reads_as_blank_cell(tmp_path):
    lines = _csv_lines(_frame(n=40)[list(REQUIRED_COLUMNS)])
    lines[5] = lines[5].rsplit(",", 1)[0]
    p = _write_text(tmp_path, lines)
    with pytest.raises(LogFormatError, match=r"column 'p1_mpa', row 5: .*blank cell"):
        read_log(p)


def test_row_with_too_many_fields(tmp_path):
    lines = _csv_lines(_frame(n=40)[list(REQUIRED_COLUMNS)])
    lines[7] += ",1.0"
    p = _write_text(tmp_path, lines)
    with pytest.raises(LogFormatError, match=r"mine\.csv: not a readable CSV: .*line 8"):
        read_log(p)


def test_infinite_cell(tmp_path):
    p = _write_text(tmp_path, _set_cell(_csv_lines(_frame(n=40)), 3, "position_mm", "inf"))
    with pytest.raises(LogFormatError, match=r"column 'position_mm', row 3: expected a finite"):
        read_log(p)


def test_time_going_backwards(tmp_path):
    frame = _frame(n=40)
    t = frame["time_s"].to_numpy().copy()
    t[12] = t[10]  # row 13 is earlier than row 12
    frame["time_s"] = t
    p = _write_text(tmp_path, _csv_lines(frame))
    with pytest.raises(LogFormatError, match=r"column 'time_s', row 13: time goes backwards"):
        read_log(p)


def test_duplicated_time_stamp(tmp_path):
    frame = _frame(n=40)
    t = frame["time_s"].to_numpy().copy()
    t[30] = t[29]
    frame["time_s"] = t
    p = _write_text(tmp_path, _csv_lines(frame))
    with pytest.raises(LogFormatError, match=r"column 'time_s', row 31: duplicated time stamp"):
        read_log(p)


def test_sampling_jitter_shows_ts_and_worst_interval(tmp_path):
    frame = _frame(n=100)
    t = frame["time_s"].to_numpy().copy()
    t[60:] += 0.3 * TS  # interval rows 60 -> 61 is 30 % long
    frame["time_s"] = t
    p = _write_text(tmp_path, _csv_lines(frame))
    ts = np.median(np.diff(t))
    worst = t[60] - t[59]
    with pytest.raises(LogFormatError,
                       match=rf"row 61: sampling jitter .* measured Ts = {ts:.6g} s, worst "
                             rf"interval {worst:.6g} s between rows 60 and 61"):
        read_log(p)
    assert read_log(p, jitter_tolerance=0.5).ts_s == ts


def test_bad_jitter_tolerance(tmp_path):
    with pytest.raises(LogFormatError, match="jitter_tolerance must be in"):
        read_log(tmp_path / "x.csv", jitter_tolerance=1.5)
    with pytest.raises(TypeError, match="jitter_tolerance must be a number"):
        read_log(tmp_path / "x.csv", jitter_tolerance="5%")


def test_u_pwm_out_of_range(tmp_path):
    p = _write_text(tmp_path, _set_cell(_csv_lines(_frame(n=40)), 8, "u_pwm", "300"))
    with pytest.raises(LogFormatError,
                       match=r"column 'u_pwm', row 8: expected -255\.\.255 PWM counts, found 300\.0"):
        read_log(p)


@pytest.mark.parametrize("column, text", [("valve_a_duty", "-1"), ("valve_b_duty", "256")])
def test_duty_out_of_range(tmp_path, column, text):
    lines = _csv_lines(_frame(n=40))
    lines = _set_cell(_set_cell(lines, 4, "valve_a_duty", "0"), 4, "valve_b_duty", "0")
    p = _write_text(tmp_path, _set_cell(lines, 4, column, text))
    with pytest.raises(LogFormatError, match=rf"column '{column}', row 4: expected a duty in 0\.\.255"):
        read_log(p)


def test_both_valves_open(tmp_path):
    lines = _set_cell(_set_cell(_csv_lines(_frame(n=40)), 11, "valve_a_duty", "3"),
                      11, "valve_b_duty", "200")
    p = _write_text(tmp_path, lines)
    with pytest.raises(LogFormatError, match=r"mine\.csv, .*row 11: both valves open"):
        read_log(p)


# ----------------------------------------------------------------- manifest


def _manifest(tmp_path: Path, runs: list) -> Path:
    p = tmp_path / MANIFEST_NAME
    p.write_text(json.dumps({"format": "pneusid-manifest", "version": 1, "runs": runs}))
    return p


def test_manifest_ts_disagrees_with_data(tmp_path):
    frame = _frame(n=40)
    _write_text(tmp_path, _csv_lines(frame), name="id01.csv")
    _manifest(tmp_path, [entry_to_dict(_entry("id01", ts_s=0.02))])
    with pytest.raises(ManifestError,
                       match=r"id01\.csv: manifest run 'id01' gives ts_s = 0\.02 s but the data "
                             r"are sampled at Ts = 0\.01 s"):
        read_log(tmp_path / "id01.csv")
    e = _entry("id02", ts_s=0.005)
    with pytest.raises(ManifestError, match=r"gives ts_s = 0\.005 s"):
        write_log(tmp_path / e.file, frame, e)
    assert not (tmp_path / e.file).exists()


def test_manifest_entry_with_missing_file(tmp_path):
    write_log(tmp_path / "a.csv", _frame(), _entry("a"))
    _manifest(tmp_path, [entry_to_dict(_entry("a")), entry_to_dict(_entry("gone"))])
    with pytest.raises(ManifestError, match=r"runs\[1\] \('gone'\) names file 'gone\.csv', which is missing"):
        read_manifest(tmp_path)
    with pytest.raises(ManifestError, match=r"'gone'.*'gone\.csv', which is missing"):
        find_run("gone", tmp_path)
    assert find_run("a", tmp_path).run_id == "a"  # the other run still reads


def test_find_run_unknown_id_lists_known(tmp_path):
    write_log(tmp_path / "a.csv", _frame(seed=1), _entry("a"))
    write_log(tmp_path / "b.csv", _frame(seed=2), _entry("b"))
    with pytest.raises(ManifestError, match=r"no run 'c'; known ids: 'a', 'b'"):
        find_run("c", tmp_path)


def test_missing_manifest(tmp_path):
    with pytest.raises(ManifestError, match=r"manifest\.json: manifest not found"):
        read_manifest(tmp_path)


def test_manifest_invalid_json(tmp_path):
    (tmp_path / MANIFEST_NAME).write_text('{"format": "pneusid-manifest",\n "runs": [}')
    with pytest.raises(ManifestError, match=r"not valid JSON \(line 2"):
        read_manifest(tmp_path)


def test_manifest_wrong_format_and_version(tmp_path):
    (tmp_path / MANIFEST_NAME).write_text(json.dumps({"format": "other", "version": 1, "runs": []}))
    with pytest.raises(ManifestError, match=r"\$\.format: expected 'pneusid-manifest'; got 'other'"):
        read_manifest(tmp_path)
    (tmp_path / MANIFEST_NAME).write_text(
        json.dumps({"format": "pneusid-manifest", "version": 2, "runs": []}))
    with pytest.raises(ManifestError, match=r"\$\.version: unsupported manifest format version 2"):
        read_manifest(tmp_path)


@pytest.mark.parametrize("field, value, match", [
    ("kind", "calibration", r"runs\[0\]\.kind: 'calibration' is not one of"),
    ("orientation", "diagonal", r"runs\[0\]\.orientation"),
    ("ts_s", -0.01, r"runs\[0\]\.ts_s"),
    ("file", "sub/dir.csv", r"runs\[0\]\.file"),
    ("extra_key", 1, r"extra_key"),
])
def test_manifest_schema_errors_name_the_field(tmp_path, field, value, match):
    run = entry_to_dict(_entry())
    run[field] = value
    _manifest(tmp_path, [run])
    with pytest.raises(ManifestError, match=match):
        read_manifest(tmp_path, check_files=False)


def test_manifest_simulated_needs_version_and_seed(tmp_path):
    run = entry_to_dict(_entry(simulated=True))
    run["provenance"] = {"source": "simulated", "simulator_version": "0.1.0"}
    _manifest(tmp_path, [run])
    with pytest.raises(ManifestError, match=r"runs\[0\]\.provenance.*'seed' is a required"):
        read_manifest(tmp_path, check_files=False)


def test_manifest_duplicate_ids(tmp_path):
    a = entry_to_dict(_entry("a"))
    b = dict(a, file="b.csv")
    _manifest(tmp_path, [a, b])
    with pytest.raises(ManifestError, match=r"runs\[1\] repeats run id 'a' \(first at runs\[0\]\)"):
        read_manifest(tmp_path, check_files=False)


def test_read_log_with_malformed_manifest_beside(tmp_path):
    p = _write_text(tmp_path, _csv_lines(_frame(n=20)))
    (tmp_path / MANIFEST_NAME).write_text("not json")
    with pytest.raises(ManifestError, match="not valid JSON"):
        read_log(p)


def test_provenance_and_entry_validation():
    with pytest.raises(ManifestError, match=r"source must be one of .*got 'guessed'"):
        Provenance("guessed")
    with pytest.raises(ManifestError, match=r"simulated run needs provenance simulator_version"):
        Provenance("simulated", seed=1)
    with pytest.raises(ManifestError, match=r"simulated run needs provenance seed"):
        Provenance("simulated", simulator_version="0.1", seed=1.5)
    with pytest.raises(ManifestError, match=r"manifest entry 'x': kind: 'sweep' is not one of"):
        ManifestEntry("x", "x.csv", "sweep", 0.01, 0, "horizontal", "PI", Provenance("measured"))
    with pytest.raises(ManifestError, match=r"manifest entry 'x': load_kg"):
        ManifestEntry("x", "x.csv", "validation", 0.01, -1, "horizontal", "PI", Provenance("measured"))
    with pytest.raises(TypeError, match="provenance must be a Provenance"):
        ManifestEntry("x", "x.csv", "validation", 0.01, 1, "horizontal", "PI", "measured")


def test_errors_are_value_errors():
    assert issubclass(LogFormatError, PneusidError) and issubclass(PneusidError, ValueError)
    assert issubclass(ManifestError, ValueError)


# --------------------------------------------------------- write refusals


def test_refuses_to_overwrite_existing_log(tmp_path):
    e = _entry("a")
    p = write_log(tmp_path / e.file, _frame(seed=1), e)
    digest = sha256_of(p)
    manifest_before = (tmp_path / MANIFEST_NAME).read_text()
    loose = _entry("a2")
    with pytest.raises(FileExistsError, match=r"a\.csv: refusing to overwrite"):
        write_log(p, _frame(seed=2), None)
    # an entry with a new id but the same file name is refused by the manifest
    with pytest.raises(ManifestError, match=r"file 'a\.csv' is already named by run 'a'"):
        write_log(p, _frame(seed=2), dataclasses.replace(loose, file="a.csv"))
    # a file written behind the manifest's back is not overwritten either
    (tmp_path / "b.csv").write_text("precious")
    with pytest.raises(FileExistsError, match=r"b\.csv: refusing to overwrite"):
        write_log(tmp_path / "b.csv", _frame(), _entry("b"))
    assert (tmp_path / "b.csv").read_text() == "precious"
    assert sha256_of(p) == digest
    assert (tmp_path / MANIFEST_NAME).read_text() == manifest_before


def test_refuses_duplicate_run_id(tmp_path):
    write_log(tmp_path / "a.csv", _frame(), _entry("a"))
    e = ManifestEntry("a", "other.csv", "validation", TS, 0.0, "horizontal", "open-loop",
                      Provenance("measured"))
    with pytest.raises(ManifestError, match=r"run id 'a' is already in the manifest"):
        write_log(tmp_path / "other.csv", _frame(), e)
    assert not (tmp_path / "other.csv").exists()


def test_refuses_bad_data_and_writes_nothing(tmp_path):
    frame = _frame(n=40)
    frame.loc[20, "valve_b_duty"] = 9
    frame.loc[20, "valve_a_duty"] = 9
    e = _entry("bad")
    with pytest.raises(LogFormatError, match=r"bad\.csv, .*row 21: both valves open"):
        write_log(tmp_path / e.file, frame, e)
    frame = _frame(n=40)
    frame["position_mm"] = frame["position_mm"].astype(object)
    frame.loc[5, "position_mm"] = "oops"
    with pytest.raises(LogFormatError, match=r"column 'position_mm', row 6: expected a number, found 'oops'"):
        write_log(tmp_path / e.file, frame, e)
    frame = _frame(n=40)
    frame.loc[0, "p1_mpa"] = np.nan
    with pytest.raises(LogFormatError, match=r"column 'p1_mpa', row 1: expected a number, found NaN"):
        write_log(tmp_path / e.file, frame, e)
    assert list(tmp_path.iterdir()) == []


def test_entry_file_must_match_path(tmp_path):
    with pytest.raises(ManifestError, match=r"names file 'id01\.csv', but the log is written to 'x\.csv'"):
        write_log(tmp_path / "x.csv", _frame(), _entry())


def test_wrong_data_type(tmp_path):
    with pytest.raises(TypeError, match="data must be a pandas DataFrame or a mapping"):
        write_log(tmp_path / "x.csv", np.zeros((3, 6)), None)


def test_atomic_write_leaves_nothing_after_failure(tmp_path, monkeypatch):
    write_log(tmp_path / "a.csv", _frame(seed=1), _entry("a"))
    manifest_before = (tmp_path / MANIFEST_NAME).read_bytes()
    real_to_csv = pd.DataFrame.to_csv

    def half_then_fail(self, path_or_buf=None, **kw):
        real_to_csv(self.iloc[: len(self) // 2], path_or_buf, **kw)
        raise OSError("disk full (simulated)")

    monkeypatch.setattr(pd.DataFrame, "to_csv", half_then_fail)
    with pytest.raises(OSError, match="disk full"):
        write_log(tmp_path / "b.csv", _frame(seed=2), _entry("b"))
    assert not (tmp_path / "b.csv").exists()
    assert _leftovers(tmp_path) == []
    assert (tmp_path / MANIFEST_NAME).read_bytes() == manifest_before


def test_manifest_write_failure_leaves_old_manifest(tmp_path, monkeypatch):
    write_log(tmp_path / "a.csv", _frame(seed=1), _entry("a"))
    manifest_before = (tmp_path / MANIFEST_NAME).read_bytes()

    def fail(*args, **kwargs):
        raise OSError("simulated crash while writing the manifest")

    monkeypatch.setattr(json, "dumps", fail)  # the manifest writer (pneusid._files.write_json_document)
    with pytest.raises(OSError, match="simulated crash"):
        write_log(tmp_path / "b.csv", _frame(seed=2), _entry("b"))
    monkeypatch.undo()
    assert (tmp_path / MANIFEST_NAME).read_bytes() == manifest_before
    assert _leftovers(tmp_path) == []
    # the orphan log reads, without an entry, never an entry without a log
    assert read_log(tmp_path / "b.csv").entry is None
    assert [e.id for e in read_manifest(tmp_path)] == ["a"]


def test_make_frame_checks_lengths():
    with pytest.raises(LogFormatError, match=r"column 'p1_mpa' has 2 samples; expected 3"):
        make_frame(time_s=[0, 1, 2], u_pwm=[0, 0, 0], valve_a_duty=[0, 0, 0],
                   valve_b_duty=[0, 0, 0], position_mm=[0, 0, 0], p1_mpa=[0, 0])


def test_module_exports_exist():
    for name in logs.__all__:
        assert hasattr(logs, name), name
    assert re.fullmatch(r"manifest\.json", MANIFEST_NAME)


# ---------------------------------------------------------------- encodings and absurd values


@pytest.mark.parametrize(
    "encode, match",
    [
        (lambda t: t.encode("utf-16"), r"mine\.csv: UTF-16 text \(byte-order mark ff fe\); expected UTF-8"),
        (lambda t: t.encode("utf-32"), r"mine\.csv: UTF-32 text \(byte-order mark ff fe 00 00\); expected UTF-8"),
        (lambda t: t.encode("utf-16-be"), r"mine\.csv: NUL byte at offset 0 \(line 1\): binary data or UTF-16/32"),
        (lambda t: t.replace("0.01,", "0.01,\xb5", 1).encode("latin-1"),
         r"mine\.csv: not UTF-8 text \(byte 0xb5 at offset \d+, line 3\); expected a UTF-8 CSV -- if it was "
         r"saved as Latin-1 or Windows-1252, save it again as UTF-8"),
    ],
)
def test_not_utf8_says_what_was_expected(tmp_path, encode, match):
    text = "\n".join(_csv_lines(_frame(20))) + "\n"
    path = tmp_path / "mine.csv"
    path.write_bytes(encode(text))
    with pytest.raises(LogFormatError, match=match):
        read_log(path)


def test_utf8_with_bom_reads_like_without(tmp_path):
    text = "\n".join(_csv_lines(_frame(20))) + "\n"
    plain, bom = tmp_path / "plain.csv", tmp_path / "bom.csv"
    plain.write_bytes(text.encode("utf-8"))
    bom.write_bytes(text.encode("utf-8-sig"))
    pd.testing.assert_frame_equal(read_log(bom).data, read_log(plain).data)


@pytest.mark.parametrize(
    "column, text, match",
    [
        ("position_mm", "1e308", r"column 'position_mm', row 7: expected -10000\.\.10000 mm \(50 times the "
                                 r"paper's 200 mm stroke\), found 1e\+308"),
        ("position_mm", "-10000.5", r"column 'position_mm', row 7: .*found -10000\.5"),
        ("p1_mpa", "1e20", r"column 'p1_mpa', row 7: expected -100\.\.100 MPa \(100 times a pneumatic supply "
                           r"of 1 MPa\), found 1e\+20"),
        ("time_s", "1e300", r"column 'time_s', row 7: expected -1e\+06\.\.1e\+06 s .*found 1e\+300"),
    ],
)
def test_implausible_values_are_named_by_column_and_row(tmp_path, column, text, match):
    lines = _set_cell(_csv_lines(_frame(20)), 7, column, text)
    with pytest.raises(LogFormatError, match=match):
        read_log(_write_text(tmp_path, lines))


def test_the_bounds_are_inclusive_and_write_log_checks_them_too(tmp_path):
    from pneusid.logs import PLAUSIBLE_RANGES

    low, high, _, _ = PLAUSIBLE_RANGES["position_mm"]
    frame = _frame(20)
    frame.loc[3, "position_mm"] = high  # at the bound: reads
    lines = _csv_lines(frame)
    assert read_log(_write_text(tmp_path, lines)).position_mm[3] == high
    frame.loc[3, "position_mm"] = np.nextafter(high, np.inf)
    with pytest.raises(LogFormatError, match=r"new\.csv, column 'position_mm', row 4"):
        write_log(tmp_path / "new.csv", frame, None)
    assert not (tmp_path / "new.csv").exists()


def test_check_run_id_uses_the_schema_pattern():
    assert logs.check_run_id("a.b_c-1") == "a.b_c-1"
    for bad in ("", "-x", "a/b", "a b", 3):
        with pytest.raises(PneusidError, match=r"--run-id must be a run id of letters, digits and \._-"):
            logs.check_run_id(bad, "--run-id")


def test_a_manifest_of_another_name_is_refused(tmp_path):
    with pytest.raises(ManifestError, match=r"runs\.json must be named 'manifest\.json'"):
        write_log(tmp_path / "id01.csv", _frame(20), _entry(), manifest=tmp_path / "runs.json")
    assert list(tmp_path.iterdir()) == []


def test_a_measured_log_needs_only_what_a_rig_records(tmp_path):
    # a rig without a pressure sensor that logs the command, not the valve duties
    frame = _frame()[["time_s", "u_pwm", "position_mm"]]
    e = _entry("bare")
    log = read_log(write_log(tmp_path / e.file, frame, e))
    assert list(log.data.columns) == ["time_s", "u_pwm", "position_mm"]
    np.testing.assert_array_equal(log.position_mm, frame.position_mm.to_numpy())
    assert not log.has("p1_mpa") and log.has("u_pwm")
    with pytest.raises(LogFormatError, match=r"bare\.csv: no p1_mpa column"):
        log.p1_mpa
    # the checks that name file, column and row still apply to the columns it has
    lines = _set_cell(_csv_lines(frame), 7, "u_pwm", "300")
    (tmp_path / "bare.csv").unlink()
    _write_text(tmp_path, lines, "bare.csv")
    with pytest.raises(LogFormatError, match=r"bare\.csv, column 'u_pwm', row 7"):
        read_log(tmp_path / "bare.csv")
    e2 = _entry("half")
    with pytest.raises(LogFormatError, match=r"half\.csv: column 'valve_b_duty' is missing beside"):
        write_log(tmp_path / e2.file, _frame()[["time_s", "u_pwm", "valve_a_duty", "position_mm"]], e2)
    e3 = _entry("noy")
    with pytest.raises(LogFormatError, match=r"noy\.csv: required column 'position_mm' is missing"):
        write_log(tmp_path / e3.file, _frame()[["time_s", "u_pwm", "p1_mpa"]], e3)


def test_a_simulated_log_still_needs_every_column(tmp_path):
    e = _entry("sim", simulated=True)
    with pytest.raises(LogFormatError, match=r"sim\.csv: required column 'p1_mpa' is missing"):
        write_log(tmp_path / e.file, _frame().drop(columns="p1_mpa"), e)
