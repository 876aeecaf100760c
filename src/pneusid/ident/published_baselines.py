"""The published baselines' own ARX and polynomial-NARX procedure, replicated on a benchmark record.

A diagnostic of the record and the protocol, never used to choose a model:
:mod:`pneusid.ident.search` chooses, on the selection part. It answers "is a
gap to the published figure ours, or the data's?" by running the publication's
procedure itself on the data this project reads (Champneys, Beintema, Toth,
Schoukens, Rogers, "Baseline Results for Selected Nonlinear System
Identification Benchmarks", arXiv:2405.10779, 2024; their code
``run_models_AR.py`` in github MDCHAMP/nonlinear_baselines):

1. u and y standardised by the training part's mean and standard deviation;
2. the ARX on the lags their scan chose (stored with their results: on the
   cascaded tanks u(k) .. u(k-8), y(k-1) .. y(k-8)), least squares on the
   training part;
3. the polynomial NARX on those lags: the powers 1..order of every lagged
   signal, no cross terms and no constant, least squares on the training part,
   the order of least AIC of its free run on the selection part
   (``2 k + N log(RSS / (N - k))`` in the output's unit, the run started from
   the first max-lag measured outputs, N the samples after them; an order
   whose run diverges is skipped);
4. the test record's free run from its first max-lag outputs, RMSE over the
   samples after them.

Their basis multiplies the powers by a Legendre-like triangular matrix: the
same span, so the same least-squares fit; the monomials are used here. Their
least squares is a QR solve (``stable_least_squares``), kept here: on these
ill-conditioned regressions (lagged band-limited inputs) an SVD cut-off would
give another solution.

:func:`periodic_input` rebuilds a periodic multisine input from its designed
lines, the rest of its spectrum set to zero: the cascaded-tanks CSV rounds the
input to five significant digits, which leaves a white floor under the
multisine's lines; the publication read the full-precision MATLAB file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from pneusid import _validate as v
from pneusid.errors import ParameterError
from pneusid.ident.benchmarksets import BenchmarkSet
from pneusid.ident.iddata import IdData
from pneusid.ident.polynomial_narx import _free_run, _term_matrix
from pneusid.ident.validation import rmse_or_inf

__all__ = ["PUBLISHED_ORDERS", "PublishedReplication", "periodic_input", "replicate"]

#: The polynomial orders the publication searches (``np.arange(2, 7 + 1)``).
PUBLISHED_ORDERS = tuple(range(2, 8))


@dataclass(frozen=True, eq=False)
class PublishedReplication:
    """The publication's procedure run on one record (:func:`replicate`).

    Attributes
    ----------
    input_lags, output_lags : tuple of int
        The lags (u(k - i), y(k - j)).
    arx_parameters : ndarray
        The ARX coefficients on the standardised signals, those of y(k - j) first,
        then of u(k - i) (the layout of the publication's stored ``alpha``).
    arx_test_rmse : float
        Test free-run RMSE of that ARX, in the output's unit.
    order : int
        The polynomial order of least selection AIC (1 when every order's run diverged).
    aic_by_order : dict
        Selection AIC by polynomial order (the orders whose run diverged absent).
    test_rmse : float
        Test free-run RMSE of the chosen polynomial NARX.
    """

    input_lags: tuple[int, ...]
    output_lags: tuple[int, ...]
    arx_parameters: np.ndarray
    arx_test_rmse: float
    order: int
    aic_by_order: dict
    test_rmse: float


def periodic_input(u: np.ndarray, *, floor_factor: float = 10.0) -> np.ndarray:
    """A periodic input rebuilt from its spectral lines, the rest of its DFT set to zero.

    For a record holding a whole number of periods of a multisine, the designed
    lines stand decades above a floor left by noise or rounding; the lines kept
    are those whose DFT magnitude exceeds `floor_factor` times the median
    magnitude of the upper half of the spectrum (the floor).

    Parameters
    ----------
    u : array_like, shape (N,)
    floor_factor : float, keyword-only
        > 1.

    Returns
    -------
    ndarray, shape (N,)

    Raises
    ------
    ParameterError, ParameterTypeError
        `u` not a finite 1-D signal of at least 8 samples, or `floor_factor` <= 1.

    Examples
    --------
    Twelve lines of random phase, rounded to three decimals:

    >>> k, phase = np.arange(1024), np.random.default_rng(0).uniform(0, 2 * np.pi, 12)
    >>> exact = 3.0 + sum(0.2 * np.cos(2 * np.pi * (i + 1) * k / 1024 + p) for i, p in enumerate(phase))
    >>> rounded = np.round(exact, 3)
    >>> bool(np.std(periodic_input(rounded) - exact) < 0.3 * np.std(rounded - exact))
    True
    """
    u = v.signal(u, "u", min_samples=8)
    factor = v.real(floor_factor, "floor_factor", minimum=1.0, include_minimum=False)
    spectrum = np.fft.rfft(u)
    magnitude = np.abs(spectrum)
    floor = float(np.median(magnitude[magnitude.size // 2:]))
    return np.fft.irfft(np.where(magnitude > factor * floor, spectrum, 0.0), u.size)


def _codes(input_lags, output_lags, order: int) -> list[tuple[int, ...]]:
    """The additive basis as polynomial-NARX codes: y(k-j)^p is (1000 + j,) * p, u(k-i)^p is (2000 + i,) * p."""
    return ([(1000 + j,) * p for j in output_lags for p in range(1, order + 1)]
            + [(2000 + i,) * p for i in input_lags for p in range(1, order + 1)])


def _fit(codes, u: np.ndarray, y: np.ndarray, k0: int) -> np.ndarray:
    # their stable_least_squares: a QR solve (module docstring)
    q, r = np.linalg.qr(_term_matrix(codes, u, y, k0))
    return scipy.linalg.solve_triangular(r, q.T @ y[k0:])


def _free_run_error(codes, theta, u: np.ndarray, y: np.ndarray, k0: int, scale: float) -> np.ndarray:
    """Free-run error from the first `k0` outputs, samples k0.. end, in the output's unit."""
    with np.errstate(over="ignore", invalid="ignore"):
        return (y - _free_run(codes, theta, u, y, k0))[k0:] * scale


def _aic(e: np.ndarray, k: int) -> float:
    """Their AIC of a free run (``src/metrics.py``): 2 k + N log(RSS / (N - k)); inf for a diverged run."""
    with np.errstate(over="ignore", invalid="ignore"):
        rss = float(e @ e)
    if not math.isfinite(rss) or e.size <= k:
        return math.inf
    return 2 * k + e.size * math.log(rss / (e.size - k))


def replicate(record: BenchmarkSet, *, input_lags: tuple[int, ...], output_lags: tuple[int, ...],
              orders: tuple[int, ...] = PUBLISHED_ORDERS, rebuild_input: bool = False) -> PublishedReplication:
    """Run the publication's ARX and polynomial-NARX order choice on `record` (module docstring).

    Parameters
    ----------
    record : BenchmarkSet
    input_lags, output_lags : tuple of int, keyword-only
        The lags of u (each >= 0) and of y (each >= 1).
    orders : tuple of int, keyword-only
        Polynomial orders tried (each >= 2).
    rebuild_input : bool, keyword-only
        Every part's input through :func:`periodic_input` first.

    Returns
    -------
    PublishedReplication

    Raises
    ------
    ParameterError, ParameterTypeError
        A bad option (named).
    """
    v.instance(record, "record", BenchmarkSet)
    orders = tuple(v.integer(o, "orders", minimum=2) for o in orders)
    if not orders:
        raise ParameterError("orders must name at least one polynomial order (>= 2)")
    rebuild_input = v.flag(rebuild_input, "rebuild_input")
    input_lags = tuple(v.integer(i, "input_lags", minimum=0) for i in input_lags)
    output_lags = tuple(v.integer(j, "output_lags", minimum=1) for j in output_lags)
    if not input_lags or not output_lags:
        raise ParameterError("input_lags and output_lags must each hold at least one lag")

    parts = {}
    if rebuild_input:
        est_u = periodic_input(record.estimation.u)
        n_train = len(record.train)
        inputs = {"train": est_u[:n_train], "select": est_u[n_train:], "test": periodic_input(record.test.u)}
    else:
        inputs = {"train": record.train.u, "select": record.select.u, "test": record.test.u}
    train: IdData = record.train
    mu_u, sd_u, mu_y, sd_y = (float(np.mean(inputs["train"])), float(np.std(inputs["train"])),
                              float(np.mean(train.y)), float(np.std(train.y)))
    for name, data in (("train", record.train), ("select", record.select), ("test", record.test)):
        parts[name] = ((inputs[name] - mu_u) / sd_u, (data.y - mu_y) / sd_y)

    def scored(codes, k0):
        theta = _fit(codes, *parts["train"], k0)
        return theta, _aic(_free_run_error(codes, theta, *parts["select"], k0, sd_y), len(codes))

    k0 = max(max(input_lags), max(output_lags))
    arx_codes = _codes(input_lags, output_lags, 1)
    arx_theta = _fit(arx_codes, *parts["train"], k0)
    arx_test = rmse_or_inf(_free_run_error(arx_codes, arx_theta, *parts["test"], k0, sd_y))
    aic_by_order, best = {}, (math.inf, 1, arx_test)
    for order in orders:
        codes = _codes(input_lags, output_lags, order)
        theta, aic = scored(codes, k0)
        if not math.isfinite(aic):
            continue  # their search skips an order whose selection run holds nan or inf
        aic_by_order[order] = aic
        if aic < best[0]:
            best = (aic, order, rmse_or_inf(_free_run_error(codes, theta, *parts["test"], k0, sd_y)))
    return PublishedReplication(input_lags=input_lags, output_lags=output_lags,
                                arx_parameters=v.readonly(arx_theta), arx_test_rmse=arx_test,
                                order=best[1], aic_by_order=aic_by_order, test_rmse=best[2])
