"""Tests of pneusid.reproduction: our columns are computed, the paper's are the paper's."""

import control
import numpy as np
import pytest

from pneusid.metrics import DEFAULT_METRIC_OPTIONS, MetricOptions, step_metrics
from pneusid.reproduction import (
    DERIVED,
    PAPER_EQ1_CLOSED_LOOP_POLES,
    POLE_TOLERANCE,
    PAPER_TABLE1,
    TABLE1_TOLERANCES,
    paper_reproduction,
)

A_EQ1 = [1, -1.932, 1.09, -0.1577]
B_EQ1 = [0.001269, 0.0004517, -0.0003498]
TS_S = 0.01


def _independent_table1_runs(n):
    """PI and PFC on eq. (1), from the difference equation, without pneusid.

    Plant: y(k) = -a1 y(k-1) - a2 y(k-2) - a3 y(k-3) + b1 u(k-1) + b2 u(k-2) + b3 u(k-3),
    at rest at 0, command saturated at ±255, setpoint 100 mm from k = 0.
    PI: parallel form, backward-Euler integral I(k) = I(k-1) + Ki Ts e(k), Kp = 2, Ki = 1.
    PFC: λ = 0.95, n1 = 2, u = sat(-K x_m + β (r - d)) with K, β from SPEC §3 on the
    observer canonical form, the state from an internal model fed the saturated u,
    d = y - C x_m its mismatch (0 on the exact model).
    """
    a, b = np.array(A_EQ1), np.array(B_EQ1)
    A = np.array([[-a[1], 1, 0], [-a[2], 0, 1], [-a[3], 0, 0]])
    C = np.array([1.0, 0, 0])
    H = C @ b + C @ A @ b
    K = (C @ A @ A - 0.95**2 * C) / H
    beta = (1 - 0.95**2) / H

    def plant_output(y, u, k):
        return (-sum(a[i] * y[k - i] for i in (1, 2, 3) if k - i >= 0)
                + sum(b[i - 1] * u[k - i] for i in (1, 2, 3) if k - i >= 0))

    runs = {}
    for name in ("PI", "PFC"):
        y, u = np.zeros(n), np.zeros(n)
        integral, x_m = 0.0, np.zeros(3)
        for k in range(n):
            y[k] = plant_output(y, u, k)
            e = 100.0 - y[k]
            if name == "PI":
                integral += 1.0 * TS_S * e
                v = 2.0 * e + integral
                assert abs(v) < 255.0  # never saturates: anti-windup plays no part
            else:
                v = beta * (100.0 - (y[k] - C @ x_m)) - K @ x_m
            u[k] = np.clip(v, -255.0, 255.0)
            x_m = A @ x_m + b * u[k]
        runs[name] = (y, u)
    return runs


def _independent_metrics(y):
    """Table 1's indices of a 100 mm step response by their definitions: rise
    10-90 % and 2 % settling as control.step_info gives them (NaN if the response
    does not get there), ess over the final 10 samples, IAE = Ts Σ|r - y|."""
    t = np.arange(y.size) * TS_S
    info = control.step_info(y, T=t, yfinal=100.0, SettlingTimeThreshold=0.02,
                             RiseTimeLimits=(0.1, 0.9))
    settled = abs(y[-1] - 100.0) <= 2.0
    return {
        "overshoot_percent": info["Overshoot"],
        "rise_time_s": info["RiseTime"] if np.max(y) >= 90.0 else np.nan,
        "settling_time_s": info["SettlingTime"] if settled else np.nan,
        "steady_state_error_percent": abs(100.0 - np.mean(y[-10:])),
        "iae_mm_s": TS_S * np.sum(np.abs(100.0 - y)),
    }


@pytest.fixture(scope="module")
def rep():
    return paper_reproduction(duration_s=6.0)


def test_model_poles_are_computed(rep):
    poles = rep.model_poles[rep.model_poles["kind"] == "pole"]["ours"].to_numpy(float)
    np.testing.assert_allclose(np.sort(poles), np.sort(np.roots(A_EQ1).real), atol=1e-12)
    zeros = rep.model_poles[rep.model_poles["kind"] == "zero"]["ours"].to_numpy(float)
    np.testing.assert_allclose(np.sort(zeros), np.sort(np.roots(B_EQ1).real), atol=1e-9)
    assert rep.conditions["model_stable"]
    # The paper does not print eq. (1)'s poles and zeros (fig. 4a only plots
    # them): the rows are derived from eq. (1), labelled so, and compared with
    # nothing -- no paper value, no difference, no "reproduced".
    mp = rep.model_poles
    assert (mp["status"] == DERIVED).all() and DERIVED == "derived from eq. (1)"
    assert mp["paper"].isna().all() and mp["abs_difference"].isna().all()
    assert sorted(mp["kind"]) == ["pole"] * 3 + ["zero"] * 2


def test_closed_loop_poles_are_compared_with_the_printed_values(rep):
    # section 4.2 prints these: they stay compared, each against its tolerance
    cl = rep.closed_loop_poles
    for row in cl.itertuples():
        # no reading of the paper gives its poles: outside the tolerance is "unexplained"
        assert row.status == ("reproduced" if abs(row.ours - row.paper) <= POLE_TOLERANCE else "unexplained")


def test_metric_definitions_are_the_options_used(rep):
    assert rep.conditions["metrics"] == DEFAULT_METRIC_OPTIONS.describe()
    assert rep.conditions["metric_options"] == DEFAULT_METRIC_OPTIONS.as_dict()
    trap = paper_reproduction(duration_s=6.0, options=MetricOptions(integration="trapezoid"))
    t_rect = rep.table1.set_index(["controller", "metric"])["ours"]
    t_trap = trap.table1.set_index(["controller", "metric"])["ours"]
    # the same runs, the other quadrature: IAE differs by Ts (|e_0| - |e_N|) / 2
    assert t_rect[("PFC-O", "iae_mm_s")] - t_trap[("PFC-O", "iae_mm_s")] == pytest.approx(0.5, rel=1e-3)
    assert t_rect[("PFC-O", "rise_time_s")] == t_trap[("PFC-O", "rise_time_s")]


def test_closed_loop_poles_independent_eig(rep):
    # our own realisation (observer canonical form) and PFC law, then eig
    a = np.array(A_EQ1)
    A = np.array([[-a[1], 1, 0], [-a[2], 0, 1], [-a[3], 0, 0]])
    B = np.array(B_EQ1)
    C = np.array([1.0, 0, 0])
    lam, n1 = 0.95, 2
    H = C @ B + C @ A @ B
    K = (C @ A @ A - lam**n1 * C) / H
    expected = np.sort(np.linalg.eigvals(A - np.outer(B, K)).real)
    ours = np.sort(rep.closed_loop_poles["ours"].to_numpy(float))
    np.testing.assert_allclose(ours, expected, atol=1e-9)
    np.testing.assert_allclose(np.sort(rep.closed_loop_poles["paper"]),
                               np.sort(PAPER_EQ1_CLOSED_LOOP_POLES))
    assert (rep.closed_loop_poles["status"] == "unexplained").all()


def test_table1_ours_is_the_metric_of_the_run(rep):
    t1 = rep.table1.set_index(["controller", "metric"])
    for name, log in rep.runs.items():
        m = step_metrics(log.time_s, log.position_mm, r_final=100.0, options=DEFAULT_METRIC_OPTIONS)
        for metric in PAPER_TABLE1[name]:
            np.testing.assert_equal(t1.loc[(name, metric), "ours"], getattr(m, metric))


def test_table1_status_follows_tolerance(rep):
    for row in rep.table1.itertuples():
        paper = PAPER_TABLE1[row.controller][row.metric]
        ref = 0.0 if paper is None else paper
        atol, rtol = TABLE1_TOLERANCES[row.metric]
        within = abs(row.ours - ref) <= max(atol, rtol * abs(ref))
        if np.isnan(row.ours):  # e.g. PI not settled within 6 s
            assert row.status == "not reproducible"
        else:
            # outside the tolerance: "differs" when the reason names the definition that gives
            # the paper's value, "unexplained" when none does
            explained = "the paper's value matches:" in row.reason
            assert row.status == ("reproduced" if within else "differs" if explained else "unexplained")
            if row.status == "unexplained":
                assert row.reason.endswith("unexplained")
        if paper is None:
            assert np.isnan(row.paper)
        else:
            assert row.paper == paper
        assert row.reason


def test_pfc_and_pfco_agree_and_pi_overshoots(rep):
    t1 = rep.table1.set_index(["controller", "metric"])["ours"]
    # PFC from its internal model and PFC-O from the observer start at the true state
    for metric in PAPER_TABLE1["PFC"]:
        assert t1[("PFC", metric)] == pytest.approx(t1[("PFC-O", metric)], abs=1e-9)
    assert t1[("PI", "overshoot_percent")] > 1.0
    assert rep.table1.set_index(["controller", "metric"]).loc[
        ("PI", "settling_time_s"), "status"] == "not reproducible"  # 6 s is too short for PI
    np.testing.assert_allclose(rep.runs["PFC"].position_mm, rep.runs["PFC-O"].position_mm,
                               atol=1e-9)


def test_table1_ours_equals_an_independent_simulation(rep):
    """Our column is what eq. (1) gives under each controller, recomputed here from
    the difference equation and the metric definitions: a copied-in paper value
    (or a run that is not the paper's conditions) fails."""
    n = rep.runs["PFC"].time_s.size
    np.testing.assert_allclose(rep.runs["PFC"].time_s, np.arange(n) * TS_S, rtol=0, atol=1e-12)
    independent = _independent_table1_runs(n)
    t1 = rep.table1.set_index(["controller", "metric"])["ours"]
    for name, ref in (("PI", "PI"), ("PFC", "PFC"), ("PFC-O", "PFC")):
        y, u = independent[ref]
        # the response itself, to round-off of a ~1e2 mm signal
        np.testing.assert_allclose(rep.runs[name].position_mm, y, rtol=0, atol=1e-8, err_msg=name)
        np.testing.assert_allclose(rep.runs[name].u_pwm, u, rtol=0, atol=1e-6, err_msg=name)
        expected = _independent_metrics(y)
        for metric in PAPER_TABLE1[name]:
            ours = t1[(name, metric)]
            if np.isnan(expected[metric]):
                assert np.isnan(ours), (name, metric, ours)
            else:
                # the same samples: times agree exactly, sums to round-off
                assert ours == pytest.approx(expected[metric], rel=1e-9, abs=1e-9), (name, metric)
