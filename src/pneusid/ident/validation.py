"""Validation figures: fit %, loss, FPE, AIC, and the residual tests (MATLAB
``compare``, ``fpe``, ``aic``, ``resid``).

Each function says which toolbox definition it follows and where it departs
from it. The figures of every structure (:mod:`pneusid.ident.regression`,
:mod:`pneusid.ident.output_error`, :mod:`pneusid.ident.block_oriented`,
:mod:`pneusid.ident.polynomial_narx`, and :func:`pneusid.ident.assessment.assess`
for a model from elsewhere) are computed by :func:`figures_of` here, so "fit %",
"loss" and "AIC" mean the same for all of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg
import scipy.special

from pneusid import _validate as v
from pneusid.errors import IdentificationError, ParameterError
from pneusid.ident.data import as_signal
from pneusid.ident.simulation import one_step_errors, predict, simulate_arrays

__all__ = [
    "DEFAULT_MAX_LAG",
    "RESID_CONFIDENCE",
    "Figures",
    "InformationCriteria",
    "ResidualTest",
    "figures_of",
    "fit_percent",
    "information_criteria",
    "polynomial_figures",
    "resid",
]

#: Lags of the residual tests (MATLAB ``resid``'s default M = 25).
DEFAULT_MAX_LAG = 25
#: Confidence level of the residual tests' bands (MATLAB ``resid``'s 99 %).
RESID_CONFIDENCE = 0.99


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


def rmse_or_inf(e: np.ndarray) -> float:
    """The RMS of the errors `e`; inf when it is not finite (a free run that diverged), silently:
    the score a search keeps candidates by."""
    with np.errstate(over="ignore", invalid="ignore"):
        value = float(np.sqrt(np.mean(e * e)))
    return value if math.isfinite(value) else math.inf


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
    e = as_signal(e, "e")
    u = as_signal(u, "u")
    if e.shape[0] != u.shape[0]:
        raise ParameterError(
            f"e and u must have the same length; got len(e)={e.shape[0]}, len(u)={u.shape[0]}"
        )
    max_lag = v.integer(max_lag, "max_lag", minimum=1)
    confidence = v.real(confidence, "confidence", minimum=0.0, maximum=1.0,
                        include_minimum=False, include_maximum=False)
    return resid_arrays(e, u, max_lag, confidence)


def _unit_scale(x: np.ndarray) -> np.ndarray:
    """`x` divided by the power of two nearest above its largest magnitude (exact; 0 stays 0)."""
    peak = float(np.max(np.abs(x))) if x.size else 0.0
    return x if peak == 0.0 or not math.isfinite(peak) else np.ldexp(x, -math.frexp(peak)[1])


def resid_arrays(e: np.ndarray, u: np.ndarray, max_lag: int, confidence: float) -> ResidualTest:
    """:func:`resid` on checked arrays."""
    n = e.shape[0]
    z = float(scipy.special.ndtri(0.5 + confidence / 2.0))  # the normal quantile
    # Every figure below is a ratio of correlations, free of the signals' scale; the
    # products of four signal values are not (data in 1e90 units overflow float64).
    # Scaling each signal by a power of two is exact, so ordinary data give the same bits.
    e, u = _unit_scale(e), _unit_scale(u)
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


def figures_of(y: np.ndarray, *, simulated: np.ndarray, predicted: np.ndarray, residuals: np.ndarray,
               residual_input: np.ndarray, n_parameters: int, prediction_horizon: int, initial: str,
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
        The model's free-run and `prediction_horizon`-step outputs.
    residuals : ndarray, shape (M,), keyword-only
        One-step prediction errors over the samples with a full past.
    residual_input : ndarray, shape (M,), keyword-only
        The input at the same samples.
    n_parameters, prediction_horizon : int, keyword-only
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
    ...                residual_input=np.array([1.0, 0.0, 1.0, 0.0]), n_parameters=1, prediction_horizon=1,
    ...                initial="zero", max_lag=2)
    >>> f.fit_percent, round(f.loss, 4), f.criteria.n_samples
    (100.0, 0.015, 4)
    """
    crit = information_criteria(float(np.mean(residuals * residuals)), residuals.shape[0], n_parameters)
    test = resid_arrays(np.asarray(residuals, dtype=float), np.asarray(residual_input, dtype=float), max_lag,
                  RESID_CONFIDENCE)
    spread = float(np.linalg.norm(y - y.mean()))
    norm_e = float(np.linalg.norm(residuals))

    def effect(share: float) -> float:  # points of fit gained if that share of ||e||^2 were explained
        return 100.0 * norm_e * (1.0 - math.sqrt(1.0 - share)) / spread if spread > 0 else 0.0

    return Figures(
        n_samples=int(y.shape[0]),
        fit_percent=fit_percent(y, simulated),
        prediction_fit_percent=fit_percent(y, predicted),
        prediction_horizon=prediction_horizon,
        initial=initial,
        criteria=crit,
        residual_test=test,
        simulated=simulated,
        predicted=predicted,
        residuals=residuals,
        independence_effect_percent=effect(test.input_explained_share),
        whiteness_effect_percent=effect(test.own_explained_share),
    )


def polynomial_figures(a, b, v, y, *, n0: int, n_parameters: int, prediction_horizon: int, initial: str,
                       max_lag: int, u=None, output_error: bool = False, residuals=None) -> Figures:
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
    n0, n_parameters, prediction_horizon, initial, max_lag : keyword-only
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
    sim = simulate_arrays(a, b, v, initial, y)
    if output_error:
        e = y - sim if residuals is None else residuals
        return figures_of(y, simulated=sim, predicted=sim, residuals=e, residual_input=u,
                          n_parameters=n_parameters, prediction_horizon=prediction_horizon, initial=initial,
                          max_lag=max_lag)
    e = one_step_errors(a, b, v, y, n0) if residuals is None else residuals
    if prediction_horizon == 1:  # the one-step predictor is y - e where the past is complete
        pred = y.copy()
        pred[n0:] = y[n0:] - e
    else:
        pred = predict(a, b, v, y, prediction_horizon)
    return figures_of(y, simulated=sim, predicted=pred, residuals=e, residual_input=u[n0:],
                      n_parameters=n_parameters, prediction_horizon=prediction_horizon, initial=initial,
                      max_lag=max_lag)
