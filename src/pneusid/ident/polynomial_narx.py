"""Polynomial NARX models, structure chosen by sysidentpy's FROLS (we call it; we do not reimplement it).

::

    y(k) = F[y(k-1), ..., y(k-ylag), u(k-1), ..., u(k-xlag)] + e(k)

with F a polynomial of degree `degree` whose terms are chosen by the Forward
Regression Orthogonal Least Squares algorithm (Billings, "Nonlinear System
Identification", Wiley 2013, ch. 3; sysidentpy ``FROLS``), the number of terms by
its information criterion (AIC by default) or by the free-run simulation error
on validation data (``criterion="simulation"``), and the coefficients by least
squares. A polynomial term such as ``u(k-1) y(k-1)`` gives a speed that depends
on the position, which no linear model has. With ``nk=0`` the input terms start
at u(k) (a record whose output answers within the sample, as the Silverbox and
cascaded-tanks benchmarks do).

FROLS ranks terms by how much of the *one-step-ahead* error each removes, and on
oversampled data a model of least one-step error can simulate badly: the
number of terms that simulates best is only found by simulating. With
``criterion="simulation"`` FROLS ranks up to `max_terms` terms once, and the
model of the first k terms (least squares on them, exactly sysidentpy's FROLS
fit with ``n_terms=k``) is kept for the k whose free run on the validation data
has the least RMSE (Piroddi & Spinelli, Int. J. Control 76(17), 2003, on why
simulation error should choose the structure).

The regression is formed on u and y divided by their RMS (a cube of a level in
mV is 1e5 times the input in V: the columns of the term matrix would span
fifteen decades); the coefficients are then converted back to the measured
units exactly (a monomial's coefficient scales by ``s_y / (s_y^p s_u^q)``), so
the model and its terms are in the data's own units.

Figures are those of every structure (:func:`pneusid.ident.validation.figures_of`): the
free run is sysidentpy's own ``predict`` started from the first ``max_lag``
measured samples (the only initial condition a NARX has), the k-step fit its
``predict(steps_ahead=k)``. For design, a NARX has no polynomials; its
``model`` is its linearisation at the operating point (the estimation data's
mean input and output), labelled structure "narx", and the stability check of
the verdict judges that linearisation (stated so).
"""

from __future__ import annotations

import functools
import math
import re
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg

from pneusid import _validate as v
from pneusid.errors import IdentificationError, ParameterError, ParameterTypeError
from pneusid.ident.data import (check_figure_options, check_records, estimation_and_validation, is_iddata, is_runlog,
    model_units, trend_of)
from pneusid.ident.result import IdentifiedModel
from pneusid.ident.validation import DEFAULT_MAX_LAG, Figures, figures_of, rmse_or_inf
from pneusid.model import Offsets, PolynomialModel

__all__ = ["CRITERIA", "NarxResult", "narx"]

#: How the number of terms is chosen: sysidentpy's information criteria, or
#: ``"simulation"`` (the least free-run RMSE on the validation data).
CRITERIA = ("aic", "aicc", "bic", "fpe", "lilc", "simulation")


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
        u(k-j), 0 for none); with ``nk = 0`` the input sysidentpy sees is u
        advanced by one sample, so ``2000 + j`` is u(k-j+1).
    parameters : ndarray
        The coefficients, sysidentpy's ``theta``, in the order of `terms`.
    covariance : ndarray
        ``sigma^2 (Psi^T Psi)^-1``, Psi the matrix of the chosen terms.
    ylag, xlag, degree : int
    nk : int
        The input delay: 1, input terms u(k-1) ... u(k-xlag); 0, u(k) ... u(k-xlag+1).
    criterion : str
        What chose the number of terms (an information criterion or "simulation").
    selection_rmse : tuple of float
        With ``criterion="simulation"``: the validation free-run RMSE of the
        first 1, 2, ... ranked terms (inf for a free run that diverged); else empty.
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
    nk: int = 1
    selection_rmse: tuple[float, ...] = ()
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
        """The free run from the first ``max_lag`` measured outputs (a NARX's only initial
        condition; `initial` is accepted for the common interface): sysidentpy's ``predict``
        recursion compiled (:func:`_free_run`, held equal to it by a test), since every
        candidate of a search is scored by it; a diverging run ends in inf or nan."""
        return _free_run(self.codes, self.parameters, _input_of(u, self.nk), y, self.max_lag)

    def predict_deviations(self, u: np.ndarray, y: np.ndarray, k: int) -> np.ndarray:
        """sysidentpy's k-step-ahead prediction."""
        with warnings.catch_warnings(), np.errstate(over="ignore", invalid="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            out = self._estimator.predict(X=_input_of(u, self.nk).reshape(-1, 1), y=y.reshape(-1, 1),
                                          steps_ahead=int(k))
        return np.asarray(out, dtype=float).ravel()[: y.shape[0]]


def _input_of(u: np.ndarray, nk: int) -> np.ndarray:
    """The input sysidentpy sees: u itself (nk = 1), or u advanced by one sample (nk = 0).

    sysidentpy's input lags start at 1; feeding it x(k) = u(k+1) makes its
    x(k-1) the current input u(k). The last sample, whose successor is not
    recorded, repeats: it would only enter the prediction of y(N), past the record.
    """
    return u if nk == 1 else np.concatenate([u[1:], u[-1:]])


def _term_name(name: str, nk: int) -> str:
    """sysidentpy's name of a term, its input lags counted from u(k) when nk = 0."""
    if nk == 1:
        return name
    return re.sub(r"x1\(k-(\d+)\)", lambda m: "x1(k)" if m[1] == "1" else f"x1(k-{int(m[1]) - 1})", name)


def _powers(codes) -> tuple[np.ndarray, np.ndarray]:
    """How many y and u factors each term has (its degree in y and in u)."""
    p = np.array([sum(1 for c in t if 1000 <= int(c) < 2000) for t in codes], dtype=float)
    q = np.array([sum(1 for c in t if int(c) >= 2000) for t in codes], dtype=float)
    return p, q


def _factors(codes) -> tuple[np.ndarray, np.ndarray]:
    """Each term's factors for :func:`_free_run`: signal (0 none, 1 y, 2 u) and lag, shape (terms, degree)."""
    width = max((len(t) for t in codes), default=1)
    which = np.zeros((len(codes), width), dtype=np.int64)
    lag = np.zeros((len(codes), width), dtype=np.int64)
    for i, term in enumerate(codes):
        for j, c in enumerate(int(x) for x in term):
            if c:
                which[i, j], lag[i, j] = (1, c - 1000) if c < 2000 else (2, c - 2000)
    return which, lag


@functools.cache
def _free_run_kernel():
    """The free run of a polynomial NARX, compiled by numba (once per process, cached on disk).

    Written here rather than calling sysidentpy's ``predict``: the term-count
    search simulates every prefix of the ranked terms on the whole validation
    record, and sysidentpy's free run is a Python loop of NumPy calls
    (about 50 us a sample: 0.7 s on the 13 000 validation samples of the
    Silverbox benchmark, times 30 prefixes, times each candidate structure).
    Compiled, the same recursion takes well under a millisecond per thousand
    samples. A test checks it equals sysidentpy's ``predict``.
    """
    # numba: its compiler is loaded only when a term-count search first runs (start-up of the CLI)
    import numba

    @numba.njit(cache=True)
    def run(theta, which, lag, x, y, max_lag):  # pragma: no cover - compiled
        n = x.shape[0]
        out = np.empty(n)
        out[:max_lag] = y[:max_lag]
        for k in range(max_lag, n):
            s = 0.0
            for t in range(theta.shape[0]):
                v = theta[t]
                for j in range(which.shape[1]):
                    if which[t, j] == 1:
                        v *= out[k - lag[t, j]]
                    elif which[t, j] == 2:
                        v *= x[k - lag[t, j]]
                s += v
            out[k] = s
        return out

    return run


def _free_run(codes, theta: np.ndarray, x: np.ndarray, y: np.ndarray, max_lag: int) -> np.ndarray:
    """Free run of the NARX (`codes`, `theta`) on input `x` from the first `max_lag` outputs of `y`.

    The same recursion as sysidentpy's ``predict(X=x, y=y[:max_lag])``; a
    diverging run ends in inf or nan (no exception)."""
    which, lag = _factors(codes)
    with np.errstate(over="ignore", invalid="ignore"):
        return _free_run_kernel()(np.ascontiguousarray(theta, dtype=float), which, lag,
                                  np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(y, dtype=float),
                                  int(max_lag))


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


def _linearise(codes, theta: np.ndarray, u0: float, y0: float, ylag: int, xlag: int,
               nk: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """dF/dy(k-i) and dF/du(k-j) at y = y0, u = u0 as MATLAB-layout polynomials (a, b).

    With ``nk = 0`` the code ``2000 + j`` is u(k-j+1) (:func:`_input_of`), its
    coefficient ``b[j - 1]``."""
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
                b[code - 2000 - (1 - nk)] += c * rest
    return a, b


def narx(u: Any, y: Any = None, ts_s: Any = None, *, ylag: int = 2, xlag: int = 2, degree: int = 2, nk: int = 1,
         criterion: str = "aic", max_terms: int = 15, n_init: int | None = None,
         terms_from: NarxResult | None = None, detrend: str | None = None, validation: Any = None, split: float | None = None, prediction_horizon: int = 1,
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
    nk : {1, 0}, keyword-only
        Input delay: the input terms are u(k-nk) ... u(k-nk-xlag+1).
    criterion : {"aic", "aicc", "bic", "fpe", "lilc", "simulation"}, keyword-only
        sysidentpy's information criterion for the number of terms, or
        ``"simulation"``: the number of FROLS-ranked terms whose free run on the
        validation data (`validation` or `split`, required) has the least RMSE.
    max_terms : int, keyword-only
        Most terms the criterion is evaluated for (sysidentpy's ``n_info_values``).
    n_init : int, keyword-only, optional
        With ``criterion="simulation"``: validation samples not scored (the free
        run starts from the first ``max(ylag, xlag)`` measured outputs; default
        that many).
    terms_from : NarxResult, keyword-only, optional
        Keep that model's terms (and its lags, degree and input delay) and
        estimate only their coefficients on these data: the final estimate on
        the whole estimation record once the structure has been chosen.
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
        Bad options (named), or ``criterion="simulation"`` without validation data.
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
    if terms_from is not None:
        v.instance(terms_from, "terms_from", NarxResult)
        ylag, xlag, degree, nk, criterion = (terms_from.ylag, terms_from.xlag, terms_from.degree, terms_from.nk,
                                             terms_from.criterion)
    ylag = v.integer(ylag, "ylag", minimum=1)
    xlag = v.integer(xlag, "xlag", minimum=1)
    degree = v.integer(degree, "degree", minimum=1)
    nk = v.integer(nk, "nk", minimum=0, maximum=1)
    v.choice(criterion, "criterion", CRITERIA)
    max_terms = v.integer(max_terms, "max_terms", minimum=1)
    if n_init is not None:
        n_init = v.integer(n_init, "n_init", minimum=0)
    if criterion == "simulation" and val_pair is None and terms_from is None:
        raise ParameterError("criterion='simulation' chooses the number of terms by the free run on validation "
                             "data; pass validation= or split=")
    prediction_horizon, max_lag = check_figure_options(prediction_horizon, None, max_lag)
    check_records(data, val_pair)
    k0 = max(ylag, xlag)
    for name, n in (("data", data.u.shape[0]), ("validation", None if val_pair is None else val_pair[0].shape[0])):
        if n is not None and n - k0 <= 2 * max_terms:
            raise IdentificationError(f"{name}: {n} samples are too few for up to {max_terms} NARX terms")
    trend = trend_of(data.u, data.y, detrend)
    ud, yd = trend.remove(data.u, data.y)
    xd = _input_of(ud, nk)
    val_data = None if val_pair is None else trend.remove(*val_pair)

    # sysidentpy is heavy and only this estimator needs it (start-up of the CLI)
    from sysidentpy.basis_function import Polynomial
    from sysidentpy.model_structure_selection import FROLS
    from sysidentpy.parameter_estimation import LeastSquares
    from sysidentpy.utils.display_results import results

    # the regression in units of the signals' RMS (module docstring); theta converted back below
    su, sy = float(np.sqrt(np.mean(xd * xd))), float(np.sqrt(np.mean(yd * yd)))
    su, sy = (su if su > 0 else 1.0), (sy if sy > 0 else 1.0)
    n_candidates = math.comb(ylag + xlag + degree, degree)  # the constant and every product up to `degree`
    n_rank = min(max_terms, n_candidates)
    if terms_from is not None:  # one term is enough for sysidentpy to set the estimator up; the terms are replaced
        est = FROLS(order_selection=False, n_terms=1, ylag=ylag, xlag=xlag, estimator=LeastSquares(),
                    basis_function=Polynomial(degree=degree))
    elif criterion == "simulation":
        est = FROLS(order_selection=False, n_terms=n_rank, ylag=ylag, xlag=xlag, estimator=LeastSquares(),
                    basis_function=Polynomial(degree=degree))
    else:
        est = FROLS(order_selection=True, info_criteria=criterion, n_info_values=n_rank, ylag=ylag, xlag=xlag,
                    estimator=LeastSquares(), basis_function=Polynomial(degree=degree))
    with warnings.catch_warnings(), np.errstate(divide="ignore", invalid="ignore"):
        # sysidentpy evaluates log(0) for candidate term counts that fit exactly; it picks the finite minimum
        warnings.simplefilter("ignore", RuntimeWarning)
        if criterion == "simulation" or terms_from is not None:
            # its least squares on all the ranked terms (or on one) is discarded: the terms kept are refitted
            warnings.filterwarnings("ignore", message="Psi matrix might have linearly dependent rows")
        est.fit(X=(xd / su).reshape(-1, 1), y=(yd / sy).reshape(-1, 1))
    k0 = int(est.max_lag)
    scores: tuple[float, ...] = ()
    if terms_from is not None:
        fixed = np.asarray(terms_from._estimator.final_model).copy()
        psi_s = _term_matrix([tuple(int(c) for c in row) for row in fixed], xd / su, yd / sy, k0)
        est.final_model, est.n_terms = fixed, fixed.shape[0]
        est.theta = np.asarray(est.estimator.optimize(psi_s, (yd / sy)[k0:].reshape(-1, 1)), dtype=float)
        est.err = np.asarray(terms_from._estimator.err)[: fixed.shape[0]]  # the ranking's, shown by results()
    elif criterion == "simulation":
        est, scores = _by_simulation(est, xd / su, yd / sy, _input_of(val_data[0], nk) / su, val_data[1] / sy,
                                     k0 if n_init is None else max(n_init, k0), scale=sy)
    codes = tuple(tuple(int(c) for c in row) for row in np.asarray(est.final_model))
    p_y, q_u = _powers(codes)
    theta = np.asarray(est.theta, dtype=float).ravel() * sy / (sy**p_y * su**q_u)
    est.theta = theta.reshape(-1, 1)  # sysidentpy's own predict then runs in the measured units
    terms = tuple(_term_name(str(row[0]), nk) for row in results(est.final_model, est.theta, est.err, est.n_terms,
                                                                   err_precision=8, dtype="sci"))
    psi = _term_matrix(codes, xd, yd, k0)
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
    a, b = _linearise(codes, theta, u_op, y_op, ylag, xlag, nk)
    model = PolynomialModel(a, b, data.ts_s, structure="narx",
                            offsets=Offsets(trend.u_offset + u_op, trend.y_offset + y_op), **model_units(data))
    return NarxResult(
        model=model, terms=terms, codes=codes, parameters=theta, covariance=covariance, noise_variance=sigma2,
        ylag=ylag, xlag=xlag, degree=degree, nk=nk, criterion=criterion, operating_point=(u_op, y_op),
        selection_rmse=scores,
        trend=trend, validation_trend=trend if val_pair is not None else None, condition_number=cond,
        _estimator=est, estimation_deviations=(ud, yd), validation_deviations=val_data,
        figure_options=dict(prediction_horizon=prediction_horizon, max_lag=max_lag),
    )


def _by_simulation(est, x: np.ndarray, y: np.ndarray, x_val: np.ndarray, y_val: np.ndarray, n_init: int, *,
                   scale: float):
    """Keep the first k of FROLS's ranked terms, k of least validation free-run RMSE.

    `est` is a FROLS fitted with ``n_terms`` = the most terms; the model of its
    first k terms is sysidentpy's FROLS fit with ``n_terms=k`` (the forward
    selection is greedy: its first k picks do not depend on how many follow),
    its coefficients the least squares on those k columns.

    Returns
    -------
    est : FROLS
        With ``final_model``, ``theta``, ``n_terms`` and ``err`` of the kept k.
    scores : tuple of float
        RMSE of each k (in ``scale`` units of y: the measured units), inf where the run diverged.
    """
    ranked = np.asarray(est.final_model).copy()
    k0 = int(est.max_lag)
    codes = [tuple(int(c) for c in row) for row in ranked]
    psi = _term_matrix(codes, x, y, k0)
    target = y[k0:].reshape(-1, 1)
    # The least squares of every prefix from one QR of the ranked columns: the first k columns of Q R
    # are the first k terms, so theta_k = R[:k, :k]^-1 (Q^T y)[:k] -- the solution sysidentpy's
    # estimator gives (a test checks it), without its SVD rank check and a fresh solve per prefix
    # (on the Silverbox record those were a third of a candidate's fit).
    q, r = np.linalg.qr(psi)
    qty = q.T @ target[:, 0]
    tiny = np.finfo(float).eps * max(psi.shape) * abs(r[0, 0])
    scores, thetas = [], []
    for k in range(1, len(codes) + 1):
        if abs(r[k - 1, k - 1]) > tiny:
            theta = scipy.linalg.solve_triangular(r[:k, :k], qty[:k])
        else:  # a prefix whose last column depends on the others: sysidentpy's minimum-norm solution
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", message="Psi matrix might have linearly dependent rows")
                theta = np.asarray(est.estimator.optimize(psi[:, :k], target), dtype=float).ravel()
        scores.append(rmse_or_inf((y_val - _free_run(codes[:k], theta, x_val, y_val, k0))[n_init:]) * scale)
        thetas.append(theta)
    best = int(np.argmin(scores))
    est.final_model = ranked[: best + 1]
    est.theta = thetas[best].reshape(-1, 1)
    est.n_terms = best + 1
    est.err = np.asarray(est.err)[: best + 1]
    return est, tuple(scores)
