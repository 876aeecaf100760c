"""Tests of the runtime controllers in closed loop with the exact model."""

import warnings

import control
import numpy as np
import pytest

from pneusid.controllers import PFCController, PFCOController, PIController, closed_loop_matrices
from pneusid.errors import ParameterError, ParameterTypeError, SensorFaultWarning

EQ1 = control.tf([0, 0.001269, 0.0004517, -0.0003498], [1, -1.932, 1.09, -0.1577], 0.01)


def _closed_loop(controller, design, r_mm, n, *, x0=None, y_of=None):
    """Run `controller` against the exact model (the design's realisation)."""
    A, B, C = design.A, design.B, design.C
    x = np.zeros(3) if x0 is None else np.array(x0, float)
    y_log, u_log = np.empty(n), np.empty(n)
    r = np.broadcast_to(r_mm, (n,))
    for k in range(n):
        y = C @ x
        y_meas = y if y_of is None else y_of(k, y)
        u = controller.step(y_meas, r[k])
        x = A @ x + B * u
        y_log[k], u_log[k] = y, u
    return y_log, u_log


def test_pfc_reaches_setpoint_without_overshoot(design):
    c = PFCController(design)
    y, u = _closed_loop(c, design, 100.0, 500)
    assert np.max(np.abs(u)) == 255.0  # the step saturates at first
    assert np.max(y) <= 100.0 + 1e-9  # no overshoot
    assert y[-1] == pytest.approx(100.0, abs=1e-6)
    assert np.all(np.diff(y) >= -1e-9)  # monotone approach


def test_pfc_matches_linear_closed_loop_when_unsaturated(design):
    # a 1 mm step never saturates: the runtime loop equals eq. (12) closed on the model
    # (in deviation coordinates, which have no stroke)
    c = PFCController(design, stroke_mm=None)
    y, u = _closed_loop(c, design, 1.0, 200)
    assert np.max(np.abs(u)) < 255
    # eq. (12) closed on the model, formed here: x(k+1) = (A - B K) x + B beta r
    A, B, C = design.A, design.B, design.C
    Acl, Bcl = A - np.outer(B, design.K), B * design.beta
    sys = control.ss(Acl, Bcl[:, None], C[None, :], 0, 0.01)
    ref = control.forced_response(sys, np.arange(200) * 0.01, np.ones(200)).outputs
    np.testing.assert_allclose(y, ref, atol=1e-12)
    # and closed_loop_matrices returns the same loop
    got = closed_loop_matrices(design)
    for mine, theirs in zip(got, (Acl, Bcl, C)):
        np.testing.assert_allclose(mine, theirs, rtol=1e-12, atol=1e-15)


def test_pfco_matches_augmented_linear_loop_when_unsaturated(design, observer):
    # plant x and observer x̂ together (eqs. 12-13), formed here; the observer
    # starts wrong so that its error dynamics are exercised
    A, B, C, K, Kob = design.A, design.B, design.C, design.K, observer.Kob
    n = A.shape[0]
    Aaug = np.block([[A, -np.outer(B, K)], [np.outer(Kob, C), A - np.outer(B, K) - np.outer(Kob, C)]])
    Baug = np.concatenate([B, B]) * design.beta
    Caug = np.concatenate([C, np.zeros(n)])
    x0 = np.array([0.2, -0.1, 0.05])
    sys = control.ss(Aaug, Baug[:, None], Caug[None, :], 0, 0.01)
    ref = control.forced_response(sys, np.arange(200) * 0.01, np.ones(200),
                                  X0=np.concatenate([x0, np.zeros(n)])).outputs
    c = PFCOController(design, observer, stroke_mm=None)  # x̂(0) = 0; deviation coordinates
    y, u = _closed_loop(c, design, 1.0, 200, x0=x0)
    assert np.max(np.abs(u)) < 255
    np.testing.assert_allclose(y, ref, atol=1e-12)
    got = closed_loop_matrices(design, observer)
    for mine, theirs in zip(got, (Aaug, Baug, Caug)):
        np.testing.assert_allclose(mine, theirs, rtol=1e-12, atol=1e-15)


def test_pfco_matches_pfc_from_true_state(design, observer):
    x0 = np.array([3.0, -1.0, 0.5])
    pfc = PFCController(design)
    pfc.reset(x0=x0)
    pfco = PFCOController(design, observer)
    pfco.reset(x0=x0)
    r = np.where(np.arange(900) < 450, 100.0, 40.0)
    y1, u1 = _closed_loop(pfc, design, r, 900, x0=x0)
    y2, u2 = _closed_loop(pfco, design, r, 900, x0=x0)
    np.testing.assert_allclose(u2, u1, rtol=0, atol=1e-9)
    np.testing.assert_allclose(y2, y1, rtol=0, atol=1e-9)


def test_pfco_observer_converges_from_a_wrong_start(design, observer):
    x_true = np.array([5.0, 2.0, -1.0])
    c = PFCOController(design, observer)  # estimate starts at 0
    A, B, C = design.A, design.B, design.C
    x = x_true.copy()
    for _ in range(10):
        u = c.step(C @ x, 50.0)
        x = A @ x + B * u
    np.testing.assert_allclose(c.state, x, atol=1e-9)


def test_measured_state_source(design):
    c = PFCController(design, state_source="measured")
    A, B, C = design.A, design.B, design.C
    x = np.zeros(3)
    for _ in range(300):
        u = c.step(C @ x, 80.0, x=x)
        assert u == pytest.approx(np.clip(design.beta * 80.0 - design.K @ x, -255, 255))
        x = A @ x + B * u
    assert C @ x == pytest.approx(80.0, abs=0.5)
    with pytest.raises(ParameterError, match="needs the state x="):
        c.step(0.0, 1.0)
    with pytest.raises(ParameterError, match="takes no x"):
        PFCController(design).step(0.0, 1.0, x=x)


def test_independent_model_removes_offset_under_plant_mismatch(design):
    # plant gain 20 % lower than the model: the correction d = y - C x_m is
    # fed back, so PFC still reaches the setpoint
    c = PFCController(design)
    A, B, C = design.A, design.B, design.C
    x = np.zeros(3)
    for _ in range(3000):
        u = c.step(C @ x, 60.0)
        x = A @ x + 0.8 * B * u
    assert C @ x == pytest.approx(60.0, abs=1e-3)


def test_saturated_value_feeds_the_model(design):
    c = PFCController(design)
    u = c.step(0.0, 1000.0)
    assert u == 255.0
    np.testing.assert_allclose(c.state, design.B * 255.0)


# ------------------------------------------------------------------------ PI


def _run_pi(pi, n, r):
    sys = control.ss(EQ1)
    A, B, C = np.asarray(sys.A), np.asarray(sys.B).ravel(), np.asarray(sys.C).ravel()
    x = np.zeros(3)
    y_log, u_log = np.empty(n), np.empty(n)
    for k in range(n):
        y = C @ x
        u = pi.step(y, r)
        x = A @ x + B * u
        y_log[k], u_log[k] = y, u
    return y_log, u_log


def test_pi_first_samples_by_hand():
    kp, ki, ts = 2.0, 1.0, 0.01
    # deviation coordinates (y = 0, r the error): no stroke
    be = PIController(kp, ki, ts_s=ts, stroke_mm=None)
    fe = PIController(kp, ki, ts_s=ts, discretisation="forward-euler", stroke_mm=None)
    tu = PIController(kp, ki, ts_s=ts, discretisation="tustin", stroke_mm=None)
    e = [10.0, 6.0]
    assert be.step(0, e[0]) == kp * e[0] + ki * ts * e[0]
    assert be.step(0, e[1]) == kp * e[1] + ki * ts * (e[0] + e[1])
    assert fe.step(0, e[0]) == kp * e[0]
    assert fe.step(0, e[1]) == kp * e[1] + ki * ts * e[0]
    assert tu.step(0, e[0]) == pytest.approx(kp * e[0] + ki * ts * e[0] / 2)
    assert tu.step(0, e[1]) == pytest.approx(kp * e[1] + ki * ts * (e[0] / 2 + (e[0] + e[1]) / 2))


def test_pi_anti_windup_limits_overshoot_after_long_saturation():
    # aggressive gains and a large step: the command sits at +255 for a long time
    kp, ki, r = 3.0, 6.0, 150.0
    # the wound-up overshoot goes past the paper's stroke: the linear model has none
    y_free, u_free = _run_pi(PIController(kp, ki, ts_s=0.01, anti_windup="none", stroke_mm=None), 1500, r)
    y_cond, _ = _run_pi(PIController(kp, ki, ts_s=0.01, stroke_mm=None), 1500, r)
    y_back, _ = _run_pi(PIController(kp, ki, ts_s=0.01, anti_windup="back-calculation", stroke_mm=None), 1500, r)
    assert np.sum(u_free == 255.0) > 50  # long saturation
    over_free = np.max(y_free) - r
    assert over_free > 10.0  # wind-up blows the overshoot up
    for y in (y_cond, y_back):
        assert np.max(y) - r < 0.5 * over_free
        assert y[-1] == pytest.approx(r, abs=0.5)


def test_pi_rejects_bad_options():
    # argument checks: pneusid._validate's ParameterError / ParameterTypeError
    # (they were DesignError here, and other classes in other modules)
    with pytest.raises(ParameterError, match="discretisation must be one of 'backward-euler'"):
        PIController(1, 1, ts_s=0.01, discretisation="zoh")
    with pytest.raises(ParameterError, match="anti_windup must be one of"):
        PIController(1, 1, ts_s=0.01, anti_windup="yes")
    with pytest.raises(ParameterError, match="u_limit must be a finite number > 0; got -1.0"):
        PIController(1, 1, ts_s=0.01, u_limit=-1)
    with pytest.raises(ParameterTypeError, match=r"u_limit must be a real number; got 'x' \(str\)"):
        PIController(1, 1, ts_s=0.01, u_limit="x")
    with pytest.raises(TypeError, match="takes 3 positional arguments but 4 were given"):
        PIController(1, 1, 0.01)  # ts_s keyword-only


# -------------------------------------------------------------- sensor faults


@pytest.mark.parametrize("make", ["pi", "pfc", "pfco"])
@pytest.mark.parametrize("bad", [float("nan"), float("inf"), 55.0])
def test_sensor_fault_commands_zero_and_warns(design, observer, make, bad):
    c = {"pi": lambda: PIController(2.0, 1.0, ts_s=0.01),
         "pfc": lambda: PFCController(design),
         "pfco": lambda: PFCOController(design, observer)}[make]()
    c.reset(position_mm=0.0)
    # first sample by hand: PI 2*100 + 1*0.01*100; PFC / PFC-O saturate
    assert c.step(0.0, 100.0) == (201.0 if make == "pi" else 255.0)
    with pytest.warns(SensorFaultWarning, match="sensor fault at sample 1") as rec:
        u = c.step(bad, 100.0)  # 55 mm in one sample: > 10 mm possible
    assert u == 0.0
    assert rec[0].filename == __file__  # stacklevel points at the caller
    assert c.faults[0][0] == 1 and len(c.faults) == 1
    assert ("not finite" in c.faults[0][1]) or ("jumped" in c.faults[0][1])
    # a good sample resumes control
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert c.step(0.5, 100.0) > 0.0


def test_fault_state_advances_with_zero_command(design, observer):
    c = PFCOController(design, observer)
    c.reset(x0=[1.0, 2.0, 3.0])
    with pytest.warns(SensorFaultWarning):
        c.step(float("nan"), 10.0)
    np.testing.assert_allclose(c.state, design.A @ [1.0, 2.0, 3.0])


def test_jump_allowance_grows_with_faulty_samples(design):
    c = PFCController(design, max_speed_mm_s=100.0)  # 1 mm per sample
    c.reset(position_mm=0.0)
    c.step(0.0, 0.0)
    with pytest.warns(SensorFaultWarning, match="jumped"):
        c.step(1.5, 0.0)
    with pytest.warns(SensorFaultWarning, match="not finite"):
        c.step(float("nan"), 0.0)
    # three samples since the last good one: 2.5 mm is possible again
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        c.step(2.5, 0.0)
    assert [k for k, _ in c.faults] == [1, 2]


def test_nonfinite_setpoint_is_safe(design):
    c = PFCController(design)
    with pytest.warns(SensorFaultWarning, match="setpoint"):
        assert c.step(0.0, float("nan")) == 0.0


def test_unknown_keywords_rejected(design, observer):
    with pytest.raises(TypeError, match="unexpected keyword argument 'u_max'"):
        PFCController(design, u_max=100)
    with pytest.raises(TypeError, match="unexpected keyword argument 'state_source'"):
        PFCOController(design, observer, state_source="model")
    with pytest.raises(ParameterError, match="state_source must be one of 'model', 'measured'"):
        PFCController(design, state_source="observer")
    with pytest.raises(ParameterTypeError, match="design must be a pneusid.pfc.PfcDesign"):
        PFCController(object())
    with pytest.raises(ParameterTypeError, match="observer must be a pneusid.observer.ObserverDesign"):
        PFCOController(design, object())


def test_reset_clears_faults(design):
    c = PIController(1.0, 1.0, ts_s=0.01)
    with pytest.warns(SensorFaultWarning):
        c.step(float("nan"), 1.0)
    c.reset()
    assert c.faults == () and c.n_samples == 0 and c.n_faults == 0


# ------------------------------------------------- start-up at the measured position


def test_start_state_is_the_equilibrium_python_control_gives():
    # independent check of pneusid.law.start_gains: on a stable model, a reading y held with
    # the command u = y / G(1) is the equilibrium x = (I - A)^-1 B u (control.dcgain)
    from pneusid import law
    from pneusid.ident.modelfile import PAPER_EQ1
    from pneusid.pfc import design_pfc

    d = design_pfc(PAPER_EQ1, lam=0.95, n1=2)
    sys = control.ss(d.A, d.B.reshape(-1, 1), d.C.reshape(1, -1), 0, d.ts_s)
    y = 100.0
    u = y / float(control.dcgain(sys))
    g_y, g_u = law.start_gains(d.A, d.B, d.C)
    x = np.array(law.start_state(g_y, g_u, y, u))
    np.testing.assert_allclose(x, np.linalg.solve(np.eye(3) - d.A, d.B * u), rtol=1e-9)
    assert float(d.C @ law.start_state(g_y, g_u, y, 7.0)) == pytest.approx(y, rel=1e-12)


def test_reset_at_a_reading_starts_at_rest_there():
    from pneusid.observer import design_observer
    from pneusid.pfc import design_pfc

    d = design_pfc(control.tf([0, 0.5], [1, -1.0], 0.01), lam=0.8, n1=1)  # an integrator
    c = PFCOController(d, design_observer(d.A, d.C, [0.1]))
    c.reset(position_mm=100.0)
    assert [c.step(100.0, 100.0) for _ in range(5)] == pytest.approx([0.0] * 5, abs=1e-12)
    c.reset()  # zeros: the law sees a rod at 0 mm
    assert c.step(100.0, 100.0) > 10.0
    with pytest.raises(ParameterError, match=r"reset\(u_pwm=...\) needs position_mm"):
        c.reset(u_pwm=10.0)
    with pytest.raises(ParameterError, match="reset takes x0 or u_pwm, not both"):
        c.reset(x0=[0.0], position_mm=1.0, u_pwm=1.0)
    with pytest.raises(ParameterError, match="u_pwm"):
        c.reset(position_mm=1.0, u_pwm=300.0)


def test_a_lasting_fault_warns_once_and_records_every_sample(design, observer):
    c = PFCOController(design, observer)
    c.reset(position_mm=0.0)
    c.step(0.0, 10.0)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        for _ in range(50):  # a sensor lost for 50 samples
            assert c.step(float("nan"), 10.0) == 0.0
        c.step(float("inf"), 10.0)  # the same kind of fault: still one warning
        c.step(500.0, 10.0)  # another kind (beyond the stroke): warned
        assert c.step(0.0, 10.0) > 0.0  # a good reading ends the fault: control resumes
        c.step(float("nan"), 10.0)  # a new fault after it: warned
    messages = [str(w.message) for w in rec if issubclass(w.category, SensorFaultWarning)]
    assert [m.split(":")[1].strip() for m in messages] == ["sensor fault at sample 1", "sensor fault at sample 52",
                                                            "sensor fault at sample 54"]
    assert "not warned again" in messages[0]
    assert [k for k, _ in c.faults] == list(range(1, 53)) + [54]
