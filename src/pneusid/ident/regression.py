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

Trends (MATLAB ``detrend``/``getTrend``/``retrend``) are estimated on the
estimation data and *applied* to the validation data: removing the validation
set's own mean would hand the model information about the data it is judged on.

Validation figures follow the toolbox definitions (``compare``, ``predict``,
``fpe``, ``aic``, ``resid``, ``arxstruc``, ``selstruc``, ``delayest``); each
function below says which one it follows and where it departs from it. The
figures of every other structure (:mod:`pneusid.ident.output_error`, :mod:`pneusid.ident.block_oriented`,
:mod:`pneusid.ident.polynomial_narx`) are computed by :func:`figures_of` here, so "fit %",
"loss" and "AIC" mean the same for all of them; :class:`IdentifiedModel` is
what every result shares, its ``verdict`` (:mod:`pneusid.ident.verdict`) included.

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
from typing import Any, ClassVar, NamedTuple

import numpy as np
import pandas as pd
import scipy.linalg
import scipy.special

from pneusid import _validate as v
from pneusid._lfilter import lfilter
from pneusid.errors import IdentificationError, ParameterError, ParameterTypeError
from pneusid.model import ComposedModel, Offsets, PolynomialModel, polynomials

__all__ = [
    "DEFAULT_MAX_LAG",
    "RESID_CONFIDENCE",
    "ArxResult",
    "Figures",
    "IdentifiedModel",
    "InformationCriteria",
    "ResidualTest",
    "Trend",
    "arx",
    "arxstruc",
    "selstruc",
    "delayest",
    "compare",
    "figures_of",
    "polynomial_figures",
    "fit_percent",
    "information_criteria",
    "predict",
    "regressor_matrix",
    "resid",
    "simulate",
]

#: Lags of the residual tests (MATLAB ``resid``'s default M = 25).
DEFAULT_MAX_LAG = 25
#: Confidence level of the residual tests' bands (MATLAB ``resid``'s 99 %).
RESID_CONFIDENCE = 0.99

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
    MATLAB's ``detrend``/``getTrend`` keeps it so models can be retrended, and as
    ``detrend(zv, T)`` applies it to other data (:meth:`remove`).

    Examples
    --------
    >>> t = Trend("mean", u_offset=1.0, u_slope=0.0, y_offset=2.0, y_slope=0.0)
    >>> t.retrend_output(np.zeros(3))
    array([2., 2., 2.])
    >>> t.remove(np.array([1.0, 2.0]), np.array([2.0, 2.5]))
    (array([0., 1.]), array([0. , 0.5]))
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

    def remove(self, u: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(u, y)`` less this trend (MATLAB ``detrend(data, T)``), sample k of each from k = 0."""
        if self.kind == "none":
            return u, y
        return u - self.u_trend(u.shape[0]), y - self.y_trend(y.shape[0])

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

    ``auto_pass``: every lag 1..M inside its band; ``cross_pass``: every lag
    -M..M (MATLAB's plot); ``cross_past_pass``: every lag 0..M -- the lags that
    judge a model, since "correlation between residuals and input for negative
    lags is not necessarily an indication of an inaccurate model" (MATLAB,
    "What Is Residual Analysis?": it is feedback in the data).

    The per-lag bands are what MATLAB draws; as a decision they test M or M + 1
    lags each at 99 %, so a correct model fails one of them about a fifth of
    the time. The joint tests of Ljung (System Identification, 2nd ed.,
    section 16.6) hold the stated level for all lags together and are what
    :mod:`pneusid.ident.verdict` uses: ``whiteness_statistic`` =
    ``N sum_{tau=1..M} r_e(tau)^2 / r_e(0)^2``, chi-square with M degrees of
    freedom for white residuals (eq. 16.65); ``independence_statistic`` =
    ``N r^T P^-1 r`` with ``r`` the normalised cross-correlations at lags 0..M and
    ``P`` their covariance (``P_ij = sum_k rho_e(k) rho_u(k + i - j)``, the
    matrix form of the band above), chi-square with M + 1 degrees of freedom
    (``independence_dof``: the rank of P) when the residuals do not depend on
    past inputs. ``*_limit`` is the chi-square quantile at ``confidence``.

    How much the correlations are worth: ``input_explained_share`` is the share
    of the residuals' energy that a linear filter of the inputs at lags 0..M
    would explain (the least-squares fit of e on those inputs, from the same
    correlations: ``r^T R_u^-1 r`` with R_u the input's Toeplitz covariance), and
    ``own_explained_share`` the share an AR(M) model of the residuals would
    (Yule-Walker). A test can be significant and its correlation still worth
    nothing: :class:`Figures` turns both into points of fit.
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
    cross_past_pass: bool = True
    whiteness_statistic: float = math.nan
    whiteness_limit: float = math.nan
    whiteness_pass: bool = True
    independence_statistic: float = math.nan
    independence_limit: float = math.nan
    independence_pass: bool = True
    independence_dof: int = 0
    input_explained_share: float = 0.0
    own_explained_share: float = 0.0

    @property
    def max_lag(self) -> int:
        """M, the largest lag tested."""
        return int(self.lags[-1])

    @property
    def worst_auto(self) -> tuple[int, float]:
        """(lag, |r_e| / band) of the largest auto-correlation over lags 1..M."""
        m = self.max_lag
        ratio = np.abs(self.auto[m + 1:]) / self.auto_bound
        i = int(np.argmax(ratio))
        return i + 1, float(ratio[i])

    @property
    def worst_cross_past(self) -> tuple[int, float]:
        """(lag, |r_eu| / band) of the largest input-residual correlation over lags 0..M."""
        m = self.max_lag
        ratio = np.abs(self.cross[m:]) / self.cross_bound if self.cross_bound > 0 else np.full(m + 1, np.inf)
        i = int(np.argmax(ratio))
        return i, float(ratio[i])


@dataclass(frozen=True, eq=False)
class Figures:
    """Validation figures of a model on one data set (estimation or validation).

    ``fit_percent`` is the free-run simulation fit (``compare`` default),
    ``prediction_fit_percent`` the ``prediction_horizon``-step-ahead prediction
    fit (``compare(data, sys, k)``). ``loss`` and the information criteria use the
    one-step prediction errors over the rows of this data set that have a full
    past. ``simulated`` and ``predicted`` are the model outputs (in the units of
    the model's deviations, the same length as the data); ``residuals`` the
    one-step errors (for an output-error model, whose noise model is 1, they
    are the simulation errors).

    ``independence_effect_percent`` and ``whiteness_effect_percent``: the points
    of fit (NRMSE, of the predictor whose errors the residuals are) that
    explaining the residuals' correlation with past inputs, or with their own
    past, would add -- the size of what the residual tests detect
    (:class:`ResidualTest`'s explained shares, against ``||y - mean(y)||``).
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
    independence_effect_percent: float = 0.0
    whiteness_effect_percent: float = 0.0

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


@dataclass(frozen=True, eq=False, kw_only=True)
class IdentifiedModel(ComposedModel):
    """What every identification result shares, whatever its structure.

    :class:`ArxResult` (``arx``, ``arx-integrator``), :class:`pneusid.ident.output_error.OeResult`,
    :class:`pneusid.ident.block_oriented.HammersteinResult` and
    :class:`pneusid.ident.polynomial_narx.NarxResult` all have: ``model`` (a
    :class:`pneusid.model.PolynomialModel`: the estimate itself, or for NARX its
    linearisation at the operating point), ``structure``, ``offsets``,
    ``parameters`` with ``covariance`` and ``std_errors``, ``condition_number``,
    ``estimation`` and ``validation`` :class:`Figures` (the latter None without
    validation data), the MATLAB figures of the data the model is judged on
    (``figures``, ``fit_percent``; ``loss``, ``fpe``, ``aic`` ... on the
    estimation data, as MATLAB's ``arx`` report gives them), and ``verdict``
    (:func:`pneusid.ident.verdict.judge`, computed on first access).

    Attributes
    ----------
    model : pneusid.model.PolynomialModel
    parameters : ndarray, shape (d,)
        The estimate (names in ``parameter_names``).
    covariance : ndarray, shape (d, d)
    noise_variance : float
        ``V N / (N - d)`` of the residuals the estimate minimised.
    trend : Trend
        What was removed from the estimation data (MATLAB ``getTrend``).
    validation_trend : Trend or None
        What was removed from the validation data: the estimation data's own
        ``trend`` (MATLAB ``detrend(zv, getTrend(ze))``), or None without
        validation data.
    condition_number : float
        Of the column-scaled regression (or Jacobian) at the estimate.

    Subclasses provide ``parameter_names``, ``whiteness_applies``, the figures
    of one data set (``_figures_on``) and the simulation methods
    :meth:`simulate_deviations` and :meth:`predict_deviations` that
    :func:`compare` uses.
    """

    model: PolynomialModel
    parameters: np.ndarray
    covariance: np.ndarray = field(repr=False)
    noise_variance: float
    trend: Trend
    validation_trend: Trend | None = field(default=None, repr=False)
    condition_number: float = math.nan
    # (u, y[, residuals]) deviations of the estimation and validation data and the
    # figure options; the figures are computed from them on first access (cached).
    _data: tuple = field(default=(), repr=False, compare=False)
    _validation_data: tuple | None = field(default=None, repr=False, compare=False)
    _figure_options: dict = field(default_factory=dict, repr=False, compare=False)

    #: Whether the residual whiteness test judges the model: False for output
    #: error (its noise model is 1; MATLAB: "for OE models ... pay less
    #: attention to the results of the whiteness of e").
    whiteness_applies: ClassVar[bool] = True

    def _figures_on(self, u: np.ndarray, y: np.ndarray, residuals: np.ndarray | None = None) -> Figures:
        raise NotImplementedError  # each structure computes its own outputs (figures_of does the rest)

    @functools.cached_property
    def estimation(self) -> Figures:
        """Figures on the estimation data (deviations); computed on first access."""
        return self._figures_on(*self._data)

    @functools.cached_property
    def validation(self) -> Figures | None:
        """Figures on the validation data (deviations), or None; computed on first access."""
        return None if self._validation_data is None else self._figures_on(*self._validation_data)

    @property
    def structure(self) -> str:
        """The model structure: arx, arx-integrator, oe, narx or hammerstein (the model's)."""
        return self.model.structure

    @property
    def n_parameters(self) -> int:
        """d, the number of estimated parameters (FPE/AIC use it)."""
        return int(np.asarray(self.parameters).size)

    @property
    def std_errors(self) -> np.ndarray:
        """Standard deviations of ``parameters`` (sqrt of the covariance diagonal)."""
        return np.sqrt(np.maximum(np.diag(self.covariance), 0.0))

    @property
    def figures(self) -> Figures:
        """The validation figures when validation data was given, else the
        estimation figures."""
        return self.validation if self.validation is not None else self.estimation

    @property
    def figures_data(self) -> str:
        """Which data :attr:`figures` are on: "validation" or "estimation"."""
        return "validation" if self.validation is not None else "estimation"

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

    def deviations(self, u: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Measured ``(u, y)`` as the model's deviations: the estimation data's trend
        (``self.trend``), then the rest of the operating point ``offsets`` (what an
        intercept or an output offset added), removed."""
        ud, yd = self.trend.remove(np.asarray(u, dtype=float), np.asarray(y, dtype=float))
        return ud - (self.offsets.u0 - self.trend.u_offset), yd - (self.offsets.y0 - self.trend.y_offset)

    @functools.cached_property
    def verdict(self):
        """Accept, caution or reject, with the reasons and the checks (:func:`pneusid.ident.verdict.judge`)."""
        from pneusid.ident.verdict import judge

        return judge(self)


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
        return _first_row(self.na + int(self.integrator), self.nb, self.nk)

    def _figures_on(self, u: np.ndarray, y: np.ndarray, residuals: np.ndarray | None = None) -> Figures:
        return polynomial_figures(self.a, self.b, u, y, n0=self._n0, n_parameters=self.n_parameters,
                                  residuals=residuals, **self._figure_options)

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


# ---------------------------------------------------------------------------
# Input helpers (one per kind of input)
# ---------------------------------------------------------------------------


class _Data(NamedTuple):
    u: np.ndarray
    y: np.ndarray
    ts_s: float | None
    input_unit: str | None
    output_unit: str | None


def _is_runlog(obj: Any) -> bool:
    return hasattr(obj, "data") and hasattr(obj, "ts_s") and isinstance(
        getattr(obj, "data"), pd.DataFrame
    )


def _is_iddata(obj: Any) -> bool:
    from pneusid.ident.iddata import IdData

    return isinstance(obj, IdData)


def _as_signal(x: Any, name: str) -> np.ndarray:
    return v.signal(x, name, min_samples=1)


def _as_data(u: Any, y: Any, name: str) -> _Data:
    """(u, y, ts or None, units or None) from a RunLog, an IdData or two arrays; lengths checked."""
    if _is_runlog(u) or _is_iddata(u):
        if y is not None:
            raise ParameterTypeError(f"{name}: pass either a RunLog/IdData or (u, y), not both")
        if _is_iddata(u):
            return _Data(np.asarray(u.u, dtype=float), np.asarray(u.y, dtype=float), float(u.ts_s),
                         u.input_unit, u.output_unit)
        data = u.data
        for col in ("u_pwm", "position_mm"):
            if col not in data.columns:
                raise ParameterError(f"{name}: log {getattr(u, 'path', '')} has no column {col!r}")
        uu = _as_signal(data["u_pwm"].to_numpy(dtype=float), f"{name} u_pwm")
        yy = _as_signal(data["position_mm"].to_numpy(dtype=float), f"{name} position_mm")
        return _Data(uu, yy, float(u.ts_s), None, None)
    if y is None:
        raise ParameterTypeError(f"{name}: y is missing (give u and y arrays, a RunLog or an IdData)")
    uu = _as_signal(u, "u" if name == "data" else f"{name} u")
    yy = _as_signal(y, "y" if name == "data" else f"{name} y")
    if uu.shape[0] != yy.shape[0]:
        raise ParameterError(
            f"{name}: u and y must have the same length; got len(u)={uu.shape[0]}, len(y)={yy.shape[0]}"
        )
    return _Data(uu, yy, None, None, None)


def _as_pair(u: Any, y: Any, name: str) -> tuple[np.ndarray, np.ndarray, float | None]:
    """(u, y, ts or None) from a RunLog, an IdData or two arrays (see :func:`_as_data`)."""
    d = _as_data(u, y, name)
    return d.u, d.y, d.ts_s


def _validation_pair(validation: Any, ts_s: float | None) -> tuple[np.ndarray, np.ndarray]:
    """The (u, y) of validation data given as a RunLog, an IdData or a (u, y) pair."""
    if _is_runlog(validation) or _is_iddata(validation):
        d = _as_data(validation, None, "validation")
        if ts_s is not None and not math.isclose(d.ts_s, ts_s, rel_tol=1e-6):
            raise ParameterError(
                f"validation data sample time {d.ts_s} s differs from the estimation ts {ts_s} s"
            )
        return d.u, d.y
    if isinstance(validation, (tuple, list)) and len(validation) == 2:
        d = _as_data(validation[0], validation[1], "validation")
        return d.u, d.y
    raise ParameterTypeError(
        f"validation must be a RunLog, an IdData or a (u, y) pair; got {v.describe(validation)}"
    )


def _estimation_and_validation(u: Any, y: Any, ts: Any, validation: Any, split: Any):
    """The estimation data (a :class:`_Data`, ts checked) and the validation pair or None."""
    data = _as_data(u, y, "data")
    if ts is None:
        if data.ts_s is None:
            raise ParameterTypeError("ts (sample time in seconds) is needed with array data")
        ts_s = data.ts_s
    else:
        ts_s = v.positive(ts, "ts")
        if data.ts_s is not None and not math.isclose(ts_s, data.ts_s, rel_tol=1e-9):
            raise ParameterError(f"ts={ts_s} disagrees with the log's sample time {data.ts_s}")
    if validation is not None and split is not None:
        raise ParameterTypeError("give either validation= or split=, not both")
    uu, yy, val_pair = data.u, data.y, None
    if split is not None:
        split = v.real(split, "split", minimum=0.0, maximum=1.0, include_minimum=False,
                       include_maximum=False)
        cut = int(round(split * uu.shape[0]))
        val_pair = (uu[cut:], yy[cut:])
        uu, yy = uu[:cut], yy[:cut]
    elif validation is not None:
        val_pair = _validation_pair(validation, data.ts_s)
    return data._replace(u=uu, y=yy, ts_s=ts_s), val_pair


def _units(data: _Data) -> dict:
    """Keyword arguments of PolynomialModel for the units the data carry (the rig's by default)."""
    out = {}
    if data.input_unit is not None:
        out["input_unit"] = data.input_unit
    if data.output_unit is not None:
        out["output_unit"] = data.output_unit
    return out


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
    cols, signs, _ = _regression_view(u, y, na, nb, nk)
    return np.column_stack([c * s for c, s in zip(cols, signs)]) if cols else np.empty((0, 0))


def _trend(u: np.ndarray, y: np.ndarray, kind: str | None) -> Trend:
    """The trend of kind `kind` of the estimation data (MATLAB ``getTrend`` after ``detrend``)."""
    v.choice(kind, "detrend", _DETREND_KINDS)
    if kind in (None, "none"):
        return Trend("none", 0.0, 0.0, 0.0, 0.0)
    if kind == "mean":
        return Trend("mean", float(u.mean()), 0.0, float(y.mean()), 0.0)
    k = np.arange(u.shape[0], dtype=float)
    (us, uo), (ys, yo) = np.polyfit(k, np.column_stack([u, y]), 1).T
    return Trend("linear", float(uo), float(us), float(yo), float(ys))


def _detrend(u: np.ndarray, y: np.ndarray, kind: str | None) -> tuple[np.ndarray, np.ndarray, Trend]:
    """Remove a data set's own trend (MATLAB ``detrend``); returns the trend too."""
    trend = _trend(u, y, kind)
    ud, yd = trend.remove(u, y)
    return ud, yd, trend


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
    with np.errstate(over="ignore", invalid="ignore"):
        value = float(100.0 * (1.0 - np.linalg.norm(y - y_hat) / np.linalg.norm(y - y.mean())))
    return value if math.isfinite(value) else -math.inf  # a diverged simulation fits nothing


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
    val, n, d = float(loss), int(n_samples), int(n_parameters)
    log_v = math.log(val) if val > 0 else -math.inf
    const = n * (math.log(2.0 * math.pi) + 1.0)
    aic = n * log_v + 2 * d + const
    return InformationCriteria(
        loss=val,
        n_samples=n,
        n_parameters=d,
        fpe=val * (1 + d / n) / (1 - d / n) if d < n else math.inf,
        aic=aic,
        naic=log_v + 2 * d / n,
        aicc=aic + 2 * d * (d + 1) / (n - d - 1) if n - d - 1 > 0 else math.inf,
        bic=n * log_v + const + d * math.log(n),
    )


# An impulse response that has decayed below this (relative to its peak) is
# taken as zero from there on: the rest would only be subnormal numbers, whose
# arithmetic is a hundred times slower on x86 and changes nothing.
_DECAYED = 1e-18
_IMPULSE_CHUNK = 4096


def _impulse_response(a: np.ndarray, n: int) -> np.ndarray:
    """h(k), k = 0..L-1, of 1/A(q) (L <= n): cut where a stable A's response has
    decayed below ``_DECAYED`` of its peak (the rest is zero to double precision)."""
    impulse = np.zeros(min(n, _IMPULSE_CHUNK))
    impulse[0] = 1.0
    state = np.zeros(a.size - 1)
    parts, peak, done = [], 0.0, 0
    while done < n:
        m = min(_IMPULSE_CHUNK, n - done)
        chunk, state = lfilter([1.0], a, impulse[:m] if done == 0 else np.zeros(m), zi=state)
        parts.append(chunk)
        done += m
        peak = max(peak, float(np.max(np.abs(chunk))))
        if not math.isfinite(peak):  # diverged: the free run is meaningless from here
            return np.full(n, np.nan)
        tail = max(float(np.max(np.abs(chunk[-a.size:]))), float(np.max(np.abs(state), initial=0.0)))
        if tail <= _DECAYED * peak:
            break
    return np.concatenate(parts)


def _initial_state_fit(a: np.ndarray, b: np.ndarray, u: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Free run with the initial filter state fitted to y (MATLAB ``compare``'s ``'e'``).

    The zero-input response from the transposed-direct-form-II state ``e_i`` is
    the impulse response h of 1/A delayed by i samples, so the least-squares
    state solves ``min || y - forced - [h, q^-1 h, ...] z0 ||``: one IIR filter
    for h (cut where it has decayed), and for a stable model only the rows where
    h lives take part (the others are zero in every column).
    """
    n = u.shape[0]
    n_state = max(a.size, b.size) - 1
    forced = lfilter(b, a, u)
    if n_state == 0:
        return forced
    a_full = np.concatenate([a, np.zeros(n_state + 1 - a.size)])
    h = _impulse_response(a_full, n)
    rows = min(n, h.size + n_state)
    target = (y - forced)[:rows]
    cols = []
    for i in range(n_state):  # h delayed by i samples, zero where it has decayed
        col = np.zeros(rows)
        m = min(h.size, rows - i)
        col[i:i + m] = h[:m]
        cols.append(col)
    if rows <= _TSQR_BLOCK_ROWS:
        z0, *_ = np.linalg.lstsq(np.column_stack(cols), target, rcond=None)
    else:  # a long response (an integrator, a slow or unstable pole): blocked QR
        r = _r_factor_blocked(cols, np.ones(n_state), target)
        z0, *_ = np.linalg.lstsq(r[:n_state, :n_state], r[:n_state, n_state], rcond=None)
    out = forced.copy()
    out[:rows] += sum(z0[i] * cols[i] for i in range(n_state))
    return out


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
    if initial != "zero":
        if y is None:
            raise ParameterTypeError(f"simulate(initial={initial!r}) needs the measured output y")
        y = _as_signal(y, "y")
        if y.shape[0] != u.shape[0]:
            raise ParameterError(
                f"u and y must have the same length; got len(u)={u.shape[0]}, len(y)={y.shape[0]}"
            )
    return _simulate(a, b, u, initial, y)


def _simulate(a: np.ndarray, b: np.ndarray, u: np.ndarray, initial: str, y: np.ndarray | None) -> np.ndarray:
    """:func:`simulate` on checked arrays (the figures call it on their own data)."""
    if initial == "zero":
        return lfilter(b, a, u)
    if initial == "data":
        return _simulate_from_data(a, b, u, y)
    with np.errstate(over="ignore", invalid="ignore"):
        return _initial_state_fit(a, b, u, y)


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
    forced = np.convolve(u, b)[:n]  # B(q) u(t), exact for t >= n0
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


# Samples per block of the residual correlations: the three signals' blocks
# stay in the CPU cache while all 2M + 1 lags are summed over them.
_CORRELATION_BLOCK = 16384


def _correlations(e: np.ndarray, u: np.ndarray, max_lag: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Biased covariances (1/N) sum_t x(t + tau) z(t): r_e at tau = -M..M, r_u at
    tau = -2M..2M (the joint independence test needs them), r_eu at tau = -M..M.

    One dot product per lag and block of samples, so that each block is read
    from cache many times rather than each whole signal from memory; for
    M << N this beats the O(N log N) FFT of the full correlations.
    """
    n = e.shape[0]
    m = min(max_lag, n - 1)
    m2 = min(2 * max_lag, n - 1)
    re = np.zeros(2 * max_lag + 1)
    ru = np.zeros(4 * max_lag + 1)
    reu = np.zeros(2 * max_lag + 1)
    for start in range(0, n, _CORRELATION_BLOCK):
        stop = min(start + _CORRELATION_BLOCK, n)
        for tau in range(0, m2 + 1):
            hi = min(stop, n - tau)  # t + tau < n
            if hi > start:
                ru[2 * max_lag + tau] += u[start + tau:hi + tau] @ u[start:hi]
                if tau <= m:
                    re[max_lag + tau] += e[start + tau:hi + tau] @ e[start:hi]
                    reu[max_lag + tau] += e[start + tau:hi + tau] @ u[start:hi]
            if 0 < tau <= m:
                lo = max(start, tau)  # t - tau >= 0
                if stop > lo:
                    reu[max_lag - tau] += e[lo - tau:stop - tau] @ u[lo:stop]
    re[:max_lag] = re[:max_lag:-1]  # symmetric
    ru[:2 * max_lag] = ru[:2 * max_lag:-1]
    return re / n, ru / n, reu / n


def _chi2_limit(dof: int, confidence: float) -> float:
    """The `confidence` quantile of the chi-square distribution with `dof` degrees of freedom."""
    return float(scipy.special.chdtri(dof, 1.0 - confidence))


def resid(e: Any, u: Any, *, max_lag: int = DEFAULT_MAX_LAG, confidence: float = RESID_CONFIDENCE) -> ResidualTest:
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
    the cross test when every lag -max_lag..max_lag is (``cross_past_pass``:
    every lag 0..max_lag, the influence of past inputs).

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
    return _resid(e, u, max_lag, confidence)


def _resid(e: np.ndarray, u: np.ndarray, max_lag: int, confidence: float) -> ResidualTest:
    """:func:`resid` on checked arrays."""
    n = e.shape[0]
    z = float(scipy.special.ndtri(0.5 + confidence / 2.0))  # the normal quantile
    re, ru_wide, reu = _correlations(e, u, max_lag)
    ru = ru_wide[max_lag:3 * max_lag + 1]
    re0, ru0 = re[max_lag], ru[max_lag]
    if re0 <= 0.0 or ru0 <= 0.0:
        raise IdentificationError("resid: residuals or input are identically zero")
    auto = re / re0
    cross = reu / math.sqrt(re0 * ru0)
    p = float(np.sum(re * ru))
    auto_bound = z / math.sqrt(n)
    cross_bound = z * math.sqrt(max(p, 0.0) / (n * re0 * ru0))
    lags = np.arange(-max_lag, max_lag + 1)
    # Ljung's joint tests (section 16.6): Box-Pierce whiteness, and the cross-correlations
    # at lags 0..M weighed by the inverse of their covariance P.
    white_stat = float(n * np.sum(auto[max_lag + 1:] ** 2))
    c = np.correlate(ru_wide / ru0, re / re0, mode="valid")  # c(d) = sum_k rho_e(k) rho_u(k + d), d = -M..M
    p_matrix = scipy.linalg.toeplitz(c[max_lag:])
    w, vecs = np.linalg.eigh(p_matrix)
    keep = w > max(w.max(), 0.0) * 1e-10
    proj = vecs[:, keep].T @ cross[max_lag:]
    indep_stat = float(n * np.sum(proj ** 2 / w[keep])) if keep.any() else math.inf
    dof = int(np.count_nonzero(keep))
    white_limit, indep_limit = _chi2_limit(max_lag, confidence), _chi2_limit(max(dof, 1), confidence)
    input_share = _explained_share(ru_wide[2 * max_lag:3 * max_lag + 1], reu[max_lag:], re0)
    own_share = _explained_share(re[max_lag:2 * max_lag], re[max_lag + 1:], re0)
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
        cross_past_pass=bool(np.all(np.abs(cross[max_lag:]) <= cross_bound)),
        whiteness_statistic=white_stat,
        whiteness_limit=white_limit,
        whiteness_pass=bool(white_stat <= white_limit),
        independence_statistic=indep_stat,
        independence_limit=indep_limit,
        independence_pass=bool(indep_stat <= indep_limit),
        independence_dof=dof,
        input_explained_share=input_share,
        own_explained_share=own_share,
    )


def _explained_share(cov: np.ndarray, cross: np.ndarray, energy: float) -> float:
    """Share of `energy` (r_e(0)) explained by regressing e on signals whose covariance
    Toeplitz matrix has first column `cov` and whose covariances with e are `cross`:
    ``cross^T toeplitz(cov)^-1 cross / energy`` (the normal equations of the fit, from
    correlations; rank-limited like the test above), in [0, 1]."""
    w, vecs = np.linalg.eigh(scipy.linalg.toeplitz(cov))
    keep = w > max(w.max(), 0.0) * 1e-10
    if not keep.any():
        return 0.0
    proj = vecs[:, keep].T @ cross
    return float(min(max(np.sum(proj ** 2 / w[keep]) / energy, 0.0), 1.0))


def _residuals(a: np.ndarray, b: np.ndarray, u: np.ndarray, y: np.ndarray, n0: int) -> np.ndarray:
    """One-step errors e(t) = A(q) y(t) - B(q) u(t), t = n0..N-1 (= y - Phi theta).

    Two FIR filters; np.convolve's direct loop is the fastest of them (scipy's
    lfilter with a = [1] goes through apply_along_axis)."""
    n = y.shape[0]
    e = np.convolve(y, a)[n0:n]
    e -= np.convolve(u, b)[n0:n]
    return e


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
        out[n0:] = lfilter(b, a, u[n0:], zi=zi)[0]
    elif n0 == 0:
        out = lfilter(b, a, u)
    return out


def figures_of(y: np.ndarray, *, simulated: np.ndarray, predicted: np.ndarray, residuals: np.ndarray,
               residual_input: np.ndarray, n_parameters: int, horizon: int, initial: str,
               max_lag: int) -> Figures:
    """The MATLAB figures of any model from its outputs on one data set.

    The one definition every structure's figures use: free-run fit of
    `simulated` and k-step fit of `predicted` (:func:`fit_percent`), the loss
    and criteria of `residuals` with d = `n_parameters`
    (:func:`information_criteria`), and the residual tests of `residuals`
    against `residual_input` (the input samples aligned with them, :func:`resid`).

    Parameters
    ----------
    y : ndarray, shape (N,)
        Measured output (deviations).
    simulated, predicted : ndarray, shape (N,), keyword-only
        The model's free-run and `horizon`-step outputs.
    residuals : ndarray, shape (M,), keyword-only
        One-step prediction errors over the samples with a full past.
    residual_input : ndarray, shape (M,), keyword-only
        The input at the same samples.
    n_parameters, horizon : int, keyword-only
    initial : str, keyword-only
        The initial conditions the free run used (recorded).
    max_lag : int, keyword-only
        Lags of the residual tests.

    Returns
    -------
    Figures

    Examples
    --------
    >>> y = np.array([0.0, 1.0, 0.0, 1.0, 0.0, 1.0])
    >>> f = figures_of(y, simulated=y, predicted=y, residuals=np.array([0.1, -0.1, 0.2, 0.0]),
    ...                residual_input=np.array([1.0, 0.0, 1.0, 0.0]), n_parameters=1, horizon=1,
    ...                initial="zero", max_lag=2)
    >>> f.fit_percent, round(f.loss, 4), f.criteria.n_samples
    (100.0, 0.015, 4)
    """
    crit = information_criteria(float(np.mean(residuals * residuals)), residuals.shape[0], n_parameters)
    test = _resid(np.asarray(residuals, dtype=float), np.asarray(residual_input, dtype=float), max_lag,
                  RESID_CONFIDENCE)
    spread = float(np.linalg.norm(y - y.mean()))
    norm_e = float(np.linalg.norm(residuals))

    def effect(share: float) -> float:  # points of fit gained if that share of ||e||^2 were explained
        return 100.0 * norm_e * (1.0 - math.sqrt(1.0 - share)) / spread if spread > 0 else 0.0

    return Figures(
        n_samples=int(y.shape[0]),
        fit_percent=fit_percent(y, simulated),
        prediction_fit_percent=fit_percent(y, predicted),
        prediction_horizon=horizon,
        initial=initial,
        criteria=crit,
        residual_test=test,
        simulated=simulated,
        predicted=predicted,
        residuals=residuals,
        independence_effect_percent=effect(test.input_explained_share),
        whiteness_effect_percent=effect(test.own_explained_share),
    )


def polynomial_figures(a, b, v, y, *, n0: int, n_parameters: int, horizon: int, initial: str, max_lag: int,
                       u=None, output_error: bool = False, residuals=None) -> Figures:
    """Figures of a polynomial model B/A driven by `v`, on output deviations `y`.

    The one computation of the figures of every polynomial structure
    (:func:`arx`, :mod:`pneusid.ident.output_error`, :mod:`pneusid.ident.block_oriented`,
    :func:`pneusid.ident.assessment.assess`). With ``output_error=False`` (noise model
    1/A) the one-step errors are ``e = A y - B v`` over ``t >= n0`` and the
    k-step predictor is :func:`predict`'s; with ``output_error=True`` (noise
    model 1) the predictor is the free run itself and ``e = y - y_sim`` over
    all samples. The residual tests correlate `e` with `u` (the measured input
    deviations; default `v`): for a Hammerstein model what the residuals must
    not hold is anything the command explains.

    Parameters
    ----------
    a, b : ndarray
        MATLAB-layout polynomials (position form for an integrator).
    v : ndarray, shape (N,)
        The input the polynomials see (``f(u)`` for a Hammerstein model).
    y : ndarray, shape (N,)
        Output deviations.
    n0, n_parameters, horizon, initial, max_lag : keyword-only
        First sample with a full past, d, k of the k-step fit, free-run
        initial conditions, lags of the residual tests.
    u : ndarray, shape (N,), keyword-only, optional
        Input deviations for the residual tests (default `v`).
    output_error : bool, keyword-only
    residuals : ndarray, keyword-only, optional
        The one-step errors when already known (the estimation data's, from the fit).

    Returns
    -------
    Figures
    """
    u = v if u is None else u
    sim = _simulate(a, b, v, initial, y)
    if output_error:
        e = y - sim if residuals is None else residuals
        return figures_of(y, simulated=sim, predicted=sim, residuals=e, residual_input=u,
                          n_parameters=n_parameters, horizon=horizon, initial=initial, max_lag=max_lag)
    e = _residuals(a, b, v, y, n0) if residuals is None else residuals
    if horizon == 1:  # the one-step predictor is y - e where the past is complete
        pred = y.copy()
        pred[n0:] = y[n0:] - e
    else:
        pred = predict(a, b, v, y, horizon)
    return figures_of(y, simulated=sim, predicted=pred, residuals=e, residual_input=u[n0:],
                      n_parameters=n_parameters, horizon=horizon, initial=initial, max_lag=max_lag)


def compare(model: IdentifiedModel, u: Any, y: Any = None, *, k: int | None = None,
            initial: str = "estimate") -> float:
    """Fit percent of an identified model on data (MATLAB ``compare``): free run
    (k None) or k-step prediction.

    The data are first brought to the model's deviations with its own trend and
    offsets (those estimated on its estimation data), as MATLAB's ``compare``
    sees data detrended with ``getTrend`` of the estimation data.

    Parameters
    ----------
    model : IdentifiedModel
        An :class:`ArxResult`, or any other identification result
        (:class:`pneusid.ident.output_error.OeResult`, ...).
    u, y : array_like, shape (N,), or a RunLog / IdData in `u`
    k : int or None, keyword-only
        Prediction horizon; None = free-run simulation.
    initial : {"estimate", "zero", "data"}, keyword-only
        Initial conditions of the free run (see :func:`simulate`).

    Returns
    -------
    float
        Fit in percent, :func:`fit_percent`, on the deviations.

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> u = rng.standard_normal(500)
    >>> y = simulate([1, -0.8], [0, 1.0], u)
    >>> m = arx(u, y, 1, 1, 1, 0.01)
    >>> round(compare(m, u, y), 6)
    100.0
    """
    if not isinstance(model, IdentifiedModel):
        raise ParameterTypeError(f"model must be an identification result (ArxResult, ...); got {v.describe(model)}")
    uu, yy, _ = _as_pair(u, y, "data")
    v.choice(initial, "initial", _INITIAL_CONDITIONS)
    uu, yy = model.deviations(uu, yy)
    if k is None:
        return fit_percent(yy, model.simulate_deviations(uu, yy, initial=initial))
    return fit_percent(yy, model.predict_deviations(uu, yy, v.integer(k, "k", minimum=1)))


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


def _regression_view(u, y, na, nb, nk, *, n0=None, intercept=False):
    """Column views of [Phi | y] over the regression rows t = n0..N-1 (no copy).

    ``n0`` defaults to ``max(na, nk + nb - 1)``; `intercept` appends a column of ones.
    """
    n = y.shape[0]
    if n0 is None:
        n0 = _first_row(na, nb, nk)
    cols = [y[n0 - i : n - i] for i in range(1, na + 1)]
    cols += [u[n0 - nk - j : n - nk - j] for j in range(nb)]
    signs = [-1.0] * na + [1.0] * nb
    if intercept:
        cols.append(np.broadcast_to(1.0, (n - n0,)))
        signs.append(1.0)
    return cols, np.asarray(signs), y[n0:]


def _rank_error(name, orders, rcond, tol):
    return IdentificationError(
        f"{name}: regression matrix for {orders} is rank-deficient (reciprocal "
        f"condition number {rcond:.1e} < {tol:.1e}): the input u is not persistently "
        "exciting for this order, or the order is too high for the data"
    )


def _solve(u, y, na, nb, nk, name, orders, *, n0=None, intercept=False):
    """Least squares for theta by QR; returns (theta, R11 with R11^T R11 = Phi^T Phi,
    the condition number of the column-scaled Phi)."""
    cols, signs, target = _regression_view(u, y, na, nb, nk, n0=n0, intercept=intercept)
    d = len(cols)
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
    return theta, r11, float(1.0 / rcond)


def _increments(y: np.ndarray) -> np.ndarray:
    """w(t) = y(t) - y(t-1), with w(0) = 0 (never a regression row: n0 >= 1)."""
    w = np.empty_like(y)
    w[0] = 0.0
    np.subtract(y[1:], y[:-1], out=w[1:])
    return w


def arx(u: Any, y: Any = None, na: Any = None, nb: Any = None, nk: Any = None,
        ts: Any = None, *, integrator: bool = False, intercept: bool = False,
        detrend: str | None = None, validation: Any = None,
        split: float | None = None, prediction_horizon: int = 1,
        initial: str = "estimate", max_lag: int = DEFAULT_MAX_LAG) -> ArxResult:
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
    ts : float
        Sample time in seconds (taken from the log for a RunLog or IdData).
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
        Non-numeric data or options (``na="3"``), missing ts or y.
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
    if (_is_runlog(u) or _is_iddata(u)) and y is not None and not hasattr(y, "__len__"):
        raise ParameterTypeError("arx(log, ...): with a RunLog or IdData pass na, nb, nk by keyword")
    data, val_pair = _estimation_and_validation(u, y, ts, validation, split)
    if na is None or nb is None or nk is None:
        raise ParameterTypeError(f"arx needs na, nb and nk; got na={na!r}, nb={nb!r}, nk={nk!r}")
    integrator = v.flag(integrator, "integrator")
    intercept = v.flag(intercept, "intercept")
    na = v.integer(na, "na", minimum=0 if integrator else 1)
    nb = v.integer(nb, "nb", minimum=1)
    nk = v.integer(nk, "nk", minimum=0)
    prediction_horizon = v.integer(prediction_horizon, "prediction_horizon", minimum=1)
    v.choice(initial, "initial", _INITIAL_CONDITIONS)
    max_lag = v.integer(max_lag, "max_lag", minimum=1)
    uu, yy = data.u, data.y

    orders = f"na={na}, nb={nb}, nk={nk}" + (" with an integrator" if integrator else "")
    n0 = _first_row(na + int(integrator), nb, nk)
    d = na + nb + int(intercept)
    for name, n in (("data", uu.shape[0]), ("validation", None if val_pair is None else val_pair[0].shape[0])):
        if n is not None and n - n0 <= d:
            raise IdentificationError(
                f"{'too few samples' if name == 'data' else 'validation data has too few samples'} for "
                f"{orders}: N={n} gives {max(n - n0, 0)} regression rows for {d} parameters (need more than {d})"
            )
    _check_excitation(uu, yy, "data")
    if val_pair is not None:
        _check_excitation(*val_pair, "validation")
    trend = _trend(uu, yy, detrend)
    ud, yd = trend.remove(uu, yy)

    target = _increments(yd) if integrator else yd
    theta, r11, cond = _solve(ud, target, na, nb, nk, "data", orders, n0=n0, intercept=intercept)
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
    e = _residuals(a, b, ud, yd, n0)  # = the regression's residuals (with the intercept folded in)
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
        offsets=Offsets(trend.u_offset + du, trend.y_offset + dy), integrator=integrator, **_units(data),
    )
    return ArxResult(
        model=model, na=na, nb=nb, nk=nk,
        parameters=theta, covariance=covariance, noise_variance=noise_variance,
        trend=trend, validation_trend=trend if val_pair is not None else None,
        intercept=c, condition_number=cond,
        _data=(ud, yd, e), _validation_data=val_data,
        _figure_options=dict(horizon=prediction_horizon, initial=initial, max_lag=max_lag),
    )


# ---------------------------------------------------------------------------
# Order selection
# ---------------------------------------------------------------------------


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
    else:
        vu, vy = _validation_pair(validation, None)
    integrator = v.flag(integrator, "integrator")
    na_v = _orders_range(na, "na", 0 if integrator else 1)
    nb_v = _orders_range(nb, "nb", 1)
    nk_v = _orders_range(nk, "nk", 0)
    _check_excitation(eu, ey, "data")
    _check_excitation(vu, vy, "validation")
    trend = _trend(eu, ey, detrend)
    eu, ey = trend.remove(eu, ey)
    vu, vy = trend.remove(vu, vy)
    shift = int(integrator)  # the increments need one more past sample
    et = _increments(ey) if integrator else ey
    vt = _increments(vy) if integrator else vy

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
                    if integrator:
                        a_s = np.convolve(a_s, [1.0, -1.0])
                    b_s = np.concatenate([np.zeros(ik), theta[ia:]])
                    with np.errstate(over="ignore", invalid="ignore"):
                        fit = fit_percent(vy, _simulate_from_data(a_s, b_s, vu, vy))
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
