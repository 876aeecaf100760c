"""Tests of pneusid.ident.benchmarksets: the published splits of the real records (read from
shared/ beside the checkout, skipped with the reason where absent), the window free run
against the whole-record initial-state fit, the score of an exact model, bad input."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.signal

from pneusid.errors import LogFormatError
from pneusid.ident import benchmarksets
from pneusid.ident.regression import arx
from pneusid.ident.simulation import simulate

def test_the_published_splits(benchmark_folder):
    tanks = benchmarksets.load("cascaded tanks", benchmark_folder)
    assert (len(tanks.train), len(tanks.select), len(tanks.test), tanks.n_init) == (700, 324, 1024, 50)
    assert tanks.train.ts_s == 4.0 and tanks.unit == "V"
    emps = benchmarksets.load("EMPS", benchmark_folder)
    assert len(emps.train) + len(emps.select) == len(emps.test) == 24841 and emps.n_init == 20
    assert emps.train.ts_s == pytest.approx(1e-3) and emps.unit == "mm"
    assert -0.1 < emps.train.y.min() and 200.0 < emps.train.y.max() < 246.6  # qm 0 .. 0.2465 m, read in mm
    sb = benchmarksets.load("Silverbox", benchmark_folder)
    n = 127400 - 40650
    assert len(sb.train) + len(sb.select) == int(0.75 * n) and len(sb.test) == n - int(0.75 * n)
    assert sb.train.ts_s == pytest.approx(1 / 610.35) and sb.unit == "mV"
    est = tanks.estimation
    np.testing.assert_array_equal(est.y, np.concatenate([tanks.train.y, tanks.select.y]))


def test_window_free_run_over_the_whole_record_is_the_initial_state_fit():
    rng = np.random.default_rng(0)
    u = rng.standard_normal(600)
    a, b = np.array([1.0, -1.5, 0.7]), np.array([0.0, 1.0, 0.5])
    y = scipy.signal.lfilter(b, a, u) + 0.1 * rng.standard_normal(600)
    np.testing.assert_allclose(benchmarksets.window_free_run(a, b, u, y, 600),
                               simulate(a, b, u, initial="estimate", y=y), atol=1e-8)


def test_an_exact_model_scores_zero_from_a_short_window():
    rng = np.random.default_rng(1)
    u = rng.standard_normal(3000)
    x0 = scipy.signal.lfiltic([0.0, 1.0, 0.5], [1.0, -1.5, 0.7], [3.0, -2.0])  # not at rest
    y = 5.0 + scipy.signal.lfilter([0.0, 1.0, 0.5], [1.0, -1.5, 0.7], u, zi=x0)[0]
    from pneusid.ident.iddata import IdData

    data = IdData(u=u, y=y, ts_s=0.01, input_unit="V", output_unit="V")
    m = arx(u[:2000], y[:2000], 2, 2, 1, 0.01, intercept=True)
    assert benchmarksets.simulation_rmse(m, data, 20) < 1e-6
    # the window must see the state: without it (n_init = 0) the free run starts from rest
    assert benchmarksets.simulation_rmse(m, data, 0) > 1e-2


def test_bad_input_names_what_is_missing(tmp_path):
    with pytest.raises(LogFormatError, match=r"no benchmark 'tanks'; expected one of 'cascaded tanks'"):
        benchmarksets.load("tanks", tmp_path)
    with pytest.raises(LogFormatError, match=r"cascaded_tanks_dataBenchmark.csv: file not found"):
        benchmarksets.load("cascaded tanks", tmp_path)
    (tmp_path / "cascaded_tanks_dataBenchmark.csv").write_text("uEst,yEst\n1,2\n")
    with pytest.raises(LogFormatError, match=r"no column 'uVal'; the header has 'uEst', 'yEst'"):
        benchmarksets.load("cascaded tanks", tmp_path)


def _unstable_record(n=5000):
    # |z| = 1.25: the impulse response overflows after about 3200 samples
    rng = np.random.default_rng(2)
    u = rng.standard_normal(n)
    return np.array([1.0, -1.25]), np.array([0.0, 1.0]), u, u.copy()


def test_a_diverging_free_run_is_nan_and_never_reaches_lapack(capfd):
    a, b, u, y = _unstable_record()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert np.isnan(simulate(a, b, u, initial="estimate", y=y)).all()
        assert np.isnan(benchmarksets.window_free_run(a, b, u, y, 20)).all()
    assert capfd.readouterr() == ("", "")   # no LAPACK message ("DLASCL ... illegal value")


def test_a_candidate_whose_free_run_diverges_scores_inf_silently(capfd):
    # An ARX fitted on a short stretch of an unstable system (pole 1.2, recovered) and scored
    # on a long record: its window free run overflows (RuntimeWarnings in the matmul and the
    # square, once printed by bench_real_data) on the way to the score inf.
    from pneusid.ident.iddata import IdData

    rng = np.random.default_rng(3)
    u = rng.standard_normal(4000)
    m = arx(u[:60], scipy.signal.lfilter([0.0, 1.0], [1.0, -1.2], u[:60]), 1, 1, 1, 0.01)
    assert np.abs(m.poles).max() > 1.1   # the case the test is about
    data = IdData(u=u, y=scipy.signal.lfilter([0.0, 1.0], [1.0, -0.9], u), ts_s=0.01, input_unit="V",
                  output_unit="V")
    capfd.readouterr()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert benchmarksets.simulation_rmse(m, data, 20) == np.inf
    assert capfd.readouterr() == ("", "")
