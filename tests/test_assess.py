"""assess: figures of a fixed model equal arx's own; eq. (1) on its own data; bad input."""

import numpy as np
import pytest

from pneusid.ident.assessment import assess, step_velocity
from pneusid.errors import ParameterError, ParameterTypeError
from pneusid.model import PolynomialModel
from pneusid.ident import arx, simulate
from pneusid.ident.modelfile import PAPER_EQ1


def _data(seed):
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.choice([-255.0, 0.0, 255.0], 60), 25)
    y = simulate(PAPER_EQ1.a, PAPER_EQ1.b, u) + 0.05 * rng.standard_normal(u.size)
    return u, y


@pytest.mark.parametrize("detrend", [None, "mean", "linear"])
def test_assess_reproduces_arx_validation_figures(detrend):
    # An ArxResult brings the validation data to its deviations with its own
    # (estimation) trend, as arx does to its validation data (MATLAB getTrend).
    (u, y), (uv, yv) = _data(0), _data(1)
    m = arx(u, y, 3, 3, 1, 0.01, detrend=detrend, validation=(uv, yv))
    mine, theirs = assess(m, uv, yv), m.validation
    assert mine.fit_percent == pytest.approx(theirs.fit_percent, rel=1e-9)
    assert mine.prediction_fit_percent == pytest.approx(theirs.prediction_fit_percent, rel=1e-9)
    for name in ("loss", "fpe", "aic", "bic"):
        assert getattr(mine.criteria, name) == pytest.approx(getattr(theirs.criteria, name), rel=1e-9)
    assert mine.criteria.n_samples == theirs.criteria.n_samples
    np.testing.assert_allclose(mine.residual_test.auto, theirs.residual_test.auto, atol=1e-12)
    np.testing.assert_allclose(mine.residual_test.cross, theirs.residual_test.cross, atol=1e-12)
    assert (mine.residual_test.auto_pass, mine.residual_test.cross_pass) == (
        theirs.residual_test.auto_pass, theirs.residual_test.cross_pass)


def test_eq1_on_its_own_noise_free_data_is_perfect():
    u = np.repeat([255.0, 0.0, -255.0, 0.0] * 10, 15)
    y = simulate(PAPER_EQ1.a, PAPER_EQ1.b, u)
    f = assess(PAPER_EQ1, u, y)
    assert f.fit_percent == pytest.approx(100.0)
    assert f.criteria.loss < 1e-20
    # the bare PolynomialModel and its transfer function give the same
    assert assess(PAPER_EQ1.model, u, y).fit_percent == pytest.approx(100.0)
    assert assess(PAPER_EQ1.transfer_function(), u, y).fit_percent == pytest.approx(100.0)


def test_step_velocity_is_the_integrated_speed():
    r = step_velocity(PAPER_EQ1, ts_s=0.01, u_pwm=255.0, duration_s=3.0)
    assert r.position_mm.shape == r.velocity_mm_s.shape == (300,)
    np.testing.assert_allclose(np.cumsum(r.velocity_mm_s) * 0.01, r.position_mm, atol=1e-9)
    # linear in the command
    half = step_velocity(PAPER_EQ1, ts_s=0.01, u_pwm=127.5, duration_s=3.0)
    assert half.final_velocity_mm_s == pytest.approx(r.final_velocity_mm_s / 2)


def test_bad_input():
    u, y = _data(0)
    with pytest.raises(ParameterError, match="same length"):
        assess(PAPER_EQ1, u, y[:-1])
    with pytest.raises(ParameterError, match="monic"):
        assess(PolynomialModel([2.0, 1.0], [0.0, 1.0], 0.01), u, y)
    with pytest.raises(ParameterError, match="detrend must be one of"):
        assess(PAPER_EQ1, u, y, detrend="quadratic")
    with pytest.raises(ParameterTypeError, match=r"model must be a pneusid PolynomialModel.*'eq1' \(str\)"):
        assess("eq1", u, y)
    with pytest.raises(ParameterTypeError, match="model must be a pneusid PolynomialModel.*tuple"):
        assess((PAPER_EQ1.a, PAPER_EQ1.b), u, y)  # bare polynomials: no sample time, no units
    with pytest.raises(ParameterError, match="ts_s must be a finite number > 0"):
        step_velocity(PAPER_EQ1, ts_s=0.0)
    with pytest.raises(ParameterError, match="differs from the model's sample time 0.01 s"):
        step_velocity(PAPER_EQ1, ts_s=0.02)
