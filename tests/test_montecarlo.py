"""Monte Carlo engine: the batched closed loop against the runtime loop, scenarios,
chunks and executors (pneusid.montecarlo)."""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import warnings

import numpy as np
import pytest

from bitwise import bits
from pneusid.controllers import PFCOController
from pneusid.errors import ParameterError, ParameterTypeError, SensorFaultWarning
from pneusid.loadcases import LoadCase, run_load_cases
from pneusid.metrics import MetricOptions, run_step_metrics
from pneusid.ident.modelfile import PAPER_EQ1
from pneusid.montecarlo import (
    DEFAULT_SPREADS,
    ParameterSpread,
    ScenarioSet,
    closed_loop_batch,
    evaluate_scenarios,
)
from pneusid.observer import design_observer
from pneusid.pfc import design_pfc
from pneusid.rig import Rig, paper_twin
from pneusid.rig.batch import BatchRig
from pneusid.calibration import paper_gains
from pneusid.simulate import closed_loop, single_step


@pytest.fixture(scope="module")
def designs():
    """The paper's PFC-O and a slower one (λ 0.97, n1 3, other observer poles)."""
    d = design_pfc(PAPER_EQ1, lam=0.97, n1=3)
    return [paper_gains(), PFCOController(d, design_observer(d.A, d.C, [0.3, 0.2, 0.1]))]


def _controller(item):
    return item.controller() if hasattr(item, "controller") else item


def _fresh(item):
    c = _controller(item)
    return PFCOController(c.design, c.observer, u_limit=c.u_limit, max_speed_mm_s=c.max_speed_mm_s)


# --------------------------------------------------------------- the closed loop
class TestClosedLoopBatch:
    def test_every_run_equals_the_runtime_loop(self, designs):
        scen = ScenarioSet(n_draws=2, seed=3)
        sc = [scen.scenario(i) for i in range(len(scen))]
        ctrls = [designs[i % 2] for i in range(len(sc))]
        r = single_step(100.0, duration_s=2.0)
        runs = closed_loop_batch(ctrls, BatchRig([s.params for s in sc], seeds=[s.seed for s in sc]), r,
                                 load_kg=[s.load_kg for s in sc], orientation=[s.orientation for s in sc])
        batch_metrics = runs.step_metrics().as_dict()
        for i, s in enumerate(sc):
            log = closed_loop(_fresh(ctrls[i]), Rig(s.params, seed=s.seed), r, load_kg=s.load_kg,
                              orientation=s.orientation)
            for col in ("position_mm", "p1_mpa", "u_pwm"):
                np.testing.assert_array_equal(bits(getattr(runs, col)[i]), bits(getattr(log, col)),
                                              err_msg=f"{s.label()}: {col}")
            np.testing.assert_array_equal(runs.valve_a_duty[i], log.data["valve_a_duty"])
            np.testing.assert_array_equal(runs.valve_b_duty[i], log.data["valve_b_duty"])
            one = run_step_metrics(log).as_dict()
            for name, value in one.items():
                assert bits(batch_metrics[name][i]) == bits(value), (s.label(), name)
        assert runs.n_faults.tolist() == [0] * len(sc)

    def test_sensor_faults_follow_the_runtime_rule(self, designs):
        # A fault rule tighter than the rod's speed (5 mm/s): the measurement
        # "jumps" during the step, the controller commands 0 and predicts.
        g = paper_gains()
        strict = PFCOController(g.design, g.observer, max_speed_mm_s=5.0)
        r = single_step(100.0, duration_s=1.0)
        with pytest.warns(SensorFaultWarning, match=r"closed_loop_batch: 2 of 2 runs had sensor faults"):
            runs = closed_loop_batch([strict, strict], BatchRig(paper_twin(), seeds=[0, 1]), r,
                                     load_kg=[0.0, 5.0])
        for i, load in enumerate((0.0, 5.0)):
            ctrl = PFCOController(g.design, g.observer, max_speed_mm_s=5.0)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", SensorFaultWarning)
                log = closed_loop(ctrl, Rig(paper_twin(), seed=i), r, load_kg=load)
            assert ctrl.n_faults == runs.n_faults[i] > 0
            np.testing.assert_array_equal(bits(runs.u_pwm[i]), bits(log.u_pwm))
            np.testing.assert_array_equal(bits(runs.position_mm[i]), bits(log.position_mm))

    def test_bad_input(self, designs):
        rig = BatchRig(paper_twin(), seeds=[0, 1])
        r = single_step(100.0, duration_s=0.1)
        with pytest.raises(ParameterError, match=r"controllers must hold one controller per rig \(2\); got 1"):
            closed_loop_batch(designs[:1], rig, r)
        with pytest.raises(ParameterTypeError, match=r"controllers\[1\] must be a pneusid.controllers.PFCOController"):
            closed_loop_batch([designs[0], "gains.json"], rig, r)
        g = paper_gains()
        loud = PFCOController(g.design, g.observer, u_limit=300.0)
        with pytest.raises(ParameterError, match=r"controllers\[1\].u_limit must be <= 255 PWM counts.*got 300.0"):
            closed_loop_batch([g, loud], rig, r)
        with pytest.raises(ParameterTypeError, match=r"rig must be a pneusid.rig.batch.BatchRig"):
            closed_loop_batch(designs, Rig(), r)
        with pytest.raises(ParameterError, match=r"setpoint_mm must hold at least 2 samples; got 1"):
            closed_loop_batch(designs, rig, [100.0])


# --------------------------------------------------------------- scenarios
class TestScenarios:
    def test_stated_distributions_and_seed(self):
        s = ScenarioSet(n_draws=201, seed=11)
        again = ScenarioSet(n_draws=201, seed=11)
        other = ScenarioSet(n_draws=201, seed=12)
        assert s.draws == again.draws and s.draws != other.draws
        base = s.rig
        assert s.draws[0] == base and s.scenario(0).seed == 11
        drawn = s.draws[1:]
        for spread in DEFAULT_SPREADS:
            for name in spread.fields:
                f = np.array([getattr(p, name) for p in drawn]) / getattr(base, name)
                assert f.min() >= 1 - spread.relative and f.max() <= 1 + spread.relative, name
                # 200 uniform draws cover most of the stated interval
                assert f.max() - f.min() > 1.6 * spread.relative, name
            if len(spread.fields) == 2:  # one factor for the group
                a, b = (np.array([getattr(p, n) for p in drawn]) / getattr(base, n) for n in spread.fields)
                np.testing.assert_allclose(a, b, rtol=1e-12)
        assert all(p.static_friction_n >= p.coulomb_friction_n for p in drawn)
        assert all(p.chamber2_pressure_mpa == min(base.chamber2_pressure_mpa, p.supply_pressure_mpa)
                   for p in drawn)
        assert len({s.scenario(i).seed for i in range(8, len(s), 8)}) == 200  # one seed per draw
        table = s.table()
        assert len(table) == len(s) == 201 * 8
        assert "supply_pressure_mpa" in s.describe() and "U(0.9, 1.1)" in s.describe()

    def test_normal_spread_is_truncated(self):
        sp = ParameterSpread(("dead_volume_cm3",), "normal", 0.1)
        f = sp.factors(np.random.default_rng(0), 5000)
        assert 0.7 <= f.min() and f.max() <= 1.3 and abs(f.std() - 0.1) < 0.01
        s = ScenarioSet(load_cases=[(0.0, "horizontal")], n_draws=3, spreads=[sp], nominal=False)
        assert len(s) == 3 and all(p != s.rig for p in s.draws)

    def test_bad_input(self):
        with pytest.raises(ParameterError, match=r"ParameterSpread.fields must name float fields of RigParameters; got 'substeps'"):
            ParameterSpread(("substeps",))
        with pytest.raises(ParameterError, match=r"ParameterSpread.distribution must be one of 'uniform', 'normal'; got 'beta'"):
            ParameterSpread(("dead_volume_cm3",), "beta")
        with pytest.raises(ParameterError, match=r"ParameterSpread.relative \(normal\) must be a finite number > 0 and < 0.333"):
            ParameterSpread(("dead_volume_cm3",), "normal", 0.5)
        with pytest.raises(ParameterError, match=r"n_draws must be an integer >= 1 and <= 10000; got 0"):
            ScenarioSet(n_draws=0)
        with pytest.raises(ParameterError, match=r"n_draws must be an integer >= 1 and <= 10000; got 1000000000"):
            ScenarioSet(n_draws=10**9)  # refused before any draw is allocated
        with pytest.raises(ParameterError, match=r"load_cases must hold at least one LoadCase; got none"):
            ScenarioSet(load_cases=[])
        with pytest.raises(ParameterError, match=r"load_cases must not repeat a case"):
            ScenarioSet(load_cases=[LoadCase(1.0, "vertical"), (1.0, "vertical")])
        with pytest.raises(ParameterError, match=r"load_cases\[0\].orientation must be one of"):
            ScenarioSet(load_cases=[(1.0, "sideways")])
        with pytest.raises(ParameterError, match=r"spreads\[1\] names 'dead_volume_cm3', which an earlier spread varies"):
            ScenarioSet(spreads=[ParameterSpread(("dead_volume_cm3",)), ParameterSpread(("dead_volume_cm3",))])
        with pytest.raises(ParameterError, match=r"ScenarioSet draw \d+: RigParameters.gravity_m_s2 must be a finite number >= 0 and <= 20"):
            ScenarioSet(rig=dataclasses.replace(paper_twin(), gravity_m_s2=19.0), n_draws=20,
                        spreads=[ParameterSpread(("gravity_m_s2",), "uniform", 0.99)], seed=1)
        with pytest.raises(ParameterTypeError, match=r"rig must be a pneusid.rig.parameters.RigParameters"):
            ScenarioSet(rig="rig.json")


# --------------------------------------------------------------- evaluate_scenarios
_SMALL = dict(load_cases=[(0.0, "horizontal"), (10.0, "vertical")], n_draws=2, seed=5)


@pytest.fixture(scope="module")
def reference(designs):
    """2 designs × 4 scenarios × 1 s, in this process, one chunk per pair."""
    return evaluate_scenarios(designs, ScenarioSet(**_SMALL), duration_s=1.0, chunk_size=1,
                    executor=cf.ThreadPoolExecutor(1))


def _same(a, b) -> None:
    for name, value in a.metrics.as_dict().items():
        np.testing.assert_array_equal(bits(value), bits(getattr(b.metrics, name)), err_msg=name)
    np.testing.assert_array_equal(a.n_faults, b.n_faults)


class TestEvaluate:
    def test_chunking_does_not_change_the_results(self, designs, reference):
        for size in (3, 8, 1000):
            _same(evaluate_scenarios(designs, ScenarioSet(**_SMALL), duration_s=1.0, chunk_size=size,
                           executor=cf.ThreadPoolExecutor(2)), reference)
        assert reference.values().shape == (2, 4) and reference.conditions["n_chunks"] == 8

    def test_default_process_pool(self, designs, reference):
        seen = []
        res = evaluate_scenarios(designs, ScenarioSet(**_SMALL), duration_s=1.0, chunk_size=4,
                       progress=lambda done, total, chunk, seconds: seen.append((done, total, len(chunk))))
        _same(res, reference)
        assert res.conditions["executor"].startswith("ProcessPoolExecutor")
        assert sorted(seen) == [(1, 2, 4), (2, 2, 4)]

    def test_progress_lines_are_logged_not_printed(self, designs, capsys, caplog):
        with caplog.at_level("INFO", logger="pneusid"):
            res = evaluate_scenarios(designs[:1], ScenarioSet(load_cases=[(1.0, "horizontal")]), duration_s=0.2,
                           progress=True)
        assert [r.getMessage()[:36] for r in caplog.records] == ["montecarlo: chunk 1/1 done (1 runs, "]
        assert capsys.readouterr().out == ""  # the library never prints
        assert res.conditions["executor"] == "this process (one chunk)"

    def test_dask_local_cluster(self, designs, reference):
        distributed = pytest.importorskip("distributed", reason="the cluster extra (dask[distributed]) is not installed")
        try:
            # One worker in this process, reached over TCP on loopback: tasks and
            # results still cross the wire pickled. (A worker process takes ~9 s to
            # start on this machine; test_default_process_pool covers separate processes.)
            cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                               protocol="tcp://", host="127.0.0.1",
                                               dashboard_address=None)
        except Exception as exc:  # pragma: no cover - depends on the machine
            pytest.skip(f"a Dask LocalCluster could not start on loopback: {exc}")
        with cluster, distributed.Client(cluster) as client:
            res = evaluate_scenarios(designs, ScenarioSet(**_SMALL), duration_s=1.0, chunk_size=3, client=client)
            _same(res, reference)
            assert res.conditions["executor"].startswith("dask tcp://127.0.0.1")
            by_address = evaluate_scenarios(designs, ScenarioSet(**_SMALL), duration_s=1.0, chunk_size=5,
                                  client=cluster.scheduler_address)
            _same(by_address, reference)

    def test_nominal_scenarios_are_the_load_cases(self):
        # Draw 0 of a set is the nominal twin with the set's seed: the runs of
        # run_load_cases, so their IAE must be its IAE exactly.
        cases = [(10.0, "horizontal"), (10.0, "vertical")]
        res = evaluate_scenarios([paper_gains()], ScenarioSet(load_cases=cases, seed=0), duration_s=2.0)
        table = run_load_cases(paper_gains(), loads_kg=[10.0], single_duration_s=2.0,
                               profiles=("single-step",)).table
        for j, (load, orient) in enumerate(cases):
            row = table[(table.load_kg == load) & (table.orientation == orient)].iloc[0]
            for name in ("iae_mm_s", "rise_time_s", "steady_state_error_percent", "overshoot_percent"):
                np.testing.assert_equal(res.values(name)[0, j], row[name], err_msg=f"{orient} {name}")

    def test_summaries(self, reference):
        iae = reference.values("iae_mm_s")
        np.testing.assert_array_equal(reference.worst(), iae.max(axis=1))
        np.testing.assert_array_equal(reference.quantile(0.5), np.quantile(iae, 0.5, axis=1))
        t = reference.table()
        assert len(t) == 8 and list(t.columns[:6]) == ["design", "scenario", "draw", "load_kg", "orientation", "seed"]
        assert t.iae_mm_s.tolist() == iae.reshape(-1).tolist()
        assert reference.conditions["metric_definitions"] == MetricOptions().describe()
        with pytest.raises(ParameterError, match=r"metric must be one of"):
            reference.values("iae")

    def test_bad_input(self, designs):
        s = ScenarioSet(load_cases=[(0.0, "horizontal")])
        with pytest.raises(ParameterError, match=r"give executor= or client=, not both"):
            evaluate_scenarios(designs, s, executor=cf.ThreadPoolExecutor(1), client="tcp://127.0.0.1:1")
        with pytest.raises(ParameterError, match=r"client must be a distributed.Client or a scheduler address such as 'tcp://HOST:PORT'; got 'localhost:8786'"):
            evaluate_scenarios(designs, s, client="localhost:8786")
        with pytest.raises(ParameterTypeError, match=r"executor must be a concurrent.futures.Executor; got 4"):
            evaluate_scenarios(designs, s, executor=4)
        with pytest.raises(ParameterError, match=r"chunk_size must be an integer >= 1; got 0"):
            evaluate_scenarios(designs, s, chunk_size=0)
        with pytest.raises(ParameterError, match=r"step_mm \(mm\) must be a finite number > 0 and <= 200"):
            evaluate_scenarios(designs, s, step_mm=250.0)
        with pytest.raises(ParameterError, match=r"designs must hold at least one controller; got none"):
            evaluate_scenarios([], s)
        with pytest.raises(ParameterTypeError, match=r"scenarios must be a pneusid.montecarlo.ScenarioSet"):
            evaluate_scenarios(designs, [s])
        with pytest.raises(ParameterTypeError, match=r"progress must be None, True or a callable; got 'yes'"):
            evaluate_scenarios(designs, s, progress="yes")


def test_the_old_name_evaluate_still_works_for_one_release_and_names_the_new_one():
    import pneusid.montecarlo as mc

    with pytest.warns(DeprecationWarning, match=r"pneusid\.montecarlo\.evaluate is deprecated: "
                                                 r"call it pneusid\.montecarlo\.evaluate_scenarios"):
        from pneusid.montecarlo import evaluate
    assert evaluate is evaluate_scenarios
    assert "evaluate" not in mc.__all__
    with pytest.raises(AttributeError, match="has no attribute 'no_such_thing'"):
        mc.no_such_thing  # noqa: B018
