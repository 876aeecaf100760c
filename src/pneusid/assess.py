"""Judge any ARX-layout model on a data set, not only one :func:`pneusid.identify.arx` fitted.

:func:`pneusid.identify.compare` and an :class:`~pneusid.identify.ArxResult`'s
figures cover a model estimated here. To set a model from elsewhere -- the
paper's eq. (1) (:data:`pneusid.modelfile.PAPER_EQ1`), or a model file read back
-- beside it on the same validation run, :func:`assess` computes the same
MATLAB figures (``compare`` fit, loss, FPE, AIC, ``resid``) from the public
functions of :mod:`pneusid.identify`, and :func:`step_velocity` gives the rod
speed a model predicts for a held command (the paper: about 150 mm/s at u = 255).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from pneusid import _validate as v
from pneusid.constants import PWM_LIMIT
from pneusid.errors import ParameterError, ParameterTypeError
from pneusid.identify import (
    DEFAULT_MAX_LAG,
    Figures,
    fit_percent,
    information_criteria,
    predict,
    resid,
    simulate,
)
from pneusid.model import as_model

__all__ = ["StepVelocity", "assess", "step_velocity"]

_DETRENDS = (None, "none", "mean", "linear")


@dataclass(frozen=True, eq=False)
class StepVelocity:
    """Position and speed of a model held at a constant command from rest.

    Attributes
    ----------
    time_s : ndarray, shape (N,)
        ``arange(N) * ts_s``.
    position_mm : ndarray, shape (N,)
        Model output (deviation from the start position) in mm.
    velocity_mm_s : ndarray, shape (N,)
        ``diff(position) / ts_s``, with the first sample 0 (at rest).
    final_velocity_mm_s : float
        The speed at the last sample.
    peak_velocity_mm_s : float
        The largest speed magnitude over the run (eq. (1)'s near-integrator,
        pole 0.9987, lets the speed peak then slowly decay).
    u_pwm : float
        The held command in PWM counts.
    """

    time_s: np.ndarray
    position_mm: np.ndarray
    velocity_mm_s: np.ndarray
    final_velocity_mm_s: float
    peak_velocity_mm_s: float
    u_pwm: float


def assess(model: Any, u: Any, y: Any = None, *, detrend: str | None = None,
           initial: str = "estimate", prediction_horizon: int = 1, max_lag: int = DEFAULT_MAX_LAG,
           n_parameters: int | None = None) -> Figures:
    """MATLAB validation figures of a fixed ARX-layout model on one data set.

    The same definitions as :class:`pneusid.identify.Figures` of an estimated
    model: free-run fit (MATLAB ``compare``, NRMSE with initial conditions
    `initial`), k-step prediction fit, loss ``V = mean(e^2)`` of the one-step
    errors over the rows ``t >= max(na, len(b) - 1)``, FPE and AIC from V
    (:func:`pneusid.identify.information_criteria`, MATLAB ``fpe``/``aic``),
    and the ``resid`` whiteness/independence tests (99 % bands).

    Parameters
    ----------
    model : PolynomialModel, ArxResult, ModelFile, control.TransferFunction or StateSpace
        Any model :func:`pneusid.model.as_model` accepts (MATLAB-layout
        polynomials in ``z^-1``: ``a = [1, a1..]``, ``b = [0]*nk + [..]``).
    u : array_like, shape (N,), or RunLog
        Input (PWM counts), or a log whose ``u_pwm``/``position_mm`` are used.
    y : array_like, shape (N,), optional
        Output (mm) when `u` is an array.
    detrend : {None, "mean", "linear"}, keyword-only
        Remove this data set's own trend first (as :func:`pneusid.identify.arx`
        does to validation data).
    initial : {"estimate", "zero", "data"}, keyword-only
        Initial conditions of the free run (:func:`pneusid.identify.simulate`).
    prediction_horizon : int, keyword-only
        k of the k-step prediction fit.
    max_lag : int, keyword-only
        Lags of the residual tests.
    n_parameters : int, keyword-only, optional
        d in FPE/AIC; default the number of free coefficients,
        ``len(a) - 1 + count_nonzero(b)``.

    Returns
    -------
    pneusid.identify.Figures

    Raises
    ------
    ParameterError
        Data of different lengths, too short or not finite, an unknown
        detrend, or a bad option.
    ParameterTypeError
        A model of no accepted type, non-numeric data or options.

    Examples
    --------
    Data simulated from eq. (1) itself fit it perfectly:

    >>> from pneusid.modelfile import PAPER_EQ1
    >>> u = np.repeat([255.0, 0.0, -255.0, 0.0] * 5, 20)
    >>> y = simulate(PAPER_EQ1.a, PAPER_EQ1.b, u)
    >>> f = assess(PAPER_EQ1, u, y)
    >>> round(f.fit_percent, 6), f.criteria.loss < 1e-20, f.criteria.n_parameters
    (100.0, True, 6)
    """
    m = as_model(model)
    a, b = m.a, m.b
    uu, yy = _as_data(u, y)
    v.choice(detrend, "detrend", _DETRENDS)
    prediction_horizon = v.integer(prediction_horizon, "prediction_horizon", minimum=1)
    max_lag = v.integer(max_lag, "max_lag", minimum=1)
    uu, yy = _detrended(uu, detrend), _detrended(yy, detrend)
    n0 = m.order
    if yy.size <= n0 + 1:
        raise ParameterError(f"data: {yy.size} samples are too few for a model of order {n0}")
    d = (m.na + int(np.count_nonzero(b))) if n_parameters is None else v.integer(
        n_parameters, "n_parameters", minimum=0)
    # One-step errors over the rows with a full past: the ARX predictor (Ljung eq. 3.31).
    e = yy[n0:] - predict(a, b, uu, yy, 1)[n0:]
    sim = simulate(a, b, uu, initial=initial, y=yy)
    pred = predict(a, b, uu, yy, prediction_horizon)
    return Figures(
        n_samples=int(yy.size),
        fit_percent=fit_percent(yy, sim),
        prediction_fit_percent=fit_percent(yy, pred),
        prediction_horizon=prediction_horizon,
        initial=initial,
        criteria=information_criteria(float(np.mean(e * e)), int(e.size), d),
        residual_test=resid(e, uu[n0:], max_lag=max_lag),
        simulated=sim,
        predicted=pred,
        residuals=e,
    )


def step_velocity(model: Any, *, ts_s: float | None = None, u_pwm: float = PWM_LIMIT,
                  duration_s: float = 2.0) -> StepVelocity:
    """Rod position and speed a model predicts for a command held from rest.

    Parameters
    ----------
    model : PolynomialModel, ArxResult, ModelFile, control.TransferFunction or StateSpace
        From PWM counts to mm (:func:`pneusid.model.as_model`).
    ts_s : float, keyword-only, optional
        Sample time in s; default (and, if given, it must equal) the model's.
    u_pwm : float, keyword-only
        Held command in PWM counts (the paper quotes u = 255).
    duration_s : float, keyword-only
        Length of the run in s.

    Returns
    -------
    StepVelocity

    Raises
    ------
    ParameterError
        A sample time other than the model's, or a duration shorter than two samples.
    ParameterTypeError
        A model of no accepted type, or a non-numeric option.

    Examples
    --------
    >>> from pneusid.modelfile import PAPER_EQ1
    >>> r = step_velocity(PAPER_EQ1, duration_s=1.4)
    >>> round(r.peak_velocity_mm_s, 1), round(r.final_velocity_mm_s, 1)
    (152.4, 129.9)
    """
    m = as_model(model)
    if ts_s is not None and v.positive(ts_s, "ts_s") != m.ts_s:
        raise ParameterError(f"ts_s = {ts_s!r} s differs from the model's sample time {m.ts_s!r} s")
    ts_s = m.ts_s
    u_pwm = v.real(u_pwm, "u_pwm")
    duration_s = v.real(duration_s, "duration_s", minimum=2 * ts_s)
    n = int(round(duration_s / ts_s))
    x = simulate(m.a, m.b, np.full(n, u_pwm))
    speed = np.r_[0.0, np.diff(x) / ts_s]
    return StepVelocity(time_s=np.arange(n) * ts_s, position_mm=x, velocity_mm_s=speed,
                        final_velocity_mm_s=float(speed[-1]),
                        peak_velocity_mm_s=float(speed[np.argmax(np.abs(speed))]), u_pwm=u_pwm)


def _as_data(u: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
    if hasattr(u, "u_pwm") and hasattr(u, "position_mm"):  # a pneusid.logs.RunLog
        if y is not None:
            raise ParameterTypeError("data: pass either a RunLog or (u, y), not both")
        return v.signal(u.u_pwm, "u_pwm"), v.signal(u.position_mm, "position_mm")
    if y is None:
        raise ParameterTypeError("data: y is missing (give u and y arrays, or a RunLog)")
    uu, yy = v.signal(u, "u"), v.signal(y, "y")
    if uu.size != yy.size:
        raise ParameterError(f"data: u and y must have the same length; got {uu.size} and {yy.size}")
    return uu, yy


def _detrended(s: np.ndarray, kind: str | None) -> np.ndarray:
    # The same trends as pneusid.identify.arx (MATLAB detrend): mean or least-squares line.
    if kind in (None, "none"):
        return s
    if kind == "mean":
        return s - s.mean()
    k = np.arange(s.size, dtype=float)
    slope, offset = np.polyfit(k, s, 1)
    return s - (offset + slope * k)
