"""Tests of pneusid.ident.verdict: each check fails when it should, with its numbers, and
only then; the status follows the stated rule; the verdict survives JSON."""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.signal

from pneusid.errors import ParameterError
from pneusid.ident import arx
from pneusid.ident.output_error import oe
from pneusid.ident.verdict import (
    CONDITION_LIMIT,
    FIT_ACCEPT_PERCENT,
    FIT_REJECT_PERCENT,
    RESIDUAL_EFFECT_PERCENT,
    Verdict,
    judge,
)

A, B = np.array([1.0, -1.5, 0.7, -0.1]), np.array([0.0, 1.0, 0.5, -0.3])


def _arx_record(seed, n=3000, noise=0.1, a=A, b=B):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    return u, scipy.signal.lfilter(b, a, u) + scipy.signal.lfilter([1.0], a, noise * rng.standard_normal(n))


def test_the_true_structure_is_accepted_with_every_check_passing():
    m = arx(*_arx_record(0), 3, 3, 1, 0.01, validation=_arx_record(1))
    v = m.verdict
    assert v.status == "accept", v.reasons
    assert [c.passed for c in v.checks.values()] == [True] * 5
    assert v.reasons[0].startswith("every check passes")
    assert v.checks["fit"].value == pytest.approx(m.validation.fit_percent)
    assert v.checks["fit"].threshold == FIT_ACCEPT_PERCENT


def test_an_unstable_estimate_is_rejected_and_the_pole_named():
    # a random walk with drift identified by plain ARX(1,1,1): its pole lands on or beyond 1
    rng = np.random.default_rng(2)
    u = np.repeat(rng.choice([-1.0, 0.0, 1.0], 300), 10)
    y = np.cumsum(0.2 * u + 0.05 + 0.01 * rng.standard_normal(u.size))
    m = arx(u, y, 1, 1, 1, 0.01, split=0.7)
    pole = float(np.max(np.abs(m.poles)))
    assert pole >= 1.0
    v = m.verdict
    assert v.status == "reject" and not v.checks["stability"].passed
    assert v.reasons[0].startswith("unstable: the estimated pole") and f"{pole:.6g}" in v.reasons[0]
    assert "structure arx-integrator" in v.reasons[0]
    # the same data with the pole at z = 1 imposed: not unstable, and said so
    vi = arx(u, y, 0, 1, 1, 0.01, integrator=True, intercept=True, split=0.7).verdict
    assert vi.checks["stability"].passed and vi.checks["stability"].details["integrator_imposed"]
    assert any("a pole at z = 1 is imposed" in r for r in vi.reasons)


def test_fit_thresholds_give_caution_then_reject():
    # more noise, lower validation fit: above 80 accept, 50..80 caution, below 50 reject
    statuses = {}
    for noise in (0.1, 0.5, 1.5):
        m = arx(*_arx_record(3, noise=noise), 3, 3, 1, 0.01, validation=_arx_record(4, noise=noise))
        fit = m.validation.fit_percent
        c = m.verdict.checks["fit"]
        assert c.value == pytest.approx(fit)
        expected = True if fit >= FIT_ACCEPT_PERCENT else False
        assert c.passed is expected
        assert c.severity == ("reject" if fit < FIT_REJECT_PERCENT else "caution")
        statuses[noise] = (round(fit), m.verdict.status)
    assert [s for _, s in statuses.values()] == ["accept", "caution", "reject"], statuses


def test_figures_on_estimation_data_only_are_never_accepted():
    m = arx(*_arx_record(5), 3, 3, 1, 0.01)
    c = m.verdict.checks["fit"]
    assert m.verdict.status == "caution" and c.passed is False and c.details["data"] == "estimation"


def test_an_underfit_model_leaves_input_dynamics_in_its_residuals():
    m = arx(*_arx_record(6), 1, 1, 1, 0.01, validation=_arx_record(7))
    c = m.verdict.checks["independence"]
    assert c.passed is False and c.details["effect_percent"] >= RESIDUAL_EFFECT_PERCENT
    assert c.value > c.threshold  # the chi-square statistic beyond its 99 % quantile
    assert "input-driven dynamics the model does not describe" in c.message


def test_a_significant_but_tiny_correlation_passes_and_says_both():
    # nearly noise-free data of a slightly nonlinear plant: the tests reject, the size is negligible
    rng = np.random.default_rng(8)
    u = rng.standard_normal(20000)
    y = scipy.signal.lfilter(B, A, u + 0.01 * u**2) + scipy.signal.lfilter([1.0], A, 1e-3 * rng.standard_normal(u.size))
    m = arx(u[:10000], y[:10000], 3, 3, 1, 0.01, validation=(u[10000:], y[10000:]))
    c = m.verdict.checks["independence"]
    r = m.validation.residual_test
    assert not r.independence_pass  # the joint test rejects ...
    assert c.passed and "but the correlation is small" in c.message  # ... and the size does not count
    assert c.details["effect_percent"] < RESIDUAL_EFFECT_PERCENT


def test_overparametrisation_is_ill_conditioned():
    # a first-order system fitted with 6 + 6 parameters: some are not determined by the data
    u, y = _arx_record(9, a=np.array([1.0, -0.5]), b=np.array([0.0, 1.0]), noise=0.3)
    m = arx(u, y, 6, 6, 1, 0.01, validation=_arx_record(10, a=np.array([1.0, -0.5]), b=np.array([0.0, 1.0]),
                                                       noise=0.3))
    c = m.verdict.checks["conditioning"]
    worst = int(np.argmax(m.std_errors / np.abs(m.parameters)))
    assert c.passed is False and c.details["parameter"] == m.parameter_names[worst]
    assert c.value == pytest.approx(m.std_errors[worst] / abs(m.parameters[worst]))
    assert "its standard deviation exceeds its magnitude" in c.message
    assert m.verdict.status == "caution"
    assert CONDITION_LIMIT == pytest.approx(1 / np.sqrt(np.finfo(float).eps))


def test_output_error_is_not_judged_on_whiteness():
    rng = np.random.default_rng(11)
    u = rng.standard_normal(2000)
    y = scipy.signal.lfilter([0, 1.0], [1, -0.8], u) + 0.3 * rng.standard_normal(2000)
    m = oe(u[:1000], y[:1000], 1, 1, 1, 0.01, validation=(u[1000:], y[1000:]))
    c = m.verdict.checks["whiteness"]
    assert c.passed is None and "has no noise model" in c.message
    assert any(r == c.message for r in m.verdict.reasons)


def test_verdict_round_trips_through_json():
    v = arx(*_arx_record(12), 2, 2, 1, 0.01, validation=_arx_record(13)).verdict
    text = json.dumps(v.to_dict(), allow_nan=False)
    back = Verdict.from_dict(json.loads(text))
    assert back.status == v.status and back.reasons == v.reasons
    assert {k: c.passed for k, c in back.checks.items()} == {k: c.passed for k, c in v.checks.items()}
    assert back.checks["fit"].value == pytest.approx(v.checks["fit"].value)
    assert Verdict.unknown().status == "unknown" and Verdict.unknown().checks == {}


def test_thresholds_are_checked():
    m = arx(*_arx_record(14), 2, 2, 1, 0.01)
    with pytest.raises(ParameterError, match=r"fit_reject_percent must be a finite number <= 60; got 70.0"):
        judge(m, fit_accept_percent=60.0, fit_reject_percent=70.0)
    assert judge(m, fit_accept_percent=99.99, fit_reject_percent=0.0).checks["fit"].passed is False
