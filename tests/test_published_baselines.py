"""Tests of pneusid.ident.published_baselines: the multisine input rebuilt from its lines (round trip
on a rounded multisine), the publication's procedure against the authors' own stored ARX on the
cascaded tanks (read from shared/, skipped with the reason where absent), bad options named."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pneusid.errors import ParameterError, ParameterTypeError
from pneusid.ident import benchmarksets, published_baselines

STORED = "cascaded_tanks_champneys_arx_result.json"


def _multisine(n: int = 1024, lines=range(1, 20), seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    return 3.0 + sum(0.3 * np.cos(2 * np.pi * line * k / n + rng.uniform(0, 2 * np.pi)) for line in lines)


def test_a_multisine_rounded_to_five_digits_is_rebuilt_closer_than_the_rounding():
    exact = _multisine()
    rounded = np.array([float(f"{x:.5g}") for x in exact])  # as the cascaded-tanks CSV stores it
    rebuilt = published_baselines.periodic_input(rounded)
    # the rounding is white over 512 lines; 19 are kept, so about sqrt(19 / 512) of it remains
    assert np.std(rebuilt - exact) < 0.3 * np.std(rounded - exact)
    # and an exact multisine comes back as it is
    np.testing.assert_allclose(published_baselines.periodic_input(exact), exact, atol=1e-12)


@pytest.fixture(scope="module")
def tanks_and_stored(benchmark_folder):
    path = benchmark_folder / STORED
    if not path.is_file():
        pytest.skip(f"{path} absent (the authors' stored ARX result)")
    stored = json.loads(path.read_text(encoding="utf-8"))
    return benchmarksets.load("cascaded tanks", benchmark_folder), stored


def test_on_the_rebuilt_tanks_input_the_procedure_gives_the_authors_own_arx_and_pnarx(tanks_and_stored):
    tanks, stored = tanks_and_stored
    lags = dict(input_lags=tuple(stored["lags_u"]), output_lags=tuple(stored["lags_y"]))
    r = published_baselines.replicate(tanks, rebuild_input=True, **lags)
    alpha = np.asarray(stored["alpha"])  # their coefficients, some 1e5 (lagged band-limited input)
    assert np.linalg.norm(r.arx_parameters - alpha) < 1e-3 * np.linalg.norm(alpha)
    assert r.arx_test_rmse == pytest.approx(stored["test_MPO_rmse_V"], abs=1e-3)
    published = benchmarksets.PUBLISHED["cascaded tanks"]["pNARX"]
    assert r.order == 3 and r.test_rmse == pytest.approx(published, abs=1e-3)  # the published table's pNARX
    # the CSV's rounded input gives another least-squares solution and worse test figures
    csv = published_baselines.replicate(tanks, **lags)
    assert np.linalg.norm(csv.arx_parameters - alpha) > 0.5 * np.linalg.norm(alpha)
    assert csv.arx_test_rmse > r.arx_test_rmse + 0.01 and csv.test_rmse > r.test_rmse + 0.01


def _simulated_record(seed: int = 0) -> benchmarksets.BenchmarkSet:
    """y(k) = 0.6 y(k-1) + 0.5 u(k) + 0.4 u(k)^3 + e: in the additive class from order 3."""
    from pneusid.ident.iddata import IdData

    rng = np.random.default_rng(seed)
    u = rng.uniform(-1.0, 1.0, 1600)
    y = np.zeros(u.size)
    for k in range(1, u.size):
        y[k] = 0.6 * y[k - 1] + 0.5 * u[k] + 0.4 * u[k] ** 3
    y = y + 0.01 * rng.standard_normal(u.size)
    part = lambda a, b: IdData(u=u[a:b], y=y[a:b], ts_s=1.0, input_unit="V", output_unit="V")
    return benchmarksets.BenchmarkSet(name="simulated", train=part(0, 700), select=part(700, 1000),
                                      test=part(1000, 1600), n_init=5, unit="V")


def test_a_system_in_the_additive_class_is_simulated_to_its_noise():
    r = published_baselines.replicate(_simulated_record(), input_lags=(0, 1), output_lags=(1,), orders=(2, 3, 4, 5))
    # an order that holds the cube (an even one also stands in for the constant the sample means leave)
    assert r.order >= 3 and set(r.aic_by_order) == {2, 3, 4, 5}
    assert r.test_rmse < 0.012  # the output noise is 0.01
    assert r.arx_test_rmse > 3 * r.test_rmse  # the cube of u is what the ARX misses


def test_bad_options_are_named():
    record = _simulated_record()
    lags = dict(input_lags=(0, 1), output_lags=(1, 2))
    with pytest.raises(ParameterError, match=r"floor_factor must be a finite number > 1"):
        published_baselines.periodic_input(_multisine(), floor_factor=1.0)
    with pytest.raises(ParameterError, match=r"u must be a 1-D signal"):
        published_baselines.periodic_input(np.zeros((8, 8)))
    with pytest.raises(ParameterTypeError, match=r"record must be"):
        published_baselines.replicate(record.train, **lags)
    with pytest.raises(ParameterError, match=r"orders must be an integer >= 2; got 1"):
        published_baselines.replicate(record, orders=(1, 2), **lags)
    with pytest.raises(ParameterError, match=r"orders must name at least one"):
        published_baselines.replicate(record, orders=(), **lags)
    with pytest.raises(ParameterError, match=r"output_lags must be an integer >= 1; got 0"):
        published_baselines.replicate(record, input_lags=(0,), output_lags=(0,))
    with pytest.raises(ParameterError, match=r"at least one lag"):
        published_baselines.replicate(record, input_lags=(), output_lags=(1,))
