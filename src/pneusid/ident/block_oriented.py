"""Hammerstein models: a static input nonlinearity in front of a linear ARX or OE block.

::

    v(t) = f(u(t))                      deadband and a gain per direction
    y(t) = y0 + B(q)/A(q) v(t) + e(t)   (output error), or A(q) y(t) = B(q) v(t) + e(t) (ARX)

with ``f`` the :class:`pneusid.model.InputNonlinearity`::

    f(u) = (u - d+)           u > d+
    f(u) = 0                  -d- <= u <= d+
    f(u) = g- (u + d-)        u < -d-

The rig's two valves move the rod at different speeds -- extension (valve 1
filling chamber 1) slower than retraction -- and a valve passes no flow below
some duty: a single linear model has one gain for both directions, so its
free run drifts a little on every stroke, and over a 30 s record the drift is
the largest error it makes. ``f`` has the gain ratio ``g-`` (the extension
gain is 1: B carries it) and the two deadbands; its inverse (what a
controller designed on B/A applies, ``u = f^-1(v)``) is
:meth:`pneusid.model.InputNonlinearity.inverse`.

Estimation (Bai 1998, "An optimal two-stage identification algorithm for
Hammerstein-Wiener nonlinear systems"; Ljung 2nd ed. section 5.3, "separable
least squares"): for given nonlinearity parameters ``p`` the ARX block is
linear in its parameters, so ``p`` is found by minimising the ARX loss with the
linear parameters eliminated (a least-squares fit inside every evaluation);
that is the Hammerstein-ARX estimate. The output-error Hammerstein model then
starts from it and minimises the simulation error over all parameters at once
with the prediction-error engine of :mod:`pneusid.ident.output_error` (analytic Jacobian: the
nonlinearity's columns are B/(F I) applied to ``df/dp``).

What the data can determine is estimated, the rest fixed and said so
(``notes``): the gain ratio needs inputs of both signs, a deadband needs at
least two distinct input levels on its side and inputs at or across zero (with
the rig's three levels -255, 0, +255 a deadband is indistinguishable from a
lower gain, so it stays 0).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.signal

from pneusid import _validate as v
from pneusid.errors import ParameterError, ParameterTypeError
from pneusid.ident.data import (check_figure_options, check_records, estimation_and_validation, is_iddata, is_runlog,
    model_units, trend_of)
from pneusid.ident.least_squares import first_row, increments, solve_regression
from pneusid.ident.pem import LinearBlock, check_orders, check_size, jacobian_covariance, pem_fit
from pneusid.ident.result import IdentifiedModel
from pneusid.ident.simulation import one_step_errors, predict, simulate
from pneusid.ident.validation import DEFAULT_MAX_LAG, Figures, polynomial_figures
from pneusid.model import InputNonlinearity, Offsets, PolynomialModel

__all__ = ["LINEAR_BLOCKS", "HammersteinResult", "hammerstein"]

#: The linear block's noise model: "oe" (output error, fitted on the
#: simulation error) or "arx" (equation error, fitted by least squares).
LINEAR_BLOCKS = ("oe", "arx")

_NL_NAMES = ("gain_negative", "deadband_positive", "deadband_negative")
_GAIN_BOUNDS = (1e-3, 1e3)
# A deadband may cover at most this share of the input's range on its side.
_DEADBAND_SHARE = 0.9


@dataclass(frozen=True, eq=False, kw_only=True)
class HammersteinResult(IdentifiedModel):
    """An estimated Hammerstein model and its figures (returned by :func:`hammerstein`).

    Attributes
    ----------
    model : pneusid.model.PolynomialModel
        The linear block ``B/A`` (from ``v`` to ``y - y0``; ``a`` in position
        form with an imposed integrator), ``structure="hammerstein"``, its
        ``nonlinearity`` (:class:`pneusid.model.InputNonlinearity`),
        ``output_error`` for the OE block.
    na, nb, nk : int
        Orders of the linear block (na: the free poles).
    linear : {"oe", "arx"}
        The linear block's noise model.
    parameters : ndarray
        The linear block's (``a1.., b1..``, and ``y0`` for OE), then the
        estimated nonlinearity parameters (see :attr:`parameter_names`).
    covariance : ndarray
        ``sigma^2 (J^T J)^-1`` over all parameters, J the Jacobian of the
        residuals at the optimum.
    noise_variance : float
    trend : Trend
    condition_number : float
        Of the column-scaled Jacobian.
    notes : tuple of str
        What was not estimated and why (the verdict lists them).
    """

    na: int
    nb: int
    nk: int
    linear: str
    notes: tuple[str, ...]
    _names: tuple[str, ...] = field(default=(), repr=False)

    @property
    def whiteness_applies(self) -> bool:  # type: ignore[override]
        """Whiteness judges the ARX block only (the OE block's noise model is 1)."""
        return self.linear == "arx"

    @property
    def parameter_names(self) -> list[str]:
        """Names of ``parameters`` in order."""
        return list(self._names)

    @property
    def _n0(self) -> int:
        return 0 if self.linear == "oe" else first_row(self.na + int(self.integrator), self.nb, self.nk)

    def figures_on(self, u: np.ndarray, y: np.ndarray, residuals: np.ndarray | None = None) -> Figures:
        return polynomial_figures(self.a, self.b, self.nonlinearity(u), y, u=u, output_error=self.linear == "oe",
                                  n0=self._n0, n_parameters=self.n_parameters, **self.figure_options)

    def simulate_deviations(self, u: np.ndarray, y: np.ndarray, *, initial: str = "estimate") -> np.ndarray:
        """Free-run output (deviations): B/A driven by ``f(u)``."""
        return simulate(self.a, self.b, self.nonlinearity(u), initial=initial, y=y)

    def predict_deviations(self, u: np.ndarray, y: np.ndarray, k: int) -> np.ndarray:
        """k-step prediction (deviations): the ARX block's predictor, or the OE block's free run."""
        if self.linear == "oe":
            return self.simulate_deviations(u, y, initial=self.figure_options.get("initial", "estimate"))
        return predict(self.a, self.b, self.nonlinearity(u), y, k)


# ---------------------------------------------------------------------------


class _Nonlinearity:
    """The estimated subset of (gain_negative, deadband_positive, deadband_negative)."""

    def __init__(self, u: np.ndarray, deadband: Any):
        pos, neg = np.unique(u[u > 0]), np.unique(u[u < 0])
        self.notes: list[str] = []
        self.fixed = {"gain_negative": 1.0, "deadband_positive": 0.0, "deadband_negative": 0.0}
        estimate = {"gain_negative": pos.size > 0 and neg.size > 0}
        if not estimate["gain_negative"]:
            self.notes.append("gain per direction not estimated: the input never changes sign, so the "
                              "gain_negative of the input map is fixed at 1")
        if isinstance(deadband, str) and deadband == "auto":
            for side, levels, others in (("positive", pos, u[u <= 0]), ("negative", neg, u[u >= 0])):
                ok = levels.size >= 2 and others.size > 0
                estimate[f"deadband_{side}"] = ok
                if not ok:
                    self.notes.append(
                        f"deadband_{side} not estimated: the input has {levels.size} distinct {side} level(s)"
                        f"{'' if others.size else ' and none at or beyond zero'}, which cannot tell a deadband "
                        "from a gain (or an offset); fixed at 0")
        else:
            try:
                dp, dn = deadband
            except (TypeError, ValueError):
                raise ParameterTypeError(
                    f"deadband must be 'auto' or a pair (positive, negative) of numbers >= 0; got {v.describe(deadband)}"
                ) from None
            self.fixed["deadband_positive"] = v.real(dp, "deadband (positive)", minimum=0.0)
            self.fixed["deadband_negative"] = v.real(dn, "deadband (negative)", minimum=0.0)
            estimate["deadband_positive"] = estimate["deadband_negative"] = False
        self.names = tuple(n for n in _NL_NAMES if estimate.get(n, False))
        top_p = float(pos.max()) if pos.size else 0.0
        top_n = float(-neg.min()) if neg.size else 0.0
        bounds = {"gain_negative": _GAIN_BOUNDS, "deadband_positive": (0.0, _DEADBAND_SHARE * top_p),
                  "deadband_negative": (0.0, _DEADBAND_SHARE * top_n)}
        self.lower = np.array([bounds[n][0] for n in self.names])
        self.upper = np.array([bounds[n][1] for n in self.names])

    def full(self, p: np.ndarray) -> dict:
        out = dict(self.fixed)
        out.update(zip(self.names, (float(x) for x in p)))
        return out

    def map(self, p: np.ndarray) -> InputNonlinearity:
        return InputNonlinearity(gain_positive=1.0, **self.full(p))

    def derivatives(self, p: np.ndarray, u: np.ndarray) -> list[np.ndarray]:
        """d v / d p_i, one array per estimated parameter."""
        q = self.full(p)
        out = []
        for name in self.names:
            if name == "gain_negative":
                out.append(np.minimum(u + q["deadband_negative"], 0.0))
            elif name == "deadband_positive":
                out.append(-(u > q["deadband_positive"]).astype(float))
            else:
                out.append(q["gain_negative"] * (u < -q["deadband_negative"]).astype(float))
        return out

    def start(self) -> np.ndarray:
        return np.array([1.0 if n == "gain_negative" else 0.0 for n in self.names])


def _arx_block(u, y, p, nl, na, nb, nk, integrator, n0):
    """The least-squares ARX block for the nonlinearity p: (theta, R11, cond, residuals)."""
    vv = nl.map(p)(u)
    target = increments(y) if integrator else y
    theta, r11, cond = solve_regression(vv, target, na, nb, nk, "data", f"na={na}, nb={nb}, nk={nk}", n0=n0)
    a = np.concatenate([[1.0], theta[:na]])
    if integrator:
        a = np.convolve(a, [1.0, -1.0])
    b = np.concatenate([np.zeros(nk), theta[na:]])
    return theta, a, b, one_step_errors(a, b, vv, y, n0), cond


def _separable_arx(u, y, nl, na, nb, nk, integrator, n0) -> np.ndarray:
    """The nonlinearity parameters of least ARX loss, the linear ones eliminated
    (separable least squares; finite-difference Jacobian over the few p)."""
    import scipy.optimize  # heavy (start-up of the CLI); only the fit needs it

    p0 = nl.start()
    if not nl.names:
        return p0

    def residual(p):
        return _arx_block(u, y, p, nl, na, nb, nk, integrator, n0)[3]

    sol = scipy.optimize.least_squares(residual, p0, bounds=(nl.lower, nl.upper), method="trf",
                                       x_scale="jac", diff_step=1e-6)
    return sol.x


def hammerstein(u: Any, y: Any = None, na: Any = None, nb: Any = None, nk: Any = None, ts_s: Any = None, *,
                linear: str = "oe", integrator: bool = False, deadband: Any = "auto",
                detrend: str | None = None, validation: Any = None, split: float | None = None,
                prediction_horizon: int = 1, initial: str = "estimate",
                max_lag: int = DEFAULT_MAX_LAG, ts: Any = None) -> HammersteinResult:
    """Estimate a Hammerstein model: deadband and gain per direction, then B/A (ARX or OE).

    Parameters
    ----------
    u : array_like, shape (N,), RunLog or IdData
        Input (the rig's PWM command: the deadbands are in its units), or a
        log / identification data (then `y` None and the orders by keyword).
    y : array_like, shape (N,)
    na, nb, nk : int
        Orders of the linear block (na >= 0 free poles, nb >= 1, nk >= 0).
    ts_s : float
        Sample time in s. ``ts=``, its old name, is still
        accepted (keyword-only, with a DeprecationWarning).
    linear : {"oe", "arx"}, keyword-only
        The linear block: output error (default; fitted on the simulation
        error, unbiased whatever the disturbance) or ARX (least squares).
    integrator : bool, keyword-only
        Impose a pole at z = 1 on the linear block (a position output).
    deadband : "auto" or (float, float), keyword-only
        "auto" estimates the deadbands the data can determine; a pair fixes
        them (positive side, negative side, in input units).
    detrend : {None, "mean", "linear"}, keyword-only
        The estimation data's trend, removed from both data sets. The deadband
        acts on the detrended input, so leave it None for a command whose zero
        means "valves closed".
    validation, split, prediction_horizon, initial, max_lag : keyword-only
        As :func:`pneusid.ident.regression.arx`.

    Returns
    -------
    HammersteinResult

    Raises
    ------
    ParameterError, ParameterTypeError
        Bad orders or options (named).
    IdentificationError
        Constant or too short data, a rank-deficient regression.

    Examples
    --------
    A plant twice as fast in one direction, with an integrator:

    >>> from pneusid.ident import simulate
    >>> rng = np.random.default_rng(1)
    >>> u = np.repeat(rng.choice([-255.0, 0.0, 255.0], 200), 15)
    >>> vv = np.where(u < 0, 2.0 * u, u)
    >>> y = 100 + np.cumsum(simulate([1, -0.6], [0, 0.004], vv)) + 0.01 * rng.standard_normal(u.size)
    >>> m = hammerstein(u, y, 1, 1, 1, 0.01, integrator=True)
    >>> round(m.nonlinearity.gain_negative, 3), m.nonlinearity.deadband_positive, m.structure
    (2.0, 0.0, 'hammerstein')
    """
    if (is_runlog(u) or is_iddata(u)) and y is not None and not hasattr(y, "__len__"):
        raise ParameterTypeError("hammerstein(log, ...): with a RunLog or IdData pass na, nb, nk by keyword")
    data, val_pair = estimation_and_validation(u, y, v.renamed(ts_s, "ts_s", ts, "ts"), validation, split)
    na, nb, nk, integrator = check_orders(na, nb, nk, integrator)
    if not integrator and na == 0 and linear == "arx":
        raise ParameterError("na must be an integer >= 1 for an ARX block without an integrator; got 0")
    v.choice(linear, "linear", LINEAR_BLOCKS)
    prediction_horizon, max_lag = check_figure_options(prediction_horizon, initial, max_lag)
    check_records(data, val_pair)
    trend = trend_of(data.u, data.y, detrend)
    ud, yd = trend.remove(data.u, data.y)
    nl = _Nonlinearity(ud, deadband)
    n0 = first_row(na + int(integrator), nb, nk)
    block = LinearBlock(na, nb, nk, integrator)
    check_size(ud.shape[0], block.size + len(nl.names), "data")

    p = _separable_arx(ud, yd, nl, na, nb, nk, integrator, n0)
    theta_arx, a, b, e, cond = _arx_block(ud, yd, p, nl, na, nb, nk, integrator, n0)
    lin_names = [f"a{i}" for i in range(1, na + 1)] + [f"b{j}" for j in range(1, nb + 1)]
    if linear == "arx":
        vv = nl.map(p)(ud)
        cols = [-col for col in _arx_columns(vv, yd, na, nb, nk, integrator, n0)]  # d e / d theta = -phi
        bq = np.asarray(b, dtype=float)
        nl_cols = [-scipy.signal.lfilter(bq, [1.0], dv)[n0:] for dv in nl.derivatives(p, ud)]
        jac = np.column_stack(cols + nl_cols) if nl_cols else np.column_stack(cols)
        covariance, sigma2, cond = jacobian_covariance(jac, e)
        parameters = np.concatenate([theta_arx, p])
        names = lin_names + list(nl.names)
        dy = 0.0
    else:
        theta0 = np.concatenate([theta_arx[:na], theta_arx[na:], [0.0], p])
        f0 = np.concatenate([[1.0], theta0[:na]])
        if not block.stable(f0):
            theta0[:na] = 0.0
        y_start = block.output(theta0[:block.size], nl.map(p)(ud))
        theta0[block.size - 1] = float(np.mean(yd - y_start)) if y_start is not None else 0.0
        k = block.size
        problem = _OutputErrorHammerstein(block, nl, ud)
        sim, jacobian = problem.output, problem.jacobian
        lower = np.concatenate([np.full(k, -np.inf), nl.lower])
        upper = np.concatenate([np.full(k, np.inf), nl.upper])
        theta0 = np.clip(theta0, lower, upper)
        fit = pem_fit(theta0, sim, jacobian, yd, lower, upper)
        covariance, sigma2, cond = jacobian_covariance(fit.jacobian, fit.residuals)
        _, a, b = block.polynomials(fit.theta[:k])  # a: the full denominator F (1 - q^-1)^integrator
        p = fit.theta[k:]
        parameters = fit.theta
        names = lin_names + ["y0"] + list(nl.names)
        dy = float(fit.theta[k - 1])
    model = PolynomialModel(a, b, data.ts_s, structure="hammerstein", nonlinearity=nl.map(p),
                            output_error=linear == "oe", integrator=integrator,
                            offsets=Offsets(trend.u_offset, trend.y_offset + dy), **model_units(data))
    val_data = None
    if val_pair is not None:
        vu, vy = trend.remove(*val_pair)
        val_data = (vu, vy - dy)
    return HammersteinResult(
        model=model, na=na, nb=nb, nk=nk, linear=linear, parameters=parameters, covariance=covariance,
        noise_variance=sigma2, trend=trend, validation_trend=trend if val_pair is not None else None,
        condition_number=cond, notes=tuple(nl.notes), _names=tuple(names),
        estimation_deviations=(ud, yd - dy), validation_deviations=val_data,
        figure_options=dict(prediction_horizon=prediction_horizon, initial=initial, max_lag=max_lag),
    )


class _OutputErrorHammerstein:
    """y_hat(theta) = y0 + B/(F I) f_p(u), theta = [theta_lin, p]: simulation and analytic Jacobian."""

    def __init__(self, block: LinearBlock, nl: _Nonlinearity, u: np.ndarray):
        self.block, self.nl, self.u, self.k = block, nl, u, block.size

    def output(self, theta: np.ndarray) -> np.ndarray | None:
        return self.block.output(theta[:self.k], self.nl.map(theta[self.k:])(self.u))

    def jacobian(self, theta: np.ndarray) -> np.ndarray:
        k = self.k
        lin = self.block.jacobian(theta[:k], self.nl.map(theta[k:])(self.u))
        _, den, b = self.block.polynomials(theta[:k])
        # d y_hat / d p = B/(F I) (d f / d p)
        extra = [scipy.signal.lfilter(b, den, dv) for dv in self.nl.derivatives(theta[k:], self.u)]
        return np.column_stack([lin] + extra) if extra else lin


def _arx_columns(vv, y, na, nb, nk, integrator, n0):
    """The regression columns (signed as in phi) of the ARX block over rows t >= n0, as full arrays."""
    target = increments(y) if integrator else y
    n = y.shape[0]
    cols = [-target[n0 - i:n - i] for i in range(1, na + 1)]
    cols += [vv[n0 - nk - j:n - nk - j] for j in range(nb)]
    return cols

