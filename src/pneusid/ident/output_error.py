"""Output-error models by prediction-error minimisation (MATLAB ``oe``).

The structure (MATLAB ``oe`` doc page, Ljung 2nd ed. section 4.2)::

    y(t) = y0 + B(q)/F(q) u(t - nk) + e(t)        F(q) = 1 + f1 q^-1 + ... + f_nf q^-nf

has noise model 1: the disturbance is not modelled, so the estimate of B/F is
not biased by a wrong noise model, as the least-squares ARX estimate is when the
disturbance is not ``e/A`` (it then trades the dynamics for the noise it cannot
describe). The parameters minimise the simulation error
``V = (1/N) sum (y(t) - y_hat(t))^2`` with ``y_hat = y0 + B/F u`` from rest;
``y0`` (the output offset, or for an integrating model the position the record
starts from) is estimated with them.

With ``integrator=True`` the denominator is ``F(q) (1 - q^-1)``: a known pole at
z = 1, as :func:`pneusid.ident.regression.arx` imposes it, for a position that integrates.

The minimisation is :func:`scipy.optimize.least_squares` (trust-region
reflective) started from the ARX estimate of the same orders, as MATLAB's ``oe``
starts from an ARX/IV estimate; unstable starting poles are reflected into the
unit circle, and a step that would make F unstable is refused (its simulation
is not finite; the trust region shrinks). The Jacobian is analytic, each column
one scipy ``lfilter`` of the data (no loop over samples):

    d y_hat / d b_j = q^-(nk+j) u / (F I),     d y_hat / d f_i = -q^-i y_lin / F,     d y_hat / d y0 = 1

The same engine fits the output-error Hammerstein model of
:mod:`pneusid.ident.block_oriented`, which adds the input nonlinearity's parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import scipy.signal

from pneusid import _validate as v
from pneusid.errors import IdentificationError, ParameterTypeError
from pneusid.ident.regression import (
    _INITIAL_CONDITIONS,
    DEFAULT_MAX_LAG,
    Figures,
    IdentifiedModel,
    _check_excitation,
    _estimation_and_validation,
    _is_iddata,
    _is_runlog,
    _trend,
    _units,
    arx,
    polynomial_figures,
    simulate,
)
from pneusid.model import Offsets, PolynomialModel

__all__ = ["OeResult", "oe"]

# Stop when the relative reduction of the cost (and the step) falls below this.
_TOLERANCE = 1e-10
_MAX_EVALUATIONS = 400


@dataclass(frozen=True, eq=False, kw_only=True)
class OeResult(IdentifiedModel):
    """An estimated output-error model and its figures (returned by :func:`oe`).

    Attributes
    ----------
    model : pneusid.model.PolynomialModel
        ``a = F`` (times ``1 - z^-1`` when the integrator is imposed),
        ``b = [0]*nk + [b1..bnb]``, structure "oe", ``output_error=True``,
        the operating point in ``offsets`` (``y0`` includes the estimated offset).
    nf, nb, nk : int
        The orders (nf counts F's free poles).
    parameters : ndarray, shape (nf + nb + 1,)
        ``[f1..fnf, b1..bnb, y0]`` (``y0`` the estimated output offset, in the
        units of the detrended data).
    covariance : ndarray
        ``sigma^2 (J^T J)^-1`` at the optimum, J the Jacobian of the simulation,
        ``sigma^2 = V N / (N - d)``.
    noise_variance : float
    trend : Trend
        The estimation data's trend, also removed from the validation data.
    condition_number : float
        Of the column-scaled Jacobian at the optimum.
    n_evaluations : int
        Cost evaluations of the minimisation.
    converged : bool
        Whether least_squares stopped on its tolerances (else on its budget).
    estimation, validation : Figures
        As for every identification result; the residuals are the simulation
        errors (noise model 1), so the whiteness test does not judge an OE model.
    """

    nf: int
    nb: int
    nk: int
    n_evaluations: int
    converged: bool

    whiteness_applies = False

    @property
    def parameter_names(self) -> list[str]:
        """``f1..``, ``b1..``, ``y0``."""
        return [f"f{i}" for i in range(1, self.nf + 1)] + [f"b{j}" for j in range(1, self.nb + 1)] + ["y0"]

    def _figures_on(self, u: np.ndarray, y: np.ndarray, residuals: np.ndarray | None = None) -> Figures:
        return polynomial_figures(self.a, self.b, u, y, output_error=True, n0=0, n_parameters=self.n_parameters,
                                  **self._figure_options)

    def simulate_deviations(self, u: np.ndarray, y: np.ndarray, *, initial: str = "estimate") -> np.ndarray:
        """Free-run output (deviations)."""
        return simulate(self.a, self.b, u, initial=initial, y=y)

    def predict_deviations(self, u: np.ndarray, y: np.ndarray, k: int) -> np.ndarray:
        """k-step prediction: the free run itself (the noise model is 1), with the
        figures' initial conditions."""
        return simulate(self.a, self.b, u, initial=self._figure_options.get("initial", "estimate"), y=y)


# ---------------------------------------------------------------------------
# The prediction-error engine (output error), shared with the Hammerstein model
# ---------------------------------------------------------------------------


def _reflect(poly: np.ndarray) -> np.ndarray:
    """A monic polynomial in q^-1 with its roots outside the unit circle moved to 1/conj(p)."""
    if poly.size <= 1:
        return poly
    roots = np.roots(poly)
    big = np.abs(roots) >= 1.0
    if not big.any():
        return poly
    roots[big] = 0.98 / np.conj(roots[big])  # strictly inside, away from the circle
    return np.real(np.poly(roots))


def _shift(x: np.ndarray, k: int) -> np.ndarray:
    """q^-k x: x delayed by k samples (zeros before the record)."""
    if k == 0:
        return x
    out = np.zeros_like(x)
    out[k:] = x[:-k]
    return out


@dataclass(frozen=True)
class _Fit:
    theta: np.ndarray
    jacobian: np.ndarray
    residuals: np.ndarray
    n_evaluations: int
    converged: bool


def _pem_fit(theta0: np.ndarray, simulate_fn: Callable, jacobian_fn: Callable, y: np.ndarray,
             lower: np.ndarray, upper: np.ndarray) -> _Fit:
    """least_squares on the simulation error ``y_hat(theta) - y`` with an analytic Jacobian.

    `simulate_fn(theta)` returns y_hat, or None when theta makes the model
    unstable (then the residuals are not finite and least_squares shrinks its
    trust region, :func:`scipy.optimize.least_squares` with ``method="trf"``).
    """
    import scipy.optimize

    n = y.shape[0]
    bad = np.full(n, np.inf)

    def fun(theta):
        yh = simulate_fn(theta)
        return bad if yh is None else yh - y

    def jac(theta):
        return jacobian_fn(theta)

    sol = scipy.optimize.least_squares(fun, theta0, jac=jac, bounds=(lower, upper), method="trf",
                                       x_scale="jac", ftol=_TOLERANCE, xtol=_TOLERANCE, gtol=_TOLERANCE,
                                       max_nfev=_MAX_EVALUATIONS)
    return _Fit(theta=sol.x, jacobian=jacobian_fn(sol.x), residuals=-fun(sol.x), n_evaluations=int(sol.nfev),
                converged=bool(sol.status > 0))


def _covariance(jacobian: np.ndarray, residuals: np.ndarray) -> tuple[np.ndarray, float, float]:
    """``sigma^2 (J^T J)^-1`` from the SVD of the column-scaled J; sigma^2; the
    condition number of the column-scaled J."""
    n, d = jacobian.shape
    scale = np.linalg.norm(jacobian, axis=0)
    scale = np.where(scale > 0, scale, 1.0)
    _, sv, vt = np.linalg.svd(jacobian / scale, full_matrices=False)
    sigma2 = float(residuals @ residuals) / max(n - d, 1)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    with np.errstate(divide="ignore"):
        inv = (vt.T / sv**2) @ vt
    return sigma2 * inv / np.outer(scale, scale), sigma2, cond


class _LinearBlock:
    """y_hat = y0 + B/(F I) v, the parameters theta_lin = [f1..fnf, b1..bnb, y0]."""

    def __init__(self, nf: int, nb: int, nk: int, integrator: bool):
        self.nf, self.nb, self.nk, self.integrator = nf, nb, nk, integrator

    @property
    def size(self) -> int:
        return self.nf + self.nb + 1

    def polynomials(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(F, the full denominator F I, b) of theta."""
        f = np.concatenate([[1.0], theta[:self.nf]])
        den = np.convolve(f, [1.0, -1.0]) if self.integrator else f
        b = np.concatenate([np.zeros(self.nk), theta[self.nf:self.nf + self.nb]])
        return f, den, b

    def stable(self, f: np.ndarray) -> bool:
        return f.size == 1 or bool(np.all(np.abs(np.roots(f)) < 1.0))

    def output(self, theta: np.ndarray, v_in: np.ndarray) -> np.ndarray | None:
        f, den, b = self.polynomials(theta)
        if not self.stable(f):
            return None
        with np.errstate(over="ignore", invalid="ignore"):
            yh = scipy.signal.lfilter(b, den, v_in)
        if not np.all(np.isfinite(yh)):
            return None
        return theta[-1] + yh

    def jacobian(self, theta: np.ndarray, v_in: np.ndarray) -> np.ndarray:
        f, den, b = self.polynomials(theta)
        n = v_in.shape[0]
        jac = np.empty((n, self.size))
        w = scipy.signal.lfilter([1.0], den, v_in)           # v / (F I)
        y_lin = scipy.signal.lfilter(b, den, v_in)           # B v / (F I)
        s = scipy.signal.lfilter([1.0], f, y_lin)            # y_lin / F
        for i in range(1, self.nf + 1):
            jac[:, i - 1] = -_shift(s, i)
        for j in range(self.nb):
            jac[:, self.nf + j] = _shift(w, self.nk + j)
        jac[:, -1] = 1.0
        return jac

    def start(self, u: np.ndarray, y: np.ndarray, ts_s: float, v_in: np.ndarray) -> np.ndarray:
        """theta_lin from the ARX estimate of the same orders on (v, y) (MATLAB ``oe``'s start)."""
        na = self.nf if self.nf > 0 or self.integrator else 1
        try:
            start = arx(v_in, y, na, self.nb, self.nk, ts_s, integrator=self.integrator)
            f = start.a if not self.integrator else np.concatenate([[1.0], start.parameters[:self.nf]])
            f = _reflect(np.asarray(f, dtype=float))[: self.nf + 1]
            b = np.asarray(start.b[self.nk:], dtype=float)
        except IdentificationError:
            f = np.concatenate([[1.0], np.zeros(self.nf)])
            b = np.zeros(self.nb)
        f = np.concatenate([f, np.zeros(self.nf + 1 - f.size)])
        theta = np.concatenate([f[1:], b, [0.0]])
        yh = self.output(theta, v_in)
        if yh is None:
            theta[: self.nf] = 0.0
            yh = self.output(theta, v_in)
        theta[-1] = float(np.mean(y - yh))  # the best offset for this start
        return theta


def _check_orders(nf: Any, nb: Any, nk: Any, integrator: Any) -> tuple[int, int, int, bool]:
    if nf is None or nb is None or nk is None:
        raise ParameterTypeError(f"needs nf (na), nb and nk; got nf={nf!r}, nb={nb!r}, nk={nk!r}")
    integrator = v.flag(integrator, "integrator")
    return (v.integer(nf, "na", minimum=0), v.integer(nb, "nb", minimum=1), v.integer(nk, "nk", minimum=0),
            integrator)


def oe(u: Any, y: Any = None, nf: Any = None, nb: Any = None, nk: Any = None, ts: Any = None, *,
       integrator: bool = False, detrend: str | None = None, validation: Any = None,
       split: float | None = None, prediction_horizon: int = 1, initial: str = "estimate",
       max_lag: int = DEFAULT_MAX_LAG) -> OeResult:
    """Estimate an output-error model by prediction-error minimisation (MATLAB ``oe(data, [nb nf nk])``).

    Parameters
    ----------
    u : array_like, shape (N,), RunLog or IdData
        Input, or a rig log / identification data (then `y` None and the
        orders by keyword).
    y : array_like, shape (N,)
        Output.
    nf : int
        Poles of F (>= 0; called ``na`` on the command line, for every structure).
    nb : int
        Coefficients of B, >= 1.
    nk : int
        Input delay, >= 0.
    ts : float
        Sample time in s (from the log or IdData when given).
    integrator : bool, keyword-only
        Impose a pole at z = 1 (denominator ``F (1 - q^-1)``).
    detrend : {None, "mean", "linear"}, keyword-only
        The estimation data's trend, removed from both data sets (as :func:`pneusid.ident.regression.arx`).
    validation, split, prediction_horizon, initial, max_lag : keyword-only
        As :func:`pneusid.ident.regression.arx`. The k-step prediction of an OE model
        is its free run (noise model 1).

    Returns
    -------
    OeResult

    Raises
    ------
    ParameterError, ParameterTypeError
        As :func:`pneusid.ident.regression.arx`.
    IdentificationError
        Constant input or output, too few samples for the orders.

    Examples
    --------
    Data from an output-error system (white noise on the output, not through 1/F):

    >>> from pneusid.ident.regression import simulate
    >>> rng = np.random.default_rng(0)
    >>> u = rng.standard_normal(2000)
    >>> y = simulate([1, -0.9], [0, 0.5], u) + 0.2 * rng.standard_normal(2000)
    >>> m = oe(u, y, 1, 1, 1, 0.01)
    >>> np.round(m.a, 2).tolist(), np.round(m.b, 2).tolist(), m.structure
    ([1.0, -0.9], [0.0, 0.5], 'oe')
    """
    if (_is_runlog(u) or _is_iddata(u)) and y is not None and not hasattr(y, "__len__"):
        raise ParameterTypeError("oe(log, ...): with a RunLog or IdData pass nf, nb, nk by keyword")
    data, val_pair = _estimation_and_validation(u, y, ts, validation, split)
    nf, nb, nk, integrator = _check_orders(nf, nb, nk, integrator)
    prediction_horizon = v.integer(prediction_horizon, "prediction_horizon", minimum=1)
    v.choice(initial, "initial", _INITIAL_CONDITIONS)
    max_lag = v.integer(max_lag, "max_lag", minimum=1)
    block = _LinearBlock(nf, nb, nk, integrator)
    _check_size(data.u.shape[0], block.size, "data")
    _check_excitation(data.u, data.y, "data")
    if val_pair is not None:
        _check_size(val_pair[0].shape[0], block.size, "validation")
        _check_excitation(*val_pair, "validation")
    trend = _trend(data.u, data.y, detrend)
    ud, yd = trend.remove(data.u, data.y)

    theta0 = block.start(ud, yd, data.ts_s, ud)
    inf = np.full(block.size, np.inf)
    fit = _pem_fit(theta0, lambda th: block.output(th, ud), lambda th: block.jacobian(th, ud), yd, -inf, inf)
    covariance, sigma2, cond = _covariance(fit.jacobian, fit.residuals)
    f, den, b = block.polynomials(fit.theta)
    dy = float(fit.theta[-1])
    model = PolynomialModel(den, b, data.ts_s, structure="oe", output_error=True, integrator=integrator,
                            offsets=Offsets(trend.u_offset, trend.y_offset + dy), **_units(data))
    val_data = None
    if val_pair is not None:
        vu, vy = trend.remove(*val_pair)
        val_data = (vu, vy - dy)
    return OeResult(
        model=model, nf=nf, nb=nb, nk=nk, parameters=fit.theta, covariance=covariance, noise_variance=sigma2,
        trend=trend, validation_trend=trend if val_pair is not None else None, condition_number=cond,
        n_evaluations=fit.n_evaluations, converged=fit.converged,
        _data=(ud, yd - dy), _validation_data=val_data,
        _figure_options=dict(horizon=prediction_horizon, initial=initial, max_lag=max_lag),
    )


def _check_size(n: int, d: int, name: str) -> None:
    if n <= 2 * d:
        raise IdentificationError(f"{name}: {n} samples are too few for {d} parameters (need more than {2 * d})")

