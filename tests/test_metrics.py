"""Tests of pneusid.metrics: exact solutions and python-control's step_info."""

import control
import numpy as np
import pytest

from pneusid.errors import ParameterError, ParameterTypeError, PneusidError
from pneusid.metrics import (
    DEFAULT_METRIC_OPTIONS,
    MetricOptions,
    batch_step_metrics,
    find_steps,
    format_metric,
    multistep_metrics,
    round_metric,
    step_metrics,
)

TS = 0.01
TRAPEZOID = MetricOptions(integration="trapezoid")
INTERPOLATE = MetricOptions(method="interpolate")


def _second_order(zeta, wn, t):
    sys = control.tf([wn**2], [1, 2 * zeta * wn, wn**2])
    return control.forced_response(sys, t, np.ones_like(t)).outputs


def _pfc_response(n_samples=500):
    # PFC (lam = 0.95, n1 = 2) on eq. (1), state feedback, saturated at 255:
    # built here from the formulas, independently of pneusid.pfc.
    a = [1, -1.932, 1.09, -0.1577]
    b = [0, 0.001269, 0.0004517, -0.0003498]
    A = np.array([[-a[1], 1, 0], [-a[2], 0, 1], [-a[3], 0, 0]])
    B = np.array(b[1:])
    C = np.array([1.0, 0, 0])
    lam, n1 = 0.95, 2
    H = C @ B + C @ A @ B
    K = (C @ A @ A - lam**n1 * C) / H
    beta = (1 - lam**n1) / H
    x = np.zeros(3)
    y, u = np.empty(n_samples), np.empty(n_samples)
    for k in range(n_samples):
        y[k] = C @ x
        u[k] = np.clip(-K @ x + beta * 100.0, -255, 255)
        x = A @ x + B * u[k]
    return y, u


RESPONSES = {
    "underdamped": lambda t: 100 * _second_order(0.3, 4.0, t),
    "underdamped-5": lambda t: 5 * _second_order(0.5, 10.0, t),
    "first-order": lambda t: 100 * (1 - np.exp(-t / 0.3)),
    "pfc": lambda t: _pfc_response(t.size)[0],
}


@pytest.mark.parametrize("name", sorted(RESPONSES))
@pytest.mark.parametrize("threshold, limits", [(0.02, (0.1, 0.9)), (0.05, (0.05, 0.95))])
def test_matches_control_step_info(name, threshold, limits):
    t = np.arange(500) * TS
    y = RESPONSES[name](t)
    r_final = 5.0 if name.endswith("-5") else 100.0
    opts = MetricOptions(rise_limits=limits, settling_threshold=threshold)
    ours = step_metrics(t, y, r_final=r_final, options=opts)
    ref = control.step_info(
        y, T=t, yfinal=r_final, SettlingTimeThreshold=threshold, RiseTimeLimits=limits
    )
    assert ours.rise_time_s == pytest.approx(ref["RiseTime"], abs=1e-12)
    assert ours.settling_time_s == pytest.approx(ref["SettlingTime"], abs=1e-12)
    assert ours.overshoot_percent == pytest.approx(ref["Overshoot"], abs=1e-9)
    # interpolated crossings stay within one sample of step_info's
    interp = step_metrics(t, y, r_final=r_final,
                          options=MetricOptions(rise_limits=limits, settling_threshold=threshold,
                                                method="interpolate"))
    assert abs(interp.rise_time_s - ref["RiseTime"]) <= TS
    assert abs(interp.settling_time_s - ref["SettlingTime"]) <= TS


def test_first_order_exact():
    tau, step = 0.25, 100.0
    t = np.arange(0, 5, TS)
    y = step * (1 - np.exp(-t / tau))
    m = step_metrics(t, y, r_final=step, options=TRAPEZOID)
    assert abs(m.rise_time_s - tau * np.log(9)) <= TS
    interp = step_metrics(t, y, r_final=step, options=INTERPOLATE)
    assert interp.rise_time_s == pytest.approx(tau * np.log(9), abs=1e-3)
    # 2 % band: exact entry at tau*ln(50)
    assert abs(m.settling_time_s - tau * np.log(50)) <= TS
    # IAE of a first-order lag from 0: tau * step (tail e^-20 negligible);
    # the trapezoid rule's error on e^(-t/tau) is step * Ts^2 / (12 tau) to leading order
    assert abs(m.iae_mm_s - tau * step) <= 1.01 * step * TS**2 / (12 * tau)
    # ISE: tau * step^2 / 2, error step^2 Ts^2 / (6 tau)
    assert abs(m.ise - tau * step**2 / 2) <= 1.01 * step**2 * TS**2 / (6 * tau)
    # rectangle rule = Ts * geometric sum, exactly
    rect = step_metrics(t, y, r_final=step)  # the default: the rectangle rule
    assert DEFAULT_METRIC_OPTIONS.integration == "rectangle"
    q = np.exp(-TS / tau)
    assert rect.iae_mm_s == pytest.approx(step * TS * (1 - q**t.size) / (1 - q), rel=1e-12)
    assert m.overshoot_percent == 0.0
    assert m.steady_state_error_percent == pytest.approx(
        100 * np.exp(-t[-10:] / tau).mean(), rel=1e-9)


def test_effort_and_peak():
    t = np.arange(5) * TS
    u = np.array([255.0, -100.0, 0.0, 10.0, 10.0])
    m = step_metrics(t, np.linspace(0, 1, 5), r_final=1.0, u=u)
    assert m.peak_abs_u == 255.0
    assert m.control_effort == pytest.approx(np.abs(u).sum() * TS)
    assert np.isnan(step_metrics(t, np.linspace(0, 1, 5), r_final=1.0).control_effort)


def test_negative_step_and_offset():
    t = np.arange(0, 3, TS)
    up = 30 + 50 * (1 - np.exp(-t / 0.2))
    down = 80 - 50 * (1 - np.exp(-t / 0.2))
    mu = step_metrics(t, up, r_final=80.0, y_initial=30.0, options=TRAPEZOID)
    md = step_metrics(t, down, r_final=30.0, y_initial=80.0, options=TRAPEZOID)
    for f in ("rise_time_s", "settling_time_s", "iae_mm_s", "overshoot_percent"):
        assert getattr(mu, f) == pytest.approx(getattr(md, f))
    # and both equal the exact first-order figures of the 50 mm excursion (tau = 0.2 s):
    # rise tau ln 9 and 2 % entry tau ln 50 to a sample, IAE tau * 50 to the
    # trapezoid rule's leading error 50 Ts^2 / (12 tau) (the e^-15 tail is negligible)
    for m in (mu, md):
        assert abs(m.rise_time_s - 0.2 * np.log(9)) <= TS
        assert abs(m.settling_time_s - 0.2 * np.log(50)) <= TS
        assert abs(m.iae_mm_s - 0.2 * 50) <= 1.01 * 50 * TS**2 / (12 * 0.2)
        assert m.overshoot_percent == 0.0


def test_batch_equals_single():
    t = np.arange(500) * TS
    Y = np.vstack([RESPONSES[k](t) for k in ("underdamped", "first-order", "pfc")])
    batch = batch_step_metrics(t, Y, r_final=100.0)
    for i in range(3):
        single = step_metrics(t, Y[i], r_final=100.0)
        for key, val in single.as_dict().items():
            np.testing.assert_equal(getattr(batch, key)[i], val)


def test_not_settled_and_not_risen_are_nan():
    t = np.arange(100) * TS
    m = step_metrics(t, 0.5 * np.ones(100), r_final=1.0)
    assert np.isnan(m.rise_time_s) and np.isnan(m.settling_time_s)


def test_multistep():
    t = np.arange(0, 6, TS)
    r = np.select([t < 2, t < 4], [50.0, 20.0], 70.0)
    y = np.empty_like(t)
    seg = [(0, 0.0, 50.0), (200, 50.0, 20.0), (400, 20.0, 70.0)]
    for i0, y0, rf in seg:
        tt = t[i0:i0 + 200] - t[i0]
        y[i0:i0 + 200] = rf + (y0 - rf) * np.exp(-tt / 0.1)
    df = multistep_metrics(t, y, r, options=TRAPEZOID)
    rect = multistep_metrics(t, y, r)  # the default rectangle rule: Ts times a geometric sum
    q = np.exp(-TS / 0.1)
    for row, (i0, y0, rf) in zip(rect.itertuples(), seg):
        assert row.iae_mm_s == pytest.approx(abs(rf - y0) * TS * (1 - q**200) / (1 - q), rel=1e-9)
    assert df["r_to_mm"].tolist() == [50.0, 20.0, 70.0]
    assert df["start_time_s"].tolist() == pytest.approx([0.0, 2.0, 4.0])
    for row, (i0, y0, rf) in zip(df.itertuples(), seg):
        m = step_metrics(t[i0:i0 + 200], y[i0:i0 + 200], r_final=rf, y_initial=y[i0], options=TRAPEZOID)
        assert row.rise_time_s == pytest.approx(m.rise_time_s)
        assert row.iae_mm_s == pytest.approx(abs(rf - y0) * 0.1, rel=2e-3)
    np.testing.assert_array_equal(find_steps(r), [0, 200, 400])


def test_bad_input():
    t = np.arange(10) * TS
    with pytest.raises(PneusidError, match="step of size 0"):
        step_metrics(t, np.zeros(10), r_final=0.0)
    with pytest.raises(PneusidError, match="matching time_s"):
        step_metrics(t, np.zeros(9), r_final=1.0)
    with pytest.raises(PneusidError, match="strictly increasing"):
        step_metrics(t[::-1], np.zeros(10), r_final=1.0)
    with pytest.raises(ParameterError, match=r"rise_limits must satisfy lo < hi; got \(0\.9, 0\.1\)"):
        MetricOptions(rise_limits=(0.9, 0.1))
    with pytest.raises(ParameterError, match="settling_threshold must be a finite number > 0"):
        MetricOptions(settling_threshold=0)
    with pytest.raises(ParameterError, match="method must be one of 'sample', 'interpolate'; got 'spline'"):
        MetricOptions(method="spline")
    with pytest.raises(ParameterTypeError, match=r"options must be a pneusid.metrics.MetricOptions; got .rectangle. \(str\)"):
        step_metrics(t, np.zeros(10), r_final=1.0, options="rectangle")
    with pytest.raises(ParameterTypeError, match=r"options must be a pneusid.metrics.MetricOptions; got .*\(dict\)"):
        step_metrics(t, np.zeros(10), r_final=1.0, options={"integration": "trapezoid"})
    with pytest.raises(PneusidError, match="NaN"):
        step_metrics(t, np.full(10, np.nan), r_final=1.0)
    with pytest.raises(PneusidError, match="one per response"):
        batch_step_metrics(t, np.zeros((2, 10)), r_final=[1.0, 2.0, 3.0])
    with pytest.raises(TypeError, match="unexpected keyword argument 'bogus'"):
        step_metrics(t, np.zeros(10), r_final=1.0, bogus=1)


def test_rectangle_and_trapezoid_differ_by_the_end_correction():
    # rectangle Ts·Σ_k e_k (last sample held) minus trapezoid = Ts (e_0 - e_{n-1}) / 2 + Ts e_{n-1}
    t = np.arange(300) * TS
    y = 100 * (1 - np.exp(-t / 0.3))
    e = 100 - y
    rect = step_metrics(t, y, r_final=100.0).iae_mm_s
    trap = step_metrics(t, y, r_final=100.0, options=TRAPEZOID).iae_mm_s
    assert rect == pytest.approx(TS * e.sum(), rel=1e-12)
    assert rect - trap == pytest.approx(TS * (e[0] + e[-1]) / 2, rel=1e-9)


def test_short_run_averages_all_its_samples_for_ess():
    t = np.arange(4) * TS
    y = np.array([0.0, 50.0, 90.0, 98.0])
    m = step_metrics(t, y, r_final=100.0)  # ss_window 10 > 4 samples: all four
    assert m.steady_state_error_percent == pytest.approx(100 - y.mean())


@pytest.mark.parametrize(
    "metric, value, text",
    [
        ("overshoot_percent", 5.31e-12, "0.00 % (peak beyond the setpoint, % of the step)"),
        ("overshoot_percent", -1e-15, "0.00 % (peak beyond the setpoint, % of the step)"),  # never "-0.00"
        ("iae_mm_s", 153.96, "154.0 mm·s (Ts·Σ|e|, rectangle rule)"),
        ("rise_time_s", 0.574999, "0.57 s (10-90 % of the step, at samples)"),
        ("settling_time_s", float("nan"), "not settled (±2 % band, at samples)"),
        ("steady_state_error_percent", 0.0123, "0.01 % (mean of the last 10 samples, % of the step)"),
    ],
)
def test_format_metric_rounds_to_what_the_figure_means(metric, value, text):
    assert format_metric(metric, value) == text


def test_format_metric_says_which_rule():
    assert format_metric("iae_mm_s", 38.92, options=TRAPEZOID) == "38.9 mm·s (∫|e|dt, trapezoid rule)"
    assert round_metric("ise", 2174999.6) == 2175000.0
    with pytest.raises(ParameterError, match="metric must be one of overshoot_percent, .*got 'iae'"):
        format_metric("iae", 1.0)


def test_run_step_metrics_needs_a_setpoint():
    from types import SimpleNamespace

    from pneusid.metrics import run_step_metrics

    t = np.arange(200) * TS
    y = 100 * (1 - np.exp(-t / 0.2))
    run = SimpleNamespace(time_s=t, position_mm=y, u_pwm=np.zeros_like(t), setpoint_mm=np.full_like(t, 100.0),
                          path="run.csv")
    expected = step_metrics(t, y, r_final=100.0, y_initial=0.0, u=np.zeros_like(t))
    np.testing.assert_equal(run_step_metrics(run).as_dict(), expected.as_dict())
    with pytest.raises(PneusidError, match=r"run\.csv: no setpoint_mm column; a closed-loop run needs one"):
        run_step_metrics(SimpleNamespace(**{**vars(run), "setpoint_mm": None}))
