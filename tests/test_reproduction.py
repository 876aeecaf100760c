"""Tests of pneusid.reproduction: our columns are computed, the paper's are the paper's."""

import numpy as np
import pytest

from pneusid.metrics import step_metrics
from pneusid.reproduction import (
    PAPER_EQ1_CLOSED_LOOP_POLES,
    PAPER_TABLE1,
    TABLE1_TOLERANCES,
    paper_reproduction,
)

A_EQ1 = [1, -1.932, 1.09, -0.1577]
B_EQ1 = [0.001269, 0.0004517, -0.0003498]


@pytest.fixture(scope="module")
def rep():
    return paper_reproduction(duration_s=6.0)


def test_model_poles_are_computed(rep):
    poles = rep.model_poles[rep.model_poles["kind"] == "pole"]["ours"].to_numpy(float)
    np.testing.assert_allclose(np.sort(poles), np.sort(np.roots(A_EQ1).real), atol=1e-12)
    zeros = rep.model_poles[rep.model_poles["kind"] == "zero"]["ours"].to_numpy(float)
    np.testing.assert_allclose(np.sort(zeros), np.sort(np.roots(B_EQ1).real), atol=1e-9)
    assert rep.conditions["model_stable"]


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
    assert (rep.closed_loop_poles["status"] == "differs").all()


def test_table1_ours_is_the_metric_of_the_run(rep):
    t1 = rep.table1.set_index(["controller", "metric"])
    for name, log in rep.runs.items():
        m = step_metrics(log.time_s, log.position_mm, r_final=100.0, integration="rectangle")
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
            assert row.status == ("reproduced" if within else "differs")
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
