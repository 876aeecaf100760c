"""Tests of ``pneusid identify`` through pneusid.cli.main."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.signal

from pneusid.cli import main
from pneusid.identify import arx
from pneusid.logs import make_frame, read_log
from pneusid.modelfile import read_model

A = np.array([1.0, -1.932, 1.09, -0.1577])  # the paper's eq. (1)
B = np.array([0.0, 0.001269, 0.0004517, -0.0003498])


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
    assert s["ts"] == pytest.approx(0.01)
    assert s["data"] == "validation"
    assert s["fit_percent"] == pytest.approx(ref.validation.fit_percent, rel=1e-12)
    assert s["loss"] == pytest.approx(ref.validation.criteria.loss, rel=1e-12)
    assert s["fpe"] == pytest.approx(ref.validation.criteria.fpe, rel=1e-12)
    assert s["aic"] == pytest.approx(ref.validation.criteria.aic, rel=1e-12)
    assert s["stable"] is ref.stable
    assert s["residual_whiteness_pass"] is ref.validation.residual_test.auto_pass
    assert s["residual_independence_pass"] is ref.validation.residual_test.cross_pass
    np.testing.assert_allclose(np.sort([p[0] for p in s["poles"]]), np.sort(ref.poles.real), atol=1e-12)
    # equation-error data from eq. (1): the estimate is within 4 sigma of it
    assert np.all(np.abs(np.array(s["a"][1:]) - A[1:]) < 4 * ref.std_errors[:3])
    m = read_model(out)
    np.testing.assert_array_equal(m.a, ref.a)
    assert [entry["file"] for entry in m.provenance["logs"]] == ["est.csv", "val.csv"]


def test_table_output_on_estimation_log(tmp_path, capsys, monkeypatch):
    est = _write_log(tmp_path / "est.csv", 2)
    monkeypatch.chdir(tmp_path)
    assert main(["identify", str(est), "--na", "2", "--nb", "2", "--nk", "1", "--detrend", "mean"]) == 0
    text = capsys.readouterr().out
    ref = arx(read_log(est), na=2, nb=2, nk=1, detrend="mean")
    assert "estimation data (1500 samples)" in text
    assert f"{ref.estimation.fit_percent:.2f}" in text
    assert "FPE" in text and "residual whiteness" in text
    assert (tmp_path / "model.json").exists()  # default output name


@pytest.mark.parametrize(
    "argv_tail, match",
    [
        (["--na", "-1", "--nb", "3", "--nk", "1"], "na must be an integer >= 1"),
        (["--na", "3", "--nb", "3", "--nk", "0"], "nk must be an integer >= 1"),
        (["--na", "300", "--nb", "300", "--nk", "1"], "too few samples"),
    ],
)
def test_bad_orders_exit_2_with_one_line(tmp_path, capsys, argv_tail, match):
    est = _write_log(tmp_path / "est.csv", 3, n=400)
    code = main(["identify", str(est), *argv_tail, "-o", str(tmp_path / "m.json")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("pneusid identify: error:")
    assert match in err
    assert not (tmp_path / "m.json").exists()


def test_missing_log_and_constant_input_exit_2(tmp_path, capsys):
    code = main(["identify", str(tmp_path / "nope.csv"), "--na", "2", "--nb", "2", "--nk", "1"])
    err = capsys.readouterr().err
    assert code == 2 and "nope.csv" in err and err.count("\n") == 1
    flat = _write_log(tmp_path / "flat.csv", 4, n=300, u=np.full(300, 100.0))
    code = main(["identify", str(flat), "--na", "2", "--nb", "2", "--nk", "1", "-o", str(tmp_path / "m.json")])
    err = capsys.readouterr().err
    assert code == 2 and "input u is constant" in err
