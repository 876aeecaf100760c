"""The tuning grid's batched gate against the one-design path, on the whole grid.

:func:`pneusid.tuning.tune_grid` gates its 570 designs at once (batched closed-loop
eigenvalues, one frequency sweep of every loop for Ms and the delay margin,
:func:`pneusid.robustness.loop_robustness`). Each of its rows must say what the
one-design gate :func:`pneusid.gate.check_design` and the one-design margins
:func:`pneusid.robustness.margins` say of that design, designed on its own with
:func:`pneusid.pfc.design_pfc`.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from pneusid import law

from pneusid.errors import DesignError
from pneusid.gate import check_design
from pneusid.ident.modelfile import PAPER_EQ1
from pneusid.observer import PAPER_OBSERVER_POLES, design_observer
from pneusid.pfc import design_pfc
from pneusid.robustness import delay_margin, loop_robustness, margins, sensitivity_peak
from pneusid.tuning import tune_grid

# The delay margin of :func:`margins` refines the same crossovers from a grid 32 times
# finer; both converge to ~1e-12 rad by Newton's method, so they agree far inside this
# relative tolerance.
MARGIN_RTOL = 1e-9


@pytest.fixture(scope="module")
def grid():
    return tune_grid(PAPER_EQ1)


@pytest.fixture(scope="module")
def one_by_one(grid):
    out = []
    for lam, n1 in zip(grid["lam"], grid["n1"]):
        try:
            d = design_pfc(PAPER_EQ1, lam=float(lam), n1=int(n1))
        except DesignError:
            out.append(None)
            continue
        obs = design_observer(d.A, d.C, PAPER_OBSERVER_POLES)
        out.append((d, obs, check_design(d, obs)))
    return out


def test_the_grid_has_both_verdicts(grid):
    # a comparison on a grid where every design passes (or fails) would test little
    assert 0 < int(grid["gate_pass"].sum()) < len(grid)


def test_every_verdict_is_the_one_design_gate(grid, one_by_one):
    for i, item in enumerate(one_by_one):
        if item is None:  # no law: no design to gate, and the grid never passes it
            assert not grid["authority"][i] and not grid["gate_pass"][i]
            continue
        assert bool(grid["gate_pass"][i]) == item[2].safe, (grid["lam"][i], grid["n1"][i], item[2].reasons)


def test_every_pole_is_the_one_design_pole_bit_for_bit(grid, one_by_one):
    n = sum(c.startswith("pole_") for c in grid.columns)
    for i, item in enumerate(one_by_one):
        if item is None:
            continue
        ours = np.array([complex(grid[f"pole_{k + 1}"][i]) for k in range(n)])
        theirs = np.array([complex(re, im) for re, im in item[2].checks["closed_loop_poles"]])
        np.testing.assert_array_equal(ours, theirs)
        assert bool(grid["stable"][i]) == item[2].checks["pfc_loop_stable"]
        # |p - λ| of numpy's vectorised abs and of Python's complex abs may differ by one ulp
        np.testing.assert_allclose(grid["dist_to_lam"][i], item[2].checks["dominant_distance_to_lam"],
                                   rtol=1e-14)


def test_every_margin_is_the_one_design_margin(grid, one_by_one):
    for i, item in enumerate(one_by_one):
        if item is None or not grid["stable"][i]:
            assert np.isnan(grid["ms"][i]) and np.isnan(grid["delay_margin_samples"][i])
            continue
        d, obs, verdict = item
        dm = verdict.checks["delay_margin_samples"]
        np.testing.assert_allclose(grid["delay_margin_samples"][i], np.inf if dm is None else dm,
                                   rtol=MARGIN_RTOL)
        m = margins(d, obs)
        np.testing.assert_allclose(grid["ms"][i], m.ms, rtol=MARGIN_RTOL)
        # one definition: the whole-sample cap where |L| >= 1 at the Nyquist frequency too
        np.testing.assert_allclose(grid["delay_margin_samples"][i], m.delay_margin_samples, rtol=MARGIN_RTOL)


def _radius_with_delay(d, obs, samples):
    """Largest closed-loop pole modulus with `samples` of extra input delay, on a loop
    assembled here with python-control from the law's matrices (plant, then compensator)."""
    m = law.matrices(d, obs)
    plant = control.ss(d.A, np.reshape(d.B, (-1, 1)), np.reshape(d.C, (1, -1)), 0.0, d.ts_s)
    comp = control.ss(m.A - np.outer(m.B, m.K) - np.outer(m.Kob, m.C), m.Kob[:, None], m.K[None, :], 0.0, d.ts_s)
    L = control.series(control.ss(control.tf([1], [1] + [0] * samples, d.ts_s)), plant, comp) if samples else \
        control.series(plant, comp)
    return max(abs(np.linalg.eigvals(L.A - L.B @ L.C)))


def test_a_whole_sample_margin_is_the_delay_that_destabilises(grid, one_by_one):
    # where the grid's margin is a whole number of samples (the cap), that delay makes
    # the closed loop unstable and one sample less does not
    whole = [i for i, item in enumerate(one_by_one)
             if item is not None and grid["stable"][i] and float(grid["delay_margin_samples"][i]).is_integer()]
    assert whole  # the grid of the paper's model has such designs
    for i in whole:
        d, obs, _ = one_by_one[i]
        dm = int(grid["delay_margin_samples"][i])
        assert _radius_with_delay(d, obs, dm) >= 1.0 > _radius_with_delay(d, obs, dm - 1), (grid["lam"][i], grid["n1"][i])


def test_one_sweep_gives_the_figures_of_the_two_functions(grid, one_by_one):
    items = [it for it in one_by_one if it is not None]
    d0, obs = items[0][0], items[0][1]
    K = np.array([it[0].K for it in items])
    ms, w, dm = loop_robustness(d0.A, d0.B, d0.C, K, obs.Kob, ts_s=d0.ts_s)
    ms2, w2 = sensitivity_peak(d0.A, d0.B, d0.C, K, obs.Kob, ts_s=d0.ts_s)
    np.testing.assert_array_equal(ms, ms2)
    np.testing.assert_array_equal(w, w2)
    np.testing.assert_array_equal(dm, delay_margin(d0.A, d0.B, d0.C, K, obs.Kob, ts_s=d0.ts_s))


def test_the_sweep_takes_the_closed_loop_poles_the_grid_has(grid, one_by_one):
    from pneusid.errors import ParameterError
    from pneusid.poles import closed_loop_poles

    items = [it for it in one_by_one if it is not None]
    d0, obs = items[0][0], items[0][1]
    K = np.array([it[0].K for it in items])
    own = loop_robustness(d0.A, d0.B, d0.C, K, obs.Kob, ts_s=d0.ts_s)
    given = loop_robustness(d0.A, d0.B, d0.C, K, obs.Kob, ts_s=d0.ts_s,
                            closed_loop_poles=closed_loop_poles(d0.A, d0.B, K))  # sorted, not eig's order
    for a, b in zip(own, given):
        np.testing.assert_allclose(b, a, rtol=MARGIN_RTOL)
    with pytest.raises(ParameterError, match="closed_loop_poles must have the shape of K"):
        loop_robustness(d0.A, d0.B, d0.C, K, obs.Kob, ts_s=d0.ts_s, closed_loop_poles=np.zeros((2, 3)))
