"""The order search: every ARX structure of a grid from one QR (MATLAB
``arxstruc``), the choice among them (``selstruc``), and the input delay
(``delayest``).
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np
import pandas as pd
import scipy.linalg

from pneusid import _validate as v
from pneusid.errors import IdentificationError, ParameterError, ParameterTypeError
from pneusid.ident.data import as_pair, check_excitation, trend_of, validation_pair
from pneusid.ident.least_squares import increments, r_factor
from pneusid.ident.simulation import simulate_from_data
from pneusid.ident.validation import fit_percent

__all__ = ["arxstruc", "selstruc", "delayest"]


def _orders_range(values: Any, name: str, minimum: int) -> np.ndarray:
    if isinstance(values, numbers.Integral) and not isinstance(values, bool):
        values = [values]
    try:
        listed = list(values)
    except TypeError:
        raise ParameterTypeError(f"{name} must be an integer or a list of integers; got {v.describe(values)}") from None
    vals = [v.integer(x, name, minimum=minimum) for x in listed]
    if not vals:
        raise ParameterError(f"{name} must list at least one order")
    return np.array(sorted(set(vals)), dtype=int)


def arxstruc(u: Any, y: Any = None, *, na: Any = range(1, 11), nb: Any = range(1, 11),
             nk: Any = range(1, 6), validation: Any = None, detrend: str | None = None,
             integrator: bool = False, free_run: bool = True) -> pd.DataFrame:
    """Losses of every ARX structure in a grid (MATLAB ``arxstruc(ze, zv, NN)``).

    All structures are computed from one data matrix: the regressors for the
    largest lags and all delays, ``[Phi_max | y]`` with
    ``Phi_max = [-y(t-1..t-na_max), u(t-nk_min..t-nk_max-nb_max+1)]``, are formed and
    QR-factorised once per data set over the rows every structure shares. Each
    structure then selects its columns of that R factor, appends its own few
    leading rows (it keeps its own first row ``max(na, nk + nb - 1)``, so its
    estimate is exactly that of :func:`arx`) and re-triangularises the small
    matrix: at most (na_max + nk_max + nb_max) + n0_max rows, independent of N.
    This is QR "column selection" rather than Gram sub-selection + Cholesky: it
    does not square the condition number (a near-integrating rig makes the
    y-lag columns nearly collinear), and losses come from residual norms
    (``||R [-theta; 1]||``), free of the cancellation in ``y'y - theta' Phi' y``.

    Parameters
    ----------
    u, y : array_like, shape (N,), or a RunLog / IdData in `u`
        Estimation data.
    na, nb, nk : int or iterable of int, keyword-only
        The grid (default MATLAB's usual 1..10, 1..10, 1..5; nk may include 0,
        and with `integrator` na may too).
    validation : RunLog, IdData or (u, y) pair, keyword-only
        Validation data: losses and fits on it (else on the estimation data).
    detrend : {None, "mean", "linear"}, keyword-only
        The estimation data's trend, removed from both data sets (as :func:`arx`).
    integrator : bool, keyword-only
        The integrating ARX of :func:`arx`: every structure fits the increments
        (its na counts the poles of A_d); losses are those of the increments
        (= the position one-step errors), free-run fits are on positions.
    free_run : bool, keyword-only
        Also compute each structure's free-run fit on the validation data
        (``"data"`` initial conditions; one scipy lfilter per structure).

    Returns
    -------
    pandas.DataFrame
        One row per structure: ``na, nb, nk, n_parameters, loss_estimation,
        loss_validation, n_validation, prediction_fit_percent, fit_percent,
        parameters`` (theta as an array; NaN losses and None parameters where a
        structure's regression is rank-deficient).

    Examples
    --------
    >>> from pneusid.ident import simulate
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal(1000)
    >>> a, b = [1, -1.2, 0.5], [0, 0, 1.0, 0.4]
    >>> y = simulate(a, b, u) + simulate(a, [1.0], 0.1 * rng.standard_normal(1000))
    >>> tab = arxstruc(u, y, na=range(1, 4), nb=range(1, 4), nk=range(1, 4))
    >>> tuple(int(v) for v in selstruc(tab, "aic")[["na", "nb", "nk"]])
    (2, 2, 2)
    """
    eu, ey, _ = as_pair(u, y, "data")
    if validation is None:
        vu, vy = eu, ey
    else:
        vu, vy = validation_pair(validation, None)
    integrator = v.flag(integrator, "integrator")
    na_v = _orders_range(na, "na", 0 if integrator else 1)
    nb_v = _orders_range(nb, "nb", 1)
    nk_v = _orders_range(nk, "nk", 0)
    check_excitation(eu, ey, "data")
    check_excitation(vu, vy, "validation")
    trend = trend_of(eu, ey, detrend)
    eu, ey = trend.remove(eu, ey)
    vu, vy = trend.remove(vu, vy)
    shift = int(integrator)  # the increments need one more past sample
    et = increments(ey) if integrator else ey
    vt = increments(vy) if integrator else vy

    na_max, lag_min = int(na_v.max()), int(nk_v.min())
    lag_max = int(nk_v.max() + nb_v.max() - 1)
    n0_max = max(na_max + shift, lag_max)
    for name, n in (("data", ey.shape[0]), ("validation", vy.shape[0])):
        if n - n0_max <= na_max + int(nb_v.max()):
            raise IdentificationError(
                f"{name}: {n} samples are too few for the largest structure"
                f" (na={na_max}, nb={int(nb_v.max())}, nk={int(nk_v.max())})"
            )

    est = _SharedQR(eu, et, na_max, lag_min, lag_max, shift)
    val = est if validation is None else _SharedQR(vu, vt, na_max, lag_min, lag_max, shift)
    tol = max(ey.shape[0], 1) * np.finfo(float).eps

    v_spread = float(np.linalg.norm(vy - vy.mean()))
    n_lags = lag_max - lag_min + 1
    rows = []
    for ia in na_v:
        for ib in nb_v:
            for ik in nk_v:
                # columns of [Phi_max | y]: y lags 1..ia, u lags ik..ik+ib-1, then y
                cols = np.concatenate([np.arange(ia), na_max + ik - lag_min + np.arange(ib),
                                       [na_max + n_lags]]).astype(int)
                n0 = max(int(ia) + shift, int(ik + ib - 1))
                d = int(ia + ib)
                r = r_factor(np.asfortranarray(est.rows(n0, cols)))
                r11 = r[:d, :d]
                col = np.linalg.norm(r11, axis=0)
                sv = np.linalg.svd(r11 / np.where(col > 0, col, 1.0), compute_uv=False)
                if np.any(col == 0.0) or sv[-1] < tol * sv[0]:
                    rows.append((ia, ib, ik, d, np.nan, np.nan, np.nan, np.nan, np.nan, None))
                    continue
                theta = scipy.linalg.solve_triangular(r11, r[:d, d], check_finite=False)
                n_e = ey.shape[0] - n0
                loss_e = float(r[d, d] ** 2) / n_e if r.shape[0] > d else 0.0
                # validation residual norm: ||[Phi_v y_v] [-theta; 1]|| = ||R_v [-theta; 1]||
                sse_v = float(np.sum((val.rows(n0, cols) @ np.r_[-theta, 1.0]) ** 2))
                n_v = vy.shape[0] - n0
                loss_v = sse_v / n_v
                # one-step fit over the whole record, the first n0 samples being
                # the data themselves, exactly as predict() defines it
                pfit = 100.0 * (1.0 - math.sqrt(sse_v) / v_spread)
                fit = np.nan
                if free_run:
                    a_s = np.concatenate([[1.0], theta[:ia]])
                    if integrator:
                        a_s = np.convolve(a_s, [1.0, -1.0])
                    b_s = np.concatenate([np.zeros(ik), theta[ia:]])
                    with np.errstate(over="ignore", invalid="ignore"):
                        fit = fit_percent(vy, simulate_from_data(a_s, b_s, vu, vy))
                rows.append((ia, ib, ik, d, loss_e, loss_v, n_v, pfit, fit, theta))
    return pd.DataFrame(
        rows,
        columns=["na", "nb", "nk", "n_parameters", "loss_estimation", "loss_validation",
                 "n_validation", "prediction_fit_percent", "fit_percent", "parameters"],
    ).astype({"na": int, "nb": int, "nk": int, "n_parameters": int})


class _SharedQR:
    """One Householder QR of the max-lag augmented matrix [Phi_max | y], shared by
    every structure of a grid.

    ``Phi_max`` holds the lags 1..na_max of the target (y, or its increments)
    and u lags lag_min..lag_max over all rows (zero before the record start; a
    structure only reads rows t >= its own n0, where its columns are exact).
    Over the rows every structure shares (t >= n0_max), ``[Phi_max | y] = Q R``;
    a structure's own matrix over rows t >= n0 is then, up to the orthogonal Q,
    ``[R[:, cols]; leading rows n0..n0_max-1]`` -- at most (p + 1) + n0_max rows,
    so its R factor, estimate and residual norm come from a tiny QR, with no
    squared condition number and no cancellation in the loss (unlike
    Gram-matrix sub-selection).
    """

    def __init__(self, u: np.ndarray, y: np.ndarray, na_max: int, lag_min: int, lag_max: int,
                 shift: int = 0):
        n = y.shape[0]
        n_lags = lag_max - lag_min + 1
        p = na_max + n_lags
        aug = np.zeros((n, p + 1), order="F")
        for i in range(1, na_max + 1):
            aug[i:, i - 1] = -y[: n - i]
        for j, lag in enumerate(range(lag_min, lag_max + 1)):
            aug[lag:, na_max + j] = u[: n - lag]
        aug[:, p] = y
        m = max(na_max + shift, lag_max)
        self.head = np.ascontiguousarray(aug[:m])
        self.r_tail = r_factor(aug[m:])

    def rows(self, n0: int, cols: np.ndarray) -> np.ndarray:
        return np.vstack([self.r_tail[:, cols], self.head[n0:, cols]])


def selstruc(table: pd.DataFrame, rule: str = "aic") -> pd.Series:
    """Choose a structure from an :func:`arxstruc` table (MATLAB ``selstruc``).

    Rules (MATLAB ``selstruc`` doc; V the validation loss, d the number of
    parameters, N the number of validation errors):

    - ``"aic"``: minimise ``log(V (1 + 2d/N))``;
    - ``"mdl"``: minimise ``V (1 + d log(N) / N)`` (Rissanen's MDL);
    - ``"fit"``: maximise the free-run validation fit (``fit_percent``);
    - ``"loss"``: minimise V (MATLAB's ``selstruc(v, 0)``).

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`arxstruc`.
    rule : {"aic", "mdl", "fit", "loss"}

    Returns
    -------
    pandas.Series
        The chosen row, with the criterion value in ``criterion``.

    Examples
    --------
    >>> tab = pd.DataFrame({"na": [1, 2], "nb": [1, 1], "nk": [1, 1], "n_parameters": [2, 3],
    ...     "loss_validation": [1.0, 0.5], "n_validation": [100, 100], "fit_percent": [50.0, 70.0]})
    >>> int(selstruc(tab, "aic")["na"])
    2
    """
    if not isinstance(table, pd.DataFrame):
        raise ParameterTypeError(f"table must be a DataFrame from arxstruc; got {v.describe(table)}")
    need = {"na", "nb", "nk", "n_parameters", "loss_validation", "n_validation"}
    missing = need - set(table.columns)
    if missing:
        raise ParameterError(f"table lacks column(s) {sorted(missing)}; use arxstruc's output")
    v.choice(rule, "rule", ("aic", "mdl", "fit", "loss"))
    loss = table["loss_validation"].to_numpy(dtype=float)
    d = table["n_parameters"].to_numpy(dtype=float)
    n = table["n_validation"].to_numpy(dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        if rule == "aic":
            crit = np.log(loss * (1 + 2 * d / n))
        elif rule == "mdl":
            crit = loss * (1 + d * np.log(n) / n)
        elif rule == "loss":
            crit = loss
        else:  # "fit"
            if "fit_percent" not in table.columns:
                raise ParameterError("rule 'fit' needs the fit_percent column")
            crit = -table["fit_percent"].to_numpy(dtype=float)
    crit = np.where(np.isfinite(crit), crit, np.inf)
    if not np.isfinite(crit).any():
        raise IdentificationError("no structure in the table has a finite criterion")
    best = int(np.argmin(crit))
    row = table.iloc[best].copy()
    row["criterion"] = -crit[best] if rule == "fit" else crit[best]
    return row


def delayest(u: Any, y: Any = None, *, na: int = 2, nb: int = 2, nk: Any = range(0, 11),
             detrend: str | None = None, integrator: bool = False) -> int:
    """The input delay that best explains the data (MATLAB ``delayest(data, na, nb, nkmin, nkmax)``).

    Fits ARX(na, nb, nk) for every delay in `nk` (one shared QR, :func:`arxstruc`
    on the estimation data alone) and returns the delay of least loss, as MATLAB's
    ``delayest`` does.

    Parameters
    ----------
    u, y : array_like, shape (N,), or a RunLog / IdData in `u`
    na, nb : int, keyword-only
        The ARX orders tried (MATLAB's defaults 2 and 2).
    nk : iterable of int, keyword-only
        The delays tried (default 0..10).
    detrend : {None, "mean", "linear"}, keyword-only
    integrator : bool, keyword-only
        Fit the increments (the integrating ARX of :func:`arx`).

    Returns
    -------
    int

    Examples
    --------
    >>> from pneusid.ident import simulate
    >>> rng = np.random.default_rng(3)
    >>> u = rng.standard_normal(3000)
    >>> y = simulate([1.0, -0.7], [0, 0, 0, 0, 1.0], u) + 0.05 * rng.standard_normal(3000)
    >>> delayest(u, y)
    4
    """
    na = v.integer(na, "na", minimum=0 if integrator else 1)
    nb = v.integer(nb, "nb", minimum=1)
    table = arxstruc(u, y, na=[na], nb=[nb], nk=nk, detrend=detrend, integrator=integrator, free_run=False)
    return int(selstruc(table, "loss")["nk"])
