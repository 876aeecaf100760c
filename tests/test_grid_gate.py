"""The tuning grid's batched gate against the one-design path, on the whole grid.

:func:`pneusid.tuning.tune_grid` gates its 570 designs at once (batched closed-loop
eigenvalues, one frequency sweep of every loop for Ms and the delay margin,
:func:`pneusid.robustness.loop_robustness`). Each of its rows must say what the
one-design gate :func:`pneusid.gate.check_design` and the one-design margins
:func:`pneusid.robustness.margins` say of that design, designed on its own with
:func:`pneusid.pfc.design_pfc`.
"""

from __future__ import annotations

import numpy as np
import pytest

from pneusid.errors import DesignError
from pneusid.gate import check_design
from pneusid.ident.modelfile import PAPER_EQ1
from pneusid.observer import PAPER_OBSERVER_POLES, design_observer
from pneusid.pfc import design_pfc
from pneusid.robustness import delay_margin, loop_robustness, margins, sensitivity_peak
from pneusid.tuning import tune_grid

# The delay margin of :func:`margins` refines the same crossovers from a grid 8 times
# finer; both bisect to ~1e-15 rad, so they agree far inside this relative tolerance.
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
        ours, full = float(grid["delay_margin_samples"][i]), m.delay_margin_samples
        # margins() caps the crossover figure by the first whole number of samples that
        # destabilises the loop (where |L| >= 1 at the Nyquist frequency); the gate's
        # delay_margin does not: the two agree, or the full one is that whole number, below
        if not np.isclose(ours, full, rtol=MARGIN_RTOL):
            assert float(full).is_integer() and full < ours, (grid["lam"][i], grid["n1"][i], ours, full)


def test_one_sweep_gives_the_figures_of_the_two_functions(grid, one_by_one):
    items = [it for it in one_by_one if it is not None]
    d0, obs = items[0][0], items[0][1]
    K = np.array([it[0].K for it in items])
    ms, w, dm = loop_robustness(d0.A, d0.B, d0.C, K, obs.Kob, ts_s=d0.ts_s)
    ms2, w2 = sensitivity_peak(d0.A, d0.B, d0.C, K, obs.Kob, ts_s=d0.ts_s)
    np.testing.assert_array_equal(ms, ms2)
    np.testing.assert_array_equal(w, w2)
    np.testing.assert_array_equal(dm, delay_margin(d0.A, d0.B, d0.C, K, obs.Kob, ts_s=d0.ts_s))
