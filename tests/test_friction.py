"""Tests of pneusid.ident.friction: a round trip (a simulated rod with Coulomb and viscous
friction identified back), the compiled free run against the same function run as plain
Python, its sensitivities against finite differences, bad input, the score's window start;
on the real EMPS record (skipped where absent) the friction integrator against plain ARX
under the search protocol."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pneusid.errors import IdentificationError, ParameterError, ParameterTypeError
from pneusid.ident import benchmarksets
from pneusid.ident.benchmarksets import simulation_rmse
from pneusid.ident.friction import _kernel, _simulate, free_run, friction_integrator
from pneusid.ident.iddata import IdData
from pneusid.ident.search import candidates, search


def _rod(theta, nb, seed, n=6000, noise=0.005, hold=150):
    """A rod driven by held random inputs of both signs, some of them inside the friction."""
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.uniform(-3.0, 3.0, n // hold + 1), hold)[:n]
    y = np.empty(n)
    free_run(np.asarray(theta, dtype=float), nb, u, y, np.empty((0, len(theta))))
    return u, y + noise * rng.standard_normal(n)


def test_round_trip_recovers_pole_gain_coulomb_level_and_offset():
    # a = 0.995, B(1) = 0.004, uc = 0.6 input units of Coulomb friction, u0 = -0.15
    for nb, b in ((1, [0.004]), (2, [0.003, 0.001])):
        theta = [0.995, *b, 0.6, -0.15, 5.0, 0.0]
        u, y = _rod(theta, nb, seed=nb)
        m = friction_integrator(u, y, nb, 0.01)
        assert m.structure == "friction-integrator" and m.parameter_names[-3:] == ["uc", "u0", "y0"]
        assert m.viscous_pole == pytest.approx(0.995, abs=2e-4)
        assert m.speed_gain == pytest.approx(0.004, rel=0.01)
        np.testing.assert_allclose(m.parameters[1:nb + 1], b, atol=2e-4)
        assert m.coulomb_level == pytest.approx(0.6, abs=0.01)
        assert m.input_offset == pytest.approx(-0.15, abs=0.01)
        # the residual is the measurement noise, and the linear block design uses is B/((1 - a q^-1)(1 - q^-1))
        assert math.sqrt(m.noise_variance) == pytest.approx(0.005, rel=0.1)
        assert m.model.integrator and m.model.output_error and m.model.structure == "oe"
        np.testing.assert_allclose(np.sort(m.poles.real), [m.viscous_pole, 1.0], atol=1e-9)
        assert m.offsets.u0 == m.input_offset
        assert m.estimation.fit_percent > 99.0 and m.verdict.status in ("accept", "caution")


def test_the_fit_follows_the_friction_not_an_input_threshold():
    # inputs up to twice the training range: the friction opposes the speed, so the model fitted
    # on small inputs still simulates the large ones (an input deadband would not)
    theta = [0.995, 0.004, 0.6, -0.15, 0.0, 0.0]
    u, y = _rod(theta, 1, seed=5)
    m = friction_integrator(u, y, 1, 0.01)
    rng = np.random.default_rng(6)
    u2 = np.repeat(rng.uniform(-6.0, 6.0, 41), 150)
    y2 = np.empty(u2.size)
    free_run(np.asarray(theta, dtype=float), 1, u2, y2, np.empty((0, 6)))
    test = IdData(u=u2, y=y2, ts_s=0.01)
    assert simulation_rmse(m, test, 20) < 0.01 * np.ptp(y2)


def test_compiled_free_run_equals_plain_python():
    rng = np.random.default_rng(3)
    u = rng.uniform(-2.0, 2.0, 400)
    for nb, theta in ((1, [0.98, 0.02, 0.5, 0.1, 1.0, 0.03]), (3, [0.9, 0.01, 0.02, -0.005, 0.3, -0.2, 0.0, -0.1]),
                      (1, [0.98, 0.02, 0.0, 0.1, 1.0, 0.03])):  # the last without Coulomb friction
        theta = np.asarray(theta)
        y_ref, j_ref = np.empty(u.size), np.empty((u.size, theta.size))
        free_run(theta, nb, u, y_ref, j_ref)
        y, jac = _simulate(theta, nb, u, jacobian=True)
        np.testing.assert_allclose(y, y_ref, rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(jac, j_ref, rtol=1e-12, atol=1e-12)
        assert _kernel().py_func is free_run


def test_sensitivities_are_the_derivatives_of_the_free_run():
    rng = np.random.default_rng(4)
    u = rng.uniform(-2.0, 2.0, 300)
    theta = np.array([0.97, 0.02, 0.01, 0.4, 0.1, 1.0, 0.05])
    _, jac = _simulate(theta, 2, u, jacobian=True)
    h = 1e-7
    for q in range(theta.size):
        step = np.zeros(theta.size)
        step[q] = h * max(1.0, abs(theta[q]))
        fd = (_simulate(theta + step, 2, u) - _simulate(theta - step, 2, u)) / (2 * step[q])
        np.testing.assert_allclose(jac[:, q], fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())


def test_the_score_starts_from_the_state_fitted_on_the_window():
    theta = [0.995, 0.004, 0.6, -0.15, 0.0, 0.0]
    u, y = _rod(theta, 1, seed=7, n=3000)
    m = friction_integrator(u, y, 1, 0.01)
    # a record that starts in motion, away from zero: the window finds its position and speed
    u2, y2 = _rod([0.995, 0.004, 0.6, -0.15, 40.0, 0.3], 1, seed=8, n=2000)
    rmse = simulation_rmse(m, IdData(u=u2, y=y2, ts_s=0.01), 50)
    assert rmse < 0.05  # from rest at 0 the run would start 40 mm and 0.3 mm per sample away


def test_bad_input_is_named():
    u, y = _rod([0.995, 0.004, 0.6, -0.15, 0.0, 0.0], 1, seed=9, n=600)
    with pytest.raises(ParameterError, match="nb must be"):
        friction_integrator(u, y, 0, 0.01)
    with pytest.raises(ParameterTypeError, match="nb must be an integer"):
        friction_integrator(u, y, "two", 0.01)
    with pytest.raises(ParameterTypeError, match="ts_s"):
        friction_integrator(u, y, 1)
    with pytest.raises(IdentificationError, match="input u is constant"):
        friction_integrator(np.ones(600), y, 1, 0.01)
    with pytest.raises(IdentificationError, match="too few"):
        friction_integrator(np.linspace(-1.0, 1.0, 40), y[:40], 1, 0.01)
    with pytest.raises(IdentificationError, match="speed gain"):
        friction_integrator(u, -y, 1, 0.01)  # the output moves against the input
    with pytest.raises(ParameterError, match="initial"):
        friction_integrator(u, y, 1, 0.01, initial="rest")
    data = IdData(u=u, y=y, ts_s=0.01)
    with pytest.raises(ParameterTypeError, match="pass nb by keyword"):
        friction_integrator(data, 2)


def test_a_one_way_record_fixes_the_coulomb_level_and_says_so():
    rng = np.random.default_rng(10)
    u = 1.0 + np.repeat(rng.uniform(0.0, 2.0, 41), 100)[:4000]
    y = np.empty(u.size)
    free_run(np.array([0.99, 0.01, 0.5, 0.0, 0.0, 0.0]), 1, u, y, np.empty((0, 6)))
    m = friction_integrator(u, y + 0.001 * rng.standard_normal(u.size), 1, 0.01)
    assert m.coulomb_level == 0.0 and "Coulomb level not estimated" in m.notes[0]
    assert m.parameter_names == ["a", "b1", "u0", "y0"]  # uc is not an estimate
    assert "Coulomb level not estimated" in " ".join(m.verdict.reasons)
    assert m.verdict.checks["conditioning"].details["parameter"] != "uc"


def test_on_emps_the_friction_integrator_beats_plain_arx(benchmark_folder):
    # EMPS: a positioning rod with Coulomb friction (the reference grey box: Fc = 20.4 N, 0.58 V
    # of its 35.15 N/V drive; offset -3.16 N, -0.090 V). Under the search protocol (fit on the
    # training half, score the free run on the selection half from its first 20 samples) the
    # friction structure must beat plain ARX, and its parameters be the rod's physics.
    emps = benchmarksets.load("EMPS", benchmark_folder)
    plain = search("arx", emps.train, emps.select, n_init=emps.n_init, max_order=3)
    first = {c.label: c for c in candidates("friction-integrator")}["[1 1 1]"].fit(emps.train)
    score = simulation_rmse(first, emps.select, emps.n_init)
    assert score < plain.select_rmse, (score, plain.label, plain.select_rmse)
    a, b, uc, u0 = benchmarksets.emps_reference_friction(emps.train.ts_s)
    assert first.coulomb_level == pytest.approx(uc, rel=0.1)
    assert first.input_offset == pytest.approx(u0, abs=0.02)
    assert first.viscous_pole == pytest.approx(a, abs=3e-4)
    assert first.speed_gain == pytest.approx(b, rel=0.1)
