"""Tests of pneusid.ident.search: the kept candidate is the least selection RMSE of the
grid (each score recomputed here), the test record plays no part, ranking, bad input."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

from pneusid.errors import ParameterError
from pneusid.ident.benchmarksets import simulation_rmse
from pneusid.ident.iddata import IdData
from pneusid.ident.search import candidates, rank, search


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
