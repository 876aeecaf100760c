"""Tests of pneusid.ident.search: the kept candidate is the least selection RMSE of the
grid (each score recomputed here), the test record plays no part, the refit on the whole
estimation record, ranking (of several structures on the same data, as ``--structure all``,
notebook 02 and the report show it), bad input; on the real EMPS record (read from shared/
beside the checkout, skipped where absent) the structures with an imposed integrator against
plain ARX."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.signal

from pneusid.errors import ParameterError, ParameterTypeError
from pneusid.ident import benchmarksets
from pneusid.ident.benchmarksets import simulation_rmse
from pneusid.ident.iddata import IdData
from pneusid.ident.regression import arx
from pneusid.ident.result import compare
from pneusid.ident.search import candidates, rank, rank_structures, search
from pneusid.logs import read_log


def _record(seed, n):
    rng = np.random.default_rng(seed)
    u = rng.standard_normal(n)
    y = 2.0 + scipy.signal.lfilter([0.0, 1.0, 0.5], [1.0, -1.5, 0.7], u) + 0.05 * rng.standard_normal(n)
    return IdData(u=u, y=y, ts_s=0.01, input_unit="V", output_unit="V")


def test_the_kept_candidate_is_the_least_selection_rmse():
    train, select = _record(0, 1500), _record(1, 800)
    result = search("arx", train, select, n_init=20, max_order=4)
    assert result.select_rmse == min(result.scores.values())
    assert result.scores[result.label] == result.select_rmse
    # the score is the benchmark's, recomputed on the kept model
    assert simulation_rmse(result.model, select, 20) == pytest.approx(result.select_rmse, rel=1e-12)
    # a second-order system: the kept ARX has at least its two poles and simulates to the noise level
    assert result.model.na >= 2 and result.select_rmse < 0.1
    assert result.fit_time_s <= result.search_time_s
    assert len(result.scores) == len(candidates("arx", max_order=4)) == 4 * 4 * 2


def test_the_refit_is_the_kept_candidate_fitted_on_the_given_record():
    train, select = _record(4, 1500), _record(5, 800)
    whole = IdData(u=np.concatenate([train.u, select.u]), y=np.concatenate([train.y, select.y]), ts_s=0.01)
    kept = search("arx", train, select, n_init=20, max_order=3)
    refitted = search("arx", train, select, n_init=20, max_order=3, refit=whole)
    assert refitted.label == kept.label and refitted.select_rmse == kept.select_rmse  # chosen the same way
    assert refitted.refitted and not kept.refitted
    na, nb, nk = (int(x) for x in kept.label.strip("[]").split())
    direct = arx(whole, na=na, nb=nb, nk=nk, detrend="mean")
    np.testing.assert_allclose(refitted.model.parameters, direct.parameters, rtol=1e-12)
    assert not np.allclose(kept.model.parameters, direct.parameters, rtol=1e-6)


def test_a_candidate_fits_on_the_training_part_and_refits_with_the_structure_it_chose():
    train, select = _record(6, 1200), _record(7, 600)
    whole = IdData(u=np.concatenate([train.u, select.u]), y=np.concatenate([train.y, select.y]), ts_s=0.01)
    narx_cand = candidates("narx")[0]
    chosen = narx_cand.fit_on(train, select, 20)  # its number of terms by the free run on `select`
    assert narx_cand.on_select and len(chosen.terms) == int(np.argmin(chosen.selection_rmse)) + 1
    final = narx_cand.refit_on(chosen, whole)
    assert final.terms == chosen.terms and not np.allclose(final.parameters, chosen.parameters, rtol=1e-6)
    arx_cand = candidates("arx", max_order=2)[-1]  # [2 2 1]: no choice on the selection part
    np.testing.assert_array_equal(arx_cand.refit_on(None, whole).parameters,
                                  arx(whole, na=2, nb=2, nk=1, detrend="mean").parameters)


def test_rank_orders_by_the_selection_score():
    train, select = _record(2, 1500), _record(3, 800)
    # max_order 2: an integrating model with three B coefficients could cancel its pole at
    # z = 1 by a zero there and represent this stable system exactly
    results = [search(s, train, select, n_init=20, max_order=2) for s in ("arx-integrator", "arx")]
    ranked = rank(results)
    assert [r.select_rmse for r in ranked] == sorted(r.select_rmse for r in results)
    assert ranked[0].structure == "arx"  # a stable system: the imposed integrator loses


def test_unknown_structure_is_named():
    with pytest.raises(ParameterError, match=r"structure must be one of 'arx', .*; got 'armax'"):
        candidates("armax")


def test_rank_structures_is_each_structures_search_ranked_with_its_fit():
    train, select = _record(4, 1200), _record(5, 600)
    ranking = rank_structures(train, select, structures=("arx-integrator", "arx"), max_order=2)
    alone = {s: search(s, train, select, n_init=20, max_order=2) for s in ("arx-integrator", "arx")}
    assert ranking.n_init == 20 and ranking.unit == "V" and "after its first 20 samples" in ranking.rule
    assert [(r.structure, r.label, r.select_rmse) for r in ranking.results] == [
        (r.structure, r.label, r.select_rmse) for r in rank(list(alone.values()))]
    assert ranking.best.structure == "arx"  # the stable system: the imposed integrator loses
    t = ranking.table()
    assert list(t["rank"]) == [1, 2] and list(t["structure"]) == [r.structure for r in ranking.results]
    assert list(t["validation_fit_percent"]) == [compare(r.model, select.u, select.y) for r in ranking.results]
    assert list(t.columns) == ["rank", "structure", "orders", "validation_rmse", "validation_fit_percent",
                               "fit_time_s", "search_time_s", "verdict"]


def test_rank_structures_takes_a_rig_log_and_names_bad_input():
    log = read_log(Path(__file__).parents[1] / "data" / "experiments" / "validation_0kg_horizontal_rig2.csv")
    ranking = rank_structures(log, log, structures=("arx",), max_order=1)
    assert ranking.unit == "mm" and ranking.n_init == 20 and ranking.best.label in ("[1 1 0]", "[1 1 1]")
    with pytest.raises(ParameterError, match=r"structures: 'armax' is not one of 'arx', "):
        rank_structures(log, log, structures=("arx", "armax"))
    with pytest.raises(ParameterError, match="structures must name at least one"):
        rank_structures(log, log, structures=())
    with pytest.raises(ParameterTypeError, match="select must be an IdData or a RunLog; got ndarray"):
        rank_structures(log, np.zeros(10))


def test_on_emps_the_imposed_integrator_simulates_at_least_as_well_as_plain_arx(benchmark_folder):
    # EMPS (a real positioning rig, 1 kHz): its position integrates its speed, so a model
    # with the integrator imposed must not lose to plain ARX on the selection part; the
    # least-squares integrating ARX (one-step error of the increments) does lose, which is
    # why arx-integrator refines it on the simulation error
    emps = benchmarksets.load("EMPS", benchmark_folder)
    train, select, n_init = emps.train, emps.select, emps.n_init
    plain = search("arx", train, select, n_init=n_init, max_order=3)
    by_label = {c.label: c for c in candidates("arx-integrator", max_order=3)}
    refined = by_label["[1 2 1]"].fit(train)
    least_squares = arx(train, na=1, nb=2, nk=1, integrator=True, detrend="mean")
    hammer = {c.label: c for c in candidates("hammerstein-integrator", max_order=1)}["[1 1 1]"].fit(train)
    scores = {name: simulation_rmse(m, select, n_init) for name, m in
              (("refined", refined), ("least squares", least_squares), ("hammerstein", hammer))}
    assert scores["refined"] <= plain.select_rmse, (scores, plain.label, plain.select_rmse)
    assert scores["hammerstein"] <= plain.select_rmse, (scores, plain.label, plain.select_rmse)
    assert scores["refined"] < scores["least squares"]
    # the refinement never leaves the estimation data's free run worse than its ARX start
    assert refined.estimation.fit_percent >= least_squares.estimation.fit_percent
    assert refined.model.integrator and np.isclose(np.polyval(refined.a[::-1], 1.0), 0.0)
