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

from pneusid.errors import IdentificationError
from pneusid.identify import (
    Figures,
    fit_percent,
    information_criteria,
    predict,
    resid,
    simulate,
)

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
           initial: str = "estimate", prediction_horizon: int = 1, max_lag: int = 25,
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
    model : ArxResult, ModelFile or (a, b)
        MATLAB-layout polynomials in ``z^-1``: ``a = [1, a1..]``, ``b = [0]*nk + [..]``.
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
    IdentificationError
        A malformed model, data of different lengths or too short, or an
        unknown detrend.
    TypeError
        A model without polynomials.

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
    a, b = _as_polynomials(model)
    uu, yy = _as_data(u, y)
    if detrend not in _DETRENDS:
        raise IdentificationError(f"detrend must be one of None, 'mean', 'linear'; got {detrend!r}")
    uu, yy = _detrended(uu, detrend), _detrended(yy, detrend)
    n0 = max(a.size - 1, b.size - 1)
    if yy.size <= n0 + 1:
        raise IdentificationError(f"data: {yy.size} samples are too few for a model of order {n0}")
    d = (a.size - 1 + int(np.count_nonzero(b))) if n_parameters is None else int(n_parameters)
    # One-step errors over the rows with a full past: the ARX predictor (Ljung eq. 3.31).
    e = yy[n0:] - predict(a, b, uu, yy, 1)[n0:]
    sim = simulate(a, b, uu, initial=initial, y=yy)
    pred = predict(a, b, uu, yy, prediction_horizon)
    return Figures(
        n_samples=int(yy.size),
        fit_percent=fit_percent(yy, sim),
        prediction_fit_percent=fit_percent(yy, pred),
        prediction_horizon=int(prediction_horizon),
        initial=initial,
        criteria=information_criteria(float(np.mean(e * e)), int(e.size), d),
        residual_test=resid(e, uu[n0:], max_lag=max_lag),
        simulated=sim,
        predicted=pred,
        residuals=e,
    )


def step_velocity(model: Any, *, ts_s: float, u_pwm: float = 255.0, duration_s: float = 2.0) -> StepVelocity:
    """Rod position and speed a model predicts for a command held from rest.

    Parameters
    ----------
    model : ArxResult, ModelFile or (a, b)
        MATLAB-layout polynomials, from PWM counts to mm.
    ts_s : float, keyword-only
        Sample time in s.
    u_pwm : float, keyword-only
        Held command in PWM counts (the paper quotes u = 255).
    duration_s : float, keyword-only
        Length of the run in s.

    Returns
    -------
    StepVelocity

    Raises
    ------
    IdentificationError
        Non-positive sample time or duration, or a malformed model.

    Examples
    --------
    >>> from pneusid.modelfile import PAPER_EQ1
    >>> r = step_velocity(PAPER_EQ1, ts_s=0.01, duration_s=1.4)
    >>> round(r.peak_velocity_mm_s, 1), round(r.final_velocity_mm_s, 1)
    (152.4, 129.9)
    """
    a, b = _as_polynomials(model)
    if not (np.isfinite(ts_s) and ts_s > 0):
        raise IdentificationError(f"ts_s must be a positive number of seconds; got {ts_s!r}")
    if not (np.isfinite(duration_s) and duration_s >= 2 * ts_s):
        raise IdentificationError(f"duration_s must cover at least two samples of {ts_s} s; got {duration_s!r}")
    n = int(round(duration_s / ts_s))
    x = simulate(a, b, np.full(n, float(u_pwm)))
    v = np.r_[0.0, np.diff(x) / ts_s]
    return StepVelocity(time_s=np.arange(n) * ts_s, position_mm=x, velocity_mm_s=v,
                        final_velocity_mm_s=float(v[-1]),
                        peak_velocity_mm_s=float(v[np.argmax(np.abs(v))]), u_pwm=float(u_pwm))


def _as_polynomials(model: Any) -> tuple[np.ndarray, np.ndarray]:
    if hasattr(model, "a") and hasattr(model, "b"):
        a, b = model.a, model.b
    elif isinstance(model, (tuple, list)) and len(model) == 2:
        a, b = model
    else:
        raise TypeError(f"model must be an ArxResult, a ModelFile or an (a, b) pair; got {type(model).__name__}")
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.ndim != 1 or a.size < 1 or a[0] != 1.0:
        raise IdentificationError(f"model a must be [1, a1, ...] (monic, powers of z^-1); got {a.tolist()}")
    if b.ndim != 1 or b.size < 1 or not np.all(np.isfinite(b)) or not np.all(np.isfinite(a)):
        raise IdentificationError(f"model b must be a finite 1-D array [0]*nk + [b1, ...]; got {b.tolist()}")
    return a, b


def _as_data(u: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
    if hasattr(u, "u_pwm") and hasattr(u, "position_mm"):
        if y is not None:
            raise TypeError("data: pass either a RunLog or (u, y), not both")
        return np.asarray(u.u_pwm, dtype=float), np.asarray(u.position_mm, dtype=float)
    if y is None:
        raise TypeError("data: y is missing (give u and y arrays, or a RunLog)")
    uu, yy = np.asarray(u, dtype=float), np.asarray(y, dtype=float)
    if uu.ndim != 1 or yy.ndim != 1 or uu.size != yy.size:
        raise IdentificationError(
            f"data: u and y must be 1-D of the same length; got shapes {uu.shape} and {yy.shape}"
        )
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
