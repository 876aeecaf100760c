"""Tests of pneusid.ident.polynomial_narx: the model is sysidentpy's own FROLS fit; our term matrix,
free run, covariance and linearisation agree with it."""

from __future__ import annotations

import numpy as np
import pytest

from pneusid.errors import ParameterError
from pneusid.ident import fit_percent
from pneusid.ident.polynomial_narx import _term_matrix, narx


def _data(seed, n=1500, noise=0.01):
    """y(k) = 0.5 y(k-1) + 0.3 u(k-1) + 0.1 u(k-1) y(k-1) - 0.05 u(k-2)^2 + e(k)."""
    rng = np.random.default_rng(seed)
    u, e = rng.uniform(-1, 1, n), noise * rng.standard_normal(n)
    y = np.zeros(n)
    for k in range(2, n):
        y[k] = 0.5 * y[k - 1] + 0.3 * u[k - 1] + 0.1 * u[k - 1] * y[k - 1] - 0.05 * u[k - 2] ** 2 + e[k]
    return u, y


def _sysidentpy(u, y, **kw):
    from sysidentpy.basis_function import Polynomial
    from sysidentpy.model_structure_selection import FROLS
    from sysidentpy.parameter_estimation import LeastSquares

    m = FROLS(order_selection=True, info_criteria=kw.get("criterion", "aic"), n_info_values=kw.get("n", 15),
              ylag=kw.get("ylag", 2), xlag=kw.get("xlag", 2), estimator=LeastSquares(),
              basis_function=Polynomial(degree=kw.get("degree", 2)))
    m.fit(X=u.reshape(-1, 1), y=y.reshape(-1, 1))
    return m


def test_coefficients_equal_sysidentpys_own_fit():
    u, y = _data(0)
    ours = narx(u, y, 0.01)
    theirs = _sysidentpy(u, y)
    assert ours.codes == tuple(tuple(int(c) for c in row) for row in theirs.final_model)
    # ours is fitted on u, y over their RMS and converted back (the same least squares, better conditioned)
    np.testing.assert_allclose(ours.parameters, theirs.theta.ravel(), rtol=1e-9, atol=1e-14)
    # and the true terms are among the chosen ones, with their coefficients within 4 std
    truth = {(1001, 0): 0.5, (2001, 0): 0.3, (2001, 1001): 0.1, (2002, 2002): -0.05}
    for code, value in truth.items():
        i = next(i for i, c in enumerate(ours.codes) if sorted(c) == sorted(code))
        assert abs(ours.parameters[i] - value) < 4 * ours.std_errors[i], (code, ours.parameters[i])


def test_term_matrix_and_free_run_are_sysidentpys():
    u, y = _data(1)
    m = narx(u, y, 0.01)
    est = _sysidentpy(u, y)
    k0 = est.max_lag
    one_step = est.predict(X=u.reshape(-1, 1), y=y.reshape(-1, 1), steps_ahead=1).ravel()
    np.testing.assert_allclose(_term_matrix(m.codes, u, y, k0) @ m.parameters, one_step[k0:], rtol=1e-10,
                               atol=1e-12)
    free = est.predict(X=u.reshape(-1, 1), y=y[:k0].reshape(-1, 1)).ravel()
    np.testing.assert_allclose(m.estimation.simulated, free, rtol=1e-12)
    assert m.estimation.fit_percent == pytest.approx(fit_percent(y, free), rel=1e-12)
    # sysidentpy's own metric: RRSE = 1 - fit / 100
    from sysidentpy.metrics import root_relative_squared_error

    assert m.estimation.fit_percent == pytest.approx(100 * (1 - root_relative_squared_error(y, free)), rel=1e-10)
    assert m.estimation.initial == "data"


def test_linearisation_is_the_derivative_at_the_operating_point():
    u, y = _data(2)
    m = narx(u, y, 0.01, ylag=1, xlag=2)
    u0, y0 = m.operating_point
    assert (u0, y0) == (pytest.approx(np.mean(u)), pytest.approx(np.mean(y)))
    coef = dict(zip((tuple(sorted(c)) for c in m.codes), m.parameters))
    g = lambda *key: coef.get(tuple(sorted(key)), 0.0)  # noqa: E731
    # dF/dy(k-1) = c_y + c_uy u0 + 2 c_yy y0 ; dF/du(k-1) = c_u + c_uy y0 + 2 c_uu u0 ...
    dfdy = g(0, 1001) + g(1001, 2001) * u0 + g(1001, 2002) * u0 + 2 * g(1001, 1001) * y0
    dfdu1 = g(0, 2001) + g(1001, 2001) * y0 + 2 * g(2001, 2001) * u0 + g(2001, 2002) * u0
    assert m.a[1] == pytest.approx(-dfdy, rel=1e-10, abs=1e-14)
    assert m.b[1] == pytest.approx(dfdu1, rel=1e-10, abs=1e-14)
    assert m.structure == "narx" and m.offsets.u0 == pytest.approx(u0) and m.offsets.y0 == pytest.approx(y0)
    assert m.verdict.checks["stability"].passed  # |0.5 + 0.1 u0| < 1


def test_bad_input_names_the_option():
    u, y = _data(3, n=300)
    with pytest.raises(ParameterError, match=r"degree must be an integer >= 1; got 0"):
        narx(u, y, 0.01, degree=0)
    with pytest.raises(ParameterError, match=r"criterion must be one of 'aic', 'aicc', 'bic', 'fpe', 'lilc', "
                       r"'simulation'; got 'mdl'"):
        narx(u, y, 0.01, criterion="mdl")
    with pytest.raises(ParameterError, match=r"ylag must be an integer >= 1; got 0"):
        narx(u, y, 0.01, ylag=0)


def test_compiled_free_run_is_sysidentpys_predict():
    from pneusid.ident.polynomial_narx import _free_run, _input_of

    u, y = _data(4, n=800)
    est = _sysidentpy(u, y, ylag=3, xlag=2, degree=3, n=12)
    theirs = est.predict(X=u.reshape(-1, 1), y=y.reshape(-1, 1)).ravel()
    codes = [tuple(int(c) for c in row) for row in est.final_model]
    ours = _free_run(codes, est.theta.ravel(), u, y, est.max_lag)
    np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=1e-14)
    # and a fitted model's free run (what its figures and every search score use) is sysidentpy's too
    for nk in (1, 0):
        m = narx(u, y, 0.01, ylag=2, xlag=2, degree=2, nk=nk, detrend="mean")
        ud, yd = m.deviations(u, y)
        theirs = m._estimator.predict(X=_input_of(ud, nk).reshape(-1, 1), y=yd.reshape(-1, 1)).ravel()[: yd.size]
        np.testing.assert_allclose(m.simulate_deviations(ud, yd), theirs, rtol=1e-10, atol=1e-10)


def test_terms_by_simulation_keep_sysidentpys_fit_of_that_many_terms():
    from sysidentpy.basis_function import Polynomial
    from sysidentpy.model_structure_selection import FROLS
    from sysidentpy.parameter_estimation import LeastSquares

    from pneusid.ident.benchmarksets import simulation_rmse
    from pneusid.ident.iddata import IdData

    u, y = _data(5, n=2400)
    train, val = slice(0, 1600), slice(1600, None)
    m = narx(u[train], y[train], 0.01, ylag=2, xlag=2, degree=2, criterion="simulation", max_terms=12,
             validation=(u[val], y[val]), n_init=10)
    k = len(m.terms)
    assert len(m.selection_rmse) == 12 and m.selection_rmse[k - 1] == min(m.selection_rmse)
    # the kept model is sysidentpy's FROLS fit with n_terms = k
    est = FROLS(order_selection=False, n_terms=k, ylag=2, xlag=2, estimator=LeastSquares(),
                basis_function=Polynomial(degree=2))
    est.fit(X=u[train].reshape(-1, 1), y=y[train].reshape(-1, 1))
    assert m.codes == tuple(tuple(int(c) for c in row) for row in est.final_model)
    np.testing.assert_allclose(m.parameters, est.theta.ravel(), rtol=1e-9, atol=1e-14)
    # its score is the benchmark's free-run RMSE (sysidentpy's predict) on the validation data
    data = IdData(u=u[val], y=y[val], ts_s=0.01)
    assert simulation_rmse(m, data, 10) == pytest.approx(m.selection_rmse[k - 1], rel=1e-9)
    # the true model has four terms; the free run keeps at least them and simulates to the noise level
    assert k >= 4 and m.selection_rmse[k - 1] < 0.03


def test_nk_zero_puts_the_current_input_in_the_terms():
    rng = np.random.default_rng(6)
    n = 2000
    u, e = rng.uniform(-1, 1, n), 0.01 * rng.standard_normal(n)
    y = np.zeros(n)
    for k in range(1, n):  # the output answers to the input of the same sample
        y[k] = 0.6 * y[k - 1] + 0.4 * u[k] + 0.1 * u[k] * y[k - 1] + e[k]
    half = n // 2
    kw = dict(ylag=1, xlag=1, degree=2, criterion="simulation", max_terms=6, validation=(u[half:], y[half:]))
    now = narx(u[:half], y[:half], 0.01, nk=0, **kw)
    late = narx(u[:half], y[:half], 0.01, nk=1, **kw)
    coef = dict(zip(now.terms, now.parameters))
    assert coef["x1(k)"] == pytest.approx(0.4, abs=0.01) and coef["x1(k)y(k-1)"] == pytest.approx(0.1, abs=0.01)
    u0, y0 = now.operating_point  # the feed-through b0 = dF/du(k) there
    b0 = coef["x1(k)"] + coef["x1(k)y(k-1)"] * y0 + 2 * coef.get("x1(k)^2", 0.0) * u0
    assert now.model.b[0] == pytest.approx(b0, rel=1e-10)
    assert min(now.selection_rmse) < 0.05 < min(late.selection_rmse)


def test_simulation_criterion_needs_validation_data():
    u, y = _data(7, n=300)
    with pytest.raises(ParameterError, match=r"criterion='simulation' .* pass validation= or split="):
        narx(u, y, 0.01, criterion="simulation")
    with pytest.raises(ParameterError, match=r"nk must be an integer >= 0 and <= 1; got 2"):
        narx(u, y, 0.01, nk=2)


def test_terms_from_keeps_the_terms_and_refits_their_coefficients():
    u, y = _data(8, n=2400)
    kept = narx(u[:1200], y[:1200], 0.01, criterion="simulation", max_terms=10, validation=(u[1200:1800], y[1200:1800]))
    again = narx(u, y, 0.01, terms_from=kept)
    assert again.codes == kept.codes and (again.ylag, again.nk, again.degree) == (kept.ylag, kept.nk, kept.degree)
    # least squares on the kept terms over the whole record (our term matrix, checked against sysidentpy above)
    k0 = max(again.ylag, again.xlag)
    psi = _term_matrix(again.codes, u, y, k0)
    np.testing.assert_allclose(again.parameters, np.linalg.lstsq(psi, y[k0:], rcond=None)[0], rtol=1e-8)



def _silverbox(folder):
    from pneusid.ident import benchmarksets

    if not (folder / "silverbox_SNLS80mV.csv.gz").is_file():
        pytest.skip(f"the Silverbox record (silverbox_SNLS80mV.csv.gz) is absent from {folder}")
    return benchmarksets.load("Silverbox", folder)


def test_on_a_silverbox_slice_the_narx_simulates_the_next_slice_far_better_than_the_arx(benchmark_folder):
    """The Silverbox is a Duffing oscillator (a cubic spring): the NARX whose terms the free run
    chose on the slice after its training slice simulates the slice after that with a fraction of
    the best ARX's error; the same lags with the input delayed a sample (nk = 1) lose most of it."""
    from pneusid.ident.benchmarksets import simulation_rmse
    from pneusid.ident.iddata import IdData
    from pneusid.ident.regression import arx

    sb = _silverbox(benchmark_folder)
    u, y = sb.train.u, sb.train.y
    part = lambda a, b: IdData(u=u[a:b], y=y[a:b], ts_s=sb.train.ts_s)  # noqa: E731
    train, select, after = part(0, 4000), part(4000, 6000), part(6000, 9000)
    kw = dict(ylag=3, xlag=3, degree=3, criterion="simulation", max_terms=20, n_init=50, detrend="mean")
    now = narx(train, validation=select, nk=0, **kw)
    late = narx(train, validation=select, nk=1, **kw)
    linear = min(simulation_rmse(arx(train, na=n, nb=n, nk=k, detrend="mean"), after, 50)
                 for n in (2, 3, 4) for k in (0, 1))
    ours = simulation_rmse(now, after, 50)
    assert ours < 0.25 * linear, (ours, linear)
    assert ours < 0.5 * simulation_rmse(late, after, 50)
