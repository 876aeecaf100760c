"""Tests of ``pneusid identify`` through pneusid.cli.main (bad values: test_cli_bad_input)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import scipy.signal

from pneusid.cli import main
from pneusid.ident.iddata import read_csv_data
from pneusid.ident import arx, arxstruc, selstruc
from pneusid.logs import make_frame, read_log
from pneusid.ident.modelfile import read_model

A = np.array([1.0, -1.932, 1.09, -0.1577])  # the paper's eq. (1)
B = np.array([0.0, 0.001269, 0.0004517, -0.0003498])
DRYER = Path(__file__).parent / "data" / "dryer.dat"


def _write_log(path, seed, n=1500, u=None):
    rng = np.random.default_rng(seed)
    if u is None:
        # continuous-step-like levels +255 / 0 / -255 held for random run lengths
        levels = rng.choice([255.0, 0.0, -255.0], size=n // 20 + 1)
        u = np.repeat(levels, 20)[:n]
    y = scipy.signal.lfilter(B, A, u) + scipy.signal.lfilter([1.0], A, 0.01 * rng.standard_normal(n))
    frame = make_frame(time_s=np.arange(n) * 0.01, u_pwm=u, valve_a_duty=np.where(u > 0, u, 0),
                       valve_b_duty=np.where(u < 0, -u, 0), position_mm=y, p1_mpa=np.full(n, 0.3))
    frame.to_csv(path, index=False)
    return path


def test_json_output_matches_library_and_writes_model(tmp_path, capsys):
    est = _write_log(tmp_path / "est.csv", 0)
    val = _write_log(tmp_path / "val.csv", 1)
    out = tmp_path / "model.json"
    code = main(["identify", str(est), "--na", "3", "--nb", "3", "--nk", "1",
                 "--validate", str(val), "--json", "-o", str(out)])
    assert code == 0
    s = json.loads(capsys.readouterr().out)
    ref = arx(read_log(est), na=3, nb=3, nk=1, validation=read_log(val))
    np.testing.assert_allclose(s["a"], ref.a, rtol=1e-12)
    np.testing.assert_allclose(s["b"], ref.b, rtol=1e-12)
    assert s["ts"] == pytest.approx(0.01) and s["structure"] == "arx" and s["figures_on"] == "validation"
    # figures named for their data: validation_* on the validation log, estimation_* on the estimation log
    assert s["validation_fit_percent"] == pytest.approx(ref.validation.fit_percent, rel=1e-12)
    assert s["validation_loss"] == pytest.approx(ref.validation.criteria.loss, rel=1e-12)
    assert s["validation_aic"] == pytest.approx(ref.validation.criteria.aic, rel=1e-12)
    assert s["estimation_aic"] == pytest.approx(ref.aic, rel=1e-12)  # the API's .aic
    assert s["estimation_fpe"] == pytest.approx(ref.fpe, rel=1e-12)
    assert "aic" not in s and "fit_percent" not in s
    assert s["validation_residual_whiteness_pass"] is ref.validation.residual_test.auto_pass
    assert s["verdict"]["status"] == ref.verdict.status and s["verdict"]["reasons"] == list(ref.verdict.reasons)
    np.testing.assert_allclose(np.sort([p[0] for p in s["poles"]]), np.sort(ref.poles.real), atol=1e-12)
    # equation-error data from eq. (1): the estimate is within 4 sigma of it
    assert np.all(np.abs(np.array(s["a"][1:]) - A[1:]) < 4 * ref.std_errors[:3])
    m = read_model(out)
    np.testing.assert_array_equal(m.a, ref.a)
    assert m.verdict.status == ref.verdict.status
    assert [entry["file"] for entry in m.provenance["logs"]] == ["est.csv", "val.csv"]
    assert s["model_file"] == str(out.resolve())


def test_table_prints_the_verdict_and_where_the_model_went(tmp_path, capsys, monkeypatch):
    est = _write_log(tmp_path / "est.csv", 2)
    monkeypatch.chdir(tmp_path)
    assert main(["identify", str(est), "--na", "2", "--nb", "2", "--nk", "1", "--detrend", "mean"]) == 0
    text = capsys.readouterr().out
    ref = arx(read_log(est), na=2, nb=2, nk=1, detrend="mean")
    assert "estimation data" in text and "7000" not in text and "1500 samples" in text
    assert f"{ref.estimation.fit_percent:.2f}" in text
    verdict_line = next(line for line in text.splitlines() if line.startswith("verdict "))
    assert verdict_line.split()[1] == ref.verdict.status.upper()
    for reason in ref.verdict.reasons:
        assert f"- {reason}" in text
    assert text.splitlines()[-1].split() == ["model", "written", "to", str((tmp_path / "model.json").resolve())]
    # the default output exists now: a second run refuses it, --force replaces it
    assert main(["identify", str(est), "--na", "2", "--nb", "2", "--nk", "1"]) == 2
    assert "a model file exists there already; give --force" in capsys.readouterr().err
    before = (tmp_path / "model.json").read_text()
    assert main(["identify", str(est), "--na", "1", "--nb", "2", "--nk", "1", "--force"]) == 0
    assert (tmp_path / "model.json").read_text() != before
    assert read_model(tmp_path / "model.json").na == 1


def test_dryer_through_the_foreign_csv_path_equals_the_array_path(tmp_path, capsys):
    # the DaISy dryer (MATLAB's dryer2) as a CSV with its own column names, Ts = 0.08 s
    data = np.loadtxt(DRYER)
    csv_v = tmp_path / "dryer_val.csv"
    (tmp_path / "est.csv").write_text("heater_V,thermo_V\n" + "".join(f"{float(a)!r},{float(b)!r}\n"
                                                                      for a, b in data[:500]))
    csv_v.write_text("heater_V,thermo_V\n" + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in data[500:]))
    out = tmp_path / "dryer.json"
    code = main(["identify", str(tmp_path / "est.csv"), "--input-col", "heater_V", "--output-col", "thermo_V",
                 "--ts", "0.08", "--na", "2", "--nb", "2", "--nk", "3", "--detrend", "mean",
                 "--validate", str(csv_v), "--json", "-o", str(out)])
    assert code == 0
    s = json.loads(capsys.readouterr().out)
    ref = arx(data[:500, 0], data[:500, 1], 2, 2, 3, 0.08, detrend="mean", validation=(data[500:, 0], data[500:, 1]))
    np.testing.assert_allclose(s["a"], ref.a, rtol=1e-12)
    np.testing.assert_allclose(s["b"], ref.b, rtol=1e-12)
    assert s["validation_fit_percent"] == pytest.approx(ref.validation.fit_percent, rel=1e-12)
    m = read_model(out)
    assert m.input_unit == "units of column heater_V" and m.ts_s == 0.08
    assert m.offsets.u0 == pytest.approx(np.mean(data[:500, 0])) and m.offsets.y0 == pytest.approx(
        np.mean(data[:500, 1]))
    # the library's IdData is the same data
    d = read_csv_data(tmp_path / "est.csv", input_col="heater_V", output_col="thermo_V", ts_s=0.08)
    np.testing.assert_array_equal(arx(d, na=2, nb=2, nk=3, detrend="mean").parameters,
                                  arx(data[:500, 0], data[:500, 1], 2, 2, 3, 0.08, detrend="mean").parameters)
    assert m.provenance["input_column"] == "heater_V" and m.provenance["output_column"] == "thermo_V"


@pytest.mark.parametrize("argv, structure, integrator", [
    (["--structure", "arx-integrator", "--na", "1", "--nb", "2", "--nk", "1"], "arx-integrator", True),
    (["--structure", "oe", "--integrator", "--na", "1", "--nb", "1", "--nk", "1"], "oe", True),
    (["--structure", "hammerstein", "--integrator", "--na", "1", "--nb", "1", "--nk", "1"], "hammerstein", True),
    (["--structure", "narx", "--na", "2", "--nb", "2", "--degree", "2"], "narx", False),
    (["--structure", "ss", "--na", "2"], "ss", False),
    (["--structure", "ss", "--orders", "auto"], "ss", False),
])
def test_every_structure_from_the_command_line(tmp_path, capsys, argv, structure, integrator):
    rng = np.random.default_rng(4)
    n = 3000
    u = np.repeat(rng.choice([255.0, 0.0, -255.0], size=n // 20 + 1), 20)[:n]
    w = scipy.signal.lfilter([0.0, 0.004], [1.0, -0.6], np.where(u < 0, 1.2 * u, u))
    y = 100.0 + np.cumsum(w) + 0.01 * rng.standard_normal(n)
    frame = make_frame(time_s=np.arange(n) * 0.01, u_pwm=u, valve_a_duty=np.where(u > 0, u, 0),
                       valve_b_duty=np.where(u < 0, -u, 0), position_mm=y, p1_mpa=np.full(n, 0.3))
    frame.iloc[:2000].to_csv(tmp_path / "est.csv", index=False)
    frame.iloc[2000:].assign(time_s=np.arange(1000) * 0.01).to_csv(tmp_path / "val.csv", index=False)
    out = tmp_path / "m.json"
    assert main(["identify", str(tmp_path / "est.csv"), *argv, "--validate", str(tmp_path / "val.csv"),
                 "--json", "-o", str(out)]) == 0
    s = json.loads(capsys.readouterr().out)
    m = read_model(out)
    assert s["structure"] == m.structure == structure and s["integrator"] is integrator == m.integrator
    assert s["verdict"]["status"] == m.verdict.status in ("accept", "caution", "reject")
    assert m.figures["validation_fit_percent"] == pytest.approx(s["validation_fit_percent"])


def test_ss_options_are_checked(tmp_path, capsys):
    est = _write_log(tmp_path / "est.csv", seed=9)
    assert main(["identify", str(est), "--structure", "ss"]) == 2
    assert "ss needs --na (the state order) or --orders auto" in capsys.readouterr().err
    assert main(["identify", str(est), "--structure", "ss", "--na", "2", "--nk", "1"]) == 2
    assert "--nk does not apply to ss" in capsys.readouterr().err


def test_orders_auto_is_arxstruc_and_selstruc(tmp_path, capsys):
    est = _write_log(tmp_path / "est.csv", 5, n=2500)
    val = _write_log(tmp_path / "val.csv", 6, n=1500)
    assert main(["identify", str(est), "--orders", "auto", "--rule", "mdl", "--validate", str(val), "--json",
                 "-o", str(tmp_path / "m.json")]) == 0
    s = json.loads(capsys.readouterr().out)
    table = arxstruc(read_log(est), na=range(1, 7), nb=range(1, 7), nk=range(0, 4), validation=read_log(val))
    row = selstruc(table, "mdl")
    assert s["orders"] == {"na": int(row.na), "nb": int(row.nb), "nk": int(row.nk)}
    assert f"selstruc mdl over {len(table)} ARX structures" in s["orders_search"]


def test_plot_writes_the_three_figures(tmp_path, capsys):
    import matplotlib.image

    est = _write_log(tmp_path / "est.csv", 7)
    val = _write_log(tmp_path / "val.csv", 8)
    assert main(["identify", str(est), "--na", "3", "--nb", "3", "--nk", "1", "--validate", str(val),
                 "--plot", str(tmp_path / "figs"), "-o", str(tmp_path / "m.json")]) == 0
    text = capsys.readouterr().out
    for name in ("compare.png", "resid.png", "poles_zeros.png"):
        path = tmp_path / "figs" / name
        assert str(path) in text
        image = matplotlib.image.imread(path)
        assert image.shape[0] > 200 and image.shape[1] > 300


def test_start_up_stays_light(tmp_path):
    # the command imports neither python-control nor jsonschema's IRI grammar (each ~1-2 s here)
    import subprocess
    import sys

    est = _write_log(tmp_path / "est.csv", 9, n=300)
    code = ("import sys, runpy; sys.argv = ['pneusid', 'identify', %r, '--na', '2', '--nb', '2', '--nk', '1', "
            "'-o', %r]; from pneusid.cli import main; rc = main(sys.argv[1:]); "
            "print('control' in sys.modules, sys.modules.get('rfc3987_syntax') is not None, rc)") % (str(est),
                                                                                      str(tmp_path / "m.json"))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "False False 0", out  # (its time: benchmarks/bench_identify.py)


def test_structure_all_ranks_every_structure_and_writes_the_best(tmp_path, capsys):
    rng = np.random.default_rng(21)
    n = 900
    u = np.repeat(rng.choice([255.0, 0.0, -255.0], size=n // 20 + 1), 20)[:n]
    w = scipy.signal.lfilter([0.0, 0.004], [1.0, -0.6], np.where(u < 0, 1.2 * u, u))
    y = 100.0 + np.cumsum(w) + 0.01 * rng.standard_normal(n)
    frame = make_frame(time_s=np.arange(n) * 0.01, u_pwm=u, valve_a_duty=np.where(u > 0, u, 0),
                       valve_b_duty=np.where(u < 0, -u, 0), position_mm=y, p1_mpa=np.full(n, 0.3))
    frame.iloc[:600].to_csv(tmp_path / "est.csv", index=False)
    frame.iloc[600:].assign(time_s=np.arange(n - 600) * 0.01).to_csv(tmp_path / "val.csv", index=False)
    out = tmp_path / "best.json"
    assert main(["identify", str(tmp_path / "est.csv"), "--structure", "all", "--validate", str(tmp_path / "val.csv"),
                 "--json", "-o", str(out), "--plot", str(tmp_path / "fig")]) == 0
    s = json.loads(capsys.readouterr().out)
    ranking = s["ranking"]
    from pneusid.ident.search import SEARCH_STRUCTURES

    assert {r["structure"] for r in ranking} == set(SEARCH_STRUCTURES)
    assert [r["validation_rmse"] for r in ranking] == sorted(r["validation_rmse"] for r in ranking)
    best = read_model(out)
    kept = ranking[0]["structure"].split("-integrator")[0]  # the model file names the structure, the flag the integrator
    assert best.structure == kept and best.integrator == ranking[0]["structure"].endswith("-integrator")
    assert (tmp_path / "fig" / "compare_all.png").stat().st_size > 10_000
    # the speeds differ by direction: the gain per direction (Hammerstein) beats every linear model
    linear = [r["validation_rmse"] for r in ranking if r["structure"] in ("arx", "oe", "ss", "arx-integrator",
                                                                          "oe-integrator")]
    hammer = next(r["validation_rmse"] for r in ranking if r["structure"] == "hammerstein-integrator")
    assert hammer < min(linear)


def test_structure_all_needs_validation_data(tmp_path, capsys):
    est = _write_log(tmp_path / "est.csv", seed=22)
    assert main(["identify", str(est), "--structure", "all"]) == 2
    assert "--structure all ranks the structures on validation data: give --validate" in capsys.readouterr().err
    assert main(["identify", str(est), "--structure", "all", "--validate", str(est), "--na", "2"]) == 2
    assert "--na does not apply to --structure all" in capsys.readouterr().err


def test_narx_with_validation_data_keeps_the_terms_whose_free_run_is_best(tmp_path, capsys):
    from pneusid.ident.polynomial_narx import narx

    est = _write_log(tmp_path / "est.csv", seed=11, n=1500)
    val = _write_log(tmp_path / "val.csv", seed=12, n=800)
    out = tmp_path / "m.json"
    assert main(["identify", str(est), "--structure", "narx", "--na", "2", "--nb", "2", "--nk", "0", "--degree",
                 "2", "--validate", str(val), "--detrend", "mean", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "nk=0" in text and "their number by the validation free run" in text
    ref = narx(read_log(est), ylag=2, xlag=2, nk=0, degree=2, criterion="simulation", validation=read_log(val),
               detrend="mean")
    m = read_model(out)
    assert m.narx["terms"] == list(ref.terms)
    np.testing.assert_allclose(m.narx["coefficients"], ref.parameters, rtol=1e-12)
    assert main(["identify", str(est), "--structure", "narx", "--nk", "2"]) == 2
    assert "--nk must be an integer >= 0 and <= 1; got 2" in capsys.readouterr().err


def test_friction_integrator_from_a_foreign_csv(tmp_path, capsys):
    # a rod with 0.5 V of Coulomb friction and a 0.2 V offset, written as a DAQ would (time, volts, mm)
    import pandas as pd

    from pneusid.ident.friction import free_run

    rng = np.random.default_rng(31)
    u = np.repeat(rng.uniform(-3.0, 3.0, 41), 100)[:4000]
    y = np.empty(u.size)
    free_run(np.array([0.99, 0.01, 0.5, 0.2, 0.0, 0.0]), 1, u, y, np.empty((0, 6)))
    pd.DataFrame({"t": np.arange(u.size) * 0.001, "vir": u, "pos": y + 0.01 * rng.standard_normal(u.size)}).to_csv(
        tmp_path / "rod.csv", index=False)
    out = tmp_path / "rod.json"
    assert main(["identify", str(tmp_path / "rod.csv"), "--input-col", "vir", "--output-col", "pos", "--time-col", "t",
                 "--input-unit", "V", "--output-unit", "mm", "--structure", "friction-integrator", "--json",
                 "-o", str(out)]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["structure"] == "friction-integrator" and s["orders"] == {"na": 1, "nb": 1, "nk": 1}
    assert s["friction"]["coulomb_level"] == pytest.approx(0.5, abs=0.01)
    assert s["friction"]["input_offset"] == pytest.approx(0.2, abs=0.01)
    written = read_model(out)  # the linear block (what design uses) and the friction parameters
    assert written.integrator and written.offsets.u0 == pytest.approx(0.2, abs=0.01)
    assert written.parameters["names"] == ["a", "b1", "uc", "u0", "y0"]
    assert main(["identify", str(tmp_path / "rod.csv"), "--input-col", "vir", "--output-col", "pos",
                 "--structure", "friction-integrator", "--na", "2", "-o", str(out), "--force"]) == 2
    assert "--na does not apply to friction-integrator" in capsys.readouterr().err


def test_validation_columns_named_otherwise_in_the_same_file(tmp_path, capsys):
    # a benchmark file holding both records (the cascaded tanks' uEst, yEst, uVal, yVal)
    rng = np.random.default_rng(3)
    u_est, u_val = rng.standard_normal(800), rng.standard_normal(800)
    noise = lambda: 0.01 * rng.standard_normal(800)  # noqa: E731
    y_est = scipy.signal.lfilter([0.0, 0.5], [1.0, -0.8], u_est) + noise()
    y_val = scipy.signal.lfilter([0.0, 0.5], [1.0, -0.8], u_val) + noise()
    both = tmp_path / "bench.csv"
    both.write_text("uEst,uVal,yEst,yVal\n" + "".join(f"{a:.17g},{b:.17g},{c:.17g},{d:.17g}\n" for a, b, c, d in
                                                      zip(u_est, u_val, y_est, y_val)))
    out = tmp_path / "m.json"
    args = ["identify", str(both), "--input-col", "uEst", "--output-col", "yEst", "--ts", "4", "--na", "1", "--nb", "1",
            "--nk", "1", "--validate", str(both), "--validate-input-col", "uVal", "--validate-output-col", "yVal",
            "--json", "-o", str(out)]
    assert main(args) == 0
    s = json.loads(capsys.readouterr().out)
    ref = arx(u_est, y_est, 1, 1, 1, 4.0, validation=(u_val, y_val))
    np.testing.assert_allclose(s["a"], ref.a, rtol=1e-12)
    assert s["figures_on"] == "validation"
    assert s["validation_fit_percent"] == pytest.approx(ref.validation.fit_percent, rel=1e-12)
    prov = read_model(out).provenance
    assert (prov["input_column"], prov["validation_input_column"], prov["validation_output_column"]) == (
        "uEst", "uVal", "yVal")
    # a misspelt validation column is named by the option that gave it
    assert main(args[:-5] + ["--validate-output-col", "yval", "--json", "-o", str(out), "--force"]) == 2
    err = capsys.readouterr().err
    assert "no column 'yval' (--validate-output-col)" in err and "bench.csv" in err
    # the option needs foreign validation data
    assert main(["identify", str(both), "--input-col", "uEst", "--output-col", "yEst", "--ts", "4",
                 "--validate-input-col", "uVal"]) == 2
    assert "--validate-input-col names a column of foreign validation data: give --validate" in capsys.readouterr().err
