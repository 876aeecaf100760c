"""Tests of pneusid.ident.iddata: any CSV as identification data, every defect named."""

from __future__ import annotations

import numpy as np
import pytest

from pneusid.errors import LogFormatError, ParameterError
from pneusid.ident.iddata import IdData, read_csv_data
from pneusid.ident import arx


def _csv(path, header, rows):
    path.write_text(",".join(header) + "\n" + "".join(",".join(str(c) for c in r) + "\n" for r in rows))
    return path


def test_sample_time_from_a_time_column_and_any_input_range(tmp_path):
    t = np.arange(200) * 0.5
    rng = np.random.default_rng(0)
    u = 1000.0 * rng.standard_normal(200)  # far beyond the rig's ±255
    y = np.convolve(u, [0.0, 0.002, 0.001])[:200]
    p = _csv(tmp_path / "tank.csv", ["time", "flow", "level"], zip(t, u, y))
    d = read_csv_data(p, input_col="flow", output_col="level")
    assert d.ts_s == 0.5 and len(d) == 200 and d.path == p
    np.testing.assert_array_equal(d.u, u)
    m = arx(d, na=1, nb=2, nk=1)  # IdData is accepted like a RunLog
    assert m.ts_s == 0.5 and m.input_unit == "units of column flow"
    np.testing.assert_allclose(m.b, [0.0, 0.002, 0.001], atol=1e-10)
    with pytest.raises(ValueError, match="read-only"):
        d.u[0] = 1.0


def test_every_defect_is_named(tmp_path):
    good = [(0.0, 1.0, 2.0), (0.1, 2.0, 3.0), (0.2, 1.0, 2.5)]
    p = _csv(tmp_path / "d.csv", ["t", "a", "b"], good)
    with pytest.raises(LogFormatError, match=r"d\.csv: no column 'x' \(--output-col\); the header has 't', 'a', 'b'"):
        read_csv_data(p, input_col="a", output_col="x", ts_s=0.1)
    with pytest.raises(LogFormatError, match=r"d\.csv: no sample time: give --ts .* \(no column 'time_s'; the header"):
        read_csv_data(p, input_col="a", output_col="b", time_col="time_s")
    assert read_csv_data(p, input_col="a", output_col="b", time_col="t").ts_s == pytest.approx(0.1)
    jitter = _csv(tmp_path / "j.csv", ["time_s", "a", "b"], [(0.0, 1, 2), (0.1, 2, 3), (0.3, 1, 2), (0.4, 2, 1)])
    with pytest.raises(LogFormatError, match=r"j\.csv: column 'time_s' is not sampled at one rate \(interval at data row 3"):
        read_csv_data(jitter, input_col="a", output_col="b")
    blank = _csv(tmp_path / "blank.csv", ["a", "b"], [(1, 2), ("", 3), (2, 1)])
    with pytest.raises(LogFormatError, match=r"blank\.csv, column 'a', row 2: expected a number, found a blank cell"):
        read_csv_data(blank, input_col="a", output_col="b", ts_s=1.0)
    (tmp_path / "latin.csv").write_bytes("a,b\n1,2\n3,4\n".replace("b", "b\xe9").encode("latin-1"))
    with pytest.raises(LogFormatError, match=r"latin\.csv: not UTF-8 text"):
        read_csv_data(tmp_path / "latin.csv", input_col="a", output_col="b\xe9", ts_s=1.0)
    one = _csv(tmp_path / "one.csv", ["a", "b"], [(1, 2)])
    with pytest.raises(LogFormatError, match=r"one\.csv: 1 data row\(s\); identification needs at least 2"):
        read_csv_data(one, input_col="a", output_col="b", ts_s=1.0)
    with pytest.raises(LogFormatError, match=r"nope\.csv: file not found"):
        read_csv_data(tmp_path / "nope.csv", input_col="a", output_col="b", ts_s=1.0)
    with pytest.raises(ParameterError, match=r"--ts must be a finite number > 0; got 0\.0"):
        read_csv_data(p, input_col="a", output_col="b", ts_s=0.0)
    with pytest.raises(LogFormatError, match=r"data: input and output have 3 and 2 samples"):
        IdData(u=[1.0, 2.0, 3.0], y=[1.0, 2.0], ts_s=0.1)


def test_sample_time_of_rounded_stamps_is_their_span_over_the_intervals(tmp_path):
    # a 1 kHz DAQ whose clock is stored as float32: single intervals scatter by the rounding
    t = (np.arange(5000) * 1e-3).astype(np.float32).astype(float)
    assert abs(np.median(np.diff(t)) / 1e-3 - 1) > 1e-5  # the median interval carries the rounding (7e-5)
    rng = np.random.default_rng(1)
    u = rng.standard_normal(t.size)
    p = _csv(tmp_path / "daq.csv", ["time_s", "u", "y"], zip((repr(float(x)) for x in t), u, np.cumsum(u)))
    # the span errs by at most half a float32 step of the last stamp over 4999 intervals (5e-8)
    assert read_csv_data(p, input_col="u", output_col="y").ts_s == pytest.approx(1e-3, rel=5e-8)


def test_two_records_of_one_daq_agree_on_their_sample_time(benchmark_folder):
    # the EMPS records (real, read in place): the medians of diff(t) are 0.99998 and 1.00001 ms,
    # which refused the pulse record as validation data of the other
    from pneusid.ident.iddata import read_mat_data

    est, val = (read_mat_data(benchmark_folder / "emps" / name, input_col="vir", output_col="qm", time_col="t",
                              output_unit="m") for name in ("DATA_EMPS.mat", "DATA_EMPS_PULSES.mat"))
    assert est.ts_s == pytest.approx(1e-3, rel=1e-9) and val.ts_s == pytest.approx(est.ts_s, rel=1e-9)
    m = arx(est, na=2, nb=2, nk=1, validation=val, detrend="mean")  # accepted as validation data
    assert m.validation is not None and m.validation_trend is not None


@pytest.mark.parametrize("kind", ["gzip", "bz2", "lzma"])
def test_a_compressed_csv_reads_as_its_text(tmp_path, kind):
    import importlib

    rows = [(0.01 * k, float(k % 3), 0.5 * k) for k in range(50)]
    plain = _csv(tmp_path / "plain.csv", ["time_s", "u", "y"], rows)
    packed = tmp_path / "log.csv.z"  # the name does not matter: the first bytes say what it is
    packed.write_bytes(importlib.import_module(kind).compress(plain.read_bytes()))
    a, b = (read_csv_data(p, input_col="u", output_col="y") for p in (plain, packed))
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.y, b.y)
    assert a.ts_s == b.ts_s


def test_a_broken_or_archived_csv_is_named(tmp_path):
    import gzip
    import zipfile

    cut = tmp_path / "cut.csv.gz"
    whole = gzip.compress(b"t,u,y\n" + bytes(range(256)) * 40)  # cut in half: the stream ends before its end marker
    cut.write_bytes(whole[: len(whole) // 2])
    with pytest.raises(LogFormatError, match=r"cut\.csv\.gz: a gzip-compressed file that does not decompress"):
        read_csv_data(cut, input_col="u", output_col="y", ts_s=1.0)
    with zipfile.ZipFile(tmp_path / "logs.zip", "w") as z:
        z.writestr("a.csv", "u,y\n1,2\n")
    with pytest.raises(LogFormatError, match=r"logs\.zip: a zip archive .* extract the CSV"):
        read_csv_data(tmp_path / "logs.zip", input_col="u", output_col="y", ts_s=1.0)


def test_a_separator_at_the_end_of_every_row_shifts_no_column(tmp_path):
    # ROS bag exports end each data row with a comma: pandas alone takes the first column for the
    # index and every name then labels its right neighbour's values
    p = tmp_path / "ros.csv"
    p.write_text("t,u,y\n" + "".join(f"{0.01 * k:.2f},{k % 3},{10 + k}," + "\n" for k in range(20)))
    d = read_csv_data(p, input_col="u", output_col="y", time_col="t")
    np.testing.assert_array_equal(d.u, [k % 3 for k in range(20)])
    np.testing.assert_array_equal(d.y, [10 + k for k in range(20)])
    assert d.ts_s == pytest.approx(0.01)
    # a value past the last name would be lost: refused, the row named
    p.write_text("t,u,y\n" + "".join(f"{0.01 * k:.2f},{k % 3},{10 + k},{k}\n" for k in range(20)))
    with pytest.raises(LogFormatError, match=r"ros\.csv, row 1: 4 fields, but the header names 3 columns"):
        read_csv_data(p, input_col="u", output_col="y", time_col="t")


def test_a_file_without_a_column_row_names_its_columns_by_number(tmp_path):
    # DaISy's records and MATLAB's save -ascii: numbers only, here tab-separated with a tab and CR at each end
    rng = np.random.default_rng(2)
    m = rng.standard_normal((40, 3))
    p = tmp_path / "record.dat"
    p.write_bytes("".join("\t".join(f"  {x:.7e}" for x in row) + "\t\r\n" for row in m).encode())
    d = read_csv_data(p, input_col="1", output_col="3", ts_s=0.1)
    np.testing.assert_allclose(d.u, m[:, 0], rtol=1e-7)
    np.testing.assert_allclose(d.y, m[:, 2], rtol=1e-7)
    assert len(d) == 40  # the first line is data, not a header
    with pytest.raises(LogFormatError, match=r"record\.dat: no column '4' \(--output-col\); the file has no column "
                                             r"row, so its 3 columns are named by number: '1', '2', '3'"):
        read_csv_data(p, input_col="1", output_col="4", ts_s=0.1)


def test_a_daisy_record_reads_as_matlab_loads_it(benchmark_folder):
    path = benchmark_folder / "daisy" / "ballbeam.dat"  # real, read in place
    d = read_csv_data(path, input_col="1", output_col="2", ts_s=0.1)
    ref = np.loadtxt(path)
    np.testing.assert_array_equal(d.u, ref[:, 0])
    np.testing.assert_array_equal(d.y, ref[:, 1])
