"""Reading what real DAQs write: MATLAB .mat (v5, v7.3), LabVIEW .tdms, CSV dialects, units."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import scipy.io
import scipy.signal

from pneusid.errors import LogFormatError, ParameterError
from pneusid.ident.iddata import read_csv_data, read_data

EMPS = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "benchmarks" / "emps" / "DATA_EMPS.mat"
if not EMPS.is_file():  # a worktree sits one level deeper than the main checkout
    EMPS = Path("/work/shared/data/benchmarks/emps/DATA_EMPS.mat")

RNG = np.random.default_rng(17)
N = 200
U = RNG.standard_normal(N)
Y = np.cumsum(U) * 0.5
T = np.arange(N) * 0.002


# --------------------------------------------------------------------------- MATLAB .mat


def test_mat_v5_vectors_columns_and_time(tmp_path):
    p = tmp_path / "run.mat"
    scipy.io.savemat(p, {"u": U[:, None], "Y": np.c_[Y, -Y], "t": T[:, None]})
    d = read_data(p, input_col="u", output_col="Y[:,1]")
    np.testing.assert_array_equal(d.u, U)
    np.testing.assert_array_equal(d.y, -Y)
    assert d.ts_s == pytest.approx(0.002)
    # MATLAB's 1-based column is the same column
    np.testing.assert_array_equal(read_data(p, input_col="u", output_col="Y(:,1)").y, Y)
    with pytest.raises(LogFormatError, match=r"run\.mat: variable 'Y' \(--output-col\) is a 200x2 matrix; "
                                              r"expected a vector: name one column as Y\[:,k\]"):
        read_data(p, input_col="u", output_col="Y")
    with pytest.raises(LogFormatError, match=r"run\.mat: no variable 'y' \(--output-col\); the file has "
                                              r"'u' \(200x1\), 'Y' \(200x2\), 't' \(200x1\)"):
        read_data(p, input_col="u", output_col="y")
    with pytest.raises(LogFormatError, match=r"'Y\[:,2\]' \(--output-col\): variable 'Y' has 2 column\(s\)"):
        read_data(p, input_col="u", output_col="Y[:,2]")


def test_mat_v73_hdf5_reads_like_v5(tmp_path):
    h5py = pytest.importorskip("h5py")
    v5 = tmp_path / "v5.mat"
    scipy.io.savemat(v5, {"u": U[:, None], "y": Y[:, None], "t": T[:, None]})
    v73 = tmp_path / "v73.mat"
    # MATLAB -v7.3 writes HDF5 column-major: an N x 1 variable is a 1 x N dataset
    with h5py.File(v73, "w", userblock_size=512) as f:
        for name, arr in (("u", U), ("y", Y), ("t", T)):
            f.create_dataset(name, data=arr[None, :])
            f[name].attrs["MATLAB_class"] = np.bytes_("double")
        f.create_dataset("M", data=np.vstack([Y, 2 * Y]))  # a 200 x 2 MATLAB matrix
    a = read_data(v5, input_col="u", output_col="y")
    b = read_data(v73, input_col="u", output_col="y")
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.y, b.y)
    assert a.ts_s == b.ts_s
    np.testing.assert_array_equal(read_data(v73, input_col="u", output_col="M[:,1]").y, 2 * Y)


def test_mat_not_a_mat_file(tmp_path):
    p = tmp_path / "bad.mat"
    p.write_bytes(b"this is no matlab file at all" * 10)
    with pytest.raises(LogFormatError, match=r"bad\.mat: not a readable MATLAB \.mat file"):
        read_data(p, input_col="u", output_col="y", ts_s=1.0)


@pytest.mark.skipif(not EMPS.is_file(), reason=f"EMPS benchmark not present at {EMPS}")
def test_emps_benchmark_reads_in_mm():
    d = read_data(EMPS, input_col="vir", output_col="qm", output_unit="m")
    raw = scipy.io.loadmat(EMPS)
    np.testing.assert_allclose(d.y, raw["qm"].ravel() * 1e3)
    np.testing.assert_array_equal(d.u, raw["vir"].ravel())
    assert d.output_unit == "mm"
    t = raw["t"].ravel()
    assert d.ts_s == (t[-1] - t[0]) / (t.size - 1)  # the span over the intervals (rounded stamps)
    assert d.ts_s == pytest.approx(1e-3, rel=1e-9)  # the benchmark's 1 kHz


# --------------------------------------------------------------------------- LabVIEW .tdms


def _tdms(path, groups):
    from nptdms import ChannelObject, TdmsWriter

    with TdmsWriter(path) as w:
        w.write_segment([ChannelObject(g, name, np.asarray(data, dtype=float), properties=props)
                         for g, chans in groups.items() for name, (data, props) in chans.items()])


def test_tdms_waveform_increment_and_groups(tmp_path):
    pytest.importorskip("nptdms")
    p = tmp_path / "daq.tdms"
    _tdms(p, {"Measured": {"Valve": (U, {"wf_increment": 0.004}), "Position": (Y * 1000, {"wf_increment": 0.004})},
              "Other": {"Valve": (U, {}), "Position": (Y, {})}})
    with pytest.raises(LogFormatError, match=r"daq\.tdms: groups 'Measured', 'Other' all have channels 'Valve' "
                                              r"and 'Position'; give --group"):
        read_data(p, input_col="Valve", output_col="Position")
    d = read_data(p, input_col="Valve", output_col="Position", group="Measured", output_unit="um")
    assert d.ts_s == 0.004
    np.testing.assert_allclose(d.y, Y)
    assert d.output_unit == "mm"
    with pytest.raises(LogFormatError, match=r"no channel 'Pos' \(--output-col\) in group 'Other'; the file has "
                                              r"group 'Measured': 'Valve', 'Position'; group 'Other'"):
        read_data(p, input_col="Valve", output_col="Pos", group="Other")
    with pytest.raises(LogFormatError, match=r"no group 'X' \(--group\)"):
        read_data(p, input_col="Valve", output_col="Position", group="X")
    with pytest.raises(LogFormatError, match=r"daq\.tdms: no sample time"):
        read_data(p, input_col="Valve", output_col="Position", group="Other")


def test_tdms_time_channel_in_ms(tmp_path):
    pytest.importorskip("nptdms")
    p = tmp_path / "t.tdms"
    _tdms(p, {"g": {"u": (U, {}), "y": (Y, {}), "time": (T * 1e3, {})}})
    assert read_data(p, input_col="u", output_col="y", time_unit="ms").ts_s == pytest.approx(0.002)


# --------------------------------------------------------------------------- CSV dialects


def _rows(sep, decimal_t=T):
    return "\n".join(sep.join(repr(float(x)) for x in row) for row in zip(decimal_t, U, Y))


@pytest.mark.parametrize("sep", [";", "\t", "|", " "])
def test_csv_separator_sniffed_and_given(tmp_path, sep):
    p = tmp_path / "d.csv"
    p.write_text(sep.join(["time", "u", "y"]) + "\n" + _rows(sep) + "\n")
    for given in (None, sep):
        d = read_csv_data(p, input_col="u", output_col="y", sep=given)
        np.testing.assert_array_equal(d.u, U)
        np.testing.assert_array_equal(d.y, Y)
        assert d.ts_s == pytest.approx(0.002)
    if sep == "\t":  # as typed at a shell
        for typed in ("\\t", "tab"):
            np.testing.assert_array_equal(read_csv_data(p, input_col="u", output_col="y", sep=typed).y, Y)
    with pytest.raises(ParameterError, match=r"--sep ';;': expected one character"):
        read_csv_data(p, input_col="u", output_col="y", sep=";;")


def test_csv_header_block_detected_or_skipped(tmp_path):
    p = tmp_path / "daq.csv"
    block = "Recorder: XY-4000\nDate: 2026-12-18\nChannels; 3\n\n"
    p.write_text(block + "t_ms;valve;pos\n" + _rows(";", T * 1e3) + "\n")
    for skip in (None, 4):
        d = read_csv_data(p, input_col="valve", output_col="pos", time_col="t_ms", time_unit="ms", skip_rows=skip)
        np.testing.assert_array_equal(d.u, U)
        assert d.ts_s == pytest.approx(0.002)
    # the block detected by the rule "the line after which every line is numbers" names the real header
    with pytest.raises(LogFormatError, match=r"daq\.csv: no column 'x' \(--output-col\); the header \(column row "
                                              r"at line 5\) has 't_ms', 'valve', 'pos'"):
        read_csv_data(p, input_col="valve", output_col="x", ts_s=1.0)
    with pytest.raises(ParameterError, match=r"--skip-rows 900: .*daq\.csv has 205 lines"):
        read_csv_data(p, input_col="valve", output_col="pos", ts_s=1.0, skip_rows=900)


def test_csv_time_in_us_and_units(tmp_path):
    p = tmp_path / "um.csv"
    p.write_text("time_us,u,y_um\n" + _rows(",", T * 1e6) + "\n")
    d = read_csv_data(p, input_col="u", output_col="y_um", time_col="time_us", time_unit="us", output_unit="um",
                      input_unit="V")
    np.testing.assert_allclose(d.y, Y * 1e-3)
    assert (d.output_unit, d.input_unit) == ("mm", "V")
    assert d.ts_s == pytest.approx(0.002)
    # the same column read as s is 1e6 times too coarse but regular; read as m it is 1e6 larger
    assert read_csv_data(p, input_col="u", output_col="y_um", time_col="time_us").ts_s == pytest.approx(2000.0)
    np.testing.assert_allclose(read_csv_data(p, input_col="u", output_col="y_um", ts_s=1.0, output_unit="m").y,
                               Y * 1e3)
    with pytest.raises(ParameterError, match=r"--output-unit 'inch': expected one of um, mm, m, rad, V"):
        read_csv_data(p, input_col="u", output_col="y_um", ts_s=1.0, output_unit="inch")
    with pytest.raises(ParameterError, match=r"--time-unit 'min': expected one of s, ms, us"):
        read_csv_data(p, input_col="u", output_col="y_um", time_unit="min")


def test_options_that_do_not_apply(tmp_path):
    p = tmp_path / "run.mat"
    scipy.io.savemat(p, {"u": U, "y": Y})
    with pytest.raises(ParameterError, match=r"--sep applies to a CSV; .*run\.mat is a \.mat file"):
        read_data(p, input_col="u", output_col="y", ts_s=1.0, sep=";")
    with pytest.raises(LogFormatError, match=r"run\.mat: no sample time: give --ts .*the file has 'u', 'y'"):
        read_data(p, input_col="u", output_col="y")


# --------------------------------------------------------------------------- the command line


def test_identify_cli_reads_mat_with_units(tmp_path, capsys):
    from pneusid.cli import main

    p = tmp_path / "run.mat"
    # a first-order plant in m, identified from the .mat and stored in mm
    y = scipy.signal.lfilter([0.0, 0.002], [1.0, -0.9], U)
    scipy.io.savemat(p, {"u": U, "pos_m": y, "t": T})
    out = tmp_path / "m.json"
    rc = main(["identify", str(p), "--input-col", "u", "--output-col", "pos_m", "--output-unit", "m",
               "--na", "1", "--nb", "1", "--nk", "1", "-o", str(out), "--json"])
    assert rc == 0
    s = json.loads(capsys.readouterr().out)
    assert s["a"] == pytest.approx([1.0, -0.9], abs=1e-9)
    assert s["b"][1] == pytest.approx(2.0, rel=1e-9)  # 0.002 m per unit = 2 mm per unit
    assert main(["identify", str(p), "--na", "1", "--nb", "1", "--nk", "1", "-o", str(tmp_path / "x.json")]) != 0
    assert "a .mat file is foreign data: name its input and output with --input-col" in capsys.readouterr().err


# --------------------------------------------------------------------------- units travel with the model


def test_a_model_not_in_mm_is_refused_by_design_simulate_and_codegen(tmp_path, capsys):
    from pneusid.cli import main
    from pneusid.codegen import c_header
    from pneusid.gains import read_gains

    y_mm = scipy.signal.lfilter([0.0, 0.05], [1.0, -0.95], U)
    csv_path = tmp_path / "foreign.csv"
    csv_path.write_text("u,pos_um\n" + "".join(f"{float(a)!r},{float(b) * 1e3!r}\n" for a, b in zip(U, y_mm)))
    fit = ["--na", "1", "--nb", "1", "--nk", "1", "--ts", "0.01"]
    raw_model, mm_model = tmp_path / "raw.json", tmp_path / "mm.json"
    assert main(["identify", str(csv_path), "--input-col", "u", "--output-col", "pos_um", *fit,
                 "-o", str(raw_model), "--json"]) == 0
    assert main(["identify", str(csv_path), "--input-col", "u", "--output-col", "pos_um", "--output-unit", "um",
                 *fit, "-o", str(mm_model), "--json"]) == 0
    assert json.loads(raw_model.read_text())["units"]["output"] == "units of column pos_um"
    assert json.loads(mm_model.read_text())["units"]["output"] == "mm"
    capsys.readouterr()
    design = ["design", "--lam", "0.95", "--n1", "2", "--observer-poles", "0.3"]
    assert main([*design, "--model", str(raw_model), "-o", str(tmp_path / "g_raw.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0
    assert f"--model {raw_model}: the model's output is in 'units of column pos_um', expected mm" in err
    assert not (tmp_path / "g_raw.json").exists()
    gains = tmp_path / "g.json"
    assert main([*design, "--model", str(mm_model), "-o", str(gains)]) == 0
    # a gains file whose model says um (written before units were checked, or by hand) is refused too
    doc = json.loads(gains.read_text())
    assert doc["model"]["units"]["output"] == "mm"
    doc["model"]["units"]["output"] = "um"
    bad = tmp_path / "g_um.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(Exception, match=r"g_um\.json: the model's output is in 'um', expected mm .*C header"):
        c_header(read_gains(bad))
    capsys.readouterr()
    assert main(["simulate", "--gains", str(bad), "--plant", "rig", "--duration", "0.1"]) == 2
    assert "the model's output is in 'um', expected mm (the rig's position unit, in which the rig twin works)" \
        in capsys.readouterr().err
    assert main(["codegen", "--gains", str(bad), "-o", str(tmp_path / "x.h")]) == 2
    assert "the model's output is in 'um', expected mm" in capsys.readouterr().err
    assert not (tmp_path / "x.h").exists()


def test_a_model_commanded_in_volts_is_refused_by_codegen(tmp_path, capsys):
    # the C header saturates at ±255 PWM counts: a drive commanded in volts would be flashed with a 255 V limit
    from pneusid.cli import main

    y_mm = scipy.signal.lfilter([0.0, 0.05], [1.0, -0.95], U)
    csv_path = tmp_path / "drive.csv"
    csv_path.write_text("u,pos\n" + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(U, y_mm)))
    fit = ["--na", "1", "--nb", "1", "--nk", "1", "--ts", "0.01", "--output-unit", "mm"]
    for unit in ("V", "PWM"):
        assert main(["identify", str(csv_path), "--input-col", "u", "--output-col", "pos", "--input-unit", unit,
                     *fit, "-o", str(tmp_path / f"{unit}.json"), "--json"]) == 0
        assert main(["design", "--lam", "0.95", "--n1", "2", "--observer-poles", "0.3", "--no-load-cases",
                     "--model", str(tmp_path / f"{unit}.json"), "-o", str(tmp_path / f"g_{unit}.json")]) == 0
    capsys.readouterr()
    assert main(["codegen", "--gains", str(tmp_path / "g_V.json"), "-o", str(tmp_path / "v.h")]) == 2
    err = capsys.readouterr().err
    assert "g_V.json: the model's input is in 'V', expected PWM counts (the rig's command, in which the C header " \
           "works" in err and "--input-unit PWM" in err
    assert not (tmp_path / "v.h").exists()
    assert main(["codegen", "--gains", str(tmp_path / "g_PWM.json"), "-o", str(tmp_path / "pwm.h")]) == 0
    assert (tmp_path / "pwm.h").is_file()
