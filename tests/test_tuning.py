"""Tests of pneusid.tuning: the batched grid against single designs, rules, optimiser."""

import control
import numpy as np
import pytest

from pneusid.controllers import PFCOController
from pneusid.errors import DesignError, ParameterError, ParameterTypeError
from pneusid.metrics import DEFAULT_METRIC_OPTIONS, MetricOptions, step_metrics
from pneusid.observer import design_observer
from pneusid.pfc import design_pfc
from pneusid.simulate import LinearPlant, closed_loop
from pneusid.tuning import DEFAULT_LAM_VALUES, evaluate, objective_values, optimise, select, tune_grid

EQ1 = control.tf([0, 0.001269, 0.0004517, -0.0003498], [1, -1.932, 1.09, -0.1577], 0.01)
OBS = (0.05, 0.04, 0.001)


@pytest.fixture(scope="module")
def grid():
    return tune_grid(EQ1)


def test_grid_shape_and_order(grid):
    assert len(grid) == 19 * 30
    np.testing.assert_allclose(DEFAULT_LAM_VALUES, np.arange(1, 20) * 0.05)
    assert grid["lam"].iloc[0] == 0.05 and grid["n1"].iloc[:3].tolist() == [1, 2, 3]
    assert grid["lam"].iloc[30] == 0.10


@pytest.mark.parametrize("lam, n1", [(0.95, 2), (0.5, 7), (0.05, 1), (0.8, 30)])
def test_grid_row_equals_single_design_object_loop(grid, lam, n1):
    row = grid[np.isclose(grid["lam"], lam) & (grid["n1"] == n1)].iloc[0]
    d = design_pfc(EQ1, lam=lam, n1=n1)
    obs = design_observer(d.A, d.C, OBS)
    r = np.full(1800, 100.0)
    log = closed_loop(PFCOController(d, obs), LinearPlant(EQ1), r)
    m = step_metrics(log.time_s, log.position_mm, r_final=100.0, u=log.u_pwm,
                     options=DEFAULT_METRIC_OPTIONS)
    for key, val in m.as_dict().items():
        if np.isnan(val):
            assert np.isnan(row[key])
        else:
            assert row[key] == pytest.approx(val, abs=1e-9), key
    np.testing.assert_allclose(row[["K_1", "K_2", "K_3"]].to_numpy(float), d.K, rtol=1e-9)
    assert row["beta"] == pytest.approx(d.beta, rel=1e-9)
    ours = np.sort_complex(row[["pole_1", "pole_2", "pole_3"]].to_numpy(complex))
    np.testing.assert_allclose(ours, np.sort_complex(np.asarray(d.closed_loop_poles, complex)),
                               atol=1e-9)


def test_stability_flags_agree_with_pole_moduli(grid):
    for _, row in grid.iterrows():
        K = row[["K_1", "K_2", "K_3"]].to_numpy(float)
        d = design_pfc(EQ1, lam=row["lam"], n1=int(row["n1"]))
        np.testing.assert_allclose(K, d.K, rtol=1e-9, atol=1e-12)
        poles = np.linalg.eigvals(d.A - np.outer(d.B, K))
        assert bool(row["stable"]) == bool(np.max(np.abs(poles)) < 1)
        assert row["dominant_abs"] == pytest.approx(np.max(np.abs(poles)), rel=1e-9)


def test_unstable_designs_are_flagged():
    # a plant with a zero outside the unit circle: low n1 inverts it
    G = control.tf([0, 1.0, -1.5], [1, -0.5, 0.06], 0.01)
    df = tune_grid(G, lam_values=[0.5, 0.9], n1_max=6, observer_poles=[0.1, 0.05],
                   step_mm=1.0, duration_s=2.0)
    assert not df["stable"].all() and df["stable"].any()
    assert np.all(df["stable"] == (df[["pole_1", "pole_2"]].abs().max(axis=1) < 1))
    row = select(df, "min_iae_no_overshoot", max_overshoot_percent=1e9)
    assert bool(row["stable"])


def test_select_paper_rule(grid):
    row = select(grid, "paper", max_ringing_modulus=None)
    cand = grid[np.isclose(grid["lam"], 0.95) & grid["stable"]]
    assert row["lam"] == 0.95
    assert row["dist_to_lam"] == cand["dist_to_lam"].min()
    # the distance is |p_dom - λ| of the row's design, its poles computed here
    d = design_pfc(EQ1, lam=0.95, n1=int(row["n1"]))
    poles = np.linalg.eigvals(d.A - np.outer(d.B, d.K))
    dominant = poles[np.argmax(np.abs(poles))]
    assert row["dist_to_lam"] == pytest.approx(abs(dominant - 0.95), rel=1e-9, abs=1e-12)
    with pytest.raises(DesignError, match="no stable design with lam"):
        select(grid, "paper", chosen_lam=0.97)


def _passes_gate_by_hand(row) -> bool:
    """The design gate recomputed from the row's K on eq. (1) (not from the grid's columns)."""
    d = design_pfc(EQ1, lam=float(row["lam"]), n1=int(row["n1"]))
    poles = np.linalg.eigvals(d.A - np.outer(d.B, d.K))
    dominant = poles[np.argmax(np.abs(poles))]
    rings = any((p.real < 0 or abs(p.imag) > 1e-9) and abs(p) > 0.5 for p in poles)
    # delay margin from python-control's own crossings (not pneusid.robustness)
    from pneusid.robustness import loop_transfer

    o = design_observer(d.A, d.C, (0.05, 0.04, 0.001))
    _, pm, _, _, wc, _ = control.stability_margins(loop_transfer(d, o), returnall=True)
    dm = min(np.deg2rad(np.mod(pm, 360)) / (wc * d.ts_s)) if len(pm) else np.inf
    return bool(np.all(np.abs(poles) < 1) and not rings and abs(dominant - row["lam"]) <= 0.05 and dm >= 0.5)


def test_select_min_iae_no_overshoot(grid):
    row = select(grid, "min_iae_no_overshoot")
    ok = grid[grid["stable"] & (grid["overshoot_percent"] <= 1e-6)]
    # only designs the gate lets through are candidates: the best of those, judged by hand
    best_first = ok.sort_values(["iae_mm_s", "n1"])
    expected = next(r for _, r in best_first.iterrows() if _passes_gate_by_hand(r))
    assert row["iae_mm_s"] == expected["iae_mm_s"] and row["lam"] == expected["lam"]
    assert row["overshoot_percent"] <= 1e-6
    # the ungated best is refused by the gate here (it is why the gate matters)
    assert not _passes_gate_by_hand(best_first.iloc[0])


def test_max_ms_bounds_the_selection(grid):
    bound = float(grid.loc[grid["gate_pass"], "ms"].median())
    row = select(grid, "min_iae_no_overshoot", max_ms=bound)
    assert row["ms"] <= bound
    with pytest.raises(DesignError, match=r"rule 'paper': no candidate passes the design gate: .*so every one left "
                                          r"has a sensitivity peak Ms above max_ms = 1"):
        select(grid, "paper", max_ms=1.0)


def test_a_rule_that_admits_nothing_counts_each_threshold_and_says_what_to_change(grid):
    lam = float(grid.attrs["chosen_lam"])
    stable = grid[np.isclose(grid["lam"], lam) & grid["stable"]]
    limit = float(stable["delay_margin_samples"].max()) * 2  # above every candidate's margin
    with pytest.raises(DesignError) as info:
        select(grid, "paper", min_delay_margin_samples=limit)
    message = str(info.value)
    # the counts, recomputed from the table by hand: ringing first, then the other thresholds in turn
    rings = stable[[c for c in stable.columns if c.startswith("pole_")]].to_numpy(complex)
    from pneusid.gate import ringing

    n_ring = int(ringing(rings).any(axis=1).sum())
    left = stable[~ringing(rings).any(axis=1)]
    n_lam = int((left["dist_to_lam"] > 0.05).sum())
    left = left[left["dist_to_lam"] <= 0.05]
    assert f"of {len(stable)} stable candidates, {n_ring} fail max_ringing_modulus = 0.5; {n_lam} fail " \
           f"lam_tolerance = 0.05; {len(left)} fail min_delay_margin_samples = {limit:g}" in message
    best = left.loc[left["delay_margin_samples"].idxmax()]
    assert f"delay_margin_samples = {best['delay_margin_samples']:.3g} at lambda = {best['lam']:g}, " \
           f"n1 = {int(best['n1'])}" in message
    assert "--observer-poles" in message and "--min-delay-margin" in message and "--input-compensation" in message


def test_select_callable_and_errors(grid):
    row = select(grid, lambda df: df["settling_time_s"].idxmin())
    assert row["settling_time_s"] == grid["settling_time_s"].min()
    with pytest.raises(DesignError, match="not a row label"):
        select(grid, lambda df: -1)
    with pytest.raises(ParameterError, match="rule must be one of 'paper', 'min_iae_no_overshoot'"):
        select(grid, "fastest")


def test_evaluate_matches_grid(grid):
    df = evaluate(EQ1, [0.95, 0.3], [2, 5])
    for i, (lam, n1) in enumerate([(0.95, 2), (0.3, 5)]):
        g = grid[np.isclose(grid["lam"], lam) & (grid["n1"] == n1)].iloc[0]
        assert df["iae_mm_s"].iloc[i] == pytest.approx(g["iae_mm_s"], abs=1e-9)


@pytest.mark.slow
def test_optimiser_at_least_as_good_as_grid(grid):
    best_grid = objective_values(grid, "iae_no_overshoot").min()
    calls = []
    res = optimise(EQ1, seed=0, maxiter=40, progress=lambda *a: calls.append(a))
    assert res.objective <= best_grid
    assert calls and calls[-1][0] == res.scipy_result.nit
    # the reported best is what its design gives when re-evaluated
    again = evaluate(EQ1, [res.lam], [res.n1])
    assert objective_values(again)[0] == pytest.approx(res.objective, abs=1e-9)
    assert 1 <= res.n1 <= 30 and 0.05 <= res.lam <= 0.95


def test_bad_input():
    # argument checks: ParameterError from pneusid._validate (they were
    # DesignError here and ParameterError elsewhere: one class for one defect)
    with pytest.raises(ParameterError, match=r"lam_values\[1\] must be a finite number > 0 and < 1"):
        tune_grid(EQ1, lam_values=[0.5, 1.0])
    with pytest.raises(ParameterError, match="n1_max must be an integer >= 1"):
        tune_grid(EQ1, n1_max=0)
    with pytest.raises(ParameterTypeError, match=r"n1_max must be an integer; got '3' \(str\)"):
        tune_grid(EQ1, n1_max="3")
    with pytest.raises(ParameterError, match=r"lam_bounds\[0\] must be a finite number > 0"):
        optimise(EQ1, lam_bounds=(0.0, 0.5))
    with pytest.raises(ParameterError, match="objective must be one of 'iae', 'iae_no_overshoot'"):
        optimise(EQ1, objective="speed")
    with pytest.raises(ParameterError, match=r"observer poles must lie strictly inside the unit circle.*got 1\.5"):
        tune_grid(EQ1, observer_poles=(1.5, 0.1, 0.1))
    with pytest.raises(ParameterTypeError, match="options must be a pneusid.metrics.MetricOptions"):
        tune_grid(EQ1, options={"integration": "rectangle"})
    with pytest.raises(TypeError, match="unexpected keyword argument 'bogus'"):
        tune_grid(EQ1, bogus=1)


def test_paper_rule_leaves_out_ringing_zero_cancellation_on_eq1():
    """On eq. (1), n1 = 1 cancels the zeros (a pole at -0.73): the bare rule picks
    it (distance 0); leaving out ringing designs picks the paper's own n1 = 2."""
    from pneusid.ident.modelfile import PAPER_EQ1
    from pneusid.tuning import select, tune_grid

    df = tune_grid(PAPER_EQ1, lam_values=[0.95], n1_max=8, duration_s=2.0)
    bare = select(df, "paper", max_ringing_modulus=None)
    assert int(bare["n1"]) == 1
    zeros = np.roots([0.001269, 0.0004517, -0.0003498])
    poles_n1 = bare[[c for c in df.columns if c.startswith("pole_")]].to_numpy(complex)
    assert np.min(np.abs(poles_n1[:, None] - zeros[None, :]), axis=0).max() < 1e-6
    chosen = select(df, "paper")
    assert int(chosen["n1"]) == 2
    poles = chosen[[c for c in df.columns if c.startswith("pole_")]].to_numpy(complex)
    assert not ((poles.real < 0) & (np.abs(poles) > 0.5)).any()


def test_paper_rule_names_the_ringing_limit_when_nothing_is_left():
    from pneusid.errors import DesignError
    from pneusid.ident.modelfile import PAPER_EQ1
    from pneusid.tuning import select, tune_grid

    df = tune_grid(PAPER_EQ1, lam_values=[0.95], n1_max=1, duration_s=1.0)
    with pytest.raises(DesignError, match="max_ringing_modulus = 0.5"):
        select(df, "paper")


# ------------------------------------------- one law: every row is design_pfc's


def _assert_rows_are_design_pfc(model, df):
    """Every row equals design_pfc for its (λ, n1) -- K, beta, poles, bit for bit --
    or both refuse it with the same reason."""
    n_refused = 0
    for row in df.itertuples():
        try:
            d = design_pfc(model, lam=row.lam, n1=int(row.n1))
        except DesignError as exc:
            n_refused += 1
            assert not row.authority and row.refusal == str(exc), (row.lam, row.n1)
            assert np.isnan(row.beta) and np.isnan(row.iae_mm_s) and not row.stable
            continue
        assert row.authority and row.refusal is None, (row.lam, row.n1)
        K = np.array([getattr(row, f"K_{i + 1}") for i in range(d.n_states)])
        poles = np.array([getattr(row, f"pole_{i + 1}") for i in range(d.n_states)])
        assert np.array_equal(K, d.K) and row.beta == d.beta and row.h_n1 == d.h_n1, (row.lam, row.n1)
        assert np.array_equal(poles, np.asarray(d.closed_loop_poles, complex)), (row.lam, row.n1)
    return n_refused


def test_every_grid_row_is_design_pfc_on_eq1():
    df = tune_grid(EQ1, duration_s=0.5)  # the whole 19 x 30 grid; short runs, the law is the point
    assert len(df) == 570
    assert _assert_rows_are_design_pfc(EQ1, df) == 0


def test_every_grid_row_is_design_pfc_on_a_tiny_first_markov_parameter():
    # issue 8: C B = 1e-9; design_pfc and tune_grid(n1_max=1) accepted lambda = 0.5,
    # n1 = 1 while tune_grid(n1_max=30) refused it (NaN): the scale depended on
    # how far the horizon was computed
    G = control.tf([1e-9, 0.0012, 0.0005], [1, -1.932, 1.09, -0.1577], 0.01)
    full = tune_grid(G, duration_s=0.5)
    assert _assert_rows_are_design_pfc(G, full) == 0
    short = tune_grid(G, lam_values=[0.5], n1_max=1, duration_s=0.5)
    row30 = full[np.isclose(full["lam"], 0.5) & (full["n1"] == 1)].iloc[0]
    assert short.loc[0, "beta"] == row30["beta"] and short.loc[0, "K_1"] == row30["K_1"]


def test_refused_rows_carry_the_design_error():
    G = control.tf([0, 0, 0.5], [1, -0.5, 0], 0.01)  # one sample of dead time: no authority at n1 = 1
    df = tune_grid(G, lam_values=[0.5, 0.9], n1_max=3, observer_poles=[0.1, 0.05], duration_s=0.5)
    assert _assert_rows_are_design_pfc(G, df) == 2
    assert df.loc[df["n1"] == 1, "refusal"].str.startswith("no control authority at n1=1").all()


def test_metric_options_travel_and_change_the_figures():
    trap = MetricOptions(integration="trapezoid")
    a = evaluate(EQ1, [0.95], [2], duration_s=5.0)
    b = evaluate(EQ1, [0.95], [2], duration_s=5.0, options=trap)
    assert a.attrs["metric_options"] == DEFAULT_METRIC_OPTIONS.as_dict()
    assert b.attrs["metric_definitions"] == trap.describe()
    # the same response, two quadratures of |e|: they differ by Ts (|e_0| - |e_N|) / 2
    assert a.loc[0, "iae_mm_s"] - b.loc[0, "iae_mm_s"] == pytest.approx(0.01 * 100.0 / 2, rel=1e-3)
