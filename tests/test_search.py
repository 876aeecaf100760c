"""Tests of pneusid.ident.search: the kept candidate is the least selection RMSE of the
grid (each score recomputed here), the test record plays no part, ranking (of several
structures on the same data, as ``--structure all``, notebook 02 and the report show it), bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.signal

from pneusid.errors import ParameterError, ParameterTypeError
from pneusid.ident.benchmarksets import simulation_rmse
from pneusid.ident.iddata import IdData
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
