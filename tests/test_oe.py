"""Tests of pneusid.ident.output_error: round trips over seeds, unbiased where ARX is biased, the
analytic Jacobian against finite differences, the integrator, bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.signal

from pneusid.errors import IdentificationError, ParameterError, ParameterTypeError
from pneusid.ident import arx, benchmarksets, compare, fit_percent, simulate
from pneusid.ident.output_error import OeResult, _to_reflection, oe
from pneusid.ident.pem import LinearBlock

F_TRUE = np.array([1.0, -1.2, 0.5])
B_TRUE = np.array([0.0, 1.0, 0.5])


def _oe_data(seed, n=2000, f=F_TRUE, b=B_TRUE, noise=0.5, integrator=False):
    """Output-error data: y = B/F u + e with e white (not filtered by 1/F, as ARX assumes)."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    den = np.convolve(f, [1.0, -1.0]) if integrator else f
    return u, scipy.signal.lfilter(b, den, u) + noise * rng.standard_normal(n)


def test_round_trip_within_std_over_seeds_and_the_covariance_is_right():
    theta_true = np.r_[F_TRUE[1:], B_TRUE[1:], 0.0]
    estimates, sigmas, hits = [], [], 0
    for seed in range(25):
        u, y = _oe_data(seed)
        m = oe(u, y, 2, 2, 1, 0.01)
        assert isinstance(m, OeResult) and m.converged
        hits += np.all(np.abs(m.parameters - theta_true) < 3 * m.std_errors)
        estimates.append(m.parameters)
        sigmas.append(m.std_errors)
    assert hits >= 22, hits
    spread = np.std(estimates, axis=0, ddof=1)[:4]
    predicted = np.mean(sigmas, axis=0)[:4]
    assert np.all(spread / predicted > 0.55) and np.all(spread / predicted < 1.5), spread / predicted


def test_oe_is_unbiased_where_arx_is_biased():
    # On output-error data ARX's noise model 1/A is wrong and its least-squares
    # estimate is biased (Ljung section 8.3); OE's is not. Both shown.
    oe_err, arx_err, arx_std = [], [], []
    for seed in range(20):
        u, y = _oe_data(100 + seed, noise=1.0)
        m_oe = oe(u, y, 2, 2, 1, 0.01)
        m_arx = arx(u, y, 2, 2, 1, 0.01)
        oe_err.append(m_oe.parameters[:4] - np.r_[F_TRUE[1:], B_TRUE[1:]])
        arx_err.append(m_arx.parameters - np.r_[F_TRUE[1:], B_TRUE[1:]])
        arx_std.append(m_arx.std_errors)
    oe_bias, arx_bias = np.abs(np.mean(oe_err, axis=0)), np.abs(np.mean(arx_err, axis=0))
    print(f"mean error of a1, a2 over 20 seeds: OE {oe_bias[:2]}, ARX {arx_bias[:2]}")
    # ARX: the pole coefficients are off by many of their own standard deviations
    assert np.all(arx_bias[:2] > 5 * np.mean(arx_std, axis=0)[:2])
    # OE: the mean error is within what 20 draws of its spread allow
    assert np.all(oe_bias < 3 * np.std(oe_err, axis=0, ddof=1) / np.sqrt(20))
    assert np.all(oe_bias[:2] < 0.2 * arx_bias[:2])


def test_analytic_jacobian_equals_finite_differences():
    u, y = _oe_data(7, n=400)
    for integrator in (False, True):
        block = LinearBlock(2, 2, 1, integrator)
        theta = np.array([-1.1, 0.4, 0.9, 0.6, 0.3])
        fd = np.column_stack([
            (block.output(theta + h, u) - block.output(theta - h, u)) / (2 * 1e-6)
            for h in np.eye(theta.size) * 1e-6
        ])
        np.testing.assert_allclose(block.jacobian(theta, u), fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())


def test_integrator_oe_round_trip_and_figures():
    u, y = _oe_data(11, n=3000, f=np.array([1.0, -0.6]), b=np.array([0.0, 0.05]), noise=0.05, integrator=True)
    y = y + 30.0  # starts from rest at 30
    m = oe(u, y, 1, 1, 1, 0.01, integrator=True)
    assert m.integrator and m.structure == "oe" and m.model.output_error
    assert np.all(np.abs(m.parameters - [-0.6, 0.05, 30.0]) < 4 * m.std_errors)
    assert np.min(np.abs(m.poles - 1.0)) < 1e-12
    # the OE residuals are the simulation errors, and its k-step prediction is its free run
    f = m.estimation
    np.testing.assert_allclose(f.residuals, m.deviations(u, y)[1] - f.simulated, atol=1e-12)
    assert f.prediction_fit_percent == f.fit_percent
    assert not m.whiteness_applies and m.verdict.checks["whiteness"].passed is None
    assert compare(m, u, y) == pytest.approx(f.fit_percent, rel=1e-12)
    assert compare(m, u, y, k=5) == pytest.approx(f.fit_percent, rel=1e-12)


def test_oe_on_arx_data_still_recovers_the_dynamics():
    # data from an ARX system: OE's criterion is not the maximum likelihood one, but B/F is consistent
    rng = np.random.default_rng(12)
    u = rng.standard_normal(4000)
    y = scipy.signal.lfilter([0.0, 1.0], [1.0, -0.8], u) + scipy.signal.lfilter([1.0], [1.0, -0.8],
                                                                                 0.1 * rng.standard_normal(4000))
    m = oe(u, y, 1, 1, 1, 0.01)
    assert m.a[1] == pytest.approx(-0.8, abs=4 * m.std_errors[0])
    assert fit_percent(y, simulate(m.a, m.b, u)) > 80


def test_bad_input_names_the_argument():
    u, y = _oe_data(13, n=300)
    with pytest.raises(ParameterError, match=r"na must be an integer >= 0; got -1"):
        oe(u, y, -1, 2, 1, 0.01)
    with pytest.raises(ParameterError, match=r"nb must be an integer >= 1; got 0"):
        oe(u, y, 1, 0, 1, 0.01)
    with pytest.raises(ParameterTypeError, match=r"needs nf \(na\), nb and nk"):
        oe(u, y, 1, 2, None, 0.01)
    with pytest.raises(ParameterTypeError, match=r"ts_s \(sample time in seconds\) is needed with array data"):
        oe(u, y, 1, 1, 1)
    with pytest.raises(IdentificationError, match=r"data: 8 samples are too few for 4 parameters"):
        oe(u[:8], y[:8], 1, 2, 1, 0.01)
    with pytest.raises(IdentificationError, match=r"input u is constant"):
        oe(np.ones(300), y, 1, 1, 1, 0.01)
    with pytest.raises(TypeError, match="unexpected keyword"):
        oe(u, y, 1, 1, 1, 0.01, detrnd="mean")


# ---------------------------------------------------------------------------
# On measured data: the OE fit never ends worse than the ARX model it starts from
# ---------------------------------------------------------------------------

_LOGS = sorted((Path(__file__).resolve().parents[1] / "data" / "experiments").glob("identification_*.csv"))


def _benchmark_slice(name, folder):
    data = benchmarksets.load(name, folder).estimation
    n = {"cascaded tanks": len(data), "EMPS": 4000, "Silverbox": 4000}[name]
    return data.u[:n], data.y[:n], data.ts_s


@pytest.mark.parametrize("orders", [(3, 3, 1, False), (2, 1, 2, True)], ids=["oe331", "oe212-integrator"])
@pytest.mark.parametrize("log", _LOGS, ids=[p.stem for p in _LOGS])
def test_oe_simulation_fit_is_never_below_its_arx_start_on_the_rig_logs(log, orders):
    from pneusid.ident.iddata import from_log
    from pneusid.logs import read_log

    data = from_log(read_log(log))
    _assert_oe_not_below_arx(data.u, data.y, data.ts_s, *orders)


@pytest.mark.parametrize("name, orders", [("cascaded tanks", (2, 2, 1, False)), ("cascaded tanks", (3, 3, 1, False)),
                                          ("EMPS", (2, 2, 1, False)), ("EMPS", (1, 2, 1, True)),
                                          ("Silverbox", (2, 2, 1, False))])
def test_oe_simulation_fit_is_never_below_its_arx_start_on_the_benchmark_records(name, orders, benchmark_folder):
    _assert_oe_not_below_arx(*_benchmark_slice(name, benchmark_folder), *orders)


def _assert_oe_not_below_arx(u, y, ts, na, nb, nk, integrator):
    start = arx(u, y, na, nb, nk, ts, integrator=integrator)
    m = oe(u, y, na, nb, nk, ts, integrator=integrator)
    assert m.estimation.fit_percent >= start.estimation.fit_percent - 1e-9, (m.estimation.fit_percent,
                                                                              start.estimation.fit_percent, m.start)
    # F stable in exact arithmetic: every reflection coefficient inside (-1, 1) (Schur-Cohn),
    # which root finding cannot tell from a pole within 1e-9 of the circle
    f = np.polydiv(m.a, [1.0, -1.0])[0] if integrator else m.a
    assert _to_reflection(f) is not None
    if integrator:  # the pole at z = 1 kept exactly: A(1) = 0
        assert abs(np.sum(m.a)) < 1e-12 * np.sum(np.abs(m.a))
    # the figure is the free run from the estimated initial state, as compare() scores it
    assert compare(m, u, y) == pytest.approx(m.estimation.fit_percent, abs=1e-6)


def test_a_search_that_rounds_onto_the_unit_circle_ends_without_a_crash(benchmark_folder):
    # the cascaded tanks (real, read in place) with an integrator imposed on a plant that has none:
    # the search in reflection coordinates rounds F onto the circle (tanh(w) = 1) and handed that
    # start to the search in F's coefficients, whose residuals there are infinite (it raised
    # AttributeError from the Jacobian, and `pneusid identify --structure all` showed a traceback)
    tanks = benchmarksets.load("cascaded tanks", benchmark_folder)
    m = oe(tanks.estimation, nf=3, nb=1, nk=0, integrator=True, detrend="mean")
    assert np.all(np.isfinite(m.parameters)) and m.verdict.status == "reject"  # a poor model, said so
