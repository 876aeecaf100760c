"""Robust tuning (pneusid.tuning.robust): the search against what it claims, executors, bounds, bad input."""

from __future__ import annotations

import concurrent.futures as cf
from dataclasses import replace

import numpy as np
import pytest

from bitwise import bits
from pneusid.errors import ParameterError, ParameterTypeError
from pneusid.gains import gains_verdict
from pneusid.ident.modelfile import PAPER_EQ1
from pneusid.montecarlo import ScenarioSet, evaluate_scenarios, full_command
from pneusid.observer import design_observer
from pneusid.pfc import design_pfc
from pneusid.rig import paper_twin
from pneusid.calibration import paper_gains
from pneusid.robustness import sensitivity_peak
from pneusid.tuning import RobustProgress, RobustSettings, robust, robust_observer_poles

# Two load cases × 2 draws (draw 0 nominal), 2 s runs: a few hundred runs per search.
_SMALL = dict(load_cases=[(0.0, "horizontal"), (10.0, "horizontal")], n_draws=2, seed=3)
_SEARCH = RobustSettings(popsize=2, maxiter=3, duration_s=2.0, chunk_size=4, seed=1)


@pytest.fixture(scope="module")
def threaded():
    return robust(PAPER_EQ1, _SEARCH, scenarios=ScenarioSet(**_SMALL), executor=cf.ThreadPoolExecutor(2))


def _same(a, b) -> None:
    assert (a.lam, a.n1, a.observer_pole) == (b.lam, b.n1, b.observer_pole)
    assert bits(a.objective) == bits(b.objective)
    np.testing.assert_array_equal(bits(a.history["objective"]), bits(b.history["objective"]))
    np.testing.assert_array_equal(bits(a.evaluation.values("iae_mm_s")), bits(b.evaluation.values("iae_mm_s")))
    np.testing.assert_array_equal(bits(a.design.K), bits(b.design.K))


class TestRobust:
    def test_objective_is_the_worst_iae_of_the_chosen_design(self, threaded):
        # Recomputed from scratch: the chosen (λ, n1, observer poles) designed again and
        # evaluated on the same scenarios; its worst IAE is the reported objective.
        d = design_pfc(PAPER_EQ1, lam=threaded.lam, n1=threaded.n1)
        o = design_observer(d.A, d.C, robust_observer_poles(threaded.observer_pole, 3))
        ev = evaluate_scenarios([(d, o)], ScenarioSet(**_SMALL), duration_s=2.0, executor=cf.ThreadPoolExecutor(1))
        assert threaded.reachable.all()
        assert threaded.objective == float(ev.values("iae_mm_s").max())
        assert threaded.objective == threaded.history["objective"].iloc[-1]
        assert threaded.table["iae_worst_mm_s"].max() == threaded.objective

    def test_the_choice_passes_the_gate_and_the_ms_bound(self, threaded):
        assert gains_verdict(threaded.design, threaded.observer).safe and threaded.verdict.safe
        ms = sensitivity_peak(threaded.design.A, threaded.design.B, threaded.design.C,
                              threaded.design.K[None, :], threaded.observer.Kob, ts_s=0.01)[0][0]
        assert ms == threaded.ms and ms <= 2.0

    def test_history_one_row_per_generation_never_worse(self, threaded):
        h = threaded.history
        assert h["generation"].tolist() == [1, 2, 3]
        assert (np.diff(h["objective"]) <= 0).all()
        assert h["designs"].iloc[-1] + h["refused"].iloc[-1] >= 3 * 2 * 4  # popsize × 3 parameters, 4 batches
        assert threaded.n_evaluations == h["designs"].iloc[-1]

    def test_progress_events_per_chunk_and_per_generation(self):
        events = []
        res = robust(PAPER_EQ1, replace(_SEARCH, maxiter=2), scenarios=ScenarioSet(**_SMALL),
                     executor=cf.ThreadPoolExecutor(1), progress=events.append)
        assert all(isinstance(e, RobustProgress) for e in events)
        ends = [e for e in events if e.generation_done]
        assert [str(e).split(":")[1].strip() for e in ends] == ["generation 1/2", "generation 2/2"]
        assert [e.best for e in ends] == [{k: row[k] for k in ("lam", "n1", "observer_pole")}
                                          for row in res.history.to_dict("records")]
        assert [e.objective for e in ends] == res.history["objective"].tolist()
        chunks = [e for e in events if not e.generation_done]
        # every batch (initial population, each generation, the chosen design) reports its chunks
        assert {e.batch for e in chunks} == {0, 1, 2, 3}
        assert str(chunks[0]).startswith("robust: initial population: chunk 1/")
        assert str(chunks[-1]).startswith("robust: chosen design: chunk 1/1 done")
        fractions = [e.fraction for e in events]
        assert fractions == sorted(fractions) and 0 < fractions[0] and fractions[-1] == 1.0
        with pytest.raises(ParameterTypeError, match=r"progress must be None or a callable; got True$"):
            robust(PAPER_EQ1, _SEARCH, scenarios=ScenarioSet(**_SMALL), progress=True)

    def test_dask_local_cluster_gives_identical_results(self, threaded, local_cluster):
        import distributed

        with distributed.Client(local_cluster) as client:
            on_dask = robust(PAPER_EQ1, _SEARCH, scenarios=ScenarioSet(**_SMALL), client=client)
        assert on_dask.conditions["executor"].startswith("dask tcp://127.0.0.1")
        _same(on_dask, threaded)

    def test_default_scenarios_from_load_cases_rig_and_seed(self):
        res = robust(PAPER_EQ1, replace(_SEARCH, maxiter=1, seed=7),
                     load_cases=[(1.0, "vertical")], n_scenarios=2, rig=paper_twin(), executor=cf.ThreadPoolExecutor(1))
        assert res.evaluation.scenarios == ScenarioSet(rig=paper_twin(), load_cases=[(1.0, "vertical")], n_draws=2,
                                                       seed=7)

    def test_quantile_objective(self):
        s = ScenarioSet(**_SMALL)
        res = robust(PAPER_EQ1, replace(_SEARCH, objective=0.5, maxiter=1),
                     scenarios=s, executor=cf.ThreadPoolExecutor(2))
        assert res.objective_name == "quantile 0.5"
        assert res.objective == float(np.quantile(res.evaluation.values("iae_mm_s")[0], 0.5))

    def test_relative_objective_and_objective_of(self, threaded):
        s = ScenarioSet(**_SMALL)
        res = robust(PAPER_EQ1, replace(_SEARCH, relative=True, maxiter=1),
                     scenarios=s, executor=cf.ThreadPoolExecutor(2))
        bound = full_command(s, duration_s=2.0).iae_lower_bound_mm_s
        assert res.objective_name == "worst relative"
        assert res.objective == float((res.evaluation.values("iae_mm_s")[0] / bound).max()) and res.objective >= 1.0
        # the same objective for another design on the same scenarios
        paper = evaluate_scenarios([paper_gains()], s, duration_s=2.0, executor=cf.ThreadPoolExecutor(1))
        assert res.objective_of(paper)[0] == float((paper.values("iae_mm_s")[0] / bound).max())
        assert threaded.objective_of(paper)[0] == float(paper.worst()[0])
        with pytest.raises(ParameterError, match=r"objective_of needs an evaluation on the scenarios of this search"):
            res.objective_of(evaluate_scenarios([paper_gains()], ScenarioSet(load_cases=[(0.0, "horizontal")]), duration_s=0.5))

    def test_offset_free_search_includes_the_disturbance_pole(self):
        s = ScenarioSet(load_cases=[(0.0, "horizontal"), (5.0, "vertical")])
        res = robust(PAPER_EQ1, replace(_SEARCH, disturbance_observer=True, disturbance_pole_bounds=(0.6, 0.95),
                                        maxiter=2),
                     scenarios=s, executor=cf.ThreadPoolExecutor(1))
        assert res.gains.offset_free and res.observer.Kob.size == 4 and res.verdict.safe
        assert 0.6 <= res.disturbance_pole <= 0.95
        assert res.observer.requested_poles[-1] == res.disturbance_pole
        assert list(res.history.columns[:5]) == ["generation", "lam", "n1", "observer_pole", "disturbance_pole"]
        held = robust(PAPER_EQ1, replace(_SEARCH, disturbance_observer=True, disturbance_pole=0.8, maxiter=1),
                      scenarios=s, executor=cf.ThreadPoolExecutor(1))
        assert held.disturbance_pole == 0.8 and held.observer.requested_poles[-1] == 0.8
        assert "disturbance_pole" not in held.history.columns
        with pytest.raises(ParameterError, match=r"disturbance_pole needs disturbance_observer=True"):
            robust(PAPER_EQ1, replace(_SEARCH, disturbance_pole=0.8), scenarios=s)
        # the objective is the offset-free controller's own runs
        ev = evaluate_scenarios([res.gains], s, duration_s=2.0, executor=cf.ThreadPoolExecutor(1))
        assert res.objective == float(ev.worst()[0])

    def test_hold_band_searched_and_the_chatter_constraint(self):
        s = ScenarioSet(load_cases=[(0.0, "horizontal"), (5.0, "vertical")])
        free = robust(PAPER_EQ1, replace(_SEARCH, duration_s=3.0), scenarios=s, executor=cf.ThreadPoolExecutor(1))
        worst = float(np.nan_to_num(free.evaluation.values("u_sign_changes_settled")).max())
        bounded = robust(PAPER_EQ1, replace(_SEARCH, disturbance_observer=True, hold_band_bounds=(0.0, 0.5),
                                            max_u_sign_changes=int(worst) // 2, duration_s=3.0, maxiter=4),
                         scenarios=s, executor=cf.ThreadPoolExecutor(1))
        assert list(bounded.history.columns[:6]) == ["generation", "lam", "n1", "observer_pole", "disturbance_pole",
                                                     "hold_band_mm"]
        assert 0.0 <= bounded.gains.hold_band_mm <= 0.5
        assert bounded.gains.hold_band_mm == bounded.conditions["hold_band_mm"]
        changes = np.nan_to_num(bounded.evaluation.values("u_sign_changes_settled"))
        assert changes.max() <= int(worst) // 2  # the constraint holds on the chosen design's own runs
        assert bounded.history["over_chatter"].iloc[-1] == bounded.conditions["over_chatter"]
        with pytest.raises(ParameterError, match=r"give hold_band_mm or hold_band_bounds, not both"):
            robust(PAPER_EQ1, replace(_SEARCH, hold_band_mm=0.1, hold_band_bounds=(0.0, 0.5)), scenarios=s)
        with pytest.raises(ParameterError, match=r"hold_band_bounds must satisfy 0 <= low < high \(mm\); got \(0.5, 0.1\)"):
            robust(PAPER_EQ1, replace(_SEARCH, hold_band_bounds=(0.5, 0.1)), scenarios=s)

    def test_by_default_no_more_chatter_than_the_paper_rule(self, threaded):
        # the default bound is the paper rule's own count on the same scenarios: that design
        # chosen by the grid rule again here, run on the scenarios, its sign changes counted
        from pneusid.gains import design_gains
        from pneusid.observer import PAPER_OBSERVER_POLES
        from pneusid.tuning import select, tune_grid

        assert RobustSettings().max_u_sign_changes == "paper"
        row = select(tune_grid(PAPER_EQ1, chosen_lam=0.95, duration_s=2.0), "paper")
        paper = design_gains(PAPER_EQ1, lam=float(row["lam"]), n1=int(row["n1"]), observer_poles=PAPER_OBSERVER_POLES)
        ev = evaluate_scenarios([paper], ScenarioSet(**_SMALL), duration_s=2.0, executor=cf.ThreadPoolExecutor(1))
        count = int(np.nan_to_num(ev.values("u_sign_changes_settled")).max())
        assert threaded.conditions["max_u_sign_changes"] == count
        assert threaded.conditions["chatter_bound"].startswith(
            f"at most {count} u sign changes after settling in any reachable scenario: the count of the paper rule's "
            f"design (lambda = 0.95, n1 = {int(row['n1'])}")
        assert np.nan_to_num(threaded.evaluation.values("u_sign_changes_settled")).max() <= count
        off = robust(PAPER_EQ1, replace(_SEARCH, max_u_sign_changes=None), scenarios=ScenarioSet(**_SMALL),
                     executor=cf.ThreadPoolExecutor(2))
        assert off.conditions["max_u_sign_changes"] is None and off.conditions["chatter_bound"].startswith("none")

    def test_unreachable_scenarios_are_left_out_and_counted(self):
        # 10 kg vertical does not reach the band within 2 s at full command on the shipped twin.
        s = ScenarioSet(load_cases=[(0.0, "horizontal"), (10.0, "vertical")])
        res = robust(PAPER_EQ1, replace(_SEARCH, maxiter=1), scenarios=s, executor=cf.ThreadPoolExecutor(1))
        assert res.reachable.tolist() == [True, False]
        assert res.conditions["unreachable_scenarios"] == ["draw 0, 10 kg vertical"]
        assert res.objective == res.evaluation.values("iae_mm_s")[0, 0]
        assert res.table["unreachable_draws"].tolist() == [0, 1]
        with pytest.raises(ParameterError, match=r"no scenario of the set is reachable: the rod never enters "
                                                 r"the 2 % band of the 100 mm step within 2 s"):
            robust(PAPER_EQ1, _SEARCH, scenarios=ScenarioSet(load_cases=[(10.0, "vertical")]))

    @pytest.mark.parametrize("settings, match", [
        (dict(objective="median"), r"objective must be 'worst' or a quantile q with 0 < q < 1; got 'median'"),
        (dict(objective=1.5), r"objective must be a finite number > 0 and < 1; got 1.5"),
        (dict(lam_bounds=(0.9, 0.5)), r"lam_bounds must satisfy 0 < low < high < 1; got \(0.9, 0.5\)"),
        (dict(observer_pole_bounds=(0.1, 1.0)), r"observer_pole_bounds must satisfy 0 < low < high < 1"),
        (dict(n1_max=0), r"n1_max must be an integer >= 1"),
        (dict(popsize=0), r"popsize must be an integer >= 1; got 0"),
        (dict(max_ms=0.5), r"max_ms must be a finite number >= 1; got 0.5"),
    ])
    def test_bad_settings(self, settings, match):
        with pytest.raises(ParameterError, match=match):
            RobustSettings(**settings)

    @pytest.mark.parametrize("kwargs, match", [
        (dict(rig=paper_gains), r"give scenarios= or rig= / load_cases=, not both"),
        (dict(load_cases=[(0.0, "vertical")]), r"give scenarios= or rig= / load_cases=, not both"),
        (dict(executor=cf.ThreadPoolExecutor(1), client="tcp://127.0.0.1:1"), r"give executor= or client=, not both"),
    ])
    def test_bad_input(self, kwargs, match):
        with pytest.raises(ParameterError, match=match):
            robust(PAPER_EQ1, RobustSettings(maxiter=1, popsize=1),
                   scenarios=ScenarioSet(load_cases=[(0.0, "horizontal")]),
                   **kwargs)
        with pytest.raises(ParameterTypeError, match=r"settings must be .*RobustSettings.*; got \{'maxiter': 1\}"):
            robust(PAPER_EQ1, {"maxiter": 1})


class TestFullCommand:
    def test_no_design_beats_the_full_command_bound(self):
        # The bound is the twin at full command; every PFC-O run on the same scenario is
        # at or above it (checked on designs of every speed).
        s = ScenarioSet(load_cases=[(0.0, "horizontal"), (5.0, "vertical"), (10.0, "vertical")], n_draws=3, seed=2)
        bound = full_command(s, duration_s=5.0)
        designs = []
        for lam, n1 in ((0.6, 6), (0.9, 3), (0.97, 3)):
            d = design_pfc(PAPER_EQ1, lam=lam, n1=n1)
            designs.append((d, design_observer(d.A, d.C, (0.05, 0.04, 0.001))))
        iae = evaluate_scenarios(designs + [paper_gains()], s, duration_s=5.0, executor=cf.ThreadPoolExecutor(1)).values()
        assert bound.reachable.tolist() == [True] * 8 + [False]  # draw 2 cannot lift 10 kg
        assert bound.iae_lower_bound_mm_s[-1] == 500.0 and (iae[:, -1] == 500.0).all()
        assert (iae >= bound.iae_lower_bound_mm_s[None, :] - 1e-9).all()
        assert bound.position_mm.shape == (len(s), 500)

    def test_observer_poles_follow_the_papers_ratios(self):
        assert robust_observer_poles(0.05, 3) == (0.05, 0.04, 0.001)
        assert robust_observer_poles(0.5, 2) == (0.5, 0.4)
        with pytest.raises(ParameterError, match=r"observer pole must be a finite number > 0 and < 1; got 1.2"):
            robust_observer_poles(1.2, 3)


class TestRobustTargets:
    def test_targets_computed_from_the_table(self):
        import pandas as pd

        from pneusid.tuning import robust_targets

        cases = [(0.0, "horizontal"), (0.0, "vertical"), (10.0, "vertical")]
        t = pd.DataFrame([{"design": d, "load_kg": c[0], "orientation": c[1], "iae_mm_s": i}
                          for d, values in (("today", [50, 50, 160]), ("robust", [52, 51, 130]),
                                            ("close", [53, 50, 150]))
                          for c, i in zip(cases, values)])
        got = robust_targets(t, baseline="today", candidate="robust")
        assert got["met"].tolist() == [True, True]
        assert got["candidate"].tolist() == [130.0, 52.0] and got["case"].tolist() == ["10 kg vertical", "0 kg horizontal"]
        close = robust_targets(t, baseline="today", candidate="close")
        assert close["met"].tolist() == [False, False]  # 150 > 0.85 × 160; 53 > 1.05 × 50
        np.testing.assert_allclose(close["candidate"], [150.0, 53.0])
        with pytest.raises(ParameterError, match=r"table must hold design 'nope'; its designs are \['today', "):
            robust_targets(t, baseline="nope", candidate="robust")
        with pytest.raises(ParameterError, match=r"designs 'today' and 'short' must be on the same load cases"):
            robust_targets(pd.concat([t, t.iloc[:1].assign(design="short")]), baseline="today", candidate="short")

    def test_the_robust_design_through_the_load_case_comparison(self, threaded):
        # loadcases.compare_designs (the §1 engineer's, = run_load_cases) takes the robust Gains as any design
        from pneusid.loadcases import compare_designs, run_load_cases

        t = compare_designs({"robust": threaded.gains}, loads_kg=[0.0], orientations=["horizontal"], duration_s=2.0,
                    rig=paper_twin())
        ref = run_load_cases(threaded.gains, loads_kg=[0.0], orientations=["horizontal"], single_duration_s=2.0,
                             profiles=("single-step",), rig=paper_twin()).table
        assert t["iae_mm_s"].tolist() == ref["iae_mm_s"].tolist()


def test_robust_checks_its_settings_once_not_every_generation():
    """robust's settings are checked once, at their edge (RobustSettings), and its setpoint is built
    once; the batch of every generation runs through montecarlo.evaluate_checked, which trusts
    them (montecarlo.evaluate_scenarios, the public edge, checks its own once per call)."""
    from unittest import mock

    import pneusid._validate as v
    import pneusid.montecarlo as mc
    import pneusid.tuning as tuning

    settings = RobustSettings(popsize=2, maxiter=2, duration_s=1.0, chunk_size=4, seed=1)  # the edge's checks
    scenarios = ScenarioSet(load_cases=[(0.0, "horizontal")], n_draws=1, seed=3)
    with mock.patch.object(v, "real", wraps=v.real) as real, \
            mock.patch.object(v, "integer", wraps=v.integer) as integer, \
            mock.patch.object(tuning, "single_step", wraps=tuning.single_step) as setpoints, \
            mock.patch.object(mc, "evaluate_checked", wraps=mc.evaluate_checked) as batches:
        robust(PAPER_EQ1, settings, scenarios=scenarios)
    named = lambda calls, name: [c for c in calls if str(c.args[1]).split(" ")[0] == name]  # noqa: E731
    assert batches.call_count >= settings.maxiter + 2   # the first population, each generation, the choice
    assert setpoints.call_count == 1
    # what robust does once per search, each a public function with its own edge: the full-command
    # screen (montecarlo.full_command) and the paper rule's grid of the chatter bound (tune_grid)
    assert [c.args[1] for c in named(real.call_args_list, "step_mm")] == ["step_mm (mm)", "step_mm"]
    assert named(integer.call_args_list, "chunk_size") == []
