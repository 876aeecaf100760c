"""SISO ARX identification with MATLAB System Identification Toolbox conventions.

The model structure is MATLAB's ``arx`` (doc page "arx — Estimate parameters of
ARX, ARIX, AR, or ARI model")::

    A(q) y(t) = B(q) u(t) + e(t)
    A(q) = 1 + a1 q^-1 + ... + a_na q^-na
    B(q) = b1 q^-nk + ... + b_nb q^-(nk+nb-1)

stored, as MATLAB stores them, as coefficient vectors in powers of ``q^-1``:
``a = [1, a1, ..., a_na]`` and ``b = [0]*nk + [b1, ..., b_nb]``.

Validation figures follow the toolbox definitions (``compare``, ``predict``,
``fpe``, ``aic``, ``resid``, ``arxstruc``, ``selstruc``); each function below says
which one it follows and where it departs from it.

The estimate is the least-squares solution of the linear regression
``y(t) = phi(t)^T theta + e(t)`` over the samples ``t = n0 .. N-1`` for which every
regressor is inside the record (``n0 = max(na, nk + nb - 1)``), the same rows
MATLAB and sysidentpy use. The solver is a Householder QR factorisation of the
augmented matrix ``[Phi | y]``, computed block by block (tall-skinny QR) so that
a million-sample record is factored within cache; the normal equations are
never formed, so a near-integrating rig's ill-conditioned regression loses no
accuracy to squaring its condition number.
"""

from __future__ import annotations

import functools
import math
import numbers
from dataclasses import dataclass, field
from typing import Any

import control
import numpy as np
import pandas as pd
import scipy.linalg
import scipy.signal
import scipy.stats

from pneusid import _validate as v
from pneusid.errors import IdentificationError, ParameterError, ParameterTypeError
from pneusid.model import ComposedModel, PolynomialModel, polynomials

__all__ = [
    "DEFAULT_MAX_LAG",
    "ArxResult",
    "Figures",
    "InformationCriteria",
    "ResidualTest",
    "Trend",
    "arx",
    "arxstruc",
    "selstruc",
    "compare",
    "fit_percent",
    "information_criteria",
    "predict",
    "regressor_matrix",
    "resid",
    "simulate",
]

#: Lags of the residual tests (MATLAB ``resid``'s default M = 25).
DEFAULT_MAX_LAG = 25

_INITIAL_CONDITIONS = ("estimate", "zero", "data")
_DETREND_KINDS = (None, "none", "mean", "linear")


# ---------------------------------------------------------------------------
# Result types
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Trend:
    """Offsets (and slopes) removed from the data before estimation.

    The trend of a signal ``s`` is ``offset + slope * k`` at sample ``k`` (slope in
    units per sample; zero for ``kind="mean"``; both zero for ``kind="none"``), as
    MATLAB's ``detrend``/``getTrend`` keeps it so models can be retrended.

    Examples
    --------
    >>> t = Trend("mean", u_offset=1.0, u_slope=0.0, y_offset=2.0, y_slope=0.0)
    >>> t.retrend_output(np.zeros(3))
    array([2., 2., 2.])
    """

    kind: str
    u_offset: float
    u_slope: float
    y_offset: float
    y_slope: float

    def u_trend(self, n_samples: int, *, start: int = 0) -> np.ndarray:
        """The input trend at samples ``start .. start + n_samples - 1``."""
        k = np.arange(start, start + n_samples, dtype=float)
        return self.u_offset + self.u_slope * k

    def y_trend(self, n_samples: int, *, start: int = 0) -> np.ndarray:
        """The output trend at samples ``start .. start + n_samples - 1``."""
        k = np.arange(start, start + n_samples, dtype=float)
        return self.y_offset + self.y_slope * k

    def retrend_output(self, y_detrended: np.ndarray, *, start: int = 0) -> np.ndarray:
        """Add the output trend back to a detrended output (e.g. a simulation)."""
        y_detrended = np.asarray(y_detrended, dtype=float)
        return y_detrended + self.y_trend(y_detrended.shape[0], start=start)


@dataclass(frozen=True)
class InformationCriteria:
    """MATLAB's quality figures of a model from its loss ``V`` (see
    :func:`information_criteria`)."""

    loss: float
    n_samples: int
    n_parameters: int
    fpe: float
    aic: float
    naic: float
    aicc: float
    bic: float


@dataclass(frozen=True, eq=False)
class ResidualTest:
    """Whiteness and independence tests of one-step prediction errors (``resid``).

    ``lags`` runs from ``-max_lag`` to ``max_lag``. ``auto[i]`` is the normalised
    auto-correlation of the residuals at ``lags[i]`` (symmetric; lag 0 is 1);
    ``cross[i]`` the normalised cross-correlation of residual and input,
    ``r_eu(tau) = E e(t + tau) u(t)`` / sqrt(r_e(0) r_u(0)): positive lags test
    the influence of past inputs on the residual (what a model should have
    captured), negative lags feedback.
    """

    lags: np.ndarray
    auto: np.ndarray
    cross: np.ndarray
    auto_bound: float
    cross_bound: float
    confidence: float
    auto_pass: bool
    cross_pass: bool
    n_samples: int


@dataclass(frozen=True, eq=False)
class Figures:
    """Validation figures of a model on one data set (estimation or validation).

    ``fit_percent`` is the free-run simulation fit (``compare`` default),
    ``prediction_fit_percent`` the ``prediction_horizon``-step-ahead prediction
    fit (``compare(data, sys, k)``). ``loss`` and the information criteria use the
    one-step prediction errors over the regression rows of this data set.
    ``simulated`` and ``predicted`` are the model outputs (detrended units, the
    same length as the data); ``residuals`` the one-step errors.
    """

    n_samples: int
    fit_percent: float
    prediction_fit_percent: float
    prediction_horizon: int
    initial: str
    criteria: InformationCriteria
    residual_test: ResidualTest
    simulated: np.ndarray = field(repr=False)
    predicted: np.ndarray = field(repr=False)
    residuals: np.ndarray = field(repr=False)

    @property
    def loss(self) -> float:
        """Loss function V = (1/N) sum e^2 of the one-step errors."""
        return self.criteria.loss

    @property
    def fpe(self) -> float:
        """Akaike's final prediction error."""
        return self.criteria.fpe

    @property
    def aic(self) -> float:
        """Raw AIC."""
        return self.criteria.aic


@dataclass(frozen=True, eq=False)
class ArxResult(ComposedModel):
    """An estimated ARX model and its figures (returned by :func:`arx`).

    Attributes
    ----------
    model : pneusid.model.PolynomialModel
        The estimated model: MATLAB-layout polynomials in ``z^-1``
        (``a = [1, a1..ana]``, ``b = [0]*nk + [b1..bnb]``), sample time and
        units. ``a``, ``b``, ``ts_s``, ``poles``, ``zeros``, ``stable``,
        ``dc_gain`` and :meth:`transfer_function` are its own.
    na, nb, nk : int
        The structure.
    parameters : ndarray, shape (na + nb,)
        ``theta = [a1..ana, b1..bnb]``.
    covariance : ndarray, shape (na + nb, na + nb)
        ``sigma^2 (Phi^T Phi)^-1`` with ``sigma^2 = noise_variance``.
    noise_variance : float
        ``V N / (N - d)``, the unbiased residual variance (MATLAB's
        ``NoiseVariance`` for ``arx`` is this same bias-corrected value).
    trend : Trend
        What was removed from the estimation data.
    validation_trend : Trend or None
        What was removed from the validation data (its own trend of the same
        kind, as MATLAB's dryer2 demo detrends each data set).
    estimation, validation : Figures, Figures or None
        Figures on the estimation data and (when given) on the validation data,
        computed on first access and then cached.
    """

    model: PolynomialModel
    na: int
    nb: int
    nk: int
    parameters: np.ndarray
    covariance: np.ndarray = field(repr=False)
    noise_variance: float
    trend: Trend
    validation_trend: Trend | None = field(repr=False)
    # (u, y) detrended estimation and validation data and the figure options;
    # the figures are computed from them on first access (cached).
    _data: tuple = field(repr=False, compare=False)
    _validation_data: tuple | None = field(repr=False, compare=False)
    _figure_options: dict = field(repr=False, compare=False)

    @functools.cached_property
    def estimation(self) -> Figures:
        """Figures on the (detrended) estimation data; computed on first access."""
        return _figures(self.a, self.b, *self._data, self.parameters, self.na, self.nb,
                        self.nk, **self._figure_options)

    @functools.cached_property
    def validation(self) -> Figures | None:
        """Figures on the (detrended) validation data, or None; computed on first access."""
        if self._validation_data is None:
            return None
        return _figures(self.a, self.b, *self._validation_data, self.parameters, self.na,
                        self.nb, self.nk, **self._figure_options)

    # -- a, b, ts_s, poles, zeros, stable, dc_gain, transfer_function(): the model's (ComposedModel) --
    @property
    def n_parameters(self) -> int:
        return self.na + self.nb

    @property
    def std_errors(self) -> np.ndarray:
        """Standard deviations of ``parameters`` (sqrt of the covariance diagonal)."""
        return np.sqrt(np.diag(self.covariance))

    @property
    def integrator_like_poles(self) -> np.ndarray:
        """Poles within 0.01 of z = 1 (a pneumatic position rig has one: the
        near-integrator of the paper's eq. (1), pole 0.9987)."""
        p = self.poles
        return p[np.abs(p - 1.0) < 1e-2]

    # -- the figures MATLAB reports: on validation data when given --
    @property
    def figures(self) -> Figures:
        """The validation figures when validation data was given, else the
        estimation figures."""
        return self.validation if self.validation is not None else self.estimation

    @property
    def fit_percent(self) -> float:
        """Free-run fit on the validation data (else the estimation data)."""
        return self.figures.fit_percent

    @property
    def loss(self) -> float:
        """Loss function on the estimation data (MATLAB ``Report.Fit.LossFcn``)."""
        return self.estimation.criteria.loss

    @property
    def fpe(self) -> float:
        """FPE on the estimation data (MATLAB ``fpe(sys)``)."""
        return self.estimation.criteria.fpe

    @property
    def aic(self) -> float:
        """Raw AIC on the estimation data (MATLAB ``aic(sys, 'aic')``)."""
        return self.estimation.criteria.aic

    @property
    def naic(self) -> float:
        """Normalised AIC, log V + 2d/N, on the estimation data (MATLAB ``aic(sys, 'nAIC')``)."""
        return self.estimation.criteria.naic

    @property
    def aicc(self) -> float:
        """Small-sample corrected AIC, AIC + 2d(d+1)/(N-d-1), on the estimation data (MATLAB ``aic(sys, 'AICc')``)."""
        return self.estimation.criteria.aicc

    @property
    def bic(self) -> float:
        """Bayesian information criterion, N log V + N(log 2π + 1) + d log N, on the estimation data (MATLAB ``aic(sys, 'BIC')``)."""
        return self.estimation.criteria.bic


# ---------------------------------------------------------------------------
# Input helpers (one per kind of input)
# ---------------------------------------------------------------------------


def _is_runlog(obj: Any) -> bool:
    return hasattr(obj, "data") and hasattr(obj, "ts_s") and isinstance(
        getattr(obj, "data"), pd.DataFrame
    )


def _as_signal(x: Any, name: str) -> np.ndarray:
    return v.signal(x, name, min_samples=1)


def _as_pair(u: Any, y: Any, name: str) -> tuple[np.ndarray, np.ndarray, float | None]:
    """(u, y, ts or None) from a RunLog or two arrays; lengths checked."""
    if _is_runlog(u):
        if y is not None:
            raise ParameterTypeError(f"{name}: pass either a RunLog or (u, y), not both")
        data = u.data
        for col in ("u_pwm", "position_mm"):
            if col not in data.columns:
                raise ParameterError(f"{name}: log {getattr(u, 'path', '')} has no column {col!r}")
        uu = _as_signal(data["u_pwm"].to_numpy(dtype=float), f"{name} u_pwm")
        yy = _as_signal(data["position_mm"].to_numpy(dtype=float), f"{name} position_mm")
        return uu, yy, float(u.ts_s)
    if y is None:
        raise ParameterTypeError(f"{name}: y is missing (give u and y arrays, or a RunLog)")
    uu = _as_signal(u, "u" if name == "data" else f"{name} u")
    yy = _as_signal(y, "y" if name == "data" else f"{name} y")
    if uu.shape[0] != yy.shape[0]:
        raise ParameterError(
            f"{name}: u and y must have the same length; got len(u)={uu.shape[0]}, len(y)={yy.shape[0]}"
        )
    return uu, yy, None


def _check_excitation(u: np.ndarray, y: np.ndarray, name: str) -> None:
    if np.ptp(u) == 0.0:
        raise IdentificationError(
            f"{name}: input u is constant (value {u[0]!r}): it is not persistently exciting"
        )
    if np.ptp(y) == 0.0:
        raise IdentificationError(f"{name}: output y is constant (value {y[0]!r}): nothing to fit")


# ---------------------------------------------------------------------------
# Building blocks
# ---------------------------------------------------------------------------


def _first_row(na: int, nb: int, nk: int) -> int:
    return max(na, nk + nb - 1)


def regressor_matrix(u: np.ndarray, y: np.ndarray, na: int, nb: int, nk: int) -> np.ndarray:
    """The ARX regression matrix ``Phi`` (MATLAB/Ljung eq. (4.11)).

    Row ``t - n0`` is ``phi(t) = [-y(t-1) .. -y(t-na), u(t-nk) .. u(t-nk-nb+1)]``
    for ``t = n0 .. N-1``, ``n0 = max(na, nk + nb - 1)``. Built one lag (column)
    at a time; no loop over samples.

    Parameters
    ----------
    u, y : ndarray, shape (N,)
    na, nb, nk : int

    Returns
    -------
    ndarray, shape (N - n0, na + nb)

    Examples
    --------
    >>> regressor_matrix(np.arange(4.0), np.arange(10.0, 14.0), 1, 1, 1)
    array([[-10.,   0.],
           [-11.,   1.],
           [-12.,   2.]])
    """
    n = y.shape[0]
    n0 = _first_row(na, nb, nk)
    phi = np.empty((n - n0, na + nb))
    for i in range(1, na + 1):
        phi[:, i - 1] = -y[n0 - i : n - i]
    for j in range(nb):
        lag = nk + j
        phi[:, na + j] = u[n0 - lag : n - lag]
    return phi


def _detrend(u: np.ndarray, y: np.ndarray, kind: str | None) -> tuple[np.ndarray, np.ndarray, Trend]:
    v.choice(kind, "detrend", _DETREND_KINDS)
    if kind in (None, "none"):
        return u, y, Trend("none", 0.0, 0.0, 0.0, 0.0)
    if kind == "mean":
        um, ym = float(u.mean()), float(y.mean())
        return u - um, y - ym, Trend("mean", um, 0.0, ym, 0.0)
    k = np.arange(u.shape[0], dtype=float)
    (us, uo), (ys, yo) = np.polyfit(k, np.column_stack([u, y]), 1).T
    trend = Trend("linear", float(uo), float(us), float(yo), float(ys))
    return u - trend.u_trend(u.shape[0]), y - trend.y_trend(y.shape[0]), trend


# ---------------------------------------------------------------------------
# Figures
# ---------------------------------------------------------------------------


def fit_percent(y: np.ndarray, y_hat: np.ndarray) -> float:
    """Normalised-RMSE fit in percent, MATLAB ``compare``/``goodnessOfFit('NRMSE')``:
    ``100 (1 - ||y - y_hat|| / ||y - mean(y)||)``.

    Parameters
    ----------
    y, y_hat : ndarray, shape (N,)
        Measured and model output.

    Returns
    -------
    float
        100 for a perfect model; 0 for the mean; negative when worse.

    Examples
    --------
    >>> fit_percent(np.array([1.0, 2.0, 3.0]), np.array([1.0, 2.0, 3.0]))
    100.0
    >>> fit_percent(np.array([1.0, 2.0, 3.0]), np.full(3, 2.0))
    0.0
    """
    y = np.asarray(y, dtype=float)
    y_hat = np.asarray(y_hat, dtype=float)
    return float(100.0 * (1.0 - np.linalg.norm(y - y_hat) / np.linalg.norm(y - y.mean())))


def information_criteria(loss: float, n_samples: int, n_parameters: int) -> InformationCriteria:
    """MATLAB's model quality figures from the loss V, N and d.

    Definitions (MATLAB doc pages ``fpe`` and ``aic``, Akaike 1969/1974):

    - FPE = V (1 + d/N) / (1 - d/N)
    - AIC = N log V + 2d + N (log 2 pi + 1)            (raw AIC)
    - nAIC = log V + 2d/N                               (normalised AIC)
    - AICc = AIC + 2d(d + 1)/(N - d - 1)                (small-sample corrected)
    - BIC = N log V + N (log 2 pi + 1) + d log N

    Parameters
    ----------
    loss : float
        V = (1/N) sum e(t)^2 of the one-step prediction errors.
    n_samples : int
        N, the number of errors in the sum.
    n_parameters : int
        d, the number of estimated parameters.

    Returns
    -------
    InformationCriteria

    Examples
    --------
    MATLAB's documented example (``aic`` page: N = 300, V = 1.6575, d = 6):

    >>> c = information_criteria(1.6575, 300, 6)
    >>> round(c.aic, 1), round(c.naic, 4), round(c.bic, 1), round(c.fpe, 4)
    (1015.0, 0.5453, 1037.2, 1.7252)

    MATLAB prints AICc = 1.0153e+03; from V rounded to 1.6575 the formula gives
    1015.24, and 1015.25 for V = 1.65754 (still 1.6575 when rounded).

    >>> round(c.aicc, 2)
    1015.24
    """
    v, n, d = float(loss), int(n_samples), int(n_parameters)
    log_v = math.log(v) if v > 0 else -math.inf
    const = n * (math.log(2.0 * math.pi) + 1.0)
    aic = n * log_v + 2 * d + const
    return InformationCriteria(
        loss=v,
        n_samples=n,
        n_parameters=d,
        fpe=v * (1 + d / n) / (1 - d / n) if d < n else math.inf,
        aic=aic,
        naic=log_v + 2 * d / n,
        aicc=aic + 2 * d * (d + 1) / (n - d - 1) if n - d - 1 > 0 else math.inf,
        bic=n * log_v + const + d * math.log(n),
    )


def simulate(a: Any, b: Any, u: Any, *, initial: str = "zero", y: Any = None) -> np.ndarray:
    """Free-run simulation ``y_hat = B(q)/A(q) u`` (MATLAB ``sim``/``compare`` with k = inf).

    Parameters
    ----------
    a, b : array_like
        MATLAB-layout polynomials in ``q^-1``.
    u : array_like, shape (N,)
        Input.
    initial : {"zero", "data", "estimate"}, keyword-only
        Initial conditions. ``"zero"``: zero past (MATLAB ``'z'``).
        ``"data"``: the first ``n0 = max(na, len(b) - 1)`` outputs are the measured
        ones and the recursion starts from them (sysidentpy's free-run convention).
        ``"estimate"``: the initial filter state is the least-squares fit of the
        simulated to the measured output over the whole record (MATLAB's default
        ``'e'``; the filter state spans all initial conditions of the order
        ``max(na, nk + nb - 1)`` realisation MATLAB uses). ``"data"`` and
        ``"estimate"`` need `y`.
    y : array_like, shape (N,), optional, keyword-only
        Measured output.

    Returns
    -------
    ndarray, shape (N,)

    Examples
    --------
    >>> simulate([1.0, -0.5], [0.0, 1.0], np.ones(4))
    array([0.  , 1.  , 1.5 , 1.75])
    """
    a, b = polynomials(a, b, name="")
    u = _as_signal(u, "u")
    v.choice(initial, "initial", _INITIAL_CONDITIONS)
    if initial == "zero":
        return scipy.signal.lfilter(b, a, u)
    if y is None:
        raise ParameterTypeError(f"simulate(initial={initial!r}) needs the measured output y")
    y = _as_signal(y, "y")
    if y.shape[0] != u.shape[0]:
        raise ParameterError(
            f"u and y must have the same length; got len(u)={u.shape[0]}, len(y)={y.shape[0]}"
        )
    n = u.shape[0]
    if initial == "data":
        return _simulate_from_data(a, b, u, y)
    # "estimate": y_hat = y_forced + F z0, F[:, i] the free response to unit state i.
    n_state = max(a.size, b.size) - 1
    forced = scipy.signal.lfilter(b, a, u)
    if n_state == 0:
        return forced
    zero = np.zeros(n)
    free = np.column_stack(
        [scipy.signal.lfilter(b, a, zero, zi=np.eye(n_state)[i])[0] for i in range(n_state)]
    )
    z0, *_ = np.linalg.lstsq(free, y - forced, rcond=None)
    return forced + free @ z0


def predict(a: Any, b: Any, u: Any, y: Any, k: int = 1) -> np.ndarray:
    """k-step-ahead prediction ``y_hat(t | t - k)`` of an ARX model (MATLAB
    ``predict(sys, data, k)``; Ljung eq. (3.31)).

    With ``y_hat_h(t) = y_hat(t | t - h)`` and ``y_hat_m = y`` for ``m <= 0``, the
    ARX predictor obeys ``y_hat_h(t) = -sum_i a_i y_hat_{h-i}(t-i) + B(q) u(t)``:
    k vectorised passes, one per horizon. The first ``n0 = max(na, len(b) - 1)``
    samples, which have no full past in the record, are the measured ones (as in
    :func:`simulate` with ``initial="data"``, which ``k >= N`` reproduces).

    Parameters
    ----------
    a, b : array_like
        MATLAB-layout polynomials in ``q^-1``.
    u, y : array_like, shape (N,)
        Input and measured output.
    k : int
        Prediction horizon >= 1.

    Returns
    -------
    ndarray, shape (N,)

    Examples
    --------
    >>> predict([1.0, -0.5], [0.0, 1.0], np.ones(4), np.array([0.0, 1.0, 2.0, 3.0]))
    array([0. , 1. , 1.5, 2. ])
    """
    a, b = polynomials(a, b, name="")
    u, y, _ = _as_pair(u, y, "data")
    k = v.integer(k, "k", minimum=1)
    n = y.shape[0]
    na = a.size - 1
    n0 = min(max(na, b.size - 1), n)
    forced = scipy.signal.lfilter(b, [1.0], u)  # B(q) u(t), exact for t >= n0
    k = min(k, max(n - n0, 1))
    history: dict[int, np.ndarray] = {}  # history[h] = y_hat_h; h <= 0 is the data
    yh = y
    for h in range(1, k + 1):
        yh = y.copy()
        acc = forced[n0:].copy()
        for i in range(1, na + 1):
            past = history[h - i] if h - i > 0 else y
            acc -= a[i] * past[n0 - i : n - i]
        yh[n0:] = acc
        history[h] = yh
        history.pop(h - na, None)  # only the last na horizons are read again
    return yh


def _correlation(x: np.ndarray, z: np.ndarray, max_lag: int) -> np.ndarray:
    """Biased cross-covariance r_xz(tau) = (1/N) sum_t x(t + tau) z(t), tau = -M..M.

    One dot product per lag on views (2M + 1 BLAS calls): for M << N this is
    cheaper than the O(N log N) FFT of the full correlation.
    """
    n = x.shape[0]
    out = np.zeros(2 * max_lag + 1)
    for tau in range(-min(max_lag, n - 1), min(max_lag, n - 1) + 1):
        if tau >= 0:
            out[max_lag + tau] = x[tau:] @ z[: n - tau]
        else:
            out[max_lag + tau] = x[: n + tau] @ z[-tau:]
    return out / n


def resid(e: Any, u: Any, *, max_lag: int = DEFAULT_MAX_LAG, confidence: float = 0.99) -> ResidualTest:
    """Residual analysis: whiteness of ``e`` and independence from ``u`` (MATLAB ``resid``).

    Auto-correlation ``r_e(tau)/r_e(0)``; cross-correlation
    ``r_eu(tau)/sqrt(r_e(0) r_u(0))`` with ``r_eu(tau) = (1/N) sum e(t+tau) u(t)``,
    both over ``tau = -max_lag .. max_lag`` (one dot product per lag). Bands at the
    `confidence` level: ``z / sqrt(N)`` for the auto-correlation (white residuals);
    for the cross-correlation Ljung's (System Identification, 2nd ed., eq. 16.66–
    16.67): ``sqrt(N) r_eu(tau)`` is asymptotically normal with variance
    ``P = sum_k r_e(k) r_u(k)``, estimated over ``|k| <= max_lag``, so the band
    ``z sqrt(P / (N r_e(0) r_u(0)))`` widens with the input's own correlation,
    as MATLAB's does. The auto test passes when every lag 1..max_lag is inside;
    the cross test when every lag -max_lag..max_lag is.

    Parameters
    ----------
    e : array_like, shape (N,)
        One-step prediction errors.
    u : array_like, shape (N,)
        The input aligned with `e`.
    max_lag : int, keyword-only
        M (MATLAB default 25).
    confidence : float, keyword-only
        Two-sided confidence level of the bands (MATLAB's 99 %).

    Returns
    -------
    ResidualTest

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> r = resid(rng.standard_normal(2000), rng.standard_normal(2000))
    >>> r.auto_pass, r.cross_pass, round(r.auto_bound, 4)
    (True, True, 0.0576)
    """
    e = _as_signal(e, "e")
    u = _as_signal(u, "u")
    if e.shape[0] != u.shape[0]:
        raise ParameterError(
            f"e and u must have the same length; got len(e)={e.shape[0]}, len(u)={u.shape[0]}"
        )
    max_lag = v.integer(max_lag, "max_lag", minimum=1)
    confidence = v.real(confidence, "confidence", minimum=0.0, maximum=1.0,
                        include_minimum=False, include_maximum=False)
    n = e.shape[0]
    z = float(scipy.stats.norm.ppf(0.5 + confidence / 2.0))
    re = _correlation(e, e, max_lag)
    ru = _correlation(u, u, max_lag)
    reu = _correlation(e, u, max_lag)
    re0, ru0 = re[max_lag], ru[max_lag]
    if re0 <= 0.0 or ru0 <= 0.0:
        raise IdentificationError("resid: residuals or input are identically zero")
    auto = re / re0
    cross = reu / math.sqrt(re0 * ru0)
    p = float(np.sum(re * ru))
    auto_bound = z / math.sqrt(n)
    cross_bound = z * math.sqrt(max(p, 0.0) / (n * re0 * ru0))
    lags = np.arange(-max_lag, max_lag + 1)
    return ResidualTest(
        lags=lags,
        auto=auto,
        cross=cross,
        auto_bound=auto_bound,
        cross_bound=cross_bound,
        confidence=confidence,
        auto_pass=bool(np.all(np.abs(auto[max_lag + 1 :]) <= auto_bound)),
        cross_pass=bool(np.all(np.abs(cross) <= cross_bound)),
        n_samples=n,
    )


def _residuals(a: np.ndarray, b: np.ndarray, u: np.ndarray, y: np.ndarray, n0: int) -> np.ndarray:
    """One-step errors e(t) = A(q) y(t) - B(q) u(t), t = n0..N-1 (= y - Phi theta)."""
    return (scipy.signal.lfilter(a, [1.0], y) - scipy.signal.lfilter(b, [1.0], u))[n0:]


def _lfiltic(b: np.ndarray, a: np.ndarray, y_past: np.ndarray, u_past: np.ndarray) -> np.ndarray:
    """scipy.signal.lfiltic without its per-call overhead (the order grid calls it
    500 times): the transposed-direct-form-II state from past outputs/inputs,
    newest first. Loops over the (few) state entries only."""
    m, n = b.size - 1, a.size - 1
    zi = np.zeros(max(m, n))
    for k in range(m):
        zi[k] += b[k + 1 :] @ u_past[: m - k]
    for k in range(n):
        zi[k] -= a[k + 1 :] @ y_past[: n - k]
    return zi


def _simulate_from_data(a: np.ndarray, b: np.ndarray, u: np.ndarray, y: np.ndarray) -> np.ndarray:
    n0 = min(max(a.size - 1, b.size - 1), y.shape[0])
    out = y.copy()
    if 0 < n0 < y.shape[0]:
        zi = _lfiltic(b, a, y[n0 - 1 :: -1], u[n0 - 1 :: -1])
        out[n0:] = scipy.signal.lfilter(b, a, u[n0:], zi=zi)[0]
    elif n0 == 0:
        out = scipy.signal.lfilter(b, a, u)
    return out


def _figures(a, b, u, y, theta, na, nb, nk, *, horizon, initial, max_lag) -> Figures:
    n0 = _first_row(na, nb, nk)
    e = _residuals(a, b, u, y, n0)
    crit = information_criteria(float(np.mean(e * e)), e.shape[0], na + nb)
    sim = simulate(a, b, u, initial=initial, y=y)
    pred = predict(a, b, u, y, horizon)
    return Figures(
        n_samples=int(y.shape[0]),
        fit_percent=fit_percent(y, sim),
        prediction_fit_percent=fit_percent(y, pred),
        prediction_horizon=horizon,
        initial=initial,
        criteria=crit,
        residual_test=resid(e, u[n0:], max_lag=max_lag),
        simulated=sim,
        predicted=pred,
        residuals=e,
    )


def compare(model: ArxResult, u: Any, y: Any = None, *, k: int | None = None,
            initial: str = "estimate", detrend: str | None = None) -> float:
    """Fit percent of `model` on data (MATLAB ``compare``): free run (k None) or
    k-step prediction.

    Parameters
    ----------
    model : ArxResult
    u, y : array_like, shape (N,), or a RunLog in `u`
    k : int or None, keyword-only
        Prediction horizon; None = free-run simulation.
    initial : {"estimate", "zero", "data"}, keyword-only
        Initial conditions of the free run (see :func:`simulate`).
    detrend : {None, "mean", "linear"}, keyword-only
        Remove this data set's own trend first.

    Returns
    -------
    float
        Fit in percent, :func:`fit_percent`.

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> u = rng.standard_normal(500)
    >>> y = simulate([1, -0.8], [0, 1.0], u)
    >>> m = arx(u, y, 1, 1, 1, 0.01)
    >>> round(compare(m, u, y), 6)
    100.0
    """
    if not isinstance(model, ArxResult):
        raise ParameterTypeError(f"model must be an ArxResult; got {v.describe(model)}")
    uu, yy, _ = _as_pair(u, y, "data")
    uu, yy, _ = _detrend(uu, yy, detrend)
    v.choice(initial, "initial", _INITIAL_CONDITIONS)
    if k is None:
        return fit_percent(yy, simulate(model.a, model.b, uu, initial=initial, y=yy))
    return fit_percent(yy, predict(model.a, model.b, uu, yy, k))


# ---------------------------------------------------------------------------
# Estimation
# ---------------------------------------------------------------------------


def _r_factor(m: np.ndarray) -> np.ndarray:
    """Upper-triangular R (min(rows, cols) x cols) of the Householder QR of `m`
    (LAPACK geqrf; `m` is overwritten). scipy.linalg.qr(mode="r") would return
    an (rows x cols) R, i.e. a copy of the whole tall matrix."""
    geqrf = scipy.linalg.get_lapack_funcs("geqrf", (m,))
    qr, _, _, info = geqrf(m, overwrite_a=True)
    if info != 0:  # pragma: no cover - LAPACK argument error
        raise RuntimeError(f"LAPACK geqrf failed (info={info})")
    return np.triu(qr[: min(m.shape)])


# Rows per block of the tall-skinny QR: a block of [Phi | y] (<= 11 columns of
# float64) stays within the CPU's L2 cache, which the one-shot geqrf of a
# million-row matrix does not.
_TSQR_BLOCK_ROWS = 32768


def _r_factor_blocked(cols, signs, target, *, block_rows: int = _TSQR_BLOCK_ROWS) -> np.ndarray:
    """R of the Householder QR of [Phi | y], by blocks (tall-skinny QR).

    Each block of rows is factored on its own and the stacked R factors are
    factored once more: R is the same as the one-shot QR's up to the signs of
    its rows (Demmel, Grigori, Hoemmen & Langou, "Communication-optimal parallel
    and sequential QR and LU factorizations", SIAM J. Sci. Comput. 34, 2012),
    with the same backward stability. Phi is never formed whole: each block is
    assembled from the lagged column views, so memory stays at one block. The
    loop runs over blocks (about N / 32768 of them), not over samples.
    """
    n, d = target.shape[0], len(cols)
    factors = []
    for start in range(0, n, block_rows):
        stop = min(start + block_rows, n)
        block = np.empty((stop - start, d + 1), order="F")
        for i in range(d):
            np.multiply(cols[i][start:stop], signs[i], out=block[:, i])
        block[:, d] = target[start:stop]
        factors.append(_r_factor(block))
    if len(factors) == 1:
        return factors[0]
    return _r_factor(np.asfortranarray(np.vstack(factors)))


def _regression_view(u, y, na, nb, nk):
    """Column views of [Phi | y] over the regression rows (no copy)."""
    n = y.shape[0]
    n0 = _first_row(na, nb, nk)
    cols = [y[n0 - i : n - i] for i in range(1, na + 1)]
    cols += [u[n0 - nk - j : n - nk - j] for j in range(nb)]
    signs = np.r_[-np.ones(na), np.ones(nb)]
    return cols, signs, y[n0:]


def _rank_error(name, orders, rcond, tol):
    return IdentificationError(
        f"{name}: regression matrix for {orders} is rank-deficient (reciprocal "
        f"condition number {rcond:.1e} < {tol:.1e}): the input u is not persistently "
        "exciting for this order, or the order is too high for the data"
    )


def _solve(u, y, na, nb, nk, name, orders):
    """Least squares for theta by QR; returns (theta, R11 with R11^T R11 = Phi^T Phi)."""
    cols, signs, target = _regression_view(u, y, na, nb, nk)
    d = na + nb
    tol = max(target.shape[0], d) * np.finfo(float).eps
    r = _r_factor_blocked(cols, signs, target)
    r11 = r[:d, :d]
    # Rank check on the column-equilibrated R: scaling-free (u in PWM counts, y in mm).
    col = np.linalg.norm(r11, axis=0)
    if np.any(col == 0.0):
        raise IdentificationError(
            f"{name}: regression matrix for {orders} has an all-zero column: "
            "the input is not persistently exciting"
        )
    sv = np.linalg.svd(r11 / col, compute_uv=False)
    rcond = sv[-1] / sv[0]
    if rcond < tol:
        raise _rank_error(name, orders, rcond, tol)
    theta = scipy.linalg.solve_triangular(r11, r[:d, d])
    return theta, r11


def arx(u: Any, y: Any = None, na: Any = None, nb: Any = None, nk: Any = None,
        ts: Any = None, *, detrend: str | None = None, validation: Any = None,
        split: float | None = None, prediction_horizon: int = 1,
        initial: str = "estimate", max_lag: int = DEFAULT_MAX_LAG) -> ArxResult:
    """Estimate a SISO ARX model by least squares (MATLAB ``arx(data, [na nb nk])``).

    ``A(q) y(t) = B(q) u(t) + e(t)``, theta minimising ``sum e(t)^2`` over the rows
    ``t = max(na, nk + nb - 1) .. N-1`` (no pre-sample zero padding, like MATLAB's
    and sysidentpy's regressions). Solved by Householder QR of ``[Phi | y]``
    (blocked, see the module docstring); the covariance
    ``sigma^2 (Phi^T Phi)^-1 = sigma^2 R^-1 R^-T`` comes from the same triangular
    factor, with ``sigma^2 = V N / (N - d)`` (unbiased residual variance).

    Parameters
    ----------
    u : array_like, shape (N,), or RunLog
        Input (PWM counts for the rig), or a log from :func:`pneusid.logs.read_log`
        whose ``u_pwm`` and ``position_mm`` columns and ``ts_s`` are used (then
        leave `y` None and give the orders by keyword).
    y : array_like, shape (N,)
        Output (mm for the rig).
    na : int
        Number of poles, >= 1.
    nb : int
        Number of B coefficients, >= 1.
    nk : int
        Input delay in samples, >= 1 (MATLAB also allows 0 and na = 0 for FIR
        models; pneusid's rig models are strictly proper ARX, so both are refused).
    ts : float
        Sample time in seconds (taken from the log for a RunLog).
    detrend : {None, "mean", "linear"}, keyword-only
        Remove the mean or a straight line from u and y first (MATLAB
        ``detrend``); the trend is kept in ``ArxResult.trend``.
    validation : RunLog or (u, y) pair, keyword-only
        Validation data; figures are computed on it too (detrended with its own
        trend of the same kind).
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
        Figures (``estimation``, ``validation``) are computed on first access.

    Raises
    ------
    ParameterError
        u and y of different lengths; orders not integers >= 1; NaN/inf in the
        data; a bad option (:mod:`pneusid._validate`, naming the argument).
    ParameterTypeError
        Non-numeric data or options (``na="3"``), missing ts or y.
    IdentificationError
        What the data cannot support: too few samples (N - n0 <= na + nb),
        constant input or output, rank-deficient regression (input not
        persistently exciting).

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
    """
    if _is_runlog(u) and y is not None and not hasattr(y, "__len__"):
        raise ParameterTypeError("arx(log, ...): with a RunLog pass na, nb, nk by keyword")
    uu, yy, log_ts = _as_pair(u, y, "data")
    if na is None or nb is None or nk is None:
        raise ParameterTypeError(f"arx needs na, nb and nk; got na={na!r}, nb={nb!r}, nk={nk!r}")
    na = v.integer(na, "na", minimum=1)
    nb = v.integer(nb, "nb", minimum=1)
    nk = v.integer(nk, "nk", minimum=1)
    if ts is None:
        if log_ts is None:
            raise ParameterTypeError("arx needs ts (sample time in seconds) with array data")
        ts = log_ts
    ts_s = v.positive(ts, "ts")
    if log_ts is not None and not math.isclose(ts_s, log_ts, rel_tol=1e-9):
        raise ParameterError(f"ts={ts_s} disagrees with the log's sample time {log_ts}")
    prediction_horizon = v.integer(prediction_horizon, "prediction_horizon", minimum=1)
    v.choice(initial, "initial", _INITIAL_CONDITIONS)
    max_lag = v.integer(max_lag, "max_lag", minimum=1)

    if validation is not None and split is not None:
        raise ParameterTypeError("give either validation= or split=, not both")
    val_pair = None
    if split is not None:
        split = v.real(split, "split", minimum=0.0, maximum=1.0, include_minimum=False,
                       include_maximum=False)
        cut = int(round(split * uu.shape[0]))
        val_pair = (uu[cut:], yy[cut:])
        uu, yy = uu[:cut], yy[:cut]
    elif validation is not None:
        if _is_runlog(validation):
            vu, vy, vts = _as_pair(validation, None, "validation")
            if not math.isclose(vts, ts_s, rel_tol=1e-6):
                raise ParameterError(
                    f"validation log sample time {vts} s differs from the estimation ts {ts_s} s"
                )
        elif isinstance(validation, (tuple, list)) and len(validation) == 2:
            vu, vy, _ = _as_pair(validation[0], validation[1], "validation")
        else:
            raise ParameterTypeError(f"validation must be a RunLog or a (u, y) pair; got {v.describe(validation)}")
        val_pair = (vu, vy)

    orders = f"na={na}, nb={nb}, nk={nk}"
    n0 = _first_row(na, nb, nk)
    d = na + nb
    if uu.shape[0] - n0 <= d:
        raise IdentificationError(
            f"too few samples for {orders}: N={uu.shape[0]} gives {max(uu.shape[0] - n0, 0)} "
            f"regression rows for {d} parameters (need more than {d})"
        )
    _check_excitation(uu, yy, "data")
    uu, yy, trend = _detrend(uu, yy, detrend)

    theta, r11 = _solve(uu, yy, na, nb, nk, "data", orders)
    a = np.concatenate([[1.0], theta[:na]])
    b = np.concatenate([np.zeros(nk), theta[na:]])
    n_rows = yy.shape[0] - n0
    # residuals e = A(q) y - B(q) u by two FIR filters (Phi is not formed)
    e = (scipy.signal.lfilter(a, [1.0], yy) - scipy.signal.lfilter(b, [1.0], uu))[n0:]
    noise_variance = float(e @ e) / (n_rows - d)
    r_inv = scipy.linalg.solve_triangular(r11, np.eye(d))
    covariance = noise_variance * (r_inv @ r_inv.T)

    fig_kw = dict(horizon=prediction_horizon, initial=initial, max_lag=max_lag)
    val_data = val_trend = None
    if val_pair is not None:
        vu, vy = val_pair
        if vu.shape[0] - n0 <= d:
            raise IdentificationError(
                f"validation data has {vu.shape[0]} samples, too few for {orders}"
            )
        _check_excitation(vu, vy, "validation")
        vu, vy, val_trend = _detrend(vu, vy, detrend)
        val_data = (vu, vy)

    return ArxResult(
        model=PolynomialModel(a, b, ts_s), na=na, nb=nb, nk=nk,
        parameters=theta, covariance=covariance, noise_variance=noise_variance,
        trend=trend, validation_trend=val_trend,
        _data=(uu, yy), _validation_data=val_data, _figure_options=fig_kw,
    )


# ---------------------------------------------------------------------------
# Order selection
# ---------------------------------------------------------------------------


def _orders_range(values: Any, name: str, minimum: int) -> np.ndarray:
    if isinstance(values, numbers.Integral) and not isinstance(values, bool):
        values = [values]
    vals = [v.integer(x, name, minimum=minimum) for x in values]
    if not vals:
        raise ParameterError(f"{name} must list at least one order")
    return np.array(sorted(set(vals)), dtype=int)


def arxstruc(u: Any, y: Any = None, *, na: Any = range(1, 11), nb: Any = range(1, 11),
             nk: Any = range(1, 6), validation: Any = None, detrend: str | None = None,
             free_run: bool = True) -> pd.DataFrame:
    """Losses of every ARX structure in a grid (MATLAB ``arxstruc(ze, zv, NN)``).

    All structures are computed from one data matrix: the regressors for the
    largest lags and all delays, ``[Phi_max | y]`` with
    ``Phi_max = [-y(t-1..t-na_max), u(t-1..t-nk_max-nb_max+1)]``, are formed and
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
    u, y : array_like, shape (N,), or a RunLog in `u`
        Estimation data.
    na, nb, nk : int or iterable of int, keyword-only
        The grid (default MATLAB's usual 1..10, 1..10, 1..5).
    validation : RunLog or (u, y) pair, keyword-only
        Validation data: losses and fits on it (else on the estimation data).
    detrend : {None, "mean", "linear"}, keyword-only
        Applied to each data set with its own trend.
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
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal(1000)
    >>> a, b = [1, -1.2, 0.5], [0, 0, 1.0, 0.4]
    >>> y = simulate(a, b, u) + simulate(a, [1.0], 0.1 * rng.standard_normal(1000))
    >>> tab = arxstruc(u, y, na=range(1, 4), nb=range(1, 4), nk=range(1, 4))
    >>> tuple(int(v) for v in selstruc(tab, "aic")[["na", "nb", "nk"]])
    (2, 2, 2)
    """
    eu, ey, _ = _as_pair(u, y, "data")
    if validation is None:
        vu, vy = eu, ey
    elif _is_runlog(validation):
        vu, vy, _ = _as_pair(validation, None, "validation")
    elif isinstance(validation, (tuple, list)) and len(validation) == 2:
        vu, vy, _ = _as_pair(validation[0], validation[1], "validation")
    else:
        raise ParameterTypeError(f"validation must be a RunLog or a (u, y) pair; got {v.describe(validation)}")
    na_v = _orders_range(na, "na", 1)
    nb_v = _orders_range(nb, "nb", 1)
    nk_v = _orders_range(nk, "nk", 1)
    _check_excitation(eu, ey, "data")
    _check_excitation(vu, vy, "validation")
    eu, ey, _ = _detrend(eu, ey, detrend)
    vu, vy, _ = _detrend(vu, vy, detrend)

    na_max, lag_max = int(na_v.max()), int(nk_v.max() + nb_v.max() - 1)
    n0_max = max(na_max, lag_max)
    for name, n in (("data", ey.shape[0]), ("validation", vy.shape[0])):
        if n - n0_max <= na_max + int(nb_v.max()):
            raise IdentificationError(
                f"{name}: {n} samples are too few for the largest structure"
                f" (na={na_max}, nb={int(nb_v.max())}, nk={int(nk_v.max())})"
            )

    est = _SharedQR(eu, ey, na_max, lag_max)
    val = est if validation is None else _SharedQR(vu, vy, na_max, lag_max)
    tol = max(ey.shape[0], 1) * np.finfo(float).eps

    v_spread = float(np.linalg.norm(vy - vy.mean()))
    rows = []
    for ia in na_v:
        for ib in nb_v:
            for ik in nk_v:
                # columns of [Phi_max | y]: y lags 1..ia, u lags ik..ik+ib-1, then y
                cols = np.concatenate([np.arange(ia), na_max + ik - 1 + np.arange(ib),
                                       [na_max + lag_max]])
                n0 = max(int(ia), int(ik + ib - 1))
                d = int(ia + ib)
                r = _r_factor(np.asfortranarray(est.rows(n0, cols)))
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
                    b_s = np.concatenate([np.zeros(ik), theta[ia:]])
                    with np.errstate(over="ignore", invalid="ignore"):
                        fit = fit_percent(vy, _simulate_from_data(a_s, b_s, vu, vy))
                    if not math.isfinite(fit):  # unstable structure: simulation diverged
                        fit = -math.inf
                rows.append((ia, ib, ik, d, loss_e, loss_v, n_v, pfit, fit, theta))
    return pd.DataFrame(
        rows,
        columns=["na", "nb", "nk", "n_parameters", "loss_estimation", "loss_validation",
                 "n_validation", "prediction_fit_percent", "fit_percent", "parameters"],
    ).astype({"na": int, "nb": int, "nk": int, "n_parameters": int})


class _SharedQR:
    """One Householder QR of the max-lag augmented matrix [Phi_max | y], shared by
    every structure of a grid.

    ``Phi_max`` holds the y lags 1..na_max and u lags 1..lag_max over all rows
    (zero before the record start; a structure only reads rows t >= its own n0,
    where its columns are exact). Over the rows every structure shares
    (t >= n0_max), ``[Phi_max | y] = Q R``; a structure's own matrix over rows
    t >= n0 is then, up to the orthogonal Q, ``[R[:, cols]; leading rows
    n0..n0_max-1]`` — at most (p + 1) + n0_max rows, so its R factor, estimate and
    residual norm come from a tiny QR, with no squared condition number and no
    cancellation in the loss (unlike Gram-matrix sub-selection).
    """

    def __init__(self, u: np.ndarray, y: np.ndarray, na_max: int, lag_max: int):
        n = y.shape[0]
        p = na_max + lag_max
        aug = np.zeros((n, p + 1), order="F")
        for i in range(1, na_max + 1):
            aug[i:, i - 1] = -y[: n - i]
        for lag in range(1, lag_max + 1):
            aug[lag:, na_max + lag - 1] = u[: n - lag]
        aug[:, p] = y
        m = max(na_max, lag_max)
        self.head = np.ascontiguousarray(aug[:m])
        self.r_tail = _r_factor(aug[m:])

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
