"""One validation path: a string where a number belongs raises ParameterTypeError
naming the argument, in every public function of the numeric core.

Each case calls a public function with otherwise good arguments and one
numeric argument replaced by a string; the same defect must raise the same
exception (:class:`pneusid.errors.ParameterTypeError`, a TypeError and a
PneusidError) everywhere, with the argument's name in the message -- issue 8
found four different exceptions for ``na='3'``, ``prbs('3')``,
``n1_max='3'`` and ``u_limit='x'``.
"""

from __future__ import annotations

import numpy as np
import pytest

from pneusid import codegen, controllers, excitation, gains, ident, model, observer, pfc, reproduction, simulate, tuning
from pneusid.errors import ParameterTypeError, PneusidError
from pneusid.ident.modelfile import PAPER_EQ1

EQ1 = PAPER_EQ1
U = np.repeat([255.0, 0.0, -255.0, 0.0] * 10, 15)
Y = ident.simulate(EQ1.a, EQ1.b, U)


@pytest.fixture(scope="module")
def obs(design):
    return observer.design_observer(design.A, design.C, observer.PAPER_OBSERVER_POLES)


def _cases(design, obs, tmp_path):
    A, B, C, K = design.A, design.B, design.C, design.K[None]
    r = np.ones(20)
    g = tmp_path / "g.json"
    return [
        # identify
        ("na", lambda: ident.arx(U, Y, na="3", nb=3, nk=1, ts_s=0.01)),
        ("nb", lambda: ident.arx(U, Y, 3, "3", 1, 0.01)),
        ("ts_s", lambda: ident.arx(U, Y, 3, 3, 1, "0.01")),
        ("prediction_horizon", lambda: ident.arx(U, Y, 3, 3, 1, 0.01, prediction_horizon="2")),
        ("split", lambda: ident.arx(U, Y, 3, 3, 1, 0.01, split="0.5")),
        ("k", lambda: ident.predict(EQ1.a, EQ1.b, U, Y, "2")),
        ("max_lag", lambda: ident.resid(Y, U, max_lag="25")),
        ("confidence", lambda: ident.resid(Y, U, confidence="0.99")),
        ("na", lambda: ident.arxstruc(U, Y, na=["2"], nb=[1], nk=[1])),
        # model
        ("ts_s", lambda: model.PolynomialModel([1, -0.5], [0, 1], "0.01")),
        ("model", lambda: model.as_model("eq1")),
        # assess
        ("max_lag", lambda: ident.assess(EQ1, U, Y, max_lag="x")),
        ("duration_s", lambda: ident.step_velocity(EQ1, duration_s="2")),
        ("u_pwm", lambda: ident.step_velocity(EQ1, u_pwm="255")),
        # excitation
        ("n_samples", lambda: excitation.prbs("3")),
        ("amplitude", lambda: excitation.prbs(100, amplitude="255")),
        ("hold_samples", lambda: excitation.prbs(100, hold_samples="10")),
        ("seed", lambda: excitation.prbs(100, seed="1")),
        ("n_samples", lambda: excitation.continuous_step("600")),
        ("ratio", lambda: excitation.continuous_step(600, ratio="1.2")),
        ("margin_mm", lambda: excitation.continuous_step(600, margin_mm="20")),
        ("start_mm", lambda: excitation.predicted_position([255.0], start_mm="100")),
        ("u_pwm", lambda: excitation.comparator(["255"])),
        ("carrier_hz", lambda: excitation.pwm_states([10], carrier_hz="100")),
        # pfc / observer
        ("lam", lambda: pfc.design_pfc(EQ1, lam="0.9", n1=2)),
        ("n1", lambda: pfc.design_pfc(EQ1, lam=0.9, n1="2")),
        ("n2", lambda: pfc.design_pfc(EQ1, lam=0.9, n1=2, n2="4")),
        ("horizon", lambda: pfc.prediction_matrices(A, B, C, "5")),
        ("lam", lambda: pfc.pfc_gains(A, B, C, "0.9", 1)),
        ("poles", lambda: observer.design_observer(A, C, "0.1 0.2 0.3")),
        # tuning
        ("n1_max", lambda: tuning.tune_grid(EQ1, n1_max="3")),
        ("duration_s", lambda: tuning.tune_grid(EQ1, n1_max=2, duration_s="1")),
        ("u_limit", lambda: tuning.tune_grid(EQ1, n1_max=2, u_limit="255")),
        ("step_mm", lambda: tuning.evaluate(EQ1, [0.9], [2], step_mm="100")),
        ("seed", lambda: tuning.optimise(EQ1, n1_max=2, seed="0")),
        ("maxiter", lambda: tuning.optimise(EQ1, n1_max=2, maxiter="5")),
        # controllers
        ("u_limit", lambda: controllers.PIController(2.0, 1.0, ts_s=0.01, u_limit="x")),
        ("kp", lambda: controllers.PIController("2", 1.0, ts_s=0.01)),
        ("ts_s", lambda: controllers.PIController(2.0, 1.0, ts_s="0.01")),
        ("u_limit", lambda: controllers.PFCController(design, u_limit="x")),
        ("max_speed_mm_s", lambda: controllers.PFCOController(design, obs, max_speed_mm_s="x")),
        ("position_mm", lambda: controllers.PFCOController(design, obs).reset(position_mm="0")),
        # simulate
        ("u_limit", lambda: simulate.pfco_batch(A, B, C, K, [design.beta], obs.Kob, r, u_limit="x")),
        ("ts_s", lambda: simulate.pfco_batch(A, B, C, K, [design.beta], obs.Kob, r, ts_s="0.01")),
        ("setpoint_mm", lambda: simulate.pfco_batch(A, B, C, K, [design.beta], obs.Kob, ["1"] * 3)),
        ("amplitude_mm", lambda: simulate.single_step("100")),
        ("duration_s", lambda: simulate.multi_step(duration_s="18")),
        ("u_limit", lambda: simulate.LinearPlant(EQ1, u_limit="x")),
        ("initial_position_mm", lambda: simulate.closed_loop(
            controllers.PFCOController(design, obs), simulate.LinearPlant(EQ1), r, initial_position_mm="0")),
        # gains / codegen
        ("u_limit", lambda: gains.write_gains(g, gains.build_gains(design, obs, u_limit="x"))),
        ("max_speed_mm_s", lambda: gains.write_gains(g, gains.build_gains(design, obs, max_speed_mm_s="x"))),
        ("prefix", lambda: codegen.c_header(
            gains.read_gains(gains.write_gains(tmp_path / "ok.json", gains.build_gains(design, obs))), prefix=3)),
        # reproduction
        ("step_mm", lambda: reproduction.paper_reproduction(step_mm="100")),
        ("u_limit", lambda: reproduction.paper_reproduction(u_limit="255")),
    ]


def test_a_string_for_a_number_raises_parameter_type_error_naming_the_argument(design, obs, tmp_path):
    cases = _cases(design, obs, tmp_path)
    assert len(cases) >= 50
    for name, call in cases:
        with pytest.raises(ParameterTypeError, match=rf"\b{name}\b") as info:
            call()
        assert isinstance(info.value, TypeError) and isinstance(info.value, PneusidError), name
    assert not (tmp_path / "g.json").exists()  # a refused gains file is never written


def test_the_issue_examples_raise_the_same_class():
    raised = []
    for call in (lambda: ident.arx(U, Y, na="3", nb=3, nk=1, ts_s=0.01),
                 lambda: excitation.prbs("3"),
                 lambda: tuning.tune_grid(EQ1, n1_max="3"),
                 lambda: simulate.pfco_batch([[0.5]], [0.5], [1.0], [[0.6]], [0.4], [0.5], np.ones(3),
                                             u_limit="x"),
                 lambda: controllers.PIController(2.0, 1.0, ts_s=0.01, u_limit="x")):
        with pytest.raises(PneusidError) as info:
            call()
        raised.append(type(info.value))
    assert set(raised) == {ParameterTypeError}
