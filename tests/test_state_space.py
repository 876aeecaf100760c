"""Tests of pneusid.ident.state_space: the subspace estimate and its refinement recover known
systems, the order from the singular values, the refined fit never below the N4SID start,
the model file round trip, bad input."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from pneusid.errors import ParameterError
from pneusid.ident.state_space import n4sid, ss

A_TRUE = np.array([1.0, -1.5, 0.7])
B_TRUE = np.array([0.0, 1.0, 0.5])


def _data(seed, n=3000, noise=0.3):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    # the system as a scipy state-space realisation, simulated by scipy (not by pneusid)
    sys = scipy.signal.dlti(B_TRUE[1:], A_TRUE, dt=0.01).to_ss()
    _, y, _ = scipy.signal.dlsim(sys, u)
    return u, y.ravel() + noise * rng.standard_normal(n)


def test_n4sid_recovers_the_poles_of_a_known_system():
    u, y = _data(0, noise=0.0)
    est = n4sid(u, y, 2)
    np.testing.assert_allclose(np.sort_complex(np.roots(est.a)), np.sort_complex(np.roots(A_TRUE)), atol=1e-6)
    np.testing.assert_allclose(est.b, B_TRUE, atol=1e-6)
    # the realisation (A, B, C) has that transfer function (scipy's conversion)
    num, den = scipy.signal.ss2tf(est.A, est.B, est.C, est.D)
    np.testing.assert_allclose(den, A_TRUE, atol=1e-6)
    np.testing.assert_allclose(num[0], B_TRUE, atol=1e-6)
    # the singular values drop after the true order
    s = est.singular_values
    assert s[1] / s[2] > 1e3 * s[0] / s[1]


def test_ss_round_trip_and_the_order_from_the_singular_values():
    u, y = _data(1)
    m = ss(u, y, "auto", 0.01, orders=range(1, 6))
    assert m.structure == "ss" and m.order_rule == "singular values" and m.order == 2
    assert m.model.output_error and m.nk == 1 and m.nf == m.nb == 2
    theta_true = np.r_[A_TRUE[1:], B_TRUE[1:], 0.0]
    assert np.all(np.abs(m.parameters - theta_true) < 4 * m.std_errors), (m.parameters, m.std_errors)
    assert m.estimation.fit_percent >= m.n4sid_fit_percent - 1e-9


def test_ss_order_chosen_on_validation_data():
    u, y = _data(2)
    uv, yv = _data(3)
    m = ss(u, y, "auto", 0.01, orders=[1, 2, 3], validation=(uv, yv))
    assert m.order_rule == "validation fit" and set(m.order_fits) == {1, 2, 3}
    assert m.order == max(m.order_fits, key=m.order_fits.get)
    assert m.order_fits[2] > m.order_fits[1] + 5


def test_ss_model_file_round_trip(tmp_path):
    from pneusid.ident.modelfile import read_model, write_model

    u, y = _data(4)
    m = ss(u, y, 2, 0.01)
    path = write_model(tmp_path / "model.json", m)
    back = read_model(path)
    assert back.structure == "ss"
    np.testing.assert_allclose(back.a, m.a, rtol=1e-12)
    np.testing.assert_allclose(back.b, m.b, rtol=1e-12)


def test_bad_input_names_the_argument():
    u, y = _data(5, n=400)
    with pytest.raises(ParameterError, match=r"order must be an integer >= 1 or 'auto'; got 'best'"):
        ss(u, y, "best", 0.01)
    with pytest.raises(ParameterError, match=r"order must be an integer >= 1; got 0"):
        ss(u, y, 0, 0.01)
    with pytest.raises(TypeError, match="unexpected keyword"):
        ss(u, y, 2, 0.01, detrnd="mean")


def test_an_unstable_subspace_start_is_scored_minus_inf_and_lapack_never_sees_it(benchmark_folder, capfd):
    # EMPS (a real integrating rig), the training part: N4SID's order-6 realisation has a pole at
    # |z| = 1.25, so its free run overflows. That start was once handed to LAPACK with NaN columns,
    # which printed "DLASCL parameter number 4 had an illegal value" on the terminal.
    from pneusid.ident import benchmarksets

    data = benchmarksets.load("EMPS", benchmark_folder)
    m = ss(data.train, order=6, detrend="mean")
    assert np.max(np.abs(np.roots(m.n4sid_estimate.a))) > 1.0   # the case the test is about
    assert m.n4sid_fit_percent == -np.inf                          # a diverged free run fits nothing
    assert np.isfinite(m.estimation.fit_percent)                   # the refinement started elsewhere
    out, err = capfd.readouterr()
    assert (out, err) == ("", "")
