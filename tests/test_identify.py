"""Tests of pneusid.ident.regression: round trips, sysidentpy / python-control peers,
MATLAB's documented figures, the measured dryer data, and bad input."""

from __future__ import annotations

import math
from pathlib import Path

import control
import numpy as np
import pytest
import scipy.signal
import scipy.stats

from pneusid.ident.assessment import assess
from pneusid.model import PolynomialModel
from pneusid.errors import IdentificationError, ParameterError, ParameterTypeError, PneusidError
from pneusid.ident import (
    ArxResult,
    arx,
    arxstruc,
    compare,
    delayest,
    fit_percent,
    information_criteria,
    predict,
    regressor_matrix,
    resid,
    selstruc,
    simulate,
)

# Real measured data (DaISy 96-006, MATLAB's dryer2), shipped with the tests: see data/dryer.README.md.
DRYER = Path(__file__).parent / "data" / "dryer.dat"

# A stable third-order system shaped like the paper's eq. (1) but better damped,
# so that a few thousand samples identify it well.
A_TRUE = np.array([1.0, -1.5, 0.7, -0.1])
B_TRUE = np.array([0.0, 1.0, 0.5, -0.3])


def _arx_data(seed, n=2000, a=A_TRUE, b=B_TRUE, noise=0.1):
    """Equation-error data: A y = B u + e (e white, seeded)."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    e = noise * rng.standard_normal(n)
    y = scipy.signal.lfilter(b, a, u) + scipy.signal.lfilter([1.0], a, e)
    return u, y


def _theta(a, b, nk):
    return np.concatenate([a[1:], b[nk:]])


# --------------------------------------------------------------------------- round trip


def test_round_trip_within_covariance_over_seeds():
    na, nb, nk = 3, 3, 1
    theta_true = _theta(A_TRUE, B_TRUE, nk)
    estimates, sigmas = [], []
    for seed in range(30):
        u, y = _arx_data(seed)
        m = arx(u, y, na, nb, nk, 0.01)
        assert np.all(np.abs(m.parameters - theta_true) < 4 * m.std_errors), seed
        estimates.append(m.parameters)
        sigmas.append(m.std_errors)
    spread = np.std(estimates, axis=0, ddof=1)
    predicted = np.mean(sigmas, axis=0)
    # 30 draws: the empirical standard deviation is within ~±40 % of the truth
    # with overwhelming probability; a wrong covariance (e.g. off by sqrt(N)) fails.
    assert np.all(spread / predicted > 0.6) and np.all(spread / predicted < 1.4), spread / predicted


def test_noise_free_recovers_exactly_and_layout_is_matlab():
    u, y = _arx_data(0, noise=0.0)
    m = arx(u, y, 3, 3, 1, 0.01)
    np.testing.assert_allclose(m.a, A_TRUE, atol=1e-10)
    np.testing.assert_allclose(m.b, B_TRUE, atol=1e-10)
    assert m.a[0] == 1.0 and m.b[0] == 0.0 and m.b.size == 1 + 3
    assert m.fit_percent == pytest.approx(100.0, abs=1e-6)


def test_delay_layout_nk3():
    a = np.array([1.0, -0.6])
    b = np.array([0.0, 0.0, 0.0, 2.0, 1.0])
    u, y = _arx_data(1, a=a, b=b, noise=0.0)
    m = arx(u, y, 1, 2, 3, 0.5)
    np.testing.assert_allclose(m.b, b, atol=1e-10)
    np.testing.assert_allclose(m.a, a, atol=1e-10)


def test_regressor_rows_match_definition():
    rng = np.random.default_rng(2)
    u, y = rng.standard_normal(20), rng.standard_normal(20)
    phi = regressor_matrix(u, y, 2, 3, 2)
    n0 = max(2, 2 + 3 - 1)
    t = 7
    expected = [-y[t - 1], -y[t - 2], u[t - 2], u[t - 3], u[t - 4]]
    np.testing.assert_array_equal(phi[t - n0], expected)
    assert phi.shape == (20 - n0, 5)


def test_noise_variance_and_loss_relation():
    u, y = _arx_data(4)
    m = arx(u, y, 3, 3, 1, 0.01)
    n = m.estimation.criteria.n_samples
    assert m.noise_variance == pytest.approx(m.loss * n / (n - 6), rel=1e-12)
    assert m.noise_variance == pytest.approx(0.1**2, rel=0.1)


# --------------------------------------------------------------------------- sysidentpy


def _sysidentpy_fit(u, y, na, nb, nk):
    from sysidentpy.basis_function import Polynomial
    from sysidentpy.model_structure_selection import FROLS
    from sysidentpy.parameter_estimation import LeastSquares

    model = FROLS(
        order_selection=False,
        n_terms=na + nb,
        ylag=na,
        xlag=list(range(nk, nk + nb)),
        estimator=LeastSquares(),
        basis_function=Polynomial(degree=1),
    )
    model.fit(X=u.reshape(-1, 1), y=y.reshape(-1, 1))
    # sysidentpy codes y(k-i) as 1000 + i and u(k-j) as 2000 + j; code 0 is its
    # constant term, which "all lags forced in" must leave out.
    codes = [int(c) for c in model.final_model[:, 0]]
    wanted = [1000 + i for i in range(1, na + 1)] + [2000 + j for j in range(nk, nk + nb)]
    assert sorted(codes) == sorted(wanted), codes
    theta = dict(zip(codes, model.theta.ravel()))
    # its model is y = sum c_i y(k-i) + sum d_j u(k-j): a_i = -c_i, b_j = d_j
    ours = np.array([-theta[1000 + i] for i in range(1, na + 1)]
                    + [theta[2000 + j] for j in range(nk, nk + nb)])
    return model, ours


@pytest.mark.parametrize("orders", [(3, 3, 1), (2, 2, 3), (1, 3, 2)])
def test_coefficients_equal_sysidentpy(orders):
    na, nb, nk = orders
    u, y = _arx_data(7, n=1500)
    _, theirs = _sysidentpy_fit(u, y, na, nb, nk)
    m = arx(u, y, na, nb, nk, 0.01)
    np.testing.assert_allclose(m.parameters, theirs, rtol=1e-8)


def test_blocked_qr_equals_one_block_and_sysidentpy():
    """The tall-skinny QR (many blocks) gives the one-shot factorisation's estimate."""
    from pneusid.ident import least_squares

    u, y = _arx_data(8, n=5000)
    many = arx(u, y, 3, 3, 1, 0.01)
    cols, signs, target = least_squares.regression_view(u, y, 3, 3, 1)
    r_blocks = least_squares.r_factor_blocked(cols, signs, target, block_rows=257)
    r_one = least_squares.r_factor_blocked(cols, signs, target, block_rows=10**9)
    np.testing.assert_allclose(np.abs(r_blocks), np.abs(r_one), rtol=1e-10, atol=1e-9)
    _, theirs = _sysidentpy_fit(u, y, 3, 3, 1)
    np.testing.assert_allclose(many.parameters, theirs, rtol=1e-8)


def test_ill_conditioned_rig_data_keeps_full_accuracy():
    # the paper's near-integrator (pole 0.9987) under slow ±255 steps: y(t-1),
    # y(t-2), y(t-3) are nearly collinear; QR does not square the condition number
    a = np.array([1.0, -1.932, 1.09, -0.1577])
    b = np.array([0.0, 0.001269, 0.0004517, -0.0003498])
    rng = np.random.default_rng(29)
    u = np.repeat(rng.choice([255.0, 0.0, -255.0], size=100), 20)
    y = scipy.signal.lfilter(b, a, u) + scipy.signal.lfilter([1.0], a, 0.01 * rng.standard_normal(2000))
    m = arx(u, y, 3, 3, 1, 0.01)
    _, theirs = _sysidentpy_fit(u, y, 3, 3, 1)
    np.testing.assert_allclose(m.parameters, theirs, rtol=1e-8)
    assert np.all(np.abs(m.parameters - _theta(a, b, 1)) < 4 * m.std_errors)


def test_fit_equals_sysidentpy_rrse():
    from sysidentpy.metrics import root_relative_squared_error

    u, y = _arx_data(8, n=1500, noise=0.5)
    model, _ = _sysidentpy_fit(u, y, 3, 3, 1)
    y_sid = model.predict(X=u.reshape(-1, 1), y=y.reshape(-1, 1))
    theirs = 100 * (1 - root_relative_squared_error(y.reshape(-1, 1), y_sid))
    m = arx(u, y, 3, 3, 1, 0.01, initial="data")
    assert m.fit_percent == pytest.approx(theirs, rel=1e-10)
    np.testing.assert_allclose(m.estimation.simulated, y_sid.ravel(), rtol=1e-9, atol=1e-9)


# --------------------------------------------------------------------------- MATLAB figures


def test_information_criteria_match_matlab_documented_example():
    # MATLAB's `aic` page: N = 300, V = 1.6575 (printed to 5 digits), d = 6 gives
    # AIC 1.0150e+03, AICc 1.0153e+03, nAIC 0.5453, BIC 1.0372e+03, FPE 1.7252.
    # The true V lies in [1.65745, 1.65755]; each documented value must be within
    # half a printed digit of our formula somewhere in that interval.
    documented = {"aic": (1015.0, 0.05), "aicc": (1015.3, 0.05), "naic": (0.5453, 5e-5),
                  "bic": (1037.2, 0.05), "fpe": (1.7252, 5e-5)}
    v_grid = np.linspace(1.65745, 1.65755, 101)
    for name, (value, half_digit) in documented.items():
        ours = np.array([getattr(information_criteria(v, 300, 6), name) for v in v_grid])
        assert np.any(np.abs(ours - value) <= half_digit), (name, ours.min(), ours.max())
    c = information_criteria(1.6575, 300, 6)
    assert c.aic == pytest.approx(1015.0, abs=0.05)
    assert c.naic == pytest.approx(0.5453, abs=5e-5)
    assert c.bic == pytest.approx(1037.2, abs=0.05)
    assert c.fpe == pytest.approx(1.7252, abs=5e-5)


def test_figures_on_result_use_these_formulas():
    u, y = _arx_data(5)
    m = arx(u, y, 3, 3, 1, 0.01)
    e = m.estimation.residuals
    c = information_criteria(float(np.mean(e**2)), e.size, 6)
    assert m.loss == c.loss and m.fpe == c.fpe and m.aic == c.aic and m.bic == c.bic


def test_fit_percent_definition():
    y = np.array([1.0, 3.0, 2.0, 5.0])
    yh = np.array([1.5, 2.5, 2.0, 4.0])
    expected = 100 * (1 - math.sqrt(0.25 + 0.25 + 0 + 1) / math.sqrt(np.sum((y - 2.75) ** 2)))
    assert fit_percent(y, yh) == pytest.approx(expected, rel=1e-14)


# --------------------------------------------------------------------------- simulate / predict


def test_simulate_zero_matches_python_control():
    u, y = _arx_data(9, n=300, noise=0.0)
    m = arx(u, y, 3, 3, 1, 0.01)
    t = np.arange(u.size) * 0.01
    resp = control.forced_response(m.transfer_function(), T=t, U=u)
    np.testing.assert_allclose(simulate(m.a, m.b, u, initial="zero"), resp.outputs, atol=1e-9)


def test_estimated_initial_condition_recovers_offset_start():
    # Start the system from a nonzero state: "estimate" fits it, "zero" cannot.
    u, _ = _arx_data(10, n=400, noise=0.0)
    zi = np.array([3.0, -1.0, 0.5])
    y = scipy.signal.lfilter(B_TRUE, A_TRUE, u, zi=zi)[0]
    assert fit_percent(y, simulate(A_TRUE, B_TRUE, u, initial="estimate", y=y)) == pytest.approx(100.0)
    assert fit_percent(y, simulate(A_TRUE, B_TRUE, u, initial="zero")) < 99.9


def test_predict_one_step_is_regression_and_long_horizon_is_free_run():
    u, y = _arx_data(11, n=500)
    m = arx(u, y, 3, 3, 1, 0.01)
    p1 = predict(m.a, m.b, u, y, 1)
    np.testing.assert_allclose(y[3:] - p1[3:], m.estimation.residuals, atol=1e-12)
    p_long = predict(m.a, m.b, u, y, 10_000)
    np.testing.assert_allclose(p_long, simulate(m.a, m.b, u, initial="data", y=y), atol=1e-9)
    # k-step errors grow with k on noisy data
    fits = [fit_percent(y, predict(m.a, m.b, u, y, k)) for k in (1, 3, 10)]
    assert fits[0] > fits[1] > fits[2]


def test_predict_k_step_equals_explicit_recursion():
    u, y = _arx_data(12, n=60)
    a, b, k = A_TRUE, B_TRUE, 4
    n0 = 3
    expected = y.copy()
    for t in range(n0, y.size):
        # start from measured data up to t-k, iterate the model to t
        z = {s: y[s] for s in range(t - k - 3, t - k + 1) if s >= 0}
        for s in range(max(t - k + 1, n0), t + 1):
            z[s] = -sum(a[i] * z.get(s - i, y[s - i]) for i in range(1, 4)) + sum(
                b[j] * u[s - j] for j in range(1, 4))
        expected[t] = z[t]
    np.testing.assert_allclose(predict(a, b, u, y, k), expected, atol=1e-12)


def test_compare_k_and_free_run():
    u, y = _arx_data(13, n=800)
    m = arx(u, y, 3, 3, 1, 0.01, prediction_horizon=5)
    assert compare(m, u, y) == pytest.approx(m.estimation.fit_percent)
    assert compare(m, u, y, k=5) == pytest.approx(m.estimation.prediction_fit_percent)
    # and the figure itself, from scratch: MATLAB's NRMSE fit of the zero-state
    # simulation (scipy's lfilter) and of the 1-step predictor (the regression)
    sim = scipy.signal.lfilter(m.b, m.a, u)
    nrmse_fit = 100 * (1 - np.linalg.norm(y - sim) / np.linalg.norm(y - y.mean()))
    assert compare(m, u, y, initial="zero") == pytest.approx(nrmse_fit, rel=1e-10)
    # (the first na samples have no full regressor and are taken as measured)
    one_step = y - scipy.signal.lfilter(m.a, [1.0], y) + scipy.signal.lfilter(m.b, [1.0], u)
    one_step[:3] = y[:3]
    one_fit = 100 * (1 - np.linalg.norm(y - one_step) / np.linalg.norm(y - y.mean()))
    assert compare(m, u, y, k=1) == pytest.approx(one_fit, rel=1e-10)


# --------------------------------------------------------------------------- resid


def test_resid_white_passes_and_underfit_fails():
    u, y = _arx_data(14, n=3000)
    good = arx(u, y, 3, 3, 1, 0.01).estimation.residual_test
    assert good.auto_pass and good.cross_pass
    assert good.auto[25] == pytest.approx(1.0)
    assert good.auto_bound == pytest.approx(2.5758 / math.sqrt(3000 - 3), rel=1e-4)
    bad = arx(u, y, 1, 1, 1, 0.01).estimation.residual_test
    assert not bad.auto_pass and not bad.cross_pass


def test_resid_correlations_match_direct_sums():
    rng = np.random.default_rng(15)
    e, u = rng.standard_normal(200), rng.standard_normal(200)
    r = resid(e, u, max_lag=5)
    n = 200
    for tau in (-3, 0, 2):
        if tau >= 0:
            reu = np.sum(e[tau:] * u[: n - tau]) / n
        else:
            reu = np.sum(e[: n + tau] * u[-tau:]) / n
        assert r.cross[5 + tau] == pytest.approx(reu / math.sqrt(np.mean(e**2) * np.mean(u**2)))
    assert r.auto[5 + 2] == pytest.approx(np.sum(e[2:] * e[:-2]) / np.sum(e * e))


def test_cross_band_accounts_for_input_and_residual_correlation():
    # Ljung eq. (16.66): var(sqrt(N) r_eu) = sum_k r_e(k) r_u(k). With white
    # residuals the band equals the auto band; with e and u both coloured (but
    # independent) it must widen so that still ~1 % of lags fall outside.
    rng = np.random.default_rng(16)
    n, trials = 2000, 300
    colour = lambda x: scipy.signal.lfilter([1.0], [1.0, -0.9], x)  # noqa: E731
    white = resid(rng.standard_normal(n), colour(rng.standard_normal(n)))
    assert white.cross_bound == pytest.approx(white.auto_bound, rel=0.15)
    outside, widths = 0, []
    for _ in range(trials):
        r = resid(colour(rng.standard_normal(n)), colour(rng.standard_normal(n)))
        outside += abs(r.cross[25]) > r.cross_bound
        widths.append(r.cross_bound / r.auto_bound)
    # naive white band: var ratio (1 + 0.81)/(1 - 0.81) ~ 9.5, i.e. ~40 % outside
    assert np.mean(widths) > 2.0
    assert outside / trials < 0.04


# --------------------------------------------------------------------------- python-control


def test_model_poles_zeros_dcgain_match_python_control():
    u, y = _arx_data(17, n=1000)
    m = arx(u, y, 3, 3, 1, 0.01)
    tf = m.transfer_function()
    assert isinstance(tf, control.TransferFunction) and tf.dt == 0.01
    assert isinstance(m.model, PolynomialModel) and m.model.a is m.a and m.model.ts_s == 0.01
    # z^3 A(z^-1) and z^3 B(z^-1): the same coefficient lists in positive powers
    np.testing.assert_allclose(np.sort_complex(tf.poles()), np.sort_complex(np.roots(m.a)), atol=1e-10)
    np.testing.assert_allclose(np.sort_complex(tf.zeros()), np.sort_complex(np.roots(m.b[1:])), atol=1e-10)
    np.testing.assert_allclose(np.sort_complex(m.poles), np.sort_complex(tf.poles()), atol=1e-10)
    np.testing.assert_allclose(np.sort_complex(m.zeros), np.sort_complex(tf.zeros()), atol=1e-10)
    assert m.dc_gain == pytest.approx(float(np.real(control.dcgain(tf))), rel=1e-10)
    assert m.stable == bool(np.all(np.abs(tf.poles()) < 1))
    # and back: python-control's polynomials are the model's, bit for bit
    back = PolynomialModel.from_transfer_function(tf)
    assert np.array_equal(back.a, m.a) and np.array_equal(back.b, m.b) and back.ts_s == m.ts_s


def test_delayed_model_has_origin_poles_and_same_response():
    a, b = np.array([1.0, -0.6]), np.array([0.0, 0.0, 0.0, 2.0, 1.0])
    u, y = _arx_data(18, a=a, b=b, noise=0.0, n=200)
    m = arx(u, y, 1, 2, 3, 0.5)
    poles = np.sort(np.abs(m.transfer_function().poles()))
    np.testing.assert_allclose(poles, [0, 0, 0, 0.6], atol=1e-6)
    np.testing.assert_allclose(np.sort(np.abs(m.poles)), [0, 0, 0, 0.6], atol=1e-6)
    resp = control.forced_response(m.transfer_function(), T=np.arange(200) * 0.5, U=u)
    np.testing.assert_allclose(resp.outputs, y, atol=1e-8)


def test_paper_like_integrator_pole_is_reported():
    a = np.array([1.0, -1.932, 1.09, -0.1577])
    b = np.array([0.0, 0.001269, 0.0004517, -0.0003498])
    rng = np.random.default_rng(19)
    u = 255.0 * np.sign(rng.standard_normal(3000))
    y = scipy.signal.lfilter(b, a, u) + scipy.signal.lfilter([1.0], a, 0.001 * rng.standard_normal(3000))
    m = arx(u, y, 3, 3, 1, 0.01)
    assert m.integrator_like_poles.size == 1
    assert abs(m.integrator_like_poles[0] - max(np.roots(a).real)) < 2e-3


# --------------------------------------------------------------------------- detrend, split, logs


def test_detrend_mean_and_linear_keep_trend():
    u, y = _arx_data(20, n=1000)
    k = np.arange(1000)
    m = arx(u + 5.0, y + 100.0, 3, 3, 1, 0.01, detrend="mean")
    assert m.trend.kind == "mean"
    assert m.trend.y_offset == pytest.approx(np.mean(y) + 100.0)
    assert m.trend.u_offset == pytest.approx(np.mean(u) + 5.0)
    # a mean-free estimate equals the estimate on the mean-removed data
    m0 = arx(u - u.mean(), y - y.mean(), 3, 3, 1, 0.01)
    np.testing.assert_allclose(m.parameters, m0.parameters, rtol=1e-9)

    y_lin = y + 2.0 + 0.01 * k
    m2 = arx(u + 0.001 * k, y_lin, 3, 3, 1, 0.01, detrend="linear")
    slope, offset = np.polyfit(k, y_lin, 1)
    np.testing.assert_allclose(m2.trend.y_trend(1000), offset + slope * k, rtol=1e-12)
    detrended = y_lin - m2.trend.y_trend(1000)
    np.testing.assert_allclose(m2.trend.retrend_output(detrended), y_lin, rtol=1e-12)
    # retrending a detrended simulation returns to the data's units
    sim = m.trend.retrend_output(m.estimation.simulated)
    assert fit_percent(y + 100.0, sim) == pytest.approx(m.estimation.fit_percent, rel=1e-9)


def test_split_and_validation_pair_agree():
    u, y = _arx_data(21, n=1000)
    m = arx(u, y, 3, 3, 1, 0.01, split=0.7)
    m2 = arx(u[:700], y[:700], 3, 3, 1, 0.01, validation=(u[700:], y[700:]))
    np.testing.assert_array_equal(m.parameters, m2.parameters)
    assert m.validation.fit_percent == m2.validation.fit_percent
    assert m.fit_percent == m.validation.fit_percent != m.estimation.fit_percent


def test_runlog_accepted(tmp_path):
    from pneusid.logs import make_frame, read_log

    rng = np.random.default_rng(22)
    n = 600
    u = np.rint(255 * np.sign(rng.standard_normal(n)))
    a = np.array([1.0, -1.5, 0.56])
    b = np.array([0.0, 0.002, 0.001])
    y = 100 + scipy.signal.lfilter(b, a, u) + scipy.signal.lfilter([1.0], a, 0.01 * rng.standard_normal(n))
    frame = make_frame(time_s=np.arange(n) * 0.01, u_pwm=u, valve_a_duty=np.where(u > 0, u, 0),
                       valve_b_duty=np.where(u < 0, -u, 0), position_mm=y, p1_mpa=np.full(n, 0.3))
    path = tmp_path / "run.csv"
    frame.to_csv(path, index=False)
    log = read_log(path)
    m = arx(log, na=2, nb=2, nk=1, detrend="mean", validation=log)
    m_arr = arx(u, y, 2, 2, 1, log.ts_s, detrend="mean")
    np.testing.assert_allclose(m.parameters, m_arr.parameters, rtol=1e-9)
    assert m.ts_s == pytest.approx(0.01)
    with pytest.raises(TypeError, match="keyword"):
        arx(log, 2, 2, 1)
    half = arx(log, na=2, nb=2, nk=1, split=0.5)
    ref = arx(u[:300], y[:300], 2, 2, 1, log.ts_s, validation=(u[300:], y[300:]))
    np.testing.assert_allclose(half.parameters, ref.parameters, rtol=1e-12)
    assert half.validation.fit_percent == pytest.approx(ref.validation.fit_percent, rel=1e-12)
    with pytest.raises(ParameterError, match="disagrees with the log's sample time"):
        arx(log, na=2, nb=2, nk=1, ts_s=0.02)


# --------------------------------------------------------------------------- order selection


def test_grid_rows_equal_from_scratch_arx():
    u, y = _arx_data(23, n=1200)
    uv, yv = _arx_data(24, n=800)
    tab = arxstruc(u, y, na=range(1, 5), nb=range(1, 4), nk=range(1, 4), validation=(uv, yv))
    assert len(tab) == 4 * 3 * 3
    for _, row in tab.iloc[[0, 7, 20, 35]].iterrows():
        m = arx(u, y, int(row.na), int(row.nb), int(row.nk), 0.01, validation=(uv, yv), initial="data")
        np.testing.assert_allclose(row.parameters, m.parameters, rtol=1e-9)
        assert row.loss_estimation == pytest.approx(m.loss, rel=1e-9)
        assert row.loss_validation == pytest.approx(m.validation.loss, rel=1e-9)
        assert row.fit_percent == pytest.approx(m.validation.fit_percent, rel=1e-9)
        assert row.prediction_fit_percent == pytest.approx(m.validation.prediction_fit_percent, rel=1e-9)


def test_grid_matches_arx_on_ill_conditioned_rig_data():
    # near-integrator + slow steps: cond(Phi) ~ 1e4..1e5; the grid's shared-QR
    # column selection must still agree with arx's own QR fit
    a = np.array([1.0, -1.932, 1.09, -0.1577])
    b = np.array([0.0, 0.001269, 0.0004517, -0.0003498])
    rng = np.random.default_rng(30)
    u = np.repeat(rng.choice([255.0, 0.0, -255.0], size=150), 20)
    y = scipy.signal.lfilter(b, a, u) + scipy.signal.lfilter([1.0], a, 0.01 * rng.standard_normal(3000))
    tab = arxstruc(u, y, na=range(2, 5), nb=range(2, 4), nk=[1, 2], free_run=False)
    assert len(tab) == 3 * 2 * 2
    for _, row in tab.iterrows():
        m = arx(u, y, int(row.na), int(row.nb), int(row.nk), 0.01)
        np.testing.assert_allclose(row.parameters, m.parameters, rtol=1e-9, atol=1e-12)
        assert row.loss_estimation == pytest.approx(m.loss, rel=1e-9)


def test_selstruc_finds_true_structure():
    a = np.array([1.0, -1.2, 0.5])
    b = np.array([0.0, 0.0, 1.0, 0.4])
    u, y = _arx_data(25, a=a, b=b, n=3000, noise=0.2)
    uv, yv = _arx_data(26, a=a, b=b, n=3000, noise=0.2)
    tab = arxstruc(u, y, na=range(1, 5), nb=range(1, 5), nk=range(1, 4), validation=(uv, yv))
    for rule in ("aic", "mdl"):
        best = selstruc(tab, rule)
        assert (best.na, best.nb, best.nk) == (2, 2, 2), rule
    v = tab.loss_validation.to_numpy()
    d, n = tab.n_parameters.to_numpy(), tab.n_validation.to_numpy()
    assert selstruc(tab, "aic").criterion == pytest.approx(np.min(np.log(v * (1 + 2 * d / n))))
    assert selstruc(tab, "fit").fit_percent == tab.fit_percent.max()


# --------------------------------------------------------------------------- measured data


def _dryer():
    data = np.loadtxt(DRYER)
    return data[:, 0], data[:, 1]


def test_dryer_matches_sysidentpy_and_fits_well():
    u, y = _dryer()
    # MATLAB's dryer2 demo: remove the means, estimate on the first half,
    # validate on the second.
    ue, ye = u[:500] - u[:500].mean(), y[:500] - y[:500].mean()
    m = arx(u[:500], y[:500], 2, 2, 3, 0.08, detrend="mean", validation=(u[500:], y[500:]))
    _, theirs = _sysidentpy_fit(ue, ye, 2, 2, 3)
    np.testing.assert_allclose(m.parameters, theirs, rtol=1e-8)
    print(f"dryer ARX(2,2,3): validation free-run fit {m.validation.fit_percent:.2f} %, "
          f"estimation {m.estimation.fit_percent:.2f} %, 1-step {m.validation.prediction_fit_percent:.2f} %")
    assert m.stable
    assert m.validation.fit_percent > 80.0
    assert m.validation.prediction_fit_percent > 90.0


# --------------------------------------------------------------------------- bad input


def test_bad_input_errors_name_the_culprit():
    # Argument checks are pneusid._validate's (ParameterError / ParameterTypeError,
    # the same class for the same defect in every module; they were
    # IdentificationError / TypeError here); what the data cannot support stays
    # IdentificationError.
    u, y = _arx_data(27, n=200)
    with pytest.raises(ParameterError, match=r"len\(u\)=200, len\(y\)=199"):
        arx(u, y[:-1], 2, 2, 1, 0.01)
    with pytest.raises(IdentificationError, match="too few samples.*6 parameters"):
        arx(u[:8], y[:8], 3, 3, 1, 0.01)
    with pytest.raises(IdentificationError, match="too few samples"):
        arx(u[:9], y[:9], 3, 3, 1, 0.01)  # 6 rows for 6 parameters: N <= d
    for name, args in (("na", (2.5, 2, 1)), ("nb", (2, 0, 1)), ("nk", (2, 2, -1)), ("na", (-1, 2, 1)),
                       ):  # nk = 0 is allowed (MATLAB allows it; see test_nk0_direct_feedthrough)
        with pytest.raises(ParameterError, match=rf"{name} must be an integer"):
            arx(u, y, *args, 0.01)
    with pytest.raises(ParameterTypeError, match=r"na must be an integer; got '3' \(str\)"):
        arx(u, y, "3", 2, 1, 0.01)
    y_nan = y.copy()
    y_nan[17] = np.nan
    with pytest.raises(ParameterError, match="y must be finite; sample 17 is nan"):
        arx(u, y_nan, 2, 2, 1, 0.01)
    u_inf = u.copy()
    u_inf[3] = np.inf
    with pytest.raises(ParameterError, match="u must be finite; sample 3 is inf"):
        arx(u_inf, y, 2, 2, 1, 0.01)
    with pytest.raises(IdentificationError, match="input u is constant"):
        arx(np.full(200, 255.0), y, 2, 2, 1, 0.01)
    with pytest.raises(IdentificationError, match="output y is constant"):
        arx(u, np.zeros(200), 2, 2, 1, 0.01)
    with pytest.raises(ParameterTypeError, match="ts"):
        arx(u, y, 2, 2, 1)
    with pytest.raises(ParameterError, match="ts_s must be a finite number > 0"):
        arx(u, y, 2, 2, 1, -0.01)
    with pytest.raises(ParameterTypeError, match=r"u must be an array of real numbers; got 'abc' \(str\)"):
        arx("abc", y, 2, 2, 1, 0.01)
    with pytest.raises(ParameterError, match="detrend must be one of"):
        arx(u, y, 2, 2, 1, 0.01, detrend="quadratic")
    with pytest.raises(ParameterError, match="split must be a finite number > 0 and < 1"):
        arx(u, y, 2, 2, 1, 0.01, split=1.5)
    with pytest.raises(TypeError, match="unexpected keyword"):
        arx(u, y, 2, 2, 1, 0.01, detrnd="mean")
    assert issubclass(IdentificationError, PneusidError) and issubclass(ParameterError, PneusidError)


def test_not_persistently_exciting_input_is_rank_deficient():
    # A square wave of period 2 (u = ±1 alternating) excites only one frequency:
    # persistently exciting of order 2, so nb = 4 cannot be identified.
    n = 400
    u = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)
    rng = np.random.default_rng(28)
    y = scipy.signal.lfilter([0, 1.0], [1, -0.5], u) + 0.01 * rng.standard_normal(n)
    with pytest.raises(IdentificationError, match="na=1, nb=4, nk=1 is rank-deficient.*persistently exciting"):
        arx(u, y, 1, 4, 1, 0.01)
    # and the order it does support works
    assert isinstance(arx(u, y, 1, 1, 1, 0.01), ArxResult)


def test_other_functions_check_their_input():
    with pytest.raises(ParameterError, match="initial must be one of"):
        simulate([1, -0.5], [0, 1], np.ones(5), initial="guess")
    with pytest.raises(ParameterTypeError, match="needs the measured output y"):
        simulate([1, -0.5], [0, 1], np.ones(5), initial="data")
    with pytest.raises(ParameterError, match="k must be an integer >= 1"):
        predict([1, -0.5], [0, 1], np.ones(5), np.ones(5), 0)
    with pytest.raises(ParameterError, match=r"len\(e\)=5, len\(u\)=4"):
        resid(np.ones(5), np.ones(4))
    with pytest.raises(ParameterError, match="rule must be one of 'aic', 'mdl', 'fit', 'loss'"):
        selstruc(arxstruc(*_arx_data(0, n=300), na=[1], nb=[1], nk=[1]), "bic?")
    with pytest.raises(ParameterError, match=r"a must be monic, \[1, a1, ...\]"):
        simulate([2.0, 1.0], [0, 1], np.ones(3))


# --------------------------------------------------------------------------- issue 9: delays, offsets, integrator


def test_nk0_direct_feedthrough_equals_lstsq_on_the_written_out_regression():
    # MATLAB allows nk = 0: y(t) = -a1 y(t-1) + b0 u(t) + b1 u(t-1)
    a, b = np.array([1.0, -0.7]), np.array([0.8, 0.3])
    u, y = _arx_data(31, a=a, b=b, n=1500, noise=0.05)
    m = arx(u, y, 1, 2, 0, 0.01)
    phi = np.column_stack([-y[:-1], u[1:], u[:-1]])  # rows t = 1..N-1
    theirs, *_ = np.linalg.lstsq(phi, y[1:], rcond=None)
    np.testing.assert_allclose(m.parameters, theirs, rtol=1e-9)
    assert m.nk == 0 and m.b.size == 2 and m.model.nk == 0
    assert np.all(np.abs(m.parameters - np.r_[a[1:], b]) < 4 * m.std_errors)


def test_integrating_arx_round_trip_within_std_over_seeds():
    # A cylinder: the speed w = y(t) - y(t-1) obeys A_d w = B u + e; y integrates it.
    a_d, b = np.array([1.0, -0.6]), np.array([0.0, 0.004, 0.002])
    hits, n_seeds = 0, 30
    for seed in range(n_seeds):
        rng = np.random.default_rng(100 + seed)
        u = np.repeat(rng.choice([-255.0, 0.0, 255.0], 200), 15)
        w = scipy.signal.lfilter(b, a_d, u) + scipy.signal.lfilter([1.0], a_d, 0.01 * rng.standard_normal(u.size))
        y = 100.0 + np.cumsum(w)
        m = arx(u, y, 1, 2, 1, 0.01, integrator=True)
        hits += np.all(np.abs(m.parameters - np.r_[a_d[1:], b[1:]]) < 3 * m.std_errors)
        # position form: a = conv(a_d, [1, -1]), a pole at exactly 1, the free pole estimated
        np.testing.assert_allclose(m.a, np.convolve(np.r_[1.0, m.parameters[:1]], [1.0, -1.0]), rtol=1e-15)
        assert m.structure == "arx-integrator" and m.integrator and m.model.integrator
        assert np.min(np.abs(m.poles - 1.0)) < 1e-12
        np.testing.assert_allclose(m.free_poles, [-m.parameters[0]], atol=1e-12)
    assert hits >= 0.9 * n_seeds, hits  # 3 sigma: ~0.8 % of draws miss one of 3 parameters


def test_integrating_arx_figures_are_on_positions():
    rng = np.random.default_rng(40)
    u = np.repeat(rng.choice([-255.0, 0.0, 255.0], 150), 20)
    w = scipy.signal.lfilter([0.0, 0.004], [1.0, -0.5], u) + 0.01 * rng.standard_normal(u.size)
    y = 50.0 + np.cumsum(w)
    m = arx(u, y, 1, 1, 1, 0.01, integrator=True, initial="zero")
    # the one-step errors are those of the increments' regression
    dy = np.diff(y)
    e_incr = dy[1:] - (-m.parameters[0] * dy[:-1] + m.parameters[1] * u[1:-1])
    np.testing.assert_allclose(m.estimation.residuals, e_incr, atol=1e-10)
    # the free run is the position model's, from a zero state (the offset of 50 mm is not explained)
    sim = scipy.signal.lfilter(m.b, m.a, u)
    assert m.estimation.fit_percent == pytest.approx(fit_percent(y, sim), rel=1e-12)


def test_intercept_becomes_the_operating_point():
    # stable ARX about y0 = 40: A (y - 40) = B u + e  <=>  A y = B u + A(1) 40 + e
    a, b = np.array([1.0, -0.8]), np.array([0.0, 0.5])
    u, y = _arx_data(41, a=a, b=b, n=3000, noise=0.05)
    m = arx(u, y + 40.0, 1, 1, 1, 0.01, intercept=True)
    assert m.parameter_names == ["a1", "b1", "c"]
    assert m.offsets.y0 == pytest.approx(40.0, abs=4 * m.std_errors[2] / 0.2)
    assert m.intercept == pytest.approx(m.offsets.y0 * float(np.sum(m.a)), rel=1e-12)
    # an integrator with an input offset: the output holds still at u0 = 7
    rng = np.random.default_rng(42)
    uu = np.repeat(rng.choice([-50.0, 7.0, 60.0], 300), 10)
    w = scipy.signal.lfilter([0.0, 0.01], [1.0, -0.5], uu - 7.0) + 0.001 * rng.standard_normal(uu.size)
    mi = arx(uu, np.cumsum(w), 1, 1, 1, 0.01, integrator=True, intercept=True)
    assert mi.offsets.u0 == pytest.approx(7.0, abs=0.05)
    # an exact pole at z = 1 in a plain ARX (noise-free integrating data): the constant is a drift
    k = np.arange(400.0)
    ramp_u = np.where((k // 20) % 2 == 0, 1.0, -1.0)
    with pytest.raises(IdentificationError, match=r"A\(1\) = 0 \(a pole at z = 1\), so the constant is a drift"):
        arx(ramp_u, np.cumsum(ramp_u), 1, 1, 0, 0.01, intercept=True)


def test_validation_data_get_the_estimation_trend_not_their_own():
    (u, y), (uv, yv) = _arx_data(43, n=1200), _arx_data(44, n=800)
    m = arx(u + 3.0, y + 10.0, 3, 3, 1, 0.01, detrend="mean", validation=(uv + 5.0, yv + 20.0))
    assert m.validation_trend is m.trend
    # MATLAB detrend(zv, getTrend(ze)): the estimation means, by hand
    ud, yd = uv + 5.0 - np.mean(u + 3.0), yv + 20.0 - np.mean(y + 10.0)
    e = scipy.signal.lfilter(m.a, [1.0], yd) - scipy.signal.lfilter(m.b, [1.0], ud)
    assert m.validation.loss == pytest.approx(np.mean(e[3:] ** 2), rel=1e-10)
    # compare() applies the same (estimation) trend to new data ...
    own = arx(u + 3.0, y + 10.0, 3, 3, 1, 0.01, detrend="mean")
    assert compare(own, uv + 5.0, yv + 20.0) == pytest.approx(m.validation.fit_percent, rel=1e-10)
    # ... which is not what removing the validation set's own means gives (that would leak them)
    leak = assess(own.model, uv + 5.0 - np.mean(uv + 5.0), yv + 20.0 - np.mean(yv + 20.0))
    assert abs(leak.criteria.loss - m.validation.loss) > 1e-3 * m.validation.loss


def test_delayest_finds_the_delay():
    for true_nk in (0, 1, 3, 6):
        b = np.r_[np.zeros(true_nk), 1.0, 0.5]
        u, y = _arx_data(50 + true_nk, a=np.array([1.0, -0.7]), b=b, n=3000, noise=0.05)
        assert delayest(u, y, na=1, nb=2, nk=range(0, 9)) == true_nk


def test_arxstruc_integrator_and_nk0_rows_equal_arx():
    rng = np.random.default_rng(60)
    u = np.repeat(rng.choice([-255.0, 0.0, 255.0], 200), 12)
    w = scipy.signal.lfilter([0.002, 0.003], [1.0, -0.5], u) + 0.01 * rng.standard_normal(u.size)
    y = np.cumsum(w)
    tab = arxstruc(u, y, na=[0, 1, 2], nb=[1, 2], nk=[0, 1], integrator=True, free_run=False)
    assert len(tab) == 12
    for _, row in tab.iterrows():
        m = arx(u, y, int(row.na), int(row.nb), int(row.nk), 0.01, integrator=True)
        np.testing.assert_allclose(row.parameters, m.parameters, rtol=1e-8, atol=1e-12)
        assert row.loss_estimation == pytest.approx(m.loss, rel=1e-9)
    best = selstruc(tab, "aic")
    assert (int(best.na), int(best.nb), int(best.nk)) == (1, 2, 0)


def test_estimated_initial_state_equals_the_direct_lstsq_of_free_responses():
    # the fast "estimate" (impulse response shifts, cut where decayed) against the
    # definition: one lfilter free response per state, np.linalg.lstsq
    rng = np.random.default_rng(61)
    cases = [([1.0, -1.5, 0.7, -0.1], [0.0, 1.0, 0.5, -0.3]), ([1.0, -2.0, 1.0], [0.0, 0.1, 0.05]),
             ([1.0, -1.0002], [0.0, 1.0]), ([1.0, -0.5], [0.0, 1.0, 0.3, 0.2])]
    for a, b in cases:
        a, b = np.array(a), np.array(b)
        n_state = max(a.size, b.size) - 1
        u = rng.standard_normal(3000)
        y = scipy.signal.lfilter(b, a, u, zi=rng.standard_normal(n_state))[0] + 0.01 * rng.standard_normal(3000)
        forced = scipy.signal.lfilter(b, a, u)
        free = np.column_stack([scipy.signal.lfilter(b, a, np.zeros(3000), zi=np.eye(n_state)[i])[0]
                                for i in range(n_state)])
        z0, *_ = np.linalg.lstsq(free, y - forced, rcond=None)
        np.testing.assert_allclose(simulate(a, b, u, initial="estimate", y=y), forced + free @ z0,
                                   rtol=1e-9, atol=1e-9 * np.abs(y).max())


def test_joint_residual_tests_hold_their_level_where_per_lag_bands_do_not():
    # 300 white residual records against a coloured input: Ljung's joint tests reject
    # about 1 % at 99 %; "every one of 25 lags inside its 99 % band" about 22 %.
    rng = np.random.default_rng(62)
    n, trials = 2000, 300
    joint_w = joint_i = band_w = 0
    for _ in range(trials):
        r = resid(rng.standard_normal(n), scipy.signal.lfilter([1.0], [1.0, -0.9], rng.standard_normal(n)))
        joint_w += not r.whiteness_pass
        joint_i += not r.independence_pass
        band_w += not r.auto_pass
    assert joint_w / trials < 0.04 and joint_i / trials < 0.04
    assert band_w / trials > 0.1
    # the statistic is the Box-Pierce sum and its limit the chi-square(25) quantile (scipy.stats)
    e = rng.standard_normal(n)
    r = resid(e, rng.standard_normal(n))
    rho = np.array([e[k:] @ e[: n - k] for k in range(1, 26)]) / (e @ e)
    assert r.whiteness_statistic == pytest.approx(n * np.sum(rho**2), rel=1e-10)
    assert r.whiteness_limit == pytest.approx(scipy.stats.chi2.ppf(0.99, 25), rel=1e-10)
    # an underfit model fails both
    u, y = _arx_data(63, n=3000)
    bad = arx(u, y, 1, 1, 1, 0.01).estimation.residual_test
    assert not bad.whiteness_pass and not bad.independence_pass


def test_effect_of_residual_correlation_equals_the_direct_regression():
    # the fit points a filter of past inputs would add: from correlations, against lstsq
    u, y = _arx_data(64, n=3000)
    m = arx(u, y, 1, 1, 1, 0.01)  # underfit: the residuals hold input dynamics
    f = m.estimation
    e, ue, m_lag = f.residuals, u[1:], 25
    rows = e.size - m_lag
    phi = np.column_stack([ue[m_lag - k: m_lag - k + rows] for k in range(m_lag + 1)])
    coef, *_ = np.linalg.lstsq(phi, e[m_lag:], rcond=None)
    gain_direct = 100 * (np.linalg.norm(e[m_lag:]) - np.linalg.norm(e[m_lag:] - phi @ coef)) / np.linalg.norm(y - y.mean())
    assert f.independence_effect_percent == pytest.approx(gain_direct, rel=0.05)
    assert f.independence_effect_percent > 10
    good = arx(u, y, 3, 3, 1, 0.01).estimation
    assert good.independence_effect_percent < 0.1 and good.whiteness_effect_percent < 0.1


def test_ts_s_is_the_sample_time_and_ts_its_deprecated_name(tmp_path):
    # one name for the sample time across the package (ts_s); the old keyword still works, warned
    from pneusid.ident import hammerstein, narx, oe, read_csv_data, ss

    rng = np.random.default_rng(5)
    u = rng.standard_normal(400)
    y = scipy.signal.lfilter([0, 0.5], [1, -0.8], u)
    ref = arx(u, y, 1, 1, 1, ts_s=0.01)
    for fit in (arx, oe, hammerstein):
        with pytest.warns(DeprecationWarning, match=r"ts= is deprecated: call it ts_s="):
            assert fit(u, y, 1, 1, 1, ts=0.01).model.ts_s == 0.01
    with pytest.warns(DeprecationWarning, match=r"ts= is deprecated"):
        assert arx(u, y, 1, 1, 1, ts=0.01).parameters.tolist() == ref.parameters.tolist()
    with pytest.warns(DeprecationWarning, match=r"ts= is deprecated"):
        assert narx(u, y, ts=0.01, ylag=1, xlag=1, degree=1).model.ts_s == 0.01
    with pytest.warns(DeprecationWarning, match=r"ts= is deprecated"):
        assert ss(u, y, 1, ts=0.01).model.ts_s == 0.01
    with pytest.raises(ParameterTypeError, match=r"give ts_s= or its old name ts=, not both"):
        arx(u, y, 1, 1, 1, ts_s=0.01, ts=0.01)
    p = tmp_path / "d.csv"
    p.write_text("u,y\n" + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(u[:10], y[:10])))
    with pytest.warns(DeprecationWarning, match=r"ts= is deprecated"):
        assert read_csv_data(p, input_col="u", output_col="y", ts=0.01).ts_s == 0.01
def test_the_former_module_paths_still_import_the_same_objects():
    """Scripts written against pneusid.identify and pneusid.modelfile keep working:
    every name those modules defined is there, and it is the very object of pneusid.ident."""
    import pneusid.ident
    import pneusid.identify
    import pneusid.modelfile

    for shim in (pneusid.identify, pneusid.modelfile):
        assert shim.__all__, shim.__name__
        for name in shim.__all__:
            assert getattr(shim, name) is getattr(pneusid.ident, name), (shim.__name__, name)
    assert {"arx", "arxstruc", "selstruc", "delayest", "compare", "simulate", "predict", "resid",
            "fit_percent", "ArxResult", "IdentifiedModel", "Trend"} <= set(pneusid.identify.__all__)
    assert {"read_model", "write_model", "ModelFile", "PAPER_EQ1"} <= set(pneusid.modelfile.__all__)
