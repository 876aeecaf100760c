"""Polynomial NARX models, structure chosen by sysidentpy's FROLS (we call it; we do not reimplement it).

::

    y(k) = F[y(k-1), ..., y(k-ylag), u(k-1), ..., u(k-xlag)] + e(k)

with F a polynomial of degree `degree` whose terms are chosen by the Forward
Regression Orthogonal Least Squares algorithm (Billings, "Nonlinear System
Identification", Wiley 2013, ch. 3; sysidentpy ``FROLS``), the number of terms by
its information criterion (AIC by default), and the coefficients by least
squares. A polynomial term such as ``u(k-1) y(k-1)`` gives a speed that depends
on the position, which no linear model has.

Figures are those of every structure (:func:`pneusid.ident.validation.figures_of`): the
free run is sysidentpy's own ``predict`` started from the first ``max_lag``
measured samples (the only initial condition a NARX has), the k-step fit its
``predict(steps_ahead=k)``. For design, a NARX has no polynomials; its
``model`` is its linearisation at the operating point (the estimation data's
mean input and output), labelled structure "narx", and the stability check of
the verdict judges that linearisation (stated so).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pneusid import _validate as v
from pneusid.errors import IdentificationError, ParameterTypeError
from pneusid.ident.data import (
    check_excitation,
    estimation_and_validation,
    is_iddata,
    is_runlog,
    model_units,
    trend_of,
)
from pneusid.ident.result import IdentifiedModel
from pneusid.ident.validation import DEFAULT_MAX_LAG, Figures, figures_of
from pneusid.model import Offsets, PolynomialModel

__all__ = ["CRITERIA", "NarxResult", "narx"]

#: sysidentpy's information criteria for the number of terms.
CRITERIA = ("aic", "aicc", "bic", "fpe", "lilc")


@dataclass(frozen=True, eq=False, kw_only=True)
class NarxResult(IdentifiedModel):
    """An estimated polynomial NARX model and its figures (returned by :func:`narx`).

    Attributes
    ----------
    model : pneusid.model.PolynomialModel
        The NARX linearised at ``operating_point`` (structure "narx"): what
        design tools can use; its ``offsets`` are the operating point in the
        measured units.
    terms : tuple of str
        The chosen terms in sysidentpy's notation (``y(k-1)``, ``x1(k-1)y(k-1)``, ...).
    codes : tuple of tuple of int
        sysidentpy's codes of the terms (``1000 + i`` for y(k-i), ``2000 + j`` for
        u(k-j), 0 for none).
    parameters : ndarray
        The coefficients, sysidentpy's ``theta``, in the order of `terms`.
    covariance : ndarray
        ``sigma^2 (Psi^T Psi)^-1``, Psi the matrix of the chosen terms.
    ylag, xlag, degree : int
    criterion : str
        The information criterion that chose the number of terms.
    operating_point : tuple of float
        (u, y) deviations at which `model` linearises the NARX (the
        estimation data's means after detrending).
    condition_number : float
        Of the column-scaled term matrix.
    """

    terms: tuple[str, ...]
    codes: tuple[tuple[int, ...], ...]
    ylag: int
    xlag: int
    degree: int
    criterion: str
    operating_point: tuple[float, float]
    _estimator: Any = field(default=None, repr=False, compare=False)

    @property
    def parameter_names(self) -> list[str]:
        """The terms (sysidentpy's notation)."""
        return list(self.terms)

    def deviations(self, u: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Measured ``(u, y)`` less the estimation trend: the NARX's own coordinates
        (its linearisation in ``model`` is about ``operating_point`` in them)."""
        return self.trend.remove(np.asarray(u, dtype=float), np.asarray(y, dtype=float))

    @property
    def max_lag(self) -> int:
        """Samples of measured output a free run starts from."""
        return int(self._estimator.max_lag)

    def figures_on(self, u: np.ndarray, y: np.ndarray, residuals: np.ndarray | None = None) -> Figures:
        k0 = self.max_lag
        horizon = self.figure_options["prediction_horizon"]
        sim = self.simulate_deviations(u, y)
        one = self.predict_deviations(u, y, 1)
        pred = one if horizon == 1 else self.predict_deviations(u, y, horizon)
        return figures_of(y, simulated=sim, predicted=pred, residuals=y[k0:] - one[k0:], residual_input=u[k0:],
                          n_parameters=self.n_parameters, prediction_horizon=horizon, initial="data",
                          max_lag=self.figure_options["max_lag"])

    def simulate_deviations(self, u: np.ndarray, y: np.ndarray, *, initial: str = "data") -> np.ndarray:
        """sysidentpy's free run, from the first ``max_lag`` measured outputs (a NARX's
        only initial condition; `initial` is accepted for the common interface)."""
        with warnings.catch_warnings(), np.errstate(over="ignore", invalid="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)  # a diverging free run is judged by its fit
            out = self._estimator.predict(X=u.reshape(-1, 1), y=y[: self.max_lag].reshape(-1, 1))
        return np.asarray(out, dtype=float).ravel()[: y.shape[0]]

    def predict_deviations(self, u: np.ndarray, y: np.ndarray, k: int) -> np.ndarray:
        """sysidentpy's k-step-ahead prediction."""
        with warnings.catch_warnings(), np.errstate(over="ignore", invalid="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            out = self._estimator.predict(X=u.reshape(-1, 1), y=y.reshape(-1, 1), steps_ahead=int(k))
        return np.asarray(out, dtype=float).ravel()[: y.shape[0]]


def _factor(code: int, u: np.ndarray, y: np.ndarray, k0: int) -> np.ndarray:
    """The lagged signal a sysidentpy code stands for, over the rows k >= k0."""
    n = y.shape[0]
    if code == 0:
        return np.ones(n - k0)
    signal, lag = (y, code - 1000) if code < 2000 else (u, code - 2000)
    return signal[k0 - lag:n - lag]


def _term_matrix(codes, u: np.ndarray, y: np.ndarray, k0: int) -> np.ndarray:
    """Psi: one column per term, the product of its factors (rows k >= k0).

    Built to compute the parameter covariance and the linearisation; the terms
    and their coefficients are sysidentpy's."""
    cols = []
    for term in codes:
        col = np.ones(y.shape[0] - k0)
        for code in term:
            col = col * _factor(int(code), u, y, k0)
        cols.append(col)
    return np.column_stack(cols)


def _linearise(codes, theta: np.ndarray, u0: float, y0: float, ylag: int, xlag: int) -> tuple[np.ndarray, np.ndarray]:
    """dF/dy(k-i) and dF/du(k-j) at y = y0, u = u0 as MATLAB-layout polynomials (a, b)."""
    a = np.zeros(ylag + 1)
    a[0] = 1.0
    b = np.zeros(xlag + 1)
    for term, c in zip(codes, theta):
        factors = [int(x) for x in term if int(x) != 0]
        for i, code in enumerate(factors):
            # d(product)/d(factor i) = the other factors, at the operating point
            rest = float(np.prod([y0 if f < 2000 else u0 for j, f in enumerate(factors) if j != i]))
            if code < 2000:
                a[code - 1000] -= c * rest  # A(q) = 1 - sum dF/dy(k-i) q^-i
            else:
                b[code - 2000] += c * rest
    return a, b


def narx(u: Any, y: Any = None, ts_s: Any = None, *, ylag: int = 2, xlag: int = 2, degree: int = 2,
         criterion: str = "aic", max_terms: int = 15, detrend: str | None = None, validation: Any = None,
         split: float | None = None, prediction_horizon: int = 1,
         max_lag: int = DEFAULT_MAX_LAG, ts: Any = None) -> NarxResult:
    """Estimate a polynomial NARX model with sysidentpy's FROLS.

    Parameters
    ----------
    u : array_like, shape (N,), RunLog or IdData
        Input, or a log / identification data (then `y` None).
    y : array_like, shape (N,)
    ts_s : float
        Sample time in s (from the log or IdData when given). ``ts=``, its old name, is still
        accepted (keyword-only, with a DeprecationWarning).
    ylag, xlag : int, keyword-only
        Largest output and input lags of the candidate terms (>= 1).
    degree : int, keyword-only
        Degree of the polynomial (>= 1; 1 is a linear ARX chosen term by term).
    criterion : {"aic", "aicc", "bic", "fpe", "lilc"}, keyword-only
        sysidentpy's information criterion for the number of terms.
    max_terms : int, keyword-only
        Most terms the criterion is evaluated for (sysidentpy's ``n_info_values``).
    detrend : {None, "mean", "linear"}, keyword-only
        The estimation data's trend, removed from both data sets.
    validation, split, prediction_horizon, max_lag : keyword-only
        As :func:`pneusid.ident.regression.arx`.

    Returns
    -------
    NarxResult

    Raises
    ------
    ParameterError, ParameterTypeError
        Bad options (named).
    IdentificationError
        Constant or too short data.

    Examples
    --------
    A speed that grows with the position (the term u(k-1) y(k-1)):

    >>> rng = np.random.default_rng(0)
    >>> u, e = rng.standard_normal(2000), 0.01 * rng.standard_normal(2000)
    >>> y = np.zeros(2000)
    >>> for k in range(1, 2000):
    ...     y[k] = 0.5 * y[k - 1] + 0.3 * u[k - 1] + 0.1 * u[k - 1] * y[k - 1] + e[k]
    >>> m = narx(u, y, 0.01, ylag=1, xlag=1, degree=2)
    >>> dict(zip(m.terms, np.round(m.parameters, 2).tolist()))
    {'x1(k-1)': 0.3, 'y(k-1)': 0.5, 'x1(k-1)y(k-1)': 0.1}
    """
    if (is_runlog(u) or is_iddata(u)) and y is not None and not hasattr(y, "__len__"):
        raise ParameterTypeError("narx(log, ts_s): with a RunLog or IdData pass the options by keyword")
    data, val_pair = estimation_and_validation(u, y, v.renamed(ts_s, "ts_s", ts, "ts"), validation, split)
    ylag = v.integer(ylag, "ylag", minimum=1)
    xlag = v.integer(xlag, "xlag", minimum=1)
    degree = v.integer(degree, "degree", minimum=1)
    v.choice(criterion, "criterion", CRITERIA)
    max_terms = v.integer(max_terms, "max_terms", minimum=1)
    prediction_horizon = v.integer(prediction_horizon, "prediction_horizon", minimum=1)
    max_lag = v.integer(max_lag, "max_lag", minimum=1)
    check_excitation(data.u, data.y, "data")
    if val_pair is not None:
        check_excitation(*val_pair, "validation")
    k0 = max(ylag, xlag)
    for name, n in (("data", data.u.shape[0]), ("validation", None if val_pair is None else val_pair[0].shape[0])):
        if n is not None and n - k0 <= 2 * max_terms:
            raise IdentificationError(f"{name}: {n} samples are too few for up to {max_terms} NARX terms")
    trend = trend_of(data.u, data.y, detrend)
    ud, yd = trend.remove(data.u, data.y)

    # sysidentpy is heavy and only this estimator needs it (start-up of the CLI)
    from sysidentpy.basis_function import Polynomial
    from sysidentpy.model_structure_selection import FROLS
    from sysidentpy.parameter_estimation import LeastSquares
    from sysidentpy.utils.display_results import results

    n_candidates = math.comb(ylag + xlag + degree, degree)  # the constant and every product up to `degree`
    est = FROLS(order_selection=True, info_criteria=criterion, n_info_values=min(max_terms, n_candidates),
                ylag=ylag, xlag=xlag,
                estimator=LeastSquares(), basis_function=Polynomial(degree=degree))
    with warnings.catch_warnings(), np.errstate(divide="ignore", invalid="ignore"):
        # sysidentpy evaluates log(0) for candidate term counts that fit exactly; it picks the finite minimum
        warnings.simplefilter("ignore", RuntimeWarning)
        est.fit(X=ud.reshape(-1, 1), y=yd.reshape(-1, 1))
    codes = tuple(tuple(int(c) for c in row) for row in np.asarray(est.final_model))
    theta = np.asarray(est.theta, dtype=float).ravel()
    terms = tuple(str(row[0]) for row in results(est.final_model, est.theta, est.err, est.n_terms,
                                                  err_precision=8, dtype="sci"))
    k0 = int(est.max_lag)
    psi = _term_matrix(codes, ud, yd, k0)
    e = yd[k0:] - psi @ theta
    d = theta.size
    sigma2 = float(e @ e) / max(e.size - d, 1)
    scale = np.linalg.norm(psi, axis=0)
    scale = np.where(scale > 0, scale, 1.0)
    _, sv, vt = np.linalg.svd(psi / scale, full_matrices=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    with np.errstate(divide="ignore"):
        covariance = sigma2 * ((vt.T / sv**2) @ vt) / np.outer(scale, scale)
    u_op, y_op = float(np.mean(ud)), float(np.mean(yd))
    a, b = _linearise(codes, theta, u_op, y_op, ylag, xlag)
    model = PolynomialModel(a, b, data.ts_s, structure="narx",
                            offsets=Offsets(trend.u_offset + u_op, trend.y_offset + y_op), **model_units(data))
    val_data = None if val_pair is None else trend.remove(*val_pair)
    return NarxResult(
        model=model, terms=terms, codes=codes, parameters=theta, covariance=covariance, noise_variance=sigma2,
        ylag=ylag, xlag=xlag, degree=degree, criterion=criterion, operating_point=(u_op, y_op),
        trend=trend, validation_trend=trend if val_pair is not None else None, condition_number=cond,
        _estimator=est, estimation_deviations=(ud, yd), validation_deviations=val_data,
        figure_options=dict(prediction_horizon=prediction_horizon, max_lag=max_lag),
    )
