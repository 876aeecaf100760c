"""Tests of pneusid.ident.block_oriented: round trips of the input map (gain per direction and
deadbands) and the linear block, what the data cannot determine, the Jacobian."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from pneusid.errors import ParameterError, ParameterTypeError
from pneusid.ident.block_oriented import HammersteinResult, _Nonlinearity, _OutputErrorHammerstein, hammerstein
from pneusid.ident import compare
from pneusid.model import InputNonlinearity
from pneusid.ident.pem import LinearBlock

TRUE_MAP = InputNonlinearity(deadband_positive=30.0, deadband_negative=20.0, gain_negative=1.4)
A_D, B = np.array([1.0, -0.6]), np.array([0.0, 0.004])


def _rig_like(seed, levels=(-255.0, -150.0, -60.0, 0.0, 60.0, 150.0, 255.0), n_runs=400, hold=15, noise=0.02,
              f=TRUE_MAP):
    """A cylinder-like plant: v = f(u), speed A_d w = B v, position y = 80 + sum w, encoder-like noise."""
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.choice(levels, n_runs), hold)
    w = scipy.signal.lfilter(B, A_D, f(u))
    return u, 80.0 + np.cumsum(w) + noise * rng.standard_normal(u.size)


def test_round_trip_of_the_map_and_the_block_within_std_over_seeds():
    truth = {"a1": -0.6, "b1": 0.004, "y0": 80.0, "gain_negative": 1.4, "deadband_positive": 30.0,
             "deadband_negative": 20.0}
    hits = 0
    for seed in range(10):
        u, y = _rig_like(seed)
        m = hammerstein(u, y, 1, 1, 1, 0.01, integrator=True)
        assert isinstance(m, HammersteinResult) and m.structure == "hammerstein" and m.notes == ()
        assert m.parameter_names == list(truth)
        errors = np.abs(m.parameters - np.array(list(truth.values())))
        hits += np.all(errors < 4 * m.std_errors)
        assert m.nonlinearity.deadband_positive == pytest.approx(30.0, abs=1.0)
        assert m.nonlinearity.gain_negative == pytest.approx(1.4, rel=0.01)
    assert hits >= 9, hits


def test_three_levels_cannot_tell_a_deadband_from_a_gain():
    # the rig's excitation: -255, 0, +255 only. The deadband is fixed at 0 (said so) and
    # the gain ratio it does determine is the ratio of the speeds f(-255)/f(255).
    u, y = _rig_like(3, levels=(-255.0, 0.0, 255.0))
    m = hammerstein(u, y, 1, 1, 1, 0.01, integrator=True)
    assert m.parameter_names == ["a1", "b1", "y0", "gain_negative"]
    assert m.nonlinearity.deadband_positive == 0.0 and m.nonlinearity.deadband_negative == 0.0
    assert len(m.notes) == 2 and "cannot tell a deadband from a gain" in m.notes[0]
    assert all(note in m.verdict.reasons for note in m.notes)
    speed_ratio = TRUE_MAP(np.array([-255.0]))[0] / TRUE_MAP(np.array([255.0]))[0]
    assert -m.nonlinearity.gain_negative == pytest.approx(speed_ratio, rel=0.01)
    # the speed at +255 (mm per sample) is right, however it is split between gain and deadband
    a1, b1 = m.parameters[:2]
    assert b1 * 255.0 / (1 + a1) == pytest.approx(B[1] * TRUE_MAP(np.array([255.0]))[0] / (1 + A_D[1]), rel=0.01)


def test_arx_block_on_equation_error_data():
    rng = np.random.default_rng(5)
    u = np.repeat(rng.choice([-255.0, -100.0, 0.0, 100.0, 255.0], 500), 8)
    f = InputNonlinearity(gain_negative=0.7)
    y = scipy.signal.lfilter([0.0, 0.01], [1.0, -0.8], f(u)) + scipy.signal.lfilter(
        [1.0], [1.0, -0.8], 0.05 * rng.standard_normal(u.size))
    m = hammerstein(u, y, 1, 1, 1, 0.01, linear="arx", deadband=(0.0, 0.0))
    assert m.parameter_names == ["a1", "b1", "gain_negative"]
    assert np.all(np.abs(m.parameters - [-0.8, 0.01, 0.7]) < 4 * m.std_errors)
    assert m.whiteness_applies and not m.model.output_error
    assert compare(m, u, y, k=1) == pytest.approx(m.estimation.prediction_fit_percent, rel=1e-12)


def test_analytic_jacobian_equals_finite_differences():
    u, _ = _rig_like(8, n_runs=60)
    block = LinearBlock(1, 2, 1, True)
    nl = _Nonlinearity(u, "auto")
    problem = _OutputErrorHammerstein(block, nl, u)
    theta = np.array([-0.5, 0.003, 0.001, 70.0, 1.2, 25.0, 15.0])
    step = np.array([1e-6, 1e-9, 1e-9, 1e-6, 1e-6, 1e-3, 1e-3])
    fd = np.column_stack([(problem.output(theta + h) - problem.output(theta - h)) / (2 * h.max())
                          for h in np.diag(step)])
    np.testing.assert_allclose(problem.jacobian(theta), fd, rtol=1e-4, atol=1e-7 * np.abs(fd).max())


def test_the_inverse_map_is_what_a_controller_applies():
    u, y = _rig_like(9)
    m = hammerstein(u, y, 1, 1, 1, 0.01, integrator=True)
    wanted_v = np.array([-300.0, -40.0, 0.0, 90.0, 220.0])
    np.testing.assert_allclose(m.nonlinearity(m.nonlinearity.inverse(wanted_v)), wanted_v, rtol=1e-12)


def test_bad_input_names_the_argument():
    u, y = _rig_like(10, n_runs=50)
    with pytest.raises(ParameterError, match=r"linear must be one of 'oe', 'arx'; got 'armax'"):
        hammerstein(u, y, 1, 1, 1, 0.01, linear="armax")
    with pytest.raises(ParameterTypeError, match=r"deadband must be 'auto' or a pair"):
        hammerstein(u, y, 1, 1, 1, 0.01, deadband=3.0)
    with pytest.raises(ParameterError, match=r"deadband \(negative\) must be a finite number >= 0; got -1.0"):
        hammerstein(u, y, 1, 1, 1, 0.01, deadband=(0.0, -1.0))
    with pytest.raises(ParameterError, match=r"na must be an integer >= 1 for an ARX block without an integrator"):
        hammerstein(u, y, 0, 1, 1, 0.01, linear="arx")


def test_linear_plant_runs_the_model_as_identified():
    # simulate.LinearPlant drives the model with f(u - u0): the same output as the model's own simulation
    from pneusid.ident import simulate
    from pneusid.simulate import LinearPlant

    u, y = _rig_like(11, n_runs=80)
    m = hammerstein(u, y, 1, 1, 1, 0.01, integrator=True)
    plant = LinearPlant(m.model)
    plant.reset(position_mm=0.0)
    out = np.array([plant.step(c).position_mm for c in u])
    expected = simulate(m.a, m.b, np.r_[m.nonlinearity(u), 0.0])[1:]  # the reading at the end of each sample
    np.testing.assert_allclose(out, expected, atol=1e-9 * np.abs(expected).max())
