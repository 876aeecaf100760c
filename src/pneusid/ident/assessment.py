"""Judge any stored model on a data set, not only one the workbench just fitted.

:func:`pneusid.ident.result.compare` and an :class:`~pneusid.ident.regression.ArxResult`'s
figures cover a model estimated here. To set a model from elsewhere -- the
paper's eq. (1) (:data:`pneusid.ident.modelfile.PAPER_EQ1`), or a model file read back
-- beside it on the same validation run, :func:`assess` computes the same
MATLAB figures (``compare`` fit, loss, FPE, AIC, ``resid``) with the functions
every estimated model's figures use (:mod:`pneusid.ident.validation`,
:mod:`pneusid.ident.simulation`), and :func:`step_velocity` gives the rod
speed a model predicts for a held command (the paper: about 150 mm/s at u = 255).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from pneusid import _validate as v
from pneusid.constants import PWM_LIMIT
from pneusid.errors import ParameterError
from pneusid.ident.data import DETREND_KINDS, as_pair, check_figure_options, remove_trend
from pneusid.ident.result import IdentifiedModel
from pneusid.ident.simulation import simulate
from pneusid.ident.validation import DEFAULT_MAX_LAG, Figures, polynomial_figures
from pneusid.model import as_model

__all__ = ["StepVelocity", "assess", "step_velocity"]

_DETRENDS = DETREND_KINDS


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
    """MATLAB validation figures of a fixed model on one data set.

    The same definitions as the :class:`pneusid.ident.validation.Figures` of an
    estimated model (:func:`pneusid.ident.validation.polynomial_figures` computes both):
    free-run fit (MATLAB ``compare``, NRMSE with initial conditions `initial`),
    k-step prediction fit, loss ``V = mean(e^2)`` of the one-step errors over
    the rows ``t >= max(na, len(b) - 1)``, FPE and AIC from V
    (:func:`pneusid.ident.validation.information_criteria`, MATLAB ``fpe``/``aic``),
    and the ``resid`` whiteness/independence tests (99 % bands). What the model
    carries is used: its operating point (``offsets``: the data are taken as
    deviations ``u - u0``, ``y - y0``), its Hammerstein input map, its noise
    model (an output-error model predicts by its free run).

    Parameters
    ----------
    model : PolynomialModel, an identification result, ModelFile, control.TransferFunction or StateSpace
        Any model :func:`pneusid.model.as_model` accepts. An identification
        result (:class:`pneusid.ident.regression.ArxResult`, ...) brings its data to
        deviations with its own estimation trend.
    u : array_like, shape (N,), RunLog or IdData
        Input (PWM counts), or a log whose ``u_pwm``/``position_mm`` are used.
    y : array_like, shape (N,), optional
        Output (mm) when `u` is an array.
    detrend : {None, "mean", "linear"}, keyword-only
        Also remove this data set's own trend (for a model that carries no
        operating point, such as the paper's eq. (1), on data about another one).
    initial : {"estimate", "zero", "data"}, keyword-only
        Initial conditions of the free run (:func:`pneusid.ident.simulation.simulate`).
    prediction_horizon : int, keyword-only
        k of the k-step prediction fit.
    max_lag : int, keyword-only
        Lags of the residual tests.
    n_parameters : int, keyword-only, optional
        d in FPE/AIC; default the number of free coefficients,
        ``len(a) - 1 + count_nonzero(b)`` (less an imposed integrator's pole).

    Returns
    -------
    pneusid.ident.validation.Figures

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

    >>> from pneusid.ident.modelfile import PAPER_EQ1
    >>> u = np.repeat([255.0, 0.0, -255.0, 0.0] * 5, 20)
    >>> y = simulate(PAPER_EQ1.a, PAPER_EQ1.b, u)
    >>> f = assess(PAPER_EQ1, u, y)
    >>> round(f.fit_percent, 6), f.criteria.loss < 1e-20, f.criteria.n_parameters
    (100.0, True, 6)
    """
    m = as_model(model)
    uu, yy = _as_data(u, y)
    v.choice(detrend, "detrend", _DETRENDS)
    prediction_horizon, max_lag = check_figure_options(prediction_horizon, initial, max_lag)
    if isinstance(model, IdentifiedModel):
        uu, yy = model.deviations(uu, yy)
    else:
        uu, yy = m.offsets.remove(uu, yy)
    if detrend not in (None, "none"):
        uu, yy, _ = remove_trend(uu, yy, detrend)
    n0 = m.order
    if yy.size <= n0 + 1:
        raise ParameterError(f"data: {yy.size} samples are too few for a model of order {n0}")
    d = (m.na - int(m.integrator) + int(np.count_nonzero(m.b))) if n_parameters is None else v.integer(
        n_parameters, "n_parameters", minimum=0)
    vv = m.nonlinearity(uu) if m.nonlinearity is not None else uu
    return polynomial_figures(m.a, m.b, vv, yy, u=uu, output_error=m.output_error, n0=n0, n_parameters=d,
                              prediction_horizon=prediction_horizon, initial=initial, max_lag=max_lag)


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
    >>> from pneusid.ident.modelfile import PAPER_EQ1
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
    command = np.full(n, u_pwm) - m.offsets.u0
    x = simulate(m.a, m.b, m.nonlinearity(command) if m.nonlinearity is not None else command)
    speed = np.r_[0.0, np.diff(x) / ts_s]
    return StepVelocity(time_s=np.arange(n) * ts_s, position_mm=x, velocity_mm_s=speed,
                        final_velocity_mm_s=float(speed[-1]),
                        peak_velocity_mm_s=float(speed[np.argmax(np.abs(speed))]), u_pwm=u_pwm)


def _as_data(u: Any, y: Any) -> tuple[np.ndarray, np.ndarray]:
    d_u, d_y, _ = as_pair(u, y, "data")  # the identification functions' own reading of data
    if d_u.size < 2:
        raise ParameterError(f"data: {d_u.size} sample(s) are too few")
    return d_u, d_y
