"""SISO ARX identification with MATLAB System Identification Toolbox conventions.

The model structure is MATLAB's ``arx`` (doc page "arx — Estimate parameters of
ARX, ARIX, AR, or ARI model")::

    A(q) y(t) = B(q) u(t) + e(t)
    A(q) = 1 + a1 q^-1 + ... + a_na q^-na
    B(q) = b1 q^-nk + ... + b_nb q^-(nk+nb-1)

stored, as MATLAB stores them, as coefficient vectors in powers of ``q^-1``:
``a = [1, a1, ..., a_na]`` and ``b = [0]*nk + [b1, ..., b_nb]`` (``nk = 0``
allowed: a direct feedthrough b0).

Beside plain ARX, :func:`arx` fits two variants a rig needs (a cylinder's position
integrates the valve flow, and a log is taken about an operating point):

- **an integrating ARX** (``integrator=True``): a known pole at z = 1. The
  increments ``w(t) = y(t) - y(t-1)`` are fitted, ``A_d(q) w(t) = B(q) u(t) + e(t)``,
  and the model is reported in position form, ``a = conv(a_d, [1, -1])``, with
  every figure computed on positions. A cylinder's position integrates its
  speed, so its position model cannot then come out unstable (an unconstrained
  ARX puts that pole at 1.0002 or 0.9998, wherever the data's drift takes it).
- **an intercept** (``intercept=True``): a constant in the regression,
  ``A y = B u + c + e``, turned into the operating point it stands for
  (:class:`pneusid.model.Offsets`: ``y0 = c / A(1)``, or for an integrating
  model the input at which the output holds, ``u0 = -c / B(1)``).

The estimate is the least squares of :mod:`pneusid.ident.least_squares` (a
blocked Householder QR of ``[Phi | y]``); the data handling and trends are
:mod:`pneusid.ident.data`'s, the figures :mod:`pneusid.ident.validation`'s, the
order search :mod:`pneusid.ident.orders`'.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg

from pneusid import _validate as v
from pneusid.errors import IdentificationError, ParameterTypeError
from pneusid.ident.data import (check_excitation, check_figure_options, estimation_and_validation, is_iddata,
    is_runlog, model_units, trend_of)
from pneusid.ident.least_squares import first_row, increments, solve_regression
from pneusid.ident.result import IdentifiedModel
from pneusid.ident.simulation import one_step_errors, predict, simulate
from pneusid.ident.validation import DEFAULT_MAX_LAG, Figures, polynomial_figures
from pneusid.model import Offsets, PolynomialModel

__all__ = ["ArxResult", "arx"]


@dataclass(frozen=True, eq=False, kw_only=True)
class ArxResult(IdentifiedModel):
    """An estimated ARX model and its figures (returned by :func:`arx`).

    Attributes
    ----------
    model : pneusid.model.PolynomialModel
        The estimated model: MATLAB-layout polynomials in ``z^-1``
        (``a = [1, a1..ana]``, ``b = [0]*nk + [b1..bnb]``), sample time, units,
        the operating point (``offsets``) and, for the integrating ARX,
        ``integrator=True`` and ``structure="arx-integrator"``. ``a``, ``b``,
        ``ts_s``, ``poles``, ``free_poles``, ``zeros``, ``stable``, ``dc_gain``
        and :meth:`transfer_function` are its own.
    na, nb, nk : int
        The structure estimated. For the integrating ARX, ``na`` is the order of
        ``A_d`` (the free poles); the position model has ``na + 1`` poles.
    parameters : ndarray, shape (na + nb [+ 1],)
        ``theta = [a1..ana, b1..bnb]`` (``a`` of ``A_d`` for the integrating
        ARX), then the intercept ``c`` when estimated.
    covariance : ndarray, shape (d, d)
        ``sigma^2 (Phi^T Phi)^-1`` with ``sigma^2 = noise_variance``.
    noise_variance : float
        ``V N / (N - d)``, the unbiased residual variance (MATLAB's
        ``NoiseVariance`` for ``arx`` is this same bias-corrected value).
    trend, validation_trend : Trend
        See :class:`IdentifiedModel`.
    intercept : float or None
        The estimated constant ``c`` of ``A y = B u + c + e`` (None when not
        estimated); it is folded into ``model.offsets``.
    condition_number : float
        Of the column-scaled regression matrix (scaling-free: u in PWM counts
        and y in mm do not inflate it).
    estimation, validation : Figures, Figures or None
        Figures on the estimation data and (when given) on the validation data,
        computed on first access and then cached.
    """

    na: int
    nb: int
    nk: int
    intercept: float | None = None

    @property
    def _n0(self) -> int:
        """First sample with a full past in the position model."""
        return first_row(self.na + int(self.integrator), self.nb, self.nk)

    def figures_on(self, u: np.ndarray, y: np.ndarray, residuals: np.ndarray | None = None) -> Figures:
        return polynomial_figures(self.a, self.b, u, y, n0=self._n0, n_parameters=self.n_parameters,
                                  residuals=residuals, **self.figure_options)

    @property
    def parameter_names(self) -> list[str]:
        """Names of ``parameters`` in order (``a1..``, ``b1..``, then ``c``)."""
        names = [f"a{i}" for i in range(1, self.na + 1)] + [f"b{j}" for j in range(1, self.nb + 1)]
        return names + (["c"] if self.intercept is not None else [])

    @property
    def integrator_like_poles(self) -> np.ndarray:
        """Poles within 0.01 of z = 1 (a pneumatic position rig has one: the
        near-integrator of the paper's eq. (1), pole 0.9987)."""
        p = self.poles
        return p[np.abs(p - 1.0) < 1e-2]

    # -- what compare() needs --
    def simulate_deviations(self, u: np.ndarray, y: np.ndarray, *, initial: str = "estimate") -> np.ndarray:
        """Free-run output (deviations) for input deviations `u` (:func:`simulate`)."""
        return simulate(self.a, self.b, u, initial=initial, y=y)

    def predict_deviations(self, u: np.ndarray, y: np.ndarray, k: int) -> np.ndarray:
        """k-step prediction (deviations) (:func:`predict`)."""
        return predict(self.a, self.b, u, y, k)


def arx(u: Any, y: Any = None, na: Any = None, nb: Any = None, nk: Any = None,
        ts_s: Any = None, *, integrator: bool = False, intercept: bool = False,
        detrend: str | None = None, validation: Any = None,
        split: float | None = None, prediction_horizon: int = 1,
        initial: str = "estimate", max_lag: int = DEFAULT_MAX_LAG, ts: Any = None) -> ArxResult:
    """Estimate a SISO ARX model by least squares (MATLAB ``arx(data, [na nb nk])``).

    ``A(q) y(t) = B(q) u(t) + e(t)``, theta minimising ``sum e(t)^2`` over the rows
    ``t = max(na, nk + nb - 1) .. N-1`` (no pre-sample zero padding, like MATLAB's
    and sysidentpy's regressions). Solved by Householder QR of ``[Phi | y]``
    (blocked, see the module docstring); the covariance
    ``sigma^2 (Phi^T Phi)^-1 = sigma^2 R^-1 R^-T`` comes from the same triangular
    factor, with ``sigma^2 = V N / (N - d)`` (unbiased residual variance).

    With ``integrator=True`` the increments are fitted,
    ``A_d(q) (y(t) - y(t-1)) = B(q) u(t) + e(t)`` over the rows
    ``t = max(na + 1, nk + nb - 1) .. N-1``, and the model is returned in position
    form, ``a = conv(a_d, [1, -1])`` (a pole at exactly z = 1): its one-step errors
    are those of the increments, its free run is on positions.

    Parameters
    ----------
    u : array_like, shape (N,), RunLog or IdData
        Input (PWM counts for the rig), or a log from :func:`pneusid.logs.read_log`
        whose ``u_pwm`` and ``position_mm`` columns and ``ts_s`` are used, or an
        :class:`pneusid.ident.iddata.IdData` from any CSV (then leave `y` None and give
        the orders by keyword).
    y : array_like, shape (N,)
        Output (mm for the rig).
    na : int
        Number of poles, >= 1 (with `integrator`: of A_d, >= 0).
    nb : int
        Number of B coefficients, >= 1.
    nk : int
        Input delay in samples, >= 0 (0: a direct feedthrough b0, as MATLAB allows).
    ts_s : float
        Sample time in seconds (taken from the log for a RunLog or IdData). ``ts=``, its old name, is still
        accepted (keyword-only, with a DeprecationWarning).
    integrator : bool, keyword-only
        Impose a pole at z = 1 (fit the increments; structure "arx-integrator").
    intercept : bool, keyword-only
        Estimate a constant c in ``A y = B u + c + e``; it becomes the operating
        point ``model.offsets`` (``y0 = c / A(1)``; with `integrator`,
        ``u0 = -c / B(1)``, the input at which the output holds still).
    detrend : {None, "mean", "linear"}, keyword-only
        Remove the estimation data's mean or straight line from u and y first
        (MATLAB ``detrend``), keep it as ``trend`` and the operating point, and
        remove the *same* trend from the validation data.
    validation : RunLog, IdData or (u, y) pair, keyword-only
        Validation data; figures are computed on it too.
    split : float in (0, 1), keyword-only
        Instead of `validation`: estimate on the first `split` fraction of the
        data and validate on the rest.
    prediction_horizon : int, keyword-only
        k of the k-step prediction fit (MATLAB ``compare(data, sys, k)``).
    initial : {"estimate", "zero", "data"}, keyword-only
        Initial conditions of the free-run fit (see :func:`simulate`); MATLAB's
        ``compare`` default is ``"estimate"``.
    max_lag : int, keyword-only
        Lags of the residual tests (MATLAB ``resid`` default 25).

    Returns
    -------
    ArxResult
        Figures (``estimation``, ``validation``) and ``verdict`` are computed on
        first access.

    Raises
    ------
    ParameterError
        u and y of different lengths; orders out of range; NaN/inf in the
        data; a bad option (:mod:`pneusid._validate`, naming the argument).
    ParameterTypeError
        Non-numeric data or options (``na="3"``), missing ts_s or y.
    IdentificationError
        What the data cannot support: too few samples (N - n0 <= d),
        constant input or output, rank-deficient regression (input not
        persistently exciting), an intercept that stands for no offset
        (B(1) = 0 with an integrator).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal(2000)
    >>> y = simulate([1.0, -0.9], [0.0, 0.5], u)
    >>> m = arx(u, y, 1, 1, 1, 0.01)
    >>> np.round(m.a, 6), np.round(m.b, 6)
    (array([ 1. , -0.9]), array([0. , 0.5]))
    >>> m.stable, round(m.dc_gain, 6)
    (True, 5.0)

    A known integrator: the increments of ``y`` obey ``w = 0.5 w(t-1) + 0.2 u(t-1)``.

    >>> yi = np.cumsum(simulate([1.0, -0.5], [0.0, 0.2], u))
    >>> mi = arx(u, yi, 1, 1, 1, 0.01, integrator=True)
    >>> mi.structure, np.round(mi.a, 6).tolist(), mi.model.integrator
    ('arx-integrator', [1.0, -1.5, 0.5], True)
    """
    if (is_runlog(u) or is_iddata(u)) and y is not None and not hasattr(y, "__len__"):
        raise ParameterTypeError("arx(log, ...): with a RunLog or IdData pass na, nb, nk by keyword")
    data, val_pair = estimation_and_validation(u, y, v.renamed(ts_s, "ts_s", ts, "ts"), validation, split)
    if na is None or nb is None or nk is None:
        raise ParameterTypeError(f"arx needs na, nb and nk; got na={na!r}, nb={nb!r}, nk={nk!r}")
    integrator = v.flag(integrator, "integrator")
    intercept = v.flag(intercept, "intercept")
    na = v.integer(na, "na", minimum=0 if integrator else 1)
    nb = v.integer(nb, "nb", minimum=1)
    nk = v.integer(nk, "nk", minimum=0)
    prediction_horizon, max_lag = check_figure_options(prediction_horizon, initial, max_lag)
    uu, yy = data.u, data.y

    orders = f"na={na}, nb={nb}, nk={nk}" + (" with an integrator" if integrator else "")
    n0 = first_row(na + int(integrator), nb, nk)
    d = na + nb + int(intercept)
    for name, n in (("data", uu.shape[0]), ("validation", None if val_pair is None else val_pair[0].shape[0])):
        if n is not None and n - n0 <= d:
            raise IdentificationError(
                f"{'too few samples' if name == 'data' else 'validation data has too few samples'} for "
                f"{orders}: N={n} gives {max(n - n0, 0)} regression rows for {d} parameters (need more than {d})"
            )
    check_excitation(uu, yy, "data")
    if val_pair is not None:
        check_excitation(*val_pair, "validation")
    trend = trend_of(uu, yy, detrend)
    ud, yd = trend.remove(uu, yy)

    target = increments(yd) if integrator else yd
    theta, r11, cond = solve_regression(ud, target, na, nb, nk, "data", orders, n0=n0, intercept=intercept)
    a = np.concatenate([[1.0], theta[:na]])
    b = np.concatenate([np.zeros(nk), theta[na:na + nb]])
    du = dy = 0.0
    c = float(theta[-1]) if intercept else None
    if c is not None:
        if integrator:  # A_d w = B (u - u0): c = -B(1) u0
            b1 = float(np.sum(b))
            if b1 == 0.0:
                raise IdentificationError("intercept with an integrator: B(1) = 0, so c stands for no input offset")
            du = -c / b1
        else:  # A (y - y0) = B u: c = A(1) y0
            a1 = float(np.sum(a))
            if abs(a1) <= 1e-12 * float(np.sum(np.abs(a))):
                raise IdentificationError(
                    "intercept: A(1) = 0 (a pole at z = 1), so the constant is a drift, not an offset; "
                    "fit the increments (integrator=True) instead"
                )
            dy = c / a1
    if integrator:
        a = np.convolve(a, [1.0, -1.0])
    ud, yd = ud - du, yd - dy
    e = one_step_errors(a, b, ud, yd, n0)  # = the regression's residuals (with the intercept folded in)
    n_rows = yd.shape[0] - n0
    noise_variance = float(e @ e) / (n_rows - d)
    r_inv = scipy.linalg.solve_triangular(r11, np.eye(d))
    covariance = noise_variance * (r_inv @ r_inv.T)

    val_data = None
    if val_pair is not None:
        vu, vy = trend.remove(*val_pair)
        val_data = (vu - du, vy - dy)
    model = PolynomialModel(
        a, b, data.ts_s, structure="arx-integrator" if integrator else "arx",
        offsets=Offsets(trend.u_offset + du, trend.y_offset + dy), integrator=integrator, **model_units(data),
    )
    return ArxResult(
        model=model, na=na, nb=nb, nk=nk,
        parameters=theta, covariance=covariance, noise_variance=noise_variance,
        trend=trend, validation_trend=trend if val_pair is not None else None,
        intercept=c, condition_number=cond,
        estimation_deviations=(ud, yd, e), validation_deviations=val_data,
        figure_options=dict(prediction_horizon=prediction_horizon, initial=initial, max_lag=max_lag),
    )
